"""``diffveh sweep`` and ``diffveh optimise``: batched parameter sweeps and setup optimisation.

Registered into the main command line by ``diffveh.cli`` through :func:`register`::

    diffveh sweep --track windsor_f463 --param roll_front_share=0.3:0.7:9 \\
        --driver-skill 1.0,1.25,1.5 --json --plot sweep.png
    diffveh optimise --track Norisring --params roll_front_share,xi,omega,kp,a_lat_max \\
        --driver-skill 1.25 --steps 30 --out runs/nori-1.25
    diffveh optimise --resume runs/nori-1.25 --steps 20 --out runs/nori-1.25b

``sweep`` runs the whole (parameters x skills) grid as one batched computation
(:func:`diffveh.sim.batch.sweep`) and prints one row per grid point (``--json``: a list of objects
with the keys of ``diffveh lap --json`` plus the swept values). ``optimise`` runs Adam on the
named parameters within their documented bounds (:mod:`optimise`) and writes into a new folder
``results.json``, ``convergence.png``, ``lap_before.png`` and ``lap_after.png``; ``--resume``
continues a results folder into a new one. Bad input raises ``ValueError`` /
``FileNotFoundError`` / ``FileExistsError`` with a message naming the flag (one line, exit
status 2 through ``diffveh.cli``). Progress (tqdm bars, messages) goes to stderr.

Why this module is longer than 400 lines: ``diffveh sweep`` and ``diffveh optimise`` share their
options (driver, speed law, envelope, grid names) and their validation; one module keeps the two
commands' flags identical.
"""

from __future__ import annotations

import argparse
import sys

from diffveh.numerics import integrate

__all__ = ["register", "run_optimise", "run_sweep"]

_LIMIT_FLAGS = (
    ("a_lat_max", "--a-lat-max", "[m/s^2] lateral limit of the reference speed profile"),
    ("a_brake_max", "--a-brake-max", "[m/s^2] braking limit"),
    ("a_drive_max", "--a-drive-max", "[m/s^2] drive limit"),
    ("v_max", "--v-max", "[m/s] top speed"),
)


def add_limit_args(p: argparse.ArgumentParser, defaults: bool = True) -> None:
    """``--a-lat-max``, ``--a-brake-max``, ``--a-drive-max``, ``--v-max`` (the fixed-limit
    speed profile); without ``defaults`` they default to None (taken from elsewhere)."""
    from diffveh.driving.speed_profile import SpeedProfileParams

    d = SpeedProfileParams()
    for field, flag, help_text in _LIMIT_FLAGS:
        p.add_argument(
            flag,
            type=float,
            default=getattr(d, field) if defaults else None,
            help=f"{help_text} (default {getattr(d, field):g})",
        )


def limits_from_args(args):
    """The validated speed-profile limits of :func:`add_limit_args`'s flags."""
    from diffveh.driving import speed_profile as sp

    d = sp.SpeedProfileParams()
    vals = {f: getattr(args, f) for f, _, _ in _LIMIT_FLAGS}
    vals = {k: (getattr(d, k) if v is None else v) for k, v in vals.items()}
    check_limit_flags(vals)
    return sp.validate(sp.SpeedProfileParams(**vals), where="command line")


def add_close_arg(p: argparse.ArgumentParser) -> None:
    """``--close``: close an open track file with a straight instead of refusing it (every
    command that takes ``--track``; :func:`diffveh.io.track_io.read_track_csv`)."""
    p.add_argument(
        "--close",
        action="store_true",
        help="close an open track file (ends far apart) with a straight instead of refusing it",
    )


def check_limit_flags(vals: dict) -> None:
    """The limit flags given (field name -> value) within their bounds, each refused by the
    flag the user typed (``--v-max 500: expected a value in [2, 120] [m/s]``)."""
    from diffveh.driving import speed_profile as sp

    for field, flag, help_text in _LIMIT_FLAGS:
        lo, hi = sp.BOUNDS[field]
        if field in vals and not lo <= vals[field] <= hi:
            unit = help_text.split("]")[0] + "]"
            raise ValueError(f"{flag} {vals[field]:g}: expected a value in [{lo:g}, {hi:g}] {unit}")


