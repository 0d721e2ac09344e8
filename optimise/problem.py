"""A lap as a differentiable function of a few bounded parameters.

:class:`LapProblem` fixes a track, the static lap settings (default :data:`GRAD_CONFIG`), the
number of steps and the cost weights, and exposes pure functions of a parameter vector ``x``
(in the order of its :class:`~optimise.space.Space`) and of the base ``(car, driver,
limits)``; the base parameters are arguments, not constants, so one compilation serves every
driver skill:

* :meth:`LapProblem.lap` ``(x, car, driver, limits) -> LapResult``;
* :meth:`LapProblem.loss` ``(x, car, driver, limits) -> (cost, summary)`` with the weighted
  objective of :func:`diffveh.sim.costs.objective` and a dict of scalar lap figures;
* :meth:`LapProblem.value_and_grad` ``(mode)``: reverse mode (``jax.value_and_grad``; with the
  per-step ``jax.checkpoint`` of the config its memory stays below 1 GB on a 2.5 km lap) or
  forward mode (``jax.jacfwd``, all tangents in one pass), both through
  :func:`optimise.adam.make_value_and_grad`.

The number of steps is chosen once, at the slowest speed-profile limits of the box (the lower
bound of every limit the space moves, :func:`diffveh.sim.batch.slowest_limits`), so the same
compiled lap serves the whole box. See docs/optimisation.md.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from diffveh.driving import driver as drv
from diffveh.driving import speed_profile as sp
from diffveh.driving.track import Track
from diffveh.model import envelope, vehicle
from diffveh.sim import costs, parameters, simulate
from diffveh.sim.batch import slowest_limits
from optimise.adam import GRAD_MODES, make_value_and_grad
from optimise.space import Space

#: Lap settings for gradients: explicit Euler at 2 ms, the smooth (softmax) gear choice,
#: a checkpoint per step (reverse mode stores one carry per step), coarse records.
GRAD_CONFIG = simulate.SimConfig(
    dt=2e-3, method="euler", smooth_gear=True, checkpoint=True, record_every=50
)

#: Scalar lap figures returned beside the cost (``summary``).
SUMMARY_FIELDS = (
    "lap_time",
    "completed",
    "off_track",
    "spun",
    "non_finite",
    "diverged",
    "rms_offset",
    "max_abs_offset",
    "smooth_max_offset",
    "track_limit_penalty",
    "max_lateral_acceleration",
    "max_utilisation",
    "max_excess_offset",
)

__all__ = [
    "DEFAULT_WEIGHTS",
    "GRAD_CONFIG",
    "GRAD_MODES",
    "SUMMARY_FIELDS",
    "LapProblem",
    "default_driver",
    "summary_of",
]

#: The default objective weights (:class:`diffveh.sim.costs.CostWeights`).
DEFAULT_WEIGHTS = costs.CostWeights()


def summary_of(res: simulate.LapResult, weights: costs.CostWeights) -> tuple:
    """(cost, summary dict) of a lap: the objective, its terms and the lap's scalar figures."""
    terms = costs.lap_costs(res)
    out = {f: getattr(res.summary, f) for f in SUMMARY_FIELDS}
    out.update({f"cost_{k}": jnp.asarray(v) for k, v in terms.items()})
    cost = costs.objective(res, weights)
    out["cost"] = cost
    return cost, out


