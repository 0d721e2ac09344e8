"""A processed closed track as a function of arc length: periodic interpolation of its
centreline, heading, curvature and widths, and world <-> track (s, n) coordinates.

A :class:`Track` is made from measured points by :func:`diffveh.driving.centreline.process`
(the smoothing pipeline; docs/physics.md section 6, docs/smoothing.md). Interpolation at any
s (:func:`interpolate`) is a periodic Catmull-Rom cubic: C1 in s, differentiable with respect
to s and to the track arrays. Heading is interpolated as its periodic part plus the total
turning ``turning * s / length``.

Example:
    >>> import numpy as np
    >>> from diffveh.driving import centreline
    >>> ring = centreline.process(centreline.circle_points(50.0, 200), np.full(200, 4.0),
    ...                           np.full(200, 4.0), correct_widths=False)
    >>> x, y = to_world(ring, 0.0, 1.0)  # 1 m left of the line (towards the centre)
    >>> s, n = to_track(ring, x, y)
    >>> round(float(n), 6)
    1.0
"""

from __future__ import annotations

import dataclasses
import math
import numbers

import jax
import jax.numpy as jnp


@dataclasses.dataclass(frozen=True)
class TrackConfig:
    """Static settings of the track pre-processing (hashable).

    Every field is checked on construction: a ``ValueError`` names the field, its command-line
    flag and the accepted range (:data:`_CONFIG_RANGES`).

    Attributes:
        ds_m: () [m] target spacing of the resampled track.
        smoothing_wavelength_m: () [m] cut-off wavelength lambda_c of the spectral low-pass
            filter (see the module docstring); 0 disables smoothing.
        oversample: () [-] the polygon is resampled ``oversample`` times finer than the
            output spacing (``length / n``, at most ``ds_m``) before filtering, so that its
            corners do not alias into the pass band.
        projection_iterations: () [-] Newton iterations of :func:`to_track`.
    """

    ds_m: float = 1.0
    smoothing_wavelength_m: float = 15.0
    oversample: int = 4
    projection_iterations: int = 4

    def __post_init__(self):
        for name, flag, lo, hi, unit, what in _CONFIG_RANGES:
            value = getattr(self, name)
            integer = name in ("oversample", "projection_iterations")
            kind = numbers.Integral if integer else numbers.Real
            if (
                isinstance(value, bool)
                or not isinstance(value, kind)
                or not math.isfinite(value)
                or not lo <= value <= hi
            ):
                raise ValueError(
                    f"TrackConfig.{name}{flag}: expected {'an integer' if integer else 'a number'}"
                    f" in [{lo:g}, {hi:g}]{unit} ({what}), got {value!r}"
                )


#: (field, CLI flag, lowest, highest, unit, meaning) of every :class:`TrackConfig` field. The
#: spacing stops at 5 cm (finer than any survey, and a 100 km track would need 2e6 samples) and
#: 10 m (coarser than the shipped files' 5 m points: corners are lost); a cut-off over 1 km
#: removes whole corners (40 m already costs the tightest ones 20-36 % of their curvature,
#: docs/smoothing.md); :func:`diffveh.driving.centreline.process` also bounds it by the track
#: length.
_CONFIG_RANGES = (
    ("ds_m", " (--ds)", 0.05, 10.0, " m", "resampling spacing"),
    (
        "smoothing_wavelength_m",
        " (--smoothing-wavelength)",
        0.0,
        1000.0,
        " m",
        "smoothing cut-off wavelength, 0 = no smoothing",
    ),
    ("oversample", "", 1, 64, "", "resampling factor before filtering"),
    ("projection_iterations", "", 0, 100, "", "Newton steps of to_track"),
)


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Track:
    """A processed closed track, uniformly sampled in arc length (index j at s = j * ds).

    Attributes:
        s: (M,) [m] arc length of the samples, 0 .. length - ds.
        x: (M,) [m] world x of the centreline.
        y: (M,) [m] world y of the centreline.
        heading: (M,) [rad] unwrapped centreline heading (from the x axis, CCW positive).
        curvature: (M,) [1/m] signed curvature, positive turning left.
        w_left: (M,) [m] distance from the centreline to the left edge.
        w_right: (M,) [m] distance from the centreline to the right edge.
        length: () [m] closed length.
        turning: () [rad] total heading change over one lap (+2 pi counter-clockwise).
    """

    s: jax.Array
    x: jax.Array
    y: jax.Array
    heading: jax.Array
    curvature: jax.Array
    w_left: jax.Array
    w_right: jax.Array
    length: jax.Array
    turning: jax.Array

    @property
    def n_points(self) -> int:
        """Number of samples M."""
        return int(self.s.shape[0])

    @property
    def ds(self):
        """() [m] uniform spacing."""
        return self.length / self.s.shape[0]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class TrackPoint:
    """Track quantities at arbitrary arc lengths (any shape).

    Attributes:
        x: [m] centreline x.
        y: [m] centreline y.
        heading: [rad] centreline heading.
        curvature: [1/m] signed curvature.
        w_left: [m] half width to the left edge.
        w_right: [m] half width to the right edge.
    """

    x: jax.Array
    y: jax.Array
    heading: jax.Array
    curvature: jax.Array
    w_left: jax.Array
    w_right: jax.Array


