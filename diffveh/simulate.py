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
:func:`diffveh.driver.human_steer`; controls held over the step), then the vehicle model
(loads, tyres, body forces inside ``vehicle.evaluate``), then the integrator. The lap starts
at s = 0 on the line at the reference speed, runs a fixed number of steps (static), and stops
integrating after the finish line (a done mask; ``lax.cond`` skips the work). The lap time is
the finish-line crossing interpolated within its step, which is a differentiable function of
the parameters.

Failures are data (SPEC sec. 7): leaving the track (|offset| beyond the half width), spinning
(|heading error| > 90 deg), and a non-finite state are flagged with the time and distance they
first happened; a non-finite state freezes the run at its last finite state so a batch goes on.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp

from diffveh import driver as drv
from diffveh import envelope, integrate, resistance, suspension, tire, vehicle, wheel
from diffveh import speed_profile as sp
from diffveh.safe import smooth_abs, smooth_max
from diffveh.track import Track, interpolate
from diffveh.vehicle import VehicleParams, VehicleState

#: Heading error beyond which the car counts as spun [rad].
SPIN_HEADING_RAD = 0.5 * math.pi
#: [m] temperature of the smooth (log-mean-exp) peak offset.
PEAK_TAU_M = 0.02
#: [m] smoothing width of the track-limit penalty's softplus.
PENALTY_TAU_M = 0.05


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """Static settings of a lap (hashable; one compilation per (track length, config)).

    Attributes:
        dt: [s] time step.
        method: integrator (``"rk4"``, ``"heun"``, ``"euler"``), see :mod:`diffveh.integrate`.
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
        vehicle: the vehicle model's static settings.
    """

    dt: float = 2e-3
    method: str = "rk4"
    t_max: float | None = None
    record_every: int = 10
    smooth_gear: bool = True
    checkpoint: bool = True
    vehicle: vehicle.VehicleConfig = vehicle.DEFAULT_CONFIG

    def __post_init__(self):
        integrate.IntegratorConfig(method=self.method, dt=self.dt)  # validates both
        if self.record_every < 1:
            raise ValueError(f"record_every: expected a positive integer, got {self.record_every}")
        if self.t_max is not None and not self.t_max > 0:
            raise ValueError(f"t_max: expected a positive time in s, got {self.t_max}")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class LapState:
    """What a lap integrates: the vehicle state and the track-relative pose.

    Attributes:
        car: the :class:`~diffveh.vehicle.VehicleState`.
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
class LapResult:
    """Time histories (leading axis: records) and the lap's summary.

    Histories (each (K,) or (K, 4), recorded every ``record_every`` steps, frozen after
    the finish): ``t`` [s], ``s`` [m], ``x``, ``y`` [m] world position, ``offset`` [m],
    ``heading_error`` [rad], ``steer`` [rad], ``pedal`` [-] (throttle > 0 > brake),
    ``speed`` [m/s] forward speed u, ``v_target`` [m/s], ``lateral_velocity`` [m/s],
    ``lateral_acceleration`` [m/s^2], ``yaw_rate`` [rad/s], ``roll`` [rad], ``pitch`` [rad],
    ``fz`` (K, 4) [N], ``utilisation`` (K, 4) [-], ``gear`` [-] (1-based), ``off_track`` [bool],
    ``active`` [bool] (before the finish).

    Summary: ``lap_time`` [s] (interpolated finish crossing; ``t_max`` if not finished),
    ``completed``, ``off_track``, ``off_track_s`` [m] (first distance off track, nan if never),
    ``spun``, ``spin_s`` [m], ``non_finite``, ``rms_offset`` [m], ``max_abs_offset`` [m],
    ``max_lateral_acceleration`` [m/s^2], ``max_utilisation`` [-], ``max_excess_offset`` [m]
    (largest distance beyond a track edge, 0 if never), ``distance`` [m];
    smooth versions for costs: ``smooth_max_offset`` [m] = tau log(mean(exp(|n| / tau)))
    with tau = :data:`PEAK_TAU_M` (between the mean and the peak of |n|, within
    tau log(N) of the peak), ``track_limit_penalty`` [m^2 s] = integral over the lap of
    (tau_p softplus(excess / tau_p))^2 with tau_p = :data:`PENALTY_TAU_M`.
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
    off_track_flag: jax.Array
    active: jax.Array
    lap_time: jax.Array
    completed: jax.Array
    off_track: jax.Array
    off_track_s: jax.Array
    spun: jax.Array
    spin_s: jax.Array
    non_finite: jax.Array
    rms_offset: jax.Array
    max_abs_offset: jax.Array
    max_lateral_acceleration: jax.Array
    max_utilisation: jax.Array
    max_excess_offset: jax.Array
    smooth_max_offset: jax.Array
    track_limit_penalty: jax.Array
    distance: jax.Array


