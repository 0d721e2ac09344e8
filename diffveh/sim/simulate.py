"""One closed-loop lap: driver + 10-DOF vehicle on a track, in a fixed-length time loop
(docs/physics.md section 9).

The loop integrates a :class:`~diffveh.sim.frenet.LapState`: the vehicle state and the pose
in track (Frenet) coordinates (:mod:`diffveh.sim.frenet`). One step (:func:`step`) reads like
the physics: preview and driver (:func:`~diffveh.sim.lap_controls.controls`: the law's
steering command through the driver's reaction delay and steering lag, one pedal signal;
controls held over the step), then the vehicle model (loads, tyres, body forces inside
``vehicle.evaluate``, the normal-load fixed point warm-started from the previous step's
solution), then the integrator. The lap starts at s = 0 on the line at the reference speed,
in the linear steady turn of the driver's previewed curvature, and runs until the finish line
or a step budget (static): the time loop (:mod:`diffveh.numerics.loop`) is a ``while_loop``
over blocks of steps that ends when the lap (under ``vmap``: every lap of the batch) is done
(``SimConfig.early_exit``), or a ``scan`` over the whole budget that skips the steps after the
finish (``lax.cond``), which reverse mode goes through too. The lap time is the finish-line
crossing interpolated within its step, which is a differentiable function of the parameters.

Failures are data (docs/physics.md section 9): leaving the track (|offset| beyond the half
width), spinning (|heading error| > 90 deg), a non-finite state and a diverged one (finite,
but beyond the physical bounds of :func:`diffveh.sim.metrics.bound_checks`) are flagged
with the distance they first happened; a non-finite or diverged step freezes the run at its
start (the last state finite and within the bounds) so a batch goes on, and a step that
would end :data:`RETIRE_EXCESS_M` beyond a track edge retires the lap at that step's start
(the last state near the track). What a lap returns is a
:class:`~diffveh.sim.lap_result.LapResult`.

Why this module is longer than 400 lines: the lap's static settings (:class:`SimConfig`), its
step budget and the time loop that uses them are one unit; the pose, the driver's commands
and the result containers live in :mod:`diffveh.sim.frenet`,
:mod:`diffveh.sim.lap_controls` and :mod:`diffveh.sim.lap_result`.
"""

from __future__ import annotations

import dataclasses
import math
import types

import jax
import jax.numpy as jnp
from jax.flatten_util import ravel_pytree

from diffveh.driving import driver as drv
from diffveh.driving import speed_profile as sp
from diffveh.driving.track import Track, interpolate
from diffveh.model import envelope, equilibrium, pedals, vehicle
from diffveh.model.vehicle import LoadGuess
from diffveh.numerics import integrate, loop, lowrank
from diffveh.sim import frenet, metrics
from diffveh.sim.frenet import LapState, initial_state
from diffveh.sim.lap_controls import controls
from diffveh.sim.lap_result import History, LapResult
from diffveh.sim.metrics import SPIN_HEADING_RAD, LapMetrics, Summary

__all__ = [
    "SPIN_HEADING_RAD",
    "History",
    "LapCarry",
    "LapContext",
    "LapResult",
    "LapState",
    "SimConfig",
    "Summary",
    "advance_lap",
    "controls",
    "finish_lap",
    "initial_state",
    "lap",
    "lap_function",
    "n_steps_for",
    "reference_speed",
    "start_lap",
    "step",
]

#: Records per iteration of the early-exit loop (50 records = 500 steps = 1 s at the
#: defaults): the exit test and, under ``vmap``, the select over the history buffers are
#: paid once per block; a lap runs at most one block past its finish.
BLOCK_RECORDS = 50

