"""Documented default vehicles assembled from the CommonRoad, Chrono and Pacejka sources below.

Three presets that differ *only* in the front share of the total roll stiffness (the thesis's
handling-balance knob), and one that oversteers in the linear range. Measured on the 100 m
constant-radius test (``diffveh steady-state``, RK4 1 ms; docs/physics.md section 3a):

====================  ==========  ========================  ==========  ==============
name                  roll front  K_us 0.5-2 m/s^2          at 4 m/s^2  near the limit
====================  ==========  ========================  ==========  ==============
``default``           0.55        1.72 deg/g (lin. 1.65)    2.09        +7.0 deg/g
``understeer``        0.75        1.76 deg/g (lin. 1.65)    2.43        +9.1 deg/g
``oversteer``         0.28        1.67 deg/g (lin. 1.65)    1.64        -6.1 deg/g
``oversteer-linear``  0.55        -0.72 deg/g (lin. -0.77)  -0.54       +2.5 deg/g
====================  ==========  ========================  ==========  ==============

(K_us 0.5-2 m/s^2 from steady turns, ISO 4138's discrete-speed method; the other columns from
the slow speed ramp of ``diffveh steady-state``.)
The thesis's pair understeers alike below about 3 m/s^2 (the split acts through load
transfer and the tyres' load sensitivity) and diverges towards the limit, where the
``oversteer`` car counter-steers. Roll gradient 3.45 deg/g for all (3.41 oversteer-linear).

Balance levers of the default car (*chosen*, typical orders of magnitude for a saloon, which
Gillespie, "Fundamentals of Vehicle Dynamics", 1992, ch. 6, lists as understeer contributions;
no source gives these values for this car): roll steer 0.08 rad/rad front and 0.04 rear
(both understeer), lateral-force compliance steer 0.10 deg/kN front and 0.05 rear (both
understeer), rear cornering-stiffness scale 1.10 (rear tyres 10 % stiffer than the front ones
at equal load, as wider or higher-pressure rear tyres give; Milliken & Milliken 1995, ch. 5).
Together with S1's nearly load-proportional cornering stiffness (0.08 deg/g from the tyres
alone) they give the linear 1.65 deg/g, inside the 1-4 deg/g of road cars. Tyre relaxation
lengths 0.5 m lateral and 0.25 m longitudinal (*typical*, Pacejka 2012 ch. 7 gives lengths of
the order of the contact patch to half a wheel radius) and carcass damping 4 ms (*chosen*:
damping ratio ~0.4 of the wheel's tyre mode at rest, see :mod:`diffveh.model.wheel`).

Provenance of the default passenger car (every value that has no source is marked *typical*):

* Chassis, suspension and wheels: CommonRoad vehicle 2 (BMW 320i), file
  ``CommonRoad-vehicle-models/commonroad_parameters_vehicle1-3_SI.json`` (BSD-3-Clause, TUM
  Cyber-Physical Systems; values in SI as converted by that repository):
  ``m`` = 1093.295 kg (total mass), ``I_Phi_s`` = 207.27 kg m^2 (sprung roll inertia, used as
  the body's), ``I_y_s`` = 1565.82 kg m^2 (sprung pitch inertia), ``I_z`` = 1791.60 kg m^2,
  ``a`` = 1.1562 m, ``b`` = 1.4227 m, ``T_f`` = 1.38684 m, ``T_r`` = 1.36398 m,
  ``h_cg`` = 0.57487 m, ``K_sf`` = 24453.1 N/m, ``K_sr`` = 19635.5 N/m (corner springs),
  ``K_sdf`` = 1786.2 N s/m, ``K_sdr`` = 1649.1 N s/m (corner dampers), ``R_w`` = 0.344 m,
  ``I_y_w`` = 1.7 kg m^2 (wheel spin inertia).
* Roll-centre heights: CommonRoad gives none (``h_raf = h_rar = 0``). *Typical* values for a
  passenger car with strut / double-wishbone front and multi-link rear: 0.08 m front, 0.12 m
  rear (rear above front: the usual forward-down inclined roll axis).
* Total roll stiffness: *chosen* 85 000 N m/rad, i.e. a roll gradient of
  ``m (h_cg - h_r) / K`` = 3.45 deg/g, typical of a saloon (3-7 deg/g). The springs alone give
  23 516 N m/rad front and 18 265 N m/rad rear, so with non-negative anti-roll bars (given as
  axle roll stiffness in N m/rad) the front share can be set anywhere in 0.277 .. 0.785.
* Engine: Chrono sedan ``projectchrono-chrono/data/vehicle/sedan/powertrain/
  Sedan_EngineSimpleMap.json`` (BSD-3-Clause), "Map Full Throttle" from 1000 to 6500 rpm
  (the -10 rpm point is dropped; below 1000 rpm the clutch slips, ``engine_min_speed``).
  Shift speed 6000 rpm: *chosen* near the map's power peak (185 kW at 5500-6000 rpm); the
  Chrono automatic shifts earlier (4000-4500 rpm), for economy.
* Gearbox: Chrono ``Sedan_AutomaticTransmissionSimpleMap.json`` forward ratios 0.265, 0.489,
  0.784, 1.063, 1.276, 1.499 and ``Sedan_Driveline2WD.json`` conical gear 0.2, both given by
  Chrono as output / input speed; here inverted to engine / output: 3.774, 2.045, 1.276,
  0.941, 0.784, 0.667 and final drive 5.0. Driven axle: rear (Chrono driveline on suspension
  index 1, the rear axle; the BMW 320i is also rear-wheel drive).
* Driveline efficiency 0.90: *typical* (no source).
* Brakes: Chrono ``Sedan_BrakeSimple.json`` allows 2000 N m per wheel. Total maximum
  5000 N m (*chosen*: 1.35 g of brake force at R_w = 0.344 m; with the bias below a front wheel
  gets 1925 N m, within Chrono's 2000 N m). Front bias 0.77: the ideal (equal-utilisation)
  front share at 1 g deceleration for this car, ``(b + h_cg) / L`` = 0.773, so the rear axle
  does not lock first below about 1 g. (TUM's passenger car uses 0.6, for a lower mass
  centre; with this car's high h_cg that would lock the rear first above ~0.2 g.)
* Drag area C_d A = 0.63 m^2 (*typical* saloon: C_d 0.29, A 2.18 m^2); air density
  1.2 kg/m^3 (ISA near 20 degC); rolling resistance 0.010 (*typical* car tyre on asphalt).
* Steering range 25 deg road-wheel angle: Chrono ``Sedan_Vehicle.json``
  "Maximum Steering Angle (deg)".
* Tyre: Pacejka '89 set S1 (Genta, p. 63; docs/physics.md sec. 2) at all four wheels.
"""

