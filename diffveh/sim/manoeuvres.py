"""Standard open-loop vehicle-engineering manoeuvres: step steer, sine steer, brake stop.

Pure JAX simulations of the 10-DOF model (:mod:`diffveh.model.vehicle`) with a prescribed steer
angle (no driver model), each one jit-compiled ``lax.scan`` over fixed integrator steps, and
numpy post-processing into the usual engineering figures. Every run starts in straight
running at the test speed (:func:`diffveh.model.vehicle.static_state`), heading along +x.

Manoeuvres:

* :func:`step_steer` (ISO 7401, step input): the road-wheel angle ramps linearly from 0 to
  ``steer_rad`` in ``ramp_s`` (0.1 s) starting at ``step_time_s`` (0.5 s). ISO 7401 asks
  for the steer to be applied as quickly as possible (a 10-90 % rise time of no more than
  about 0.15 s); the 0.1 s linear ramp rises from 10 to 90 % in 0.08 s. Figures: steady
  yaw-rate gain (mean over the last second), yaw-rate response time (ISO 7401: from 50 % of
  the steer input to 90 % of the steady yaw rate), peak response time (from 50 % of the steer
  input to the yaw-rate peak), overshoot, steady lateral acceleration (and its response
  time). The usual ISO 7401 level is 4 m/s^2 of steady lateral acceleration
  (:func:`default_steer`).
* :func:`sine_steer` (ISO 7401, continuous sinusoidal input at one frequency):
  ``steer_rad sin(2 pi f t)`` from t = 0; after ``skip_periods`` whole periods of transient,
  the yaw rate, lateral acceleration and the steer itself are fitted over ``fit_periods``
  whole periods by linear least squares on ``[sin, cos, 1]``; the amplitude ratio and phase
  difference are the frequency-response gain and phase (negative phase = lag).
* :func:`brake_stop`: straight-line braking with a constant pedal (``-1`` = full brake,
  applied as a step at t = 0: no driver reaction or brake build-up time, so distances are
  those of the fully developed braking) until rest, and on for a while to show that the car
  stays at rest. Figures: stopping distance, mean deceleration ``u0^2 / (2 d)`` (the key
  figure: the constant deceleration that stops in the same distance), the time-averaged
  deceleration ``u0 / t_rest``, ECE R13-H's mean fully developed deceleration (0.8 u0 to
  0.1 u0), time to rest and the final state. The model has no ABS: a brake torque above the
  tyres' grip locks the wheels and the car slides.

Speed control (steering manoeuvres). ISO 7401 keeps the accelerator pedal fixed during the
test. With a fixed pedal the car slows in the turn (cornering drag), so the "steady" yaw-rate
gain then belongs to a lower speed than the nominal one. By default (``speed_control=True``)
a PI loop on the pedal holds the speed instead, so the steady figures belong to the nominal
speed and compare directly with the linear bicycle model
(:func:`diffveh.model.bicycle.yaw_rate_gain`):
the loop asks for a longitudinal force ``F = m k_p (u_0 - u) + I`` with
``dI/dt = m k_i (u_0 - u)``, ``I(0)`` the straight-running resistance (drag + rolling) so the
car starts in equilibrium, and the pedal is ``F R_w / T_full`` (``T_full`` the full-throttle
wheel torque of the current gear at the current wheel speeds) for ``F > 0``, ``F R_w /
T_brake,max`` for ``F < 0``, clipped to [-1, 1]. The gains (``k_p`` = 1 1/s, ``k_i`` =
0.5 1/s^2, those of :mod:`diffveh.sim.steady_state`) are slow against the yaw dynamics (time
constant ~0.1 s), so the loop does not shape the transient. ``speed_control=False`` is the
ISO protocol: the pedal stays at the straight-running value ``I(0) R_w / T_full`` throughout.

Signals. "Yaw rate" is the heading rate ``psi_dot`` (the yaw rate of the yaw-aligned road
frame; within cos(roll) of the body rate r), "lateral acceleration" the road-plane
acceleration of the mass centre normal to the heading (left positive), both from
:func:`diffveh.model.vehicle.evaluate`. The histories are sampled every ``sample_dt`` (rounded to a
whole number of steps); crossing times are interpolated linearly between samples.

Integrators. Explicit schemes at the chosen ``dt`` (:mod:`diffveh.numerics.integrate`); the relaxed
tyre slips (:mod:`diffveh.model.wheel`) keep the wheel modes bounded down to standstill, so the
brake
stop can be integrated to rest with Euler at 2 ms or RK4 at 1 ms.

Example:
    >>> from diffveh.io.presets import default_car
    >>> res = step_steer(default_car(), 20.0, 0.02, duration_s=3.0)
    >>> s = res.summary()  # JSON-ready dict (floats, None for undefined figures)
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from diffveh.model import bicycle, powertrain, resistance, vehicle
from diffveh.model.suspension import GRAVITY_MPS2
from diffveh.model.vehicle import DEFAULT_CONFIG, VehicleConfig, VehicleParams
from diffveh.numerics import integrate

__all__ = [
    "BrakeStopResult",
    "History",
    "SineSteerResult",
    "StepSteerResult",
    "brake_stop",
    "check_dt",
    "check_frequency",
    "check_method",
    "check_speed",
    "check_steer",
    "default_steer",
    "sine_steer",
    "step_steer",
]

#: [m/s] highest test speed accepted.
MAX_SPEED_MPS = 100.0
#: [s] largest integrator step accepted.
MAX_DT_S = 0.01
#: [Hz] highest sine-steer frequency accepted.
MAX_FREQUENCY_HZ = 5.0
#: [1/s] proportional gain of the speed loop (longitudinal acceleration per m/s of error).
SPEED_KP = 1.0
#: [1/s^2] integral gain of the speed loop.
SPEED_KI = 0.5


# --------------------------------------------------------------------------------------------
# Results
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class History:
    """Sampled time histories of a manoeuvre (numpy arrays, first sample at t = 0).

    Attributes:
        t: (n,) [s] time.
        steer: (n,) [rad] commanded road-wheel steer angle (positive left).
        pedal: (n,) [-] pedal in [-1, 1] (throttle > 0 > brake).
        yaw_rate: (n,) [rad/s] heading rate psi_dot (positive counter-clockwise).
        lateral_acceleration: (n,) [m/s^2] lateral acceleration of the mass centre (left +).
        longitudinal_acceleration: (n,) [m/s^2] longitudinal acceleration of the mass centre.
        speed: (n,) [m/s] forward speed u.
        lateral_velocity: (n,) [m/s] lateral velocity v (left +).
        roll: (n,) [rad] roll angle (ISO, positive right side down).
        pitch: (n,) [rad] pitch angle (ISO, positive nose down).
        x: (n,) [m] world position of the mass centre along the initial heading.
        y: (n,) [m] world position to the left of the initial heading.
        wheel_speed: (n, 4) [rad/s] wheel spin rates FL, FR, RL, RR.
    """

    t: np.ndarray
    steer: np.ndarray
    pedal: np.ndarray
    yaw_rate: np.ndarray
    lateral_acceleration: np.ndarray
    longitudinal_acceleration: np.ndarray
    speed: np.ndarray
    lateral_velocity: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    x: np.ndarray
    y: np.ndarray
    wheel_speed: np.ndarray

    def to_json_dict(self) -> dict:
        """The histories as lists of floats (strict JSON: non-finite values become None)."""
        return {
            f.name: _json_list(getattr(self, f.name).tolist()) for f in dataclasses.fields(self)
        }


def _json_float(x):
    """A float for strict JSON: None for NaN / inf / None."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _json_list(values):
    if isinstance(values, list):
        return [_json_list(v) for v in values]
    return _json_float(values)