#: [m] How far beyond a track edge a lap is retired (:data:`diffveh.sim.metrics.RETIRE_EXCESS_M`).
RETIRE_EXCESS_M = metrics.RETIRE_EXCESS_M


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Static settings of a lap (hashable; with the step budget and the track's size bucket they
    fix the compiled program, :mod:`diffveh.sim.engine`).

    Attributes:
        dt: [s] time step.
        method: integrator (``"euler"``, the default: explicit Euler; ``"heun"``, ``"rk4"``), see
        :mod:`diffveh.numerics.integrate`.
        t_max: [s] simulated time budget (fixes the number of steps); None: chosen from the
            track length (see :func:`n_steps_for`).
        record_every: record the time histories every this many steps.
        smooth_gear: differentiable (softmax-weighted) gear choice and smooth pedal split
            instead of the hard ones. Default True: a shift then blends the two gears'
            torques over about +-0.5 m/s of road speed (0.2-0.5 s at the accelerations of a
            lap, the duration of a real upshift), so the drive torque, and with it the rear
            tyres' utilisation, has no step at a shift.
        checkpoint: ``jax.checkpoint`` each step, so reverse-mode gradients store one carry
            per step and recompute the step (no effect on forward runs).
        early_exit: the pure lap (:func:`lap`, what ``jit``/``grad``/``jacfwd`` take) ends its
            time loop when every lap of a ``vmap``-ed batch is done, a ``while_loop`` over
            blocks of :data:`BLOCK_RECORDS` records; forward mode (``jvp``) goes through it,
            reverse mode does not. Default False: a ``scan`` over the step budget whose
            steps after the finish are skipped by a ``lax.cond``, which works with every
            transformation. The lap engine (:mod:`diffveh.sim.engine`: ``simulate_lap``, the
            command line, every batch) stops at the finish whatever this says: its host loop
            ends after the chunk in which the last lap finished.
        jacking_passes: passes of the normal-load / jacking / compliance-steer fixed point
            per model evaluation, warm-started from the previous step's solution; None: the
            cold start of ``VehicleConfig.n_jacking_iter`` passes (10) at every
            evaluation. Two warm passes give the same lap as ten cold ones within 1 N of
            normal load (``tests/test_simulate.py``).
        vehicle: the vehicle model's static settings.
    """

    dt: float = integrate.DEFAULT_DT
    method: str = integrate.DEFAULT_METHOD
    t_max: float | None = None
    record_every: int = 10
    smooth_gear: bool = True
    checkpoint: bool = True
    early_exit: bool = False
    jacking_passes: int | None = 2
    vehicle: vehicle.VehicleConfig = vehicle.DEFAULT_CONFIG

    def __post_init__(self):
        integrate.IntegratorConfig(method=self.method, dt=self.dt)  # validates both
        if self.record_every < 1:
            raise ValueError(f"record_every: expected a positive integer, got {self.record_every}")
        if self.jacking_passes is not None and self.jacking_passes < 1:
            raise ValueError(
                f"jacking_passes: expected a positive integer or None, got {self.jacking_passes}"
            )
        if self.t_max is not None and not self.t_max > 0:
            raise ValueError(f"t_max: expected a positive time in s, got {self.t_max}")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class LapCarry:
    """What the time loop carries from step to step.

    Attributes:
        state: the integrated :class:`LapState`.
        memory: the driver's :class:`~diffveh.driving.driver.DriverState` (delay line, lag).
        guess: the normal-load fixed point's warm start (:class:`~diffveh.model.vehicle.LoadGuess`).
        i: () [-] int32 step index; the time is ``i dt`` (not a running sum, which drifts
            by tens of ms over a lap in float32).
        done: () [bool] finished (or frozen: a non-finite or diverged step, a retired lap).
        metrics: the running :class:`~diffveh.sim.metrics.LapMetrics`.
        last: the last live record (one :class:`History` entry), repeated after the finish.
    """

    state: LapState
    memory: drv.DriverState
    guess: LoadGuess
    i: jax.Array
    done: jax.Array
    metrics: LapMetrics
    last: History


def n_steps_for(track_or_length, config: SimConfig, limits=None, aggression=None) -> int:
    """Number of steps of a lap (static): ``t_max / dt`` rounded up to whole records.

    Without ``config.t_max`` the time budget is 1.3 times the reference profile's lap time
    plus 20 s when ``limits`` are given (concrete), else the time to cover the track at 8 m/s
    plus 20 s; either is rounded up to 30 s so that small changes of the limits or the track
    keep the compiled shape.

    Args:
        track_or_length: a :class:`~diffveh.driving.track.Track` or its length [m].
        config: the lap settings.
        limits: optional concrete :class:`~diffveh.driving.speed_profile.SpeedProfileParams` or
            :class:`~diffveh.model.envelope.Envelope`.
        aggression: the lowest aggression of the laps when ``limits`` is an envelope (default
            1.0).
    """
    t_max = config.t_max
    if t_max is None:
        if limits is not None and isinstance(track_or_length, Track):
            a = 1.0 if aggression is None else float(aggression)
            with jax.ensure_compile_time_eval():  # concrete even inside a traced function
                t_ref = float(reference_lap_time(track_or_length, limits, a))
            t_max = 30.0 * math.ceil((1.3 * t_ref + 20.0) / 30.0)
        else:
            length = float(
                track_or_length.length if isinstance(track_or_length, Track) else track_or_length
            )
            t_max = 30.0 * math.ceil((length / 8.0 + 20.0) / 30.0)
    n = math.ceil(t_max / config.dt)
    return config.record_every * math.ceil(n / config.record_every)


def step(
    vehicle_params,
    driver,
    model,
    track,
    v_ref,
    state: LapState,
    memory,
    guess: LoadGuess,
    config: SimConfig,
    noise=None,
):
    """One time step: driver, then the vehicle model, then the integrator.

    ``noise``: (2,) [-] the driver's unit noise at this step
    (:func:`diffveh.driving.driver.noise_at`; None: none).

    Returns:
        (next_state, vehicle outputs at the start of the step, steer, pedal, preview,
        next driver memory).
    """
    # driver: preview the track, the law's command through delay and lag, held over the step
    ctrl, steer, pedal, pv, memory = controls(
        vehicle_params, driver, model, track, v_ref, state, memory, config, noise
    )
    # the normal-load fixed point: a few passes from the last step's solution, or cold
    if config.jacking_passes is None:
        vcfg, start = config.vehicle, None
    else:
        vcfg = dataclasses.replace(config.vehicle, n_jacking_iter=config.jacking_passes)
        start = guess

    # vehicle: loads, tyres, body forces and wheel spin; plus the track-relative pose
    def rhs(y: LapState, t):
        d_car, out = vehicle.evaluate(y.car, ctrl, vehicle_params, vcfg, start)
        kappa = interpolate(track, y.s).curvature
        s_dot, n_dot, dpsi_dot = frenet.pose_rates(y, d_car, kappa)
        return LapState(car=d_car, s=s_dot, n=n_dot, dpsi=dpsi_dot), out

    # integrate: one fixed step of the chosen scheme (outputs from its first stage)
    nxt, out = integrate.step(rhs, state, 0.0, config.dt, config.method, has_aux=True)
    return nxt, out, steer, pedal, pv, memory


def _all_finite(tree):
    leaves = jax.tree_util.tree_leaves(tree)
    return jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in leaves]))


def reference_speed(track: Track, limits, aggression):
    """(M,) [m/s] the reference speed the driver follows.

    ``limits`` is either a :class:`~diffveh.driving.speed_profile.SpeedProfileParams` (the
    fixed-limit
    profile, :func:`~diffveh.driving.speed_profile.speed_profile`, which ignores ``aggression``) or
    the
    car's :class:`~diffveh.model.envelope.Envelope` (the QSS profile,
    :func:`~diffveh.driving.speed_profile.envelope_profile`, at the driver's ``aggression``).
    """
    if isinstance(limits, envelope.Envelope):
        return sp.envelope_profile(track, limits, aggression)
    return sp.speed_profile(track, limits)


def reference_table(track: Track, limits, v_ref) -> lowrank.LowRank:
    """The reference speed as every step reads it (:mod:`diffveh.numerics.lowrank`).

    On the fixed-limit profile the table carries its Jacobian to the four limits, so a
    reverse-mode gradient through the time loop accumulates a (4,) cotangent per step
    instead of one of every profile sample (docs/performance.md, "Gradients"). The
    envelope's profile depends on the whole g-g-v table (hundreds of values): it is read
    as a plain array (``v_ref``).
    """
    if isinstance(limits, envelope.Envelope):
        return lowrank.constant(v_ref)
    theta, unravel = ravel_pytree(limits)
    return lowrank.of(lambda th: sp.speed_profile(track, unravel(th)), theta)


@jax.jit
def reference_lap_time(track: Track, limits, aggression):
    """[s] the reference profile's lap time (one small program per track size bucket)."""
    return sp.profile_lap_time(track, reference_speed(track, limits, aggression))


