"""The setup for each driver across tracks: each profile at its own aggression on the car's
target, over the roll share, with its noise seeds (docs/driver.md, "The setup question across
tracks").

For each track and profile, one ``diffveh sweep --driver P --aggression --param
roll_front_share=... [--seeds N]`` (the command line a user runs: Euler 2 ms, float32, each
setup on its own car's QSS profile at the profile's aggression; the limit driver has no
noise and runs once per share). Every setup is ranked by its mean ranking cost over the seeds
(``rank_cost_mean``: lap time + 10 s/m RMS offset, an invalid lap costs the track's crawl
budget + 10 s/m x the widest half-width; diffveh.sim.costs.ranking_cost). Printed:

1. per track and profile: P(valid) per share, the best share, its mean lap time and the
   spread of the lap time over the seeds;
2. per profile: the best share on each track, and its robust share (the lowest mean over the
   tracks of the excess of the ranking cost over the track's best, in %);
3. one setup for every profile: the lowest mean excess over profiles and tracks;
4. the ranking of the drivers by mean ranking cost, and by mean lap time where every
   profile's laps are all valid, on each track and share.

``--law crossover`` drives the human profiles with the crossover law (docs/driver.md) instead of
their tuned one. Tracks: shipped names, CSV paths, or ``gen:SEED`` (a generated circuit,
studies/generated_tracks.py). The raw setups go to ``--out`` (a new JSON file); ``--load``
prints the tables of earlier runs again (merging their profiles per track).

    python studies/skill_setup_tracks.py --track windsor_f463 --track Norisring \\
        --track BrandsHatch --track gen:1 --track gen:2 --seeds 4 --out study.json
    python studies/skill_setup_tracks.py --load study.json --load crossover.json
"""

from __future__ import annotations

import argparse
import itertools
import json
import statistics
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from diffveh.sim import batch
from studies.cli_sweep import cli_sweep
from studies.generated_tracks import track_spec

NOISELESS = ("limit", "machine")


def run_track(track: str, profile: str, shares: str, seeds: int, law=None) -> list[dict]:
    """The setups of one sweep, in the shape of ``sweep --seeds`` (one entry per share);
    ``law`` replaces the human profiles' law (the limit driver keeps its own)."""
    argv = ["--track", track, "--driver", profile, "--aggression"]
    if law and profile not in NOISELESS:
        argv += ["--law", law]
    argv += ["--param", f"roll_front_share={shares}"]
    if profile in NOISELESS:  # one lap per share: each its own "setup" of one seed
        return batch.seed_statistics(cli_sweep(*argv), ["roll_front_share"])
    return cli_sweep(*argv, "--seeds", str(seeds))


def _excess(costs: dict) -> dict:
    """[%] each share's ranking cost over the lowest one."""
    best = min(costs.values())
    return {k: 100.0 * (c / best - 1.0) for k, c in costs.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--track", action="append", default=[], help="name, CSV or gen:SEED")
    ap.add_argument("--profiles", default="limit,expert,average,novice", help="most skilled first")
    ap.add_argument("--shares", default="0.3:0.78:7", help="roll_front_share values (LO:HI:N)")
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--law", help="the human profiles' lateral law (default: the profile's)")
    ap.add_argument("--out", help="a new JSON file for the setups")
    ap.add_argument(
        "--load",
        action="append",
        default=[],
        help="the setups of an earlier --out instead of running (repeatable: the profiles of "
        "each file are merged per track, later files last); --profiles picks and orders them",
    )
    args = ap.parse_args(argv)
    if args.out and Path(args.out).exists():
        raise SystemExit(f"{args.out}: exists; give a new file name")
    if not args.track and not args.load:
        ap.error("give --track (run the sweeps) or --load (print an earlier run's tables)")
    profiles = args.profiles.split(",")
    for t in args.track:  # before any sweep runs
        if t.startswith("gen:") and not t[4:].isdigit():
            ap.error(f"--track {t}: expected gen:SEED with SEED a whole number >= 0")
    data: dict = {}
    for f in args.load:
        for t, per in json.loads(Path(f).read_text())["tracks"].items():
            data.setdefault(t, {}).update(per)
    tmp = Path(tempfile.mkdtemp(prefix="diffveh-gen-"))
    for t in args.track:
        path, name = track_spec(t, tmp)
        data[name] = {}
        for p in profiles:
            data[name][p] = run_track(path, p, args.shares, args.seeds, args.law)
            print(f"{name}, {p}: done", file=sys.stderr, flush=True)
    print("| track | profile | P(valid) per share | best share | its lap [s] | seed spread [s] |")
    print("|---|---|---|---|---|---|")
    for name, per in data.items():
        for p in profiles:
            setups = per[p]
            best = min(setups, key=lambda st: st["rank_cost_mean"])
            laps = [r["lap_time_s"] for r in best["laps"] if r["valid"]]
            spread = f"{statistics.stdev(laps):.3f}" if len(laps) > 1 else "-"
            lap = f"{best['lap_time_mean_s']:.3f}" if best["lap_time_mean_s"] else "-"
            pv = " ".join(f"{st['p_valid']:.2f}" for st in setups)
            where = f"{best['roll_front_share']:.2f}" if best["p_valid"] > 0 else "none valid"
            print(f"| {name} | {p} | {pv} | {where} | {lap} | {spread} |")
    if args.out:
        meta = {"shares": args.shares, "seeds": args.seeds, "law": args.law}
        Path(args.out).write_text(json.dumps({**meta, "tracks": data}, indent=1))
    tracks = list(data)
    shares = [st["roll_front_share"] for st in data[tracks[0]][profiles[0]]]
    excess = {  # [%] (profile, track) -> share -> excess of the ranking cost over the best
        (p, t): _excess({st["roll_front_share"]: st["rank_cost_mean"] for st in data[t][p]})
        for p in profiles
        for t in tracks
    }
    print("\n| profile | best share per track | robust share (mean excess over tracks) |")
    print("|---|---|---|")
    for p in profiles:
        per = " ".join(
            f"{min(excess[p, t], key=excess[p, t].get):.2f}"
            if any(st["p_valid"] > 0 for st in data[t][p])
            else "-"
            for t in tracks
        )
        mean = {s: statistics.mean(excess[p, t][s] for t in tracks) for s in shares}
        rob = min(mean, key=mean.get)
        print(f"| {p} | {per} | {rob:.2f} ({mean[rob]:.2f} %) |")
    mean = {s: statistics.mean(excess[p, t][s] for p in profiles for t in tracks) for s in shares}
    rob = min(mean, key=mean.get)
    worst = {p: max(excess[p, t][rob] for t in tracks) for p in profiles}
    print(
        f"\none setup for every profile: share {rob:.2f} (mean excess {mean[rob]:.2f} %; worst per "
        f"profile: {', '.join(f'{p} {w:.2f} %' for p, w in worst.items())})"
    )
    by_cost = by_lap = n_lap = 0
    for t in tracks:
        for i in range(len(shares)):
            sts = [data[t][p][i] for p in profiles]
            by_cost += all(
                a["rank_cost_mean"] < b["rank_cost_mean"] for a, b in itertools.pairwise(sts)
            )
            if all(st["p_valid"] == 1.0 for st in sts):
                n_lap += 1
                by_lap += all(
                    a["lap_time_mean_s"] < b["lap_time_mean_s"] for a, b in itertools.pairwise(sts)
                )
    n = len(tracks) * len(shares)
    print(
        f"ranking {' < '.join(profiles)}: by mean ranking cost on {by_cost} of {n} setups; "
        f"by mean lap time on {by_lap} of the {n_lap} setups where every lap is valid"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
