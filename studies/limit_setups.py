"""The limit driver on every setup: each preset x roll share at aggression 1.0, on every
circuit (docs/envelope.md section 4). The default grid holds every preset's own share.

For each track and vehicle preset, one ``diffveh sweep --driver limit --aggression 1.0
--param roll_front_share=...`` (the command line a user runs: Euler 2 ms, float32, each
point on its own car's QSS profile); ``--driver expert --aggression profile`` drives a human
profile at its own aggression instead. Printed per track and preset: how many shares give a
valid lap, the largest gap to the point's own QSS lap time among the valid ones, the invalid
shares with why, and the largest offset. Tracks are shipped names or CSV paths (an unseen
circuit: any track file in the project's format). The closing summary counts the laps.

    python studies/limit_setups.py --track all --track path/to/Unseen.csv
    python studies/limit_setups.py --track windsor_f463 --driver average --aggression profile \
        --shares 0.28,0.55,0.75
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from studies.cli_sweep import cli_sweep


def sweep(track: str, vehicle: str, shares: str, driver: str, aggression: str) -> list[dict]:
    agg = [] if aggression == "profile" else [aggression]  # the flag alone: the profile's own
    return cli_sweep(
        "--track", track, "--vehicle", vehicle, "--driver", driver, "--aggression", *agg,
        "--param", f"roll_front_share={shares}",
    )  # fmt: skip


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--track", action="append", required=True, help="name, CSV, or 'all'")
    # the understeer and oversteer presets are the default car at roll shares 0.75 and 0.28
    # (diffveh.io.presets): the default car's grid includes them, and the default's own 0.55
    ap.add_argument("--vehicles", default="default,oversteer-linear")
    ap.add_argument(
        "--shares",
        default="0.28,0.38,0.48,0.55,0.58,0.68,0.75,0.78",
        help="roll_front_share values (LO:HI:N or V1,V2,...)",
    )
    ap.add_argument(
        "--drivers",
        default="limit",
        help="comma-separated driver profiles or TOML files, most skilled first",
    )
    ap.add_argument(
        "--aggression", default="1.0", help="fraction of the envelope, or 'profile' (its own)"
    )
    args = ap.parse_args(argv)
    tracks = []
    for t in args.track:
        if t == "all":
            from diffveh.io import track_io

            tracks += list(track_io.shipped_tracks())
        else:
            tracks.append(t)
    drivers = args.drivers.split(",")
    print(
        "| track | vehicle | driver | valid | largest gap to QSS | invalid shares "
        "| largest offset [m] |"
    )
    print("|---|---|---|---|---|---|---|")
    n_laps = n_valid = n_within = 0
    ranked = []
    for track in tracks:
        for vehicle in args.vehicles.split(","):
            times = {}
            for driver in drivers:
                rows = sweep(track, vehicle, args.shares, driver, args.aggression)
                times[driver] = [r["lap_time_s"] if r["valid"] else None for r in rows]
                ok = [r for r in rows if r["valid"]]
                gaps = [100.0 * (r["lap_time_s"] / r["profile_lap_time_s"] - 1.0) for r in ok]
                bad = "; ".join(
                    f"{r['roll_front_share']:.2f}: {r['verdict']}" for r in rows if not r["valid"]
                )
                peak = max(r["max_abs_offset_m"] or 0.0 for r in rows)
                n_laps += len(rows)
                n_valid += len(ok)
                n_within += sum(g <= 3.0 for g in gaps)
                gap = f"{max(gaps):+.2f} %" if gaps else "-"
                print(
                    f"| {Path(track).stem} | {vehicle} | {driver} | {len(ok)}/{len(rows)} | {gap} "
                    f"| {bad or '-'} | {peak:.2f} |",
                    flush=True,
                )
            if len(drivers) > 1:  # lap times in the drivers' order on every share, valid laps
                for i in range(len(rows)):
                    laps = [times[d][i] for d in drivers]
                    if None not in laps:
                        ranked.append(all(a < b for a, b in itertools.pairwise(laps)))
    print(f"\n{n_valid} of {n_laps} laps valid, {n_within} of them within 3 % of their QSS")
    if ranked:
        print(
            f"lap times in the order {' < '.join(drivers)}: {sum(ranked)} of {len(ranked)} "
            "setups where every driver's lap is valid"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
