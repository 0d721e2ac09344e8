"""Figures of the open-loop manoeuvres (:mod:`diffveh.sim.manoeuvres`)."""

from __future__ import annotations

import math

from diffveh.plot import subplots


def manoeuvre_figure(result, title: str, wheel_radius_m: float | None = None):
    """Matplotlib figure of a manoeuvre's time histories (2 x 2 panels).

    Args:
        result: a :class:`~diffveh.sim.manoeuvres.StepSteerResult`,
            :class:`~diffveh.sim.manoeuvres.SineSteerResult` or
            :class:`~diffveh.sim.manoeuvres.BrakeStopResult`.
        title: figure title.
        wheel_radius_m: [m] rolling radius; with it the brake-stop figure also shows the
            wheels' rim speeds ``omega R`` beside the car's speed (locking is visible).

    Example:
        >>> from diffveh.io import presets
        >>> from diffveh.sim import manoeuvres
        >>> res = manoeuvres.brake_stop(presets.default_car(), 10.0)
        >>> fig = manoeuvre_figure(res, "brake stop")
        >>> type(fig).__name__
        'Figure'
    """
    import numpy as np

    from diffveh.sim import manoeuvres as mn

    h = result.history
    t = h.t
    deg = 180.0 / np.pi
    fig, axes = subplots(2, 2, figsize=(10, 6.5), sharex=True)
    ax = axes.ravel()
    if isinstance(result, mn.BrakeStopResult):
        ax[0].plot(t, h.speed, lw=1.5, label="forward speed u")
        if wheel_radius_m is not None:
            ax[0].plot(t, h.wheel_speed[:, 0] * wheel_radius_m, lw=1.0, label="front omega R")
            ax[0].plot(t, h.wheel_speed[:, 2] * wheel_radius_m, lw=1.0, label="rear omega R")
        ax[0].set_ylabel("speed [m/s]")
        ax[0].legend(fontsize=8)
        ax[1].plot(t, h.longitudinal_acceleration, lw=1.2)
        ax[1].set_ylabel("a_x [m/s^2]")
        ax[2].plot(t, h.pitch * deg, lw=1.2)
        ax[2].set_ylabel("pitch [deg] (nose down +)")
        ax[3].plot(t, h.x, lw=1.5)
        ax[3].set_ylabel("distance [m]")
        if math.isfinite(result.time_to_rest_s):
            for a in ax:
                a.axvline(result.time_to_rest_s, color="0.6", lw=0.8, ls="--")
        summary = (
            f"d = {result.stopping_distance_m:.2f} m, mean decel "
            f"{result.mean_deceleration_mps2:.2f} m/s^2"
        )
    else:
        ax[0].plot(t, h.steer * deg, lw=1.5)
        ax[0].set_ylabel("road-wheel steer [deg]")
        ax[1].plot(t, h.yaw_rate * deg, lw=1.5)
        ax[1].set_ylabel("yaw rate [deg/s]")
        ax[2].plot(t, h.lateral_acceleration, lw=1.5)
        ax[2].set_ylabel("a_y [m/s^2]")
        ax[3].plot(t, h.roll * deg, lw=1.5, color="C3")
        ax[3].set_ylabel("roll [deg]", color="C3")
        right = ax[3].twinx()
        right.plot(t, h.speed, lw=1.0, color="C0")
        right.set_ylabel("speed [m/s]", color="C0")
        if isinstance(result, mn.StepSteerResult):
            ax[1].axhline(result.steady_yaw_rate_rad_s * deg, color="0.6", lw=0.8, ls="--")
            summary = (
                f"gain {result.steady_yaw_rate_gain_per_s:.3f} 1/s, response "
                f"{result.yaw_rate_response_time_s:.3f} s, overshoot "
                f"{result.yaw_rate_overshoot_pct:.1f} %"
            )
        else:
            for a in ax:
                a.axvspan(result.fit_start_s, t[-1], color="0.93", zorder=0)
            summary = (
                f"{result.frequency_hz:g} Hz: gain {result.yaw_rate_gain_per_s:.3f} 1/s, "
                f"phase {result.yaw_rate_phase_deg:.1f} deg (shaded: fitted periods)"
            )
    for a in ax:
        a.grid(True, alpha=0.3)
    for a in axes[-1]:
        a.set_xlabel("time [s]")
    fig.suptitle(f"{title}: {summary}", fontsize=10)
    fig.tight_layout()
    return fig
