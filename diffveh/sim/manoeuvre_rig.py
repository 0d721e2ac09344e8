"""The open-loop test rig the manoeuvres share: prescribed steer, a speed loop on the pedal, a
jit-compiled ``lax.scan`` of the 10-DOF model sampled into a
:class:`~diffveh.sim.manoeuvre_history.History`, and the argument checks.

Every run starts in straight running at the test speed
(:func:`diffveh.model.equilibrium.static_state`), heading along +x, with the road-wheel angle
prescribed by the manoeuvre (``"step"``: a linear ramp; ``"sine"``: a sine from t = 0;
``"brake"``: none) and no driver model.

Speed control (steering manoeuvres). ISO 7401 keeps the accelerator pedal fixed during the
test. With a fixed pedal the car slows in the turn (cornering drag), so the "steady" yaw-rate
gain then belongs to a lower speed than the nominal one. By default (``speed_control=True``)
a PI loop on the pedal holds the speed instead, so the steady figures belong to the nominal
speed and compare directly with the linear bicycle model
(:func:`diffveh.model.bicycle.yaw_rate_gain`): the loop asks for a longitudinal force
``F = m k_p (u_0 - u) + I`` with ``dI/dt = m k_i (u_0 - u)``, ``I(0)`` the straight-running
resistance (drag + rolling) so the car starts in equilibrium, and the pedal is
``F R_w / T_full`` (``T_full`` the full-throttle wheel torque of the current gear at the
current wheel speeds) for ``F > 0``, ``F R_w / T_brake,max`` for ``F < 0``, clipped to
[-1, 1]. The gains (:data:`SPEED_KP` = 1 1/s, :data:`SPEED_KI` = 0.5 1/s^2, those of
:mod:`diffveh.sim.steady_state`) are slow against the yaw dynamics (time constant ~0.1 s), so
the loop does not shape the transient. ``speed_control=False`` is the ISO protocol: the pedal
stays at the straight-running value ``I(0) R_w / T_full`` throughout. The brake stop holds a
constant pedal.

Signals. "Yaw rate" is the heading rate ``psi_dot`` (the yaw rate of the yaw-aligned road
frame; within cos(roll) of the body rate r), "lateral acceleration" the road-plane
acceleration of the mass centre normal to the heading (left positive), both from
:func:`diffveh.model.vehicle.evaluate`. The histories are sampled every ``sample_dt``
(rounded to a whole number of steps); crossing times are interpolated linearly between
samples (:func:`first_crossing`).

Integrators. Explicit schemes at the chosen ``dt`` (:mod:`diffveh.numerics.integrate`); the
relaxed tyre slips (docs/physics.md section 3b) keep the wheel modes bounded down to
standstill, so a brake stop can be integrated to rest with Euler at 2 ms or RK4 at 1 ms.

Example:
    >>> from diffveh.io.presets import default_car
    >>> h = run(default_car(), "brake", 10.0, 0.5, 2e-3, "euler", 0.1, inputs={"brake_pedal": -1.0})
    >>> h.t.shape, bool(h.speed[-1] < h.speed[0])
    ((6,), True)
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from diffveh.model import equilibrium, pedals, powertrain, resistance, vehicle
from diffveh.model.suspension import GRAVITY_MPS2
from diffveh.model.vehicle import DEFAULT_CONFIG, VehicleConfig, VehicleParams
from diffveh.numerics import integrate
from diffveh.sim.manoeuvre_history import History

__all__ = [
    "MAX_DT_S",
    "MAX_FREQUENCY_HZ",
    "MAX_SPEED_MPS",
    "SPEED_KI",
    "SPEED_KP",
    "check_count",
    "check_dt",
    "check_frequency",
    "check_method",
    "check_positive",
    "check_speed",
    "check_steer",
    "finite",
    "first_crossing",
    "run",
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
# Argument checks (a ValueError naming the argument)
# --------------------------------------------------------------------------------------------


def finite(name: str, value) -> float:
    """``value`` as a finite float, else ``ValueError`` naming ``name``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} {value!r}: expected a number") from None
    if not math.isfinite(x):
        raise ValueError(f"{name} {value}: expected a finite number")
    return x


