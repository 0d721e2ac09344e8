"""The ``diffveh`` command line.

The entry point sets float64 (``jax_enable_x64``) before any computation, as the library itself
never does. Errors in user input (files, names, values) print one ``diffveh: error:`` line and
exit with status 2; there is no traceback for them.
"""

from __future__ import annotations

import argparse
import json
import signal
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
    track, raw = track_io.load_track(args.track, cfg, close=args.close)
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
    from diffveh.cli.opt import add_close_arg, add_limit_args

    parser = _Parser(
        prog="diffveh", description="Differentiable vehicle-handling lap simulator (JAX)."
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("tracks", help="list the shipped tracks")
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.set_defaults(func=cmd_tracks)

    p = sub.add_parser("track-plot", help="plot a track, its curvature and reference speed")
    p.add_argument("track", help="shipped track name or CSV path")
    add_close_arg(p)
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
    from diffveh.cli import line as cli_line
    from diffveh.cli import manoeuvre as cli_manoeuvre
    from diffveh.cli import opt as cli_opt
    from diffveh.cli import steady as cli_steady

    return [
        cli_lap.register,
        cli_steady.register,
        cli_envelope.register,
        cli_line.register,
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
    try:  # before XLA starts: an unknown flag would end the process with a fatal log line
        xla.check_flags()
    except ValueError as err:
        print(f"diffveh: error: {_one_line(err)}", file=sys.stderr)
        return 2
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
    stdout = sys.stdout
    guard = sys.stdout = _PipeGuard(stdout)
    try:
        rc = _run(args)
    finally:
        sys.stdout = stdout
    # the reader of our output went away (``diffveh tracks | head -n 1``): what was to be
    # written to files was written; exit as a process SIGPIPE ended, quietly
    return 128 + signal.SIGPIPE if guard.broken and rc == 0 else rc


def _run(args) -> int:
    """The command of ``args`` inside the interrupt watchdog; its exit status."""
    from diffveh.cli import interrupt

    with interrupt.watchdog():
        try:
            rc = int(args.func(args) or 0)
            # a command that kept its partial result after an interrupt returns 130; the
            # status is the signal's (143 for SIGTERM, 129 for SIGHUP)
            return interrupt.exit_status() if rc == 130 else rc
        except (UserError, ValueError, OSError) as err:  # OSError: FileNotFound, Permission...
            print(f"diffveh: error: {_one_line(err)}", file=sys.stderr)
            return 2
        except KeyboardInterrupt as err:
            name = getattr(err, "signum", None)
            why = "" if name in (None, signal.SIGINT) else f" ({signal.Signals(name).name})"
            print(f"diffveh: interrupted{why}", file=sys.stderr)
            return interrupt.exit_status(err)


def console_main() -> None:
    """The ``diffveh`` command: :func:`main`, then exit with its status.

    After an interrupt (status 130; 143 / 129 for SIGTERM / SIGHUP) the process ends at once,
    once its output is flushed:
    the normal interpreter shutdown can race XLA's compiler threads that the interrupt left
    running (a segmentation fault at exit, seen when Ctrl-C hit a compilation).
    """
    import os

    from diffveh.cli.interrupt import SIGNALS

    rc = main()
    if rc in {128 + sig for sig in SIGNALS}:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(rc)
    sys.exit(rc)


class _PipeGuard:
    """``sys.stdout`` that outlives its reader: after a broken pipe (the reader closed it:
    ``| head``, ``| true``) further output is dropped instead of raising, so a command still
    writes its files and ends normally; ``broken`` says it happened."""

    def __init__(self, stream):
        self._stream = stream
        self.broken = False

    def write(self, text: str) -> int:
        if not self.broken:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._broke()
        return len(text)

    def flush(self) -> None:
        if not self.broken:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._broke()

    def _broke(self) -> None:
        self.broken = True
        # what is still buffered goes nowhere, and so does the interpreter's flush at exit
        import os

        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, self._stream.fileno())
            os.close(devnull)
        except (OSError, ValueError, AttributeError):
            pass

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _one_line(err: Exception) -> str:
    """The error's message on one line (an OSError without one: its strerror and file)."""
    text = str(err)
    if isinstance(err, OSError) and err.filename and str(err.filename) not in text:
        text = f"{err.filename}: {err.strerror or text}"
    return " ".join(text.split())


class _StoreOnce(argparse._StoreAction):
    """A single-value option given twice (``--track Monza --track windsor_f463``) is refused,
    where argparse would silently keep the last."""

    def __call__(self, parser, namespace, values, option_string=None):
        given = namespace.__dict__.setdefault("_given_once", set())
        if self.dest in given:
            names = "/".join(self.option_strings)
            parser.error(f"{names} given more than once; give it once")
        given.add(self.dest)
        super().__call__(parser, namespace, values, option_string)


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one ``diffveh: error:`` line (exit status 2), and
    single-value options refused when repeated (:class:`_StoreOnce`)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.register("action", None, _StoreOnce)
        self.register("action", "store", _StoreOnce)

    def parse_args(self, args=None, namespace=None):
        parsed = super().parse_args(args, namespace)
        parsed.__dict__.pop("_given_once", None)
        return parsed

    def error(self, message):
        hint = f" (see {self.prog} --help)"
        self.exit(2, f"diffveh: error: {' '.join(message.split())}{hint}\n")


if __name__ == "__main__":
    console_main()
