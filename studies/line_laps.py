"""The limit driver on each circuit's minimum-time line (docs/racing_line.md).

For each track, as a user runs it: ``diffveh line --track T --out DIR/T.csv --json`` (the
car's minimum-time line, its QSS lap and the centreline's), then ``diffveh lap --track T
--line DIR/T.csv --driver limit --aggression A --json`` (the closed loop on the line, the
track's edges as the limits). Prints one row per track: the centreline's and the line's QSS
lap, the closed-loop lap, its verdict and its gap to the line's QSS. Tracks: shipped names,
CSV paths (an unseen circuit) or ``gen:SEED`` (studies/generated_tracks.py).

    python studies/line_laps.py --track all --track path/to/Unseen.csv --track gen:1
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from diffveh.io import track_io
from studies.generated_tracks import track_spec


def _cli(*argv: str) -> dict:
    cmd = [sys.executable, "-m", "diffveh.cli", *argv, "--json"]
    out = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if out.returncode not in (0, 1):  # 1: an invalid lap, still a result
        raise RuntimeError(f"{' '.join(cmd)}: exit {out.returncode}\n{out.stderr[-2000:]}")
    return json.loads(out.stdout)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--track", action="append", default=[], help="name, CSV, gen:SEED or all")
    ap.add_argument("--vehicle", default="default")
    ap.add_argument("--aggression", default="1.0")
    ap.add_argument("--margin", default="0")
    args = ap.parse_args(argv)
    tracks = []
    for t in args.track or ["all"]:
        tracks += sorted(track_io.shipped_tracks()) if t == "all" else [t]
    for t in tracks:  # a malformed gen: refused before any computation
        if t.startswith("gen:") and not t[4:].isdigit():
            ap.error(f"--track {t}: expected gen:SEED with SEED a whole number >= 0")
    tmp = Path(tempfile.mkdtemp(prefix="diffveh-lines-"))
    print("| track | centreline QSS [s] | line QSS [s] | gain | closed loop [s] | verdict | gap |")
    print("|---|---|---|---|---|---|---|")
    n_valid, n_within = 0, 0
    for t in tracks:
        path, name = track_spec(t, tmp)
        out = tmp / f"{name}.csv"
        common = ["--vehicle", args.vehicle, "--aggression", args.aggression]
        line = _cli("line", "--track", path, "--out", str(out), "--margin", args.margin, *common)
        lap = _cli("lap", "--track", path, "--line", line["out"], "--driver", "limit", *common)
        gap = 100.0 * (lap["lap_time_s"] / line["lap_time_s"] - 1.0)
        valid = lap["verdict"] == "valid"
        n_valid += valid
        n_within += valid and gap <= 2.5
        print(
            f"| {name} | {line['centreline_lap_time_s']:.3f} | {line['lap_time_s']:.3f} | "
            f"{line['gain_pct']:.1f} % | {lap['lap_time_s']:.3f} | {lap['verdict']} | "
            f"{gap:+.2f} % |",
            flush=True,
        )
    print(
        f"\nvalid: {n_valid} of {len(tracks)}; valid and within 2.5 % of the line's QSS: {n_within}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
