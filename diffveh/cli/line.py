"""``diffveh line``: a racing line inside the track width, written as a track file.

Registered into the main command line by ``diffveh.cli`` through :func:`register`::

    diffveh line --track Norisring --vehicle default --method mintime --out line.csv --json

The line (:mod:`diffveh.driving.racing_line`) is written as a track CSV in the project's
format (``x_m, y_m, w_tr_right_m, w_tr_left_m``): its points are the centreline of the new
track and its widths what is left to each edge (measured along the centreline's normal; read
along the line's normal they are narrower by the cosine of the heading difference, never
wider), so
``diffveh qss --track line.csv`` or ``diffveh lap --track line.csv`` drive it. Bad input,
including an ``--out`` or ``--plot`` that cannot be written, is a one-line ``ValueError``
before any computation; outputs go to new files only (a free name beside an existing one).
``--json`` is strict JSON.
"""

from __future__ import annotations

import sys
import time

__all__ = ["register", "run_line"]


def register(subparsers) -> None:
    """Add the ``line`` sub-command to an argparse subparsers object.

    Example:
        >>> import argparse
        >>> parser = argparse.ArgumentParser(prog="diffveh")
        >>> register(parser.add_subparsers(dest="command"))
        >>> args = parser.parse_args(["line", "--track", "Monza", "--out", "l.csv"])
        >>> args.method, args.margin, args.car_width, args.func.__name__
        ('mintime', 0.0, 2.0, 'run_line')
    """
    from diffveh.cli.envelope import _common
    from diffveh.cli.opt import add_close_arg
    from diffveh.driving.racing_line import METHODS, LineConfig

    d = LineConfig()
    p = subparsers.add_parser(
        "line",
        help="a minimum-time or minimum-curvature racing line inside the track width",
        description=(
            "Optimise the lateral offset of the line from the centreline, inside the track "
            "less half the car's width and a margin: the QSS lap time on the car's g-g-v "
            "envelope (mintime) or the line's bending energy (mincurv), by L-BFGS through "
            "the differentiable geometry and speed profile. Writes the line as a track file."
        ),
    )
    p.add_argument("--track", required=True, help="shipped track name or CSV path")
    add_close_arg(p)
    _common(p)
    p.add_argument("--method", default=d.method, choices=METHODS, help="default mintime")
    p.add_argument(
        "--margin",
        type=float,
        default=d.margin_m,
        help=f"[m] kept between the car's side and each edge (default {d.margin_m:g})",
    )
    p.add_argument(
        "--car-width",
        type=float,
        default=d.car_width_m,
        help=f"[m] width kept clear around the line (default {d.car_width_m:g})",
    )
    p.add_argument(
        "--aggression",
        type=float,
        default=d.aggression,
        help="fraction of the envelope for the lap times and the mintime line (default 1.0)",
    )
    p.add_argument(
        "--iterations",
        type=int,
        default=d.iterations,
        help=f"L-BFGS iterations per stage (default {d.iterations})",
    )
    p.add_argument("--out", required=True, help="new track CSV of the line")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE", help="write the line on the track (.png/.pdf/.svg)")
    p.set_defaults(func=run_line)


def line_points(line, track):
    """(xy (M, 2), w_right, w_left) [m]: the line's points and the room to each edge of
    ``track`` (along the centreline's normal)."""
    import numpy as np

    x, y, n = (np.asarray(a, dtype=float) for a in (line.x, line.y, line.offset))
    w_right = np.asarray(track.w_right, dtype=float) + n
    w_left = np.asarray(track.w_left, dtype=float) - n
    return np.stack([x, y], axis=1), w_right, w_left


def line_csv(line, track) -> str:
    """The line as a track file: its points and the room left to each edge."""
    xy, w_right, w_left = line_points(line, track)
    x, y = xy[:, 0], xy[:, 1]
    rows = ["# x_m,y_m,w_tr_right_m,w_tr_left_m"]
    rows += [
        f"{a:.6f},{b:.6f},{c:.6f},{d:.6f}" for a, b, c, d in zip(x, y, w_right, w_left, strict=True)
    ]
    return "\n".join(rows) + "\n"