from __future__ import annotations

import math

import jax.numpy as jnp

from diffveh.io.tire_sets import load_tire_set
from diffveh.model.balance import with_roll_front_share, with_weight_front_share
from diffveh.model.brakes import BrakeParams
from diffveh.model.powertrain import PowertrainParams
from diffveh.model.resistance import ResistanceParams
from diffveh.model.steering import SteeringParams
from diffveh.model.suspension import SuspensionParams
from diffveh.model.vehicle import VehicleParams, replace_fields
from diffveh.model.wheel import WheelParams

__all__ = [
    "DEFAULT_ROLL_FRONT_SHARE",
    "OVERSTEER_ROLL_FRONT_SHARE",
    "PRESETS",
    "TOTAL_ROLL_STIFFNESS_NM_PER_RAD",
    "UNDERSTEER_ROLL_FRONT_SHARE",
    "default_car",
    "get_preset",
    "oversteer_car",
    "oversteer_linear_car",
    "preset_names",
    "understeer_car",
]

_RPM = 2.0 * math.pi / 60.0

_DEG_PER_KN = math.pi / 180.0 / 1000.0  # deg/kN -> rad/N

TOTAL_ROLL_STIFFNESS_NM_PER_RAD = 85_000.0
"""Total roll stiffness of the presets [N m/rad] (chosen; see the module docstring)."""
ROLL_STEER_FRONT = 0.08
"""Front roll understeer [rad/rad] (chosen; module docstring)."""
ROLL_STEER_REAR = 0.04
"""Rear roll understeer [rad/rad] (chosen; module docstring)."""
COMPLIANCE_STEER_FRONT_DEG_PER_KN = 0.10
"""Front lateral-force compliance understeer [deg/kN] (chosen; module docstring)."""
COMPLIANCE_STEER_REAR_DEG_PER_KN = 0.05
"""Rear lateral-force compliance understeer [deg/kN] (chosen; module docstring)."""
CORNERING_SCALE_REAR = 1.10
"""Rear cornering-stiffness scale [-] (chosen; module docstring)."""
DEFAULT_ROLL_FRONT_SHARE = 0.55
UNDERSTEER_ROLL_FRONT_SHARE = 0.75
OVERSTEER_ROLL_FRONT_SHARE = 0.28

