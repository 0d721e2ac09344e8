"""One closed-loop lap: driver + 10-DOF vehicle on a track, in a fixed-length ``lax.scan``.

The pose is carried in track (Frenet) coordinates, integrated with the vehicle (SPEC sec. 3):

    ds/dt    = (u cos(dpsi) - v sin(dpsi)) / (1 - n kappa(s))
    dn/dt    =  u sin(dpsi) + v cos(dpsi)
    ddpsi/dt =  dpsi_vehicle/dt - kappa(s) ds/dt

with ``n`` the lateral offset (left positive) and ``dpsi`` the heading error; they give offset
and heading error directly and smoothly (no nearest-point search in the loop, so costs are
smooth functions of the parameters). World x, y, psi are integrated too, for plots.

One step (:func:`step`) reads like the physics: preview and driver (the law's steering
command through the driver's reaction delay and steering lag,
:func:`diffveh.driving.driver.human_steer`; controls held over the step), then the vehicle model
(loads, tyres, body forces inside ``vehicle.evaluate``, the normal-load fixed point warm-started
from the previous step's solution), then the integrator. The lap starts at s = 0 on the line
at the reference speed and runs until the finish line or a step budget (static): the time
loop (:mod:`diffveh.numerics.loop`) is a ``while_loop`` over blocks of steps that ends when the lap
(under ``vmap``: every lap of the batch) is done (``SimConfig.early_exit``), or a ``scan``
over the whole budget that skips the steps after the finish (``lax.cond``), which reverse
mode goes through too. The lap time is the finish-line crossing
interpolated within its step, which is a differentiable function of the parameters.

Failures are data (SPEC sec. 7): leaving the track (|offset| beyond the half width), spinning
(|heading error| > 90 deg), and a non-finite state are flagged with the time and distance they
first happened; a non-finite state freezes the run at its last finite state so a batch goes on.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp

from diffveh.driving import driver as drv
from diffveh.driving import speed_profile as sp
from diffveh.driving.track import Track, interpolate
from diffveh.model import envelope, resistance, suspension, tire, vehicle, wheel
from diffveh.model.vehicle import LoadGuess, VehicleParams, VehicleState
from diffveh.numerics import fastmath, integrate, loop
from diffveh.numerics.safe import smooth_abs, smooth_max
from diffveh.sim import metrics
from diffveh.sim.metrics import SPIN_HEADING_RAD, LapMetrics, Summary

__all__ = [
    "SPIN_HEADING_RAD",
    "History",
    "LapCarry",
    "LapResult",
    "LapState",
    "SimConfig",
    "Summary",
    "controls",
    "initial_state",
    "lap_function",
    "n_steps_for",
    "reference_speed",
    "simulate_lap",
    "step",
]

#: Records per iteration of the early-exit loop (50 records = 500 steps = 1 s at the
#: defaults): the exit test and, under ``vmap``, the select over the history buffers are
#: paid once per block; a lap runs at most one block past its finish.
BLOCK_RECORDS = 50


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Static settings of a lap (hashable; one compilation per (track length, config)).

    Attributes:
        dt: [s] time step.
        method: integrator (``"rk4"``, ``"heun"``, ``"euler"``), see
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
        early_exit: end the time loop when every lap of a ``vmap``-ed batch is done, a
            ``while_loop`` over blocks of :data:`BLOCK_RECORDS` records (the batch path,
            :data:`diffveh.sim.batch.SWEEP_CONFIG`); forward mode (``jvp``) goes through it,
            reverse mode does not. Default False: a ``scan`` over the step budget whose
            steps after the finish are skipped by a ``lax.cond``, which works with every
            transformation and costs a single lap (or a ``jacfwd``, whose tangents share
            the primal's branch) next to nothing; under ``vmap`` over parameters the
            ``cond`` becomes a select and the batch runs its whole budget.
        jacking_passes: passes of the normal-load / jacking / compliance-steer fixed point
            per model evaluation, warm-started from the previous step's solution; None: the
            cold start of ``vehicle.n_jacking_iter`` passes (the SPEC's 10) at every
            evaluation. Two warm passes give the same lap as ten cold ones within 1 N of
            normal load (``tests/test_simulate.py``).
        vehicle: the vehicle model's static settings.
    """

    dt: float = 2e-3
    method: str = "rk4"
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
class LapState:
    """What a lap integrates: the vehicle state and the track-relative pose.

    Attributes:
        car: the :class:`~diffveh.model.vehicle.VehicleState`.
        s: () [m] distance travelled along the track since the start (not wrapped).
        n: () [m] lateral offset from the reference line, left positive.
        dpsi: () [rad] heading error psi - psi_track.
    """

    car: VehicleState
    s: jax.Array
    n: jax.Array
    dpsi: jax.Array


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class History:
    """A lap's time histories: one record every ``record_every`` steps (leading axis K; a
    leading batch axis before it in a batch), frozen after the finish.

    Attributes:
        t: (K,) [s] time.
        s: (K,) [m] distance along the track.
        x: (K,) [m] world x of the mass centre.
        y: (K,) [m] world y.
        offset: (K,) [m] lateral offset, left positive.
        heading_error: (K,) [rad] psi - psi_track.
        steer: (K,) [rad] steering command (road-wheel angle before roll / compliance steer).
        pedal: (K,) [-] throttle > 0 > brake.
        speed: (K,) [m/s] forward speed u.
        v_target: (K,) [m/s] the driver's target speed.
        lateral_velocity: (K,) [m/s] v.
        lateral_acceleration: (K,) [m/s^2].
        yaw_rate: (K,) [rad/s] r.
        roll: (K,) [rad] phi.
        pitch: (K,) [rad] theta.
        fz: (K, 4) [N] tyre normal loads.
        utilisation: (K, 4) [-] tyre utilisation.
        gear: (K,) [-] engaged gear (1-based).
        off_track: (K,) [bool] the mass centre is beyond a track edge.
        active: (K,) [bool] the record is before the finish (and the state finite).
    """

    t: jax.Array
    s: jax.Array
    x: jax.Array
    y: jax.Array
    offset: jax.Array
    heading_error: jax.Array
    steer: jax.Array
    pedal: jax.Array
    speed: jax.Array
    v_target: jax.Array
    lateral_velocity: jax.Array
    lateral_acceleration: jax.Array
    yaw_rate: jax.Array
    roll: jax.Array
    pitch: jax.Array
    fz: jax.Array
    utilisation: jax.Array
    gear: jax.Array
    off_track: jax.Array
    active: jax.Array


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class LapResult:
    """A simulated lap: its :class:`History` and its :class:`~diffveh.sim.metrics.Summary`.

    The summary's fields read directly too (``res.lap_time`` is ``res.summary.lap_time``),
    then the history's (``res.speed`` is ``res.history.speed``); ``res.off_track`` is the
    summary's flag, the per-record one is ``res.history.off_track``.

    Attributes:
        history: the time histories.
        summary: the lap's figures (lap time, flags, offsets, smooth cost terms).
    """

    history: History
    summary: Summary

    def __getattr__(self, name):
        # only called for names that are not fields; guard the fields themselves so that a
        # half-built object (unpickling, tree unflattening) cannot recurse
        if name.startswith("__") or name in ("history", "summary"):
            raise AttributeError(name)
        for part in (self.summary, self.history):
            if name in _FIELDS[type(part)]:
                return getattr(part, name)
        raise AttributeError(f"LapResult has no field {name!r}")


