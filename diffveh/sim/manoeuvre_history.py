"""What a manoeuvre records: the sampled :class:`History` of the open-loop rig
(:mod:`diffveh.sim.manoeuvre_rig`) and the strict-JSON form of a manoeuvre's figures.

Strict JSON has no NaN or infinity: a figure that is undefined for a run (NaN, e.g. the peak
time of a yaw rate that does not overshoot) is written as ``null``.

Example:
    >>> import numpy as np
    >>> h = History(**{f.name: np.array([0.0, np.nan]) for f in dataclasses.fields(History)})
    >>> h.to_json_dict()["speed"]
    [0.0, None]
"""

from __future__ import annotations

import dataclasses

import numpy as np

from diffveh.sim.metrics import finite_or_none

__all__ = ["History", "summary_dict"]


@dataclasses.dataclass(frozen=True)
class History:
    """Sampled time histories of a manoeuvre (numpy arrays, first sample at t = 0).

    Attributes:
        t: (n,) [s] time.
        steer: (n,) [rad] commanded road-wheel steer angle (positive left).
        pedal: (n,) [-] pedal in [-1, 1] (throttle > 0 > brake).
        yaw_rate: (n,) [rad/s] heading rate psi_dot (positive counter-clockwise).
        lateral_acceleration: (n,) [m/s^2] lateral acceleration of the mass centre (left +).
        longitudinal_acceleration: (n,) [m/s^2] longitudinal acceleration of the mass centre.
        speed: (n,) [m/s] forward speed u.
        lateral_velocity: (n,) [m/s] lateral velocity v (left +).
        roll: (n,) [rad] roll angle (ISO, positive right side down).
        pitch: (n,) [rad] pitch angle (ISO, positive nose down).
        x: (n,) [m] world position of the mass centre along the initial heading.
        y: (n,) [m] world position to the left of the initial heading.
        wheel_speed: (n, 4) [rad/s] wheel spin rates FL, FR, RL, RR.
    """

    t: np.ndarray
    steer: np.ndarray
    pedal: np.ndarray
    yaw_rate: np.ndarray
    lateral_acceleration: np.ndarray
    longitudinal_acceleration: np.ndarray
    speed: np.ndarray
    lateral_velocity: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    x: np.ndarray
    y: np.ndarray
    wheel_speed: np.ndarray

    def to_json_dict(self) -> dict:
        """The histories as lists of floats (strict JSON: non-finite values become None)."""
        return {
            f.name: _json_list(getattr(self, f.name).tolist()) for f in dataclasses.fields(self)
        }


def _json_float(x):
    """A float for strict JSON: None for NaN / inf / None (``metrics.finite_or_none``)."""
    return None if x is None else finite_or_none(x, None)


def _json_list(values):
    if isinstance(values, list):
        return [_json_list(v) for v in values]
    return _json_float(values)


def summary_dict(result, manoeuvre: str, include_history: bool) -> dict:
    """Strict-JSON dict of a result dataclass's figures (None for NaN / inf), under
    ``"manoeuvre": manoeuvre``; with ``include_history`` also its :class:`History`.

    Example:
        >>> @dataclasses.dataclass(frozen=True)
        ... class R:
        ...     gain: float
        ...     steps: int
        >>> summary_dict(R(float("nan"), 3), "demo", False)
        {'manoeuvre': 'demo', 'gain': None, 'steps': 3}
    """
    out = {"manoeuvre": manoeuvre}
    for f in dataclasses.fields(result):
        value = getattr(result, f.name)
        if f.name == "history":
            continue
        if isinstance(value, bool | str) or value is None:
            out[f.name] = value
        elif isinstance(value, int):
            out[f.name] = value
        else:
            out[f.name] = _json_float(value)
    if include_history:
        out["history"] = result.history.to_json_dict()
    return out