def _record(vehicle_params, c: LapCarry, t, out, steer, pedal, pv, excess) -> History:
    """The history entry of the state at the start of a step (at time ``t``)."""
    st = c.state
    return History(
        t=t,
        s=st.s,
        x=st.car.x,
        y=st.car.y,
        offset=st.n,
        heading_error=st.dpsi,
        steer=steer,
        pedal=pedal,
        speed=st.car.u,
        v_target=pv.v_target,
        lateral_velocity=st.car.v,
        lateral_acceleration=out.ay,
        yaw_rate=st.car.r,
        roll=st.car.phi,
        pitch=st.car.theta,
        fz=out.fz,
        utilisation=out.utilisation,
        gear=pedals.select_gear(vehicle_params, st.car.u) + 1,
        off_track=excess > 0,
        active=~c.done,
    )


def _initial_carry(vehicle_params, driver, model, track, v_ref, config, t_budget) -> LapCarry:
    """The carry at s = 0: in the steady turn the driver aims for (its previewed curvature
    at the start), steering that command for as long as it remembers, with the linear
    steady turn's loads as the first warm start (no tyre evaluation here: one copy of the
    model in the compiled lap)."""
    pv0 = drv.preview(driver, track, v_ref, jnp.zeros_like(v_ref[0]), v_ref[0])
    state0 = initial_state(vehicle_params, track, v_ref[0], pv0.kappa_target)
    command0 = drv.lateral_control(
        driver,
        model,
        state0.n,
        state0.dpsi,
        state0.car.u,
        state0.car.r,
        pv0.kappa_target,
        lateral_velocity=state0.car.v,
    )
    memory0 = drv.initial_driver_state(command0, config.dt)
    zero = jnp.zeros_like(state0.s)
    c = LapCarry(
        state=state0,
        memory=memory0,
        guess=equilibrium.steady_load_guess(vehicle_params, v_ref[0], pv0.kappa_target),
        i=jnp.zeros((), jnp.int32),
        done=jnp.zeros((), bool),
        metrics=metrics.init(jnp.full_like(zero, t_budget)),
        last=None,
    )
    # the record layout: a record of the start state with zero outputs (a step does not read
    # the last record; building it here costs no trace of the step)
    four = jnp.zeros((4,), zero.dtype)
    out = types.SimpleNamespace(ay=zero, fz=four, utilisation=four)
    last = _record(vehicle_params, c, zero, out, zero, zero, _preview_zero(zero), zero)
    last = jax.tree_util.tree_map(jnp.zeros_like, last)
    return dataclasses.replace(c, last=last)


