"""The wheels: the tyre fitted per axle, rolling radius, spin inertia, tyre transients.

* **Tyre per axle.** One Pacejka '89 coefficient set (:mod:`diffveh.model.tire`) with a per-axle
  *cornering-stiffness scale*: the lateral stiffness factor ``BCD`` (coefficient a3) is
  multiplied by ``cornering_scale_front`` / ``cornering_scale_rear`` while the peak ``D``,
  shape ``C`` and curvature ``E`` stay, so the axle's cornering stiffness changes and its
  peak force does not (a different tyre construction, width or inflation pressure at the
  same friction; Pacejka, "Tire and Vehicle Dynamics", 3rd ed., 2012, sec. 4.3: pressure
  and size mostly act on the cornering stiffness). This is the classic balance lever of
  Milliken & Milliken ("Race Car Vehicle Dynamics", 1995, ch. 5: more rear cornering
  stiffness, more understeer).
* **Transient slip** (:func:`relaxed_slip_rates`): first-order relaxation of the slips with
  the relaxation lengths ``sigma`` (Pacejka 2012, sec. 7.2, the single-contact-point model)::

      sigma_a d(alpha')/dt + |v_x| alpha' = v_y
      sigma_k d(kappa')/dt + |v_x| kappa' = omega R - v_x

  Their steady states are the textbook slips ``v_y / |v_x|`` and ``(omega R - v_x) / |v_x|``,
  but nothing is divided by the speed: at standstill the states integrate the contact
  sliding (the tyre acts as a spring of stiffness ``C / sigma``), so a braked car comes to
  rest instead of creeping, and the wheel-spin mode is bounded by ``sqrt(C R^2 / (sigma
  I_w))`` instead of growing like ``C R^2 / (|v_x| I_w)`` at low speed. The Magic Formula is
  evaluated at ``alpha' + tau d(alpha')/dt`` (and likewise for kappa): ``tau`` is the
  tyre carcass's damping-to-stiffness ratio (the damper beside the carcass spring of
  Pacejka's model), which changes no steady state and damps the tyre-wheel and tyre-body
  modes at low speed (``tau = 4 ms`` gives the wheel mode a damping ratio of ~0.5 at rest).
"""

from __future__ import annotations

import dataclasses

import jax

from diffveh.model import tire
from diffveh.model.suspension import per_wheel
from diffveh.numerics.fields import param

__all__ = ["WheelParams", "axle_tire", "relaxed_slip_rates"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class WheelParams:
    """Tyres and wheels (a pytree of float leaves, SI units; formula units inside ``tire``).

    Attributes:
        tire: TireParams pytree, Pacejka '89 coefficients fitted at all four wheels.
        cornering_scale_front: () [-] front cornering-stiffness scale (1 = the set's own).
        cornering_scale_rear: () [-] rear cornering-stiffness scale.
        wheel_radius: () [m] tyre rolling radius R_w.
        wheel_inertia: () [kg m^2] spin inertia of one wheel (with its share of the driveline).
        relaxation_length_lateral: () [m] lateral relaxation length sigma_alpha.
        relaxation_length_longitudinal: () [m] longitudinal relaxation length sigma_kappa.
        carcass_damping: () [s] carcass damping-to-stiffness ratio tau (0 = undamped).
    """

    tire: tire.TireParams
    cornering_scale_front: float = param("-", 0.5, 2.0, "front cornering-stiffness scale")
    cornering_scale_rear: float = param("-", 0.5, 2.0, "rear cornering-stiffness scale")
    wheel_radius: float = param("m", 0.0, 2.0, "tyre rolling radius", lo_open=True)
    wheel_inertia: float = param("kg m^2", 0.0, 100.0, "spin inertia of one wheel", lo_open=True)
    relaxation_length_lateral: float = param("m", 0.05, 3.0, "lateral tyre relaxation length")
    relaxation_length_longitudinal: float = param(
        "m", 0.05, 3.0, "longitudinal tyre relaxation length"
    )
    carcass_damping: float = param("s", 0.0, 0.02, "tyre carcass damping / stiffness")


def axle_tire(params: WheelParams) -> tire.TireParams:
    """The tyre coefficients per wheel (FL, FR, RL, RR): ``a3`` scaled per axle.

    Returns:
        A TireParams whose ``a3`` has shape (4,) (the other leaves unchanged; every tyre
        function broadcasts over them).

    Example:
        >>> from diffveh.io.presets import default_car
        >>> tp = axle_tire(default_car().wheels)
        >>> [round(float(a3), 1) for a3 in tp.a3]  # rear cornering scale 1.1
        [1632.0, 1632.0, 1795.2, 1795.2]
    """
    scale = per_wheel(params.cornering_scale_front, params.cornering_scale_rear)
    return dataclasses.replace(params.tire, a3=params.tire.a3 * scale)


def relaxed_slip_rates(params: WheelParams, alpha_r, kappa_r, vx_w, vy_w, omega, v_abs):
    """Rates of the relaxed slips (module docstring) [1/s].

    Args:
        params: wheel parameters.
        alpha_r, kappa_r: (4,) relaxed slip angle [rad] and slip ratio [-] (states).
        vx_w, vy_w: (4,) [m/s] contact-point velocity in the wheel frames.
        omega: (4,) [rad/s] wheel spin rates.
        v_abs: (4,) [m/s] smooth |v_x| (>= 0).

    Returns:
        ``(d_alpha_r, d_kappa_r)``.
    """
    d_alpha = (vy_w - v_abs * alpha_r) / params.relaxation_length_lateral
    d_kappa = (omega * params.wheel_radius - vx_w - v_abs * kappa_r) / (
        params.relaxation_length_longitudinal
    )
    return d_alpha, d_kappa