_FIELDS = {cls: {f.name for f in dataclasses.fields(cls)} for cls in (History, Summary)}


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
        done: () [bool] finished (or frozen at a non-finite state).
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
            t_ref = float(
                sp.profile_lap_time(track_or_length, reference_speed(track_or_length, limits, a))
            )
            t_max = 30.0 * math.ceil((1.3 * t_ref + 20.0) / 30.0)
        else:
            length = float(
                track_or_length.length if isinstance(track_or_length, Track) else track_or_length
            )
            t_max = 30.0 * math.ceil((length / 8.0 + 20.0) / 30.0)
    n = math.ceil(t_max / config.dt)
    return config.record_every * math.ceil(n / config.record_every)


def initial_state(vehicle_params: VehicleParams, track: Track, v0, curvature=None) -> LapState:
    """On the reference line at s = 0, heading along it at speed ``v0``, wheels rolling.

    The car starts in the linear model's steady turn of ``curvature`` (default: the track's
    at s = 0; a lap passes the driver's previewed target curvature)
    (:func:`diffveh.model.vehicle.steady_cornering_state`: yaw rate, lateral velocity, roll and
    tyre slips), so that a lap starting on a curve does not begin with a yaw and tyre-slip
    transient.
    """
    tp = interpolate(track, jnp.zeros(()))
    kappa = tp.curvature if curvature is None else curvature
    car = vehicle.steady_cornering_state(vehicle_params, v0, kappa)
    car = dataclasses.replace(car, x=tp.x, y=tp.y, psi=tp.heading)
    zero = jnp.zeros_like(car.u)
    return LapState(car=car, s=zero, n=zero, dpsi=zero)


