"""The parameters a sweep or the optimiser can move: their names, documented bounds and units.

Names (docs/optimisation.md) and bounds:

====================  ================================================  ==============
name                  bounds                                            moves
====================  ================================================  ==============
``roll_front_share``  the car's achievable range (non-negative bars,    anti-roll bars
                      ``balance.achievable_roll_share_range``)
                      intersected with [0.25, 0.85]
``xi``                [0.2, 3.0] (``driver.BOUNDS``)                    driver gain
``omega``             [0.1, 5.0] rad/s (``driver.BOUNDS``)              driver gain
``kp``                [0.0, 20.0] rad m (``driver.BOUNDS``)             driver gain
``a_lat_max``         [4, 10] m/s^2                                     speed profile
``a_brake_max``       [3, 10] m/s^2                                     speed profile
``a_drive_max``       [1, 5] m/s^2                                      speed profile
====================  ================================================  ==============

The speed-profile boxes are narrower, realistic parts of
:data:`diffveh.driving.speed_profile.BOUNDS`:
a passenger car on road tyres (peak friction ~1) corners at up to ~9-10 m/s^2 and brakes at up
to ~10 m/s^2; the default car (185 kW, 1093 kg, rear drive) is traction- and power-limited to
well below 5 m/s^2 of drive acceleration above 15 m/s. Below 4 / 3 / 1 m/s^2 the laps are
needlessly slow (and need longer simulations).

:func:`apply` sets parameter values (concrete or traced) on a car, driver and speed-profile
limits; it also knows the other leaves a sweep may vary (:data:`EXTRA_NAMES`: the remaining
driver gains, ``v_max`` and the scalar vehicle parameters), each with its documented range.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import jax

from diffveh.driving import driver as drv
from diffveh.driving import speed_profile as sp
from diffveh.model import balance, vehicle
from diffveh.numerics.fields import specs


def _has_spec(name: str) -> bool:
    try:
        vehicle.field_spec(name)
    except KeyError:
        return False
    return True


#: The parameters the optimiser can move, in their canonical order.
NAMES = ("roll_front_share", "xi", "omega", "kp", "a_lat_max", "a_brake_max", "a_drive_max")
#: Outer box of the front roll-stiffness share (intersected with the car's achievable range).
ROLL_SHARE_BOX = (0.25, 0.85)
DRIVER_NAMES = ("xi", "omega", "kp")
#: Sweep/optimiser names of the internal-model multipliers: ``multiplier_mass``, ...
MULTIPLIER_PREFIX = "multiplier_"
LIMIT_NAMES = ("a_lat_max", "a_brake_max", "a_drive_max")

#: Realistic boxes of the speed-profile limits: their fields' search boxes (inside
#: ``speed_profile.BOUNDS``; :mod:`diffveh.numerics.fields`).
LIMIT_BOUNDS = {n: specs(sp.SpeedProfileParams)[n].search for n in LIMIT_NAMES}

#: Units of every name, for labels and messages (the fields' own, :mod:`diffveh.numerics.fields`).
UNITS = {
    "roll_front_share": "-",
    "weight_front_share": "-",
    **{n: vehicle.field_spec(n).unit for n in vehicle.field_names() if _has_spec(n)},
    **{n: s.unit for n, s in specs(drv.DriverParams).items()},
    **{n: s.unit for n, s in specs(sp.SpeedProfileParams).items()},
}


def _vehicle_field_ranges() -> dict[str, tuple[float, float]]:
    """Scalar vehicle fields and their ranges (:func:`diffveh.model.vehicle.field_spec`)."""
    out = {}
    for name in vehicle.field_names():
        if name in {"k_arb_front", "k_arb_rear"}:
            continue  # use roll_front_share, which keeps the total roll stiffness
        try:
            spec = vehicle.field_spec(name)
        except KeyError:
            continue  # no documented range (the tyre coefficients): not sweepable by name
        if not spec.array:
            out[name] = spec.closed
    out["weight_front_share"] = balance.WEIGHT_SHARE_RANGE
    return out


def extra_bounds() -> dict[str, tuple[float, float]]:
    """Other leaves a sweep may vary, with their documented ranges (not optimised by default).

    The remaining driver gains (:data:`diffveh.driving.driver.BOUNDS`), ``v_max``
    (:data:`diffveh.driving.speed_profile.BOUNDS`) and the scalar vehicle parameters of
    :data:`diffveh.io.params_io.FIELDS` (by their :class:`~diffveh.model.vehicle.VehicleParams`
    field name, e.g. ``mass``, ``h_cg``).
    """
    out = {k: v for k, v in drv.BOUNDS.items() if k not in DRIVER_NAMES}
    for key in drv.MULTIPLIER_KEYS:
        out[MULTIPLIER_PREFIX + key] = drv.MULTIPLIER_BOUNDS
    out["v_max"] = sp.BOUNDS["v_max"]
    for k, v in _vehicle_field_ranges().items():
        out.setdefault(k, v)
    return out


def _vehicle_fields() -> set[str]:
    return set(vehicle.field_names())


EXTRA_NAMES = tuple(extra_bounds())


def bounds(car: vehicle.VehicleParams | None = None) -> dict[str, tuple[float, float]]:
    """Documented bounds of the optimisable parameters (see the module docstring).

    Args:
        car: concrete vehicle parameters; they fix the achievable roll-share range. Without a
            car the roll share gets :data:`ROLL_SHARE_BOX`.
    """
    lo, hi = ROLL_SHARE_BOX
    if car is not None:
        a_lo, a_hi = balance.achievable_roll_share_range(car)
        lo, hi = max(lo, a_lo), min(hi, a_hi)
        if not lo < hi:
            raise ValueError(
                f"roll_front_share: the car's achievable range {a_lo:.4f}..{a_hi:.4f} does not "
                f"overlap the box {ROLL_SHARE_BOX[0]}..{ROLL_SHARE_BOX[1]}"
            )
    out = {"roll_front_share": (lo, hi)}
    for name in DRIVER_NAMES:
        out[name] = tuple(float(v) for v in drv.BOUNDS[name])
    out.update(LIMIT_BOUNDS)
    return out


def all_bounds(car: vehicle.VehicleParams | None = None) -> dict[str, tuple[float, float]]:
    """:func:`bounds` plus :func:`extra_bounds`: every name :func:`apply` knows."""
    return {**bounds(car), **extra_bounds()}


def check_names(names: Sequence[str], *, allow_extra: bool = False, flag: str = "") -> tuple:
    """Validate parameter names (no duplicates, known); returns them as a tuple."""
    where = f"{flag}: " if flag else ""
    known = NAMES + (EXTRA_NAMES if allow_extra else ())
    names = tuple(str(n).strip() for n in names)
    if not names:
        raise ValueError(f"{where}no parameter names given; expected some of {', '.join(NAMES)}")
    for n in names:
        if n not in known:
            extra = " (or another leaf: " + ", ".join(EXTRA_NAMES) + ")" if allow_extra else ""
            raise ValueError(
                f"{where}unknown parameter {n!r}; expected one of {', '.join(NAMES)}{extra}"
            )
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"{where}parameter(s) given twice: {', '.join(dup)}")
    return names


def check_value(name: str, value: float, box: tuple[float, float], flag: str = "") -> float:
    """Raise ``ValueError`` (naming ``flag`` and ``name``) if ``value`` is outside ``box``."""
    where = f"{flag}: " if flag else ""
    v = float(value)
    lo, hi = box
    if not math.isfinite(v) or v < lo - 1e-12 or v > hi + 1e-12:
        unit = UNITS.get(name, "")
        raise ValueError(
            f"{where}{name} = {v:g} is outside its bounds [{lo:g}, {hi:g}]"
            + (f" {unit}" if unit and unit != "-" else "")
        )
    return v


def multiplier_key(name: str) -> str | None:
    """The internal-model multiplier a sweep/optimiser name sets (``"multiplier_mass"`` ->
    ``"mass"``), or None."""
    if name.startswith(MULTIPLIER_PREFIX) and name[len(MULTIPLIER_PREFIX) :] in (
        drv.MULTIPLIER_KEYS
    ):
        return name[len(MULTIPLIER_PREFIX) :]
    return None


def current_values(
    car: vehicle.VehicleParams,
    driver: drv.DriverParams,
    limits: sp.SpeedProfileParams,
    names: Sequence[str] = NAMES,
) -> dict[str, float]:
    """The present values of ``names`` on (car, driver, limits), as floats."""
    out = {}
    for n in names:
        if n == "roll_front_share":
            out[n] = float(balance.roll_front_share(car))
        elif n == "weight_front_share":
            out[n] = float(balance.weight_front_share(car))
        elif multiplier_key(n) is not None:
            out[n] = float(getattr(driver.multipliers, multiplier_key(n)))
        elif hasattr(driver, n) and n not in ("multipliers", "law"):
            out[n] = float(getattr(driver, n))
        elif hasattr(limits, n):
            out[n] = float(getattr(limits, n))
        elif n in _vehicle_fields():
            out[n] = float(vehicle.get_field(car, n))
        else:
            raise ValueError(f"unknown parameter {n!r}")
    return out


def apply(
    values: Mapping[str, jax.Array | float],
    car: vehicle.VehicleParams,
    driver: drv.DriverParams,
    limits: sp.SpeedProfileParams,
    *,
    skill=None,
) -> tuple[vehicle.VehicleParams, drv.DriverParams, sp.SpeedProfileParams]:
    """Set parameter values on a car, driver and limits (differentiable, vmappable).

    Vehicle fields are set first; the roll share then sets the anti-roll bars keeping the
    (possibly changed) total roll stiffness (:func:`diffveh.model.balance.with_roll_front_share`).
    The driver's internal model is built from whatever car it drives (its multipliers are
    relative), so a driver keeps "knowing" a changed car as well as the base one.

    Args:
        values: ``{name: value}``, names from :data:`NAMES` or :data:`EXTRA_NAMES`.
        car, driver, limits: the base parameters.
        skill: optional internal-model mass multiplier.

    Returns:
        (car, driver, limits) with the values set.
    """
    veh_fields = _vehicle_fields()
    car_updates, drv_updates, lim_updates, mult_updates = {}, {}, {}, {}
    for name, val in values.items():
        if name in ("roll_front_share", "weight_front_share"):
            continue
        if name in veh_fields:
            car_updates[name] = val
        elif multiplier_key(name) is not None:
            mult_updates[multiplier_key(name)] = val
        elif name in DRIVER_NAMES or name in drv.BOUNDS:
            drv_updates[name] = val
        elif name in LIMIT_NAMES or name in sp.BOUNDS:
            lim_updates[name] = val
        else:
            raise ValueError(f"unknown parameter {name!r}; expected one of {', '.join(NAMES)}")
    new_car = vehicle.replace_fields(car, **car_updates) if car_updates else car
    if "weight_front_share" in values:
        new_car = balance.with_weight_front_share(new_car, values["weight_front_share"])
    if "roll_front_share" in values:
        new_car = balance.with_roll_front_share(new_car, values["roll_front_share"])
    if skill is not None:
        mult_updates.setdefault("mass", skill)
    if mult_updates:
        drv_updates["multipliers"] = dataclasses.replace(driver.multipliers, **mult_updates)
    if "max_steer" in car_updates:
        drv_updates.setdefault("max_steer", car_updates["max_steer"])
    if drv_updates:
        driver = dataclasses.replace(driver, **drv_updates)
    if lim_updates:
        limits = dataclasses.replace(limits, **lim_updates)
    return new_car, driver, limits