#: [s] The shortest ``--dt`` accepted: 0.1 us (a lap would be ~1e9 steps, which the size
#: check refuses without --force; below it the step count overflows).
MIN_DT_S = 1e-7


def check_time_step(dt: float) -> None:
    """``--dt`` of ``lap`` and ``sweep``: a step in [:data:`MIN_DT_S`, 0.01] s
    (``ValueError``)."""
    if not (dt >= MIN_DT_S and dt <= 0.01):
        raise ValueError(f"--dt {dt}: expected a time step in [{MIN_DT_S:g}, 0.01] s")


def add_driver_args(p, defaults: bool = True) -> None:
    """``--driver PROFILE_OR_TOML`` and ``--law LAW`` (lap, sweep, optimise)."""
    from diffveh.driving import driver as drv

    p.add_argument(
        "--driver",
        default="machine" if defaults else None,
        help=f"driver profile ({', '.join(drv.PROFILES)}) or TOML file (default machine)",
    )
    p.add_argument(
        "--law",
        default=None,
        choices=drv.LAWS,
        help=f"lateral law (default: the driver's, else {drv.DEFAULT_LAW})",
    )
    p.add_argument(
        "--aggression",
        nargs="?",
        const="profile",
        default=None,
        metavar="A",
        help="drive on the car's own QSS speed profile (its g-g-v envelope) at the fraction A "
        "of it (0.3-1.1; the flag alone: the driver profile's own); without the flag the "
        "fixed-limit profile of --a-lat-max etc.",
    )
    p.add_argument(
        "--speed-law",
        default=None,
        choices=drv.SPEED_LAWS,
        help="speed law (default: the driver's; feedforward with --aggression)",
    )


def aggression_value(text) -> float:
    """The number of ``--aggression`` (``ValueError`` naming the flag and the range)."""
    from diffveh.driving import driver as drv

    lo, hi = drv.BOUNDS["aggression"]
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not lo <= value <= hi:
        raise ValueError(
            f"--aggression {text}: expected a fraction of the envelope in [{lo}, {hi}]"
        )
    return value


def apply_driver_options(args, driver):
    """The driver with ``--aggression`` and ``--speed-law`` applied; also whether the lap
    drives on the envelope profile (``--aggression`` given)."""
    import dataclasses

    on_envelope = getattr(args, "aggression", None) is not None
    changes = {}
    if on_envelope and args.aggression != "profile":
        changes["aggression"] = aggression_value(args.aggression)
    speed_law = getattr(args, "speed_law", None)
    if speed_law is None and on_envelope:
        speed_law = "feedforward"
    if speed_law is not None:
        changes["speed_law"] = speed_law
    return (dataclasses.replace(driver, **changes) if changes else driver), on_envelope


