"""Reference speed profile of a closed track (thesis sec. 4.2, eq. 4.1;
docs/physics.md sec. 7).

Three passes over the uniformly sampled track (spacing ds):

1. lateral limit: ``v_lat = sqrt(a_lat_max / |kappa|)``, capped at ``v_max``;
2. backward braking pass: ``v_i <= sqrt(v_{i+1}^2 + 2 ds a_brake(i+1))`` (eq. 4.1);
3. forward drive pass: ``v_{i+1} <= sqrt(v_i^2 + 2 ds a_drive(i))``.

Friction-ellipse sharing: the longitudinal acceleration available at a point is reduced by the
lateral acceleration already used there, ``a_x = a_x,max sqrt(1 - (v^2 |kappa| / a_lat_max)^2)``.
The passes run over two laps so that the closed profile is periodic (a braking zone before the
start line is honoured at the end of the lap).

Everything is smooth in the limits (``SpeedProfileParams``), so the profile and its lap time
can be differentiated: ``|kappa|``, the ``v_max`` cap and the pass minima use the hyperbolic
smooth versions of :mod:`diffveh.numerics.safe` (errors below ``EPS_V`` = 0.02 m/s), and the ellipse
keeps a floor of ``sqrt(ELLIPSE_FLOOR)`` = 3 % of the longitudinal limit at the lateral limit
so that its square root has a finite gradient.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from diffveh.driving.track import Track
from diffveh.model import envelope
from diffveh.numerics.fields import param, specs
from diffveh.numerics.safe import smooth_abs, smooth_max, smooth_min

#: [m/s] smoothing width of the speed minima (smooth min error <= EPS_V / 2).
EPS_V = 0.02
#: [1/m] smoothing width of |kappa| (a straight has a finite lateral-limit speed).
EPS_KAPPA = 1e-5
#: [-] floor of 1 - (a_y / a_lat_max)^2 in the friction ellipse.
ELLIPSE_FLOOR = 1e-3


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SpeedProfileParams:
    """Limits of the reference speed profile (differentiable).

    Attributes:
        a_lat_max: () [m/s^2] lateral acceleration limit.
        a_brake_max: () [m/s^2] braking deceleration limit (positive number).
        a_drive_max: () [m/s^2] drive acceleration limit.
        v_max: () [m/s] top speed.
    """

    # the search boxes are the optimiser's realistic parts of the ranges (docs/optimisation.md)
    a_lat_max: float = param(
        "m/s^2", 1.0, 30.0, "lateral acceleration limit", default=7.0, search=(4.0, 10.0)
    )
    a_brake_max: float = param(
        "m/s^2", 0.5, 30.0, "braking deceleration limit", default=7.0, search=(3.0, 10.0)
    )
    a_drive_max: float = param(
        "m/s^2", 0.2, 20.0, "drive acceleration limit", default=3.0, search=(1.0, 5.0)
    )
    v_max: float = param("m/s", 2.0, 120.0, "top speed", default=50.0)


#: Documented bounds of each limit, from the fields' specs (:mod:`diffveh.numerics.fields`).
BOUNDS = {name: (s.lo, s.hi) for name, s in specs(SpeedProfileParams).items()}


def validate(params: SpeedProfileParams, where: str = "speed profile") -> SpeedProfileParams:
    """Check concrete limits against :data:`BOUNDS`; raise ``ValueError`` naming the field."""
    for name, (lo, hi) in BOUNDS.items():
        val = float(getattr(params, name))
        if not (lo <= val <= hi):
            raise ValueError(f"{where}: {name} = {val} is outside its range [{lo}, {hi}]")
    return params


def _ellipse(v, kappa_abs, a_lat_max):
    """Fraction of the longitudinal limit left at speed v on curvature |kappa|."""
    usage = v * v * kappa_abs / a_lat_max
    return jnp.sqrt(smooth_max(1.0 - usage * usage, ELLIPSE_FLOOR, ELLIPSE_FLOOR))


def lateral_limit(track: Track, params: SpeedProfileParams):
    """(M,) [m/s] lateral-limit speed ``sqrt(a_lat_max / |kappa|)`` capped at ``v_max``."""
    kappa_abs = smooth_abs(track.curvature, EPS_KAPPA)
    return smooth_min(jnp.sqrt(params.a_lat_max / kappa_abs), params.v_max, EPS_V)


def speed_profile(track: Track, params: SpeedProfileParams = SpeedProfileParams()):
    """Reference speed at every track sample (periodic, differentiable in ``params``).

    Args:
        track: a processed :class:`diffveh.driving.track.Track`.
        params: the limits.

    Returns:
        (M,) [m/s] reference speed at ``track.s``.

    Example:
        >>> import numpy as np
        >>> from diffveh.driving import centreline
        >>> ring = centreline.process(centreline.circle_points(50.0, 200), np.full(200, 4.0),
        ...                           np.full(200, 4.0), correct_widths=False)
        >>> v = speed_profile(ring, SpeedProfileParams(a_lat_max=8.0))
        >>> round(float(v.mean()), 1)  # sqrt(8 m/s^2 * 50 m) all the way round
        20.0
        >>> round(float(profile_lap_time(ring, v)), 1)  # 2 pi 50 m / 20 m/s
        15.7
    """
    ds = track.ds
    kappa_abs = smooth_abs(track.curvature, EPS_KAPPA)
    v_cap = lateral_limit(track, params)
    m = v_cap.shape[0]
    cap2 = jnp.concatenate([v_cap, v_cap])
    kap2 = jnp.concatenate([kappa_abs, kappa_abs])

    def brake_step(v_next, xs):
        cap, kap_next = xs
        a = params.a_brake_max * _ellipse(v_next, kap_next, params.a_lat_max)
        v = smooth_min(cap, jnp.sqrt(v_next * v_next + 2.0 * ds * a), EPS_V)
        return v, v

    # xs[i] = (cap_i, |kappa|_{i+1}); scanned from the end of the second lap backwards
    kap_next = jnp.roll(kap2, -1)
    _, v_brake = jax.lax.scan(brake_step, cap2[-1], (cap2, kap_next), reverse=True)
    v_b = v_brake[:m]  # first lap: every braking zone has been seen from behind

    vb2 = jnp.concatenate([v_b, v_b])

    def drive_step(v_prev, xs):
        cap, kap_prev = xs
        a = params.a_drive_max * _ellipse(v_prev, kap_prev, params.a_lat_max)
        v = smooth_min(cap, jnp.sqrt(v_prev * v_prev + 2.0 * ds * a), EPS_V)
        return v, v

    kap_prev = jnp.roll(kap2, 1)
    _, v_drive = jax.lax.scan(drive_step, vb2[0], (vb2, kap_prev))
    return v_drive[m:]  # second lap: every acceleration zone has been seen from its start


#: Fixed-point passes of the envelope's lateral-limit speed ``v^2 |kappa| = A a_y,max(v)``.
LATERAL_PASSES = 6


def envelope_lateral_limit(track: Track, env, aggression=1.0):
    """(M,) [m/s] the speed at which each point's curvature takes ``aggression`` times the
    car's lateral limit, ``v^2 |kappa| = A a_y,max(v)`` (a few fixed-point passes: the limit
    falls slowly with speed, through drag and the drive force holding the speed)."""
    return _lateral_limit(smooth_abs(track.curvature, EPS_KAPPA), env, aggression)


def _lateral_limit(kappa_abs, env, aggression):
    v = jnp.sqrt(aggression * env.max_lateral[0] / kappa_abs)
    for _ in range(LATERAL_PASSES):
        v = jnp.sqrt(aggression * envelope.max_lateral_at(env, v) / kappa_abs)
    return v


def envelope_profile(track: Track, env, aggression=1.0):
    """Quasi-steady-state (QSS) speed profile of a car on a track, from its g-g-v envelope.

    The same three passes as :func:`speed_profile` with the car's own limits
    (:mod:`diffveh.model.envelope`): the lateral-limit speed at each point
    (:func:`envelope_lateral_limit`), a backward pass with the braking limit and a forward
    pass with the drive limit, both at the local speed and at the lateral acceleration
    ``v^2 |kappa|`` already used there (the combined boundary). Drive and braking are
    bounded by power, gearing, grip and drag, so the top speed is the car's (where drag
    takes all the drive force); there is no speed cap. ``aggression`` scales every limit
    (lateral, drive and braking): the fraction of the envelope the driver uses.

    Args:
        track: a processed :class:`diffveh.driving.track.Track`.
        env: the car's :class:`~diffveh.model.envelope.Envelope`.
        aggression: () or (M,) [-] fraction of the envelope used, in (0, 1.1]; an array
            gives one per track sample (an aggression that changes along the lap).

    Returns:
        (M,) [m/s] reference speed at ``track.s`` (periodic, differentiable in the envelope
        and the aggression).

    Example:
        >>> from diffveh.io.presets import default_car
        >>> from diffveh.io.track_io import load_track
        >>> track, _ = load_track("Monza")
        >>> # skipped: compiling the envelope takes ~16 s on a 2-core CPU
        >>> env = envelope.cached_envelope(default_car())  # doctest: +SKIP
        >>> v = envelope_profile(track, env, 0.9)  # doctest: +SKIP
    """
    return path_envelope_profile(track.curvature, track.ds, env, aggression)


def path_envelope_profile(curvature, ds, env, aggression=1.0):
    """:func:`envelope_profile` along any closed path given by its samples.

    Args:
        curvature: (M,) [1/m] signed curvature at the samples.
        ds: () or (M,) [m] the length of the path from each sample to the next (a scalar:
            uniform sampling, as on a :class:`Track`; an array: e.g. a racing line,
            :mod:`diffveh.driving.racing_line`).
        env: the car's :class:`~diffveh.model.envelope.Envelope`.
        aggression: () or (M,) [-] fraction of the envelope used.

    Returns:
        (M,) [m/s] the QSS speed at the samples (lap time: :func:`path_lap_time`).
    """
    kappa_abs = smooth_abs(curvature, EPS_KAPPA)
    agg = jnp.broadcast_to(jnp.asarray(aggression, dtype=kappa_abs.dtype), kappa_abs.shape)
    v_cap = _lateral_limit(kappa_abs, env, agg)
    m = v_cap.shape[0]
    cap2 = jnp.concatenate([v_cap, v_cap])
    kap2 = jnp.concatenate([kappa_abs, kappa_abs])
    agg2 = jnp.concatenate([agg, agg])
    floor = (0.5 * EPS_V) ** 2
    # per-segment lengths ride along the passes; a uniform spacing stays a constant
    per_segment = jnp.ndim(ds) > 0
    ds2 = jnp.concatenate([ds, ds]) if per_segment else None

    def reach(v, a, d):
        """Speed after d at acceleration a (never below a crawl, for the square root)."""
        return jnp.sqrt(smooth_max(v * v + 2.0 * d * a, floor, floor))

    def brake_step(v_next, xs):
        cap, kap_next, a_next, d = xs if per_segment else (*xs, ds)
        a = a_next * envelope.brake_at(env, v_next, v_next * v_next * kap_next / a_next)
        v = smooth_min(cap, reach(v_next, a, d), EPS_V)
        return v, v

    # xs[i] = (cap_i, |kappa|_{i+1}, A_{i+1}[, ds_i]): the step from i + 1 back to i
    xs = (cap2, jnp.roll(kap2, -1), jnp.roll(agg2, -1)) + ((ds2,) if per_segment else ())
    _, v_brake = jax.lax.scan(brake_step, cap2[-1], xs, reverse=True)
    vb2 = jnp.concatenate([v_brake[:m], v_brake[:m]])

    def drive_step(v_prev, xs):
        cap, kap_prev, a_prev, d = xs if per_segment else (*xs, ds)
        a = a_prev * envelope.drive_at(env, v_prev, v_prev * v_prev * kap_prev / a_prev)
        v = smooth_min(cap, reach(v_prev, a, d), EPS_V)
        return v, v

    # xs[i] = (v_i, |kappa|_{i-1}, A_{i-1}[, ds_{i-1}]): the step from i - 1 to i
    xs = (vb2, jnp.roll(kap2, 1), jnp.roll(agg2, 1)) + ((jnp.roll(ds2, 1),) if per_segment else ())
    _, v_drive = jax.lax.scan(drive_step, vb2[0], xs)
    return v_drive[m:]


def profile_lap_time(track: Track, v):
    """() [s] lap time of a speed profile, ``sum(ds / v)`` over the closed lap."""
    return path_lap_time(track.ds, v)


def path_lap_time(ds, v):
    """() [s] lap time of a speed profile along a path, ``sum(ds / v)``; ``ds``: () or (M,)
    [m] the length from each sample to the next (:func:`path_envelope_profile`)."""
    return jnp.sum(ds / v)