def check_speed(value, name: str = "speed_mps") -> float:
    """A test speed in (0, 100] m/s, else ``ValueError`` naming ``name``.

    Example:
        >>> check_speed(120.0)
        Traceback (most recent call last):
        ...
        ValueError: speed_mps 120.0: expected a speed in (0, 100] m/s
    """
    x = finite(name, value)
    if not 0.0 < x <= MAX_SPEED_MPS:
        raise ValueError(f"{name} {value}: expected a speed in (0, {MAX_SPEED_MPS:g}] m/s")
    return x


def check_steer(params: VehicleParams, value, name: str = "steer_rad", scale: float = 1.0):
    """A non-zero steer with ``|steer| <= max_steer``; ``scale`` converts rad to the unit of
    ``value`` for the message (e.g. ``180 / pi`` for degrees).

    Example:
        >>> import math
        >>> from diffveh.io.presets import default_car
        >>> round(check_steer(default_car(), 2.0, "steer_deg", 180 / math.pi), 6)  # [rad]
        0.034907
    """
    x = finite(name, value)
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
    x = finite(name, value)
    if not 0.0 < x <= MAX_FREQUENCY_HZ:
        raise ValueError(f"{name} {value}: expected a frequency in (0, {MAX_FREQUENCY_HZ:g}] Hz")
    return x


def check_dt(value, name: str = "dt") -> float:
    """An integrator step in (0, 0.01] s, else ``ValueError`` naming ``name``."""
    x = finite(name, value)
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


def check_positive(name: str, value, unit: str, lo: float = 0.0) -> float:
    """A finite number above ``lo`` (in ``unit``, for the message)."""
    x = finite(name, value)
    if not x > lo:
        raise ValueError(f"{name} {value}: expected a value above {lo:g} {unit}")
    return x


def check_count(name: str, value, lo: int) -> int:
    """A whole number (not a bool) >= ``lo``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < lo:
        raise ValueError(f"{name} {value!r}: expected a whole number >= {lo}")
    return int(value)


def _record_every(dt: float, sample_dt) -> int:
    sample_dt = check_positive("sample_dt", sample_dt, "s")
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
    car0 = equilibrium.static_state(params, speed)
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
        return pedals.controls_from_pedals(params, y[0], steer, pedal), pedal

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


def run(
    params: VehicleParams,
    kind: str,
    speed,
    duration_s,
    dt,
    method,
    sample_dt,
    config: VehicleConfig = DEFAULT_CONFIG,
    *,
    inputs=None,
    speed_control: bool = True,
) -> History:
    """Run the rig for ``duration_s`` (rounded up to whole samples) and sample it.

    Args:
        params: vehicle parameters (one car).
        kind: ``"step"``, ``"sine"`` or ``"brake"`` (the prescribed input).
        speed: [m/s] initial and (with ``speed_control``) held speed.
        duration_s: [s] simulated time.
        dt: [s] integrator step. method: integrator name.
        sample_dt: [s] sampling interval (rounded to whole steps).
        config: static settings of the vehicle model.
        inputs: the input's settings, any of ``amp`` [rad], ``t_start`` [s], ``ramp`` [s],
            ``frequency`` [Hz] and ``brake_pedal`` [-] (default 0, 0, 1, 0, 0).
        speed_control: the PI speed loop (True) or the fixed straight-running pedal.

    Returns:
        The :class:`History` (checked arguments are the callers' job).
    """
    record_every = _record_every(dt, sample_dt)
    n_records = max(1, math.ceil(duration_s / (dt * record_every) - 1e-9))
    args = dict(amp=0.0, t_start=0.0, ramp=1.0, frequency=0.0, brake_pedal=0.0)
    args.update(inputs or {})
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
        speed_control=speed_control,
        config=config,
    )
    return History(**{k: np.asarray(v) for k, v in hist.items()})


def first_crossing(t, x, level, after):
    """First time (linear interpolation) at which ``x`` reaches ``level`` from below for
    ``t > after``; NaN if never.

    Example:
        >>> import numpy as np
        >>> first_crossing(np.array([0.0, 1.0, 2.0]), np.array([0.0, 0.5, 1.5]), 1.0, -1.0)
        1.5
    """
    idx = np.nonzero((t > after) & (x >= level))[0]
    if idx.size == 0:
        return float("nan")
    i = int(idx[0])
    if i == 0 or x[i - 1] >= level:
        return float(t[i])
    frac = (level - x[i - 1]) / (x[i] - x[i - 1])
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))