# --------------------------------------------------------------------------------------------
# Periodic interpolation


def _catmull_rom(values, u):
    """Periodic Catmull-Rom cubic through ``values`` (uniform, index units) at positions u."""
    m = values.shape[0]
    i = jnp.floor(u)
    t = u - i
    i = i.astype(jnp.int32)
    p0 = values[(i - 1) % m]
    p1 = values[i % m]
    p2 = values[(i + 1) % m]
    p3 = values[(i + 2) % m]
    t2 = t * t
    t3 = t2 * t
    return 0.5 * (
        2.0 * p1
        + (p2 - p0) * t
        + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * t2
        + (3.0 * p1 - p0 - 3.0 * p2 + p3) * t3
    )


def periodic_interp(values, period, q):
    """Interpolate periodic samples ``values`` (uniform on [0, period)) at positions q.

    Periodic Catmull-Rom cubic: C1, exact at the samples, differentiable in q and values.
    """
    m = values.shape[0]
    u = jnp.mod(q, period) * (m / period)
    return _catmull_rom(values, u)


def interpolate(track: Track, s) -> TrackPoint:
    """Track quantities at arc lengths ``s`` (any shape; periodic, differentiable).

    Args:
        track: a processed :class:`Track`.
        s: [m] arc lengths, any real values (wrapped by the lap length).

    Returns:
        :class:`TrackPoint` with arrays shaped like ``s``.

    Example:
        >>> import numpy as np
        >>> from diffveh.driving import centreline
        >>> ring = centreline.process(centreline.circle_points(50.0, 200), np.full(200, 4.0),
        ...                           np.full(200, 4.0), correct_widths=False)
        >>> tp = interpolate(ring, jnp.array([0.0, 10.0, ring.length + 10.0]))
        >>> [round(float(k) * 50.0, 3) for k in tp.curvature]  # 1/R everywhere
        [1.0, 1.0, 1.0]
        >>> bool(tp.x[1] == tp.x[2])  # periodic in s
        True
    """
    s = jnp.asarray(s)
    L = track.length
    # Heading = periodic part + the lap's total turning, so it stays continuous across laps.
    trend = track.turning / L
    periodic = track.heading - trend * track.s
    return TrackPoint(
        x=periodic_interp(track.x, L, s),
        y=periodic_interp(track.y, L, s),
        heading=periodic_interp(periodic, L, s) + trend * s,
        curvature=periodic_interp(track.curvature, L, s),
        w_left=periodic_interp(track.w_left, L, s),
        w_right=periodic_interp(track.w_right, L, s),
    )


# --------------------------------------------------------------------------------------------
# World <-> track coordinates


def to_world(track: Track, s, n):
    """World coordinates of the point at arc length s and lateral offset n (left positive).

    Returns:
        (x, y) [m], shaped like the broadcast of s and n.
    """
    tp = interpolate(track, s)
    return tp.x - n * jnp.sin(tp.heading), tp.y + n * jnp.cos(tp.heading)


def to_track(track: Track, x, y, config: TrackConfig = TrackConfig()):
    """Track coordinates (s, n) of world points (nearest point on the centreline).

    A coarse nearest-sample search (no gradient flows through the index) is refined by
    ``config.projection_iterations`` Newton steps on the tangency condition
    ``(p - r(s)) . t(s) = 0`` using the interpolated heading and curvature; the result is a
    smooth function of (x, y) away from the track's evolute.

    Args:
        track: a processed :class:`Track`.
        x: [m] world x (any shape).
        y: [m] world y (same shape as x).
        config: static settings.

    Returns:
        (s, n): arc length in [0, length) and signed offset (left positive), [m].
    """
    x = jnp.asarray(x)
    y = jnp.asarray(y)
    shape = jnp.broadcast_shapes(x.shape, y.shape)
    xf = jnp.broadcast_to(x, shape).reshape(-1)
    yf = jnp.broadcast_to(y, shape).reshape(-1)
    d2 = (xf[:, None] - track.x[None, :]) ** 2 + (yf[:, None] - track.y[None, :]) ** 2
    s0 = jax.lax.stop_gradient(track.s[jnp.argmin(d2, axis=1)])

    def newton(_, s):
        tp = interpolate(track, s)
        dx, dy = xf - tp.x, yf - tp.y
        c, sn = jnp.cos(tp.heading), jnp.sin(tp.heading)
        along = dx * c + dy * sn  # residual (p - r) . t
        normal = -dx * sn + dy * c  # offset n
        # d(residual)/ds = -1 + kappa * n  (Frenet-Serret)
        return s + along / (1.0 - tp.curvature * normal)

    s = jax.lax.fori_loop(0, config.projection_iterations, newton, s0)
    tp = interpolate(track, s)
    n = -(xf - tp.x) * jnp.sin(tp.heading) + (yf - tp.y) * jnp.cos(tp.heading)
    s = jnp.mod(s, track.length)
    return s.reshape(shape), n.reshape(shape)
