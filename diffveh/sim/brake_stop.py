"""Straight-line braking to rest with a constant pedal (run on :mod:`diffveh.sim.manoeuvre_rig`).

The pedal (``-1`` = full brake) is applied as a step at t = 0: no driver reaction or brake
build-up time, so distances are those of the fully developed braking. The run goes on until
rest and for a while after it, to show that the car stays at rest (the relaxed tyre slips make
standstill an equilibrium; docs/physics.md section 3b). Figures: stopping distance, mean
deceleration ``u0^2 / (2 d)`` (the key figure: the constant deceleration that stops in the
same distance), the time-averaged deceleration ``u0 / t_rest``, ECE R13-H's mean fully
developed deceleration (0.8 u0 to 0.1 u0), time to rest and the final state. The model has no
ABS: a brake torque above the tyres' grip locks the wheels and the car slides.

Example:
    >>> from diffveh.io.presets import default_car
    >>> res = brake_stop(default_car(), 30.0)  # [m/s]: 108 km/h, near ECE R13-H's 100 km/h
    >>> bool(res.stays_at_rest and 5.0 < res.mean_deceleration_mps2 < 12.0)
    True
    >>> res.summary()["manoeuvre"]
    'brake'
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from diffveh.model.vehicle import DEFAULT_CONFIG, VehicleConfig, VehicleParams
from diffveh.sim import manoeuvre_rig as rig
from diffveh.sim.manoeuvre_history import History, summary_dict

__all__ = ["BrakeStopResult", "brake_stop"]


@dataclasses.dataclass(frozen=True)
class BrakeStopResult:
    """Figures and histories of :func:`brake_stop` (NaN where a figure is undefined).

    Attributes:
        speed_mps: () [m/s] initial speed u0.
        pedal: () [-] constant pedal (< 0: brake; -1 = full brake).
        method: integrator name.
        dt_s: () [s] integrator step.
        stopping_distance_m: () [m] distance travelled from the brake application to rest
            (x at the end of the run, when the car has been at rest for a while).
        mean_deceleration_mps2: () [m/s^2] ``u0^2 / (2 * stopping_distance)``: the constant
            deceleration that stops in the same distance (the key figure).
        time_mean_deceleration_mps2: () [m/s^2] ``(u0 - u_rest) / time_to_stop_s``: the time
            average over the slide (u_rest = ``rest_speed_mps``).
        mfdd_mps2: () [m/s^2] mean fully developed deceleration (ECE R13-H),
            ``(u_b^2 - u_e^2) / (2 (s_e - s_b))`` between u_b = 0.8 u0 and u_e = 0.1 u0.
        peak_deceleration_mps2: () [m/s^2] largest deceleration -a_x in the run.
        time_to_stop_s: () [s] first time the forward speed falls to ``rest_speed_mps``
            (interpolated; the end of the slide, before the body has settled in pitch).
        time_to_rest_s: () [s] first sample time with |u| < ``rest_speed_mps`` (0.01 m/s) and
            all |omega| < ``rest_wheel_speed_rad_s`` (0.01 rad/s): the car and its wheels at
            rest, including the pitch rebound after the stop (NaN if never).
        stays_at_rest: the rest criterion holds at every sample from then to the end.
        final_speed_mps: () [m/s] |u| at the end of the run.
        final_wheel_speed_rad_s: () [rad/s] largest |omega| of the four wheels at the end.
        final_ax_mps2: () [m/s^2] longitudinal acceleration at the end.
        duration_s: () [s] simulated time.
        history: :class:`~diffveh.sim.manoeuvre_history.History` of the run.
    """

    speed_mps: float
    pedal: float
    method: str
    dt_s: float
    stopping_distance_m: float
    mean_deceleration_mps2: float
    time_mean_deceleration_mps2: float
    mfdd_mps2: float
    peak_deceleration_mps2: float
    time_to_stop_s: float
    time_to_rest_s: float
    stays_at_rest: bool
    final_speed_mps: float
    final_wheel_speed_rad_s: float
    final_ax_mps2: float
    duration_s: float
    history: History

    def summary(self, include_history: bool = False) -> dict:
        """Strict-JSON dict of the figures (None for NaN), ``"manoeuvre": "brake"`` (the
        module docstring runs it)."""
        return summary_dict(self, "brake", include_history)


def brake_stop(
    params: VehicleParams,
    speed_mps: float,
    *,
    pedal: float = -1.0,
    dt: float = 2e-3,
    method: str = "euler",
    duration_s: float | None = None,
    rest_speed_mps: float = 0.01,
    rest_wheel_speed_rad_s: float = 0.01,
    sample_dt: float = 0.01,
    config: VehicleConfig = DEFAULT_CONFIG,
) -> BrakeStopResult:
    """Straight-line braking from ``speed_mps`` with a constant pedal until rest (module
    docstring, which runs one).

    Args:
        params: vehicle parameters (one car).
        speed_mps: [m/s] initial speed, in (0, 100].
        pedal: [-] constant pedal in [-1, 0) (-1 = full brake), applied as a step at t = 0.
        dt: [s] integrator step, in (0, 0.01].
        method: integrator, ``"euler"``, ``"heun"`` or ``"rk4"``.
        duration_s: [s] simulated time; default ``speed / a + 3`` with ``a`` 5 m/s^2, or
            80 % of the deceleration the pedal's brake torque would give if that is less
            (a light pedal): the stop, then about 3 s at rest.
        rest_speed_mps: [m/s] |u| below which the car counts as at rest.
        rest_wheel_speed_rad_s: [rad/s] |omega| below which a wheel counts as at rest.
        sample_dt: [s] sampling interval of the histories (rounded to whole steps).
        config: static settings of the vehicle model.

    Returns:
        A :class:`BrakeStopResult`.

    Raises:
        ValueError: an argument outside its range (the message names it).
    """
    speed = rig.check_speed(speed_mps)
    pedal_value = rig.finite("pedal", pedal)
    if not -1.0 <= pedal_value < 0.0:
        raise ValueError(f"pedal {pedal}: expected a brake pedal in [-1, 0) (-1 = full brake)")
    dt = rig.check_dt(dt)
    method = rig.check_method(method)
    if duration_s is None:
        brake_decel = (
            abs(pedal_value)
            * float(params.brakes.brake_torque_max)
            / (float(params.mass) * float(params.wheels.wheel_radius))
        )  # [m/s^2] deceleration the brake torque alone would give
        duration_s = speed / min(0.8 * brake_decel, 5.0) + 3.0
    duration = rig.check_positive("duration_s", duration_s, "s")
    rest_u = rig.check_positive("rest_speed_mps", rest_speed_mps, "m/s")
    rest_w = rig.check_positive("rest_wheel_speed_rad_s", rest_wheel_speed_rad_s, "rad/s")
    h = rig.run(
        params,
        "brake",
        speed,
        duration,
        dt,
        method,
        sample_dt,
        config,
        inputs=dict(brake_pedal=pedal_value),
    )
    at_rest = (np.abs(h.speed) < rest_u) & np.all(np.abs(h.wheel_speed) < rest_w, axis=1)
    hits = np.nonzero(at_rest)[0]
    if hits.size:
        i_rest = int(hits[0])
        t_rest = float(h.t[i_rest])
        stays = bool(at_rest[i_rest:].all())
    else:
        t_rest, stays = float("nan"), False
    t_stop = rig.first_crossing(h.t, -h.speed, -rest_u, -1.0)
    distance = float(h.x[-1] - h.x[0])
    mean_decel = speed * speed / (2.0 * distance) if distance > 0 else float("nan")
    return BrakeStopResult(
        speed_mps=speed,
        pedal=pedal_value,
        method=method,
        dt_s=dt,
        stopping_distance_m=distance,
        mean_deceleration_mps2=mean_decel,
        time_mean_deceleration_mps2=(speed - rest_u) / t_stop if t_stop > 0 else math.nan,
        mfdd_mps2=_mfdd(h, speed),
        peak_deceleration_mps2=float(np.max(-h.longitudinal_acceleration)),
        time_to_stop_s=t_stop,
        time_to_rest_s=t_rest,
        stays_at_rest=stays,
        final_speed_mps=float(abs(h.speed[-1])),
        final_wheel_speed_rad_s=float(np.max(np.abs(h.wheel_speed[-1]))),
        final_ax_mps2=float(h.longitudinal_acceleration[-1]),
        duration_s=float(h.t[-1]),
        history=h,
    )


def _mfdd(h: History, speed: float) -> float:
    """ECE R13-H mean fully developed deceleration between 0.8 u0 and 0.1 u0 [m/s^2]."""
    u_b, u_e = 0.8 * speed, 0.1 * speed

    def position_at(level):
        below = np.nonzero(h.speed <= level)[0]
        if below.size == 0 or below[0] == 0:
            return float("nan")
        i = int(below[0])
        frac = (h.speed[i - 1] - level) / (h.speed[i - 1] - h.speed[i])
        return float(h.x[i - 1] + frac * (h.x[i] - h.x[i - 1]))

    s_b, s_e = position_at(u_b), position_at(u_e)
    if not (math.isfinite(s_b) and math.isfinite(s_e) and s_e > s_b):
        return float("nan")
    return (u_b * u_b - u_e * u_e) / (2.0 * (s_e - s_b))
