"""What the human profiles' noise does to the setup question (docs/driver.md, "Noise: what it
costs").

For each track and profile, two ``diffveh sweep`` runs over the roll share (the command line a
user runs; fixed-limit speed profile, Euler at 2 ms, float32): one with ``--seeds N`` (the
profile's own noise, seeds 0..N-1) and one with the noise switched off
(``--param steer_noise_rad=0 --param pedal_noise=0``). Printed per track and profile: the
valid shares without noise, the probability of a valid lap per share with it, the spread of
the lap time over the seeds (the median over the shares of the seeds' standard deviation of
the valid laps), and the share of lowest mean cost with and without noise. Tracks are shipped
names or CSV paths (an unseen circuit: any track file in the project's format).

    python studies/driver_noise.py --track windsor_f463 --track Norisring \\
        --track path/to/Unseen.csv --profiles expert,average,novice --seeds 8
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from studies.cli_sweep import cli_sweep


def sweep(track: str, profile: str, shares: str, extra: list[str]) -> list[dict]:
    return cli_sweep(
        "--track", track, "--driver", profile, "--param", f"roll_front_share={shares}", *extra
    )


def _best(items, cost_key):
    ok = [x for x in items if x[cost_key] is not None]
    return min(ok, key=lambda x: x[cost_key])["roll_front_share"] if ok else None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--track", action="append", required=True)
    ap.add_argument("--profiles", default="expert,average,novice")
    ap.add_argument("--shares", default="0.3:0.78:7", help="roll_front_share values (LO:HI:N)")
    ap.add_argument("--seeds", type=int, default=8)
    args = ap.parse_args(argv)
    print(
        "| track | profile | valid shares, no noise | P(valid) per share, with noise | "
        "lap-time spread over seeds [s] | RMS offset no noise / noise [m] | "
        "best share (mean cost) no noise / noise |"
    )
    print("|---|---|---|---|---|---|---|")
    for track in args.track:
        for profile in args.profiles.split(","):
            quiet = sweep(
                track, profile, args.shares, ["--param", "steer_noise_rad=0", "--param",
                                              "pedal_noise=0"]
            )  # fmt: skip
            setups = sweep(track, profile, args.shares, ["--seeds", str(args.seeds)])
            spreads = []
            for st in setups:
                laps = [r["lap_time_s"] for r in st["laps"] if r["valid"]]
                if len(laps) > 1:
                    spreads.append(statistics.stdev(laps))
            rms_q = [r["rms_offset_m"] for r in quiet if r["valid"]]
            rms_n = [st["rms_offset_mean_m"] for st in setups if st["rms_offset_mean_m"]]
            valid_q = ",".join(f"{r['roll_front_share']:.2f}" for r in quiet if r["valid"]) or "-"
            p_valid = " ".join(f"{st['p_valid']:.2f}" for st in setups)
            spread = f"{statistics.median(spreads):.3f}" if spreads else "-"
            rms = (
                f"{statistics.median(rms_q) if rms_q else float('nan'):.3f} / "
                f"{statistics.median(rms_n) if rms_n else float('nan'):.3f}"
            )
            best = f"{_best(quiet, 'cost')} / {_best(setups, 'cost_mean')}"
            print(
                f"| {Path(track).stem} | {profile} | {valid_q} | {p_valid} | {spread} | {rms} "
                f"| {best} |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