# Chrono sedan full-throttle map (rpm, N m), Sedan_EngineSimpleMap.json, from 1000 rpm.
_ENGINE_MAP_RPM_NM = (
    (1000, 236.8),
    (1200, 296.0),
    (1400, 338.3),
    (1500, 355.2),
    (1600, 370.0),
    (2000, 370.0),
    (2500, 370.0),
    (3000, 370.0),
    (3500, 370.0),
    (4000, 370.0),
    (4500, 370.0),
    (4600, 369.3),
    (4800, 364.0),
    (5000, 353.3),
    (5200, 339.7),
    (5500, 321.2),
    (5700, 309.9),
    (6000, 294.4),
    (6200, 280.4),
    (6500, 244.6),
)
# Chrono sedan ratios (output / input) -> engine / output.
_CHRONO_GEARS = (0.265, 0.489, 0.784, 1.063, 1.276, 1.499)
_CHRONO_CONICAL_GEAR = 0.2


def _base_car(front_share: float) -> VehicleParams:
    """The default passenger car (module docstring) at a given front roll-stiffness share."""
    k_f, k_r = 24453.137879749014, 19635.504745231297  # CommonRoad K_sf, K_sr [N/m]
    t_f, t_r = 1.38684, 1.36398  # CommonRoad T_f, T_r [m]
    spring_roll_f = 0.5 * k_f * t_f**2
    spring_roll_r = 0.5 * k_r * t_r**2
    # Start from an even split of the bars; with_roll_front_share sets the requested share.
    arb_total = TOTAL_ROLL_STIFFNESS_NM_PER_RAD - spring_roll_f - spring_roll_r

    def f(x):  # strongly typed float leaves (float64 under x64)
        return jnp.asarray(x, dtype=float)

    params = VehicleParams(
        mass=f(1093.2952334674046),  # CommonRoad m [kg]
        i_xx=f(207.26524557936952),  # CommonRoad I_Phi_s [kg m^2]
        i_yy=f(1565.8178787125541),  # CommonRoad I_y_s [kg m^2]
        i_zz=f(1791.5995300122856),  # CommonRoad I_z [kg m^2]
        a=f(1.1561957064),  # CommonRoad a [m]
        b=f(1.4227170936),  # CommonRoad b [m]
        h_cg=f(0.5748689544),  # CommonRoad h_cg [m]
        suspension=SuspensionParams(
            track_front=f(t_f),
            track_rear=f(t_r),
            h_rc_front=f(0.08),  # typical [m]
            h_rc_rear=f(0.12),  # typical [m]
            k_spring_front=f(k_f),
            k_spring_rear=f(k_r),
            c_damper_front=f(1786.2441002440723),  # CommonRoad K_sdf [N s/m]
            c_damper_rear=f(1649.0833034887382),  # CommonRoad K_sdr [N s/m]
            k_arb_front=f(0.5 * arb_total),
            k_arb_rear=f(0.5 * arb_total),
        ),
        steering=SteeringParams(
            max_steer=f(math.radians(25.0)),  # Chrono sedan maximum steering angle
            roll_steer_front=f(ROLL_STEER_FRONT),  # chosen, see docstring [rad/rad]
            roll_steer_rear=f(ROLL_STEER_REAR),
            compliance_steer_front=f(COMPLIANCE_STEER_FRONT_DEG_PER_KN * _DEG_PER_KN),
            compliance_steer_rear=f(COMPLIANCE_STEER_REAR_DEG_PER_KN * _DEG_PER_KN),
        ),
        wheels=WheelParams(
            tire=load_tire_set("S1"),
            cornering_scale_front=f(1.0),
            cornering_scale_rear=f(CORNERING_SCALE_REAR),
            wheel_radius=f(0.344),  # CommonRoad R_w [m]
            wheel_inertia=f(1.7),  # CommonRoad I_y_w [kg m^2]
            relaxation_length_lateral=f(0.5),  # typical [m]
            relaxation_length_longitudinal=f(0.25),  # typical [m]
            carcass_damping=f(0.004),  # chosen [s]
        ),
        powertrain=PowertrainParams(
            engine_speeds=f([rpm * _RPM for rpm, _ in _ENGINE_MAP_RPM_NM]),
            engine_torques=f([nm for _, nm in _ENGINE_MAP_RPM_NM]),
            engine_min_speed=f(1000.0 * _RPM),
            shift_speed=f(6000.0 * _RPM),
            gear_ratios=f([1.0 / g for g in _CHRONO_GEARS]),
            final_drive=f(1.0 / _CHRONO_CONICAL_GEAR),
            driveline_efficiency=f(0.90),  # typical
            drive_front_share=f(0.0),  # rear-wheel drive (Chrono sedan driveline)
        ),
        brakes=BrakeParams(
            brake_torque_max=f(5000.0),  # chosen, see docstring [N m]
            brake_bias_front=f(0.77),  # ideal at 1 g for this car
        ),
        resistance=ResistanceParams(
            drag_area=f(0.63),  # typical [m^2]
            air_density=f(1.2),  # [kg/m^3]
            rolling_resistance=f(0.010),  # typical
        ),
    )
    return with_roll_front_share(params, front_share)


