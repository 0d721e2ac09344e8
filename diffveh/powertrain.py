"""Powertrain and brakes: engine map, gears, drive and brake torque per wheel (SPEC sections 3, 6).

* Engine: full-load torque map ``T(omega_e)`` interpolated linearly (``jnp.interp``; the map is
  clamped at its end points). Below ``engine_min_speed`` the clutch is taken to slip with the
  engine held at that speed (a launch simplification); above the last map point the torque is
  cut (rev limiter). Engine braking (the zero-throttle map) is neglected: throttle 0 gives 0.
* Gearbox: ``gear_ratios`` are engine speed / gearbox output speed (> 1 in low gears),
  ``final_drive`` is gearbox output / wheel speed, ``driveline_efficiency`` the torque
  efficiency. Wheel torque ``= T_e * ratio * final * eff``.
* Gear choice by speed (SPEC section 6): the first gear whose top speed (``shift_speed`` engine
  speed, no wheel slip) exceeds the current speed. For gradients :func:`smooth_gear_weights`
  gives softmax weights over the gears instead of the hard index.
* Drive torque is split between the axles by ``drive_front_share`` and equally between the
  wheels of an axle (open differential, no torque vectoring).
* Brakes are their own subsystem (:mod:`diffveh.brakes`); the one-pedal split into throttle
  and brake is :func:`diffveh.vehicle.pedal_torques`.

All functions are pure and work on one car (vmap for batches).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from diffveh.safe import smooth_relu
from diffveh.suspension import per_wheel

__all__ = [
    "RPM_TO_RAD_S",
    "PowertrainParams",
    "drive_torques",
    "engine_speed",
    "engine_torque",
    "gear_top_speeds",
    "select_gear",
    "smooth_gear_weights",
    "wheel_torque_per_gear",
]

RPM_TO_RAD_S = 2.0 * jnp.pi / 60.0
"""Conversion factor rpm -> rad/s."""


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

    engine_speeds: jax.Array
    engine_torques: jax.Array
    engine_min_speed: float
    shift_speed: float
    gear_ratios: jax.Array
    final_drive: float
    driveline_efficiency: float
    drive_front_share: float


def engine_torque(params: PowertrainParams, engine_speed_rad_s):
    """Full-load engine torque at an engine speed [N m] (linear interpolation of the map).

    Args:
        params: powertrain parameters (``engine_speeds`` [rad/s], ``engine_torques`` [N m]).
        engine_speed_rad_s: [rad/s] engine speed; below ``engine_min_speed`` it is held there
            (slipping clutch); above the last map point the torque is 0 (rev limiter).

    Returns:
        [N m] torque, same shape as the speed.

    Example:
        >>> from diffveh.presets import default_car
        >>> float(engine_torque(default_car().powertrain, 3000 * RPM_TO_RAD_S))  # Chrono: 370 N m
        370.0
    """
    omega = jnp.maximum(engine_speed_rad_s, params.engine_min_speed)
    torque = jnp.interp(omega, params.engine_speeds, params.engine_torques)
    return jnp.where(omega > params.engine_speeds[-1], 0.0, torque)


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
        >>> from diffveh.presets import default_car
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
        >>> from diffveh.presets import default_car
        >>> p = default_car()
        >>> tau = drive_torques(p.powertrain, 0.344, 1.0, jnp.full(4, 20.0 / 0.344), 20.0)
    """
    per_gear = wheel_torque_per_gear(params, omega_wheels)
    if gear is not None:
        total = per_gear[gear]
    elif smooth:
        total = jnp.sum(smooth_gear_weights(params, wheel_radius, speed_mps) * per_gear)
    else:
        total = per_gear[select_gear(params, wheel_radius, speed_mps)]
    return jnp.clip(throttle, 0.0, 1.0) * total * _driven_share(params)