def _summary(result, manoeuvre: str, include_history: bool) -> dict:
    out = {"manoeuvre": manoeuvre}
    for f in dataclasses.fields(result):
        value = getattr(result, f.name)
        if f.name == "history":
            continue
        if isinstance(value, bool | str) or value is None:
            out[f.name] = value
        elif isinstance(value, int):
            out[f.name] = value
        else:
            out[f.name] = _json_float(value)
    if include_history:
        out["history"] = result.history.to_json_dict()
    return out


@dataclasses.dataclass(frozen=True)
class StepSteerResult:
    """Figures and histories of :func:`step_steer` (NaN where a figure is undefined).

    Attributes:
        speed_mps: () [m/s] nominal test speed.
        steer_rad: () [rad] final road-wheel steer angle of the step.
        method: integrator name.
        dt_s: () [s] integrator step.
        speed_control: True if a PI loop held the speed, False for the ISO fixed pedal.
        steady_yaw_rate_rad_s: () [rad/s] mean yaw rate over the last ``steady_window_s``.
        steady_yaw_rate_gain_per_s: () [1/s] steady yaw rate / steer.
        linear_model_yaw_rate_gain_per_s: () [1/s] the linear bicycle model's gain
            :func:`diffveh.model.bicycle.yaw_rate_gain` at the test speed.
        yaw_rate_response_time_s: () [s] from 50 % of the steer input to 90 % of the steady
            yaw rate (ISO 7401).
        yaw_rate_peak_time_s: () [s] from 50 % of the steer input to the yaw-rate peak (ISO
            7401 peak response time); NaN when the yaw rate does not overshoot.
        yaw_rate_overshoot_pct: () [%] (peak - steady) / steady * 100, 0 without overshoot.
        lateral_acceleration_steady_mps2: () [m/s^2] mean lateral acceleration over the last
            ``steady_window_s``.
        lateral_acceleration_response_time_s: () [s] from 50 % of the steer input to 90 % of
            the steady lateral acceleration.
        roll_steady_rad: () [rad] mean roll angle over the last ``steady_window_s``.
        final_speed_mps: () [m/s] forward speed at the end of the run.
        steer_50pct_time_s: () [s] time at which the steer reaches 50 % of the step.
        steady_window_s: () [s] length of the averaging window at the end of the run.
        history: :class:`History` of the run.
    """

    speed_mps: float
    steer_rad: float
    method: str
    dt_s: float
    speed_control: bool
    steady_yaw_rate_rad_s: float
    steady_yaw_rate_gain_per_s: float
    linear_model_yaw_rate_gain_per_s: float
    yaw_rate_response_time_s: float
    yaw_rate_peak_time_s: float
    yaw_rate_overshoot_pct: float
    lateral_acceleration_steady_mps2: float
    lateral_acceleration_response_time_s: float
    roll_steady_rad: float
    final_speed_mps: float
    steer_50pct_time_s: float
    steady_window_s: float
    history: History

    def summary(self, include_history: bool = False) -> dict:
        """Strict-JSON dict of the figures (None for NaN), ``"manoeuvre": "step-steer"``.

        Example:
            >>> from diffveh.io.presets import default_car
            >>> s = step_steer(default_car(), 20.0, 0.02, duration_s=3.0).summary()
            >>> s["manoeuvre"]
            'step-steer'
        """
        return _summary(self, "step-steer", include_history)

    to_json_dict = summary


