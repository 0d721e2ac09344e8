"""The ``diffveh`` command line.

The entry point sets float64 (``jax_enable_x64``) before any computation, as the library itself
never does. Errors in user input (files, names, values) print one ``diffveh: error:`` line and
exit with status 2; there is no traceback for them.
"""

from __future__ import annotations

import argparse
import json
import sys

from diffveh import track_io


class UserError(Exception):
    """A problem with the user's input, reported as one line."""


def _speed_limits(args):
    from diffveh import speed_profile as sp

    limits = sp.SpeedProfileParams(
        a_lat_max=args.a_lat_max,
        a_brake_max=args.a_brake_max,
        a_drive_max=args.a_drive_max,
        v_max=args.v_max,
    )
    return sp.validate(limits, where="command line")


def _add_speed_limit_args(p: argparse.ArgumentParser) -> None:
    from diffveh.speed_profile import SpeedProfileParams

    d = SpeedProfileParams()
    p.add_argument("--a-lat-max", type=float, default=d.a_lat_max, help="[m/s^2] lateral limit")
    p.add_argument("--a-brake-max", type=float, default=d.a_brake_max, help="[m/s^2] braking")
    p.add_argument("--a-drive-max", type=float, default=d.a_drive_max, help="[m/s^2] drive")
    p.add_argument("--v-max", type=float, default=d.v_max, help="[m/s] top speed")


def track_summary(name: str, raw: track_io.RawTrack) -> dict:
    """Listing row of a track file: closed polygon length, point count, full-width range."""
    from diffveh.track import polygon_length

    width = raw.w_left + raw.w_right  # full track width at each point
    return {
        "name": name,
        "length_m": round(polygon_length(raw.xy), 2),
        "n_points": len(raw.xy),
        "width_min_m": round(float(width.min()), 3),
        "width_max_m": round(float(width.max()), 3),
        "has_widths": raw.has_widths,
    }


def cmd_tracks(args) -> int:
    rows = []
    for name, path in track_io.shipped_tracks().items():
        rows.append(track_summary(name, track_io.read_track_csv(path)))
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"{'name':<14} {'length [m]':>10} {'points':>7} {'width min [m]':>14} {'max [m]':>8}")
    for r in rows:
        note = "" if r["has_widths"] else "  (default width)"
        print(
            f"{r['name']:<14} {r['length_m']:>10.1f} {r['n_points']:>7d} "
            f"{r['width_min_m']:>14.2f} {r['width_max_m']:>8.2f}{note}"
        )
    print(f"{len(rows)} tracks; any other CSV file can be given by its path.")
    return 0


def cmd_track_plot(args) -> int:
    from diffveh import plot_track
    from diffveh import speed_profile as sp
    from diffveh.output import save_figure
    from diffveh.track import TrackConfig

    limits = _speed_limits(args)
    cfg = TrackConfig(ds_m=args.ds, smoothing_wavelength_m=args.smoothing_wavelength)
    if not args.out.lower().endswith((".png", ".pdf", ".svg")):
        raise UserError(f"--out {args.out}: expected a .png, .pdf or .svg file name")
    track, raw = track_io.load_track(args.track, cfg)
    v = sp.speed_profile(track, limits)
    fig = plot_track.track_figure(track, raw, limits, v)
    written = save_figure(fig, args.out)
    print(
        f"{raw.name}: length {float(track.length):.1f} m, {track.n_points} samples, "
        f"profile lap time {float(sp.profile_lap_time(track, v)):.2f} s"
    )
    print(f"wrote {written}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="diffveh", description="Differentiable vehicle-handling lap simulator (JAX)."
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("tracks", help="list the shipped tracks")
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.set_defaults(func=cmd_tracks)

    p = sub.add_parser("track-plot", help="plot a track, its curvature and reference speed")
    p.add_argument("track", help="shipped track name or CSV path")
    p.add_argument("--out", required=True, help="output figure (.png/.pdf/.svg); never overwritten")
    p.add_argument("--ds", type=float, default=1.0, help="[m] resampling spacing")
    p.add_argument("--smoothing-wavelength", type=float, default=15.0, help="[m] smoothing cut-off")
    _add_speed_limit_args(p)
    p.set_defaults(func=cmd_track_plot)

    for register in _extra_commands():
        register(sub)
    return parser


def _extra_commands():
    """Sub-command modules that register themselves (``register(subparsers)``)."""
    registers = []
    try:
        from diffveh import cli_steady

        registers.append(cli_steady.register)
    except ImportError:
        pass
    return registers


def main(argv=None) -> int:
    """Run the command line; returns the exit status."""
    import jax

    jax.config.update("jax_enable_x64", True)
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (UserError, ValueError, FileNotFoundError, FileExistsError) as err:
        print(f"diffveh: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("diffveh: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
