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
* Brakes: pedal ``b`` in [0, 1] gives the total torque ``b * brake_torque_max``, split front /
  rear by ``brake_bias_front`` and equally left / right. Brake torques are magnitudes; the
  vehicle model applies them against the wheel's rotation (smooth sign).

All functions are pure and work on one car (vmap for batches).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp

from diffveh.safe import smooth_clip, smooth_relu
from diffveh.suspension import per_wheel

if TYPE_CHECKING:  # pragma: no cover
    from diffveh.vehicle import VehicleParams

__all__ = [
    "RPM_TO_RAD_S",
    "brake_torques",
    "drive_torques",
    "engine_speed",
    "engine_torque",
    "gear_top_speeds",
    "pedal_torques",
    "select_gear",
    "smooth_gear_weights",
    "wheel_torque_per_gear",
]

RPM_TO_RAD_S = 2.0 * jnp.pi / 60.0
"""Conversion factor rpm -> rad/s."""


def engine_torque(params: VehicleParams, engine_speed_rad_s):
    """Full-load engine torque at an engine speed [N m] (linear interpolation of the map).

    Args:
        params: vehicle parameters (``engine_speeds`` [rad/s], ``engine_torques`` [N m]).
        engine_speed_rad_s: [rad/s] engine speed; below ``engine_min_speed`` it is held there
            (slipping clutch); above the last map point the torque is 0 (rev limiter).

    Returns:
        [N m] torque, same shape as the speed.

    Example:
        >>> from diffveh.presets import default_car
        >>> float(engine_torque(default_car(), 3000 * RPM_TO_RAD_S))  # Chrono sedan: 370 N m
        370.0
    """
    omega = jnp.maximum(engine_speed_rad_s, params.engine_min_speed)
    torque = jnp.interp(omega, params.engine_speeds, params.engine_torques)
    return jnp.where(omega > params.engine_speeds[-1], 0.0, torque)


def _driven_share(params: VehicleParams):
    """(4,) fraction of the axle drive torque each wheel gets (sums to 1)."""
    return 0.5 * per_wheel(params.drive_front_share, 1.0 - params.drive_front_share)


def engine_speed(params: VehicleParams, omega_wheels, gear_ratio):
    """Engine speed [rad/s] from the wheel speeds: driven-wheel mean * ratio * final drive.

    Args:
        params: vehicle parameters.
        omega_wheels: (4,) [rad/s] wheel spin rates FL, FR, RL, RR.
        gear_ratio: gearbox ratio(s) [-] (a scalar or an array of all gears).
    """
    omega_driven = jnp.sum(_driven_share(params) * omega_wheels)
    return omega_driven * gear_ratio * params.final_drive


def gear_top_speeds(params: VehicleParams):
    """Road speed at the shift engine speed in each gear [m/s] (no wheel slip).

    Returns:
        (n_gears,) [m/s], increasing for decreasing ratios.
    """
    return params.shift_speed * params.wheel_radius / (params.gear_ratios * params.final_drive)


def select_gear(params: VehicleParams, speed_mps):
    """Gear index (0-based) by speed: the first gear whose top speed exceeds the speed.

    Above the top speed of the last gear the last gear is kept. Piecewise constant (no
    gradient); use :func:`smooth_gear_weights` where gradients must flow.

    Example:
        >>> from diffveh.presets import default_car
        >>> int(select_gear(default_car(), 5.0)), int(select_gear(default_car(), 30.0))
        (0, 2)
    """
    tops = gear_top_speeds(params)
    index = jnp.sum(jnp.asarray(speed_mps)[..., None] >= tops, axis=-1)
    return jnp.minimum(index, tops.shape[-1] - 1)


