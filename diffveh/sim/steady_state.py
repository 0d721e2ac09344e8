"""Steady-state circular driving: the ISO 4138 constant-radius test, physics only (no I/O).

The car drives on a circle of radius R (centre at (0, R), counter-clockwise, i.e. a left turn,
starting at the origin heading +x) while a slow speed ramp raises the lateral acceleration
quasi-statically; the handling diagram is steer angle versus lateral acceleration.

Closed-loop rig (continuous-time, integrated with the vehicle; not a driver model):

* Path: lateral offset ``d = R - rho`` (left of the circle positive, ``rho`` the distance from
  the centre) and its rate ``d' = -d(rho)/dt``. Desired error dynamics
  ``d'' + 2 xi w d' + w^2 d = 0`` give the corrective curvature
  ``kappa_c = -(2 xi w d' + w^2 d) / u^2`` (the form of the driver's ``heilmeier``
  curvature law, docs/driver.md "The lateral laws") and ``kappa_ref = 1/R + kappa_c``.
* Steer ``delta = L kappa_ref + K_p (kappa_ref - psi_dot / u) + I``, ``dI/dt = K_i (kappa_ref -
  psi_dot / u)``: kinematic feedforward, curvature feedback and an integrator that learns the
  understeer, so that the radius is held with zero steady offset whatever the car's balance.
* Speed: ``u_target`` starts at ``sqrt(a_y,start R)`` and, after a settling phase, rises
  linearly at ``speed_rate_mps2`` (a constant, small longitudinal acceleration, so that the
  drive force stays comparable to the rolling resistance); total drive torque
  ``R_w (m (k_u e_u + du_target/dt) + I_u)``, ``dI_u/dt = m k_ui e_u`` (PI on the speed error
  ``e_u``; the integral takes up drag, rolling resistance and cornering drag), split between
  the axles by the car's ``drive_front_share`` and equally between the wheels of an axle
  (open differential), with a traction control that fades a wheel's torque out above 10 %
  slip ratio (the rig applies wheel torque directly, without the engine's rev limit, so an
  unloaded inner driven wheel would otherwise spin up without bound near the limit).

A sample counts as *steady* while the car holds the radius (``|d| < hold_tolerance_m``) and
the run stops when it leaves it by more than ``fail_offset_m`` or the body slip angle exceeds
``fail_slip_rad`` (the limit has been passed). docs/physics.md section 11 describes the test
and section 3a tabulates the shipped cars' figures.

Why this module is longer than 400 lines: it is one test (ISO 4138) in one place: the rig
(path, steer and speed loops, traction control), the runs that drive the car with it (the
speed ramp, a constant-speed hold; the constant-steer hold beside them) and
:func:`summarise`, which reads the ramp's samples; no part of it is used without the others.

Example:
    >>> from diffveh.io.presets import default_car
    >>> car = default_car()
    >>> run = constant_radius_test(car, SteadyStateConfig(ay_end_mps2=2.0))
    >>> summary = summarise(car, run)
    >>> bool(summary["understeer_gradient_deg_per_g"] > 0)  # the default car understeers
    True
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers

import jax
import jax.numpy as jnp
import numpy as np

from diffveh.model import balance, bicycle, equilibrium, resistance, vehicle
from diffveh.model.suspension import GRAVITY_MPS2, per_wheel
from diffveh.model.vehicle import Controls, VehicleParams, VehicleState
from diffveh.numerics import integrate, loop
from diffveh.numerics.safe import safe_norm, smooth_clip, smooth_relu

__all__ = [
    "CircleRun",
    "SteadyStateConfig",
    "constant_radius_test",
    "hold_circle",
    "hold_steer",
    "summarise",
]

_DEG_PER_G = bicycle.RAD_PER_MPS2_TO_DEG_PER_G


@dataclasses.dataclass(frozen=True)
class SteadyStateConfig:
    """Static settings of the constant-radius test (hashable).

    Attributes:
        radius_m: [m] circle radius.
        ay_start_mps2: [m/s^2] lateral acceleration of the initial (settling) speed.
        ay_end_mps2: [m/s^2] target lateral acceleration at the end of the ramp (beyond the
            limit, so that the limit is found).
        speed_rate_mps2: [m/s^2] rate of the speed ramp (slow = quasi-static; it also sets
            the drive force, so keep it near the rolling resistance, ~0.1 m/s^2).
        settle_s: [s] time at the initial speed before the ramp starts.
        dt_s: [s] integrator step.
        method: integrator name (``"rk4"``, ``"heun"``, ``"euler"``).
        record_every: record one sample every this many steps.
        fit_range_mps2: lateral-acceleration range of the low-a_y understeer-gradient fit.
        hold_tolerance_m: [m] |offset| below which a sample counts as holding the radius.
        fail_offset_m: [m] |offset| at which the run stops.
        fail_slip_rad: [rad] |body slip angle| at which the run stops (spin).
        path_omega: [rad/s] natural frequency of the desired offset dynamics.
        path_xi: [-] damping ratio of the desired offset dynamics.
        steer_kp_m: [m] gain of the curvature feedback (rad of steer per 1/m).
        steer_ki_mps: [m/s] gain of the curvature integrator.
        speed_kp: [1/s] proportional gain of the speed loop.
        speed_ki: [1/s^2] integral gain of the speed loop.
        traction_slip: [-] slip ratio above which the rig's traction control fades a driven
            wheel's torque out (stand-in for the engine's rev limit / traction control).
    """

    radius_m: float = 100.0
    ay_start_mps2: float = 0.3
    ay_end_mps2: float = 12.0
    speed_rate_mps2: float = 0.12
    settle_s: float = 4.0
    dt_s: float = 1e-3
    method: str = "rk4"
    record_every: int = 50
    fit_range_mps2: tuple[float, float] = (0.5, 2.0)
    hold_tolerance_m: float = 1.0
    fail_offset_m: float = 5.0
    fail_slip_rad: float = 0.25
    path_omega: float = 0.5
    path_xi: float = 1.0
    steer_kp_m: float = 5.0
    steer_ki_mps: float = 20.0
    speed_kp: float = 1.0
    speed_ki: float = 0.5
    traction_slip: float = 0.1

    def __post_init__(self):
        if not (self.radius_m > 0 and math.isfinite(self.radius_m)):
            raise ValueError(f"radius: expected a positive radius in m, got {self.radius_m}")
        if not (0 < self.ay_start_mps2 < self.ay_end_mps2):
            raise ValueError(
                "lateral-acceleration ramp: expected 0 < ay_start < ay_end, got "
                f"{self.ay_start_mps2} .. {self.ay_end_mps2}"
            )
        if not math.isfinite(self.ay_end_mps2):
            raise ValueError(f"ay_end_mps2 {self.ay_end_mps2}: expected a finite acceleration")
        for name in ("speed_rate_mps2", "dt_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} {value}: expected a positive finite number")
        if not (isinstance(self.record_every, numbers.Integral) and self.record_every >= 1):
            raise ValueError(f"record_every {self.record_every}: expected a whole number >= 1")
        if not (math.isfinite(self.settle_s) and self.settle_s >= 0):
            raise ValueError(f"settle_s {self.settle_s}: expected a finite time >= 0 s")
        if self.method not in integrate.METHODS:
            raise ValueError(
                f"method {self.method!r}: expected one of {', '.join(sorted(integrate.METHODS))}"
            )
        lo, hi = self.fit_range_mps2
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
            raise ValueError(f"fit_range_mps2 {self.fit_range_mps2}: expected 0 <= lo < hi")
        for name in ("hold_tolerance_m", "fail_offset_m", "fail_slip_rad", "traction_slip"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} {value}: expected a positive finite number")

    @property
    def duration_s(self) -> float:
        """Length of the full ramp [s] (the run stops earlier at the limit)."""
        u0 = math.sqrt(self.ay_start_mps2 * self.radius_m)
        u1 = math.sqrt(self.ay_end_mps2 * self.radius_m)
        return self.settle_s + (u1 - u0) / self.speed_rate_mps2


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class _RigState:
    """Vehicle state plus the rig's two controller integrators."""

    car: VehicleState
    steer_int: jax.Array  # [rad]
    speed_int: jax.Array  # [N]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class CircleRun:
    """Samples of a constant-radius run (NaN after the run stopped).

    Attributes:
        t: (n,) [s] time.
        speed: (n,) [m/s] forward speed u.
        ay: (n,) [m/s^2] lateral acceleration of the mass centre.
        steer: (n,) [rad] road-wheel steer.
        offset: (n,) [m] lateral offset from the circle (left / inside positive).
        beta: (n,) [rad] body slip angle atan(v/u).
        roll: (n,) [rad] roll angle.
        yaw_rate: (n,) [rad/s] heading rate.
        fz: (n, 4) [N] normal loads.
        utilisation: (n, 4) [-] tyre utilisation.
        heave: (n,) [m] heave z.
        valid: (n,) bool, the sample exists (run not stopped yet).
    """

    t: jax.Array
    speed: jax.Array
    ay: jax.Array
    steer: jax.Array
    offset: jax.Array
    beta: jax.Array
    roll: jax.Array
    yaw_rate: jax.Array
    fz: jax.Array
    utilisation: jax.Array
    heave: jax.Array
    valid: jax.Array


# --------------------------------------------------------------------------------------------
# The rig
# --------------------------------------------------------------------------------------------


def _path_error(car: VehicleState, radius):
    """Offset d (left/inside +) and its rate for the CCW circle centred at (0, R)."""
    dx, dy = car.x, car.y - radius
    rho = safe_norm(jnp.stack([dx, dy]))
    vx = car.u * jnp.cos(car.psi) - car.v * jnp.sin(car.psi)
    vy = car.u * jnp.sin(car.psi) + car.v * jnp.cos(car.psi)
    rho_dot = (dx * vx + dy * vy) / rho
    return radius - rho, -rho_dot


def _drive_split(params: VehicleParams, total_torque):
    front = params.powertrain.drive_front_share
    return total_torque * 0.5 * per_wheel(front, 1.0 - front)


def _rig_controls(s: _RigState, params: VehicleParams, cfg: SteadyStateConfig, u_t, du_t, psi_dot):
    """Steer and drive torque of the rig, and the integrator rates."""
    car = s.car
    radius = cfg.radius_m
    u = jnp.maximum(car.u, 1.0)
    d, d_rate = _path_error(car, radius)
    kappa_c = -(2.0 * cfg.path_xi * cfg.path_omega * d_rate + cfg.path_omega**2 * d) / u**2
    kappa_ref = 1.0 / radius + kappa_c
    kappa_err = kappa_ref - psi_dot / u
    wheelbase = params.a + params.b
    steer = wheelbase * kappa_ref + cfg.steer_kp_m * kappa_err + s.steer_int
    steer = smooth_clip(steer, -params.steering.max_steer, params.steering.max_steer, 1e-3)
    e_u = u_t - car.u
    r_w = params.wheels.wheel_radius
    total = r_w * (params.mass * (cfg.speed_kp * e_u + du_t) + s.speed_int)
    controls = Controls(
        steer=steer,
        drive_torque=_drive_split(params, total) * _traction_control(car, params, psi_dot, cfg),
        brake_torque=jnp.zeros(4),
    )
    return controls, cfg.steer_ki_mps * kappa_err, params.mass * cfg.speed_ki * e_u


def _traction_control(car: VehicleState, params: VehicleParams, psi_dot, cfg):
    """Per-wheel drive-torque factor in (0, 1]: fades a wheel's torque out above
    ``traction_slip`` of slip ratio, ``1 / (1 + (kappa / kappa_tc)^4)``.

    The rig drives the wheels with torque directly (no engine, hence no rev limiter), so an
    unloaded inner driven wheel would otherwise spin up without bound at the limit.
    """
    susp = params.suspension
    geom_y = 0.5 * per_wheel(susp.track_front, susp.track_rear, left_right_sign=True)
    vx = car.u - psi_dot * geom_y
    kappa = (car.omega * params.wheels.wheel_radius - vx) / jnp.sqrt(vx * vx + 1.0)
    ratio = smooth_relu(kappa, 1e-4) / cfg.traction_slip
    return 1.0 / (1.0 + ratio**4)


def _psi_dot(car: VehicleState):
    return (car.q * jnp.sin(car.phi) + car.r * jnp.cos(car.phi)) / jnp.cos(car.theta)


def _speed_target(cfg: SteadyStateConfig, t):
    """Target speed and its rate at time t: constant, then a linear speed ramp."""
    u0 = math.sqrt(cfg.ay_start_mps2 * cfg.radius_m)
    u_end = math.sqrt(cfg.ay_end_mps2 * cfg.radius_m)
    u_t = jnp.minimum(u0 + cfg.speed_rate_mps2 * jnp.maximum(t - cfg.settle_s, 0.0), u_end)
    ramping = (t > cfg.settle_s) & (u_t < u_end)
    return u_t, jnp.where(ramping, cfg.speed_rate_mps2, 0.0)


def _rig_rhs(params: VehicleParams, cfg: SteadyStateConfig, speed_fn):
    def rhs(s: _RigState, t):
        u_t, du_t = speed_fn(t)
        controls, d_steer, d_speed = _rig_controls(s, params, cfg, u_t, du_t, _psi_dot(s.car))
        d_car = vehicle.derivatives(s.car, controls, params)
        return _RigState(car=d_car, steer_int=d_steer, speed_int=d_speed)

    return rhs


def _initial_rig_state(params: VehicleParams, radius, speed) -> _RigState:
    car = equilibrium.static_state(params, speed)
    car = dataclasses.replace(car, r=car.u / radius)
    resist = resistance.level_road_resistance(params.resistance, params.mass, speed, GRAVITY_MPS2)
    ay = speed**2 / radius
    steer0 = bicycle.understeer_gradient(params) * ay
    return _RigState(car=car, steer_int=jnp.asarray(steer0), speed_int=jnp.asarray(resist))


def _record(s: _RigState, t, params: VehicleParams, cfg: SteadyStateConfig, speed_fn):
    u_t, du_t = speed_fn(t)
    psi_dot = _psi_dot(s.car)
    controls, _, _ = _rig_controls(s, params, cfg, u_t, du_t, psi_dot)
    out = vehicle.outputs(s.car, controls, params)
    d, _ = _path_error(s.car, cfg.radius_m)
    return dict(
        t=t,
        speed=s.car.u,
        ay=out.ay,
        steer=controls.steer,
        offset=d,
        beta=jnp.arctan2(s.car.v, s.car.u),
        roll=s.car.phi,
        yaw_rate=psi_dot,
        fz=out.fz,
        utilisation=out.utilisation,
        heave=s.car.z,
    )


def _speed_fn(cfg: SteadyStateConfig, hold_speed):
    """Speed target function: the ramp (hold_speed None) or a constant (traced) speed."""
    if hold_speed is None:
        return lambda t: _speed_target(cfg, t)
    return lambda t: (hold_speed + 0.0 * t, 0.0 * t)


@functools.partial(jax.jit, static_argnames=("cfg", "n_records", "stop_on_fail"))
def _run(params, s0, cfg: SteadyStateConfig, n_records: int, stop_on_fail: bool, hold_speed):
    speed_fn = _speed_fn(cfg, hold_speed)
    rhs = _rig_rhs(params, cfg, speed_fn)
    stepper = integrate.METHODS[cfg.method]
    dt = cfg.dt_s

    def chunk(s, k):  # one recording interval, recorded at its end
        def one(i, s):
            t = (k * cfg.record_every + i) * dt
            return stepper(rhs, s, t, dt)

        s = jax.lax.fori_loop(0, cfg.record_every, one, s)
        t = (k + 1) * cfg.record_every * dt
        return s, _record(s, t, params, cfg, speed_fn)

    def failed(s: _RigState):
        d, _ = _path_error(s.car, cfg.radius_m)
        beta = jnp.arctan2(s.car.v, jnp.abs(s.car.u) + 1e-9)
        finite = jnp.all(jnp.isfinite(jnp.stack([s.car.u, s.car.v, s.car.r, d])))
        return (jnp.abs(d) > cfg.fail_offset_m) | (jnp.abs(beta) > cfg.fail_slip_rad) | ~finite

    s, buf, k = loop.run(
        chunk,
        s0,
        n_records,
        stop=lambda s: failed(s) & stop_on_fail,
        fill=lambda sd: jnp.full(sd.shape, jnp.nan, sd.dtype),
    )
    return s, buf, k


def _to_run(buf, k, n_records) -> CircleRun:
    valid = np.arange(n_records) < int(k)
    fields = {name: np.asarray(value) for name, value in buf.items()}
    return CircleRun(valid=valid, **fields)


