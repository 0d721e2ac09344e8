"""The ``diffveh`` command line.

The entry point sets float64 (``jax_enable_x64``) before any computation, as the library itself
never does. Errors in user input (files, names, values) print one ``diffveh: error:`` line and
exit with status 2; there is no traceback for them.
"""

from __future__ import annotations

import argparse
import json
import sys

from diffveh.io import track_io


class UserError(Exception):
    """A problem with the user's input, reported as one line."""


def track_summary(name: str, raw: track_io.RawTrack) -> dict:
    """Listing row of a track file: closed polygon length, point count, full-width range."""
    from diffveh.driving.centreline import polygon_length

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
    from diffveh.cli.opt import limits_from_args
    from diffveh.driving import speed_profile as sp
    from diffveh.driving.track import TrackConfig
    from diffveh.io import output
    from diffveh.io.output import check_output_file, save_figure
    from diffveh.plot import track as plot_track

    check_output_file(args.out, "--out", output.FIGURE_SUFFIXES)
    limits = limits_from_args(args)
    cfg = TrackConfig(ds_m=args.ds, smoothing_wavelength_m=args.smoothing_wavelength)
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
    from diffveh.cli.opt import add_limit_args

    parser = _Parser(
        prog="diffveh", description="Differentiable vehicle-handling lap simulator (JAX)."
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("tracks", help="list the shipped tracks")
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.set_defaults(func=cmd_tracks)

    p = sub.add_parser("track-plot", help="plot a track, its curvature and reference speed")
    p.add_argument("track", help="shipped track name or CSV path")
    p.add_argument("--out", required=True, help="output figure (.png/.pdf/.svg); never overwritten")
    p.add_argument("--ds", type=float, default=1.0, help="[m] resampling spacing")
    p.add_argument("--smoothing-wavelength", type=float, default=15.0, help="[m] smoothing cut-off")
    add_limit_args(p)
    p.set_defaults(func=cmd_track_plot)

    for register in _extra_commands():
        register(sub)
    return parser


def _extra_commands():
    """Sub-command modules that register themselves (``register(subparsers)``)."""
    from diffveh.cli import envelope as cli_envelope
    from diffveh.cli import lap as cli_lap
    from diffveh.cli import manoeuvre as cli_manoeuvre
    from diffveh.cli import opt as cli_opt
    from diffveh.cli import steady as cli_steady

    return [
        cli_lap.register,
        cli_steady.register,
        cli_envelope.register,
        cli_opt.register,
        cli_manoeuvre.register,
    ]


def main(argv=None) -> int:
    """Run the command line; returns the exit status."""
    # the XLA flags (an entry point may set them, the library never does); they only take
    # effect if no JAX computation has run yet in this process
    import os

    from diffveh.numerics import xla

    parser = build_parser()  # parsing runs no JAX computation
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:  # --help (0) or a usage error (2, already one line)
        return int(exit_.code or 0)
    xla.configure()
    if argv is None:
        # the command line itself (in-process callers keep their own environment and JAX
        # settings): a batch of laps gets one host device per core, and compiled programs are
        # kept between runs (DIFFVEH_CACHE_DIR=off turns that off)
        if getattr(args, "batched", False):
            xla.host_devices(os.cpu_count() or 1)
        xla.enable_cache()
    import jax

    jax.config.update("jax_enable_x64", True)
    from diffveh.cli.interrupt import watchdog

    with watchdog():
        try:
            return int(args.func(args) or 0)
        except (UserError, ValueError, OSError) as err:  # OSError: FileNotFound, Permission...
            print(f"diffveh: error: {_one_line(err)}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print("diffveh: interrupted", file=sys.stderr)
            return 130


def console_main() -> None:
    """The ``diffveh`` command: :func:`main`, then exit with its status.

    After an interrupt (status 130) the process ends at once, once its output is flushed:
    the normal interpreter shutdown can race XLA's compiler threads that the interrupt left
    running (a segmentation fault at exit, seen when Ctrl-C hit a compilation).
    """
    import os

    rc = main()
    if rc == 130:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(130)
    sys.exit(rc)


def _one_line(err: Exception) -> str:
    """The error's message on one line (an OSError without one: its strerror and file)."""
    text = str(err)
    if isinstance(err, OSError) and err.filename and str(err.filename) not in text:
        text = f"{err.filename}: {err.strerror or text}"
    return " ".join(text.split())


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one ``diffveh: error:`` line (exit status 2)."""

    def error(self, message):
        hint = f" (see {self.prog} --help)"
        self.exit(2, f"diffveh: error: {' '.join(message.split())}{hint}\n")


if __name__ == "__main__":
    console_main()
