"""The linear yaw-plane ("bicycle") model: the reference the 10-DOF model must meet at small
lateral acceleration (thesis section 1.2, eqs. 1.17-1.29 and 3.1-3.3; docs/physics.md
sec. 3a and 8), and the model every driver's internal model is built from.

* Tyre axle cornering stiffness at static load: ``C_f = 2 C_alpha(W_f)``, ``C_r = 2
  C_alpha(W_r)`` with ``C_alpha`` the tyre's ``BCD``
  (:func:`diffveh.model.tire.cornering_stiffness`)
  of the axle's tyre (with its cornering-stiffness scale, :mod:`diffveh.model.wheel`) and ``W`` the
  static wheel loads (thesis 2.23).
* Lateral-force compliance steer (:mod:`diffveh.model.steering`) softens the front axle and
  stiffens the rear one: ``C_f,eff = C_f / (1 + C_f c_f)``, ``C_r,eff = C_r / (1 - C_r c_r)``
  (Gillespie 1992, ch. 6).
* Roll steer adds ``(eps_f + eps_r) dphi/da_y`` with the model's roll gradient
  ``m (h_cg - h_r) / K_phi`` (Gillespie 1992, ch. 6; :func:`diffveh.model.balance.roll_gradient`).
* Understeer gradient ``K_us = (m / L) (b / C_f,eff - a / C_r,eff) + (eps_f + eps_r)
  dphi/da_y`` [rad per m/s^2] (thesis 3.3 per g of lateral acceleration: times g).
* Steady-state steer on a circle of radius R: ``delta = L / R + K_us a_y`` (thesis 3.5).
* Steady yaw-rate gain ``r / delta = u / (L + K_us u^2)`` (thesis 1.26 rearranged).

Named simplification: the linear model knows neither the load transfer's effect on the
tyres (load sensitivity, which adds understeer or oversteer as a_y grows, and is how the
roll-stiffness split acts) nor the drive force's; the 10-DOF car's measured gradient at
0.5-2 m/s^2 matches it within a few per cent (tests/test_steady_state.py).

Example:
    >>> from diffveh.io.presets import default_car
    >>> p = default_car()
    >>> round(float(understeer_gradient(p)), 5)  # rad per m/s^2 (1.65 deg/g)
    0.00293
    >>> round(float(yaw_rate_gain(p, 20.0)), 2)  # 1/s
    5.33
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import jax.numpy as jnp

from diffveh.model import suspension, tire, wheel

if TYPE_CHECKING:  # pragma: no cover
    from diffveh.model.vehicle import VehicleParams

__all__ = [
    "RAD_PER_MPS2_TO_DEG_PER_G",
    "axle_cornering_stiffness",
    "critical_speed",
    "roll_steer_gradient",
    "steady_steer",
    "tyre_cornering_stiffness",
    "understeer_gradient",
    "understeer_gradient_deg_per_g",
    "yaw_rate_gain",
]

RAD_PER_MPS2_TO_DEG_PER_G = suspension.GRAVITY_MPS2 * 180.0 / math.pi
"""Multiply an understeer gradient in rad per m/s^2 by this to get deg/g."""


def tyre_cornering_stiffness(params: VehicleParams):
    """Front and rear axle cornering stiffness of the tyres at static load [N/rad] (both
    wheels, > 0), with the axle scales and without compliance steer.

    Returns:
        ``(C_f, C_r)``.
    """
    w = suspension.static_corner_loads(params.mass, params.a, params.b)
    c = tire.cornering_stiffness(wheel.axle_tire(params.wheels), w)
    return c[0] + c[1], c[2] + c[3]


def axle_cornering_stiffness(params: VehicleParams):
    """Effective front and rear axle cornering stiffness [N/rad]: the tyres'
    (:func:`tyre_cornering_stiffness`) with the lateral-force compliance steer.

    Returns:
        ``(C_f,eff, C_r,eff)``.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> cf, cr = axle_cornering_stiffness(default_car())
        >>> round(float(cf)), round(float(cr))  # N/rad
        (80610, 92772)
    """
    cf, cr = tyre_cornering_stiffness(params)
    st = params.steering
    return cf / (1.0 + cf * st.compliance_steer_front), cr / (1.0 - cr * st.compliance_steer_rear)


def roll_steer_gradient(params: VehicleParams):
    """Understeer from roll steer, ``(eps_f + eps_r) m (h_cg - h_r) / K_phi`` [rad per m/s^2]."""
    roll_gradient = suspension.roll_gradient(
        params.suspension, params.mass, params.a, params.b, params.h_cg
    )
    return (params.steering.roll_steer_front + params.steering.roll_steer_rear) * roll_gradient


def understeer_gradient(params: VehicleParams):
    """Linear understeer gradient ``K_us`` [rad per m/s^2] (module docstring).

    Positive: understeer; negative: oversteer.
    """
    cf, cr = axle_cornering_stiffness(params)
    wheelbase = params.a + params.b
    tyres = params.mass / wheelbase * (params.b / cf - params.a / cr)
    return tyres + roll_steer_gradient(params)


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