def constant_radius_test(params: VehicleParams, cfg: SteadyStateConfig = SteadyStateConfig()):
    """Drive the constant-radius test with a slow speed ramp until the car leaves the circle.

    Args:
        params: vehicle parameters (one car).
        cfg: test settings (static).

    Returns:
        A :class:`CircleRun` (numpy arrays) with one sample every ``record_every`` steps.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> run = constant_radius_test(default_car(), SteadyStateConfig(ay_end_mps2=2.0))
        >>> bool(run.valid.all() and abs(run.offset[run.valid]).max() < 1.0)  # held the circle
        True
    """
    n_steps = math.ceil(cfg.duration_s / cfg.dt_s)
    n_records = max(1, n_steps // cfg.record_every)
    u0 = math.sqrt(cfg.ay_start_mps2 * cfg.radius_m)
    s0 = _initial_rig_state(params, cfg.radius_m, u0)
    _, buf, k = _run(params, s0, cfg, n_records, True, None)
    return _to_run(buf, k, n_records)


def hold_circle(
    params: VehicleParams,
    radius_m: float,
    speed_mps: float,
    duration_s: float = 15.0,
    dt_s: float = 1e-3,
    method: str = "rk4",
):
    """Drive the circle at constant speed until steady; return the final state and outputs.

    Args:
        params: vehicle parameters.
        radius_m: [m] circle radius.
        speed_mps: [m/s] speed held by the rig.
        duration_s: [s] simulated time.
        dt_s: [s] step. method: integrator.

    Works under ``jax.vmap`` over the parameters and the speed.

    Returns:
        ``(state, outputs, steer)``: final :class:`~diffveh.model.vehicle.VehicleState`, its
        :class:`~diffveh.model.vehicle.VehicleOutputs` and the rig's steer [rad] at that time.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> s, out, steer = hold_circle(default_car(), 100.0, 20.0, duration_s=2.0)
        >>> round(float(out.ay), 0)  # u^2 / R [m/s^2]
        4.0
    """
    cfg = SteadyStateConfig(radius_m=radius_m, dt_s=dt_s, method=method, settle_s=duration_s)
    record_every = max(1, round(duration_s / dt_s))
    cfg = dataclasses.replace(cfg, record_every=record_every)
    s0 = _initial_rig_state(params, radius_m, speed_mps)
    speed = jnp.asarray(speed_mps, dtype=float)
    s, _, _ = _run(params, s0, cfg, 1, False, speed)
    t = record_every * dt_s
    u_t, du_t = _speed_fn(cfg, speed)(t)
    controls, _, _ = _rig_controls(s, params, cfg, u_t, du_t, _psi_dot(s.car))
    return s.car, vehicle.outputs(s.car, controls, params), controls.steer


@functools.partial(jax.jit, static_argnames=("n_steps", "method"))
def _hold_steer(params, steer, speed, dt, n_steps: int, method: str):
    def rhs(y, t):
        car, speed_int = y
        e_u = speed - car.u
        total = params.wheels.wheel_radius * (params.mass * e_u + speed_int)
        controls = Controls(
            steer=steer, drive_torque=_drive_split(params, total), brake_torque=jnp.zeros(4)
        )
        return vehicle.derivatives(car, controls, params), params.mass * 0.5 * e_u

    y0 = (equilibrium.static_state(params, speed), jnp.zeros_like(speed))
    y, _ = integrate.integrate(rhs, y0, dt, n_steps, method, observe=lambda y, t: 0.0)
    return y[0]


def hold_steer(
    params: VehicleParams,
    speed_mps,
    steer_rad,
    duration_s: float = 8.0,
    dt_s: float = 1e-3,
    method: str = "rk4",
) -> VehicleState:
    """Constant steer at (PI-held) constant speed from straight running; final state.

    Used for the steady yaw-rate gain. Works under ``vmap`` over speed / steer.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> s = hold_steer(default_car(), 20.0, 0.002, duration_s=1.0)
        >>> bool(s.r > 0)  # a left steer yaws the car to the left
        True
    """
    n_steps = round(duration_s / dt_s)
    return _hold_steer(
        params, jnp.asarray(steer_rad, float), jnp.asarray(speed_mps, float), dt_s, n_steps, method
    )


# --------------------------------------------------------------------------------------------
# Analysis
# --------------------------------------------------------------------------------------------


def _fit(x, y):
    """Least-squares slope and intercept; NaN with fewer than 3 points."""
    if x.size < 3:
        return float("nan"), float("nan")
    slope, intercept = np.polyfit(x, y, 1)
    return float(slope), float(intercept)


def summarise(params: VehicleParams, run: CircleRun, cfg: SteadyStateConfig = SteadyStateConfig()):
    """Handling figures of a constant-radius run.

    Returns:
        dict with ``understeer_gradient_deg_per_g`` (slope of steer vs a_y over
        ``cfg.fit_range_mps2``), ``linear_model_understeer_gradient_deg_per_g``
        (:func:`diffveh.model.bicycle.understeer_gradient`), ``limit_understeer_gradient_deg_per_g``
        (slope over 75-95 % of the maximum), ``max_lateral_acceleration_mps2`` (largest a_y
        while holding the radius), ``roll_gradient_deg_per_g`` (fit over the same low range),
        ``linear_roll_gradient_deg_per_g`` (:func:`diffveh.model.balance.roll_gradient`),
        ``steer_at_low_ay_deg`` (intercept, ~ L/R), ``steer_vs_ay`` (pairs [a_y m/s^2,
        steer deg] every 0.5 m/s^2 up to the limit), and the arrays of the handling diagram
        under ``"curve"`` (a_y [m/s^2], steer [deg] of the steady samples up to the maximum a_y).
    """
    held = run.valid & (np.abs(run.offset) < cfg.hold_tolerance_m) & (run.t > cfg.settle_s)
    ay, steer, roll = run.ay[held], run.steer[held], run.roll[held]
    lo, hi = cfg.fit_range_mps2
    low = (ay >= lo) & (ay <= hi)
    k_low, intercept = _fit(ay[low], steer[low])
    roll_slope, _ = _fit(ay[low], roll[low])
    ay_max = float(np.max(ay)) if ay.size else float("nan")
    # Limit range: samples up to the peak a_y only (afterwards the car slides off the circle).
    upto = np.arange(ay.size) <= (int(np.argmax(ay)) if ay.size else -1)
    top = upto & (ay >= 0.75 * ay_max) & (ay <= 0.95 * ay_max)
    k_top, _ = _fit(ay[top], steer[top])
    # Local gradient at 4 m/s^2 (rising branch, 3.5-4.5 m/s^2), where road cars start to
    # show their load-transfer balance.
    near4 = upto & (ay >= 3.5) & (ay <= 4.5)
    k_4, _ = _fit(ay[near4], steer[near4])
    # Critical speed of an oversteering car from the measured linear-range gradient:
    # L + K u^2 = 0 (thesis 1.26); None for an understeering (or neutral) car.
    length = float(params.a + params.b)
    critical = math.sqrt(-length / k_low) if math.isfinite(k_low) and k_low < 0 else None
    k_lin = float(bicycle.understeer_gradient(params))
    critical_lin = math.sqrt(-length / k_lin) if k_lin < 0 else None
    stopped = bool(run.valid.sum() < run.valid.size)
    # Handling diagram at every 0.5 m/s^2 up to the limit (rising branch, interpolated).
    rising_ay, rising_steer = ay[upto], steer[upto]
    order = np.argsort(rising_ay)
    grid = np.arange(0.5, ay_max if ay.size else 0.0, 0.5)
    table = [
        [float(g), math.degrees(float(np.interp(g, rising_ay[order], rising_steer[order])))]
        for g in grid
        if ay.size and g >= rising_ay.min()
    ]
    return {
        "understeer_gradient_deg_per_g": k_low * _DEG_PER_G,
        "linear_model_understeer_gradient_deg_per_g": float(
            bicycle.understeer_gradient_deg_per_g(params)
        ),
        # None when the run did not reach 3.5-4.5 m/s^2 (strict JSON: no NaN)
        "understeer_gradient_at_4mps2_deg_per_g": k_4 * _DEG_PER_G if math.isfinite(k_4) else None,
        "limit_understeer_gradient_deg_per_g": k_top * _DEG_PER_G,
        "critical_speed_mps": critical,
        "linear_model_critical_speed_mps": critical_lin,
        "max_lateral_acceleration_mps2": ay_max,
        "roll_gradient_deg_per_g": roll_slope * _DEG_PER_G,
        "linear_roll_gradient_deg_per_g": float(balance.roll_gradient(params)) * _DEG_PER_G,
        "steer_at_low_ay_deg": math.degrees(intercept),
        "kinematic_steer_deg": math.degrees(float(params.a + params.b) / cfg.radius_m),
        "roll_front_share": float(balance.roll_front_share(params)),
        "radius_m": cfg.radius_m,
        "fit_range_mps2": [float(lo), float(hi)],
        "limit_reached": stopped,
        "steer_vs_ay": table,
        "curve": {"ay_mps2": ay[upto], "steer_deg": np.degrees(steer[upto])},
    }
