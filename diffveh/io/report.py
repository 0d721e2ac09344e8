"""Turning lap results into plain data: summary dictionaries and CSV time histories."""

from __future__ import annotations

import io

import numpy as np

from diffveh.sim.metrics import lap_summary
from diffveh.sim.simulate import LapResult

__all__ = ["CSV_COLUMNS", "histories_csv", "lap_summary"]

#: Time-history columns written by :func:`histories_csv`: (column, attribute, scale).
CSV_COLUMNS = [
    ("t_s", "t", 1.0),
    ("s_m", "s", 1.0),
    ("x_m", "x", 1.0),
    ("y_m", "y", 1.0),
    ("offset_m", "offset", 1.0),
    ("heading_error_rad", "heading_error", 1.0),
    ("steer_rad", "steer", 1.0),
    ("pedal", "pedal", 1.0),
    ("speed_mps", "speed", 1.0),
    ("v_target_mps", "v_target", 1.0),
    ("lateral_velocity_mps", "lateral_velocity", 1.0),
    ("lateral_acceleration_mps2", "lateral_acceleration", 1.0),
    ("yaw_rate_radps", "yaw_rate", 1.0),
    ("roll_rad", "roll", 1.0),
    ("pitch_rad", "pitch", 1.0),
    ("gear", "gear", 1.0),
    ("off_track", "off_track", 1.0),
]
WHEELS = ("fl", "fr", "rl", "rr")


def histories_csv(res: LapResult) -> str:
    """The recorded time histories (active part of the lap) as CSV text with SI headers."""
    hist = res.history
    act = np.asarray(hist.active)
    cols, names = [], []
    for col, attr, scale in CSV_COLUMNS:
        cols.append(np.asarray(getattr(hist, attr))[act].astype(float) * scale)
        names.append(col)
    for attr, unit in (("fz", "n"), ("utilisation", "")):
        vals = np.asarray(getattr(hist, attr))[act]
        for k, w in enumerate(WHEELS):
            cols.append(vals[:, k].astype(float))
            names.append(f"{attr}_{w}" + (f"_{unit}" if unit else ""))
    buf = io.StringIO()
    np.savetxt(buf, np.stack(cols, axis=1), delimiter=",", header=",".join(names), fmt="%.6g")
    return buf.getvalue()