def register(subparsers) -> None:
    """Add the ``sweep`` and ``optimise`` sub-commands to an argparse subparsers object.

    Example:
        >>> import argparse
        >>> parser = argparse.ArgumentParser(prog="diffveh")
        >>> register(parser.add_subparsers(dest="command"))
    """
    from diffveh.cli.progress import add_run_size_args
    from diffveh.sim.parameters import EXTRA_NAMES, NAMES

    p = subparsers.add_parser(
        "sweep",
        help="laps over a parameter grid x driver skills, as one batched computation",
        description=(
            "Simulate a grid of parameter values and driver skills as one vmap-ed batch. "
            f"Parameters: {', '.join(NAMES)} (or another leaf: {', '.join(EXTRA_NAMES)})."
        ),
    )
    p.add_argument("--track", required=True, help="shipped track name or CSV path")
    add_close_arg(p)
    p.add_argument("--vehicle", default="default", help="preset name or vehicle .toml file")
    p.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="NAME=LO:HI:N",
        help="swept parameter: N values from LO to HI (or NAME=V1,V2,...); repeatable",
    )
    add_driver_args(p)
    p.add_argument(
        "--driver-skill",
        default=None,
        help="comma-separated internal-model mass multipliers, e.g. 1.0,1.25,1.5 (default: "
        "the driver's, 1.0 for machine)",
    )
    p.add_argument(
        "--dt", type=float, default=integrate.DEFAULT_DT, help="[s] time step (default 0.002)"
    )
    p.add_argument("--method", default=integrate.DEFAULT_METHOD, choices=["euler", "heun", "rk4"])
    p.add_argument(
        "--dtype",
        default="float32",
        choices=["float32", "float64"],
        help="arithmetic of the batch (default float32: the same laps within 1 ms and 1 mm)",
    )
    p.add_argument(
        "--seeds",
        type=int,
        default=None,
        metavar="N",
        help="drive every setup with N realisations of the driver's noise (seeds 0..N-1, one "
        "batch) and report per setup the probability of a valid lap and the mean / 90th "
        "percentile cost; needs a driver with noise (expert, average, novice)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print a JSON list, one object per lap (with --seeds: one per setup, its laps "
        "under 'laps')",
    )
    p.add_argument("--plot", metavar="FILE", help="lap time / peak offset figure (.png/.pdf/.svg)")
    add_run_size_args(p)
    add_limit_args(p)
    p.set_defaults(func=run_sweep, batched=True)

    p = subparsers.add_parser(
        "optimise",
        help="optimise setup and driver gains with Adam (gradients through the whole lap)",
        description=(
            "Minimise lap time + 10 s/m x RMS offset + 1000 x track-limit penalty over the named "
            "parameters within their documented bounds; writes results.json, a convergence plot "
            "and before/after lap plots into a new folder."
        ),
    )
    p.add_argument("--track", help="shipped track name or CSV path (taken from --resume)")
    add_close_arg(p)
    p.add_argument("--vehicle", default=None, help="preset name or .toml (default: default)")
    p.add_argument(
        "--params",
        default=None,
        help=f"comma-separated names to optimise, of {', '.join(NAMES)} "
        "(default roll_front_share,xi,omega,kp,a_lat_max)",
    )
    add_driver_args(p, defaults=False)
    p.add_argument(
        "--driver-skill",
        type=float,
        default=None,
        help="internal-model mass multiplier (default: the driver's)",
    )
    p.add_argument("--steps", type=int, default=30, help="maximum Adam steps (default 30)")
    p.add_argument("--lr", type=float, default=None, help="learning rate in logit units (0.1)")
    p.add_argument(
        "--lr-final",
        type=float,
        default=None,
        help="if given, the learning rate falls from --lr to this over the steps (half cosine, "
        "optax.cosine_decay_schedule)",
    )
    p.add_argument("--tol", type=float, default=1e-4, help="relative cost change for convergence")
    p.add_argument("--patience", type=int, default=3, help="converged steps in a row to stop")
    p.add_argument(
        "--grad-mode",
        default=None,
        choices=["reverse", "forward"],
        help="forward (jax.jacfwd, one pass with a tangent per parameter; the default: ~6x a "
        "lap for 7 parameters) or reverse (jax.value_and_grad, checkpointed; ~5x a lap on the "
        "fixed-limit profile, more memory; docs/performance.md)",
    )
    p.add_argument("--out", required=True, help="new output folder (refused if it has results)")
    p.add_argument("--resume", metavar="DIR", help="continue the optimisation saved in DIR")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--force", action="store_true", help="run even if the estimate says over 15 min")
    p.add_argument("--json", action="store_true", help="print the final summary as JSON")
    add_limit_args(p, defaults=False)
    p.set_defaults(func=run_optimise)


