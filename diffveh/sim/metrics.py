"""Lap metrics accumulated in the time loop: an init / update / finalise trio.

:class:`LapMetrics` is the running part of the lap's carry (first events, sums, peaks, the
smooth cost accumulators of :mod:`diffveh.sim.costs`); :func:`finalise` turns it into the lap's
:class:`Summary`. Offset statistics are weighted by the time each step spends before the
finish line: the crossing step counts with its fraction, so the RMS and the smooth peak are
continuous in the finish time (an integer step count jumps when the crossing moves a step).

A finite run whose state leaves the physical bounds of :func:`bound_checks` (a speed, an
acceleration, a yaw rate, a body angle or a step length that no road car reaches) has
*diverged*: the model's numbers no longer describe a car, and the lap is frozen there, not
completed and not valid (docs/physics.md section 9).

Why this module is longer than 400 lines: the flags, the bounds that set them and the verdict
that names them are one definition (the summary stores which bound was left by its index into
:data:`DIVERGED_BOUNDS`, and the verdict reads it back); split, the order would have to be kept
in step across modules.

Example:
    >>> import jax.numpy as jnp
    >>> m = init(jnp.asarray(100.0))
    >>> m = update(m, t=0.0, dt=0.1, s=0.0, n=0.5, dpsi=0.0, excess=-1.0, ay=1.0,
    ...            utilisation=jnp.zeros(4), crossed=False, frac=1.0, finite=True)
    >>> round(float(finalise(m, jnp.asarray(1.0), jnp.asarray(100.0)).rms_offset), 6)
    0.5
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from diffveh.sim import costs

__all__ = [
    "DIVERGED_ACCELERATION_MPS2",
    "DIVERGED_BODY_ANGLE_RAD",
    "DIVERGED_BOUNDS",
    "DIVERGED_SPEED_MPS",
    "DIVERGED_YAW_RATE_RADPS",
    "FRENET_SCALE_MIN",
    "RETIRE_EXCESS_M",
    "SPIN_BACKWARD_MPS",
    "SPIN_HEADING_RAD",
    "LapMetrics",
    "Summary",
    "bound_checks",
    "finalise",
    "finite_or_none",
    "init",
    "lap_summary",
    "update",
    "verdict",
    "within_bounds",
]

#: Heading error beyond which the car counts as spun [rad].
SPIN_HEADING_RAD = 0.5 * math.pi

#: [m/s] Backward speed along the car's own axis beyond which the car counts as spun.
SPIN_BACKWARD_MPS = 1.0

#: [m] A lap this far beyond a track edge is over (retired: frozen there, not completed):
#: the car is in the run-off or the wall, and a model that drives on (a spinning or rolling
#: car) diverges to states that mean nothing (docs/physics.md section 9).
RETIRE_EXCESS_M = 50.0

# Physical bounds of a lap's state (:func:`bound_checks`). A finite step whose result leaves
# any of them has diverged: the lap is frozen at that step's start (as for a non-finite
# state), not completed, not valid. Each bound is several times what any road car can do, so
# that no lap a car could drive comes near it (the shipped laps peak at a third of the speed
# bound, a fifth of the yaw-rate bound and a tenth of the others: docs/physics.md section 9),
# while the blow-ups of a model pushed outside its domain (a mass centre far too high for its
# track, dampers so stiff that the integrator step is unstable) pass one within a second.

#: [m/s] Speed of the body, |(u, v)|, and of each wheel's rolling surface, |omega| R (540
#: km/h): the fastest production cars reach about 135 m/s, the presets' top gear 70 m/s at
#: 6500 rpm, and the model has no downhill or tailwind to go faster than the engine can push.
DIVERGED_SPEED_MPS = 150.0

#: [m/s^2] |longitudinal| and |lateral| acceleration of the mass centre (about 10 g): road
#: tyres give 1-1.5 g, a racing car with downforce 5-6 g, and the model has no downforce and
#: no impacts.
DIVERGED_ACCELERATION_MPS2 = 100.0

#: [rad/s] |yaw rate| (1.6 turns a second): a car spinning on a dry road turns at 1-5 rad/s
#: (and a spin is flagged already, :data:`SPIN_HEADING_RAD`).
DIVERGED_YAW_RATE_RADPS = 10.0

#: [rad] |roll| and |pitch| angle of the body (57 deg): a road car rolls and pitches 2-8 deg
#: on its suspension at the limit; a rigid car whose static stability factor t / (2 h_cg) is
#: below 1.5 has tipped past its balance point (atan(t / (2 h_cg)) < 57 deg) and is rolling
#: over, which the model (tyres on the road, linear suspension) does not describe.
DIVERGED_BODY_ANGLE_RAD = 1.0

#: [-] The smallest ``1 - n kappa`` of the pose equations (:mod:`diffveh.sim.frenet`): the
#: distance along the track moves at most 1 / FRENET_SCALE_MIN times the car's speed.
FRENET_SCALE_MIN = 0.1


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class LapMetrics:
    """Running statistics of a lap (all () arrays).

    Attributes:
        lap_time: [s] the interpolated finish crossing once crossed, else the time budget.
        off_s: [m] distance where the car first left the track (nan until then).
        spin_s: [m] distance where it first spun (nan until then).
        non_finite: [bool] whether a step gave a non-finite state.
        diverged: [bool] whether a finite step left the physical bounds (:func:`bound_checks`).
        diverged_s: [m] distance where it did (the start of that step; nan if never).
        diverged_t: [s] time where it did (nan if never).
        diverged_bound: [-] int32 index in :data:`DIVERGED_BOUNDS` of the first bound it left
            (-1 if never).
        sum_n2: [m^2] time-weighted sum of the squared offset (weights in steps).
        count: [-] sum of the weights.
        max_n: [m] peak |offset|.
        max_ay: [m/s^2] peak |lateral acceleration|.
        max_util: [-] peak tyre utilisation.
        max_excess: [m] largest distance beyond a track edge (0 if never).
        lse_n: [-] running log-sum-exp of |offset| / tau
        (:func:`diffveh.sim.costs.peak_offset_term`).
        penalty: [m^2 s] the track-limit penalty so far
        (:func:`diffveh.sim.costs.track_limit_rate`).
    """

    lap_time: jax.Array
    off_s: jax.Array
    spin_s: jax.Array
    non_finite: jax.Array
    diverged: jax.Array
    diverged_s: jax.Array
    diverged_t: jax.Array
    diverged_bound: jax.Array
    sum_n2: jax.Array
    count: jax.Array
    max_n: jax.Array
    max_ay: jax.Array
    max_util: jax.Array
    max_excess: jax.Array
    lse_n: jax.Array
    penalty: jax.Array


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class Summary:
    """A lap's summary (each () under one lap; (B,) in a batch).

    Attributes:
        lap_time: [s] interpolated finish-line crossing; the time budget if not finished.
        completed: [bool] crossed the finish line with a finite state that never diverged.
        valid: [bool] completed, never off track, never spun, finite and within the physical
            bounds throughout: a lap whose time counts (docs/physics.md section 9).
        off_track: [bool] the mass centre left the track at some point.
        off_track_s: [m] first distance off track (nan if never).
        spun: [bool] the heading error exceeded :data:`SPIN_HEADING_RAD`, or the car moved
            backwards faster than :data:`SPIN_BACKWARD_MPS`, at some point.
        spin_s: [m] first distance spun (nan if never).
        non_finite: [bool] a step gave a non-finite state (the run froze at the last finite
            one).
        diverged: [bool] a finite step left the physical bounds of :func:`bound_checks`
            (the run froze at its start, the last state within them).
        diverged_s: [m] distance where it diverged (nan if never).
        diverged_t: [s] time where it diverged (nan if never).
        diverged_bound: [-] int32 index in :data:`DIVERGED_BOUNDS` of the bound it left first
            (-1 if never).
        rms_offset: [m] time-weighted RMS lateral offset before the finish.
        max_abs_offset: [m] peak |offset|.
        max_lateral_acceleration: [m/s^2] peak |lateral acceleration|.
        max_utilisation: [-] peak tyre utilisation.
        max_excess_offset: [m] largest distance beyond a track edge (0 if never).
        smooth_max_offset: [m] smooth peak offset, tau log(mean(exp(|n| / tau))) with tau =
            :data:`diffveh.sim.costs.PEAK_TAU_M` (between the mean and the peak of |n|, within
            tau log(N) of the peak).
        track_limit_penalty: [m^2 s] integral over the lap of (tau_p softplus(excess /
            tau_p))^2 with tau_p = :data:`diffveh.sim.costs.PENALTY_TAU_M`.
        distance: [m] distance travelled (s at the end).
    """

    lap_time: jax.Array
    completed: jax.Array
    valid: jax.Array
    off_track: jax.Array
    off_track_s: jax.Array
    spun: jax.Array
    spin_s: jax.Array
    non_finite: jax.Array
    diverged: jax.Array
    diverged_s: jax.Array
    diverged_t: jax.Array
    diverged_bound: jax.Array
    rms_offset: jax.Array
    max_abs_offset: jax.Array
    max_lateral_acceleration: jax.Array
    max_utilisation: jax.Array
    max_excess_offset: jax.Array
    smooth_max_offset: jax.Array
    track_limit_penalty: jax.Array
    distance: jax.Array


def init(t_budget) -> LapMetrics:
    """Metrics before the first step; ``t_budget`` [s] is the lap time of an unfinished lap."""
    t_budget = jnp.asarray(t_budget)
    zero = jnp.zeros_like(t_budget)
    nan = jnp.full_like(t_budget, jnp.nan)
    return LapMetrics(
        lap_time=t_budget,
        off_s=nan,
        spin_s=nan,
        non_finite=jnp.zeros((), bool),
        diverged=jnp.zeros((), bool),
        diverged_s=nan,
        diverged_t=nan,
        diverged_bound=jnp.full((), -1, jnp.int32),
        sum_n2=zero,
        count=zero,
        max_n=zero,
        max_ay=zero,
        max_util=zero,
        max_excess=zero,
        lse_n=jnp.full_like(t_budget, -jnp.inf),
        penalty=zero,
    )


#: The bounds :func:`bound_checks` tests, in its order: what the verdict names when a run
#: diverged (``Summary.diverged_bound`` indexes it).
DIVERGED_BOUNDS = (
    f"speed beyond {DIVERGED_SPEED_MPS:g} m/s",
    f"wheel speed beyond {DIVERGED_SPEED_MPS:g} m/s",
    f"yaw rate beyond {DIVERGED_YAW_RATE_RADPS:g} rad/s",
    f"roll beyond {DIVERGED_BODY_ANGLE_RAD:g} rad",
    f"pitch beyond {DIVERGED_BODY_ANGLE_RAD:g} rad",
    f"longitudinal acceleration beyond {DIVERGED_ACCELERATION_MPS2:g} m/s^2",
    f"lateral acceleration beyond {DIVERGED_ACCELERATION_MPS2:g} m/s^2",
    f"a step longer than {DIVERGED_SPEED_MPS:g} m/s x dt",
    f"a step along the track longer than {DIVERGED_SPEED_MPS / FRENET_SCALE_MIN:g} m/s x dt",
    f"a step across the track longer than {DIVERGED_SPEED_MPS:g} m/s x dt",
)


def bound_checks(start, end, ax, ay, wheel_radius, dt):
    """Which physical bounds of a lap one step stays within: (len(DIVERGED_BOUNDS),) bool,
    True where it does (a flag: no gradient flows through it).

    Args:
        start, end: the :class:`~diffveh.sim.frenet.LapState` at the step's start and end.
        ax, ay: () [m/s^2] accelerations of the mass centre at the start.
        wheel_radius: () [m] the tyres' rolling radius.
        dt: [s] the step.

    The end state's speed (body and wheels, :data:`DIVERGED_SPEED_MPS`), yaw rate
    (:data:`DIVERGED_YAW_RATE_RADPS`) and roll and pitch (:data:`DIVERGED_BODY_ANGLE_RAD`),
    the start's accelerations (:data:`DIVERGED_ACCELERATION_MPS2`), and the step's length:
    no more than :data:`DIVERGED_SPEED_MPS` ``dt`` in the world or across the track, nor 1 /
    :data:`FRENET_SCALE_MIN` times that along it (a blow-up can throw the distance along the
    track 1e13 m in one step). A non-finite value is within none (the caller tells it apart:
    a non-finite step is not a diverged one). Squares, not square roots, so that a value
    that overflows reads as out of bounds.

    Example:
        >>> import jax.numpy as jnp
        >>> from diffveh.io.presets import default_car
        >>> from diffveh.sim.frenet import initial_state
        >>> from diffveh.driving import centreline
        >>> ring = centreline.process(centreline.circle_points(50.0, 100), jnp.full(100, 4.0),
        ...                           jnp.full(100, 4.0), correct_widths=False)
        >>> st = initial_state(default_car(), ring, 15.0)
        >>> bool(within_bounds(st, st, 0.0, 4.5, 0.3, 2e-3))
        True
        >>> fast = dataclasses.replace(st, car=dataclasses.replace(st.car, u=400.0))
        >>> ok = bound_checks(st, fast, 0.0, 4.5, 0.3, 2e-3)  # 400 m/s
        >>> [DIVERGED_BOUNDS[i] for i in np.flatnonzero(~np.asarray(ok))]
        ['speed beyond 150 m/s']
    """
    c0, c1 = start.car, end.car
    v_max = DIVERGED_SPEED_MPS
    step = v_max * dt
    ok = [
        c1.u * c1.u + c1.v * c1.v <= v_max * v_max,
        jnp.all(jnp.abs(c1.omega * wheel_radius) <= v_max),
        jnp.abs(c1.r) <= DIVERGED_YAW_RATE_RADPS,
        jnp.abs(c1.phi) <= DIVERGED_BODY_ANGLE_RAD,
        jnp.abs(c1.theta) <= DIVERGED_BODY_ANGLE_RAD,
        jnp.abs(ax) <= DIVERGED_ACCELERATION_MPS2,
        jnp.abs(ay) <= DIVERGED_ACCELERATION_MPS2,
        (c1.x - c0.x) ** 2 + (c1.y - c0.y) ** 2 <= step * step,
        jnp.abs(end.s - start.s) <= step / FRENET_SCALE_MIN,
        jnp.abs(end.n - start.n) <= step,
    ]
    return jnp.stack([jnp.asarray(x) for x in ok])


def within_bounds(start, end, ax, ay, wheel_radius, dt):
    """Whether one step stays within every bound of :func:`bound_checks` (() bool)."""
    return jnp.all(bound_checks(start, end, ax, ay, wheel_radius, dt))


def update(
    m: LapMetrics,
    *,
    t,
    dt,
    s,
    n,
    dpsi,
    excess,
    ay,
    utilisation,
    crossed,
    frac,
    finite,
    u=1.0,
    diverged=False,
    bound=-1,
) -> LapMetrics:
    """The metrics after one step taken from the state at (``t``, ``s``, ``n``, ``dpsi``).

    Args:
        m: the metrics before the step.
        t: () [s] time at the start of the step; dt: [s] its length.
        s, n, dpsi: () [m], [m], [rad] distance, offset and heading error at its start.
        excess: () [m] distance beyond the nearer track edge (negative on track).
        ay: () [m/s^2] lateral acceleration; utilisation: (4,) [-] tyre utilisation.
        crossed: () [bool] the step crossed the finish line; frac: () [-] the fraction of
            the step before the line (1 if not crossed).
        finite: () [bool] the step's result is finite.
        u: () [m/s] forward speed along the car's own axis (a car moving backwards has
            turned round: spun).
        diverged: () [bool] the step's result is finite but beyond the physical bounds
            (:func:`bound_checks`); bound: () [-] the index of the first it left.
    """
    finite, diverged = jnp.asarray(finite, bool), jnp.asarray(diverged, bool)
    off_now = excess > 0
    # spun: the heading is more than 90 deg off the track's, or the car moves backwards
    # (sideslip beyond 90 deg), which a car that turns round while sliding along the track
    # can do with a small heading error
    spin_now = (jnp.abs(dpsi) > SPIN_HEADING_RAD) | (u < -SPIN_BACKWARD_MPS)
    weight = jnp.where(crossed, frac, 1.0)
    return LapMetrics(
        lap_time=jnp.where(crossed, t + frac * dt, m.lap_time),
        off_s=jnp.where(off_now & jnp.isnan(m.off_s), s, m.off_s),
        spin_s=jnp.where(spin_now & jnp.isnan(m.spin_s), s, m.spin_s),
        non_finite=m.non_finite | ~finite,
        diverged=m.diverged | diverged,
        diverged_s=jnp.where(diverged & jnp.isnan(m.diverged_s), s, m.diverged_s),
        diverged_t=jnp.where(diverged & jnp.isnan(m.diverged_t), t, m.diverged_t),
        diverged_bound=jnp.where(
            diverged & (m.diverged_bound < 0), jnp.asarray(bound, jnp.int32), m.diverged_bound
        ),
        sum_n2=m.sum_n2 + weight * n * n,
        count=m.count + weight,
        max_n=jnp.maximum(m.max_n, jnp.abs(n)),
        max_ay=jnp.maximum(m.max_ay, jnp.abs(ay)),
        max_util=jnp.maximum(m.max_util, jnp.max(utilisation)),
        max_excess=jnp.maximum(m.max_excess, excess),
        lse_n=jnp.logaddexp(m.lse_n, costs.peak_offset_term(n) + jnp.log(weight + 1e-30)),
        penalty=m.penalty + costs.track_limit_rate(excess) * dt,
    )


def finalise(m: LapMetrics, distance, t_budget) -> Summary:
    """The lap's :class:`Summary` from the final metrics and distance [m]."""
    count = jnp.maximum(m.count, 1.0)
    completed = (m.lap_time < t_budget) & ~m.non_finite & ~m.diverged
    off_track, spun = ~jnp.isnan(m.off_s), ~jnp.isnan(m.spin_s)
    return Summary(
        lap_time=m.lap_time,
        completed=completed,
        valid=completed & ~off_track & ~spun & ~m.non_finite & ~m.diverged,
        off_track=off_track,
        off_track_s=m.off_s,
        spun=spun,
        spin_s=m.spin_s,
        non_finite=m.non_finite,
        diverged=m.diverged,
        diverged_s=m.diverged_s,
        diverged_t=m.diverged_t,
        diverged_bound=m.diverged_bound,
        rms_offset=jnp.sqrt(m.sum_n2 / count),
        max_abs_offset=m.max_n,
        max_lateral_acceleration=m.max_ay,
        max_utilisation=m.max_util,
        max_excess_offset=m.max_excess,
        smooth_max_offset=costs.smooth_peak(m.lse_n, count),
        track_limit_penalty=m.penalty,
        distance=distance,
    )


