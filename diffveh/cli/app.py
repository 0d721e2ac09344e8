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
from diffveh.numerics import integrate


class UserError(Exception):
    """A problem with the user's input, reported as one line."""


def _speed_limits(args):
    from diffveh.driving import speed_profile as sp

    limits = sp.SpeedProfileParams(
        a_lat_max=args.a_lat_max,
        a_brake_max=args.a_brake_max,
        a_drive_max=args.a_drive_max,
        v_max=args.v_max,
    )
    return sp.validate(limits, where="command line")


def _add_speed_limit_args(p: argparse.ArgumentParser) -> None:
    from diffveh.driving.speed_profile import SpeedProfileParams

    d = SpeedProfileParams()
    p.add_argument("--a-lat-max", type=float, default=d.a_lat_max, help="[m/s^2] lateral limit")
    p.add_argument("--a-brake-max", type=float, default=d.a_brake_max, help="[m/s^2] braking")
    p.add_argument("--a-drive-max", type=float, default=d.a_drive_max, help="[m/s^2] drive")
    p.add_argument("--v-max", type=float, default=d.v_max, help="[m/s] top speed")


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
    from diffveh.driving import speed_profile as sp
    from diffveh.driving.track import TrackConfig
    from diffveh.io.output import save_figure
    from diffveh.plot import track as plot_track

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


def load_car(args):
    """The vehicle of ``--vehicle`` (preset or TOML), with ``--roll-front-share`` applied."""
    from diffveh.io import params_io
    from diffveh.model import balance

    car = params_io.get_vehicle(args.vehicle)
    if args.roll_front_share is not None:
        car = balance.with_roll_front_share(car, args.roll_front_share)
    return car


def load_driver(args, car):
    """The driver of ``--driver`` (profile or TOML), ``--law`` and ``--driver-skill``."""
    from diffveh.io import driver_io

    if args.driver_skill is not None and not args.driver_skill > 0:
        raise UserError(f"--driver-skill {args.driver_skill}: expected a positive multiplier")
    from diffveh.cli.opt import apply_driver_options

    driver = driver_io.get_driver(args.driver, car, law=args.law, skill=args.driver_skill)
    return apply_driver_options(args, driver)


def driver_summary(args, drv) -> dict:
    """The driver's identity for a result file."""
    return {
        "driver": str(args.driver),
        "law": drv.law,
        "driver_skill": float(drv.multipliers.mass),
        "reaction_delay_s": float(drv.reaction_delay_s),
        "steer_lag_s": float(drv.steer_lag_s),
        "speed_law": drv.speed_law,
    }


