"""Costs of a lap for the optimiser (SPEC sec. 7): pure, jit-able, differentiable.

* ``lap_time`` [s]: the interpolated finish-line crossing (``t_max`` if the lap is not
  finished, which has zero gradient: keep the penalty weight high enough to stay on track);
* ``rms_offset`` [m]: root mean square of the lateral offset over the lap;
* ``peak_offset`` [m]: the smooth (log-mean-exp) peak of |offset|,
  :attr:`~diffveh.simulate.LapResult.smooth_max_offset`;
* ``track_limits`` [m^2 s]: the smooth track-limit penalty, the integral of the squared
  softplus excess beyond the track edges (~0 on track, growing smoothly once the mass
  centre crosses an edge).

The default objective is their weighted sum with :class:`CostWeights`.

Example:
    >>> res = simulate.simulate_lap(car, drv, trk)
    >>> j = objective(res, CostWeights())
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from diffveh.simulate import LapResult

COST_NAMES = ("lap_time", "rms_offset", "peak_offset", "track_limits")


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class CostWeights:
    """Weights of the objective's terms.

    Attributes:
        lap_time: () [-] weight of the lap time [s].
        rms_offset: () [s/m] weight of the RMS offset.
        peak_offset: () [s/m] weight of the smooth peak offset.
        track_limits: () [1/m^2] weight of the track-limit penalty [m^2 s].
    """

    lap_time: float = 1.0
    rms_offset: float = 10.0
    peak_offset: float = 0.0
    track_limits: float = 1000.0


def lap_costs(res: LapResult) -> dict:
    """The individual cost terms of a lap (see the module docstring)."""
    return {
        "lap_time": res.lap_time,
        "rms_offset": res.rms_offset,
        "peak_offset": res.smooth_max_offset,
        "track_limits": res.track_limit_penalty,
    }


def objective(res: LapResult, weights: CostWeights = CostWeights()):
    """() Weighted sum of :func:`lap_costs` (the default objective)."""
    c = lap_costs(res)
    return jnp.asarray(
        weights.lap_time * c["lap_time"]
        + weights.rms_offset * c["rms_offset"]
        + weights.peak_offset * c["peak_offset"]
        + weights.track_limits * c["track_limits"]
    )