def finite_or_none(x, digits: int | None = 6):
    """``float(x)`` rounded to ``digits`` (None: not rounded), or None if it is not finite
    (strict JSON has no NaN or infinity).

    Example:
        >>> finite_or_none(1.23456789, 3), finite_or_none(float("nan")), finite_or_none(2.5, None)
        (1.235, None, 2.5)
    """
    v = float(x)
    if not math.isfinite(v):
        return None
    return v if digits is None else round(v, digits)


def lap_summary(res, index=None) -> dict:
    """The lap's summary as JSON-ready values (``index`` picks one lap of a batch)."""

    def get(name):
        v = np.asarray(getattr(res.summary, name))
        return v if index is None else v[index]

    completed = bool(get("completed"))
    d = {
        # an unfinished lap has no lap time (the time budget is not one)
        "lap_time_s": finite_or_none(get("lap_time"), 4) if completed else None,
        "completed": completed,
        "valid": bool(get("valid")),
        "off_track": bool(get("off_track")),
        "off_track_at_m": finite_or_none(get("off_track_s"), 2),
        "spun": bool(get("spun")),
        "spun_at_m": finite_or_none(get("spin_s"), 2),
        "non_finite": bool(get("non_finite")),
        "diverged": bool(get("diverged")),
        "diverged_at_m": finite_or_none(get("diverged_s"), 2),
        "diverged_at_time_s": finite_or_none(get("diverged_t"), 3),
        "diverged_bound": _bound_name(get("diverged_bound")),
        "rms_offset_m": finite_or_none(get("rms_offset"), 5),
        "max_abs_offset_m": finite_or_none(get("max_abs_offset"), 5),
        "max_lateral_acceleration_mps2": finite_or_none(get("max_lateral_acceleration"), 4),
        "max_tyre_utilisation": finite_or_none(get("max_utilisation"), 5),
        "max_excess_offset_m": finite_or_none(get("max_excess_offset"), 4),
        "distance_m": finite_or_none(get("distance"), 2),
    }
    d["verdict"] = verdict(d)
    return d