@dataclasses.dataclass(frozen=True)
class SineSteerResult:
    """Figures and histories of :func:`sine_steer` (NaN where a figure is undefined).

    Attributes:
        speed_mps: () [m/s] nominal test speed.
        steer_rad: () [rad] steer amplitude (road-wheel angle).
        frequency_hz: () [Hz] steer frequency.
        method: integrator name.
        dt_s: () [s] integrator step.
        speed_control: True if a PI loop held the speed, False for the ISO fixed pedal.
        yaw_rate_gain_per_s: () [1/s] amplitude of the yaw rate / amplitude of the steer.
        yaw_rate_phase_deg: () [deg] phase of the yaw rate relative to the steer, in
            (-180, 180] (negative = lag).
        lateral_acceleration_gain_mps2_per_rad: () [m/s^2 per rad] amplitude ratio of the
            lateral acceleration to the steer.
        lateral_acceleration_phase_deg: () [deg] phase of the lateral acceleration relative to
            the steer (negative = lag).
        yaw_rate_fit_residual_pct: () [%] RMS residual of the yaw-rate fit over its amplitude
            (a measure of non-linearity / unsettled transient; small is good).
        linear_model_yaw_rate_gain_per_s: () [1/s] the linear model's *steady* gain at the
            test speed (the zero-frequency limit of ``yaw_rate_gain_per_s``).
        skip_periods: number of whole periods skipped as transient.
        fit_periods: number of whole periods fitted.
        fit_start_s: () [s] start of the fitted window.
        history: :class:`History` of the run.
    """

    speed_mps: float
    steer_rad: float
    frequency_hz: float
    method: str
    dt_s: float
    speed_control: bool
    yaw_rate_gain_per_s: float
    yaw_rate_phase_deg: float
    lateral_acceleration_gain_mps2_per_rad: float
    lateral_acceleration_phase_deg: float
    yaw_rate_fit_residual_pct: float
    linear_model_yaw_rate_gain_per_s: float
    skip_periods: int
    fit_periods: int
    fit_start_s: float
    history: History

    def summary(self, include_history: bool = False) -> dict:
        """Strict-JSON dict of the figures (None for NaN), ``"manoeuvre": "sine-steer"``.

        Example:
            >>> from diffveh.io.presets import default_car
            >>> s = sine_steer(default_car(), 20.0, 0.01, 2.0, fit_periods=2).summary()
        """
        return _summary(self, "sine-steer", include_history)

    to_json_dict = summary


@dataclasses.dataclass(frozen=True)
class BrakeStopResult:
    """Figures and histories of :func:`brake_stop` (NaN where a figure is undefined).

    Attributes:
        speed_mps: () [m/s] initial speed u0.
        pedal: () [-] constant pedal (< 0: brake; -1 = full brake).
        method: integrator name.
        dt_s: () [s] integrator step.
        stopping_distance_m: () [m] distance travelled from the brake application to rest
            (x at the end of the run, when the car has been at rest for a while).
        mean_deceleration_mps2: () [m/s^2] ``u0^2 / (2 * stopping_distance)``: the constant
            deceleration that stops in the same distance (the key figure).
        time_mean_deceleration_mps2: () [m/s^2] ``(u0 - u_rest) / time_to_stop_s``: the time
            average over the slide (u_rest = ``rest_speed_mps``).
        mfdd_mps2: () [m/s^2] mean fully developed deceleration (ECE R13-H),
            ``(u_b^2 - u_e^2) / (2 (s_e - s_b))`` between u_b = 0.8 u0 and u_e = 0.1 u0.
        peak_deceleration_mps2: () [m/s^2] largest deceleration -a_x in the run.
        time_to_stop_s: () [s] first time the forward speed falls to ``rest_speed_mps``
            (interpolated; the end of the slide, before the body has settled in pitch).
        time_to_rest_s: () [s] first sample time with |u| < ``rest_speed_mps`` (0.01 m/s) and
            all |omega| < ``rest_wheel_speed_rad_s`` (0.01 rad/s): the car and its wheels at
            rest, including the pitch rebound after the stop (NaN if never).
        stays_at_rest: the rest criterion holds at every sample from then to the end.
        final_speed_mps: () [m/s] |u| at the end of the run.
        final_wheel_speed_rad_s: () [rad/s] largest |omega| of the four wheels at the end.
        final_ax_mps2: () [m/s^2] longitudinal acceleration at the end.
        duration_s: () [s] simulated time.
        history: :class:`History` of the run.
    """

    speed_mps: float
    pedal: float
    method: str
    dt_s: float
    stopping_distance_m: float
    mean_deceleration_mps2: float
    time_mean_deceleration_mps2: float
    mfdd_mps2: float
    peak_deceleration_mps2: float
    time_to_stop_s: float
    time_to_rest_s: float
    stays_at_rest: bool
    final_speed_mps: float
    final_wheel_speed_rad_s: float
    final_ax_mps2: float
    duration_s: float
    history: History

    def summary(self, include_history: bool = False) -> dict:
        """Strict-JSON dict of the figures (None for NaN), ``"manoeuvre": "brake"``.

        Example:
            >>> from diffveh.io.presets import default_car
            >>> s = brake_stop(default_car(), 10.0).summary()
        """
        return _summary(self, "brake", include_history)

    to_json_dict = summary


