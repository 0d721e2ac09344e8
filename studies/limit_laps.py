"""Closed-loop laps at the car's limit: the QSS lap time and the driver's lap on every circuit.

For each circuit: the car's QSS profile at the given aggression (``diffveh qss``) and the
closed-loop lap of a driver following it (``diffveh lap --aggression``), with the gap between
them, the flags and the largest offset. Several driver variants can be compared in one run
(each ``--variant`` is a comma-separated list of driver settings, e.g.
``speed_law=preview`` or ``slip_limit=3.0``); each is one batched computation per circuit.

Usage::

    python studies/limit_laps.py --out runs/limit-laps.json
    python studies/limit_laps.py --tracks Monza,windsor_f463 --variant speed_law=preview \\
        --variant slip_limit=3.0 --variant ""
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)


from diffveh.driving import driver as drv
from diffveh.driving import speed_profile as sp
from diffveh.io import presets, track_io
from diffveh.io.output import write_new_json
from diffveh.model import envelope
from diffveh.sim import simulate
from diffveh.sim.metrics import finite_or_none

CONFIG = simulate.SimConfig(dt=2e-3, method="euler", record_every=50)


def _variant(text: str) -> dict:
    out = {}
    for item in filter(None, (t.strip() for t in text.split(","))):
        key, _, value = item.partition("=")
        out[key] = value if key in ("speed_law", "law", "profile") else float(value)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tracks", default=",".join(track_io.shipped_tracks()))
    ap.add_argument("--vehicle", default="default")
    ap.add_argument("--aggression", type=float, default=1.0)
    ap.add_argument("--wheel-split", default="equal", choices=("equal", "load"))
    ap.add_argument(
        "--variant",
        action="append",
        default=None,
        help="driver settings, comma-separated (repeatable; default: the limit driver)",
    )
    ap.add_argument("--out", type=Path, default=None, help="new JSON file for the results")
    args = ap.parse_args(argv)
    if args.out is not None and args.out.exists():
        ap.error(f"--out {args.out}: exists; choose a new file")
    car = presets.get_preset(args.vehicle)
    env = envelope.cached_envelope(car, envelope.EnvelopeConfig(wheel_split=args.wheel_split))
    variants = [_variant(v) for v in (args.variant or ["profile=limit"])]
    drivers = []
    for v in variants:
        v = dict(v)
        profile = v.pop("profile", None)
        law = v.pop("law", None)
        speed_law = v.pop("speed_law", None)
        drivers.append(
            drv.make_driver(
                car, profile=profile, law=law, speed_law=speed_law, aggression=args.aggression, **v
            )
        )
    rows = []
    print(f"{'track':14s} {'variant':28s} {'QSS [s]':>8s} {'lap [s]':>8s} {'gap':>7s}  flags")
    for name in args.tracks.split(","):
        trk, _ = track_io.load_track(name)
        qss = float(sp.profile_lap_time(trk, sp.envelope_profile(trk, env, args.aggression)))
        t0 = time.perf_counter()
        for spec, d in zip(args.variant or ["profile=limit"], drivers, strict=True):
            n = simulate.n_steps_for(trk, CONFIG, env, args.aggression)
            res = jax.jit(simulate.lap_function(trk, CONFIG, n))(car, d, env)
            ok = (
                bool(res.summary.completed)
                and not bool(res.summary.off_track)
                and not bool(res.summary.spun)
            )
            lap = float(res.summary.lap_time)
            gap = 100.0 * (lap / qss - 1.0)
            flags = (
                ("on track" if ok else "")
                + (" not completed" if not bool(res.summary.completed) else "")
                + (
                    f" off track at {float(res.summary.off_track_s):.0f} m"
                    if bool(res.summary.off_track)
                    else ""
                )
                + (f" spun at {float(res.summary.spin_s):.0f} m" if bool(res.summary.spun) else "")
            )
            print(
                f"{name:14s} {spec or 'default':28s} {qss:8.2f} {lap:8.2f} {gap:+6.2f}%  "
                f"{flags.strip()}  max |n| {float(res.summary.max_abs_offset):.2f} m",
                flush=True,
            )
            rows.append(
                {
                    "track": name,
                    "variant": spec,
                    "aggression": args.aggression,
                    "qss_lap_time_s": qss,
                    "lap_time_s": lap if bool(res.summary.completed) else None,
                    "gap_percent": gap if bool(res.summary.completed) else None,
                    "completed": bool(res.summary.completed),
                    "off_track": bool(res.summary.off_track),
                    "spun": bool(res.summary.spun),
                    "max_abs_offset_m": finite_or_none(res.summary.max_abs_offset),
                    "rms_offset_m": finite_or_none(res.summary.rms_offset),
                }
            )
        print(f"  ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    if args.out is not None:
        write_new_json(
            args.out, {"vehicle": args.vehicle, "wheel_split": args.wheel_split, "laps": rows}
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