def smooth_gear_weights(params: VehicleParams, speed_mps, width_mps: float = 0.5):
    """Softmax weights over the gears (a smooth :func:`select_gear`), summing to 1.

    Gear ``g`` is meant for the speed band ``[top_{g-1}, top_g]`` (``top_{-1} = -inf``, the
    last band open above). The logit of a gear is minus the smooth distance of the speed from
    its band divided by ``width_mps``: inside a band that gear dominates (weight -> 1 a few
    widths from the band edges), at a shift speed the two neighbours share 50/50.

    Args:
        params: vehicle parameters.
        speed_mps: [m/s] road speed (scalar).
        width_mps: [m/s] transition width (temperature of the softmax).

    Returns:
        (n_gears,) weights.
    """
    tops = gear_top_speeds(params)
    far = jnp.zeros_like(tops[:1]) + 1e9
    lo = jnp.concatenate([-far, tops[:-1]])
    hi = jnp.concatenate([tops[:-1], far])
    distance = smooth_relu(lo - speed_mps, width_mps) + smooth_relu(speed_mps - hi, width_mps)
    return jax.nn.softmax(-distance / width_mps)


def wheel_torque_per_gear(params: VehicleParams, omega_wheels):
    """Total full-throttle wheel torque [N m] available in each gear at the current speeds.

    Args:
        params: vehicle parameters.
        omega_wheels: (4,) [rad/s] wheel spin rates.

    Returns:
        (n_gears,) [N m] sum over the driven wheels.
    """
    omega_e = engine_speed(params, omega_wheels, params.gear_ratios)
    overall = params.gear_ratios * params.final_drive * params.driveline_efficiency
    return engine_torque(params, omega_e) * overall


def drive_torques(
    params: VehicleParams, throttle, omega_wheels, speed_mps, smooth: bool = False, gear=None
):
    """Drive torque per wheel [N m] for a throttle in [0, 1] in the gear chosen by speed.

    Args:
        params: vehicle parameters.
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
        >>> tau = drive_torques(p, 1.0, jnp.full(4, 20.0 / 0.344), 20.0)  # rear wheels only
    """
    per_gear = wheel_torque_per_gear(params, omega_wheels)
    if gear is not None:
        total = per_gear[gear]
    elif smooth:
        total = jnp.sum(smooth_gear_weights(params, speed_mps) * per_gear)
    else:
        total = per_gear[select_gear(params, speed_mps)]
    return jnp.clip(throttle, 0.0, 1.0) * total * _driven_share(params)


def brake_torques(params: VehicleParams, brake):
    """Brake torque magnitude per wheel [N m] for a pedal in [0, 1] (clipped), with the bias.

    Front wheels get ``brake * T_max * bias / 2`` each, rear wheels
    ``brake * T_max * (1 - bias) / 2``.

    Example:
        >>> from diffveh.presets import default_car
        >>> tau = brake_torques(default_car(), 1.0)  # sums to brake_torque_max
    """
    bias = per_wheel(params.brake_bias_front, 1.0 - params.brake_bias_front)
    return jnp.clip(brake, 0.0, 1.0) * params.brake_torque_max * 0.5 * bias


def pedal_torques(
    params: VehicleParams, pedal, omega_wheels, speed_mps, smooth: bool = False, gear=None
):
    """Map one pedal signal t in [-1, 1] (SPEC section 6) to drive and brake torques per wheel.

    ``t > 0`` is throttle, ``t < 0`` brake (fraction of the maximum brake torque). With
    ``smooth=True`` the split is smooth (smooth_clip of width 1e-3) and the gear choice too;
    ``gear`` (0-based index) selects a gear explicitly.

    Returns:
        ``(drive_torque, brake_torque)``, each (4,) [N m].
    """
    if smooth:
        throttle = smooth_clip(pedal, 0.0, 1.0, 1e-3)
        brake = smooth_clip(-pedal, 0.0, 1.0, 1e-3)
    else:
        throttle = jnp.clip(pedal, 0.0, 1.0)
        brake = jnp.clip(-pedal, 0.0, 1.0)
    return (
        drive_torques(params, throttle, omega_wheels, speed_mps, smooth=smooth, gear=gear),
        brake_torques(params, brake),
    )