# --------------------------------------------------------------------------------------------
# Validation
# --------------------------------------------------------------------------------------------


def _finite(name: str, value) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} {value!r}: expected a number") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} {value}: expected a finite number")
    return x


def check_speed(value, name: str = "speed_mps") -> float:
    """A test speed in (0, 100] m/s, else ``ValueError`` naming ``name``."""
    x = _finite(name, value)
    if not 0.0 < x <= MAX_SPEED_MPS:
        raise ValueError(f"{name} {value}: expected a speed in (0, {MAX_SPEED_MPS:g}] m/s")
    return x


def check_steer(params: VehicleParams, value, name: str = "steer_rad", scale: float = 1.0):
    """A non-zero steer with ``|steer| <= max_steer``; ``scale`` converts rad to the unit of
    ``value`` for the message (e.g. ``180 / pi`` for degrees)."""
    x = _finite(name, value)
    limit = float(params.steering.max_steer) * scale
    unit = "rad" if scale == 1.0 else "deg"
    if x == 0.0 or abs(x) > limit:
        raise ValueError(
            f"{name} {value}: expected a non-zero road-wheel angle with |steer| <= "
            f"{limit:.4g} {unit} (the car's max_steer)"
        )
    return x / scale


def check_frequency(value, name: str = "frequency_hz") -> float:
    """A frequency in (0, 5] Hz, else ``ValueError`` naming ``name``."""
    x = _finite(name, value)
    if not 0.0 < x <= MAX_FREQUENCY_HZ:
        raise ValueError(f"{name} {value}: expected a frequency in (0, {MAX_FREQUENCY_HZ:g}] Hz")
    return x


def check_dt(value, name: str = "dt") -> float:
    """An integrator step in (0, 0.01] s, else ``ValueError`` naming ``name``."""
    x = _finite(name, value)
    if not 0.0 < x <= MAX_DT_S:
        raise ValueError(f"{name} {value}: expected a time step in (0, {MAX_DT_S:g}] s")
    return x


def check_method(value, name: str = "method") -> str:
    """A known integrator name (``euler``, ``heun``, ``rk4``)."""
    if value not in integrate.METHODS:
        raise ValueError(
            f"{name} {value!r}: expected one of {', '.join(sorted(integrate.METHODS))}"
        )
    return value


def _check_positive(name: str, value, unit: str, lo: float = 0.0) -> float:
    x = _finite(name, value)
    if not x > lo:
        raise ValueError(f"{name} {value}: expected a value above {lo:g} {unit}")
    return x


