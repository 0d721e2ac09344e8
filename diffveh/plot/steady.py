"""The handling diagram (:mod:`diffveh.sim.steady_state`)."""

from __future__ import annotations

from diffveh.plot import subplots


def handling_figure(summary: dict, vehicle_name: str):
    """Matplotlib figure of the handling diagram: steer vs lateral acceleration.

    Args:
        summary: the dict of :func:`diffveh.sim.steady_state.summarise`.
        vehicle_name: label for the title.
    """
    import numpy as np

    from diffveh.model.suspension import GRAVITY_MPS2

    curve = summary["curve"]
    ay = np.asarray(curve["ay_mps2"])
    steer = np.asarray(curve["steer_deg"])
    fig, ax = subplots(figsize=(7, 4.5))
    ax.plot(ay, steer, lw=1.6, label="10-DOF model, steady samples")
    g = GRAVITY_MPS2
    line_ay = np.linspace(0.0, max(float(np.nanmax(ay)) if ay.size else 1.0, 1.0), 50)
    k_lin = summary["linear_model_understeer_gradient_deg_per_g"] / g
    ax.plot(
        line_ay,
        summary["kinematic_steer_deg"] + k_lin * line_ay,
        "--",
        lw=1.2,
        label=f"linear bicycle model ({summary['linear_model_understeer_gradient_deg_per_g']:.2f}"
        " deg/g)",
    )
    ax.axhline(summary["kinematic_steer_deg"], color="0.6", lw=0.8, label="kinematic steer L/R")
    lo, hi = summary.get("fit_range_mps2", (0.5, 3.0))
    ax.axvspan(lo, hi, color="0.9", zorder=0, label="fit range of the low-a_y gradient")
    ax.set_xlabel("lateral acceleration a_y [m/s^2]")
    ax.set_ylabel("road-wheel steer angle [deg]")
    ax.set_title(
        f"Handling diagram, {vehicle_name}, R = {summary['radius_m']:g} m: "
        f"K_us = {summary['understeer_gradient_deg_per_g']:.2f} deg/g, "
        f"a_y,max = {summary['max_lateral_acceleration_mps2']:.2f} m/s^2",
        fontsize=9,
    )
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return fig