# ------------------------------------------------------------------------------ sweep
def run_sweep(args) -> int:

    from diffveh.cli.progress import check_budget
    from diffveh.io import driver_io, output, params_io, track_io
    from diffveh.io.output import save_figure
    from diffveh.model.envelope import EnvelopeConfig
    from diffveh.plot import sweep as plot_sweep
    from diffveh.sim import batch, chunked, simulate
    from diffveh.sim.simulate import SimConfig

    seeds = getattr(args, "seeds", None)
    if not args.param and "," not in str(args.driver_skill or "") and seeds is None:
        raise ValueError(
            "--param: give at least one NAME=LO:HI:N (or several driver skills to sweep, or "
            "--seeds N)"
        )
    grid = {}
    for spec in args.param:
        name, values = batch.parse_param_spec(spec)
        if name in grid:
            raise ValueError(f"--param {name}: given twice")
        grid[name] = values
    if args.plot:
        output.check_output_file(args.plot, "--plot", output.FIGURE_SUFFIXES)
    car = params_io.get_vehicle(args.vehicle)
    base_driver = driver_io.get_driver(args.driver, car, law=args.law)
    base_driver, on_envelope = apply_driver_options(args, base_driver)
    skills = batch.parse_skills(
        args.driver_skill
        if args.driver_skill is not None
        else [float(base_driver.multipliers.mass)]
    )
    grid = batch.check_grid(grid, car)
    if seeds is not None:
        grid = batch.seed_grid(grid, seeds, base_driver)
    limits = limits_from_args(args)
    check_time_step(args.dt)
    from diffveh.sim import time_step

    time_step.check_time_step(car, args.method, args.dt, "--dt")  # the base car's modes
    config = SimConfig(dt=args.dt, method=args.method, record_every=50)
    track, raw = track_io.load_track(args.track, close=args.close)
    names, values, _ = batch.grid_points(grid, skills)
    n_laps = len(values)
    # the size at the step budget of the fixed limits (upper bound: slowest grid point)
    slowest = None if on_envelope else batch.slowest_limits(limits, names, values)
    est = chunked.estimate(config, simulate.n_steps_for(track, config, slowest), n_laps)
    est = {**est, "laps": n_laps, "size": f"{n_laps} laps of up to {est['steps']} steps each"}
    check_budget("sweep", est, args.force, "use fewer grid points or a larger --dt")
    if args.dry_run:
        from diffveh.cli.progress import print_plan

        return print_plan(args, raw, track, est)
    import jax

    # the batch in float32 unless asked for float64 (the same lap within 1 ms and 1 mm on
    # the thesis course, docs/performance.md; a batch is faster in float32)
    single = args.dtype == "float32"
    with jax.enable_x64(not single):
        if single:
            track, car, base_driver, limits = jax.tree_util.tree_map(
                lambda a: jax.numpy.asarray(a, jax.numpy.float32),
                (track, car, base_driver, limits),
            )
        rows = batch.sweep(
            track,
            car,
            grid,
            skills,
            limits,
            config,
            driver=base_driver,
            track_name=raw.name,
            vehicle_name=str(args.vehicle),
            progress=True,
            envelope_config=EnvelopeConfig() if on_envelope else None,
        )
    for r in rows:
        r["dtype"] = args.dtype
    names = list(grid)
    plot_file = None
    interrupted = bool(rows) and rows[0]["status"] == "interrupted"
    if seeds is not None and not interrupted:
        return _report_seeds(args, rows, names, raw.name)
    if args.plot and not interrupted:
        title = f"{raw.name}, {args.vehicle}: sweep of {', '.join(names) or 'driver skill'}"
        plot_file = save_figure(plot_sweep.sweep_figure(rows, names, title), args.plot)
    if args.json:
        print(output.dumps(rows))
    else:
        cols = [*names, "driver_skill"]
        head = " ".join(f"{c:>16}" for c in cols)
        print(
            f"{head} {'lap [s]':>9} {'done':>5} {'off':>5} {'RMS off [m]':>11} {'peak [m]':>9} "
            f"{'rank cost':>9}"
        )
        for r in rows:
            vals = " ".join(f"{r[c]:>16.5g}" for c in cols)
            lt = "-" if r["lap_time_s"] is None else f"{r['lap_time_s']:.3f}"
            print(
                f"{vals} {lt:>9} {r['completed']!s:>5} {r['off_track']!s:>5} "
                f"{r['rms_offset_m'] or float('nan'):>11.4f} "
                f"{r['max_abs_offset_m'] or float('nan'):>9.4f} "
                f"{'-' if r['rank_cost'] is None else format(r['rank_cost'], '.3f'):>9}"
            )
        valid = [r for r in rows if r["valid"]]
        if valid:
            b = min(valid, key=lambda r: r["lap_time_s"])
            where = ", ".join(f"{c} = {b[c]:g}" for c in cols)
            print(f"fastest on-track lap: {b['lap_time_s']:.3f} s at {where}")
            b = min(valid, key=lambda r: r["rank_cost"])
            where = ", ".join(f"{c} = {b[c]:g}" for c in cols)
            print(
                f"lowest ranking cost (lap time + 10 s/m RMS offset): {b['rank_cost']:.3f} s "
                f"at {where}"
            )
        else:
            print("no valid lap in the grid (all off track, spun or not finished)")
        if interrupted:
            print("INTERRUPTED: the laps above are partial (status 'interrupted')")
    if plot_file:
        print(f"wrote {plot_file}", file=sys.stderr if args.json else sys.stdout)
    return 130 if interrupted else 0


def _report_seeds(args, rows, names, track_name) -> int:
    """``sweep --seeds``: one line (``--json``: one object) per setup, the distribution over
    the seeds (:func:`diffveh.sim.batch.seed_statistics`)."""
    from diffveh.io import output
    from diffveh.plot import sweep as plot_sweep
    from diffveh.sim import batch

    setups = batch.seed_statistics(rows, names)
    cols = [n for n in names if n != batch.SEED_NAME] + ["driver_skill"]
    plot_file = None
    if args.plot:
        title = f"{track_name}, {args.vehicle}, {args.driver}: {args.seeds} seeds per setup"
        fig = plot_sweep.seeds_figure(setups, cols[:-1], title)
        plot_file = output.save_figure(fig, args.plot)
    if args.json:
        print(output.dumps(setups))
    else:
        head = " ".join(f"{c:>16}" for c in cols)
        print(
            f"{head} {'P(valid)':>8} {'rank mean':>10} {'rank p90':>10} "
            f"{'lap mean [s]':>12} {'lap p90 [s]':>11} {'RMS [m]':>8}"
        )

        def num(x, fmt):
            return "-" if x is None else format(x, fmt)

        for st in setups:
            vals = " ".join(f"{st[c]:>16.5g}" for c in cols)
            print(
                f"{vals} {st['p_valid']:>8.2f} {num(st['rank_cost_mean'], '10.3f')} "
                f"{num(st['rank_cost_p90'], '10.3f')} {num(st['lap_time_mean_s'], '12.3f')} "
                f"{num(st['lap_time_p90_s'], '11.3f')} {num(st['rms_offset_mean_m'], '8.4f')}"
            )
        best = min(
            setups,
            key=lambda st: st["rank_cost_mean"] if st["rank_cost_mean"] is not None else 1e300,
        )
        where = ", ".join(f"{c} = {best[c]:g}" for c in cols)
        print(
            f"lowest mean ranking cost: {best['rank_cost_mean']} at {where} "
            f"(P(valid) {best['p_valid']:.2f} over {best['seeds']} seeds)"
        )
    if plot_file:
        print(f"wrote {plot_file}", file=sys.stderr if args.json else sys.stdout)
    return 0


# ------------------------------------------------------------------------------ optimise
def _envelope_gains(args) -> dict:
    """``--aggression`` / ``--speed-law`` of ``optimise`` as base driver settings (an
    ``aggression`` in them makes the run drive on the car's own QSS profile)."""
    from diffveh.driving import driver as drv

    gains = {} if args.speed_law is None else {"speed_law": args.speed_law}
    if args.aggression is None:
        return gains
    if args.aggression == "profile":
        value = float(drv.profile_settings(args.driver or "machine").get("aggression", 1.0))
    else:
        value = aggression_value(args.aggression)
    gains["aggression"] = value
    gains.setdefault("speed_law", "feedforward")
    return gains


#: Most Adam steps ``optimise`` takes (each is a lap and its gradient: about 6 to 20 laps).
MAX_OPT_STEPS = 10_000


def _resolve_optimise_args(args):
    """(track, vehicle, names, skill, lr, grad_mode, limits, gains, resume data, path)."""
    from diffveh.driving import speed_profile as sp
    from diffveh.sim.parameters import check_names
    from optimise import results as rio
    from optimise.run import DEFAULT_NAMES

    names = None
    if args.params is not None:
        names = check_names(
            [n for n in args.params.split(",") if n.strip()], allow_extra=True, flag="--params"
        )
    import math

    if not 1 <= args.steps <= MAX_OPT_STEPS:
        raise ValueError(
            f"--steps {args.steps}: expected a number of Adam steps in 1..{MAX_OPT_STEPS}"
        )
    for flag, value in (("--lr", args.lr), ("--lr-final", args.lr_final)):
        if value is not None and not (0 < value <= 10 and math.isfinite(value)):
            raise ValueError(f"{flag} {value}: expected a learning rate in (0, 10] (logit units)")
    if args.driver_skill is not None:
        from diffveh.sim.batch import parse_skills

        parse_skills([args.driver_skill])
    if not (0 <= args.tol < 1):
        raise ValueError(f"--tol {args.tol}: expected a relative cost change in [0, 1)")
    if not 1 <= args.patience <= MAX_OPT_STEPS:
        raise ValueError(f"--patience {args.patience}: expected a number of steps in 1..10000")
    from diffveh.driving import driver as drv

    if args.driver is not None and args.driver not in drv.PROFILES:
        raise ValueError(
            f"--driver {args.driver}: optimise takes a profile ({', '.join(drv.PROFILES)}); "
            "a driver file's settings can be given to lap and sweep"
        )
    rio.check_new_out(args.out)
    given_limits = {f: getattr(args, f) for f, _, _ in _LIMIT_FLAGS if getattr(args, f) is not None}
    check_limit_flags(given_limits)
    if args.resume is None:
        if not args.track:
            raise ValueError("--track: required (unless continuing a run with --resume)")
        limits = sp.validate(sp.SpeedProfileParams(**given_limits), where="command line")
        gains = _envelope_gains(args)
        if gains and names is None:  # the fixed-limit profile's a_lat_max has no meaning
            names = tuple(n for n in DEFAULT_NAMES if n not in sp.BOUNDS)
        return {
            "track": args.track,
            "vehicle": args.vehicle or "default",
            "names": names or DEFAULT_NAMES,
            "skill": args.driver_skill,
            "driver": args.driver or "machine",
            "law": args.law,
            "lr": 0.1 if args.lr is None else args.lr,
            "grad_mode": args.grad_mode or "forward",
            "limits": limits,
            "gains": gains,
            "resume": None,
            "resume_path": None,
        }
    data, path = rio.read_results(args.resume)

    def same(flag, given, stored):
        if given is not None and given != stored:
            raise ValueError(
                f"{flag} {given}: the run in {args.resume} used {stored}; a resumed run keeps "
                "its track, vehicle, parameters, driver skill and limits (leave the flag out)"
            )

    same("--track", args.track, data["track"])
    same("--vehicle", args.vehicle, data["vehicle"])
    same("--params", None if names is None else ",".join(names), ",".join(data["names"]))
    same("--driver-skill", args.driver_skill, data["driver_skill"])
    same("--driver", args.driver, data.get("driver", "machine"))
    same("--law", args.law, data.get("law", "heilmeier"))
    base = data.get("base", {})
    stored_limits = base.get("limits", {})
    for f, flag, _ in _LIMIT_FLAGS:
        if f in given_limits:
            same(flag, given_limits[f], stored_limits.get(f))
    settings = data.get("settings", {})
    return {
        "track": data["track"],
        "vehicle": data["vehicle"],
        "names": tuple(data["names"]),
        "skill": float(data["driver_skill"]),
        "driver": data.get("driver", "machine"),
        "law": data.get("law", "heilmeier"),
        "lr": args.lr if args.lr is not None else float(settings.get("lr", 0.1)),
        "grad_mode": args.grad_mode or settings.get("grad_mode", "forward"),
        "limits": sp.validate(sp.SpeedProfileParams(**stored_limits), where=str(path)),
        "gains": dict(base.get("gains", {})),
        "resume": data,
        "resume_path": str(path),
    }


def _check_optimise_size(args, r, track) -> None:
    """Refuse an optimisation estimated too long (``--force`` overrides): each Adam step is
    a lap with a tangent per parameter (forward mode) or a reverse pass (about 20 laps)."""
    from diffveh.cli.progress import check_budget
    from diffveh.sim import chunked, simulate

    cfg = simulate.SimConfig()
    est = chunked.estimate(cfg, simulate.n_steps_for(track, cfg, r["limits"]))
    per_step = (1 + len(r["names"])) if r["grad_mode"] == "forward" else 20
    est = {
        **est,
        "seconds": est["seconds"] * per_step * args.steps,
        "bytes": 0,
        "size": f"{args.steps} gradient steps, each on a lap of up to {est['steps']} steps,",
    }
    check_budget("optimise", est, args.force, "use fewer --steps")


def run_optimise(args) -> int:
    from diffveh.io import track_io
    from optimise.run import SetupOptimiser

    r = _resolve_optimise_args(args)
    track, _ = track_io.load_track(r["track"], close=args.close)
    _check_optimise_size(args, r, track)
    opt = SetupOptimiser.create(
        r["track"],
        vehicle=r["vehicle"],
        names=r["names"],
        limits=r["limits"],
        gains=r["gains"],
        lr=r["lr"],
        grad_mode=r["grad_mode"],
        track=track,
        driver_profile=r["driver"],
        law=r["law"],
    )
    res = opt.run(
        skill=r["skill"],
        steps=args.steps,
        out_dir=args.out,
        resume=r["resume"],
        resumed_from=r["resume_path"],
        lr=r["lr"],
        lr_final=args.lr_final,
        tol=args.tol,
        patience=args.patience,
        plots=not args.no_plots,
        progress=True,
    )
    summary = optimise_summary(res)
    if args.json:
        from diffveh.io.output import dumps

        print(dumps(summary))
    else:
        print(format_summary(summary))
    if res.get("write_error"):  # the summary first, then why the results are elsewhere
        saved = res["files"].get("results")
        kept = f"; saved them to {saved}" if saved else "; the checkpoint in the folder is kept"
        print(f"diffveh: error: {res['write_error']}{kept}", file=sys.stderr)
        return 1
    return 0


def optimise_summary(res: dict) -> dict:
    """The short summary printed at the end of ``diffveh optimise``."""
    ini, best, fin = res.get("initial"), res.get("best"), res.get("final")
    out = {
        "track": res["track"],
        "vehicle": res["vehicle"],
        "driver": res.get("driver", "machine"),
        "law": res.get("law", "heilmeier"),
        "driver_skill": res["driver_skill"],
        "status": res["status"],
        "steps_done": res["state"]["step"],
        "initial": ini and {k: ini.get(k) for k in ("params", "cost", "lap_time_s", "lap")},
        "best": best and {k: best.get(k) for k in ("step", "params", "cost", "lap_time_s", "lap")},
        "final": fin and {k: fin.get(k) for k in ("step", "params", "cost", "lap_time_s")},
        "files": res.get("files", {}),
    }
    if res.get("write_error"):
        out["write_error"] = res["write_error"]
    if ini and best and ini.get("lap_time_s") and best.get("lap_time_s"):
        out["lap_time_gain_s"] = round(ini["lap_time_s"] - best["lap_time_s"], 4)
    return out


def format_summary(s: dict) -> str:
    lines = [
        f"{s['track']}, {s['vehicle']}, driver {s['driver']} ({s['law']} law, skill "
        f"{s['driver_skill']:g}): {s['status']} after "
        f"{s['steps_done']} steps"
    ]
    for key in ("initial", "best"):
        p = s.get(key)
        if not p:
            lines.append(f"  {key}: none (no completed on-track lap)")
            continue
        lap = p.get("lap") or {}
        params = ", ".join(f"{k} {v:.4g}" for k, v in p["params"].items())
        lt = "-" if p.get("lap_time_s") is None else f"{p['lap_time_s']:.3f}"
        lines.append(
            f"  {key:<7}: cost {p['cost']:.4f}, lap {lt} s, on track "
            f"{not lap.get('off_track', False)}, {params}"
        )
    if "lap_time_gain_s" in s:
        lines.append(f"  lap time gained: {s['lap_time_gain_s']:.3f} s")
    for k, v in s.get("files", {}).items():
        lines.append(f"  {k}: {v}")
    return "\n".join(lines)