def _preview_zero(zero):
    """A stand-in preview with a zero target speed (the record layout's)."""
    return types.SimpleNamespace(v_target=zero)


def _edge_excess(track, s, n):
    """[m] how far the offset ``n`` lies beyond the nearer edge at ``s`` (< 0: on track)."""
    tp = interpolate(track, s)
    return jnp.maximum(n - tp.w_left, -n - tp.w_right)


def _live_step(vehicle_params, driver, ctx, track, config: SimConfig, c: LapCarry):
    """One step before the finish: (next carry, the record of its start state)."""
    st = c.state
    t = c.i.astype(st.s.dtype) * config.dt
    noise = drv.noise_at(ctx.noise, t)
    nxt, out, steer, pedal, pv, memory = step(
        vehicle_params,
        driver,
        ctx.model,
        track,
        ctx.reference,
        st,
        c.memory,
        c.guess,
        config,
        noise,
    )
    finite = _all_finite(nxt)
    # a finite step beyond the physical bounds (speed, acceleration, yaw rate, body angles,
    # step length: metrics.bound_checks) has diverged; a flag, so no gradient flows
    # through it, and the lap freezes at the step's start, the last state within them
    bounded = metrics.bound_checks(
        st, nxt, out.ax, out.ay, vehicle_params.wheels.wheel_radius, config.dt
    )
    diverged = finite & ~jnp.all(bounded)
    excess = _edge_excess(track, st.s, st.n)
    # a step that ends RETIRE_EXCESS_M beyond an edge retires the lap at its start state,
    # the last one near the track (a car that diverges can land kilometres away in a step)
    retire = (
        finite
        & ~diverged
        & (_edge_excess(track, jnp.where(finite, nxt.s, st.s), nxt.n) > RETIRE_EXCESS_M)
    )
    excess = jnp.where(retire, jnp.maximum(excess, RETIRE_EXCESS_M), excess)
    # a non-finite, diverged or retiring step freezes the lap at its start state (so a batch
    # goes on; the step's result, selected away by the where, gets a zero cotangent)
    keep = finite & ~diverged & ~retire
    nxt, memory = jax.tree_util.tree_map(
        lambda a, b: jnp.where(keep, a, b), (nxt, memory), (st, c.memory)
    )
    guess = jax.tree_util.tree_map(
        lambda a, b: jnp.where(keep, a, b), vehicle.load_guess(out), c.guess
    )
    length = track.length
    crossed = (nxt.s >= length) & (st.s < length) & finite
    frac = (length - st.s) / jnp.where(crossed, nxt.s - st.s, 1.0)
    rec = _record(vehicle_params, c, t, out, steer, pedal, pv, excess)
    m = metrics.update(
        c.metrics,
        t=t,
        dt=config.dt,
        s=st.s,
        n=st.n,
        dpsi=st.dpsi,
        excess=excess,
        ay=out.ay,
        utilisation=out.utilisation,
        crossed=crossed,
        frac=frac,
        finite=finite,
        u=st.car.u,
        diverged=diverged,
        bound=jnp.argmin(bounded),
    )
    c2 = LapCarry(
        state=nxt,
        memory=memory,
        guess=guess,
        i=c.i + 1,
        done=c.done | crossed | ~finite | diverged | retire | (excess > RETIRE_EXCESS_M),
        metrics=m,
        last=rec,
    )
    return c2, rec