@dataclasses.dataclass(frozen=True, eq=False)
class LapProblem:
    """A lap on one track as a function of the parameters of ``space`` (module docstring).

    Attributes:
        track: the processed track (an argument of the compiled functions).
        space: the parameters moved and their bounds.
        config: static lap settings.
        n_steps: static number of steps.
        weights: objective weights.
    """

    track: Track
    space: Space
    config: simulate.SimConfig = GRAD_CONFIG
    n_steps: int = 0
    weights: costs.CostWeights = DEFAULT_WEIGHTS
    envelope_config: envelope.EnvelopeConfig | None = None

    @classmethod
    def create(
        cls,
        track: Track,
        car: vehicle.VehicleParams,
        limits: sp.SpeedProfileParams,
        names,
        *,
        config: simulate.SimConfig = GRAD_CONFIG,
        weights: costs.CostWeights = DEFAULT_WEIGHTS,
        n_steps: int | None = None,
        envelope_config: envelope.EnvelopeConfig | None = None,
        aggression: float = 1.0,
    ) -> LapProblem:
        """The problem of moving ``names`` within their documented bounds for ``car``.

        ``n_steps`` defaults to :func:`diffveh.sim.simulate.n_steps_for` at
        :func:`diffveh.sim.batch.slowest_limits` of the box (every moved limit at its lower
        bound).
        With ``envelope_config`` every lap drives on the QSS profile of the car being
        optimised (its envelope is recomputed from the moved parameters inside the
        differentiated lap, so the target speed follows the setup); ``aggression`` is the
        driver's (the lowest of its box if it is moved) and sets the number of steps.
        """
        space = Space.create(names, car)
        if envelope_config is not None:
            fixed = [n for n in space.names if n in sp.BOUNDS]
            if fixed:
                raise ValueError(
                    f"{', '.join(fixed)}: limits of the fixed-limit profile, which the envelope "
                    "profile does not use"
                )
            low = space.bounds_dict().get("aggression", (aggression, aggression))[0]
            if n_steps is None:
                base = envelope.cached_envelope(car, envelope_config)
                n_steps = simulate.n_steps_for(track, config, base, min(low, aggression))
        if n_steps is None:
            slow = slowest_limits(limits, space.names, np.asarray([space.lo]))
            n_steps = simulate.n_steps_for(track, config, slow)
        return cls(
            track=track,
            space=space,
            config=config,
            n_steps=int(n_steps),
            weights=weights,
            envelope_config=envelope_config,
        )

    # ------------------------------------------------------------------ pure functions
    def params(self, x, car, driver, limits):
        """(car, driver, limits) with the values ``x`` applied."""
        return parameters.apply(self.space.as_dict(x), car, driver, limits)

    def lap(self, x, car, driver, limits, track: Track | None = None) -> simulate.LapResult:
        """The lap at parameter values ``x`` (pure; jit/vmap/grad it) on ``track`` (default
        the problem's own)."""
        track = self.track if track is None else track
        c, d, lim = self.params(x, car, driver, limits)
        if self.envelope_config is not None:
            lim = envelope.envelope(c, self.envelope_config)
        return simulate.lap(c, d, track, lim, self.config, self.n_steps)

    def loss(self, x, car, driver, limits, track: Track | None = None):
        """``(cost, summary)`` at ``x`` (pure)."""
        return summary_of(self.lap(x, car, driver, limits, track), self.weights)

    def value_and_grad(self, mode: str = "reverse"):
        """``f(x, car, driver, limits[, track]) -> ((cost, summary), dcost/dx)`` (pure, not
        jitted).

        Args:
            mode: ``"reverse"`` (one backward pass) or ``"forward"`` (one forward pass with
                ``space.size`` tangents).
        """
        loss = self.loss
        if mode == "reverse":
            # reverse mode does not go through an early-exit while_loop: scan the budget
            scan = dataclasses.replace(self.config, early_exit=False)
            loss = dataclasses.replace(self, config=scan).loss
        return make_value_and_grad(loss, mode)

    # ------------------------------------------------------------------ compiled helpers
    def jitted(self, what: str):
        """Jitted ``f(x, car, driver, limits)``: ``"lap"``, ``"loss"``, ``"reverse"``,
        ``"forward"``. The track is an argument of the compiled program, not a constant: every
        problem of the same space, settings and step budget on a track of the same size
        bucket shares one compilation (:mod:`diffveh.sim.engine`)."""
        if what not in ("lap", "loss", "reverse", "forward"):
            raise ValueError(f"jitted: expected lap, loss, reverse or forward, got {what!r}")
        key = (what, self.space, self.config, self.n_steps, self.weights, self.envelope_config)
        fn = _JITTED.get(key)
        if fn is None:
            shape = dataclasses.replace(self, track=None)  # no track kept in the cache
            if what in ("lap", "loss"):
                fn = jax.jit(getattr(shape, what))
            else:
                fn = jax.jit(shape.value_and_grad(what))
            _JITTED[key] = fn
        own = self.track
        return lambda x, car, driver, limits, track=None: fn(
            x, car, driver, limits, own if track is None else track
        )


#: Jitted problem functions by (what, space, config, n_steps, weights, envelope config).
_JITTED: dict = {}


def default_driver(car, skill: float = 1.0) -> drv.DriverParams:
    """The default driver (gains :data:`diffveh.driving.driver.DEFAULT_GAINS`) of a given skill."""
    return drv.make_driver(car, skill=skill)
