"""``diffveh lap``: one lap of the driver model on a track, run in chunks (progress, Ctrl-C
keeps what is done), with its JSON summary, CSV histories and figure.

Every input is checked before anything is compiled: the files (track, vehicle, driver), the
numbers, the output paths (:func:`check_lap_outputs`) and the run's size
(:func:`diffveh.cli.progress.check_budget`).
"""

from __future__ import annotations

import argparse
import sys

from diffveh.cli import progress
from diffveh.io import track_io
from diffveh.numerics import integrate


def register(sub) -> None:
    """Add the ``lap`` sub-command to an argparse subparsers object."""
    from diffveh.cli.line import add_line_arg
    from diffveh.cli.opt import add_close_arg, add_limit_args

    p = sub.add_parser("lap", help="simulate one lap with the driver model")
    p.add_argument("--track", required=True, help="shipped track name or CSV path")
    add_close_arg(p)
    add_line_arg(p)
    add_car_args(p)
    p.add_argument("--dt", type=float, default=integrate.DEFAULT_DT, help="[s] time step")
    p.add_argument("--method", default=integrate.DEFAULT_METHOD, choices=["euler", "heun", "rk4"])
    p.add_argument(
        "--unstable-dt",
        action="store_true",
        help="run a --dt above the method's stable limit for this car anyway (for studies: "
        "the lap is marked invalid)",
    )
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
    p.add_argument("--plot", help="figure file (.png/.pdf/.svg) in an existing folder")
    p.add_argument("--out", help="folder for lap.json and lap.csv (new files)")
    progress.add_run_size_args(p)
    add_limit_args(p)
    p.set_defaults(func=cmd_lap)


def add_car_args(p: argparse.ArgumentParser) -> None:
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


def load_car(args):
    """The vehicle of ``--vehicle`` (preset or TOML), with ``--roll-front-share`` applied."""
    from diffveh.io import params_io
    from diffveh.model import balance

    car = params_io.get_vehicle(args.vehicle)
    if args.roll_front_share is not None:
        try:
            car = balance.with_roll_front_share(car, args.roll_front_share)
        except ValueError as err:  # name the flag the user typed
            raise ValueError(f"--roll-front-share {args.roll_front_share:g}: {err}") from None
    return car


def load_driver(args, car):
    """The driver of ``--driver`` (profile or TOML), ``--law`` and ``--driver-skill``."""
    from diffveh.io import driver_io

    if args.driver_skill is not None:
        from diffveh.sim.batch import parse_skills

        parse_skills([args.driver_skill])  # the range check of every command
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
        "steer_noise_rad": float(drv.steer_noise_rad),
        "pedal_noise": float(drv.pedal_noise),
        "noise_seed": int(drv.noise_seed),
        "speed_law": drv.speed_law,
    }


def check_lap_outputs(args) -> None:
    """``--plot`` and ``--out`` checked before anything runs (``ValueError``)."""
    from diffveh.io import output

    if getattr(args, "plot", None):
        output.check_output_file(args.plot, "--plot", output.FIGURE_SUFFIXES)
    if getattr(args, "out", None):
        output.check_output_folder(args.out, "--out")


def _lap_config(args):
    from diffveh.cli.opt import check_time_step
    from diffveh.model import vehicle
    from diffveh.sim import simulate

    check_time_step(args.dt)
    if not 1 <= args.jacking_iterations <= 50:
        raise ValueError(f"--jacking-iterations {args.jacking_iterations}: expected 1..50")
    # every evaluation from zero jacking force (the thesis's form, docs/physics.md sec. 4)
    if args.cold_jacking:
        return simulate.SimConfig(
            dt=args.dt,
            method=args.method,
            jacking_passes=None,
            vehicle=vehicle.VehicleConfig(n_jacking_iter=args.jacking_iterations),
        )
    return simulate.SimConfig(
        dt=args.dt, method=args.method, jacking_passes=args.jacking_iterations
    )


