"""Driving resistances: aerodynamic drag and rolling resistance (docs/physics.md sec. 3).

``F_drag = 0.5 rho C_d A u |u|`` and ``F_roll = c_rr sum(Fz) sign(u)``, with smooth |u| and
sign(u) of width ``speed_eps`` so that both stay differentiable through u = 0. Both act at
the mass centre along the vehicle's x axis (no pitch moment: a named simplification) and
may be zero (the thesis ignores them).
"""

from __future__ import annotations

import dataclasses

import jax

from diffveh.numerics.fields import param
from diffveh.numerics.safe import smooth_abs, smooth_sign

__all__ = ["ResistanceParams", "level_road_resistance", "resistance_forces"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ResistanceParams:
    """Resistance coefficients (a pytree of float leaves, SI units).

    Attributes:
        drag_area: () [m^2] aerodynamic drag area C_d A (may be 0).
        air_density: () [kg/m^3] air density.
        rolling_resistance: () [-] rolling-resistance coefficient c_rr (may be 0).
    """

    drag_area: float = param("m^2", 0.0, 100.0, "aerodynamic drag area Cd*A")
    air_density: float = param("kg/m^3", 0.0, 10.0, "air density")
    rolling_resistance: float = param("-", 0.0, 1.0, "rolling-resistance coefficient")


def resistance_forces(params: ResistanceParams, u, sum_fz, speed_eps):
    """Drag and rolling-resistance forces [N], both positive against forward motion.

    Args:
        params: resistance coefficients.
        u: [m/s] forward speed.
        sum_fz: [N] total tyre normal load.
        speed_eps: [m/s] width of the smooth |u| and sign(u).

    Returns:
        ``(drag, rolling)`` [N].

    Example:
        >>> p = ResistanceParams(drag_area=0.63, air_density=1.2, rolling_resistance=0.01)
        >>> drag, rolling = resistance_forces(p, 30.0, 10725.0, 0.5)
        >>> round(float(drag), 1), round(float(rolling), 1)
        (340.2, 107.2)
    """
    drag = 0.5 * params.air_density * params.drag_area * u * smooth_abs(u, speed_eps)
    rolling = params.rolling_resistance * sum_fz * smooth_sign(u, speed_eps)
    return drag, rolling


def level_road_resistance(params: ResistanceParams, mass, speed, gravity):
    """Drag plus rolling resistance [N] of a car running straight at ``speed`` >= 0 on a
    level road, ``0.5 rho C_d A u^2 + c_rr m g`` (the force a speed hold must supply).

    Example:
        >>> p = ResistanceParams(drag_area=0.63, air_density=1.2, rolling_resistance=0.01)
        >>> round(float(level_road_resistance(p, 1093.3, 20.0, 9.81)), 1)
        258.5
    """
    drag = 0.5 * params.air_density * params.drag_area * speed * speed
    return drag + params.rolling_resistance * mass * gravity