def _check_count(name: str, value, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < lo:
        raise ValueError(f"{name} {value!r}: expected a whole number >= {lo}")
    return int(value)


def _record_every(dt: float, sample_dt) -> int:
    sample_dt = _check_positive("sample_dt", sample_dt, "s")
    return max(1, round(sample_dt / dt))


# --------------------------------------------------------------------------------------------
# The simulation (jit-compiled scan)
# --------------------------------------------------------------------------------------------


def _pedal_for_force(params: VehicleParams, car: vehicle.VehicleState, force):
    """Pedal in [-1, 1] that asks for a longitudinal wheel force ``force`` [N] (module doc)."""
    r_w = params.wheels.wheel_radius
    full = jnp.sum(
        powertrain.drive_torques(params.powertrain, r_w, 1.0, car.omega, car.u)
    )  # [N m] full-throttle wheel torque in the current gear
    throttle = force * r_w / jnp.maximum(full, 1.0)
    brake = force * r_w / jnp.maximum(params.brakes.brake_torque_max, 1.0)
    return jnp.clip(jnp.where(force >= 0.0, throttle, brake), -1.0, 1.0)


def _steer_input(kind: str, t, amp, t_start, ramp, frequency):
    if kind == "step":
        return amp * jnp.clip((t - t_start) / ramp, 0.0, 1.0)
    if kind == "sine":
        return jnp.where(t >= t_start, amp * jnp.sin(2.0 * jnp.pi * frequency * (t - t_start)), 0.0)
    return jnp.zeros_like(t)


@functools.partial(
    jax.jit,
    static_argnames=("kind", "method", "n_records", "record_every", "speed_control", "config"),
)
def _simulate(
    params: VehicleParams,
    speed,
    amp,
    t_start,
    ramp,
    frequency,
    brake_pedal,
    dt,
    *,
    kind: str,
    method: str,
    n_records: int,
    record_every: int,
    speed_control: bool,
    config: VehicleConfig,
):
    """One manoeuvre: ``n_records * record_every`` steps; histories at t = 0 and every
    ``record_every`` steps (dict of arrays, leading axis ``n_records + 1``)."""
    stepper = integrate.METHODS[method]
    car0 = vehicle.static_state(params, speed)
    force0 = resistance.level_road_resistance(params.resistance, params.mass, speed, GRAVITY_MPS2)
    pedal0 = _pedal_for_force(params, car0, force0)  # ISO fixed pedal (speed_control=False)

    def pedal_of(y, t):
        car, force_int = y
        if kind == "brake":
            return brake_pedal + 0.0 * t
        if not speed_control:
            return pedal0 + 0.0 * t
        e_u = speed - car.u
        return _pedal_for_force(params, car, params.mass * SPEED_KP * e_u + force_int)

    def controls_of(y, t):
        steer = _steer_input(kind, t, amp, t_start, ramp, frequency)
        pedal = pedal_of(y, t)
        return vehicle.controls_from_pedals(params, y[0], steer, pedal), pedal

    def rhs(y, t):
        car, _ = y
        controls, _ = controls_of(y, t)
        d_car = vehicle.derivatives(car, controls, params, config)
        d_int = params.mass * SPEED_KI * (speed - car.u) if speed_control else 0.0 * car.u
        return d_car, d_int

    def record(y, t):
        car, _ = y
        controls, pedal = controls_of(y, t)
        out = vehicle.outputs(car, controls, params, config)
        return dict(
            t=t,
            steer=controls.steer,
            pedal=pedal,
            yaw_rate=out.psi_dot,
            lateral_acceleration=out.ay,
            longitudinal_acceleration=out.ax,
            speed=car.u,
            lateral_velocity=car.v,
            roll=car.phi,
            pitch=car.theta,
            x=car.x,
            y=car.y,
            wheel_speed=car.omega,
        )

    def chunk(y, k):
        def one(i, y):
            t = (k * record_every + i) * dt
            return stepper(rhs, y, t, dt)

        y = jax.lax.fori_loop(0, record_every, one, y)
        return y, record(y, (k + 1) * record_every * dt)

    y0 = (car0, force0)
    first = record(y0, jnp.zeros_like(dt))
    _, rest = jax.lax.scan(chunk, y0, jnp.arange(n_records))
    return jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a[None], b]), first, rest)


def _run(params, kind, speed, duration_s, dt, method, sample_dt, config, **kw) -> History:
    record_every = _record_every(dt, sample_dt)
    n_records = max(1, math.ceil(duration_s / (dt * record_every) - 1e-9))
    args = dict(amp=0.0, t_start=0.0, ramp=1.0, frequency=0.0, brake_pedal=0.0)
    args.update(kw.pop("inputs", {}))
    f = lambda v: jnp.asarray(v, dtype=float)  # noqa: E731
    hist = _simulate(
        params,
        f(speed),
        f(args["amp"]),
        f(args["t_start"]),
        f(args["ramp"]),
        f(args["frequency"]),
        f(args["brake_pedal"]),
        f(dt),
        kind=kind,
        method=method,
        n_records=n_records,
        record_every=record_every,
        speed_control=kw.pop("speed_control", True),
        config=config,
    )
    return History(**{k: np.asarray(v) for k, v in hist.items()})


# --------------------------------------------------------------------------------------------
# Post-processing helpers (numpy)
# --------------------------------------------------------------------------------------------


def _first_crossing(t, x, level, after):
    """First time (linear interpolation) at which ``x`` reaches ``level`` from below for
    ``t > after``; NaN if never."""
    idx = np.nonzero((t > after) & (x >= level))[0]
    if idx.size == 0:
        return float("nan")
    i = int(idx[0])
    if i == 0 or x[i - 1] >= level:
        return float(t[i])
    frac = (level - x[i - 1]) / (x[i] - x[i - 1])
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def _sine_fit(t, x, omega):
    """Least-squares ``x ~ a sin(w t) + b cos(w t) + c``: amplitude, phase [rad], RMS residual."""
    basis = np.stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)], axis=1)
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    resid = x - basis @ coef
    return (
        math.hypot(coef[0], coef[1]),
        math.atan2(coef[1], coef[0]),
        float(np.sqrt(np.mean(resid**2))),
    )


def _wrap_deg(angle_rad: float) -> float:
    """Angle in degrees wrapped to (-180, 180]."""
    deg = math.degrees(angle_rad) % 360.0
    return deg - 360.0 if deg > 180.0 else deg


