"""Track figure: the circuit with start line and direction, curvature and reference speed."""

from __future__ import annotations

import numpy as np

from diffveh.driving import speed_profile as sp
from diffveh.driving.centreline import raw_curvature
from diffveh.driving.track import Track
from diffveh.io.track_io import RawTrack
from diffveh.plot import figure


def track_figure(track: Track, raw: RawTrack, limits: sp.SpeedProfileParams, v=None):
    """A three-panel figure of a processed track.

    Panels: (1) map with edges, centreline, start line and driving direction; (2) curvature
    vs distance, raw three-point curvature of the file's points beside the processed one (the
    smoothing's justification); (3) reference speed vs distance with the lateral limit.

    Args:
        track: the processed track.
        raw: the file's points (for the raw curvature).
        limits: speed-profile limits.
        v: (M,) reference speed, computed if None.

    Returns:
        The matplotlib figure.
    """
    if v is None:
        v = sp.speed_profile(track, limits)
    s = np.asarray(track.s)
    x, y, th = np.asarray(track.x), np.asarray(track.y), np.asarray(track.heading)
    wl, wr = np.asarray(track.w_left), np.asarray(track.w_right)
    nx, ny = -np.sin(th), np.cos(th)
    v = np.asarray(v)
    v_lat = np.asarray(sp.lateral_limit(track, limits))
    lap_time = float(sp.profile_lap_time(track, v))

    fig = figure(figsize=(12, 9), constrained_layout=True)
    grid = fig.add_gridspec(3, 2, width_ratios=[1.1, 1.0])
    ax_map = fig.add_subplot(grid[:, 0])
    ax_k = fig.add_subplot(grid[0, 1])
    ax_v = fig.add_subplot(grid[1, 1], sharex=ax_k)
    ax_w = fig.add_subplot(grid[2, 1], sharex=ax_k)

    close = np.r_[np.arange(len(s)), 0]
    ax_map.plot((x + wl * nx)[close], (y + wl * ny)[close], color="0.3", lw=0.8)
    ax_map.plot((x - wr * nx)[close], (y - wr * ny)[close], color="0.3", lw=0.8)
    sc = ax_map.scatter(x, y, c=v * 3.6, s=2, cmap="viridis")
    fig.colorbar(sc, ax=ax_map, shrink=0.6, label="reference speed [km/h]")
    ax_map.plot(
        [x[0] - wr[0] * nx[0], x[0] + wl[0] * nx[0]],
        [y[0] - wr[0] * ny[0], y[0] + wl[0] * ny[0]],
        color="red",
        lw=2.5,
        label="start / finish",
    )
    span = max(np.ptp(x), np.ptp(y))
    ax_map.annotate(
        "",
        xy=(x[0] + 0.06 * span * np.cos(th[0]), y[0] + 0.06 * span * np.sin(th[0])),
        xytext=(x[0], y[0]),
        arrowprops={"arrowstyle": "->", "color": "red", "lw": 2},
    )
    ax_map.set_aspect("equal")
    ax_map.set_xlabel("x [m]")
    ax_map.set_ylabel("y [m]")
    ax_map.set_title(f"{raw.name}: {float(track.length):.1f} m, {len(raw.xy)} points in file")
    ax_map.legend(loc="best")

    s_raw, k_raw = raw_curvature(raw.xy)
    ax_k.plot(s_raw, k_raw, ".", ms=2.5, color="0.6", label="raw points (3-point circle)")
    ax_k.plot(s, np.asarray(track.curvature), lw=1.0, color="C0", label="processed")
    kmax = 1.3 * float(np.max(np.abs(np.asarray(track.curvature))))
    ax_k.set_ylim(-kmax, kmax)
    ax_k.set_ylabel("curvature [1/m]")
    ax_k.legend(loc="upper right", fontsize=8)
    ax_k.grid(alpha=0.3)

    ax_v.plot(s, v_lat * 3.6, "--", lw=0.8, color="0.5", label="lateral limit")
    ax_v.plot(s, v * 3.6, lw=1.2, color="C2", label=f"reference speed (lap {lap_time:.2f} s)")
    ax_v.set_ylim(0, 1.1 * float(limits.v_max) * 3.6)
    ax_v.set_ylabel("speed [km/h]")
    ax_v.set_title(
        f"a_lat {float(limits.a_lat_max):g}, brake {float(limits.a_brake_max):g}, "
        f"drive {float(limits.a_drive_max):g} m/s^2, v_max {float(limits.v_max):g} m/s",
        fontsize=9,
    )
    ax_v.legend(loc="lower right", fontsize=8)
    ax_v.grid(alpha=0.3)

    ax_w.plot(s, wl, lw=1.0, label="left")
    ax_w.plot(s, -wr, lw=1.0, label="right")
    ax_w.axhline(0.0, color="0.3", lw=0.6)
    ax_w.set_ylabel("edge offset [m]")
    ax_w.set_xlabel("distance s [m]")
    ax_w.legend(loc="upper right", fontsize=8)
    ax_w.grid(alpha=0.3)
    return fig


def line_figure(track: Track, line, title: str = ""):
    """A racing line (:class:`diffveh.driving.racing_line.RacingLine`) on its track: the map
    with the edges, the centreline and the line coloured by its QSS speed; its offset and the
    room to each edge; its curvature against the centreline's.

    Returns:
        The matplotlib figure.
    """
    s = np.asarray(track.s)
    x, y, th = np.asarray(track.x), np.asarray(track.y), np.asarray(track.heading)
    wl, wr = np.asarray(track.w_left), np.asarray(track.w_right)
    nx, ny = -np.sin(th), np.cos(th)
    n = np.asarray(line.offset)
    fig = figure(figsize=(12, 8), constrained_layout=True)
    grid = fig.add_gridspec(2, 2, width_ratios=[1.1, 1.0])
    ax_map = fig.add_subplot(grid[:, 0])
    ax_n = fig.add_subplot(grid[0, 1])
    ax_k = fig.add_subplot(grid[1, 1], sharex=ax_n)
    close = np.r_[np.arange(len(s)), 0]
    ax_map.plot((x + wl * nx)[close], (y + wl * ny)[close], color="0.3", lw=0.8)
    ax_map.plot((x - wr * nx)[close], (y - wr * ny)[close], color="0.3", lw=0.8)
    ax_map.plot(x[close], y[close], color="0.6", lw=0.6, ls="--", label="centreline")
    speed = np.asarray(line.speed)
    if np.all(np.isfinite(speed)):
        sc = ax_map.scatter(np.asarray(line.x), np.asarray(line.y), c=speed * 3.6, s=2)
        fig.colorbar(sc, ax=ax_map, shrink=0.6, label="QSS speed on the line [km/h]")
    else:
        ax_map.plot(np.asarray(line.x), np.asarray(line.y), color="C0", lw=1.0)
    ax_map.set_aspect("equal")
    ax_map.set_xlabel("x [m]")
    ax_map.set_ylabel("y [m]")
    ax_map.legend(loc="best")
    ax_map.set_title(title)
    ax_n.fill_between(s, -wr, wl, color="0.9", label="track")
    ax_n.plot(s, n, color="C0", label="line offset (left +)")
    ax_n.set_ylabel("offset [m]")
    ax_n.legend(loc="best")
    ax_k.plot(s, np.asarray(track.curvature), color="0.5", lw=0.8, label="centreline")
    ax_k.plot(s, np.asarray(line.curvature), color="C0", lw=0.8, label="line")
    ax_k.set_xlabel("distance along the centreline [m]")
    ax_k.set_ylabel("curvature [1/m]")
    ax_k.legend(loc="best")
    return fig