def _frenet_rates(state: LapState, d_car: VehicleState, kappa):
    """ds/dt, dn/dt, d(dpsi)/dt of the track-relative pose (module docstring)."""
    c, s_ = fastmath.cos(state.dpsi), fastmath.sin(state.dpsi)
    u, v = state.car.u, state.car.v
    # 1 - n kappa stays positive on track; bounded smoothly away from 0 far off it
    scale = smooth_max(1.0 - state.n * kappa, 0.1, 0.05)
    s_dot = (u * c - v * s_) / scale
    n_dot = u * s_ + v * c
    return s_dot, n_dot, d_car.psi - kappa * s_dot


def _normalised_slip(vehicle_params: VehicleParams, car: VehicleState):
    """(4,) [-] each tyre's slip ratio over its peak slip ratio, ``|kappa| / kappa_p``
    (smooth), with the peak at the static loads (it changes by a few per cent over the loads
    of a lap for S1).

    The slip angle is left out on purpose: with ``sqrt((kappa / kappa_p)^2 + (alpha /
    alpha_p)^2)`` the ABS released the brakes whenever the car cornered near its limit, and
    the limit driver arrived too fast (thesis course, aggression 1.0: off track at 350 m and
    spun; docs/envelope.md section 3)."""
    tp = wheel.axle_tire(vehicle_params.wheels)
    w = suspension.static_corner_loads(vehicle_params.mass, vehicle_params.a, vehicle_params.b)
    kappa_p, _ = tire.peak_slips(tp, w)
    return smooth_abs(car.slip_long / kappa_p, 1e-6)


