"""The crossover law against the hand-tuned Heilmeier gains, on shipped and unseen circuits
(docs/driver.md, "The crossover law").

For each track, profile and law, one ``diffveh sweep`` over the roll share (the command line a
user runs; fixed-limit speed profile, Euler at 2 ms): how many setups give a valid lap, and the
median lap time, RMS and peak offset over the valid ones. Tracks are shipped names or CSV
paths (an unseen circuit: any track file in the project's format).

    python studies/crossover_law.py --track windsor_f463 --track Norisring \\
        --track path/to/Unseen.csv --profiles machine,expert,average,novice
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from studies.cli_sweep import cli_sweep


def sweep(track: str, profile: str, law: str, shares: str, vehicle: str) -> list[dict]:
    return cli_sweep(
        "--track", track, "--vehicle", vehicle, "--driver", profile, "--law", law,
        "--param", f"roll_front_share={shares}",
    )  # fmt: skip


def summary(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["valid"]]

    def med(key):
        return round(statistics.median(r[key] for r in ok), 3) if ok else None

    return {
        "valid": f"{len(ok)}/{len(rows)}",
        "valid_shares": ",".join(f"{r['roll_front_share']:.2f}" for r in ok) or "-",
        "lap_time_s": med("lap_time_s"),
        "rms_offset_m": med("rms_offset_m"),
        "max_abs_offset_m": med("max_abs_offset_m"),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--track", action="append", required=True)
    ap.add_argument("--profiles", default="machine,expert,average,novice")
    ap.add_argument("--laws", default="heilmeier,crossover")
    ap.add_argument("--shares", default="0.3:0.78:7", help="roll_front_share values (LO:HI:N)")
    ap.add_argument("--vehicle", default="default")
    args = ap.parse_args(argv)
    print(
        "| track | profile | law | valid | valid roll shares | median lap [s] | median RMS [m] "
        "| median peak [m] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for track in args.track:
        for profile in args.profiles.split(","):
            for law in args.laws.split(","):
                s = summary(sweep(track, profile, law, args.shares, args.vehicle))
                print(
                    f"| {Path(track).stem} | {profile} | {law} | {s['valid']} | "
                    f"{s['valid_shares']} | "
                    f"{s['lap_time_s']} | {s['rms_offset_m']} | {s['max_abs_offset_m']} |",
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
