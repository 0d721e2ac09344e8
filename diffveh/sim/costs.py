"""Costs of a lap for the optimiser (docs/physics.md sec. 10): pure, jit-able, differentiable.

* ``lap_time`` [s]: the interpolated finish-line crossing (``t_max`` if the lap is not
  finished, which has zero gradient: keep the penalty weight high enough to stay on track);
* ``rms_offset`` [m]: root mean square of the lateral offset over the lap;
* ``peak_offset`` [m]: the smooth (log-mean-exp) peak of |offset|,
  :attr:`~diffveh.sim.metrics.Summary.smooth_max_offset`;
* ``track_limits`` [m^2 s]: the smooth track-limit penalty, the integral of the squared
  softplus excess beyond the track edges (~0 on track, growing smoothly once the mass
  centre crosses an edge).

The default objective is their weighted sum with :class:`CostWeights`. It is what the
optimiser differentiates; :func:`ranking_cost` is the bounded cost that ranks laps, setups and
drivers (a sweep's ``rank_cost``), and :func:`corner_cutting_weight` the RMS-offset weight
above which no lap can buy a lower cost by cutting corners (docs/optimisation.md, "Ranking
laps and drivers").

Example: the objective of a lap's :class:`~diffveh.sim.simulate.LapResult`
(``objective(simulate_lap(car, driver, track), CostWeights())``) reads only these four
fields of its summary, so any object with them shows the arithmetic:
    >>> from types import SimpleNamespace
    >>> res = SimpleNamespace(summary=SimpleNamespace(
    ...     lap_time=80.0, rms_offset=0.1, smooth_max_offset=0.3, track_limit_penalty=0.0))
    >>> round(float(objective(res, CostWeights())), 6)  # 80 s + 10 s/m * 0.1 m
    81.0
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp

from diffveh.numerics.safe import safe_sqrt, smooth_abs

if TYPE_CHECKING:  # the simulator accumulates the terms below: no import at run time
    from diffveh.driving.track import Track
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
    s = res.summary
    return {
        "lap_time": s.lap_time,
        "rms_offset": s.rms_offset,
        "peak_offset": s.smooth_max_offset,
        "track_limits": s.track_limit_penalty,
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


def ranking_cost(
    lap_time, rms_offset, valid, time_budget, half_width, rms_weight=CostWeights.rms_offset
):
    """() [s] the cost that ranks laps (docs/optimisation.md, "Ranking laps and drivers").

    A valid lap costs its lap time plus ``rms_weight`` [s/m] (the objective's, 10) times its RMS
    offset; an invalid one (unfinished, off track, spun or non-finite) costs the time budget
    ``time_budget`` [s] plus ``rms_weight`` times the track's widest half-width ``half_width``
    [m]: more than any valid lap can cost (a valid lap finishes within the budget and keeps its
    mass centre within the half-width, so its RMS offset is at most that), and bounded, unlike
    the objective's track-limit penalty (10^5-10^8 s for a car that leaves the track by tens of
    metres before it is retired). The mean over noise seeds is then the expected cost of a lap
    with a did-not-finish costed as the time budget. Not differentiable across the valid /
    invalid switch: it ranks, the optimiser differentiates :func:`objective`.

    Example:
        >>> float(ranking_cost(100.0, 0.2, True, 150.0, 5.0))   # 100 s + 10 s/m * 0.2 m
        102.0
        >>> float(ranking_cost(99.0, 0.1, False, 150.0, 5.0))   # 150 s + 10 s/m * 5 m
        200.0
    """
    good = jnp.asarray(valid, bool) & jnp.isfinite(lap_time) & jnp.isfinite(rms_offset)
    lap = jnp.where(good, lap_time, 0.0)  # double where: no NaN from the branch not taken
    rms = jnp.where(good, rms_offset, 0.0)
    return jnp.where(
        good, lap + rms_weight * rms, time_budget + rms_weight * jnp.asarray(half_width)
    )


def corner_cutting_weight(track: Track, v):
    """() [s/m] ``sqrt(T * integral(kappa^2 / v ds))``: the most lap time per metre of RMS
    offset that cutting corners can buy at the speed profile ``v`` (M,) [m/s] on the track's
    samples (docs/optimisation.md, "Ranking laps and drivers").

    At a given speed along the centreline ``v(s)``, an offset ``n`` (left positive) shortens
    the path by ``n kappa ds`` and saves ``dt = integral(n kappa / v ds)``; by the
    Cauchy-Schwarz inequality that is at most ``RMS(n) sqrt(T) sqrt(integral(kappa^2 / v
    ds))``, with ``RMS(n)^2 = integral(n^2 / v ds) / T`` the time-weighted mean square and
    ``T = integral(ds / v)``. A tracking weight above this value makes every corner cut cost
    more than the time it gains against tracking the centreline exactly.
    """
    v = jnp.asarray(v)
    ds = track.ds
    t = jnp.sum(ds / v)
    return safe_sqrt(t * jnp.sum(track.curvature**2 / v * ds))