def default_car() -> VehicleParams:
    """The default passenger car (BMW 320i chassis from CommonRoad, Chrono sedan powertrain,
    tyre S1), front roll-stiffness share 0.55. Provenance of every value: module docstring.

    Example:
        >>> p = default_car()
        >>> round(float(p.mass), 1)
        1093.3
    """
    return _base_car(DEFAULT_ROLL_FRONT_SHARE)


def understeer_car() -> VehicleParams:
    """:func:`default_car` with the front roll-stiffness share raised to 0.75 (understeer).

    Example:
        >>> from diffveh.model.balance import roll_front_share
        >>> round(float(roll_front_share(understeer_car())), 2)
        0.75
    """
    return _base_car(UNDERSTEER_ROLL_FRONT_SHARE)


def oversteer_car() -> VehicleParams:
    """:func:`default_car` with the front roll-stiffness share lowered to 0.28 (oversteer at
    the limit).

    Example:
        >>> from diffveh.model.balance import roll_front_share
        >>> round(float(roll_front_share(oversteer_car())), 2)
        0.28
    """
    return _base_car(OVERSTEER_ROLL_FRONT_SHARE)


OVERSTEER_LINEAR_WEIGHT_FRONT_SHARE = 0.42
"""Static front weight share of ``oversteer-linear`` [-] (rear-engined layout)."""
OVERSTEER_LINEAR_CORNERING_SCALE_REAR = 0.85
"""Rear cornering-stiffness scale of ``oversteer-linear`` [-]."""


def oversteer_linear_car() -> VehicleParams:
    """A car that oversteers in the linear range: :func:`default_car` with the mass centre
    moved back to a 42/58 front/rear split (a rear-engined layout), rear tyres of 15 % less
    cornering stiffness than the front ones (the opposite of the usual rear-biased tyre
    fitment), and no roll or compliance steer. Linear understeer gradient about -0.8 deg/g,
    critical speed about 43 m/s (module docstring for the measured figures).

    Example:
        >>> from diffveh.model.balance import weight_front_share
        >>> round(float(weight_front_share(oversteer_linear_car())), 2)
        0.42
    """
    car = with_weight_front_share(
        _base_car(DEFAULT_ROLL_FRONT_SHARE), OVERSTEER_LINEAR_WEIGHT_FRONT_SHARE
    )
    return replace_fields(
        car,
        cornering_scale_rear=jnp.asarray(OVERSTEER_LINEAR_CORNERING_SCALE_REAR, dtype=float),
        roll_steer_front=jnp.asarray(0.0, dtype=float),
        roll_steer_rear=jnp.asarray(0.0, dtype=float),
        compliance_steer_front=jnp.asarray(0.0, dtype=float),
        compliance_steer_rear=jnp.asarray(0.0, dtype=float),
    )


PRESETS = {
    "default": default_car,
    "understeer": understeer_car,
    "oversteer": oversteer_car,
    "oversteer-linear": oversteer_linear_car,
}
"""Named presets: name -> function returning :class:`~diffveh.model.vehicle.VehicleParams`."""


def preset_names() -> list[str]:
    """Names accepted by :func:`get_preset`."""
    return list(PRESETS)


def get_preset(name: str) -> VehicleParams:
    """A named preset (case-insensitive).

    Raises:
        ValueError: unknown name; the message lists the presets.

    Example:
        >>> from diffveh.model.balance import roll_front_share
        >>> round(float(roll_front_share(get_preset("Understeer"))), 2)
        0.75
    """
    key = str(name).strip().lower()
    if key not in PRESETS:
        raise ValueError(f"unknown vehicle preset {name!r}; available: {', '.join(PRESETS)}")
    return PRESETS[key]()
