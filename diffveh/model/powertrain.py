"""Powertrain and brakes: engine map, gears, drive and brake torque per wheel
(docs/physics.md sec. 5).

* Engine: full-load torque map ``T(omega_e)``, interpolated by a shape-preserving C1 cubic
  (monotone piecewise cubic Hermite, Fritsch-Carlson / PCHIP slopes, :func:`pchip_slopes`):
  exact at the map points, monotone between them, flat where the map is flat (no ringing on the
  Chrono sedan's 370 N m plateau), and smooth in the speed and in the map values. The map is
  extended linearly with its end slopes outside its speed range.
* Clutch (launch simplification): below ``engine_min_speed`` the clutch slips with the engine
  held at that speed. The change from a slipping to a locked clutch is blended over
  :data:`CLUTCH_BLEND` = 50 rpm (:func:`clutch_floor`, a C1 quadratic blend, exact outside
  the band): a clutch does not lock at one exact speed, its slip fades over a few tens of rpm
  as the plates engage.
* Rev limiter: a soft cut (:func:`rev_limiter_fade`). The torque is faded to 0 by a
  smoothstep over :data:`REV_LIMIT_BAND` = 250 rpm above the last map point, like the
  soft-cut limiter of a road engine (ignition retard and progressive cylinder cut over a few
  hundred rpm before the hard cut), instead of dropping to 0 at the last map speed.
* Engine braking (the zero-throttle map) is neglected: throttle 0 gives 0.
* Gearbox: ``gear_ratios`` are engine speed / gearbox output speed (> 1 in low gears),
  ``final_drive`` is gearbox output / wheel speed, ``driveline_efficiency`` the torque
  efficiency. Wheel torque ``= T_e * ratio * final * eff``.
* Gear choice by speed (docs/physics.md sec. 5): the first gear whose top speed
  (``shift_speed`` engine speed, no wheel slip) exceeds the current speed. For gradients
  :func:`smooth_gear_weights` gives softmax weights over the gears instead of the hard index.
* Drive torque is split between the axles by ``drive_front_share`` and equally between the
  wheels of an axle (open differential, no torque vectoring).
* Brakes are their own subsystem (:mod:`diffveh.model.brakes`); the one-pedal split into throttle
  and brake is :func:`diffveh.model.pedals.pedal_torques` (with :func:`pedal_ramp` when smooth).

Why smooth: with the piecewise-linear map, the hard rev cut and a 1e-3-wide pedal split the
lap is only piecewise smooth in the parameters (a jump of the lower gear's softmax-weighted
torque at the rev limit on every upshift), so central differences at useful step sizes
disagree with the gradient (``scripts/fd_check.py``). Every function here is C1.

All functions are pure and work on one car (vmap for batches).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp

from diffveh.model.suspension import per_wheel
from diffveh.numerics.fields import param
from diffveh.numerics.safe import smooth_relu

__all__ = [
    "CLUTCH_BLEND",
    "REV_LIMIT_BAND",
    "RPM_TO_RAD_S",
    "PowertrainParams",
    "clutch_floor",
    "drive_torques",
    "engine_speed",
    "engine_torque",
    "gear_top_speeds",
    "pchip",
    "pchip_slopes",
    "pedal_ramp",
    "rev_limiter_fade",
    "select_gear",
    "smooth_gear_weights",
    "smoothstep",
    "wheel_torque_per_gear",
]

RPM_TO_RAD_S = 2.0 * math.pi / 60.0
"""Conversion factor rpm -> rad/s."""

CLUTCH_BLEND = 50.0 * RPM_TO_RAD_S
"""[rad/s] width of the slipping-to-locked clutch blend at ``engine_min_speed`` (50 rpm)."""

REV_LIMIT_BAND = 250.0 * RPM_TO_RAD_S
"""[rad/s] soft-cut band of the rev limiter above the last map speed (250 rpm)."""


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class PowertrainParams:
    """Engine, gearbox and driveline (a pytree of float leaves, SI units).

    Attributes:
        engine_speeds: (n_map,) [rad/s] engine speeds of the full-load map, increasing.
        engine_torques: (n_map,) [N m] full-load engine torque at those speeds.
        engine_min_speed: () [rad/s] engine speed held while the clutch slips (launch).
        shift_speed: () [rad/s] engine speed at which the speed-based gear choice shifts up.
        gear_ratios: (n_gears,) [-] gearbox ratios, engine / gearbox-output speed, decreasing.
        final_drive: () [-] final-drive ratio, gearbox-output / wheel speed.
        driveline_efficiency: () [-] torque efficiency engine -> wheels, in (0, 1].
        drive_front_share: () [-] share of the drive torque to the front axle (0 = RWD).
    """

    engine_speeds: jax.Array = param(
        "rad/s", 0.0, 30000.0 * RPM_TO_RAD_S, "engine speeds of the full-load map", array=True
    )
    engine_torques: jax.Array = param("N m", 0.0, 100000.0, "full-load engine torque", array=True)
    engine_min_speed: float = param(
        "rad/s", 0.0, 30000.0 * RPM_TO_RAD_S, "engine speed held while the clutch slips"
    )
    shift_speed: float = param(
        "rad/s", 0.0, 30000.0 * RPM_TO_RAD_S, "up-shift engine speed", lo_open=True
    )
    gear_ratios: jax.Array = param(
        "-", 0.0, 100.0, "gearbox ratios, engine / output speed", lo_open=True, array=True
    )
    final_drive: float = param("-", 0.0, 100.0, "final-drive ratio", lo_open=True)
    driveline_efficiency: float = param("-", 0.0, 1.0, "driveline torque efficiency", lo_open=True)
    drive_front_share: float = param("-", 0.0, 1.0, "share of drive torque on the front axle")


def smoothstep(z):
    """Cubic smoothstep ``3 z^2 - 2 z^3`` of ``z`` clipped to [0, 1]: 0 below, 1 above, C1."""
    z = jnp.where(z < 0.0, 0.0, jnp.where(z > 1.0, 1.0, z))
    return z * z * (3.0 - 2.0 * z)


def pchip_slopes(x, y):
    """Knot slopes of the monotone piecewise cubic Hermite interpolant (PCHIP).

    Interior knots: the weighted harmonic mean of the neighbouring secant slopes (Fritsch and
    Carlson 1980; Fritsch and Butland 1984), 0 where the secants differ in sign or either is
    0 (a local extremum or a plateau: no overshoot). End knots: the shape-preserving
    three-point formula (as ``scipy.interpolate.PchipInterpolator``). Pure ``jnp`` (vmappable,
    differentiable in ``y`` and ``x``; the divisions are guarded, so the gradient is finite
    on plateaus too).

    Args:
        x: (n,) strictly increasing knots, n >= 2.
        y: (n,) values.

    Returns:
        (n,) slopes dy/dx at the knots.
    """
    x, y = jnp.asarray(x), jnp.asarray(y)
    h = jnp.diff(x)
    delta = jnp.diff(y) / h
    if x.shape[-1] == 2:
        return jnp.concatenate([delta, delta])
    h_l, h_r = h[:-1], h[1:]
    d_l, d_r = delta[:-1], delta[1:]
    w1 = 2.0 * h_r + h_l
    w2 = h_r + 2.0 * h_l
    same = d_l * d_r > 0.0
    den = jnp.where(same, w1 * d_r + w2 * d_l, 1.0)
    interior = jnp.where(same, (w1 + w2) * d_l * d_r / den, 0.0)

    def edge(h0, h1, m0, m1):
        d = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
        d = jnp.where(jnp.sign(d) != jnp.sign(m0), 0.0, d)
        clamp = (jnp.sign(m0) != jnp.sign(m1)) & (jnp.abs(d) > 3.0 * jnp.abs(m0))
        return jnp.where(clamp, 3.0 * m0, d)

    first = edge(h[0], h[1], delta[0], delta[1])
    last = edge(h[-1], h[-2], delta[-1], delta[-2])
    return jnp.concatenate([first[None], interior, last[None]])


def pchip(x, y, q, slopes=None):
    """Monotone piecewise cubic Hermite interpolation of ``(x, y)`` at ``q`` (C1).

    Exact at the knots, monotone between them (:func:`pchip_slopes`), extended linearly with
    the end slopes outside ``[x[0], x[-1]]`` (C1 there too).

    Args:
        x: (n,) strictly increasing knots.
        y: (n,) values.
        q: query points, any shape.
        slopes: optional (n,) knot slopes (default :func:`pchip_slopes`).

    Returns:
        Values shaped like ``q``.
    """
    x, y, q = jnp.asarray(x), jnp.asarray(y), jnp.asarray(q)
    d = pchip_slopes(x, y) if slopes is None else slopes
    n = x.shape[-1]
    k = jnp.sum(q[..., None] >= x[1 : n - 1], axis=-1)  # interval index 0 .. n-2
    x0, x1 = x[k], x[k + 1]
    hk = x1 - x0
    t = (q - x0) / hk
    # outside [x[0], x[-1]]: the end value plus the linear extension below. (``where``, not
    # ``clip``: a clip's gradient is halved at its bounds, which are knots here.)
    t = jnp.where(t < 0.0, 0.0, jnp.where(t > 1.0, 1.0, t))
    t2 = t * t
    s = 1.0 - t
    inside = (
        (1.0 + 2.0 * t) * s * s * y[k]
        + t * s * s * hk * d[k]
        + t2 * (3.0 - 2.0 * t) * y[k + 1]
        - t2 * s * hk * d[k + 1]
    )
    below = jnp.where(q < x[0], (q - x[0]) * d[0], 0.0)
    above = jnp.where(q > x[-1], (q - x[-1]) * d[-1], 0.0)
    return inside + below + above


def clutch_floor(omega, omega_min, width=CLUTCH_BLEND):
    """Engine speed [rad/s] with the slipping clutch: ``max(omega, omega_min)``, blended (C1).

    A quadratic blend over ``omega_min +- width / 2``: exactly ``omega_min`` below the band,
    exactly ``omega`` above it, never below ``omega_min`` (at most ``width / 8`` above the
    true max, at ``omega = omega_min``). Physically the slip of a clutch fades over a few
    tens of rpm as the plates lock, rather than vanishing at one speed.
    """
    d = omega - omega_min
    z = d + 0.5 * width
    blend = omega_min + z * z / (2.0 * width)
    return jnp.where(z <= 0.0, omega_min, jnp.where(z >= width, omega, blend))


def rev_limiter_fade(omega, omega_cut, band=REV_LIMIT_BAND):
    """Soft-cut factor of the rev limiter: 1 up to ``omega_cut``, 0 from ``omega_cut + band``.

    ``1 - smoothstep((omega - omega_cut) / band)`` (C1, zero slope at both ends of the band).
    """
    return 1.0 - smoothstep((omega - omega_cut) / band)


def engine_torque(params: PowertrainParams, engine_speed_rad_s):
    """Full-load engine torque at an engine speed [N m] (C1 map, soft clutch and rev limit).

    ``T = pchip(map)(clutch_floor(omega)) * rev_limiter_fade(omega)``: the monotone cubic
    through the map points (:func:`pchip`), at the engine speed held by a slipping clutch
    below ``engine_min_speed`` (:func:`clutch_floor`, blended over :data:`CLUTCH_BLEND`),
    faded to 0 over :data:`REV_LIMIT_BAND` above the last map point (soft rev limiter).

    Args:
        params: powertrain parameters (``engine_speeds`` [rad/s], ``engine_torques`` [N m]).
        engine_speed_rad_s: [rad/s] engine speed(s), any shape.

    Returns:
        [N m] torque, same shape as the speed.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> float(engine_torque(default_car().powertrain, 3000 * RPM_TO_RAD_S))  # Chrono: 370 N m
        370.0
    """
    omega = clutch_floor(jnp.asarray(engine_speed_rad_s), params.engine_min_speed)
    torque = pchip(params.engine_speeds, params.engine_torques, omega)
    return torque * rev_limiter_fade(omega, params.engine_speeds[-1])


def pedal_ramp(x, width):
    """One actuator's share of the pedal signal: ``x smoothstep(x / width)`` for x > 0, else 0.

    Exactly ``x`` from ``x = width`` on, exactly 0 for ``x <= 0``, and C1 in between (the
    actuator's free travel: the torque builds up over the first ``width`` of pedal travel).
    Used by :func:`diffveh.model.pedals.pedal_torques` for the throttle (``x = t``) and the brake
    (``x = -t``): they are never both applied.
    """
    x = jnp.asarray(x)
    return x * smoothstep(x / width)


def _driven_share(params: PowertrainParams):
    """(4,) fraction of the axle drive torque each wheel gets (sums to 1)."""
    return 0.5 * per_wheel(params.drive_front_share, 1.0 - params.drive_front_share)


def engine_speed(params: PowertrainParams, omega_wheels, gear_ratio):
    """Engine speed [rad/s] from the wheel speeds: driven-wheel mean * ratio * final drive.

    Args:
        params: powertrain parameters.
        omega_wheels: (4,) [rad/s] wheel spin rates FL, FR, RL, RR.
        gear_ratio: gearbox ratio(s) [-] (a scalar or an array of all gears).
    """
    omega_driven = jnp.sum(_driven_share(params) * omega_wheels)
    return omega_driven * gear_ratio * params.final_drive


def gear_top_speeds(params: PowertrainParams, wheel_radius):
    """Road speed at the shift engine speed in each gear [m/s] (no wheel slip).

    Args:
        params: powertrain parameters.
        wheel_radius: [m] rolling radius of the driven wheels.

    Returns:
        (n_gears,) [m/s], increasing for decreasing ratios.
    """
    return params.shift_speed * wheel_radius / (params.gear_ratios * params.final_drive)


def select_gear(params: PowertrainParams, wheel_radius, speed_mps):
    """Gear index (0-based) by speed: the first gear whose top speed exceeds the speed.

    Above the top speed of the last gear the last gear is kept. Piecewise constant (no
    gradient); use :func:`smooth_gear_weights` where gradients must flow.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> p = default_car()
        >>> pt, r = p.powertrain, p.wheels.wheel_radius
        >>> int(select_gear(pt, r, 5.0)), int(select_gear(pt, r, 30.0))
        (0, 2)
    """
    tops = gear_top_speeds(params, wheel_radius)
    index = jnp.sum(jnp.asarray(speed_mps)[..., None] >= tops, axis=-1)
    return jnp.minimum(index, tops.shape[-1] - 1)


def smooth_gear_weights(params: PowertrainParams, wheel_radius, speed_mps, width_mps: float = 0.5):
    """Softmax weights over the gears (a smooth :func:`select_gear`), summing to 1.

    Gear ``g`` is meant for the speed band ``[top_{g-1}, top_g]`` (``top_{-1} = -inf``, the
    last band open above). The logit of a gear is minus the smooth distance of the speed from
    its band divided by ``width_mps``: inside a band that gear dominates (weight -> 1 a few
    widths from the band edges), at a shift speed the two neighbours share 50/50.

    Args:
        params: powertrain parameters.
        wheel_radius: [m] rolling radius of the driven wheels.
        speed_mps: [m/s] road speed (scalar).
        width_mps: [m/s] transition width (temperature of the softmax).

    Returns:
        (n_gears,) weights.
    """
    tops = gear_top_speeds(params, wheel_radius)
    far = jnp.zeros_like(tops[:1]) + 1e9
    lo = jnp.concatenate([-far, tops[:-1]])
    hi = jnp.concatenate([tops[:-1], far])
    distance = smooth_relu(lo - speed_mps, width_mps) + smooth_relu(speed_mps - hi, width_mps)
    return jax.nn.softmax(-distance / width_mps)


def wheel_torque_per_gear(params: PowertrainParams, omega_wheels):
    """Total full-throttle wheel torque [N m] available in each gear at the current speeds.

    Args:
        params: powertrain parameters.
        omega_wheels: (4,) [rad/s] wheel spin rates.

    Returns:
        (n_gears,) [N m] sum over the driven wheels.
    """
    omega_e = engine_speed(params, omega_wheels, params.gear_ratios)
    overall = params.gear_ratios * params.final_drive * params.driveline_efficiency
    return engine_torque(params, omega_e) * overall


def drive_torques(
    params: PowertrainParams,
    wheel_radius,
    throttle,
    omega_wheels,
    speed_mps,
    smooth: bool = False,
    gear=None,
):
    """Drive torque per wheel [N m] for a throttle in [0, 1] in the gear chosen by speed.

    Args:
        params: powertrain parameters.
        wheel_radius: [m] rolling radius of the driven wheels (sets the gear's speed band).
        throttle: [-] fraction of the full-load torque at the current engine speed (clipped
            to [0, 1]).
        omega_wheels: (4,) [rad/s] wheel spin rates (set the engine speed).
        speed_mps: [m/s] road speed (chooses the gear).
        smooth: use :func:`smooth_gear_weights` (differentiable in speed) instead of the hard
            :func:`select_gear` (static choice).
        gear: optional explicit 0-based gear index (a manual gearbox); overrides the choice
            by speed.

    Returns:
        (4,) [N m] drive torques FL, FR, RL, RR.

    Example:
        >>> import jax.numpy as jnp
        >>> from diffveh.io.presets import default_car
        >>> p = default_car()
        >>> tau = drive_torques(p.powertrain, 0.344, 1.0, jnp.full(4, 20.0 / 0.344), 20.0)
        >>> [round(float(t)) for t in tau]  # full throttle at 20 m/s: rear-wheel drive
        [0, 0, 1432, 1432]
    """
    per_gear = wheel_torque_per_gear(params, omega_wheels)
    if gear is not None:
        total = per_gear[gear]
    elif smooth:
        total = jnp.sum(smooth_gear_weights(params, wheel_radius, speed_mps) * per_gear)
    else:
        total = per_gear[select_gear(params, wheel_radius, speed_mps)]
    return jnp.clip(throttle, 0.0, 1.0) * total * _driven_share(params)
