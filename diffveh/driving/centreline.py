"""Centreline processing: from a measured point list to a smooth, uniformly sampled
:class:`~diffveh.driving.track.Track`.

The pipeline (thesis sec. 4.2; docs/physics.md section 6 and docs/smoothing.md), all in
``jax.numpy``:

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

Example:
    >>> import numpy as np
    >>> ring = process(circle_points(50.0, 200), np.full(200, 4.0), np.full(200, 4.0),
    ...                correct_widths=False)
    >>> round(float(ring.curvature.mean() * 50.0), 3)  # a circle keeps its curvature 1/R
    1.0
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from diffveh.driving.track import Track, TrackConfig, periodic_interp
from diffveh.numerics import xla
from diffveh.numerics.safe import safe_atan2

__all__ = [
    "DEFAULT_CONFIG",
    "check_encloses_area",
    "check_geometry",
    "circle_points",
    "close_loop",
    "polygon_length",
    "process",
    "raw_curvature",
    "sample_count",
    "stadium_points",
]


# --------------------------------------------------------------------------------------------
# Plausibility of the geometry (concrete arrays)

#: [m] closed length accepted for a road circuit: from a small karting loop (the smallest
#: shipped circuit, Norisring, is 2.3 km; karting tracks are 0.3-1.5 km) to beyond the longest
#: road courses (Nordschleife 21 km, Isle of Man TT 61 km). A track in kilometres or degrees is
#: far shorter, one in millimetres far longer.
TRACK_LENGTH_RANGE_M = (100.0, 100_000.0)
#: [m] median spacing of consecutive points accepted (the shipped files have 5 m): finer than
#: 5 cm is below any survey, coarser than 100 m cannot describe a corner.
POINT_SPACING_RANGE_M = (0.05, 100.0)
#: Unit names and their factor to metres, tried when a centreline is implausible in metres.
_UNIT_GUESSES = (("degrees (lat/lon)", 111_320.0), ("kilometres", 1000.0), ("millimetres", 1e-3))


def _plausible(length, spacing) -> bool:
    lo, hi = TRACK_LENGTH_RANGE_M
    slo, shi = POINT_SPACING_RANGE_M
    return lo <= length <= hi and slo <= spacing <= shi


def check_geometry(xy, where: str = "track centreline") -> None:
    """Reject a centreline whose size is not that of a road circuit in metres.

    The closed length must lie in :data:`TRACK_LENGTH_RANGE_M` and the median spacing of
    consecutive points in :data:`POINT_SPACING_RANGE_M`; otherwise the message says what was
    found and, when rescaling to metres would make it plausible, which unit the file looks
    like (degrees, kilometres or millimetres).

    Args:
        xy: (N, 2) [m] concrete points, N >= 2.
        where: what to name in the message (a file and its columns).

    Raises:
        ValueError: implausible length or spacing.

    Example:
        >>> try:  # a 5 km ring given in kilometres
        ...     check_geometry(circle_points(0.8, 1000), "ring.csv")
        ... except ValueError as err:
        ...     print(str(err).split(": ")[2])
        looks like kilometres; expected metres
    """
    xy = np.asarray(xy, dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):  # 1e300 coordinates: inf, refused
        length = polygon_length(xy)
        spacing = float(np.median(np.linalg.norm(np.diff(xy, axis=0), axis=1)))
        extent = np.ptp(xy, axis=0)
    if _plausible(length, spacing):
        return
    lo, hi = TRACK_LENGTH_RANGE_M
    slo, shi = POINT_SPACING_RANGE_M
    guesses = [
        unit
        for unit, factor in _UNIT_GUESSES
        if _plausible(length * factor, spacing * factor)
        and (factor != 111_320.0 or float(np.abs(xy).max()) <= 180.0)
    ]
    hint = f": looks like {' or '.join(guesses)}" if guesses else ""
    raise ValueError(
        f"{where}: the centreline is {length:.4g} long (extent {extent[0]:.4g} x "
        f"{extent[1]:.4g}, median point spacing {spacing:.3g}){hint}; expected metres: a "
        f"closed length of {lo:g} m to {hi:g} m with points every {slo:g} m to {shi:g} m"
    )


def check_encloses_area(xy, where: str = "track centreline") -> None:
    """Reject a centreline that encloses almost no area: a line driven out and back, whose
    overlap no segment-intersection test sees (a circle encloses L^2 / (4 pi) = 0.08 L^2;
    this asks for 1e-4 L^2). Run it after the self-intersection check: the signed areas of
    a figure eight's two lobes cancel.

    Raises:
        ValueError: naming ``where``, the area and the length.
    """
    xy = np.asarray(xy, dtype=float)
    length = polygon_length(xy)
    x, y = xy[:, 0], xy[:, 1]
    area = 0.5 * abs(float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)))
    if area < 1e-4 * length**2:
        raise ValueError(
            f"{where}: the centreline encloses almost no area ({area:.3g} m^2 for a length "
            f"of {length:.4g} m): a line out and back, not a closed circuit"
        )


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
# Processing


def _spectral_filter(values, period, wavelength):
    """Low-pass filter H = exp(-(wavelength * k / period)^4) and the first two derivatives."""
    m = values.shape[0]
    spec = jnp.fft.rfft(values)
    k = jnp.arange(spec.shape[0])
    gain = jnp.exp(-((wavelength * k / period) ** 4))  # exactly 1 for wavelength 0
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


#: The default pre-processing settings (1 m spacing, 15 m smoothing wavelength).
DEFAULT_CONFIG = TrackConfig()

#: Size buckets of a processed track: sample counts 2^(k/8) rounded up to a multiple of 16.
#: The sample count is the only thing about a track that a compiled lap depends on (the
#: track itself is a traced argument), so circuits whose lengths are within ~9 % of each
#: other share one compiled program; the spacing is at most ``ds_m`` and
#: at least 0.89 of it (0.92 above 300 m at the default 1 m).
BUCKETS_PER_OCTAVE = 8


def sample_count(length: float, ds_m: float) -> int:
    """Samples of a processed track of closed ``length`` [m] at spacing at most ``ds_m`` [m]:
    the smallest bucket (:data:`BUCKETS_PER_OCTAVE`) at or above ``length / ds_m``, at
    least 16.

    Example:
        >>> sample_count(2458.0, 1.0), sample_count(2500.0, 1.0), sample_count(5793.0, 1.0)
        (2656, 2656, 6320)
    """
    need = max(16.0, float(length) / float(ds_m))
    k = math.ceil(BUCKETS_PER_OCTAVE * math.log2(need) - 1e-9)
    return int(16 * math.ceil(2.0 ** (k / BUCKETS_PER_OCTAVE) / 16 - 1e-9))


def process(
    xy,
    w_right,
    w_left,
    config: TrackConfig = DEFAULT_CONFIG,
    *,
    correct_widths=True,
    n_samples: int | None = None,
):
    """Turn closed centreline points into a uniformly sampled, smoothed :class:`Track`.

    Args:
        xy: (N, 2) [m] closed centreline, open list (already through :func:`close_loop`).
        w_right: (N,) [m] widths to the right edge.
        w_left: (N,) [m] widths to the left edge.
        config: static settings (spacing, smoothing wavelength).
        correct_widths: keep the file's edges fixed when smoothing moves the centreline (set
            False when the widths are a default rather than measured).
        n_samples: the number of samples; default the size bucket of :func:`sample_count`
            (pin it only to reproduce a track processed before the buckets, at
            ``round(length / ds_m)`` samples).

    Returns:
        The processed :class:`Track`.

    Raises:
        ValueError: a centreline that is not a road circuit in metres (:func:`check_geometry`)
            or a smoothing cut-off over half its length.

    Example:
        >>> from diffveh.io import track_io
        >>> raw = track_io.read_track_csv(track_io.resolve_track("Monza"))
        >>> trk = process(raw.xy, raw.w_right, raw.w_left, correct_widths=raw.has_widths)
        >>> bool(abs(trk.length - polygon_length(raw.xy)) < 0.01 * trk.length)
        True
    """
    check_geometry(xy)
    length = polygon_length(xy)
    if config.smoothing_wavelength_m > 0.5 * length:
        raise ValueError(
            f"TrackConfig.smoothing_wavelength_m (--smoothing-wavelength) = "
            f"{config.smoothing_wavelength_m:g} m: expected at most half the track's length "
            f"{length:.4g} m (a longer cut-off removes the track's shape)"
        )
    xy = jnp.asarray(xy)
    m = sample_count(length, config.ds_m) if n_samples is None else int(n_samples)
    if m < 8:
        raise ValueError(f"n_samples: expected at least 8 samples, got {m}")
    # the point list padded by repeating its last point (zero-length segments change no arc
    # length) to a size bucket, and to at least the sample count: a file with fewer points
    # than samples (the usual case) shares the program of its sample bucket
    pad = max(sample_count(xy.shape[0], 1.0), m) - xy.shape[0]
    w_right = jnp.asarray(w_right, dtype=xy.dtype)
    w_left = jnp.asarray(w_left, dtype=xy.dtype)
    xy, w_right, w_left = (
        jnp.concatenate([a, jnp.repeat(a[-1:], pad, axis=0)]) for a in (xy, w_right, w_left)
    )
    return _process(
        xy,
        w_right,
        w_left,
        jnp.asarray(config.smoothing_wavelength_m, dtype=xy.dtype),
        jnp.asarray(1.0 if correct_widths else 0.0, dtype=xy.dtype),
        m=m,
        oversample=config.oversample,
    )


@functools.partial(
    jax.jit, static_argnames=("m", "oversample"), compiler_options=xla.BRIEF_PROGRAM_OPTIONS
)
def _process(xy, w_right, w_left, wavelength, correct_widths, *, m, oversample):
    """Jitted core of :func:`process` for ``m`` output samples, filtered on a grid of
    ``m * oversample`` points: compiled once per (point-list bucket, sample bucket), the
    smoothing wavelength [m] and the width correction (1 or 0) are traced. Compiled with
    :data:`diffveh.numerics.xla.BRIEF_PROGRAM_OPTIONS` (it runs once per track)."""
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
    shift = shift * correct_widths  # 0: the widths are a default, not measured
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