def default_steer(params: VehicleParams, speed_mps: float, ay_mps2: float = 4.0) -> float:
    """Road-wheel angle [rad] that gives ``ay_mps2`` of steady lateral acceleration at
    ``speed_mps`` in the linear bicycle model (radius ``u^2 / a_y``), capped at the car's
    ``max_steer``: the ISO 7401 reference level (4 m/s^2) for the steering manoeuvres.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> steer = default_steer(default_car(), 20.0)  # ~2 deg at 20 m/s
    """
    speed = check_speed(speed_mps)
    radius = speed * speed / ay_mps2
    steer = float(bicycle.steady_steer(params, radius, ay_mps2))
    return min(steer, float(params.steering.max_steer))


# --------------------------------------------------------------------------------------------
# The manoeuvres
# --------------------------------------------------------------------------------------------


def step_steer(
    params: VehicleParams,
    speed_mps: float,
    steer_rad: float,
    *,
    dt: float = 2e-3,
    method: str = "euler",
    duration_s: float = 6.0,
    step_time_s: float = 0.5,
    ramp_s: float = 0.1,
    steady_window_s: float = 1.0,
    speed_control: bool = True,
    sample_dt: float = 0.01,
    config: VehicleConfig = DEFAULT_CONFIG,
) -> StepSteerResult:
    """ISO 7401 step steer from straight running at ``speed_mps`` (module docstring).

    Args:
        params: vehicle parameters (one car).
        speed_mps: [m/s] test speed, in (0, 100].
        steer_rad: [rad] final road-wheel angle, non-zero, ``|steer| <= max_steer``
            (positive = left turn); :func:`default_steer` gives the ISO 4 m/s^2 level.
        dt: [s] integrator step, in (0, 0.01].
        method: integrator, ``"euler"``, ``"heun"`` or ``"rk4"``.
        duration_s: [s] simulated time; at least ``step_time_s + ramp_s + 2 s``.
        step_time_s: [s] start of the steer ramp (>= 0).
        ramp_s: [s] duration of the linear steer ramp (> 0).
        steady_window_s: [s] averaging window for the steady values, at the end of the run.
        speed_control: hold the speed with the PI pedal loop (True) or keep the
            straight-running pedal fixed, as ISO 7401 does (False).
        sample_dt: [s] sampling interval of the histories (rounded to whole steps).
        config: static settings of the vehicle model.

    Returns:
        A :class:`StepSteerResult`.

    Raises:
        ValueError: an argument outside its range (the message names it).

    Example:
        >>> from diffveh.io.presets import default_car
        >>> p = default_car()
        >>> res = step_steer(p, 20.0, default_steer(p, 20.0), duration_s=3.0)
        >>> bool(res.steady_yaw_rate_gain_per_s > 0)
        True
    """
    speed = check_speed(speed_mps)
    steer = check_steer(params, steer_rad)
    dt = check_dt(dt)
    method = check_method(method)
    step_time = _finite("step_time_s", step_time_s)
    if step_time < 0:
        raise ValueError(f"step_time_s {step_time_s}: expected a time >= 0 s")
    ramp = _check_positive("ramp_s", ramp_s, "s")
    window = _check_positive("steady_window_s", steady_window_s, "s")
    duration = _finite("duration_s", duration_s)
    min_duration = step_time + ramp + max(2.0, window)
    if duration < min_duration:
        raise ValueError(
            f"duration_s {duration_s}: expected at least {min_duration:g} s (step time + ramp + "
            "2 s of settling)"
        )
    h = _run(
        params,
        "step",
        speed,
        duration,
        dt,
        method,
        sample_dt,
        config,
        inputs=dict(amp=steer, t_start=step_time, ramp=ramp),
        speed_control=bool(speed_control),
    )
    t_end = float(h.t[-1])
    last = h.t >= t_end - window - 1e-9
    r_ss = float(np.mean(h.yaw_rate[last]))
    ay_ss = float(np.mean(h.lateral_acceleration[last]))
    t50 = step_time + 0.5 * ramp
    sign = math.copysign(1.0, steer)
    r_signed = sign * h.yaw_rate
    ay_signed = sign * h.lateral_acceleration
    r_level = sign * r_ss
    if r_level > 0:
        t90 = _first_crossing(h.t, r_signed, 0.9 * r_level, step_time)
        after = h.t > step_time
        i_peak = int(np.argmax(np.where(after, r_signed, -np.inf)))
        peak = float(r_signed[i_peak])
        overshoot = max(0.0, (peak - r_level) / r_level * 100.0)
        peak_time = float(h.t[i_peak]) - t50 if peak > r_level else float("nan")
    else:  # no yaw response in the steer direction: the transient figures are undefined
        t90 = peak_time = overshoot = float("nan")
    ay_level = sign * ay_ss
    ay90 = _first_crossing(h.t, ay_signed, 0.9 * ay_level, step_time) if ay_level > 0 else math.nan
    return StepSteerResult(
        speed_mps=speed,
        steer_rad=steer,
        method=method,
        dt_s=dt,
        speed_control=bool(speed_control),
        steady_yaw_rate_rad_s=r_ss,
        steady_yaw_rate_gain_per_s=r_ss / steer,
        linear_model_yaw_rate_gain_per_s=float(bicycle.yaw_rate_gain(params, speed)),
        yaw_rate_response_time_s=t90 - t50,
        yaw_rate_peak_time_s=peak_time,
        yaw_rate_overshoot_pct=overshoot,
        lateral_acceleration_steady_mps2=ay_ss,
        lateral_acceleration_response_time_s=ay90 - t50,
        roll_steady_rad=float(np.mean(h.roll[last])),
        final_speed_mps=float(h.speed[-1]),
        steer_50pct_time_s=t50,
        steady_window_s=window,
        history=h,
    )


