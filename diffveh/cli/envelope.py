"""``diffveh envelope`` and ``diffveh qss``: the car's g-g-v envelope and its QSS lap.

Registered into the main command line by ``diffveh.cli`` through :func:`register`::

    diffveh envelope --vehicle default --json --plot ggv.png
    diffveh qss --track Monza --vehicle default --aggression 0.95 --json

``envelope`` prints the limits at each grid speed (:mod:`diffveh.model.envelope`); ``qss`` the
quasi-steady-state lap time of a track driven on the car's envelope
(:func:`diffveh.driving.speed_profile.envelope_profile`). Bad input, including a ``--plot``
that cannot be written, is a one-line ``ValueError`` before any computation (exit status 2 via
``diffveh.cli``); figures go to new files only, and if one cannot be written after all, the
results are printed first. ``--json`` is strict JSON (non-finite values are ``null`` and listed
under ``"null_values"``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

__all__ = ["register", "run_envelope", "run_qss"]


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
    from diffveh.cli.opt import add_close_arg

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
    add_close_arg(p)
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
    """Refuse, before any computation, a ``--plot`` that cannot be written (``ValueError``)."""
    from diffveh.io.output import FIGURE_SUFFIXES, check_output_file

    if path is not None:
        check_output_file(path, "--plot", FIGURE_SUFFIXES)


def _save_plot(result: dict, make_figure, path) -> OSError | None:
    """Write the figure to ``path`` (its name under ``result["plot"]``); a write failure is
    returned (and noted under ``result["plot_error"]``) so that the results are printed first."""
    from diffveh.io.output import save_figure

    try:
        result["plot"] = str(save_figure(make_figure(), path))
    except OSError as err:
        result["plot_error"] = str(err)
        return err
    return None


def _finish(result: dict, as_json: bool, print_text, write_error) -> int:
    from diffveh.io.output import dumps

    if as_json:
        print(dumps(result))
    else:
        print_text()
    if write_error is not None:
        raise ValueError(f"--plot: {write_error}")
    return 0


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
        # non-finite values stay (strict JSON output: null, listed under null_values)
        out.append(round(x, digits) if math.isfinite(x) else x)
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
    write_error = None
    if args.plot:
        from diffveh.plot import envelope as plot_envelope

        title = f"g-g-v envelope of {args.vehicle}"
        write_error = _save_plot(
            result, lambda: plot_envelope.envelope_figure(env, title), args.plot
        )

    def text():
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
        if "plot" in result:
            print(f"wrote {result['plot']}")

    return _finish(result, args.json, text, write_error)


def run_qss(args) -> int:
    """Handler of ``diffveh qss`` (returns the exit status)."""
    from diffveh.driving import driver as drv
    from diffveh.driving import speed_profile as sp
    from diffveh.io import track_io

    lo, hi = drv.BOUNDS["aggression"]
    if not lo <= args.aggression <= hi:  # also refuses nan and inf
        raise ValueError(f"--aggression {args.aggression}: expected a fraction in [{lo}, {hi}]")
    _check_plot(args.plot)  # before the track is read and the envelope computed
    track, raw = track_io.load_track(args.track, close=args.close)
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
    write_error = None
    if args.plot:
        from diffveh.plot import envelope as plot_envelope

        title = f"QSS profile, {raw.name}, {args.vehicle}, aggression {args.aggression:g}"
        write_error = _save_plot(
            result, lambda: plot_envelope.qss_figure(track, v, title), args.plot
        )

    def text():
        print(
            f"{raw.name}: QSS lap {result['lap_time_s']} s on {args.vehicle} at aggression "
            f"{args.aggression:g} (speed {result['min_speed_mps']}-{result['max_speed_mps']} m/s)"
        )
        if "plot" in result:
            print(f"wrote {result['plot']}")

    return _finish(result, args.json, text, write_error)