def n_steps_for(track_or_length, config: SimConfig, limits=None, aggression=None) -> int:
    """Number of steps of a lap (static): ``t_max / dt`` rounded up to whole records.

    Without ``config.t_max`` the time budget is 1.3 times the reference profile's lap time
    plus 20 s when ``limits`` are given (concrete), else the time to cover the track at 8 m/s
    plus 20 s; either is rounded up to 30 s so that small changes of the limits or the track
    keep the compiled shape.

    Args:
        track_or_length: a :class:`~diffveh.track.Track` or its length [m].
        config: the lap settings.
        limits: optional concrete :class:`~diffveh.speed_profile.SpeedProfileParams` or
            :class:`~diffveh.envelope.Envelope`.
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
    (:func:`diffveh.vehicle.steady_cornering_state`: yaw rate, lateral velocity, roll and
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
    c, s_ = jnp.cos(state.dpsi), jnp.sin(state.dpsi)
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
    (:func:`diffveh.driver.human_steer`); ``model`` is the driver's internal model of the car.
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


def _step_with_aux(f, y, dt, method):
    """One integrator step of ``f(y) -> (dy, aux)``; also returns ``aux`` at the start state.

    Every scheme in :mod:`diffveh.integrate` evaluates its first stage at ``(y, t)`` first, so
    the first call's ``aux`` (captured while tracing) is the outputs at the start of the step:
    recording them costs no extra model evaluation.
    """
    first = []

    def plain(yy, t):
        dy, aux = f(yy)
        if not first:
            first.append(aux)
        return dy

    y_next = integrate.step(plain, y, 0.0, dt, method)
    return y_next, first[0]


def step(vehicle_params, driver, model, track, v_ref, state: LapState, memory, config: SimConfig):
    """One time step: driver, then the vehicle model, then the integrator.

    Returns:
        (next_state, vehicle outputs at the start of the step, steer, pedal, preview,
        next driver memory).
    """
    # driver: preview the track, the law's command through delay and lag, held over the step
    ctrl, steer, pedal, pv, memory = controls(
        vehicle_params, driver, model, track, v_ref, state, memory, config
    )

    # vehicle: loads, tyres, body forces and wheel spin; plus the track-relative pose
    def rhs(y: LapState):
        d_car, out = vehicle.evaluate(y.car, ctrl, vehicle_params, config.vehicle)
        kappa = interpolate(track, y.s).curvature
        s_dot, n_dot, dpsi_dot = _frenet_rates(y, d_car, kappa)
        return LapState(car=d_car, s=s_dot, n=n_dot, dpsi=dpsi_dot), out

    # integrate: one fixed step of the chosen scheme
    nxt, out = _step_with_aux(rhs, state, config.dt, config.method)
    return nxt, out, steer, pedal, pv, memory


def _all_finite(tree):
    leaves = jax.tree_util.tree_leaves(tree)
    return jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in leaves]))


def reference_speed(track: Track, limits, aggression):
    """(M,) [m/s] the reference speed the driver follows.

    ``limits`` is either a :class:`~diffveh.speed_profile.SpeedProfileParams` (the fixed-limit
    profile, :func:`~diffveh.speed_profile.speed_profile`, which ignores ``aggression``) or the
    car's :class:`~diffveh.envelope.Envelope` (the QSS profile,
    :func:`~diffveh.speed_profile.envelope_profile`, at the driver's ``aggression``).
    """
    if isinstance(limits, envelope.Envelope):
        return sp.envelope_profile(track, limits, aggression)
    return sp.speed_profile(track, limits)


def _simulate(vehicle_params, driver, track, limits, config: SimConfig, n_steps: int):
    v_ref = reference_speed(track, limits, driver.aggression)
    length = track.length
    dt = config.dt
    # Start in the steady turn the driver aims for (its previewed curvature at s = 0).
    pv0 = drv.preview(driver, track, v_ref, jnp.zeros_like(v_ref[0]), v_ref[0])
    state0 = initial_state(vehicle_params, track, v_ref[0], pv0.kappa_target)
    # the driver's internal model of this car (fixed over the lap)
    model = drv.internal_model(vehicle_params, driver.multipliers)
    # ... who has been steering its present command for as long as it remembers (the start
    # state is at s = 0 and speed v_ref[0], where pv0 was read)
    command0 = drv.lateral_control(
        driver, model, state0.n, state0.dpsi, state0.car.u, state0.car.r, pv0.kappa_target
    )
    nan = jnp.full((), jnp.nan, dtype=state0.s.dtype)

    carry0 = {
        "state": state0,
        "memory": drv.initial_driver_state(command0, dt),
        "t": jnp.zeros_like(state0.s),
        "done": jnp.zeros((), bool),
        "lap_time": jnp.full_like(state0.s, n_steps * dt),
        "off_s": nan,
        "spin_s": nan,
        "non_finite": jnp.zeros((), bool),
        "sum_n2": jnp.zeros_like(state0.s),
        "count": jnp.zeros_like(state0.s),
        "max_n": jnp.zeros_like(state0.s),
        "max_ay": jnp.zeros_like(state0.s),
        "max_util": jnp.zeros_like(state0.s),
        "max_excess": jnp.zeros_like(state0.s),
        # smooth cost accumulators (differentiable; see LapResult and diffveh.costs)
        "lse_n": jnp.full_like(state0.s, -jnp.inf),
        "penalty": jnp.zeros_like(state0.s),
    }

    def record_of(c, out, steer, pedal, pv, excess):
        st = c["state"]
        return {
            "t": c["t"],
            "s": st.s,
            "x": st.car.x,
            "y": st.car.y,
            "offset": st.n,
            "heading_error": st.dpsi,
            "steer": steer,
            "pedal": pedal,
            "speed": st.car.u,
            "v_target": pv.v_target,
            "lateral_velocity": st.car.v,
            "lateral_acceleration": out.ay,
            "yaw_rate": st.car.r,
            "roll": st.car.phi,
            "pitch": st.car.theta,
            "fz": out.fz,
            "utilisation": out.utilisation,
            "gear": vehicle.select_gear(vehicle_params, st.car.u) + 1,
            "off_track": excess > 0,
            "active": ~c["done"],
        }

    def live_step(c):
        st = c["state"]
        nxt, out, steer, pedal, pv, memory = step(
            vehicle_params, driver, model, track, v_ref, st, c["memory"], config
        )
        finite = _all_finite(nxt)
        nxt, memory = jax.tree_util.tree_map(
            lambda a, b: jnp.where(finite, a, b), (nxt, memory), (st, c["memory"])
        )
        tp = interpolate(track, st.s)
        excess = jnp.maximum(st.n - tp.w_left, -st.n - tp.w_right)
        off_now = excess > 0
        spin_now = jnp.abs(st.dpsi) > SPIN_HEADING_RAD
        crossed = (nxt.s >= length) & (st.s < length) & finite
        frac = (length - st.s) / jnp.where(crossed, nxt.s - st.s, 1.0)
        c2 = dict(c)
        c2["state"] = nxt
        c2["memory"] = memory
        c2["t"] = c["t"] + dt
        c2["lap_time"] = jnp.where(crossed, c["t"] + frac * dt, c["lap_time"])
        c2["done"] = c["done"] | crossed | ~finite
        c2["non_finite"] = c["non_finite"] | ~finite
        c2["off_s"] = jnp.where(off_now & jnp.isnan(c["off_s"]), st.s, c["off_s"])
        c2["spin_s"] = jnp.where(spin_now & jnp.isnan(c["spin_s"]), st.s, c["spin_s"])
        # Offset statistics weighted by the time each step spends before the finish line: the
        # crossing step counts with its fraction, so RMS and smooth peak are continuous in
        # the finish time (an integer step count jumps when the crossing moves a step).
        weight = jnp.where(crossed, frac, 1.0)
        c2["sum_n2"] = c["sum_n2"] + weight * st.n * st.n
        c2["count"] = c["count"] + weight
        c2["max_n"] = jnp.maximum(c["max_n"], jnp.abs(st.n))
        c2["max_ay"] = jnp.maximum(c["max_ay"], jnp.abs(out.ay))
        c2["max_util"] = jnp.maximum(c["max_util"], jnp.max(out.utilisation))
        c2["max_excess"] = jnp.maximum(c["max_excess"], excess)
        # running log-sum-exp of |n| / tau for the smooth peak offset
        abs_n = smooth_abs(st.n, 1e-3) / PEAK_TAU_M
        c2["lse_n"] = jnp.logaddexp(c["lse_n"], abs_n + jnp.log(weight + 1e-30))
        # track-limit penalty: integral of a softplus excess squared [m^2 s]
        soft = PENALTY_TAU_M * jax.nn.softplus(excess / PENALTY_TAU_M)
        c2["penalty"] = c["penalty"] + soft * soft * dt
        return c2, record_of(c, out, steer, pedal, pv, excess)

    def live(c):
        c2, rec = live_step(c)
        c2["last"] = rec
        return c2, rec

    def frozen(c):  # after the finish (or a non-finite state): repeat the last record
        rec = dict(c["last"])
        rec["active"] = jnp.zeros((), bool)
        return c, rec

    def one(c, _):
        return jax.lax.cond(c["done"], frozen, live, c)

    if config.checkpoint:
        # reverse mode stores only each step's carry and recomputes the step (SPEC sec. 10:
        # 4.8x the forward time and < 1 GB instead of 12-20x and several GB)
        one = jax.checkpoint(one)

    def chunk(c, _):
        c, recs = jax.lax.scan(one, c, None, length=config.record_every)
        first = jax.tree_util.tree_map(lambda r: r[0], recs)
        return c, first

    # the record layout, from one abstract evaluation (no computation)
    carry0["last"] = jax.eval_shape(lambda c: live_step(c)[1], carry0)
    carry0["last"] = jax.tree_util.tree_map(
        lambda sd: jnp.zeros(sd.shape, sd.dtype), carry0["last"]
    )
    n_records = n_steps // config.record_every
    final, hist = jax.lax.scan(chunk, carry0, None, length=n_records)
    completed = (final["lap_time"] < n_steps * dt) & ~final["non_finite"]
    count = jnp.maximum(final["count"], 1.0)
    return LapResult(
        t=hist["t"],
        s=hist["s"],
        x=hist["x"],
        y=hist["y"],
        offset=hist["offset"],
        heading_error=hist["heading_error"],
        steer=hist["steer"],
        pedal=hist["pedal"],
        speed=hist["speed"],
        v_target=hist["v_target"],
        lateral_velocity=hist["lateral_velocity"],
        lateral_acceleration=hist["lateral_acceleration"],
        yaw_rate=hist["yaw_rate"],
        roll=hist["roll"],
        pitch=hist["pitch"],
        fz=hist["fz"],
        utilisation=hist["utilisation"],
        gear=hist["gear"],
        off_track_flag=hist["off_track"],
        active=hist["active"],
        lap_time=final["lap_time"],
        completed=completed,
        off_track=~jnp.isnan(final["off_s"]),
        off_track_s=final["off_s"],
        spun=~jnp.isnan(final["spin_s"]),
        spin_s=final["spin_s"],
        non_finite=final["non_finite"],
        rms_offset=jnp.sqrt(final["sum_n2"] / count),
        max_abs_offset=final["max_n"],
        max_lateral_acceleration=final["max_ay"],
        max_utilisation=final["max_util"],
        max_excess_offset=final["max_excess"],
        smooth_max_offset=PEAK_TAU_M * (final["lse_n"] - jnp.log(count)),
        track_limit_penalty=final["penalty"],
        distance=final["state"].s,
    )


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
        driver: the driver (gains and internal model), see :func:`diffveh.driver.make_driver`.
        track: the processed track.
        limits: what the driver's reference speed is built from: fixed limits
            (:class:`~diffveh.speed_profile.SpeedProfileParams`, the default ones if None) or
            the car's :class:`~diffveh.envelope.Envelope` (QSS profile at the driver's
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
