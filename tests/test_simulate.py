"""Lap simulation: tracking, failure flags, lap time, the no-recompile guarantee."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffveh
from diffveh.driving import centreline
from diffveh.driving import speed_profile as sp
from diffveh.io import track_io
from diffveh.sim import engine, simulate

FAST = diffveh.SimConfig(dt=2e-3, method="euler", record_every=10)


@pytest.fixture(scope="module")
def car():
    return diffveh.get_preset("understeer")


#: [m] radius of the test rings (narrow and constant-radius): 974 m round, the size bucket of
#: the 977 m stadium below (1024 samples), so that their laps and the stadium's are one
#: compiled program
RING_RADIUS_M = 155.0


def _ring(radius, width=4.0, n=None):
    n = n or int(2 * math.pi * radius / 2.0)
    xy = centreline.circle_points(radius, n)
    return centreline.process(xy, np.full(n, width), np.full(n, width), correct_widths=False)


def _stadium(straight=300.0, radius=60.0, width=4.0):
    """Two straights joined by half circles, ~1 m spacing, counter-clockwise."""
    xy = centreline.stadium_points(straight, radius)
    n = len(xy)
    return centreline.process(xy, np.full(n, width), np.full(n, width), correct_widths=False)


@pytest.fixture(scope="module")
def stadium():
    return _stadium()


@pytest.fixture(scope="module")
def stadium_lap(car, stadium):
    limits = sp.SpeedProfileParams(a_lat_max=6.0, v_max=30.0)
    return diffveh.simulate_lap(car, diffveh.make_driver(car), stadium, limits, FAST), limits


def test_lap_on_stadium_completes_with_small_offsets(stadium_lap, stadium):
    res, _ = stadium_lap
    assert (
        bool(res.summary.completed)
        and not bool(res.summary.off_track)
        and not bool(res.summary.spun)
    )
    assert not bool(res.summary.non_finite)
    assert float(res.summary.max_abs_offset) < 0.5
    active = np.asarray(res.history.active)
    s = np.asarray(res.history.s)[active] % float(stadium.length)
    n = np.asarray(res.history.offset)[active]
    # on the straights (well after the corner exits) the car holds the line closely
    on_straight = (s > 150) & (s < 280)
    assert np.max(np.abs(n[on_straight])) < 0.1
    # in the 60 m arcs, steady cornering offset is small too
    arc = (s > 330) & (s < 460)
    assert np.max(np.abs(n[arc])) < 0.3


def test_lap_time_not_below_reference_profile(stadium_lap, stadium):
    res, limits = stadium_lap
    t_profile = float(sp.profile_lap_time(stadium, sp.speed_profile(stadium, limits)))
    assert float(res.summary.lap_time) >= t_profile
    assert float(res.summary.lap_time) < 1.2 * t_profile


def test_lap_time_is_the_interpolated_finish_crossing(stadium_lap, stadium):
    res, _ = stadium_lap
    act = np.asarray(res.history.active)
    t_last = float(np.asarray(res.history.t)[act][-1])
    s_last = float(np.asarray(res.history.s)[act][-1])
    u_last = float(np.asarray(res.history.speed)[act][-1])
    length = float(stadium.length)
    assert s_last < length <= float(res.summary.distance)
    # the crossing lies within the last recorded chunk, where the car covers L - s at ~u
    assert t_last < float(res.summary.lap_time) <= t_last + FAST.record_every * FAST.dt + 1e-12
    assert float(res.summary.lap_time) == pytest.approx(
        t_last + (length - s_last) / u_last, abs=1e-3
    )


def test_constant_radius_arc_tracked(car):
    """Steady cornering on the 155 m ring (the stadium's lap program) at 4 m/s^2, 24 m/s."""
    ring = _ring(RING_RADIUS_M)
    limits = sp.SpeedProfileParams(a_lat_max=4.0)
    res = diffveh.simulate_lap(car, diffveh.make_driver(car), ring, limits, FAST)
    assert bool(res.summary.completed)
    act = np.asarray(res.history.active)
    t = np.asarray(res.history.t)[act]
    n = np.asarray(res.history.offset)[act]
    settled = t > 5.0
    assert np.max(np.abs(n[settled])) < 0.15
    ay = np.asarray(res.history.lateral_acceleration)[act][settled]
    u = np.asarray(res.history.speed)[act][settled]
    # steady cornering: a_y = u^2 / R (R = 155 m plus the small offset)
    np.testing.assert_allclose(ay, u**2 / (RING_RADIUS_M + n[settled]), rtol=0.01)
    assert 3.5 < float(np.mean(ay)) < 4.5  # at the asked lateral acceleration
    # the tanh speed law holds the target to within ~1 m/s (its steady-state error)
    v_t = np.asarray(res.history.v_target)[act][settled]
    assert np.all(np.abs(u - v_t) < 1.0)


def test_car_forced_off_track_is_flagged_and_finite(car):
    narrow = _ring(RING_RADIUS_M, width=0.3)
    blind = diffveh.make_driver(car, kp=0.0, omega=0.1, xi=0.2, skill=3.0)
    res = diffveh.simulate_lap(car, blind, narrow, sp.SpeedProfileParams(a_lat_max=6.0), FAST)
    assert bool(res.summary.off_track)
    assert 0.0 <= float(res.summary.off_track_s) < float(narrow.length)
    assert float(res.summary.max_excess_offset) > 0
    assert np.all(np.isfinite(np.asarray(res.history.offset)))


def test_car_driven_into_a_spin_is_flagged_and_finite(car):
    """All the brake torque on the rear axle (brake bias 0) saturates the rear tyres in the
    hard braking into the first corner: the car turns round (body sideslip beyond 90 deg,
    moving backwards) while still on the track, which the spin test flags. The same
    car and lap with its own bias (0.77) brakes straight and does not spin."""
    from diffveh.model.vehicle import replace_fields
    from diffveh.sim import metrics

    wide = _stadium(width=10.0)  # wide enough that the car turns round before it leaves
    limits = sp.SpeedProfileParams(a_lat_max=6.0, v_max=30.0, a_brake_max=9.0)
    corner = (300.0, 300.0 + math.pi * 60.0)  # the first half circle, s [m]
    own = float(car.brakes.brake_bias_front)
    laps = {}
    for bias in (0.0, own):
        c = replace_fields(car, brake_bias_front=jnp.asarray(bias, dtype=float))
        laps[bias] = diffveh.simulate_lap(c, diffveh.make_driver(c), wide, limits, FAST)
    res = laps[0.0]
    assert bool(res.summary.spun) and not bool(res.summary.non_finite)
    spin_s = float(res.summary.spin_s)
    # in the braking zone before the corner or the corner itself, within the lap
    assert corner[0] - 100.0 < spin_s < corner[1] < float(wide.length)
    act = np.asarray(res.history.active)
    he = np.asarray(res.history.heading_error)[act]
    u = np.asarray(res.history.speed)[act]
    over = (np.abs(he) > metrics.SPIN_HEADING_RAD) | (u < -metrics.SPIN_BACKWARD_MPS)
    assert over.any()
    first = int(np.argmax(over))
    # the flag's distance is where the recorded heading error first passes the threshold or
    # the car first moves backwards (records are 10 steps apart: < 0.6 m at 30 m/s)
    assert float(np.asarray(res.history.s)[act][first]) == pytest.approx(spin_s, abs=1.0)
    assert (np.abs(he) > metrics.SPIN_HEADING_RAD).any()  # it turns right round too
    # a genuine spin, not a drift far off the line: on track when it happens ...
    assert not bool(np.asarray(res.history.off_track)[act][first])
    # ... and the car turned round: sideslip beyond 90 deg, the body moving backwards
    beta = np.arctan2(np.asarray(res.history.lateral_velocity)[act], u)
    assert np.max(np.abs(beta)) > 0.5 * math.pi and np.min(u) < 0.0
    for name in ("offset", "speed", "yaw_rate", "lateral_acceleration", "heading_error"):
        assert np.all(np.isfinite(np.asarray(getattr(res.history, name))))
    # the control: the car's own brake bias brakes straight, no spin and no flag
    ok = laps[own]
    assert (
        bool(ok.summary.completed)
        and not bool(ok.summary.spun)
        and np.isnan(float(ok.summary.spin_s))
    )
    assert np.max(np.abs(np.asarray(ok.history.heading_error)[np.asarray(ok.history.active)])) < 0.2


def test_second_call_with_other_parameters_does_not_recompile(car, stadium):
    limits = sp.SpeedProfileParams(a_lat_max=6.0, v_max=30.0)
    before = engine.compilation_count()
    diffveh.simulate_lap(car, diffveh.make_driver(car, kp=2.5), stadium, limits, FAST)
    mid = engine.compilation_count()
    other_car = diffveh.get_preset("oversteer")
    diffveh.simulate_lap(
        other_car,
        diffveh.make_driver(other_car, skill=1.5),
        stadium,
        sp.SpeedProfileParams(a_lat_max=7.0, v_max=28.0),
        FAST,
    )
    assert engine.compilation_count() == mid
    assert mid <= before + 3  # at most the first compilation of the three lap pieces


def test_n_steps_is_static_and_rounded(stadium):
    n = diffveh.n_steps_for(stadium.length, FAST)
    assert n % FAST.record_every == 0
    assert n == diffveh.n_steps_for(float(stadium.length) + 1.0, FAST)
    lim = sp.SpeedProfileParams(a_lat_max=6.0, v_max=30.0)
    n1 = diffveh.n_steps_for(stadium, FAST, lim)
    t_ref = float(sp.profile_lap_time(stadium, sp.speed_profile(stadium, lim)))
    assert n1 * FAST.dt >= 1.3 * t_ref + 20.0
    assert n1 == diffveh.n_steps_for(
        stadium, FAST, sp.SpeedProfileParams(a_lat_max=6.05, v_max=30.0)
    )


def test_bad_config_rejected():
    with pytest.raises(ValueError, match="dt"):
        diffveh.SimConfig(dt=-1.0)
    with pytest.raises(ValueError, match="integrator"):
        diffveh.SimConfig(method="leapfrog")


@pytest.mark.slow
def test_thesis_course_completed_and_dt_converged(car):
    trk, _ = diffveh.load_track("windsor_f463")
    d = diffveh.make_driver(car)
    r2 = diffveh.simulate_lap(car, d, trk, config=FAST)
    r1 = diffveh.simulate_lap(
        car, d, trk, config=diffveh.SimConfig(dt=1e-3, method="euler", record_every=20)
    )
    assert bool(r2.summary.completed) and not bool(r2.summary.off_track)
    assert abs(float(r2.summary.lap_time) / float(r1.summary.lap_time) - 1) < 1e-3
    assert abs(float(r2.summary.max_abs_offset) / float(r1.summary.max_abs_offset) - 1) < 0.05
    t_profile = float(sp.profile_lap_time(trk, sp.speed_profile(trk, sp.SpeedProfileParams())))
    assert float(r2.summary.lap_time) >= t_profile


@pytest.mark.slow
def test_vmap_over_driver_skill(car, stadium):
    limits = sp.SpeedProfileParams(a_lat_max=6.0, v_max=30.0)
    skills = jnp.array([1.0, 1.5])
    drivers = jax.vmap(lambda s: diffveh.make_driver(car, skill=s))(skills)
    n = diffveh.n_steps_for(stadium, FAST, limits)
    lap = diffveh.lap_function(stadium, FAST, n)
    batch = jax.jit(jax.vmap(lambda d: lap(car, d, limits).summary.lap_time))(drivers)
    one = diffveh.simulate_lap(car, diffveh.make_driver(car, skill=1.5), stadium, limits, FAST)
    assert float(batch[1]) == pytest.approx(float(one.summary.lap_time), rel=1e-9)


@pytest.mark.parametrize("passes, cold", [(2, False)], ids=["2 warm passes (default)"])
@pytest.mark.slow
def test_fewer_jacking_passes_give_the_same_lap(car, stadium, passes, cold):
    """The normal-load fixed point with the default 2 passes warm-started from the previous
    step against the thesis's 10 cold passes (docs/physics.md sec. 4): the same lap within 1 ms,
    the same normal loads within 1 N at every record. (``cold=True`` runs ``passes`` cold
    passes instead; 4 cold passes also pass, not run in CI for its time.)"""
    from diffveh.model import vehicle

    limits = sp.SpeedProfileParams(a_lat_max=6.0, v_max=30.0)
    d = diffveh.make_driver(car)
    ref = dataclasses.replace(FAST, jacking_passes=None)  # 10 cold passes
    r10 = diffveh.simulate_lap(car, d, stadium, limits, ref)
    if cold:
        cfg = dataclasses.replace(
            ref, vehicle=vehicle.VehicleConfig(n_jacking_iter=passes), jacking_passes=None
        )
    else:
        cfg = dataclasses.replace(FAST, jacking_passes=passes)
    r = diffveh.simulate_lap(car, d, stadium, limits, cfg)
    assert float(r.summary.lap_time) == pytest.approx(float(r10.summary.lap_time), abs=1e-3)
    assert float(r.summary.max_abs_offset) == pytest.approx(
        float(r10.summary.max_abs_offset), rel=1e-3
    )
    np.testing.assert_allclose(r.history.fz, r10.history.fz, atol=1.0)  # N
    # and the cold single pass does not (the test can fail)
    one = dataclasses.replace(
        ref, vehicle=vehicle.VehicleConfig(n_jacking_iter=1), jacking_passes=None
    )
    r1 = diffveh.simulate_lap(car, d, stadium, limits, one)
    assert np.max(np.abs(np.asarray(r1.history.fz) - np.asarray(r10.history.fz))) > 1.0


def test_pure_lap_with_early_exit_equals_the_engine_lap(car, stadium):
    """The pure lap (diffveh.sim.simulate.lap: one traced program, here its while_loop that
    ends at the finish) and the engine's chunked lap give the same histories and summary,
    record for record."""
    limits = sp.SpeedProfileParams(a_lat_max=6.0, v_max=30.0)
    d = diffveh.make_driver(car)
    cfg = dataclasses.replace(FAST, early_exit=True)
    n = diffveh.n_steps_for(stadium, cfg, limits)
    pure = jax.jit(lambda c, dd, t, lim: simulate.lap(c, dd, t, lim, cfg, n))
    fast = pure(car, d, stadium, limits)
    full = diffveh.simulate_lap(car, d, stadium, limits, FAST)
    assert bool(fast.summary.completed)
    for a, b in zip(jax.tree_util.tree_leaves(fast), jax.tree_util.tree_leaves(full), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-12)
    # after the finish the records repeat the state of the crossing step, inactive
    act = np.asarray(fast.history.active)
    s = np.asarray(fast.history.s)
    assert act[0] and not act[-1]
    assert np.all(s[~act] == s[-1]) and s[act][-1] <= s[-1] < float(stadium.length)


def test_lap_result_has_only_its_two_parts(car, stadium):
    """A lap's figures are read from its parts (``res.summary.lap_time``,
    ``res.history.speed``): the old flat names (``res.lap_time``) are gone, and ``off_track``,
    which both parts have, cannot be read ambiguously."""
    limits = sp.SpeedProfileParams(a_lat_max=6.0, v_max=30.0)
    res = diffveh.simulate_lap(car, diffveh.make_driver(car), stadium, limits, FAST)
    assert float(res.summary.lap_time) > 0 and res.history.speed.ndim == 1
    for flat in ("lap_time", "speed", "off_track", "no_such_field"):
        assert not hasattr(res, flat), flat


@pytest.mark.parametrize("name", sorted(track_io.shipped_tracks()))
@pytest.mark.release
def test_every_shipped_circuit_completed_and_not_faster_than_profile(name):
    """Every preset but oversteer-linear (whose critical speed, ~45 m/s, lies within the
    default profile's 50 m/s) completes every circuit on track, never faster than the
    profile, with the machine driver; the expert (0.1 s delay, 0.05 s lag) completes every
    circuit on the understeer preset too. (oversteer-linear, measured with
    studies/preset_laps.py: completes ten of the eleven with about twice the offsets, and
    spins on Spa, where the profile reaches 50 m/s.)"""
    trk, _ = diffveh.load_track(name)
    limits = sp.SpeedProfileParams()
    # early exit: the batch ends with its slowest lap, not at the step budget
    cfg = diffveh.SimConfig(dt=2e-3, method="euler", record_every=50, early_exit=True)
    t_profile = float(sp.profile_lap_time(trk, sp.speed_profile(trk, limits)))
    who = (
        ("default", "machine"),
        ("understeer", "machine"),
        ("understeer", "expert"),
        ("oversteer", "machine"),
    )
    cars = [diffveh.get_preset(preset) for preset, _ in who]
    drivers = [diffveh.make_driver(c, profile=p) for c, (_, p) in zip(cars, who, strict=True)]
    stack = lambda xs: jax.tree_util.tree_map(lambda *a: jnp.stack(a), *xs)  # noqa: E731
    n = diffveh.n_steps_for(trk, cfg, limits)
    # the four laps as one batch (one compilation per circuit)
    res = jax.jit(jax.vmap(lambda c, d: diffveh.lap_function(trk, cfg, n)(c, d, limits)))(
        stack(cars), stack(drivers)
    )
    for i, w in enumerate(who):
        ok = (
            bool(res.summary.completed[i])
            and not bool(res.summary.off_track[i])
            and not bool(res.summary.spun[i])
        )
        assert ok, w
        assert float(res.summary.lap_time[i]) >= t_profile, w


@pytest.mark.slow
@pytest.mark.parametrize("setup", ["understeer", "oversteer"])
def test_thesis_presets_and_multipliers_stay_on_track(setup):
    """The thesis's cases: its law (eq. 3.10) and multipliers, with the law's tuned gains
    (Heilmeier's form at the same multipliers: notebook 03, executed in CI)."""
    trk, _ = diffveh.load_track("windsor_f463")
    car = diffveh.get_preset(setup)
    cfg = diffveh.SimConfig(dt=2e-3, method="euler", record_every=50)
    for profile in ("thesis-1.0", "thesis-1.25", "thesis-1.5"):
        res = diffveh.simulate_lap(car, diffveh.make_driver(car, profile=profile), trk, config=cfg)
        ok = (
            bool(res.summary.completed)
            and not bool(res.summary.off_track)
            and not bool(res.summary.spun)
        )
        assert ok, (setup, profile)
