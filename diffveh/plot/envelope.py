"""Figures of the g-g-v envelope (:mod:`diffveh.model.envelope`) and of a QSS speed profile."""

from __future__ import annotations

import numpy as np

from diffveh.model.envelope import Envelope
from diffveh.plot import subplots

#: Speeds [m/s] whose g-g boundaries are drawn.
GG_SPEEDS = (10.0, 20.0, 30.0, 40.0, 50.0, 60.0)


def envelope_figure(env: Envelope, title: str = ""):
    """Three panels: the limits against speed, the g-g boundaries at a few speeds, and the
    drive and braking limits against the used fraction of the lateral limit."""
    v = np.asarray(env.speeds)
    lat = np.asarray(env.max_lateral)
    drive = np.asarray(env.max_drive)
    brake = np.asarray(env.max_brake)
    frac = np.asarray(env.fractions)
    fig, axes = subplots(1, 2, figsize=(12, 4.8))
    ax = axes[0]
    ax.plot(v, lat, label="max lateral (holding speed)")
    ax.plot(v, drive[:, 0], label="max drive (straight)")
    ax.plot(v, brake[:, 0], label="max braking (straight)")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("speed [m/s]")
    ax.set_ylabel("acceleration [m/s^2]")
    ax.set_title("limits against speed")
    ax.legend()
    ax.grid(alpha=0.3)
    ax = axes[1]
    for speed in GG_SPEEDS:
        if not v[0] <= speed <= v[-1]:
            continue
        ay_max = np.interp(speed, v, lat)
        ay = frac * ay_max
        ax_d = np.array([np.interp(speed, v, drive[:, j]) for j in range(frac.size)])
        ax_b = np.array([np.interp(speed, v, brake[:, j]) for j in range(frac.size)])
        xs = np.concatenate([ay, ay[::-1], -ay, -ay[::-1]])
        ys = np.concatenate([ax_d, -ax_b[::-1], -ax_b, ax_d[::-1]])
        ax.plot(xs, ys, label=f"{speed:.0f} m/s")
    ax.set_xlabel("lateral acceleration [m/s^2]")
    ax.set_ylabel("longitudinal acceleration [m/s^2]")
    ax.set_title("g-g diagram at constant speed")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def qss_figure(track, v, title: str = ""):
    """The QSS speed profile against distance."""
    fig, ax = subplots(figsize=(11, 3.6))
    ax.plot(np.asarray(track.s), np.asarray(v))
    ax.set_xlabel("distance [m]")
    ax.set_ylabel("QSS speed [m/s]")
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig
