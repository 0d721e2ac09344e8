"""Batched laps: a (parameters x driver skills) grid as one ``vmap``-ed computation.

A sweep flattens its grid to one batch axis, in ``itertools.product`` order over the swept
parameters (in the order given; the last one varies fastest) and then the driver skills
(fastest of all): point ``i`` of a grid with values ``v1 (n1), v2 (n2)`` and skills ``s (k)``
is ``(v1[i // (n2 k)], v2[(i // k) % n2], s[i % k])``. :func:`expand_grid` turns the grid
into every point's (car, driver, limits) with a leading batch axis, and the lap engine
(:func:`diffveh.sim.engine.run_batch`) runs them as the ``vmap`` of the one lap program, in
chunks (a progress bar over the steps, the batch ends with its slowest lap, Ctrl-C keeps the
laps so far), sharded over devices. The program depends only on the batch size, the track's
size bucket and the lap settings, not on which parameters are swept: the number of steps is
fixed at the slowest speed-profile limits of the grid.

Why this module is longer than 400 lines: the grid's parsing and validation, the batch
function (whole and in chunks) and the rows it returns are one unit that a sweep walks
through top to bottom; the chunk loop itself is :mod:`diffveh.sim.chunked`.

Grid names are the optimisable parameters of :mod:`diffveh.sim.parameters` (``roll_front_share``,
``xi``, ``omega``, ``kp``, ``a_lat_max``, ``a_brake_max``, ``a_drive_max``) or any other
scalar parameter leaf it knows (:data:`diffveh.sim.parameters.EXTRA_NAMES`: ``speed_gain``,
``preview_base``, ``preview_time``, ``v_max``, and scalar vehicle fields such as ``mass`` or
``h_cg``); every value is checked against the documented bounds. When a vehicle field is
swept, each point's driver model is rebuilt from that point's car (the skill multiplies the
believed mass of the car actually driven).

Example (skipped in the doctests: ten full laps of Monza take minutes on a 2-core CPU;
``tests/test_batch.py`` runs sweeps):
    >>> from diffveh.io.presets import default_car
    >>> from diffveh.io.track_io import load_track
    >>> track, _ = load_track("Monza")
    >>> rows = sweep(track, default_car(), {"roll_front_share": np.linspace(0.3, 0.7, 5)},
    ...              skills=[1.0, 1.5])  # doctest: +SKIP
    >>> len(rows)  # doctest: +SKIP
    10
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import sys
import time
from collections.abc import Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

from diffveh.driving import driver as drv
from diffveh.driving import speed_profile as sp
from diffveh.driving.track import Track
from diffveh.model import balance, envelope, vehicle
from diffveh.sim import costs, devices, engine, metrics, parameters, simulate

#: Default lap settings of a sweep: those of ``diffveh lap`` (Euler, 2 ms), coarse records;
#: :func:`batched_laps` runs in chunks and ends with the batch's slowest lap (``early_exit``
#: matters only to the pure lap, :func:`diffveh.sim.simulate.lap`).
SWEEP_CONFIG = simulate.SimConfig(dt=2e-3, method="euler", record_every=50, early_exit=True)
_DEFAULT_LIMITS = sp.SpeedProfileParams()


def parse_param_spec(text: str, flag: str = "--param") -> tuple[str, np.ndarray]:
    """``NAME=LO:HI:N`` (N evenly spaced values, ends included) or ``NAME=V`` or
    ``NAME=V1,V2,...`` -> (name, values). ``ValueError`` naming ``flag`` if malformed."""
    if "=" not in text:
        raise ValueError(f"{flag} {text!r}: expected NAME=LO:HI:N, e.g. roll_front_share=0.3:0.7:9")
    name, _, rhs = text.partition("=")
    name = name.strip()
    rhs = rhs.strip()
    if not name or not rhs:
        raise ValueError(f"{flag} {text!r}: expected NAME=LO:HI:N, e.g. roll_front_share=0.3:0.7:9")
    try:
        if ":" in rhs:
            parts = rhs.split(":")
            if len(parts) != 3:
                raise ValueError("three fields")
            lo, hi = float(parts[0]), float(parts[1])
            n_txt = parts[2].strip()
            n = int(n_txt)
            if str(n) != n_txt.lstrip("+") or n < 1:
                raise ValueError("count")
            if n == 1 and lo != hi:
                raise ValueError("count")
            with np.errstate(over="ignore", invalid="ignore"):  # huge ends: caught below
                values = np.linspace(lo, hi, n)
        else:
            values = np.array([float(v) for v in rhs.split(",")])
    except ValueError:
        raise ValueError(
            f"{flag} {text!r}: expected NAME=LO:HI:N with numbers LO, HI and a whole count "
            "N >= 1 (N = 1 needs LO = HI), or NAME=V1,V2,..."
        ) from None
    if not np.all(np.isfinite(values)):
        raise ValueError(f"{flag} {text!r}: values must be finite numbers")
    return name, values


def parse_skills(text: str | Sequence[float], flag: str = "--driver-skill") -> np.ndarray:
    """Comma-separated skill multipliers within :data:`~diffveh.driving.driver.MULTIPLIER_BOUNDS`
    -> array (``ValueError`` naming ``flag``)."""
    if isinstance(text, str):
        try:
            vals = [float(v) for v in text.split(",") if v.strip()]
        except ValueError:
            raise ValueError(
                f"{flag} {text!r}: expected comma-separated positive numbers, e.g. 1.0,1.25,1.5"
            ) from None
    else:
        vals = [float(v) for v in text]
    if not vals:
        raise ValueError(f"{flag}: no driver skill given")
    lo, hi = drv.MULTIPLIER_BOUNDS
    for v in vals:
        if not lo <= v <= hi:  # also rejects nan
            raise ValueError(
                f"{flag}: skill multiplier {v:g} is outside [{lo:g}, {hi:g}] (the internal "
                "model's mass multiplier; 1.0 = perfect model)"
            )
    return np.array(vals, dtype=float)


def check_grid(
    grid: Mapping[str, Sequence[float]], car: vehicle.VehicleParams, flag: str = "--param"
) -> dict[str, np.ndarray]:
    """Validate grid names and values against the documented bounds (``ValueError``)."""
    names = parameters.check_names(list(grid), allow_extra=True, flag=flag) if grid else ()
    bounds = parameters.all_bounds(car)
    out = {}
    for n in names:
        vals = np.atleast_1d(np.asarray(grid[n], dtype=float))
        if vals.ndim != 1 or vals.size == 0:
            raise ValueError(f"{flag} {n}: expected a non-empty list of values")
        for v in vals:
            parameters.check_value(n, v, bounds[n], flag=f"{flag} {n}")
        out[n] = vals
    return out


def grid_points(
    grid: Mapping[str, Sequence[float]], skills: Sequence[float]
) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """Flatten a grid to one batch axis (order: module docstring).

    Returns:
        (names, values (B, P), skills (B,)) with B = prod(len(v)) * len(skills).
    """
    names = tuple(grid)
    axes = [np.asarray(grid[n], dtype=float) for n in names] + [np.asarray(skills, dtype=float)]
    pts = np.array(list(itertools.product(*axes)), dtype=float).reshape(-1, len(axes))
    return names, pts[:, :-1], pts[:, -1].copy()


def slowest_limits(
    limits: sp.SpeedProfileParams, names, values: np.ndarray
) -> sp.SpeedProfileParams:
    """Base limits with every speed-profile limit among ``names`` at its smallest value in
    ``values`` (P columns in the order of ``names``): the grid's slowest limits, or with the
    one row of a box's lower bounds, the box's (:class:`optimise.problem.LapProblem`).

    Example:
        >>> base = sp.SpeedProfileParams()
        >>> lim = slowest_limits(base, ("xi", "a_lat_max"), np.array([[1.0, 9.0], [2.0, 6.0]]))
        >>> lim.a_lat_max, lim.a_brake_max == base.a_brake_max
        (6.0, True)
    """
    values = np.asarray(values, dtype=float).reshape(-1, len(names))
    upd = {n: float(np.min(values[:, i])) for i, n in enumerate(names) if n in sp.BOUNDS}
    return dataclasses.replace(limits, **upd) if upd else limits


def point_params(names, v, skill, car, driver, limits):
    """(car, driver, limits) of one grid point (traceable; used inside the batch)."""
    values = {n: v[i] for i, n in enumerate(names)}
    return parameters.apply(values, car, driver, limits, skill=skill)


@functools.partial(jax.jit, static_argnames=("names", "envelope_config"))
def expand_grid(car, driver, limits, values, skills, *, names, envelope_config=None):
    """Every grid point's (car, driver, limits) with a leading batch axis (one small program
    per grid layout): ``values`` (B, P) in the order of ``names``, ``skills`` (B,). With
    ``envelope_config`` each point's limits are the g-g-v envelope of *its own* car
    (:func:`diffveh.model.envelope.envelope`), so a setup with more grip gets a faster
    target. Also returns each point's front roll-stiffness share."""

    def one(v, skill):
        c, d, lim = point_params(names, v, skill, car, driver, limits)
        if envelope_config is not None:
            lim = envelope.envelope(c, envelope_config)
        return c, d, lim, balance.roll_front_share(c)

    return jax.vmap(one)(jnp.asarray(values), jnp.asarray(skills))


@jax.jit
def _profile_lap_times(track, ctx):
    return jax.vmap(lambda v: sp.profile_lap_time(track, v))(ctx.v_ref)


def batched_laps(
    track: Track,
    car: vehicle.VehicleParams,
    driver: drv.DriverParams,
    limits: sp.SpeedProfileParams,
    names,
    values: np.ndarray,
    skills: np.ndarray,
    config: simulate.SimConfig = SWEEP_CONFIG,
    n_steps: int | None = None,
    progress: bool = False,
    mesh=None,
    envelope_config=None,
):
    """Run a flattened grid as one jitted batch; returns (LapResult, extra, timing dict).

    ``envelope_config``: drive each point on its own car's QSS profile
    (:func:`expand_grid`).

    The batch axis is sharded over ``mesh`` (all devices by default, :mod:`diffveh.sim.devices`):
    each device runs its slice of the batch; results equal the one-device ones.

    ``progress``: a tqdm bar on stderr with the batch's two stages (compile, run) and their
    times.
    """
    values = np.asarray(values, dtype=float).reshape(len(skills), len(names))
    if n_steps is None and envelope_config is not None:
        low = driver.aggression
        if "aggression" in names:
            low = float(np.min(values[:, list(names).index("aggression")]))
        base_env = envelope.cached_envelope(car, envelope_config)
        n_steps = simulate.n_steps_for(track, config, base_env, low)
    elif n_steps is None:
        n_steps = simulate.n_steps_for(track, config, slowest_limits(limits, names, values))
    mesh = devices.batch_mesh() if mesh is None else mesh
    n_dev = mesh.devices.size
    b = len(skills)
    n_pad = (-b) % n_dev  # pad to whole slices per device by repeating the last point
    values = np.concatenate([values, np.repeat(values[-1:], n_pad, axis=0)], axis=0)
    skills = np.concatenate([np.asarray(skills), np.repeat(np.asarray(skills)[-1:], n_pad)])
    cars, drivers, lims, share = expand_grid(
        car, driver, limits, values, skills, names=tuple(names), envelope_config=envelope_config
    )
    cars, drivers, lims, share = devices.put_batched(mesh, cars, drivers, lims, share)
    # progress: compile, then the integrator steps (chunks) on a tqdm bar on a terminal; in a
    # log (stderr not a terminal) one line per stage instead
    tty = progress and sys.stderr.isatty()
    with tqdm(
        total=n_steps,
        desc=f"sweep: {b} laps",
        unit="step",
        unit_scale=True,
        file=sys.stderr,
        disable=not tty,
        dynamic_ncols=True,
    ) as bar:

        def note(text):
            if tty:
                bar.set_postfix_str(text)
            elif progress:
                print(f"sweep: {b} laps: {text}", file=sys.stderr, flush=True)

        note(
            f"compiling ({float(track.length):.0f} m, up to {n_steps} steps of "
            f"{config.dt * 1e3:g} ms, {config.method})"
        )
        t0 = time.perf_counter()
        clock = {}

        def compiled():
            clock["compile_s"] = time.perf_counter() - t0
            clock["t1"] = time.perf_counter()
            note(f"compiled in {clock['compile_s']:.1f} s; running {b} laps")

        run = engine.run_batch(
            cars,
            drivers,
            track,
            lims,
            config,
            n_steps,
            mesh=mesh,
            on_chunk=lambda n: bar.update(min(n, n_steps - bar.n)),
            on_compiled=compiled,
        )
        t_prof = jax.device_get(devices.gather(_profile_lap_times(track, run.context)))
        extra = {
            "roll_front_share": np.asarray(jax.device_get(devices.gather(share))),
            "profile_lap_time": np.asarray(t_prof),
        }
        t_compile = clock["compile_s"]
        t_run = time.perf_counter() - clock["t1"]
        interrupted, recs_n = run.interrupted, run.n_chunks
        res, extra = jax.tree_util.tree_map(lambda y: y[:b], (run.result, extra))
        note(
            f"compiled in {t_compile:.1f} s, ran {b} laps in {t_run:.1f} s "
            f"({t_run / b:.2f} s per lap) on {n_dev} device(s)"
            + (", interrupted" if interrupted else "")
        )
    timing = {
        "compile_s": t_compile,
        "run_s": t_run,
        "n_steps": n_steps,
        "devices": n_dev,
        "chunks": recs_n,
        "interrupted": interrupted,
    }
    return res, extra, timing


def sweep(
    track: Track,
    vehicle_params: vehicle.VehicleParams,
    grid: Mapping[str, Sequence[float]],
    skills: Sequence[float] = (1.0,),
    limits: sp.SpeedProfileParams = _DEFAULT_LIMITS,
    config: simulate.SimConfig = SWEEP_CONFIG,
    *,
    gains: dict | None = None,
    driver: drv.DriverParams | None = None,
    n_steps: int | None = None,
    track_name: str = "",
    vehicle_name: str = "",
    progress: bool = False,
    return_result: bool = False,
    mesh=None,
    envelope_config=None,
):
    """Laps over a (parameters x skills) grid, as one batched computation.

    Args:
        track: the processed track.
        vehicle_params: the base car.
        grid: ``{name: values}`` (validated against the documented bounds).
        skills: driver skill multipliers (internal-model mass), each > 0.
        limits: base speed-profile limits (swept limits replace theirs).
        config: lap settings (default :data:`SWEEP_CONFIG`).
        gains: base driver gains (defaults of :func:`diffveh.driving.driver.make_driver`).
        driver: base driver (a profile, a file's), instead of ``gains``; ``skills`` replace
            its mass multiplier.
        n_steps: static lap length in steps (default: at the grid's slowest limits).
        track_name, vehicle_name: recorded in the rows.
        progress: a progress bar (compile, run) on stderr.
        return_result: also return the batched LapResult.
        mesh: device mesh of the batch axis (all devices by default, see
            :mod:`diffveh.sim.devices`).
        envelope_config: drive every point on the QSS profile of its own car's envelope
            (an :class:`~diffveh.model.envelope.EnvelopeConfig`) at the driver's aggression,
            instead of the fixed ``limits``.

    Returns:
        One dict per grid point, in batch order: ``index``, the swept values, then the keys
        of ``diffveh lap --json`` (``track``, ``length_m``, ``vehicle``, ``driver_skill``,
        ``roll_front_share``, the :func:`~diffveh.sim.metrics.lap_summary` keys, ``cost``
        (the default objective, :func:`diffveh.sim.costs.objective`), ``rank_cost`` (the
        bounded cost that ranks laps, :func:`diffveh.sim.costs.ranking_cost`),
        ``profile_lap_time_s``,
        ``dt_s``, ``method``, and the whole batch's ``compile_s`` and
        ``run_s``). With ``return_result``: (rows, LapResult).
    """
    grid = check_grid(grid, vehicle_params)
    skills = parse_skills(list(skills))
    sp.validate(limits, where="base limits")
    if driver is None:
        driver = drv.make_driver(vehicle_params, **(gains or {}))
    elif gains:
        driver = dataclasses.replace(driver, **gains)
    driver = drv.validate(driver, where="base driver")
    names, values, sk = grid_points(grid, skills)
    if envelope_config is not None:
        fixed = [n for n in names if n in sp.BOUNDS]
        if fixed:
            raise ValueError(
                f"sweep: {', '.join(fixed)} set the fixed-limit profile, which the envelope "
                "profile does not use (sweep aggression or the car instead)"
            )
    res, extra, timing = batched_laps(
        track,
        vehicle_params,
        driver,
        limits,
        names,
        values,
        sk,
        config,
        n_steps,
        progress,
        mesh,
        envelope_config,
    )
    rows = []
    share = np.asarray(extra["roll_front_share"])
    t_prof = np.asarray(extra["profile_lap_time"])
    cost = np.asarray(jax.device_get(costs.objective(res)))
    # an invalid lap's ranking cost is the same for every driver and setup on this track:
    # the budget to cover it at 8 m/s (+ 20 s, n_steps_for without limits), or the laps'
    # own budget where a very slow target makes that longer (a valid lap finishes within it)
    crawl = simulate.n_steps_for(float(track.length), dataclasses.replace(config, t_max=None))
    time_budget = max(timing["n_steps"], crawl) * config.dt
    half_width = float(jnp.maximum(jnp.max(track.w_left), jnp.max(track.w_right)))
    rank = np.asarray(
        jax.device_get(
            costs.ranking_cost(
                res.summary.lap_time,
                res.summary.rms_offset,
                res.summary.valid,
                time_budget,
                half_width,
            )
        )
    )
    for i in range(len(sk)):
        row = {"index": i}
        for j, n in enumerate(names):
            row[n] = round(float(values[i, j]), 10)
        row.update(
            {
                "track": track_name,
                "length_m": round(float(track.length), 2),
                "vehicle": vehicle_name,
                "law": driver.law,
                "driver_skill": float(sk[i]),
                "roll_front_share": round(float(share[i]), 4),
            }
        )
        if "roll_front_share" in names:
            row["roll_front_share"] = round(float(values[i, names.index("roll_front_share")]), 10)
        row.update(metrics.lap_summary(res, index=i))
        row.update(
            {
                # the optimiser's default objective (docs/optimisation.md): lap time (the time
                # budget if unfinished) + 10 s/m RMS offset + 1000 /m^2 track-limit penalty
                "cost": metrics.finite_or_none(cost[i], 4),
                # the bounded cost that ranks laps (costs.ranking_cost): lap time + 10 s/m
                # RMS offset if valid, else the crawl budget + 10 s/m x the widest half-width
                "rank_cost": metrics.finite_or_none(rank[i], 4),
                "profile_lap_time_s": round(float(t_prof[i]), 4),
                "dt_s": config.dt,
                "method": config.method,
                "compile_s": round(timing["compile_s"], 3),
                "run_s": round(timing["run_s"], 4),
                # Ctrl-C stopped the batch: this lap is partial
                "status": "interrupted" if timing["interrupted"] else "finished",
            }
        )
        row["verdict"] = metrics.verdict(row)  # an interrupted lap says so
        rows.append(row)
    return (rows, res) if return_result else rows


#: The sweep name of the driver-noise seed (``DriverParams.noise_seed``).
SEED_NAME = "noise_seed"
#: Most seeds per setup of ``diffveh sweep --seeds``.
MAX_SEEDS = 1000


def seed_grid(grid: Mapping[str, Sequence[float]], n_seeds: int, driver: drv.DriverParams):
    """The grid with ``n_seeds`` noise seeds (0 .. n_seeds - 1) as its last swept axis, so
    each setup (a point of ``grid`` and a skill) is driven by ``n_seeds`` realisations of
    the driver's noise in one batch (``ValueError`` naming ``--seeds`` if the driver has no
    noise or ``noise_seed`` is already swept)."""
    if isinstance(n_seeds, bool) or int(n_seeds) != n_seeds or not 1 <= n_seeds <= MAX_SEEDS:
        raise ValueError(f"--seeds {n_seeds}: expected a whole number in [1, {MAX_SEEDS}]")
    if SEED_NAME in grid:
        raise ValueError(f"--seeds: {SEED_NAME} is swept by --param as well; give one of them")
    if float(driver.steer_noise_rad) == 0.0 and float(driver.pedal_noise) == 0.0:
        raise ValueError(
            "--seeds: the driver has no noise (steer_noise_rad = pedal_noise = 0: every seed "
            "gives the same lap); use a human profile (expert, average, novice) or a driver "
            "file with steer_noise_deg / pedal_noise"
        )
    return {**grid, SEED_NAME: np.arange(int(n_seeds), dtype=float)}