def cmd_lap(args) -> int:
    import time
    from pathlib import Path

    from diffveh.cli.opt import limits_from_args
    from diffveh.cli.progress import Phases, check_budget, print_plan, steps_bar
    from diffveh.driving import speed_profile as sp
    from diffveh.io import output, report
    from diffveh.sim import chunked, engine, metrics, simulate, time_step

    # everything the user gave, checked before any computation
    check_lap_outputs(args)
    car = load_car(args)
    drv, on_envelope = load_driver(args, car)
    limits = limits_from_args(args)
    cfg = _lap_config(args)
    if not args.unstable_dt:  # refused above the limit
        dt_limit = time_step.check_time_step(car, args.method, args.dt, "--dt")
    else:
        dt_limit = time_step.max_stable_dt(car, args.method)
        if args.dt > dt_limit:
            print(
                f"diffveh: warning: --dt {args.dt:g} is above {args.method}'s stable limit for "
                f"this car ({dt_limit * 1e3:.2f} ms); the lap is marked invalid",
                file=sys.stderr,
            )
    track, raw = track_io.load_track(args.track, close=args.close)
    if args.line:  # the line as the reference path, the track's edges as its limits
        from diffveh.cli.line import line_track

        track, raw = line_track(args.line, track, raw, car, float(drv.aggression))
    # the step budget at the fixed limits (an envelope profile is faster, hence shorter)
    n_steps = simulate.n_steps_for(track, cfg, None if on_envelope else limits)
    est = chunked.estimate(cfg, n_steps)
    check_budget("lap", est, args.force, "use a larger --dt (default 0.002 s) or a shorter track")
    if args.dry_run:
        return print_plan(args, raw, track, est)
    # the --out folder is held from here to the end: a second lap into it is refused now
    claim = output.claim_folder(args.out, "--out") if args.out else None
    try:
        phases = Phases("lap", 3 + bool(on_envelope) + bool(args.out or args.plot))
        if on_envelope:
            from diffveh.model import envelope

            phases.start(f"{args.vehicle}: g-g-v envelope (compiling, ~15 s)")
            limits = envelope.cached_envelope(car)
        n_steps = simulate.n_steps_for(track, cfg, limits, drv.aggression)
        phases.start(
            f"{raw.name}: {float(track.length):.0f} m, up to {n_steps} steps of "
            f"{args.dt * 1e3:g} ms ({args.method}, about {est['seconds']:.0f} s at most); "
            "compiling"
        )
        t0 = time.perf_counter()
        lap = engine.ChunkedLap(car, drv, track, limits, cfg, n_steps)
        compile_s = time.perf_counter() - t0
        phases.start(f"compiled in {compile_s:.1f} s; simulating")
        t0 = time.perf_counter()
        step = lap.records_per_chunk * cfg.record_every
        with steps_bar("lap", n_steps) as bar:
            run = lap.run(car, drv, track, limits, on_chunk=lambda k, c: bar.update(step))
        run_s = time.perf_counter() - t0
        res = run.result
        phases.start(
            f"interrupted after {run_s:.2f} s" if run.interrupted else f"simulated in {run_s:.2f} s"
        )
        summary = {
            "status": "interrupted" if run.interrupted else "finished",
            "track": raw.name,
            **({"line": args.line} if args.line else {}),
            "length_m": round(float(track.length), 2),
            "vehicle": str(args.vehicle),
            **driver_summary(args, drv),
            "roll_front_share": round(float(vehicle_share(car)), 4),
            "speed_profile": "envelope" if on_envelope else "fixed limits",
            **({"aggression": float(drv.aggression)} if on_envelope else {}),
            **report.lap_summary(res),
            # the reference profile the lap drove (computed by the lap's start)
            "profile_lap_time_s": round(float(sp.profile_lap_time(track, run.context.v_ref)), 4),
            "dt_s": args.dt,
            "method": args.method,
            "steps_run": run.steps_run,
            "compile_s": round(compile_s, 3),
            "run_s": round(run_s, 4),
        }
        summary["dt_stable_max_s"] = round(dt_limit, 6)
        summary["verdict"] = metrics.verdict(summary)  # an interrupted lap says so
        if args.dt > dt_limit:  # run with --unstable-dt: its numbers are the integrator's
            summary["valid"] = False
            summary["verdict"] = (
                f"invalid: --dt {args.dt:g} above the stable {dt_limit * 1e3:.2f} ms "
                f"({summary['verdict']})"
            )
        plot = args.plot and not run.interrupted  # an interrupted lap keeps its data, not a figure
        if args.out or plot:
            phases.start("writing")
        phases.close()
        try:
            if args.out:
                csv = report.histories_csv(res)
                summary["csv_file"] = str(output.write_new_text(Path(args.out) / "lap.csv", csv))
            if plot:
                from diffveh.plot import lap as plot_lap

                title = f"{raw.name}, {args.vehicle}, driver {args.driver} ({drv.law} law)"
                fig = plot_lap.lap_figure(res, track, title)
                summary["plot_file"] = str(output.save_figure(fig, args.plot))
            if args.out:  # last, so that it names the CSV and figure that belong to it
                summary["json_file"] = str(
                    output.write_new_json(Path(args.out) / "lap.json", summary)
                )
        except OSError as err:  # the result is printed before the error: nothing computed is lost
            _print_lap(args, summary)
            raise ValueError(f"{err}; the lap's summary is printed above") from None
        _print_lap(args, summary)
        return 130 if run.interrupted else 0
    finally:
        if claim is not None:
            claim.release()


def _print_lap(args, summary: dict) -> None:
    from diffveh.io import output

    if args.json:
        print(output.dumps(summary))
        return
    lap = "no lap time" if summary["lap_time_s"] is None else f"lap {summary['lap_time_s']} s"
    status = " (INTERRUPTED: partial)" if summary["status"] == "interrupted" else ""
    print(
        f"{summary['track']}: {lap}{status}, {summary['verdict']} (reference profile "
        f"{summary['profile_lap_time_s']} s), RMS offset {_num(summary['rms_offset_m'], 3)} m, "
        f"peak {_num(summary['max_abs_offset_m'], 3)} m"
    )
    for key in ("json_file", "csv_file", "plot_file"):
        if key in summary:
            print(f"wrote {summary[key]}")


def _num(x, digits: int) -> str:
    return "n/a" if x is None else f"{x:.{digits}f}"


def vehicle_share(car):
    from diffveh.model import balance

    return balance.roll_front_share(car)
