"""ISO 7401 step steer: the yaw-rate and lateral-acceleration response to a steer step from
straight running (run on :mod:`diffveh.sim.manoeuvre_rig`).

The road-wheel angle ramps linearly from 0 to ``steer_rad`` in ``ramp_s`` (0.1 s) starting at
``step_time_s`` (0.5 s). ISO 7401 asks for the steer to be applied as quickly as possible (a
10-90 % rise time of no more than about 0.15 s); the 0.1 s linear ramp rises from 10 to 90 %
in 0.08 s. Figures: steady yaw-rate gain (mean over the last second), yaw-rate response time
(ISO 7401: from 50 % of the steer input to 90 % of the steady yaw rate), peak response time
(from 50 % of the steer input to the yaw-rate peak), overshoot, steady lateral acceleration
(and its response time). The usual ISO 7401 level is 4 m/s^2 of steady lateral acceleration
(:func:`default_steer`).

Example:
    >>> from diffveh.io.presets import default_car
    >>> p = default_car()
    >>> res = step_steer(p, 20.0, default_steer(p, 20.0), duration_s=3.0)
    >>> bool(res.steady_yaw_rate_gain_per_s > 0)
    True
    >>> s = res.summary()  # JSON-ready dict (floats, None for undefined figures)
    >>> s["manoeuvre"]
    'step-steer'
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from diffveh.model import bicycle
from diffveh.model.vehicle import DEFAULT_CONFIG, VehicleConfig, VehicleParams
from diffveh.sim import manoeuvre_rig as rig
from diffveh.sim.manoeuvre_history import History, summary_dict

__all__ = ["StepSteerResult", "default_steer", "step_steer"]


@dataclasses.dataclass(frozen=True)
class StepSteerResult:
    """Figures and histories of :func:`step_steer` (NaN where a figure is undefined).

    Attributes:
        speed_mps: () [m/s] nominal test speed.
        steer_rad: () [rad] final road-wheel steer angle of the step.
        method: integrator name.
        dt_s: () [s] integrator step.
        speed_control: True if a PI loop held the speed, False for the ISO fixed pedal.
        steady_yaw_rate_rad_s: () [rad/s] mean yaw rate over the last ``steady_window_s``.
        steady_yaw_rate_gain_per_s: () [1/s] steady yaw rate / steer.
        linear_model_yaw_rate_gain_per_s: () [1/s] the linear bicycle model's gain
            :func:`diffveh.model.bicycle.yaw_rate_gain` at the test speed.
        yaw_rate_response_time_s: () [s] from 50 % of the steer input to 90 % of the steady
            yaw rate (ISO 7401).
        yaw_rate_peak_time_s: () [s] from 50 % of the steer input to the yaw-rate peak (ISO
            7401 peak response time); NaN when the yaw rate does not overshoot.
        yaw_rate_overshoot_pct: () [%] (peak - steady) / steady * 100, 0 without overshoot.
        lateral_acceleration_steady_mps2: () [m/s^2] mean lateral acceleration over the last
            ``steady_window_s``.
        lateral_acceleration_response_time_s: () [s] from 50 % of the steer input to 90 % of
            the steady lateral acceleration.
        roll_steady_rad: () [rad] mean roll angle over the last ``steady_window_s``.
        final_speed_mps: () [m/s] forward speed at the end of the run.
        steer_50pct_time_s: () [s] time at which the steer reaches 50 % of the step.
        steady_window_s: () [s] length of the averaging window at the end of the run.
        history: :class:`~diffveh.sim.manoeuvre_history.History` of the run.
    """

    speed_mps: float
    steer_rad: float
    method: str
    dt_s: float
    speed_control: bool
    steady_yaw_rate_rad_s: float
    steady_yaw_rate_gain_per_s: float
    linear_model_yaw_rate_gain_per_s: float
    yaw_rate_response_time_s: float
    yaw_rate_peak_time_s: float
    yaw_rate_overshoot_pct: float
    lateral_acceleration_steady_mps2: float
    lateral_acceleration_response_time_s: float
    roll_steady_rad: float
    final_speed_mps: float
    steer_50pct_time_s: float
    steady_window_s: float
    history: History

    def summary(self, include_history: bool = False) -> dict:
        """Strict-JSON dict of the figures (None for NaN), ``"manoeuvre": "step-steer"``
        (the module docstring runs it)."""
        return summary_dict(self, "step-steer", include_history)


def default_steer(params: VehicleParams, speed_mps: float, ay_mps2: float = 4.0) -> float:
    """Road-wheel angle [rad] that gives ``ay_mps2`` of steady lateral acceleration at
    ``speed_mps`` in the linear bicycle model (radius ``u^2 / a_y``), capped at the car's
    ``max_steer``: the ISO 7401 reference level (4 m/s^2) for the steering manoeuvres.

    Example:
        >>> import math
        >>> from diffveh.io.presets import default_car
        >>> round(math.degrees(default_steer(default_car(), 20.0)), 1)  # [deg] at 20 m/s, 4 m/s^2
        2.2
    """
    speed = rig.check_speed(speed_mps)
    radius = speed * speed / ay_mps2
    steer = float(bicycle.steady_steer(params, radius, ay_mps2))
    return min(steer, float(params.steering.max_steer))


def step_steer(
    params: VehicleParams,
    speed_mps: float,
    steer_rad: float,
    *,
    dt: float = 2e-3,
    method: str = "euler",
    duration_s: float = 6.0,
    step_time_s: float = 0.5,
    ramp_s: float = 0.1,
    steady_window_s: float = 1.0,
    speed_control: bool = True,
    sample_dt: float = 0.01,
    config: VehicleConfig = DEFAULT_CONFIG,
) -> StepSteerResult:
    """ISO 7401 step steer from straight running at ``speed_mps`` (module docstring).

    Args:
        params: vehicle parameters (one car).
        speed_mps: [m/s] test speed, in (0, 100].
        steer_rad: [rad] final road-wheel angle, non-zero, ``|steer| <= max_steer``
            (positive = left turn); :func:`default_steer` gives the ISO 4 m/s^2 level.
        dt: [s] integrator step, in (0, 0.01].
        method: integrator, ``"euler"``, ``"heun"`` or ``"rk4"``.
        duration_s: [s] simulated time; at least ``step_time_s + ramp_s + 2 s``.
        step_time_s: [s] start of the steer ramp (>= 0).
        ramp_s: [s] duration of the linear steer ramp (> 0).
        steady_window_s: [s] averaging window for the steady values, at the end of the run.
        speed_control: hold the speed with the PI pedal loop (True) or keep the
            straight-running pedal fixed, as ISO 7401 does (False).
        sample_dt: [s] sampling interval of the histories (rounded to whole steps).
        config: static settings of the vehicle model.

    Returns:
        A :class:`StepSteerResult` (the module docstring runs one).

    Raises:
        ValueError: an argument outside its range (the message names it).
    """
    speed = rig.check_speed(speed_mps)
    steer = rig.check_steer(params, steer_rad)
    dt = rig.check_dt(dt)
    method = rig.check_method(method)
    step_time = rig.finite("step_time_s", step_time_s)
    if step_time < 0:
        raise ValueError(f"step_time_s {step_time_s}: expected a time >= 0 s")
    ramp = rig.check_positive("ramp_s", ramp_s, "s")
    window = rig.check_positive("steady_window_s", steady_window_s, "s")
    duration = rig.finite("duration_s", duration_s)
    min_duration = step_time + ramp + max(2.0, window)
    if duration < min_duration:
        raise ValueError(
            f"duration_s {duration_s}: expected at least {min_duration:g} s (step time + ramp + "
            "2 s of settling)"
        )
    h = rig.run(
        params,
        "step",
        speed,
        duration,
        dt,
        method,
        sample_dt,
        config,
        inputs=dict(amp=steer, t_start=step_time, ramp=ramp),
        speed_control=bool(speed_control),
    )
    t_end = float(h.t[-1])
    last = h.t >= t_end - window - 1e-9
    r_ss = float(np.mean(h.yaw_rate[last]))
    ay_ss = float(np.mean(h.lateral_acceleration[last]))
    t50 = step_time + 0.5 * ramp
    sign = math.copysign(1.0, steer)
    r_signed = sign * h.yaw_rate
    ay_signed = sign * h.lateral_acceleration
    r_level = sign * r_ss
    if r_level > 0:
        t90 = rig.first_crossing(h.t, r_signed, 0.9 * r_level, step_time)
        after = h.t > step_time
        i_peak = int(np.argmax(np.where(after, r_signed, -np.inf)))
        peak = float(r_signed[i_peak])
        overshoot = max(0.0, (peak - r_level) / r_level * 100.0)
        peak_time = float(h.t[i_peak]) - t50 if peak > r_level else float("nan")
    else:  # no yaw response in the steer direction: the transient figures are undefined
        t90 = peak_time = overshoot = float("nan")
    ay_level = sign * ay_ss
    ay90 = (
        rig.first_crossing(h.t, ay_signed, 0.9 * ay_level, step_time) if ay_level > 0 else math.nan
    )
    return StepSteerResult(
        speed_mps=speed,
        steer_rad=steer,
        method=method,
        dt_s=dt,
        speed_control=bool(speed_control),
        steady_yaw_rate_rad_s=r_ss,
        steady_yaw_rate_gain_per_s=r_ss / steer,
        linear_model_yaw_rate_gain_per_s=float(bicycle.yaw_rate_gain(params, speed)),
        yaw_rate_response_time_s=t90 - t50,
        yaw_rate_peak_time_s=peak_time,
        yaw_rate_overshoot_pct=overshoot,
        lateral_acceleration_steady_mps2=ay_ss,
        lateral_acceleration_response_time_s=ay90 - t50,
        roll_steady_rad=float(np.mean(h.roll[last])),
        final_speed_mps=float(h.speed[-1]),
        steer_50pct_time_s=t50,
        steady_window_s=window,
        history=h,
    )
