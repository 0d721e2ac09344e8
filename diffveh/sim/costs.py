"""Costs of a lap for the optimiser (docs/physics.md sec. 10): pure, jit-able, differentiable.

* ``lap_time`` [s]: the interpolated finish-line crossing (``t_max`` if the lap is not
  finished, which has zero gradient: keep the penalty weight high enough to stay on track);
* ``rms_offset`` [m]: root mean square of the lateral offset over the lap;
* ``peak_offset`` [m]: the smooth (log-mean-exp) peak of |offset|,
  :attr:`~diffveh.sim.simulate.LapResult.smooth_max_offset`;
* ``track_limits`` [m^2 s]: the smooth track-limit penalty, the integral of the squared
  softplus excess beyond the track edges (~0 on track, growing smoothly once the mass
  centre crosses an edge).

The default objective is their weighted sum with :class:`CostWeights`.

Example: the objective of a lap's :class:`~diffveh.sim.simulate.LapResult`
(``objective(simulate_lap(car, driver, track), CostWeights())``) reads only these four
fields, so any object with them shows the arithmetic:
    >>> from types import SimpleNamespace
    >>> res = SimpleNamespace(lap_time=80.0, rms_offset=0.1, smooth_max_offset=0.3,
    ...                       track_limit_penalty=0.0)
    >>> round(float(objective(res, CostWeights())), 6)  # 80 s + 10 s/m * 0.1 m
    81.0
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp

from diffveh.numerics.safe import smooth_abs

if TYPE_CHECKING:  # the simulator accumulates the terms below: no import at run time
    from diffveh.sim.simulate import LapResult

COST_NAMES = ("lap_time", "rms_offset", "peak_offset", "track_limits")

#: [m] temperature of the smooth (log-mean-exp) peak offset.
PEAK_TAU_M = 0.02
#: [m] smoothing width of the track-limit penalty's softplus.
PENALTY_TAU_M = 0.05


def peak_offset_term(n):
    """() [-] one sample's term ``|n| / tau`` of the smooth peak's log-sum-exp (smooth |n|)."""
    return smooth_abs(n, 1e-3) / PEAK_TAU_M


def smooth_peak(lse, count):
    """() [m] the smooth peak offset ``tau (lse - log count)`` = tau log(mean(exp(|n| / tau)))
    from the running log-sum-exp ``lse`` of :func:`peak_offset_term` over ``count`` samples."""
    return PEAK_TAU_M * (lse - jnp.log(count))


def track_limit_rate(excess):
    """() [m^2] rate of the track-limit penalty: ``(tau_p softplus(excess / tau_p))^2``, ~0 on
    track (``excess`` < 0, [m] beyond the nearer edge) and ~``excess^2`` far off it."""
    soft = PENALTY_TAU_M * jax.nn.softplus(excess / PENALTY_TAU_M)
    return soft * soft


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