def sine_steer(
    params: VehicleParams,
    speed_mps: float,
    steer_rad: float,
    frequency_hz: float,
    *,
    dt: float = 2e-3,
    method: str = "euler",
    skip_periods: int | None = None,
    fit_periods: int | None = None,
    speed_control: bool = True,
    sample_dt: float = 0.01,
    config: VehicleConfig = DEFAULT_CONFIG,
) -> SineSteerResult:
    """Continuous sinusoidal steer at constant speed: yaw-rate frequency response at one
    frequency (module docstring).

    Args:
        params: vehicle parameters (one car).
        speed_mps: [m/s] test speed, in (0, 100].
        steer_rad: [rad] steer amplitude (road-wheel angle), non-zero, ``|steer| <=
            max_steer``.
        frequency_hz: [Hz] steer frequency, in (0, 5].
        dt: [s] integrator step, in (0, 0.01].
        method: integrator, ``"euler"``, ``"heun"`` or ``"rk4"``.
        skip_periods: whole periods skipped as transient; default: 2 periods, or more so that
            at least 2 s are skipped.
        fit_periods: whole periods fitted; default: 1 period, or more so that at least 3 s are
            fitted.
        speed_control: hold the speed with the PI pedal loop (True) or keep the
            straight-running pedal fixed (False).
        sample_dt: [s] sampling interval of the histories; at most 1/20 of the period.
        config: static settings of the vehicle model.

    Returns:
        A :class:`SineSteerResult`.

    Raises:
        ValueError: an argument outside its range (the message names it).

    Example:
        >>> from diffveh.io.presets import default_car
        >>> res = sine_steer(default_car(), 20.0, 0.01, 1.0)
        >>> bool(res.yaw_rate_phase_deg < 0)  # the yaw rate lags the steer
        True
    """
    speed = check_speed(speed_mps)
    steer = check_steer(params, steer_rad)
    freq = check_frequency(frequency_hz)
    dt = check_dt(dt)
    method = check_method(method)
    period = 1.0 / freq
    if skip_periods is None:
        skip_periods = max(2, math.ceil(2.0 * freq - 1e-9))
    if fit_periods is None:
        fit_periods = max(1, math.ceil(3.0 * freq - 1e-9))
    n_skip = _check_count("skip_periods", skip_periods, 1)
    n_fit = _check_count("fit_periods", fit_periods, 1)
    sample = _check_positive("sample_dt", sample_dt, "s")
    if sample > period / 20.0:
        raise ValueError(
            f"sample_dt {sample_dt}: expected at most 1/20 of the period ({period / 20:g} s)"
        )
    if dt > period / 20.0:
        raise ValueError(f"dt {dt}: expected at most 1/20 of the period ({period / 20:g} s)")
    fit_start = n_skip * period
    duration = (n_skip + n_fit) * period
    h = _run(
        params,
        "sine",
        speed,
        duration,
        dt,
        method,
        sample,
        config,
        inputs=dict(amp=steer, t_start=0.0, frequency=freq),
        speed_control=bool(speed_control),
    )
    eps = 1e-9
    window = (h.t >= fit_start - eps) & (h.t < duration - 0.5 * (h.t[1] - h.t[0]))
    tw = h.t[window]
    omega = 2.0 * math.pi * freq
    a_d, ph_d, _ = _sine_fit(tw, h.steer[window], omega)
    a_r, ph_r, res_r = _sine_fit(tw, h.yaw_rate[window], omega)
    a_y, ph_y, _ = _sine_fit(tw, h.lateral_acceleration[window], omega)
    return SineSteerResult(
        speed_mps=speed,
        steer_rad=steer,
        frequency_hz=freq,
        method=method,
        dt_s=dt,
        speed_control=bool(speed_control),
        yaw_rate_gain_per_s=a_r / a_d,
        yaw_rate_phase_deg=_wrap_deg(ph_r - ph_d),
        lateral_acceleration_gain_mps2_per_rad=a_y / a_d,
        lateral_acceleration_phase_deg=_wrap_deg(ph_y - ph_d),
        yaw_rate_fit_residual_pct=100.0 * res_r / a_r if a_r > 0 else float("nan"),
        linear_model_yaw_rate_gain_per_s=float(bicycle.yaw_rate_gain(params, speed)),
        skip_periods=n_skip,
        fit_periods=n_fit,
        fit_start_s=fit_start,
        history=h,
    )


