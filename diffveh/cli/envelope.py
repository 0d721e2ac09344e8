"""``diffveh envelope`` and ``diffveh qss``: the car's g-g-v envelope and its QSS lap.

Registered into the main command line by ``diffveh.cli`` through :func:`register`::

    diffveh envelope --vehicle default --json --plot ggv.png
    diffveh qss --track Monza --vehicle default --aggression 0.95 --json

``envelope`` prints the limits at each grid speed (:mod:`diffveh.model.envelope`); ``qss`` the
quasi-steady-state lap time of a track driven on the car's envelope
(:func:`diffveh.driving.speed_profile.envelope_profile`). Bad input is a one-line ``ValueError``
(exit status 2 via ``diffveh.cli``); figures go to new files only.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

__all__ = ["register", "run_envelope", "run_qss"]

_FIGURES = (".png", ".pdf", ".svg")


def register(subparsers) -> None:
    """Add the ``envelope`` and ``qss`` sub-commands to an argparse subparsers object.

    Example:
        >>> import argparse
        >>> parser = argparse.ArgumentParser(prog="diffveh")
        >>> register(parser.add_subparsers(dest="command"))
        >>> args = parser.parse_args(["qss", "--track", "Monza"])
        >>> args.track, args.vehicle, args.aggression, args.func.__name__
        ('Monza', 'default', 1.0, 'run_qss')
    """
    p = subparsers.add_parser(
        "envelope",
        help="the car's g-g-v envelope (lateral, drive and braking limits against speed)",
        description=(
            "Quasi-steady limits of a car computed from its model: the largest lateral "
            "acceleration holding the speed, the largest drive and braking accelerations, "
            "and the combined boundary between them, on a grid of speeds."
        ),
    )
    _common(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE", help="write the g-g-v figure (.png/.pdf/.svg)")
    p.set_defaults(func=run_envelope)

    p = subparsers.add_parser(
        "qss",
        help="quasi-steady-state lap time of a track on the car's envelope",
        description=(
            "Backward (braking) and forward (drive) passes of the car's g-g-v envelope over "
            "the track: the lap the car could do at a fraction (aggression) of its limits."
        ),
    )
    p.add_argument("--track", required=True, help="shipped track name or CSV path")
    _common(p)
    p.add_argument(
        "--aggression",
        type=float,
        default=1.0,
        help="fraction of the envelope used, in [0.3, 1.1] (default 1.0)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE", help="write the speed profile (.png/.pdf/.svg)")
    p.set_defaults(func=run_qss)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--vehicle", default="default", help="preset name or vehicle .toml file")
    p.add_argument(
        "--wheel-split",
        default="equal",
        choices=("equal", "load"),
        help="drive/brake force per wheel of an axle: equal (open differential, this car) or "
        "in proportion to load (limited-slip, per-wheel ABS); default equal",
    )


def _check_plot(path):
    if path is not None and not str(path).lower().endswith(_FIGURES):
        raise ValueError(f"--plot {path}: expected a .png, .pdf or .svg file name")


def _envelope(args):
    from diffveh.io import params_io
    from diffveh.model import envelope

    car = params_io.get_vehicle(args.vehicle)
    cfg = envelope.EnvelopeConfig(wheel_split=args.wheel_split)
    return car, envelope.cached_envelope(car, cfg)


def _round(values, digits=4):
    out = []
    for x in values:
        x = float(x)
        out.append(round(x, digits) if math.isfinite(x) else None)
    return out


def run_envelope(args) -> int:
    """Handler of ``diffveh envelope`` (returns the exit status)."""
    _check_plot(args.plot)
    print(f"envelope: {args.vehicle} (compiling, ~15 s) ...", file=sys.stderr, flush=True)
    start = time.perf_counter()
    _, env = _envelope(args)
    elapsed = time.perf_counter() - start
    result = {
        "vehicle": str(args.vehicle),
        "wheel_split": args.wheel_split,
        "speeds_mps": _round(env.speeds, 3),
        "max_lateral_mps2": _round(env.max_lateral),
        "max_drive_mps2": _round(env.max_drive[:, 0]),
        "max_brake_mps2": _round(env.max_brake[:, 0]),
        "lateral_fractions": _round(env.fractions, 3),
        "combined_drive_mps2": [_round(row) for row in env.max_drive],
        "combined_brake_mps2": [_round(row) for row in env.max_brake],
        "wall_time_s": round(elapsed, 2),
    }
    if args.plot:
        from diffveh.io.output import save_figure
        from diffveh.plot import envelope as plot_envelope

        title = f"g-g-v envelope of {args.vehicle}"
        result["plot"] = str(save_figure(plot_envelope.envelope_figure(env, title), args.plot))
    if args.json:
        print(json.dumps(result, indent=2, allow_nan=False))
        return 0
    print(f"vehicle {args.vehicle} ({elapsed:.1f} s; wheel split {args.wheel_split})")
    print("  speed [m/s]  lateral [m/s^2]  drive [m/s^2]  braking [m/s^2]")
    for v, lat, drive, brake in zip(
        result["speeds_mps"],
        result["max_lateral_mps2"],
        result["max_drive_mps2"],
        result["max_brake_mps2"],
        strict=True,
    ):
        print(f"  {v:11.1f}  {lat:15.3f}  {drive:13.3f}  {brake:15.3f}")
    if args.plot:
        print(f"wrote {result['plot']}")
    return 0


def run_qss(args) -> int:
    """Handler of ``diffveh qss`` (returns the exit status)."""
    from diffveh.driving import driver as drv
    from diffveh.driving import speed_profile as sp
    from diffveh.io import track_io

    lo, hi = drv.BOUNDS["aggression"]
    if not lo <= args.aggression <= hi:
        raise ValueError(f"--aggression {args.aggression}: expected a fraction in [{lo}, {hi}]")
    _check_plot(args.plot)
    track, raw = track_io.load_track(args.track)
    print(f"qss: {raw.name}, {args.vehicle} ...", file=sys.stderr, flush=True)
    _, env = _envelope(args)
    v = sp.envelope_profile(track, env, args.aggression)
    result = {
        "track": raw.name,
        "vehicle": str(args.vehicle),
        "aggression": args.aggression,
        "wheel_split": args.wheel_split,
        "length_m": round(float(track.length), 2),
        "lap_time_s": round(float(sp.profile_lap_time(track, v)), 4),
        "max_speed_mps": round(float(v.max()), 3),
        "min_speed_mps": round(float(v.min()), 3),
    }
    if args.plot:
        from diffveh.io.output import save_figure
        from diffveh.plot import envelope as plot_envelope

        title = f"QSS profile, {raw.name}, {args.vehicle}, aggression {args.aggression:g}"
        result["plot"] = str(save_figure(plot_envelope.qss_figure(track, v, title), args.plot))
    if args.json:
        print(json.dumps(result, indent=2, allow_nan=False))
        return 0
    print(
        f"{raw.name}: QSS lap {result['lap_time_s']} s on {args.vehicle} at aggression "
        f"{args.aggression:g} (speed {result['min_speed_mps']}-{result['max_speed_mps']} m/s)"
    )
    if args.plot:
        print(f"wrote {result['plot']}")
    return 0