def _frozen(c: LapCarry):
    """After the finish (or a non-finite state, or past the budget): repeat the last record."""
    return c, dataclasses.replace(c.last, active=jnp.zeros((), bool))


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class LapContext:
    """What a lap computes once, at its start, and every step reads.

    Attributes:
        v_ref: (N,) [m/s] the reference speed profile at the track's samples.
        reference: the same profile as the steps read it (:func:`reference_table`).
        model: the driver's internal model of the car (fixed over the lap).
        noise: (K, 2) [-] the driver's unit noise at the knots of
            :func:`diffveh.driving.driver.noise_sequence` over the lap's time budget.
    """

    v_ref: jax.Array
    reference: lowrank.LowRank
    model: drv.InternalModel
    noise: jax.Array


def start_lap(vehicle_params, driver, track, limits, config: SimConfig, n_steps: int):
    """The lap's :class:`LapContext` and its carry at s = 0 (traceable; ``n_steps`` static)."""
    v_ref = reference_speed(track, limits, driver.aggression)
    # the driver's belief about the car, and the gains it designs from it (crossover law)
    model = drv.with_gain_schedule(driver, drv.internal_model(vehicle_params, driver.multipliers))
    t_budget = n_steps * config.dt
    carry0 = _initial_carry(vehicle_params, driver, model, track, v_ref, config, t_budget)
    # the driver's noise over the whole budget (one realisation per seed)
    noise = drv.noise_sequence(driver, drv.noise_knots(t_budget))
    reference = reference_table(track, limits, v_ref)
    return LapContext(v_ref=v_ref, reference=reference, model=model, noise=noise), carry0


def _interval(vehicle_params, driver, track, ctx: LapContext, config: SimConfig, n_steps: int):
    """One recording interval, ``(carry, k) -> (carry, record of its first step)``."""

    def live(c):
        return _live_step(vehicle_params, driver, ctx, track, config, c)

    def one(c, _):
        return jax.lax.cond(c.done | (c.i >= n_steps), _frozen, live, c)

    if config.checkpoint:
        # reverse mode stores only each step's carry and recomputes the step (memory of one
        # carry per step; docs/performance.md, "Gradients")
        one = jax.checkpoint(one)

    def chunk(c, _):
        c, recs = jax.lax.scan(one, c, None, length=config.record_every)
        return c, jax.tree_util.tree_map(lambda r: r[0], recs)

    return chunk


