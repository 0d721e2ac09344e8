"""Frequency response to a sinusoidal steer (ISO 7401, continuous sinusoidal input at one
frequency; run on :mod:`diffveh.sim.manoeuvre_rig`).

The road-wheel angle is ``steer_rad sin(2 pi f t)`` from t = 0; after ``skip_periods`` whole
periods of transient, the yaw rate, lateral acceleration and the steer itself are fitted over
``fit_periods`` whole periods by linear least squares on ``[sin, cos, 1]``; the amplitude ratio
and phase difference are the frequency-response gain and phase (negative phase = lag). At
low frequency the gain tends to the steady yaw-rate gain of the linear bicycle model
(:func:`diffveh.model.bicycle.yaw_rate_gain`).

Example:
    >>> from diffveh.io.presets import default_car
    >>> res = sine_steer(default_car(), 20.0, 0.01, 1.0)
    >>> bool(res.yaw_rate_phase_deg < 0)  # the yaw rate lags the steer
    True
    >>> res.summary()["manoeuvre"]
    'sine-steer'
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from diffveh.model import bicycle
from diffveh.model.vehicle import DEFAULT_CONFIG, VehicleConfig, VehicleParams
from diffveh.sim import manoeuvre_rig as rig
from diffveh.sim.manoeuvre_history import History, summary_dict

__all__ = ["SineSteerResult", "sine_steer"]


@dataclasses.dataclass(frozen=True)
class SineSteerResult:
    """Figures and histories of :func:`sine_steer` (NaN where a figure is undefined).

    Attributes:
        speed_mps: () [m/s] nominal test speed.
        steer_rad: () [rad] steer amplitude (road-wheel angle).
        frequency_hz: () [Hz] steer frequency.
        method: integrator name.
        dt_s: () [s] integrator step.
        speed_control: True if a PI loop held the speed, False for the ISO fixed pedal.
        yaw_rate_gain_per_s: () [1/s] amplitude of the yaw rate / amplitude of the steer.
        yaw_rate_phase_deg: () [deg] phase of the yaw rate relative to the steer, in
            (-180, 180] (negative = lag).
        lateral_acceleration_gain_mps2_per_rad: () [m/s^2 per rad] amplitude ratio of the
            lateral acceleration to the steer.
        lateral_acceleration_phase_deg: () [deg] phase of the lateral acceleration relative to
            the steer (negative = lag).
        yaw_rate_fit_residual_pct: () [%] RMS residual of the yaw-rate fit over its amplitude
            (a measure of non-linearity / unsettled transient; small is good).
        linear_model_yaw_rate_gain_per_s: () [1/s] the linear model's *steady* gain at the
            test speed (the zero-frequency limit of ``yaw_rate_gain_per_s``).
        skip_periods: number of whole periods skipped as transient.
        fit_periods: number of whole periods fitted.
        fit_start_s: () [s] start of the fitted window.
        history: :class:`~diffveh.sim.manoeuvre_history.History` of the run.
    """

    speed_mps: float
    steer_rad: float
    frequency_hz: float
    method: str
    dt_s: float
    speed_control: bool
    yaw_rate_gain_per_s: float
    yaw_rate_phase_deg: float
    lateral_acceleration_gain_mps2_per_rad: float
    lateral_acceleration_phase_deg: float
    yaw_rate_fit_residual_pct: float
    linear_model_yaw_rate_gain_per_s: float
    skip_periods: int
    fit_periods: int
    fit_start_s: float
    history: History

    def summary(self, include_history: bool = False) -> dict:
        """Strict-JSON dict of the figures (None for NaN), ``"manoeuvre": "sine-steer"``
        (the module docstring runs it)."""
        return summary_dict(self, "sine-steer", include_history)


def _sine_fit(t, x, omega):
    """Least-squares ``x ~ a sin(w t) + b cos(w t) + c``: amplitude, phase [rad], RMS residual.

    Example:
        >>> import numpy as np
        >>> t = np.linspace(0.0, 1.0, 101)
        >>> amp, phase, _ = _sine_fit(t, 2.0 * np.sin(2 * np.pi * t - 0.5), 2 * np.pi)
        >>> round(amp, 9), round(phase, 9)
        (2.0, -0.5)
    """
    basis = np.stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)], axis=1)
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    resid = x - basis @ coef
    return (
        math.hypot(coef[0], coef[1]),
        math.atan2(coef[1], coef[0]),
        float(np.sqrt(np.mean(resid**2))),
    )


def _wrap_deg(angle_rad: float) -> float:
    """Angle in degrees wrapped to (-180, 180].

    Example:
        >>> round(_wrap_deg(math.radians(190.0)), 9)
        -170.0
    """
    deg = math.degrees(angle_rad) % 360.0
    return deg - 360.0 if deg > 180.0 else deg


def sine_steer(
    params: VehicleParams,
    speed_mps: float,
    steer_rad: float,
    frequency_hz: float,
    *,
    dt: float = 2e-3,
    method: str = "euler",
    skip_periods: int | None = None,
    fit_periods: int | None = None,
    speed_control: bool = True,
    sample_dt: float = 0.01,
    config: VehicleConfig = DEFAULT_CONFIG,
) -> SineSteerResult:
    """Continuous sinusoidal steer at constant speed: yaw-rate frequency response at one
    frequency (module docstring, which runs one).

    Args:
        params: vehicle parameters (one car).
        speed_mps: [m/s] test speed, in (0, 100].
        steer_rad: [rad] steer amplitude (road-wheel angle), non-zero, ``|steer| <=
            max_steer``.
        frequency_hz: [Hz] steer frequency, in (0, 5].
        dt: [s] integrator step, in (0, 0.01].
        method: integrator, ``"euler"``, ``"heun"`` or ``"rk4"``.
        skip_periods: whole periods skipped as transient; default: 2 periods, or more so that
            at least 2 s are skipped.
        fit_periods: whole periods fitted; default: 1 period, or more so that at least 3 s are
            fitted.
        speed_control: hold the speed with the PI pedal loop (True) or keep the
            straight-running pedal fixed (False).
        sample_dt: [s] sampling interval of the histories; at most 1/20 of the period.
        config: static settings of the vehicle model.

    Returns:
        A :class:`SineSteerResult`.

    Raises:
        ValueError: an argument outside its range (the message names it).
    """
    speed = rig.check_speed(speed_mps)
    steer = rig.check_steer(params, steer_rad)
    freq = rig.check_frequency(frequency_hz)
    dt = rig.check_dt(dt)
    method = rig.check_method(method)
    period = 1.0 / freq
    if skip_periods is None:
        skip_periods = max(2, math.ceil(2.0 * freq - 1e-9))
    if fit_periods is None:
        fit_periods = max(1, math.ceil(3.0 * freq - 1e-9))
    n_skip = rig.check_count("skip_periods", skip_periods, 1)
    n_fit = rig.check_count("fit_periods", fit_periods, 1)
    sample = rig.check_positive("sample_dt", sample_dt, "s")
    if sample > period / 20.0:
        raise ValueError(
            f"sample_dt {sample_dt}: expected at most 1/20 of the period ({period / 20:g} s)"
        )
    if dt > period / 20.0:
        raise ValueError(f"dt {dt}: expected at most 1/20 of the period ({period / 20:g} s)")
    fit_start = n_skip * period
    duration = (n_skip + n_fit) * period
    h = rig.run(
        params,
        "sine",
        speed,
        duration,
        dt,
        method,
        sample,
        config,
        inputs=dict(amp=steer, t_start=0.0, frequency=freq),
        speed_control=bool(speed_control),
    )
    eps = 1e-9
    window = (h.t >= fit_start - eps) & (h.t < duration - 0.5 * (h.t[1] - h.t[0]))
    tw = h.t[window]
    omega = 2.0 * math.pi * freq
    a_d, ph_d, _ = _sine_fit(tw, h.steer[window], omega)
    a_r, ph_r, res_r = _sine_fit(tw, h.yaw_rate[window], omega)
    a_y, ph_y, _ = _sine_fit(tw, h.lateral_acceleration[window], omega)
    return SineSteerResult(
        speed_mps=speed,
        steer_rad=steer,
        frequency_hz=freq,
        method=method,
        dt_s=dt,
        speed_control=bool(speed_control),
        yaw_rate_gain_per_s=a_r / a_d,
        yaw_rate_phase_deg=_wrap_deg(ph_r - ph_d),
        lateral_acceleration_gain_mps2_per_rad=a_y / a_d,
        lateral_acceleration_phase_deg=_wrap_deg(ph_y - ph_d),
        yaw_rate_fit_residual_pct=100.0 * res_r / a_r if a_r > 0 else float("nan"),
        linear_model_yaw_rate_gain_per_s=float(bicycle.yaw_rate_gain(params, speed)),
        skip_periods=n_skip,
        fit_periods=n_fit,
        fit_start_s=fit_start,
        history=h,
    )
