"""Track geometry: closing, smoothing, arc-length resampling, heading, curvature, widths,
periodic interpolation, and world <-> track (s, n) coordinates.

The pipeline (thesis sec. 4.2, SPEC sec. 5), all in ``jax.numpy``:

1. **Close the loop** (:func:`close_loop`): drop trailing points that repeat or run past the
   start (the Windsor course's last point lies on its first segment).
2. **Resample** the closed polygon uniformly in its chord length sigma (spacing ~``ds_m``).
3. **Smooth** x(sigma), y(sigma) with a spectral low-pass filter
   ``H(lambda) = exp(-(lambda_c / lambda)^4)`` of cut-off wavelength ``lambda_c``
   (``TrackConfig.smoothing_wavelength_m``). Why this filter: measured centrelines have noisy
   curvature (GPS noise, and the kinks of a 5 m polygon become curvature spikes every 5 m), and
   curvature is a second derivative, so the noise must be removed *before* differentiating.
   Unlike a moving average or a Gaussian, whose gain is below 1 at every wavelength and which
   therefore shrinks every corner (a Gaussian of width sigma_g lowers the curvature of a radius-R
   arc by ~sigma_g^2 / (2 R^2)), this filter's gain is 1 - (lambda_c/lambda)^4: at lambda_c =
   15 m it passes a 60 m wavelength at 99.6 % and removes the 5 m polygon kinks entirely
   (gain e^-81). A circle is returned with curvature 1/R to < 0.01 %. The justification plot
   of raw vs processed curvature is ``diffveh track-plot NAME --out FILE.png``
   (``docs/smoothing.md`` discusses it).
4. **Differentiate spectrally**: x', y', x'', y'' from the filtered spectrum; heading
   ``atan2(y', x')`` (unwrapped) and signed curvature ``(x' y'' - y' x'') / |r'|^3``
   (positive = turning left).
5. **Re-parametrise by arc length**: the smoothed curve's arc length s(sigma) is integrated
   spectrally; every quantity is interpolated (periodic cubic) onto a uniform grid in s.
6. **Widths** follow the arc length; when the file gave widths, they are corrected for the
   small normal shift between the raw and the smoothed centreline, so the track *edges* stay
   where the file put them.

Interpolation at any s (:func:`interpolate`) is a periodic Catmull-Rom cubic: C1 in s,
differentiable with respect to s and to the track arrays. Heading is interpolated as its
periodic part plus the total turning ``turning * s / length``.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from diffveh.numerics.safe import safe_atan2


@dataclasses.dataclass(frozen=True)
class TrackConfig:
    """Static settings of the track pre-processing (hashable).

    Attributes:
        ds_m: () [m] target spacing of the resampled track.
        smoothing_wavelength_m: () [m] cut-off wavelength lambda_c of the spectral low-pass
            filter (see the module docstring); 0 disables smoothing.
        oversample: () [-] the polygon is resampled ``oversample`` times finer than ``ds_m``
            before filtering, so that its corners do not alias into the pass band.
        projection_iterations: () [-] Newton iterations of :func:`to_track`.
    """

    ds_m: float = 1.0
    smoothing_wavelength_m: float = 15.0
    oversample: int = 4
    projection_iterations: int = 4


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
# Closing the loop (concrete arrays: it decides how many points to keep)


def close_loop(xy) -> int:
    """Number of leading points to keep so the open list closes cleanly back to its start.

    Trailing points are dropped while they repeat the first point or lie on the first segment
    (within half the median spacing of it, projected inside it): such points run past the
    start line and would make the closing segment double back.

    Args:
        xy: (N, 2) [m] concrete points.

    Returns:
        The count of points to keep (at most N).
    """
    xy = np.asarray(xy, dtype=float)
    spacing = float(np.median(np.linalg.norm(np.diff(xy, axis=0), axis=1)))
    p0, p1 = xy[0], xy[1]
    seg = p1 - p0
    seg_len2 = float(seg @ seg)
    n = len(xy)
    while n > 3:
        p = xy[n - 1]
        d0 = float(np.linalg.norm(p - p0))
        t = float((p - p0) @ seg) / seg_len2
        perp = float(np.linalg.norm(p - (p0 + t * seg)))
        if d0 < 1e-6 * spacing or (0.0 < t <= 1.0 and perp < 0.5 * spacing):
            n -= 1
        else:
            break
    return n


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
        >>> tp = interpolate(track, jnp.array([0.0, 10.0]))
        >>> tp.curvature.shape
        (2,)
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


# --------------------------------------------------------------------------------------------
# Processing


def _spectral_filter(values, period, wavelength):
    """Low-pass filter H = exp(-(wavelength * k / period)^4) and the first two derivatives."""
    m = values.shape[0]
    spec = jnp.fft.rfft(values)
    k = jnp.arange(spec.shape[0])
    if wavelength > 0:
        gain = jnp.exp(-((wavelength * k / period) ** 4))
    else:
        gain = jnp.ones(spec.shape[0])
    omega = 2.0 * jnp.pi * k / period
    # The Nyquist term of an even-length series has no consistent odd derivative: drop it.
    odd = jnp.where((m % 2 == 0) & (k == m // 2), 0.0, 1.0)
    filt = spec * gain
    f0 = jnp.fft.irfft(filt, n=m)
    f1 = jnp.fft.irfft(filt * (1j * omega) * odd, n=m)
    f2 = jnp.fft.irfft(filt * (-(omega**2)), n=m)
    return f0, f1, f2


def _periodic_integral(values, period):
    """Spectral antiderivative of a periodic series: (mean, zero-start periodic part)."""
    m = values.shape[0]
    spec = jnp.fft.rfft(values)
    k = jnp.arange(spec.shape[0])
    omega = 2.0 * jnp.pi * k / period
    safe_omega = jnp.where(k == 0, 1.0, omega)
    odd = jnp.where((k == 0) | ((m % 2 == 0) & (k == m // 2)), 0.0, 1.0)
    part = jnp.fft.irfft(spec / (1j * safe_omega) * odd, n=m)
    return spec[0].real / m, part - part[0]


def process(xy, w_right, w_left, config: TrackConfig = TrackConfig(), *, correct_widths=True):
    """Turn closed centreline points into a uniformly sampled, smoothed :class:`Track`.

    Args:
        xy: (N, 2) [m] closed centreline, open list (already through :func:`close_loop`).
        w_right: (N,) [m] widths to the right edge.
        w_left: (N,) [m] widths to the left edge.
        config: static settings (spacing, smoothing wavelength).
        correct_widths: keep the file's edges fixed when smoothing moves the centreline (set
            False when the widths are a default rather than measured).

    Returns:
        The processed :class:`Track`.

    Example:
        >>> raw = track_io.read_track_csv(track_io.resolve_track("Monza"))
        >>> trk = process(raw.xy, raw.w_right, raw.w_left)
    """
    xy = jnp.asarray(xy)
    m = max(round(polygon_length(xy) / config.ds_m), 8)
    return _process(
        xy,
        jnp.asarray(w_right, dtype=xy.dtype),
        jnp.asarray(w_left, dtype=xy.dtype),
        m=m,
        oversample=config.oversample,
        wavelength=float(config.smoothing_wavelength_m),
        correct_widths=bool(correct_widths),
    )


@functools.partial(jax.jit, static_argnames=("m", "oversample", "wavelength", "correct_widths"))
def _process(xy, w_right, w_left, *, m, oversample, wavelength, correct_widths):
    """Jitted core of :func:`process` for ``m`` output samples (compiled once per shape)."""
    origin = jnp.mean(xy, axis=0)  # conditioning: process coordinates about the centroid
    pts = xy - origin
    closed = jnp.concatenate([pts, pts[:1]], axis=0)
    seg = jnp.linalg.norm(jnp.diff(closed, axis=0), axis=1)
    s_raw = jnp.concatenate([jnp.zeros(1, dtype=xy.dtype), jnp.cumsum(seg)])
    period = s_raw[-1]

    # 2. uniform resampling in the raw chord length sigma (linear along the polygon),
    # oversampled so that the polygon's corners do not alias into the pass band
    mf = m * oversample
    sigma = jnp.arange(mf) * (period / mf)
    xr = jnp.interp(sigma, s_raw, closed[:, 0])
    yr = jnp.interp(sigma, s_raw, closed[:, 1])
    wr_r = jnp.interp(sigma, s_raw, jnp.concatenate([w_right, w_right[:1]]))
    wl_r = jnp.interp(sigma, s_raw, jnp.concatenate([w_left, w_left[:1]]))

    # 3.-4. spectral smoothing and derivatives with respect to sigma
    x0, x1, x2 = _spectral_filter(xr, period, wavelength)
    y0, y1, y2 = _spectral_filter(yr, period, wavelength)
    speed = jnp.sqrt(x1 * x1 + y1 * y1)  # |dr/dsigma| ~ 1, never 0 on a valid track
    kappa = (x1 * y2 - y1 * x2) / speed**3
    heading = jnp.unwrap(safe_atan2(y1, x1))
    # normal shift of the raw points from the smoothed curve, to keep the edges in place
    shift = (-(xr - x0) * y1 + (yr - y0) * x1) / speed
    if not correct_widths:
        shift = jnp.zeros_like(shift)
    wl_r = wl_r + shift
    wr_r = wr_r - shift

    # 5. arc length s(sigma) of the smoothed curve; resample everything uniformly in s
    mean_speed, s_part = _periodic_integral(speed, period)
    length = mean_speed * period
    s_of_sigma = mean_speed * sigma + s_part
    s_out = jnp.arange(m) * (length / m)
    sigma_out = jnp.interp(
        s_out, jnp.concatenate([s_of_sigma, length[None]]), jnp.concatenate([sigma, period[None]])
    )
    turning = heading[-1] - heading[0] + (heading[1] - heading[0])  # ~ +-2 pi
    turning = 2.0 * jnp.pi * jnp.round(turning / (2.0 * jnp.pi))
    trend = turning / period
    head_periodic = heading - trend * sigma

    def at(values):
        return periodic_interp(values, period, sigma_out)

    return Track(
        s=s_out,
        x=at(x0) + origin[0],
        y=at(y0) + origin[1],
        heading=at(head_periodic) + trend * sigma_out,
        curvature=at(kappa),
        w_left=at(wl_r),
        w_right=at(wr_r),
        length=length,
        turning=turning,
    )


def polygon_length(xy) -> float:
    """Closed length [m] of a point list (sum of segments including last -> first)."""
    xy = np.asarray(xy, dtype=float)
    return float(np.sum(np.linalg.norm(np.roll(xy, -1, axis=0) - xy, axis=1)))


def raw_curvature(xy):
    """Curvature [1/m] of the raw points by the three-point (circumscribed circle) formula.

    Used only to show what the smoothing removes; not for simulation.
    """
    p = np.asarray(xy, dtype=float)
    a = np.roll(p, 1, axis=0)
    c = np.roll(p, -1, axis=0)
    ab = p - a
    bc = c - p
    ac = c - a
    cross = ab[:, 0] * bc[:, 1] - ab[:, 1] * bc[:, 0]
    den = np.linalg.norm(ab, axis=1) * np.linalg.norm(bc, axis=1) * np.linalg.norm(ac, axis=1)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    return s, 2.0 * cross / den


def circle_points(radius_m: float, n: int, *, clockwise: bool = False):
    """(n, 2) points on a circle (a test and example helper)."""
    t = np.arange(n) * (2.0 * math.pi / n)
    if clockwise:
        t = -t
    return np.stack([radius_m * np.cos(t), radius_m * np.sin(t)], axis=1)


def stadium_points(straight_m: float, radius_m: float, spacing_m: float = 2.0):
    """(N, 2) points of a stadium: two straights joined by half circles, counter-clockwise.

    The first straight runs along y = -radius from x = 0; a test and example helper.
    """
    pts = [(x, -radius_m) for x in np.arange(0.0, straight_m, spacing_m)]
    step = spacing_m / radius_m
    for a in np.arange(-math.pi / 2, math.pi / 2, step):
        pts.append((straight_m + radius_m * math.cos(a), radius_m * math.sin(a)))
    pts += [(x, radius_m) for x in np.arange(straight_m, 0.0, -spacing_m)]
    for a in np.arange(math.pi / 2, 3 * math.pi / 2, step):
        pts.append((radius_m * math.cos(a), radius_m * math.sin(a)))
    return np.array(pts)
