"""Lap figures: the circuit coloured by speed, and the thesis's signals against distance."""

from __future__ import annotations

import numpy as np

from diffveh.driving.track import Track
from diffveh.plot import figure, subplots
from diffveh.sim import metrics
from diffveh.sim.simulate import LapResult

#: (attribute, label, scale) of the signals the thesis compares (its figures 5.1-5.22).
SIGNALS = [
    ("offset", "lateral offset [m]", 1.0),
    ("steer", "steer angle [deg]", 180.0 / np.pi),
    ("lateral_velocity", "lateral velocity [m/s]", 1.0),
    ("lateral_acceleration", "lateral acceleration [m/s^2]", 1.0),
    ("yaw_rate", "yaw rate [deg/s]", 180.0 / np.pi),
    ("utilisation", "tyre utilisation (max of 4) [-]", 1.0),
]


def signal(res: LapResult, name: str):
    """(distance, values) of a recorded signal over the active part of the lap."""
    hist = res.history
    act = np.asarray(hist.active)
    s = np.asarray(hist.s)[act]
    vals = np.asarray(getattr(hist, name))[act]
    if vals.ndim == 2:
        vals = vals.max(axis=1)
    return s, vals


def lap_figure(res: LapResult, track: Track, title: str):
    """Map coloured by speed with off-track points marked, plus the thesis's six signals."""
    fig = figure(figsize=(15, 10), constrained_layout=True)
    grid = fig.add_gridspec(len(SIGNALS), 2, width_ratios=[1.0, 1.3])
    ax_map = fig.add_subplot(grid[:, 0])
    x, y, th = np.asarray(track.x), np.asarray(track.y), np.asarray(track.heading)
    wl, wr = np.asarray(track.w_left), np.asarray(track.w_right)
    nx, ny = -np.sin(th), np.cos(th)
    close = np.r_[np.arange(len(x)), 0]
    ax_map.plot((x + wl * nx)[close], (y + wl * ny)[close], color="0.4", lw=0.7)
    ax_map.plot((x - wr * nx)[close], (y - wr * ny)[close], color="0.4", lw=0.7)
    act = np.asarray(res.history.active)
    px, py = np.asarray(res.history.x)[act], np.asarray(res.history.y)[act]
    sc = ax_map.scatter(px, py, c=np.asarray(res.history.speed)[act] * 3.6, s=3, cmap="viridis")
    off = np.asarray(res.history.off_track)[act]
    if off.any():
        ax_map.plot(px[off], py[off], "x", color="red", ms=5, label="off track")
        ax_map.legend(loc="best")
    ax_map.plot(x[0], y[0], "o", color="red", ms=6)
    fig.colorbar(sc, ax=ax_map, shrink=0.5, label="speed [km/h]")
    ax_map.set_aspect("equal")
    ax_map.set_xlabel("x [m]")
    ax_map.set_ylabel("y [m]")
    d = metrics.lap_summary(res)
    lap = "no lap time" if d["lap_time_s"] is None else f"lap {d['lap_time_s']:.2f} s"
    ax_map.set_title(f"{title}\n{lap}, {d['verdict']}", fontsize=10)
    first = None
    for i, (name, label, scale) in enumerate(SIGNALS):
        ax = fig.add_subplot(grid[i, 1], sharex=first)
        first = first or ax
        s, v = signal(res, name)
        ax.plot(s, v * scale, lw=0.8)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
        if i < len(SIGNALS) - 1:
            ax.tick_params(labelbottom=False)
    first.set_xlim(0, float(track.length))
    ax.set_xlabel("distance s [m]")
    return fig


def comparison_figure(results: dict, name: str, label: str, scale: float, title: str):
    """One signal of several laps against distance (the thesis's comparison figures)."""
    fig, ax = subplots(figsize=(11, 3.6), constrained_layout=True)
    for key, res in results.items():
        s, v = signal(res, name)
        ax.plot(s, v * scale, lw=0.8, label=key)
    ax.set_xlabel("distance s [m]")
    ax.set_ylabel(label)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig
