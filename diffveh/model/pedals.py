"""The driver's pedal: one signal ``t`` in [-1, 1] (throttle > 0 > brake) to the model's
per-wheel drive and brake torques (docs/physics.md section 5; thesis sec. 3.3).

``t > 0`` asks for the fraction ``t`` of the full-load engine torque in the gear the road
speed selects (:mod:`diffveh.model.powertrain`), ``t < 0`` for the fraction ``-t`` of the
maximum brake torque split by the brake bias (:mod:`diffveh.model.brakes`). The smooth split
(``smooth=True``, :data:`PEDAL_BLEND`) never asks for throttle and brake at once.

Example:
    >>> import jax.numpy as jnp
    >>> from diffveh.io.presets import default_car
    >>> car = default_car()
    >>> drive, brake = pedal_torques(car, -1.0, jnp.full(4, 50.0), 17.2)
    >>> round(float(brake.sum() / car.brakes.brake_torque_max), 9)  # full brake
    1.0
    >>> float(drive.sum())
    0.0
"""

from __future__ import annotations

import jax.numpy as jnp

from diffveh.model import brakes, powertrain
from diffveh.model.vehicle import Controls, VehicleParams, VehicleState

__all__ = [
    "PEDAL_BLEND",
    "controls_from_pedals",
    "full_pedal_forces",
    "pedal_torques",
    "select_gear",
]

#: [-] pedal travel (fraction of full travel) over which the smooth split of
#: :func:`pedal_torques` (``smooth=True``) builds up the throttle or the brake: the actuators'
#: free travel, ~5 mm of a 120 mm pedal (see :func:`pedal_torques`).
PEDAL_BLEND = 0.04


def pedal_torques(
    params: VehicleParams, pedal, omega_wheels, speed_mps, smooth: bool = False, gear=None
):
    """Map one pedal signal t in [-1, 1] (module docstring) to drive and brake torques per
    wheel.

    ``t > 0`` is throttle (:func:`diffveh.model.powertrain.drive_torques`), ``t < 0`` brake
    (:func:`diffveh.model.brakes.brake_torques`); ``gear`` (0-based index) selects a gear
    explicitly.

    ``smooth=False``: throttle ``clip(t, 0, 1)``, brake ``clip(-t, 0, 1)`` (a kink at t = 0).
    ``smooth=True`` (and the smooth gear choice): throttle ``r(t)``, brake ``r(-t)`` with
    ``r(x) = x smoothstep(x / w)`` (:func:`diffveh.model.powertrain.pedal_ramp`), C1, exact for
    ``|t| >= w``, and never throttle and brake at once. The width ``w =`` :data:`PEDAL_BLEND`
    ``= 0.04`` of the pedal travel is sized by the actuators, not by numerics: a brake pedal
    has a few mm of free travel before the master cylinder pushes the pads onto the discs
    (typically 3-6 mm of 100-150 mm), and the first few per cent of throttle travel open the
    throttle progressively (cable slack, the drive-by-wire pedal's dead zone), so between
    lifting off the throttle and the brake biting there are ~5 mm (~4 %) of travel where the
    torque builds up gradually. With the driver's law ``t = tanh(0.2 e_u^3)`` the band is
    ``|e_u| < (0.04 / 0.2)^(1/3) = 0.58 m/s`` of speed error.

    Returns:
        ``(drive_torque, brake_torque)``, each (4,) [N m].

    Example:
        >>> import jax.numpy as jnp
        >>> from diffveh.io.presets import default_car
        >>> omega = jnp.full(4, 50.0)
        >>> drive, brake = pedal_torques(default_car(), 0.01, omega, 17.2, smooth=True)
        >>> hard, _ = pedal_torques(default_car(), 0.01, omega, 17.2)
        >>> bool(0 < drive.sum() < hard.sum())  # inside the blend: less than the hard clip
        True
    """
    if smooth:
        throttle = powertrain.pedal_ramp(pedal, PEDAL_BLEND)
        brake = powertrain.pedal_ramp(-pedal, PEDAL_BLEND)
    else:
        throttle = jnp.clip(pedal, 0.0, 1.0)
        brake = jnp.clip(-pedal, 0.0, 1.0)
    drive = powertrain.drive_torques(
        params.powertrain,
        params.wheels.wheel_radius,
        throttle,
        omega_wheels,
        speed_mps,
        smooth=smooth,
        gear=gear,
    )
    return drive, brakes.brake_torques(params.brakes, brake)


def controls_from_pedals(
    params: VehicleParams, state: VehicleState, steer, pedal, smooth: bool = False
) -> Controls:
    """Controls from a steer angle and one pedal signal t in [-1, 1] (throttle > 0 > brake).

    Uses :func:`pedal_torques` with the gear chosen by the speed ``u``.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> from diffveh.model.equilibrium import static_state
        >>> p = default_car()
        >>> c = controls_from_pedals(p, static_state(p, 20.0), 0.0, 0.3)
        >>> bool(c.drive_torque.sum() > 0 and c.brake_torque.sum() == 0)
        True
    """
    drive, brake = pedal_torques(params, pedal, state.omega, state.u, smooth=smooth)
    return Controls(steer=jnp.asarray(steer, dtype=float), drive_torque=drive, brake_torque=brake)


def full_pedal_forces(params: VehicleParams, state: VehicleState, smooth: bool = False):
    """``(drive, brake)`` [N]: the wheel force of full throttle in the gear chosen by speed
    (at the current wheel speeds, :func:`pedal_torques`' gear choice) and of full brake, both
    as torque over the wheel radius (what a driver's pedal can ask for).

    Example:
        >>> from diffveh.io.presets import default_car
        >>> from diffveh.model.equilibrium import static_state
        >>> p = default_car()
        >>> drive, brake = full_pedal_forces(p, static_state(p, 20.0))
        >>> bool(brake == p.brakes.brake_torque_max / p.wheels.wheel_radius and drive > 0)
        True
    """
    pt, radius = params.powertrain, params.wheels.wheel_radius
    per_gear = powertrain.wheel_torque_per_gear(pt, state.omega)
    if smooth:
        torque = jnp.sum(powertrain.smooth_gear_weights(pt, radius, state.u) * per_gear)
    else:
        torque = per_gear[powertrain.select_gear(pt, radius, state.u)]
    return torque / radius, params.brakes.brake_torque_max / radius


def select_gear(params: VehicleParams, speed_mps):
    """0-based gear index the speed-based gear choice uses
    (:func:`diffveh.model.powertrain.select_gear`).

    Example:
        >>> from diffveh.io.presets import default_car
        >>> int(select_gear(default_car(), 0.0))  # first gear at rest
        0
    """
    return powertrain.select_gear(params.powertrain, params.wheels.wheel_radius, speed_mps)
