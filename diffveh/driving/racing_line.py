"""Racing lines inside the track width: minimum curvature and minimum QSS lap time.

A line is the lateral offset ``n(s)`` (left positive) of a point from the centreline at each
track sample, ``P_i = C_i + n_i N_i`` with the centreline's left normal
``N_i = (-sin psi_i, cos psi_i)``. It is kept inside the track by construction:

    n_i = c_i + r_i tanh(z(s_i)),   c_i +- r_i = the edges minus half the car and a margin,

with ``z`` a periodic cubic B-spline with knots every ``knot_spacing_m`` (a C2 basis: the
line cannot bend faster than its knots allow, its curvature has no steps, and a few hundred
numbers describe it).
The line's own geometry is computed from its points (:func:`path_geometry`): the segment
lengths ``ds_i = |P_{i+1} - P_i|`` and the discrete curvature ``kappa_i = turn_i /
((ds_{i-1} + ds_i) / 2)``, ``turn_i`` the angle between segments ``i - 1`` and ``i``.

Two costs, both minimised over the knots with L-BFGS (``optax.lbfgs``, its zoom line search;
one ``lax.scan`` over the iterations, one compiled program per track size):

* ``"mincurv"``: ``sum(kappa_i^2 ds_i)``, the line's bending energy: the exact discrete
  curvature, not the linearised curvature of the quadratic programme of Heilmeier et al.
  (2019, "Minimum curvature trajectory planning and control for an autonomous race car").
* ``"mintime"``: the QSS lap time along the line on the car's g-g-v envelope,
  :func:`diffveh.driving.speed_profile.path_envelope_profile` with the line's curvature and
  segment lengths: differentiable end to end, so the line is found by gradient.

The centreline (``n = 0``) goes through the same :func:`path_geometry`, so the gain compares
like with like (the chords of the centreline are within ``ds^2 kappa^2 / 24`` of its arcs).
See docs/racing_line.md.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import optax
from numpy.lib.stride_tricks import sliding_window_view

from diffveh.driving import speed_profile as sp
from diffveh.driving.track import Track, periodic_interp
from diffveh.numerics.safe import safe_atan2, safe_norm

__all__ = ["LineConfig", "RacingLine", "bounds", "optimise_line", "path_geometry"]

METHODS = ("mincurv", "mintime")


@dataclasses.dataclass(frozen=True)
class LineConfig:
    """Static settings of a racing line (hashable).

    Attributes:
        method: ``"mintime"`` (QSS lap time) or ``"mincurv"`` (bending energy).
        margin_m: [m] distance kept between the car's side and each track edge, beyond
            ``car_width_m``.
        car_width_m: [m] the width kept clear around the line (half of it to each side): the
            car's width and a safety distance; 2.0 m is TUM's ``w_veh_opt`` for a passenger
            car (docs/racing_line.md).
        knot_spacing_m: [m] spacing of the offset's knots along the track.
        iterations: L-BFGS iterations (of each stage: ``mintime`` first finds the
            minimum-curvature line, then the minimum-time one from there).
        aggression: [-] fraction of the envelope the ``mintime`` line is driven at.
    """

    method: str = "mintime"
    margin_m: float = 0.0
    car_width_m: float = 2.0
    knot_spacing_m: float = 8.0
    iterations: int = 2000
    aggression: float = 1.0

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method {self.method!r}: expected one of {', '.join(METHODS)}")
        checks = (
            ("margin_m", self.margin_m, 0.0, 5.0, "m"),
            ("car_width_m", self.car_width_m, 0.5, 3.0, "m"),
            ("knot_spacing_m", self.knot_spacing_m, 1.0, 100.0, "m"),
            ("aggression", self.aggression, 0.3, 1.1, "-"),
        )
        for name, value, lo, hi, unit in checks:
            if not (lo <= value <= hi):  # also refuses nan
                raise ValueError(f"{name}: expected a value in [{lo}, {hi}] {unit}, got {value}")
        if not (isinstance(self.iterations, int) and 1 <= self.iterations <= 100_000):
            raise ValueError(
                f"iterations: expected an integer in [1, 100000], got {self.iterations}"
            )


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class RacingLine:
    """A racing line and its QSS lap.

    Attributes:
        offset: (M,) [m] lateral offset from the centreline at each track sample (left +).
        x: (M,) [m] world x of the line's points.
        y: (M,) [m] world y of the line's points.
        curvature: (M,) [1/m] the line's signed curvature.
        ds: (M,) [m] length of the line from each point to the next.
        speed: (M,) [m/s] the QSS speed along the line (the car's envelope at the aggression).
        lap_time: () [s] the QSS lap time along the line.
        centreline_lap_time: () [s] the same on the centreline (``n = 0``).
        min_margin: () [m] smallest distance between the car's side and an edge.
        cost: (iterations,) the cost at each iteration (its history).
    """

    offset: jax.Array
    x: jax.Array
    y: jax.Array
    curvature: jax.Array
    ds: jax.Array
    speed: jax.Array
    lap_time: jax.Array
    centreline_lap_time: jax.Array
    min_margin: jax.Array
    cost: jax.Array


def path_geometry(track: Track, offset):
    """(x, y, curvature, ds) of the closed path at ``offset`` from the centreline (module doc)."""
    px = track.x - offset * jnp.sin(track.heading)
    py = track.y + offset * jnp.cos(track.heading)
    ex, ey = jnp.roll(px, -1) - px, jnp.roll(py, -1) - py  # segment i: P_i -> P_{i+1}
    ds = safe_norm(jnp.stack([ex, ey]), axis=0)
    exp, eyp = jnp.roll(ex, 1), jnp.roll(ey, 1)  # segment i - 1
    turn = safe_atan2(exp * ey - eyp * ex, exp * ex + eyp * ey)
    kappa = turn / (0.5 * (ds + jnp.roll(ds, 1)))
    return px, py, kappa, ds


def bounds(track: Track, config: LineConfig):
    """(lo, hi) (M,) [m] the offsets the car's centre may take: the edges less half the car and
    the margin, made smooth and never wider than the edges (a running minimum of the room over
    two knot spacings, then three box filters of a third of a spacing: each filtered value averages
    minima over windows that contain its own sample). Measured widths vary from sample to
    sample; the line keeps to the smooth bounds, so their roughness does not bend it.
    ``ValueError`` if the car and its margins do not fit somewhere (concrete tracks only)."""
    keep = 0.5 * config.car_width_m + config.margin_m
    m = track.n_points
    ds = float(track.length) / m
    half = max(1, round(config.knot_spacing_m / ds))
    third = max(1, half // 3)

    def smooth_min(room):
        room = np.asarray(room, dtype=float)
        wrapped = np.concatenate([room[-half:], room, room[:half]])
        eroded = sliding_window_view(wrapped, 2 * half + 1).min(axis=1)
        for _ in range(3):  # box filters of half-width third (reach 3 third <= half): C2
            w = np.concatenate([eroded[-third:], eroded, eroded[:third]])
            eroded = sliding_window_view(w, 2 * third + 1).mean(axis=1)
        return eroded

    hi = smooth_min(np.asarray(track.w_left) - keep)
    lo = -smooth_min(np.asarray(track.w_right) - keep)
    if np.any(hi - lo <= 0.05):
        i = int(np.argmin(hi - lo))
        raise ValueError(
            f"track width about s = {float(track.s[i]):.0f} m: expected more than the car's "
            f"width plus two margins ({config.car_width_m:g} m + 2 x {config.margin_m:g} m) "
            f"over {config.knot_spacing_m:g} m"
        )
    dtype = track.w_left.dtype
    return jnp.asarray(lo, dtype), jnp.asarray(hi, dtype)


def _knots(track: Track, config: LineConfig) -> int:
    return max(8, round(float(track.length) / config.knot_spacing_m))


def _bspline(coef, period, q):
    """Periodic uniform cubic B-spline with control points ``coef`` at positions q (C2: the
    line's curvature, which follows the offset's second derivative, has no steps)."""
    m = coef.shape[0]
    u = jnp.mod(q, period) * (m / period)
    i = jnp.floor(u)
    t = u - i
    i = i.astype(jnp.int32)
    p0, p1, p2, p3 = (coef[(i + k) % m] for k in (-1, 0, 1, 2))
    t2, t3 = t * t, t * t * t
    w0 = (1.0 - t) ** 3
    w1 = 3.0 * t3 - 6.0 * t2 + 4.0
    w2 = -3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0
    return (w0 * p0 + w1 * p1 + w2 * p2 + t3 * p3) / 6.0


def _offset(track: Track, lo, hi, z):
    c, r = 0.5 * (hi + lo), 0.5 * (hi - lo)
    return c + r * jnp.tanh(_bspline(z, track.length, track.s))


def _qss(track, env, offset, aggression):
    """The path at ``offset`` and its QSS lap: (x, y, curvature, ds, speed, lap time)."""
    px, py, kappa, ds = path_geometry(track, offset)
    v = sp.path_envelope_profile(kappa, ds, env, aggression)
    return px, py, kappa, ds, v, sp.path_lap_time(ds, v)


def _cost(track, env, method: str, aggression, lo, hi, z):
    n = _offset(track, lo, hi, z)
    if method == "mincurv":
        _, _, kappa, ds = path_geometry(track, n)
        return jnp.sum(kappa * kappa * ds)
    return _qss(track, env, n, aggression)[-1]


def optimise_line(track: Track, env, config: LineConfig = LineConfig()) -> RacingLine:
    """The racing line of ``config.method`` on ``track`` for the car of envelope ``env``.

    Starts from the centreline; ``env`` also gives both lap times (at ``config.aggression``).

    Example:
        >>> import numpy as np
        >>> from diffveh.driving import centreline
        >>> ring = centreline.process(centreline.circle_points(50.0, 160), np.full(160, 5.0),
        ...                           np.full(160, 5.0), correct_widths=False)
        >>> line = optimise_line(ring, None, LineConfig(method="mincurv", iterations=30))
        >>> # a circle's least-bending line inside the width is its outer edge: R = 50 + 5 - 1 m
        >>> round(float(np.mean(1.0 / np.asarray(line.curvature))), 1)
        54.0
    """
    lo, hi = bounds(track, config)
    return _optimise(track, env, lo, hi, config, _knots(track, config))


@functools.partial(jax.jit, static_argnames=("config", "n_knots"))
def _optimise(track, env, lo, hi, config: LineConfig, n_knots: int) -> RacingLine:
    # near the centreline (n ~ 0): z = atanh(-c / r) at the knots' positions
    s_knots = jnp.arange(n_knots) * (track.length / n_knots)
    c = periodic_interp(0.5 * (hi + lo), track.length, s_knots)
    r = periodic_interp(0.5 * (hi - lo), track.length, s_knots)
    z0 = jnp.arctanh(jnp.clip(-c / r, -0.99, 0.99))

    def minimise(method, z):
        def cost(z):
            return _cost(track, env, method, config.aggression, lo, hi, z)

        opt = optax.lbfgs()
        value_and_grad = optax.value_and_grad_from_state(cost)

        def step(carry, _):
            z, state = carry
            value, grad = value_and_grad(z, state=state)
            updates, state = opt.update(grad, state, z, value=value, grad=grad, value_fn=cost)
            return (optax.apply_updates(z, updates), state), value

        (z, _), history = jax.lax.scan(step, (z, opt.init(z)), None, length=config.iterations)
        return z, history

    # the minimum-time line starts from the minimum-curvature one (the lap time alone is
    # flat in the offset wherever the car is not at its limit)
    z, history = minimise("mincurv", z0)
    if config.method == "mintime":
        z, history = minimise("mintime", z)
    offset = _offset(track, lo, hi, z)
    keep = 0.5 * config.car_width_m
    margin = jnp.minimum(track.w_left - offset, track.w_right + offset) - keep
    if env is None:  # a geometric line without a car: no lap times
        px, py, kappa, ds = path_geometry(track, offset)
        nan = jnp.full_like(track.length, jnp.nan)
        v, t_line, t_centre = jnp.full_like(ds, jnp.nan), nan, nan
    else:
        px, py, kappa, ds, v, t_line = _qss(track, env, offset, config.aggression)
        t_centre = _qss(track, env, jnp.zeros_like(offset), config.aggression)[-1]
    return RacingLine(
        offset=offset,
        x=px,
        y=py,
        curvature=kappa,
        ds=ds,
        speed=v,
        lap_time=t_line,
        centreline_lap_time=t_centre,
        min_margin=jnp.min(margin),
        cost=history,
    )
