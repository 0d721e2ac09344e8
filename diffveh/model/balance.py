"""Handling balance: the roll-stiffness and weight distributions of a car and the two levers
that set them (docs/physics.md section 3a "Balance levers").

* Axle roll stiffness ``K_phi = k t^2 / 2 + K_arb`` (springs plus anti-roll bar, docs/physics.md
  section 4) and its front share ``K_f / (K_f + K_r)``. :func:`with_roll_front_share` moves
  the share at a fixed total by changing the bars: a higher share transfers more load on the
  front axle, and through the tyres' load sensitivity the car understeers more (the thesis's
  balance knob; the ``understeer`` and ``oversteer`` presets differ only in it).
* Static front axle load share ``b / L`` (thesis 2.23); :func:`with_weight_front_share` moves
  the mass centre at a fixed wheelbase.
* The roll they give: roll-axis height at the mass centre (thesis 2.22), steady roll gradient
  ``m (h_cg - h_r) / K_phi`` and the size of the overturning moment the model neglects
  (:func:`overturning_ratio`; docs/physics.md section 3, "Named simplifications").

Example:
    >>> from diffveh.io.presets import default_car
    >>> car = default_car()
    >>> round(float(roll_front_share(car)), 6)
    0.55
    >>> round(float(weight_front_share(car)), 3)
    0.552
"""

from __future__ import annotations

import dataclasses
import math

import jax

from diffveh.model import suspension
from diffveh.model.suspension import GRAVITY_MPS2
from diffveh.model.vehicle import VehicleParams, replace_fields

__all__ = [
    "WEIGHT_SHARE_RANGE",
    "achievable_roll_share_range",
    "overturning_ratio",
    "roll_axis_height",
    "roll_front_share",
    "roll_gradient",
    "roll_stiffness",
    "weight_front_share",
    "wheelbase",
    "with_roll_front_share",
    "with_weight_front_share",
]


def wheelbase(params: VehicleParams):
    """Wheelbase L = a + b [m].

    Example:
        >>> from diffveh.io.presets import default_car
        >>> car = default_car()
        >>> bool(wheelbase(car) == car.a + car.b)
        True
    """
    return params.a + params.b


def roll_stiffness(params: VehicleParams):
    """Axle roll stiffnesses ``K_phi = k t^2/2 + K_arb`` [N m/rad] as ``(front, rear)``.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> kf, kr = roll_stiffness(default_car())
        >>> bool(kf > 0 and kr > 0)
        True
    """
    return suspension.axle_roll_stiffness(params.suspension)


def roll_front_share(params: VehicleParams):
    """Front share of the total roll stiffness, ``K_f / (K_f + K_r)`` [-].

    Example:
        >>> from diffveh.io.presets import get_preset
        >>> round(float(roll_front_share(get_preset("understeer"))), 6)
        0.75
    """
    kf, kr = roll_stiffness(params)
    return kf / (kf + kr)


def roll_axis_height(params: VehicleParams):
    """Roll-axis height at the mass centre, ``h_r = (h_rf b + h_rr a) / L`` [m] (thesis 2.22).

    Example:
        >>> from diffveh.io.presets import default_car
        >>> car = default_car()
        >>> bool(0.0 <= roll_axis_height(car) < car.h_cg)
        True
    """
    return suspension.roll_axis_height(params.suspension, params.a, params.b)


def roll_gradient(params: VehicleParams):
    """Steady roll angle per lateral acceleration of this model [rad per m/s^2].

    ``m (h_cg - h_r) / (K_f + K_r)`` (roll moment of the lateral tyre forces about the roll
    axis over the total roll stiffness; the overturning moment of the displaced mass centre is
    neglected, see :func:`overturning_ratio`).

    Example:
        >>> import math
        >>> from diffveh.io.presets import default_car
        >>> round(math.degrees(float(roll_gradient(default_car()))) * 9.81, 2)  # [deg/g]
        3.45
    """
    return suspension.roll_gradient(params.suspension, params.mass, params.a, params.b, params.h_cg)


def overturning_ratio(params: VehicleParams):
    """Size of the neglected overturning moment, ``m g (h_cg - h_r) / K_phi`` [-].

    The roll gradient with that moment included would be larger by ``1 / (1 - ratio)``.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> round(float(overturning_ratio(default_car())), 3)  # 6 % for the default car
        0.06
    """
    kf, kr = roll_stiffness(params)
    return params.mass * GRAVITY_MPS2 * (params.h_cg - roll_axis_height(params)) / (kf + kr)