def _bound_name(index) -> str | None:
    i = int(index)
    return DIVERGED_BOUNDS[i] if 0 <= i < len(DIVERGED_BOUNDS) else None


def verdict(d: dict) -> str:
    """One line on a lap's flags (a :func:`lap_summary` dict, with ``"status":
    "interrupted"`` for a lap that Ctrl-C stopped): ``"valid"`` or why not.

    Example:
        >>> verdict({"valid": False, "completed": True, "off_track": True,
        ...          "off_track_at_m": 812.5, "spun": False, "non_finite": False})
        'invalid: off track at s = 812.5 m'
        >>> verdict({"valid": False, "completed": False, "off_track": False, "spun": True,
        ...          "spun_at_m": 90.0, "non_finite": True, "distance_m": 95.0})
        'invalid: not finished (spun at s = 90.0 m; non-finite state after s = 95.0 m)'
        >>> verdict({"valid": False, "completed": False, "diverged": True,
        ...          "diverged_at_m": 131.1, "diverged_at_time_s": 9.876,
        ...          "diverged_bound": "roll beyond 1 rad"})
        'invalid: not finished (diverged at s = 131.1 m, t = 9.876 s: roll beyond 1 rad)'
    """
    if d.get("status") == "interrupted" and not d.get("completed"):
        return f"invalid: interrupted at s = {d.get('distance_m')} m"
    if d.get("valid"):
        return "valid"
    why = []
    if d.get("off_track"):
        why.append(f"off track at s = {d.get('off_track_at_m')} m")
        excess = d.get("max_excess_offset_m")
        if excess is not None and excess >= RETIRE_EXCESS_M:
            why.append(f"retired {RETIRE_EXCESS_M:g} m beyond the track edge")
    if d.get("spun"):
        why.append(f"spun at s = {d.get('spun_at_m')} m")
    if d.get("diverged"):
        bound = d.get("diverged_bound") or "state beyond physical bounds"
        why.append(
            f"diverged at s = {d.get('diverged_at_m')} m, t = {d.get('diverged_at_time_s')} s: "
            f"{bound}"
        )
    if d.get("non_finite"):
        why.append(f"non-finite state after s = {d.get('distance_m')} m")
    if not d.get("completed"):
        return "invalid: not finished" + (f" ({'; '.join(why)})" if why else " (time budget)")
    return "invalid: " + "; ".join(why)