def brake_stop(
    params: VehicleParams,
    speed_mps: float,
    *,
    pedal: float = -1.0,
    dt: float = 2e-3,
    method: str = "euler",
    duration_s: float | None = None,
    rest_speed_mps: float = 0.01,
    rest_wheel_speed_rad_s: float = 0.01,
    sample_dt: float = 0.01,
    config: VehicleConfig = DEFAULT_CONFIG,
) -> BrakeStopResult:
    """Straight-line braking from ``speed_mps`` with a constant pedal until rest (module
    docstring).

    Args:
        params: vehicle parameters (one car).
        speed_mps: [m/s] initial speed, in (0, 100].
        pedal: [-] constant pedal in [-1, 0) (-1 = full brake), applied as a step at t = 0.
        dt: [s] integrator step, in (0, 0.01].
        method: integrator, ``"euler"``, ``"heun"`` or ``"rk4"``.
        duration_s: [s] simulated time; default ``speed / a + 3`` with ``a`` 5 m/s^2, or
            80 % of the deceleration the pedal's brake torque would give if that is less
            (a light pedal): the stop, then about 3 s at rest.
        rest_speed_mps: [m/s] |u| below which the car counts as at rest.
        rest_wheel_speed_rad_s: [rad/s] |omega| below which a wheel counts as at rest.
        sample_dt: [s] sampling interval of the histories (rounded to whole steps).
        config: static settings of the vehicle model.

    Returns:
        A :class:`BrakeStopResult`.

    Raises:
        ValueError: an argument outside its range (the message names it).

    Example:
        >>> from diffveh.io.presets import default_car
        >>> res = brake_stop(default_car(), 20.0)
        >>> bool(res.stopping_distance_m > 0)
        True
    """
    speed = check_speed(speed_mps)
    pedal_value = _finite("pedal", pedal)
    if not -1.0 <= pedal_value < 0.0:
        raise ValueError(f"pedal {pedal}: expected a brake pedal in [-1, 0) (-1 = full brake)")
    dt = check_dt(dt)
    method = check_method(method)
    if duration_s is None:
        brake_decel = (
            abs(pedal_value)
            * float(params.brakes.brake_torque_max)
            / (float(params.mass) * float(params.wheels.wheel_radius))
        )  # [m/s^2] deceleration the brake torque alone would give
        duration_s = speed / min(0.8 * brake_decel, 5.0) + 3.0
    duration = _check_positive("duration_s", duration_s, "s")
    rest_u = _check_positive("rest_speed_mps", rest_speed_mps, "m/s")
    rest_w = _check_positive("rest_wheel_speed_rad_s", rest_wheel_speed_rad_s, "rad/s")
    h = _run(
        params,
        "brake",
        speed,
        duration,
        dt,
        method,
        sample_dt,
        config,
        inputs=dict(brake_pedal=pedal_value),
    )
    at_rest = (np.abs(h.speed) < rest_u) & np.all(np.abs(h.wheel_speed) < rest_w, axis=1)
    hits = np.nonzero(at_rest)[0]
    if hits.size:
        i_rest = int(hits[0])
        t_rest = float(h.t[i_rest])
        stays = bool(at_rest[i_rest:].all())
    else:
        t_rest, stays = float("nan"), False
    t_stop = _first_crossing(h.t, -h.speed, -rest_u, -1.0)
    distance = float(h.x[-1] - h.x[0])
    mean_decel = speed * speed / (2.0 * distance) if distance > 0 else float("nan")
    return BrakeStopResult(
        speed_mps=speed,
        pedal=pedal_value,
        method=method,
        dt_s=dt,
        stopping_distance_m=distance,
        mean_deceleration_mps2=mean_decel,
        time_mean_deceleration_mps2=(speed - rest_u) / t_stop if t_stop > 0 else math.nan,
        mfdd_mps2=_mfdd(h, speed),
        peak_deceleration_mps2=float(np.max(-h.longitudinal_acceleration)),
        time_to_stop_s=t_stop,
        time_to_rest_s=t_rest,
        stays_at_rest=stays,
        final_speed_mps=float(abs(h.speed[-1])),
        final_wheel_speed_rad_s=float(np.max(np.abs(h.wheel_speed[-1]))),
        final_ax_mps2=float(h.longitudinal_acceleration[-1]),
        duration_s=float(h.t[-1]),
        history=h,
    )


def _mfdd(h: History, speed: float) -> float:
    """ECE R13-H mean fully developed deceleration between 0.8 u0 and 0.1 u0 [m/s^2]."""
    u_b, u_e = 0.8 * speed, 0.1 * speed

    def position_at(level):
        below = np.nonzero(h.speed <= level)[0]
        if below.size == 0 or below[0] == 0:
            return float("nan")
        i = int(below[0])
        frac = (h.speed[i - 1] - level) / (h.speed[i - 1] - h.speed[i])
        return float(h.x[i - 1] + frac * (h.x[i] - h.x[i - 1]))

    s_b, s_e = position_at(u_b), position_at(u_e)
    if not (math.isfinite(s_b) and math.isfinite(s_e) and s_e > s_b):
        return float("nan")
    return (u_b * u_b - u_e * u_e) / (2.0 * (s_e - s_b))
