"""The linear yaw-plane ("bicycle") model: the reference the 10-DOF model must meet at small
lateral acceleration (thesis section 1.2, eqs. 1.17-1.29 and 3.1-3.3; SPEC section 6).

* Axle cornering stiffness at static load: ``C_f = 2 C_alpha(W_f)``, ``C_r = 2 C_alpha(W_r)``
  with ``C_alpha`` the tyre's ``BCD`` (:func:`diffveh.tire.cornering_stiffness`) and ``W``
  the static wheel loads (thesis 2.23).
* Understeer gradient ``K_us = (m / L) (b / C_f - a / C_r)`` [rad per m/s^2] (thesis 3.3 per g
  of lateral acceleration: times g).
* Steady-state steer on a circle of radius R: ``delta = L / R + K_us a_y`` (thesis 3.5).
* Steady yaw-rate gain ``r / delta = u / (L + K_us u^2)`` (thesis 1.26 rearranged).

Example:
    >>> from diffveh.presets import default_car
    >>> p = default_car()
    >>> k = understeer_gradient(p)            # rad per m/s^2
    >>> g = yaw_rate_gain(p, 20.0)            # 1/s
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import jax.numpy as jnp

from diffveh import suspension, tire

if TYPE_CHECKING:  # pragma: no cover
    from diffveh.vehicle import VehicleParams

__all__ = [
    "RAD_PER_MPS2_TO_DEG_PER_G",
    "axle_cornering_stiffness",
    "critical_speed",
    "steady_steer",
    "understeer_gradient",
    "understeer_gradient_deg_per_g",
    "yaw_rate_gain",
]

RAD_PER_MPS2_TO_DEG_PER_G = suspension.GRAVITY_MPS2 * 180.0 / math.pi
"""Multiply an understeer gradient in rad per m/s^2 by this to get deg/g."""


def axle_cornering_stiffness(params: VehicleParams):
    """Front and rear axle cornering stiffness at static load [N/rad] (both wheels, > 0).

    Returns:
        ``(C_f, C_r)``.

    Example:
        >>> from diffveh.presets import default_car
        >>> cf, cr = axle_cornering_stiffness(default_car())  # ~ (93.8, 78.0) kN/rad
    """
    w = suspension.static_corner_loads(params)
    c = tire.cornering_stiffness(params.tire, w)
    return c[0] + c[1], c[2] + c[3]


def understeer_gradient(params: VehicleParams):
    """Linear understeer gradient ``K_us = (m / L) (b / C_f - a / C_r)`` [rad per m/s^2].

    Positive: understeer; negative: oversteer.
    """
    cf, cr = axle_cornering_stiffness(params)
    wheelbase = params.a + params.b
    return params.mass / wheelbase * (params.b / cf - params.a / cr)


def understeer_gradient_deg_per_g(params: VehicleParams):
    """:func:`understeer_gradient` in deg/g."""
    return understeer_gradient(params) * RAD_PER_MPS2_TO_DEG_PER_G


def steady_steer(params: VehicleParams, radius_m, lateral_acceleration_mps2):
    """Steady-state road-wheel steer on a circle, ``L / R + K_us a_y`` [rad] (thesis 3.5)."""
    wheelbase = params.a + params.b
    return wheelbase / radius_m + understeer_gradient(params) * lateral_acceleration_mps2


def yaw_rate_gain(params: VehicleParams, speed_mps):
    """Steady yaw-rate gain ``r / delta = u / (L + K_us u^2)`` [1/s] (thesis 1.26)."""
    wheelbase = params.a + params.b
    return speed_mps / (wheelbase + understeer_gradient(params) * speed_mps**2)


def critical_speed(params: VehicleParams):
    """Critical speed ``sqrt(-L / K_us)`` of an oversteering car [m/s]; inf if K_us >= 0."""
    k = understeer_gradient(params)
    wheelbase = params.a + params.b
    return jnp.where(k < 0, jnp.sqrt(jnp.abs(wheelbase / jnp.where(k < 0, k, -1.0))), jnp.inf)