def run_line(args) -> int:
    """Handler of ``diffveh line`` (returns the exit status)."""
    from diffveh.cli.envelope import _check_plot, _envelope, _finish, _save_plot
    from diffveh.driving import racing_line
    from diffveh.io import track_io
    from diffveh.io.output import check_output_file, write_new_text

    config = racing_line.LineConfig(
        method=args.method,
        margin_m=args.margin,
        car_width_m=args.car_width,
        aggression=args.aggression,
        iterations=args.iterations,
    )  # ValueError naming the field for an out-of-range value
    check_output_file(args.out, "--out", (".csv",))
    _check_plot(args.plot)
    track, raw = track_io.load_track(args.track, close=args.close)
    racing_line.bounds(track, config)  # the car fits everywhere, before the envelope
    print(f"line: {raw.name}, {args.vehicle}, {args.method} ...", file=sys.stderr, flush=True)
    start = time.perf_counter()
    _, env = _envelope(args)
    line = racing_line.optimise_line(track, env, config)
    elapsed = time.perf_counter() - start
    out = write_new_text(args.out, line_csv(line, track))
    t_line, t_centre = float(line.lap_time), float(line.centreline_lap_time)
    result = {
        "track": raw.name,
        "vehicle": str(args.vehicle),
        "method": args.method,
        "aggression": args.aggression,
        "margin_m": args.margin,
        "car_width_m": args.car_width,
        "lap_time_s": round(t_line, 4),
        "centreline_lap_time_s": round(t_centre, 4),
        "gain_pct": round(100.0 * (1.0 - t_line / t_centre), 3),
        "min_margin_m": round(float(line.min_margin), 4),
        "line_length_m": round(float(line.ds.sum()), 2),
        "iterations": args.iterations,
        "wall_time_s": round(elapsed, 2),
        "out": str(out),
    }
    write_error = None
    if args.plot:
        from diffveh.plot import track as plot_track

        title = f"{args.method} line, {raw.name}, {args.vehicle}"
        write_error = _save_plot(
            result, lambda: plot_track.line_figure(track, line, title), args.plot
        )

    def text():
        print(
            f"{raw.name}: {args.method} line {result['lap_time_s']} s (QSS at aggression "
            f"{args.aggression:g}), centreline {result['centreline_lap_time_s']} s, gain "
            f"{result['gain_pct']} %, smallest margin {result['min_margin_m']} m"
        )
        print(f"wrote {result['out']}")
        if "plot" in result:
            print(f"wrote {result['plot']}")

    return _finish(result, args.json, text, write_error)


#: [m] how far a point of a ``--line`` file may lie beyond an edge of ``--track`` (the loader's
#: smoothing moves a line that touches an edge by a few centimetres).
LINE_EDGE_TOLERANCE_M = 0.1


def add_line_arg(p) -> None:
    """``--line FILE|auto`` (``diffveh lap``)."""
    p.add_argument(
        "--line",
        metavar="FILE|auto",
        help="drive a racing line instead of the centreline: a track file written by "
        "diffveh line, or auto (the car's minimum-time line, computed first, ~20 s); the "
        "track's edges stay the limits (the line's file carries the room to each of them)",
    )


def line_track(spec: str, track, raw, car, aggression: float = 1.0):
    """(track, raw) of the line ``spec`` (``"auto"`` or a file) on ``track``: the line as the
    reference path with the room to ``track``'s edges as its widths. A file whose points leave
    ``track`` by more than :data:`LINE_EDGE_TOLERANCE_M` is refused (``ValueError``)."""
    import dataclasses

    import jax
    import jax.numpy as jnp
    import numpy as np

    from diffveh.driving import centreline, racing_line
    from diffveh.driving.track import interpolate, to_track
    from diffveh.io import track_io

    if spec == "auto":
        from diffveh.model import envelope

        print("line: the minimum-time line (~20 s) ...", file=sys.stderr, flush=True)
        config = racing_line.LineConfig(aggression=aggression)
        racing_line.bounds(track, config)
        line = racing_line.optimise_line(track, env=envelope.cached_envelope(car), config=config)
        xy, w_right, w_left = line_points(line, track)
        processed = centreline.process(xy, w_right, w_left, correct_widths=True)
        return processed, dataclasses.replace(raw, name=f"{raw.name} (mintime line)")
    processed, line_raw = track_io.load_track(spec)
    s, n = jax.jit(to_track)(track, jnp.asarray(line_raw.xy[:, 0]), jnp.asarray(line_raw.xy[:, 1]))
    edges = jax.jit(interpolate)(track, s)
    beyond = np.maximum(np.asarray(n - edges.w_left), np.asarray(-n - edges.w_right))
    k = int(np.argmax(beyond))
    if beyond[k] > LINE_EDGE_TOLERANCE_M:
        raise ValueError(
            f"--line {spec}: point {k + 1} lies {beyond[k]:.2f} m beyond an edge of "
            f"{raw.name} (at s = {float(s[k]):.0f} m); expected a line inside the track "
            "(diffveh line writes one)"
        )
    return processed, dataclasses.replace(line_raw, name=f"{raw.name} (line {line_raw.name})")
