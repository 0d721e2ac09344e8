"""Brakes: total brake torque at full pedal and its front/rear bias (docs/physics.md sec. 5).

Pedal ``b`` in [0, 1] gives the total torque ``b * brake_torque_max``, split front / rear by
``brake_bias_front`` and equally left / right. Brake torques are magnitudes; the vehicle
model applies them against the wheel's rotation (:func:`diffveh.model.vehicle.evaluate`).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from diffveh.model.suspension import per_wheel
from diffveh.numerics.fields import param

__all__ = ["BrakeParams", "brake_torques"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class BrakeParams:
    """Brake system (a pytree of float leaves, SI units).

    Attributes:
        brake_torque_max: () [N m] total brake torque of all four wheels at full pedal.
        brake_bias_front: () [-] share of the brake torque on the front axle.
    """

    brake_torque_max: float = param("N m", 0.0, 1000000.0, "total brake torque at full pedal")
    brake_bias_front: float = param("-", 0.0, 1.0, "share of brake torque on the front axle")


def brake_torques(params: BrakeParams, brake):
    """Brake torque magnitude per wheel [N m] for a pedal in [0, 1] (clipped), with the bias.

    Front wheels get ``brake * T_max * bias / 2`` each, rear wheels
    ``brake * T_max * (1 - bias) / 2``.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> [float(t) for t in brake_torques(default_car().brakes, 1.0)]  # sum: 5000 N m
        [1925.0, 1925.0, 575.0, 575.0]
    """
    bias = per_wheel(params.brake_bias_front, 1.0 - params.brake_bias_front)
    return jnp.clip(brake, 0.0, 1.0) * params.brake_torque_max * 0.5 * bias