def seed_statistics(rows: list[dict], names: Sequence[str]) -> list[dict]:
    """Per setup (the swept values other than the seed, and the skill), the distribution over
    the noise seeds of the rows of a :func:`sweep` over :func:`seed_grid`:

    ``seeds``; ``valid_laps``, ``p_valid`` (the fraction of valid laps: completed, on track,
    not spun, finite); ``rank_cost_mean``, ``rank_cost_p90`` (the mean and 90th percentile
    over *every* seed of the ranking cost, :func:`diffveh.sim.costs.ranking_cost`: an invalid
    lap costs the crawl budget plus 10 s/m x the widest half-width), which rank the setups;
    ``cost_mean``, ``cost_p90`` (the same of the optimiser's objective: an unfinished lap
    costs its time budget, one off track its unbounded track-limit penalty);
    ``lap_time_mean_s``, ``lap_time_p90_s``, ``rms_offset_mean_m`` over the valid laps (None
    without one); and ``laps``, the rows. Setups in grid order.

    Example:
        >>> rows = [{"xi": 1.0, "noise_seed": s, "driver_skill": 1.0, "valid": s != 2,
        ...          "cost": 80.0 + s, "rank_cost": 80.0 + s if s != 2 else 300.0,
        ...          "lap_time_s": 79.0 + s, "rms_offset_m": 0.1,
        ...          "roll_front_share": 0.5} for s in range(4)]
        >>> st = seed_statistics(rows, ["xi", "noise_seed"])[0]
        >>> st["p_valid"], st["rank_cost_mean"], st["cost_mean"], st["lap_time_mean_s"]
        (0.75, 136.0, 81.5, 80.3333)
    """
    keys = [n for n in names if n != SEED_NAME] + ["driver_skill"]
    groups: dict = {}
    for r in rows:
        groups.setdefault(tuple(r[k] for k in keys), []).append(r)

    def stat(values, fn, digits=4):
        vals = np.asarray([v for v in values if v is not None], dtype=float)
        return round(float(fn(vals)), digits) if vals.size else None

    out = []
    for key, laps in groups.items():
        valid = [r for r in laps if r["valid"]]
        cost = [r["cost"] for r in laps]
        rank = [r["rank_cost"] for r in laps]
        out.append(
            {
                **dict(zip(keys, key, strict=True)),
                "roll_front_share": laps[0]["roll_front_share"],
                "seeds": len(laps),
                "valid_laps": len(valid),
                "p_valid": round(len(valid) / len(laps), 4),
                "rank_cost_mean": stat(rank, np.mean),
                "rank_cost_p90": stat(rank, lambda v: np.percentile(v, 90.0)),
                "cost_mean": stat(cost, np.mean),
                "cost_p90": stat(cost, lambda v: np.percentile(v, 90.0)),
                "lap_time_mean_s": stat([r["lap_time_s"] for r in valid], np.mean),
                "lap_time_p90_s": stat(
                    [r["lap_time_s"] for r in valid], lambda v: np.percentile(v, 90.0)
                ),
                "rms_offset_mean_m": stat([r["rms_offset_m"] for r in valid], np.mean, 5),
                "laps": laps,
            }
        )
    return out