def advance_lap(
    vehicle_params,
    driver,
    track,
    ctx: LapContext,
    carry: LapCarry,
    config: SimConfig,
    n_steps: int,
    n_records: int,
):
    """Advance a lap by ``n_records`` recording intervals (a ``scan``; traceable, both
    ``n_steps`` and ``n_records`` static): ``(carry, History with leading axis n_records)``.

    Steps past the finish or past ``n_steps`` repeat the last record (``active`` False), so
    :func:`start_lap`, then :func:`advance_lap` until ``carry.done``, then
    :func:`finish_lap` gives the lap of :func:`lap` in pieces (the command line
    runs it so, to show progress and to stop on Ctrl-C: :mod:`diffveh.sim.chunked`).
    """
    chunk = _interval(vehicle_params, driver, track, ctx, config, n_steps)
    return jax.lax.scan(chunk, carry, None, length=n_records)


def finish_lap(carry: LapCarry, config: SimConfig, n_steps: int):
    """The lap's :class:`Summary` from its last carry, and the record repeated after the
    finish (the frozen last record)."""
    summary = metrics.finalise(carry.metrics, carry.state.s, n_steps * config.dt)
    return summary, _frozen(carry)[1]


def lap(vehicle_params, driver, track, limits, config: SimConfig, n_steps: int) -> LapResult:
    """The pure lap: :func:`start_lap`, then every recording interval, then
    :func:`finish_lap`, in one traceable function of (car, driver, track, limits) (the
    time loop :mod:`diffveh.numerics.loop`; ``config`` and ``n_steps`` static). ``jit``,
    ``vmap``, ``grad`` and ``jacfwd`` take it; :func:`diffveh.sim.engine.simulate_lap` runs
    the same pieces compiled, in chunks from the host."""
    ctx, carry0 = start_lap(vehicle_params, driver, track, limits, config, n_steps)
    chunk = _interval(vehicle_params, driver, track, ctx, config, n_steps)
    n_records = n_steps // config.record_every
    final, hist, n_run = loop.run(
        chunk,
        carry0,
        n_records,
        stop=lambda c: c.done,
        early_exit=config.early_exit,
        block=BLOCK_RECORDS,
    )
    # records the loop never reached (it stopped early): the frozen last record
    summary, frozen = finish_lap(final, config, n_steps)
    reached = jnp.arange(n_records) < n_run
    hist = jax.tree_util.tree_map(
        lambda h, f: jnp.where(reached.reshape((-1,) + (1,) * (h.ndim - 1)), h, f), hist, frozen
    )
    return LapResult(history=hist, summary=summary)


def lap_function(track: Track, config: SimConfig, n_steps: int):
    """A pure ``f(vehicle_params, driver, limits) -> LapResult`` for one track and config.

    Use it to ``jit``, ``vmap`` over any parameter leaf (``jax.vmap(lambda d: f(car, d,
    limits).summary.lap_time)(drivers)``) or to differentiate; ``n_steps`` must be static (e.g.
    :func:`n_steps_for` at the slowest limits of a batch or an optimisation).

    Example:
        >>> import dataclasses
        >>> import numpy as np
        >>> from diffveh.driving import centreline, driver
        >>> from diffveh.io import presets
        >>> ring = centreline.process(centreline.circle_points(50.0, 100), np.full(100, 4.0),
        ...                           np.full(100, 4.0), correct_widths=False)
        >>> car, limits = presets.default_car(), sp.SpeedProfileParams()
        >>> f = lap_function(ring, SimConfig(), n_steps_for(ring, SimConfig(), limits))
        >>> d = driver.make_driver(car)
        >>> def lap_time(kp):
        ...     return f(car, dataclasses.replace(d, kp=kp), limits).summary.lap_time
        >>> bool(10.0 < jax.jit(lap_time)(d.kp) < 30.0)  # 314 m at about 18 m/s
        True
    """

    def f(vehicle_params, driver, limits):
        return lap(vehicle_params, driver, track, limits, config, n_steps)

    return f