def controls(
    vehicle_params,
    driver,
    model,
    track,
    v_ref,
    state: LapState,
    memory: drv.DriverState,
    config: SimConfig,
):
    """The driver's commands at ``state``: (Controls, steer, pedal, preview, next memory).

    The law's steering command passes through the driver's reaction delay and steering lag
    (:func:`diffveh.driving.driver.human_steer`); ``model`` is the driver's internal model of the
    car.
    """
    pv = drv.preview(driver, track, v_ref, state.s, state.car.u)
    command = drv.lateral_control(
        driver, model, state.n, state.dpsi, state.car.u, state.car.r, pv.kappa_target
    )
    steer, memory = drv.human_steer(driver, memory, command, config.dt)
    if driver.speed_law == "feedforward":
        v_t, a_t = drv.reference_ahead(driver, track, v_ref, state.s, state.car.u)
        drive_force, brake_force = vehicle.full_pedal_forces(
            vehicle_params, state.car, smooth=config.smooth_gear
        )
        wh = vehicle_params.wheels
        front = vehicle_params.powertrain.drive_front_share
        driven = suspension.per_wheel(front, 1.0 - front) > 0.0
        mass = model.mass + 4.0 * wh.wheel_inertia / wh.wheel_radius**2
        resist = resistance.level_road_resistance(
            vehicle_params.resistance, vehicle_params.mass, state.car.u, vehicle.GRAVITY_MPS2
        )
        pedal = drv.feedforward_pedal(
            driver, mass, v_t, a_t, state.car.u, resist, drive_force, brake_force
        )
        pedal = drv.slip_control(driver, pedal, _normalised_slip(vehicle_params, state.car), driven)
        pv = dataclasses.replace(pv, v_target=v_t)
    else:
        pedal = drv.longitudinal_control(driver, pv.v_target, state.car.u)
    ctrl = vehicle.controls_from_pedals(
        vehicle_params, state.car, steer, pedal, smooth=config.smooth_gear
    )
    return ctrl, steer, pedal, pv, memory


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
):
    """One time step: driver, then the vehicle model, then the integrator.

    Returns:
        (next_state, vehicle outputs at the start of the step, steer, pedal, preview,
        next driver memory).
    """
    # driver: preview the track, the law's command through delay and lag, held over the step
    ctrl, steer, pedal, pv, memory = controls(
        vehicle_params, driver, model, track, v_ref, state, memory, config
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
        s_dot, n_dot, dpsi_dot = _frenet_rates(y, d_car, kappa)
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
        gear=vehicle.select_gear(vehicle_params, st.car.u) + 1,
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
        driver, model, state0.n, state0.dpsi, state0.car.u, state0.car.r, pv0.kappa_target
    )
    memory0 = drv.initial_driver_state(command0, config.dt)
    zero = jnp.zeros_like(state0.s)
    c = LapCarry(
        state=state0,
        memory=memory0,
        guess=vehicle.steady_load_guess(vehicle_params, v_ref[0], pv0.kappa_target),
        i=jnp.zeros((), jnp.int32),
        done=jnp.zeros((), bool),
        metrics=metrics.init(jnp.full_like(zero, t_budget)),
        last=None,
    )
    # the record layout, from one abstract evaluation (no computation; a step does not read
    # the last record)
    shapes = jax.eval_shape(
        lambda c: _live_step(vehicle_params, driver, model, track, v_ref, config, c)[1], c
    )
    last = jax.tree_util.tree_map(lambda sd: jnp.zeros(sd.shape, sd.dtype), shapes)
    return dataclasses.replace(c, last=last)


def _live_step(vehicle_params, driver, model, track, v_ref, config: SimConfig, c: LapCarry):
    """One step before the finish: (next carry, the record of its start state)."""
    st = c.state
    nxt, out, steer, pedal, pv, memory = step(
        vehicle_params, driver, model, track, v_ref, st, c.memory, c.guess, config
    )
    finite = _all_finite(nxt)
    # a non-finite step freezes the lap at its last finite state (so a batch goes on)
    nxt, memory = jax.tree_util.tree_map(
        lambda a, b: jnp.where(finite, a, b), (nxt, memory), (st, c.memory)
    )
    guess = jax.tree_util.tree_map(
        lambda a, b: jnp.where(finite, a, b), vehicle.load_guess(out), c.guess
    )
    tp = interpolate(track, st.s)
    excess = jnp.maximum(st.n - tp.w_left, -st.n - tp.w_right)
    length = track.length
    crossed = (nxt.s >= length) & (st.s < length) & finite
    frac = (length - st.s) / jnp.where(crossed, nxt.s - st.s, 1.0)
    t = c.i.astype(st.s.dtype) * config.dt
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
    )
    c2 = LapCarry(
        state=nxt,
        memory=memory,
        guess=guess,
        i=c.i + 1,
        done=c.done | crossed | ~finite,
        metrics=m,
        last=rec,
    )
    return c2, rec