def achievable_roll_share_range(params: VehicleParams) -> tuple[float, float]:
    """Front roll-stiffness shares reachable with non-negative anti-roll bars [-].

    At the current total roll stiffness ``K = K_f + K_r``: from ``k_f t_f^2 / (2 K)`` (no front
    bar) to ``1 - k_r t_r^2 / (2 K)`` (no rear bar). Needs concrete parameters.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> lo, hi = achievable_roll_share_range(default_car())
        >>> bool(lo < 0.55 < hi)
        True
    """
    sf, sr = suspension.spring_roll_stiffness(params.suspension)
    total = sum(float(k) for k in roll_stiffness(params))
    return float(sf) / total, 1.0 - float(sr) / total


def with_roll_front_share(params: VehicleParams, share) -> VehicleParams:
    """Set the front share of the total roll stiffness, keeping the total fixed.

    The anti-roll bars take up the change: ``K_arb,f = share K - k_f t_f^2 / 2`` and
    ``K_arb,r = (1 - share) K - k_r t_r^2 / 2``. Differentiable in ``share`` (and in the
    parameters); high share = more understeer, low = more oversteer (docs/physics.md
    section 3a).

    Args:
        params: vehicle parameters.
        share: front share in (0, 1); when concrete it must lie in
            :func:`achievable_roll_share_range` (non-negative bars).

    Returns:
        The parameters with new ``k_arb_front`` / ``k_arb_rear``.

    Raises:
        ValueError: a concrete share outside (0, 1) or outside the achievable range.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> p = with_roll_front_share(default_car(), 0.7)
        >>> round(float(roll_front_share(p)), 6)
        0.7
    """
    kf, kr = roll_stiffness(params)
    total = kf + kr
    sf, sr = suspension.spring_roll_stiffness(params.suspension)
    if not isinstance(share, jax.core.Tracer) and not any(
        isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(params)
    ):
        s = float(share)
        lo, hi = achievable_roll_share_range(params)
        if not (0.0 < s < 1.0) or not math.isfinite(s):
            raise ValueError(f"roll front share: expected a number in (0, 1), got {s}")
        if s < lo - 1e-12 or s > hi + 1e-12:
            raise ValueError(
                f"roll front share {s:.4f} needs a negative anti-roll bar; with these springs "
                f"and a total roll stiffness of {float(total):.0f} N m/rad the achievable range "
                f"is {lo:.4f} .. {hi:.4f}"
            )
    return replace_fields(
        params, k_arb_front=share * total - sf, k_arb_rear=(1.0 - share) * total - sr
    )


def weight_front_share(params: VehicleParams):
    """Static front axle load share ``b / L`` [-] (thesis 2.23).

    Example:
        >>> from diffveh.io.presets import default_car
        >>> round(float(weight_front_share(default_car())), 3)
        0.552
    """
    return params.b / wheelbase(params)


#: Documented range of :func:`with_weight_front_share` [-] (front-heavy 0.65 to rear-engined
#: 0.35 covers road cars from front-drive saloons to rear-engined sports cars).
WEIGHT_SHARE_RANGE = (0.35, 0.65)


def with_weight_front_share(params: VehicleParams, share) -> VehicleParams:
    """Move the mass centre along the car so that the front axle carries ``share`` of the
    weight, at fixed wheelbase and fixed yaw inertia (a balance lever: ballast or component
    placement; Milliken & Milliken 1995, ch. 5: the static weight distribution sets the
    tyres' share of the understeer gradient).

    Differentiable in ``share``; a concrete value must lie in :data:`WEIGHT_SHARE_RANGE`.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> p = with_weight_front_share(default_car(), 0.5)
        >>> round(float(p.a / (p.a + p.b)), 6)
        0.5
    """
    if not isinstance(share, jax.core.Tracer):
        s = float(share)
        lo, hi = WEIGHT_SHARE_RANGE
        if not (math.isfinite(s) and lo <= s <= hi):
            raise ValueError(f"weight front share: expected a number in [{lo}, {hi}], got {s}")
    length = wheelbase(params)
    return dataclasses.replace(params, a=(1.0 - share) * length, b=share * length)