def cmd_lap(args) -> int:
    import time
    from pathlib import Path

    import jax

    from diffveh.cli.progress import Phases
    from diffveh.driving import speed_profile as sp
    from diffveh.io import report
    from diffveh.io.output import save_figure, write_new_json, write_new_text
    from diffveh.model import vehicle
    from diffveh.sim import simulate

    car = load_car(args)
    drv, on_envelope = load_driver(args, car)
    limits = _speed_limits(args)
    if not (args.dt > 0 and args.dt <= 0.01):
        raise UserError(f"--dt {args.dt}: expected a time step in (0, 0.01] s")
    if not 1 <= args.jacking_iterations <= 50:
        raise UserError(f"--jacking-iterations {args.jacking_iterations}: expected 1..50")
    # every evaluation from zero jacking force (the thesis's form, docs/physics.md sec. 4)
    if args.cold_jacking:
        cfg = simulate.SimConfig(
            dt=args.dt,
            method=args.method,
            jacking_passes=None,
            vehicle=vehicle.VehicleConfig(n_jacking_iter=args.jacking_iterations),
        )
    else:
        cfg = simulate.SimConfig(
            dt=args.dt, method=args.method, jacking_passes=args.jacking_iterations
        )
    track, raw = track_io.load_track(args.track)
    phases = Phases("lap", 3 + bool(on_envelope) + bool(args.out or args.plot))
    if on_envelope:
        from diffveh.model import envelope

        phases.start(f"{args.vehicle}: g-g-v envelope (compiling, ~15 s)")
        limits = envelope.cached_envelope(car)
    n_steps = simulate.n_steps_for(track, cfg, limits, drv.aggression)
    v_ref = simulate.reference_speed(track, limits, drv.aggression)
    phases.start(
        f"{raw.name}: {float(track.length):.0f} m, up to {n_steps} steps of {args.dt * 1e3:g} ms "
        f"({args.method}); compiling"
    )
    t0 = time.perf_counter()
    compiled = simulate.compile_lap(car, drv, track, limits, cfg, n_steps)
    compile_s = time.perf_counter() - t0
    phases.start(f"compiled in {compile_s:.1f} s; simulating")
    t0 = time.perf_counter()
    res = jax.block_until_ready(compiled(car, drv, track, limits))
    run_s = time.perf_counter() - t0
    phases.start(f"simulated in {run_s:.2f} s")
    summary = {
        "track": raw.name,
        "length_m": round(float(track.length), 2),
        "vehicle": str(args.vehicle),
        **driver_summary(args, drv),
        "roll_front_share": round(float(vehicle_share(car)), 4),
        "speed_profile": "envelope" if on_envelope else "fixed limits",
        **({"aggression": float(drv.aggression)} if on_envelope else {}),
        **report.lap_summary(res),
        "profile_lap_time_s": round(float(sp.profile_lap_time(track, v_ref)), 4),
        "dt_s": args.dt,
        "method": args.method,
        "compile_s": round(compile_s, 3),
        "run_s": round(run_s, 4),
    }
    if args.out or args.plot:
        phases.start("writing")
    phases.close()
    if args.out:
        out = Path(args.out)
        summary["json_file"] = str(write_new_json(out / "lap.json", summary))
        summary["csv_file"] = str(write_new_text(out / "lap.csv", report.histories_csv(res)))
    if args.plot:
        from diffveh.plot import lap as plot_lap

        title = f"{raw.name}, {args.vehicle}, driver {args.driver} ({drv.law} law)"
        summary["plot_file"] = str(save_figure(plot_lap.lap_figure(res, track, title), args.plot))
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        status = "completed" if summary["completed"] else "NOT completed"
        print(
            f"{raw.name}: lap {summary['lap_time_s']} s ({status}; reference profile "
            f"{summary['profile_lap_time_s']} s), RMS offset {summary['rms_offset_m']:.3f} m, "
            f"peak {summary['max_abs_offset_m']:.3f} m, off track: {summary['off_track']}, "
            f"spun: {summary['spun']}"
        )
        for key in ("json_file", "csv_file", "plot_file"):
            if key in summary:
                print(f"wrote {summary[key]}")
    return 0


def vehicle_share(car):
    from diffveh.model import balance

    return balance.roll_front_share(car)


def _add_car_args(p: argparse.ArgumentParser) -> None:
    from diffveh.cli.opt import add_driver_args

    p.add_argument("--vehicle", default="default", help="preset name or TOML file")
    add_driver_args(p)
    p.add_argument(
        "--driver-skill",
        type=float,
        default=None,
        help="internal-model mass multiplier (default: the profile's, else 1.0)",
    )
    p.add_argument("--roll-front-share", type=float, default=None, help="front roll share")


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

    p = sub.add_parser("lap", help="simulate one lap with the driver model")
    p.add_argument("--track", required=True, help="shipped track name or CSV path")
    _add_car_args(p)
    p.add_argument("--dt", type=float, default=integrate.DEFAULT_DT, help="[s] time step")
    p.add_argument("--method", default=integrate.DEFAULT_METHOD, choices=["euler", "heun", "rk4"])
    p.add_argument(
        "--jacking-iterations",
        type=int,
        default=2,
        help="normal-load / jacking fixed-point passes per step, warm-started from the last "
        "step's loads (default 2: the same lap as 10 cold passes within 1 ms and 1 N)",
    )
    p.add_argument(
        "--cold-jacking",
        action="store_true",
        help="start every step's fixed point from zero jacking force (the thesis' form; "
        "use with --jacking-iterations 10)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--plot", help="figure file (.png/.pdf/.svg)")
    p.add_argument("--out", help="folder for lap.json and lap.csv (new files)")
    _add_speed_limit_args(p)
    p.set_defaults(func=cmd_lap)

    for register in _extra_commands():
        register(sub)
    return parser


def _extra_commands():
    """Sub-command modules that register themselves (``register(subparsers)``)."""
    from diffveh.cli import envelope as cli_envelope
    from diffveh.cli import manoeuvre as cli_manoeuvre
    from diffveh.cli import opt as cli_opt
    from diffveh.cli import steady as cli_steady

    return [cli_steady.register, cli_envelope.register, cli_opt.register, cli_manoeuvre.register]


def main(argv=None) -> int:
    """Run the command line; returns the exit status."""
    # the XLA flags (an entry point may set them, the library never does); they only take
    # effect if no JAX computation has run yet in this process
    from diffveh.numerics import xla

    xla.configure()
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