def _frozen(c: LapCarry):
    """After the finish (or a non-finite state, or past the budget): repeat the last record."""
    return c, dataclasses.replace(c.last, active=jnp.zeros((), bool))


def _simulate(vehicle_params, driver, track, limits, config: SimConfig, n_steps: int):
    v_ref = reference_speed(track, limits, driver.aggression)
    # the driver's internal model of this car (fixed over the lap)
    model = drv.internal_model(vehicle_params, driver.multipliers)
    t_budget = n_steps * config.dt
    carry0 = _initial_carry(vehicle_params, driver, model, track, v_ref, config, t_budget)

    def live(c):
        return _live_step(vehicle_params, driver, model, track, v_ref, config, c)

    def one(c, _):
        return jax.lax.cond(c.done | (c.i >= n_steps), _frozen, live, c)

    if config.checkpoint:
        # reverse mode stores only each step's carry and recomputes the step (SPEC sec. 10:
        # 4.8x the forward time and < 1 GB instead of 12-20x and several GB)
        one = jax.checkpoint(one)

    def chunk(c, _):  # one recording interval: keep the record of its first step
        c, recs = jax.lax.scan(one, c, None, length=config.record_every)
        return c, jax.tree_util.tree_map(lambda r: r[0], recs)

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
    reached = jnp.arange(n_records) < n_run
    frozen = _frozen(final)[1]
    hist = jax.tree_util.tree_map(
        lambda h, f: jnp.where(reached.reshape((-1,) + (1,) * (h.ndim - 1)), h, f), hist, frozen
    )
    summary = metrics.finalise(final.metrics, final.state.s, t_budget)
    return LapResult(history=hist, summary=summary)


_simulate_jit = jax.jit(_simulate, static_argnames=("config", "n_steps"))


def simulate_lap(
    vehicle_params: VehicleParams,
    driver: drv.DriverParams,
    track: Track,
    limits: sp.SpeedProfileParams | None = None,
    config: SimConfig | None = None,
) -> LapResult:
    """Simulate one lap (jitted once per track length and config).

    Args:
        vehicle_params: the car.
        driver: the driver (gains and internal model), see
        :func:`diffveh.driving.driver.make_driver`.
        track: the processed track.
        limits: what the driver's reference speed is built from: fixed limits
            (:class:`~diffveh.driving.speed_profile.SpeedProfileParams`, the default ones if None)
            or
            the car's :class:`~diffveh.model.envelope.Envelope` (QSS profile at the driver's
            aggression).
        config: static settings (``SimConfig()`` if None).

    Returns:
        :class:`LapResult`.

    Example:
        >>> from diffveh import presets, driver, track_io
        >>> car = presets.get_preset("understeer")
        >>> trk, _ = track_io.load_track("windsor_f463")
        >>> res = simulate_lap(car, driver.make_driver(car), trk)
        >>> bool(res.completed)
        True
    """
    limits = sp.SpeedProfileParams() if limits is None else limits
    config = SimConfig() if config is None else config
    n_steps = n_steps_for(track, config, limits, driver.aggression)
    return _simulate_jit(vehicle_params, driver, track, limits, config, n_steps)


def lap_function(track: Track, config: SimConfig, n_steps: int):
    """A pure ``f(vehicle_params, driver, limits) -> LapResult`` for one track and config.

    Use it to ``vmap`` over any parameter leaf or to differentiate; ``n_steps`` must be
    static (e.g. :func:`n_steps_for` at the slowest limits of a batch or an optimisation).

    Example:
        >>> f = lap_function(trk, SimConfig(), n_steps_for(trk, SimConfig(), limits))
        >>> times = jax.vmap(lambda d: f(car, d, limits).lap_time)(drivers)
    """

    def f(vehicle_params, driver, limits):
        return _simulate(vehicle_params, driver, track, limits, config, n_steps)

    return f
