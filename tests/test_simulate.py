"""Lap simulation: tracking, failure flags, lap time, the no-recompile guarantee."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffveh.driving import driver as drv
from diffveh.driving import speed_profile as sp
from diffveh.driving import track as T
from diffveh.io import presets, track_io
from diffveh.sim import simulate

FAST = simulate.SimConfig(dt=2e-3, method="euler", record_every=10)


@pytest.fixture(scope="module")
def car():
    return presets.get_preset("understeer")


def _ring(radius, width=4.0, n=None):
    n = n or int(2 * math.pi * radius / 2.0)
    xy = T.circle_points(radius, n)
    return T.process(xy, np.full(n, width), np.full(n, width), correct_widths=False)


def _stadium(straight=300.0, radius=60.0, width=4.0):
    """Two straights joined by half circles, ~1 m spacing, counter-clockwise."""
    xy = T.stadium_points(straight, radius)
    n = len(xy)
    return T.process(xy, np.full(n, width), np.full(n, width), correct_widths=False)


@pytest.fixture(scope="module")
def stadium():
    return _stadium()


@pytest.fixture(scope="module")
def stadium_lap(car, stadium):
    limits = sp.SpeedProfileParams(a_lat_max=6.0, v_max=30.0)
    return simulate.simulate_lap(car, drv.make_driver(car), stadium, limits, FAST), limits


def test_lap_on_stadium_completes_with_small_offsets(stadium_lap, stadium):
    res, _ = stadium_lap
    assert bool(res.completed) and not bool(res.off_track) and not bool(res.spun)
    assert not bool(res.non_finite)
    assert float(res.max_abs_offset) < 0.5
    active = np.asarray(res.active)
    s = np.asarray(res.s)[active] % float(stadium.length)
    n = np.asarray(res.offset)[active]
    # on the straights (well after the corner exits) the car holds the line closely
    on_straight = (s > 150) & (s < 280)
    assert np.max(np.abs(n[on_straight])) < 0.1
    # in the 60 m arcs, steady cornering offset is small too
    arc = (s > 330) & (s < 460)
    assert np.max(np.abs(n[arc])) < 0.3


def test_lap_time_not_below_reference_profile(stadium_lap, stadium):
    res, limits = stadium_lap
    t_profile = float(sp.profile_lap_time(stadium, sp.speed_profile(stadium, limits)))
    assert float(res.lap_time) >= t_profile
    assert float(res.lap_time) < 1.2 * t_profile


def test_lap_time_is_the_interpolated_finish_crossing(stadium_lap, stadium):
    res, _ = stadium_lap
    act = np.asarray(res.active)
    t_last = float(np.asarray(res.t)[act][-1])
    s_last = float(np.asarray(res.s)[act][-1])
    u_last = float(np.asarray(res.speed)[act][-1])
    length = float(stadium.length)
    assert s_last < length <= float(res.distance)
    # the crossing lies within the last recorded chunk, where the car covers L - s at ~u
    assert t_last < float(res.lap_time) <= t_last + FAST.record_every * FAST.dt + 1e-12
    assert float(res.lap_time) == pytest.approx(t_last + (length - s_last) / u_last, abs=1e-3)


def test_constant_radius_arc_tracked(car):
    ring = _ring(80.0)
    limits = sp.SpeedProfileParams(a_lat_max=5.0)
    res = simulate.simulate_lap(car, drv.make_driver(car), ring, limits, FAST)
    assert bool(res.completed)
    act = np.asarray(res.active)
    t = np.asarray(res.t)[act]
    n = np.asarray(res.offset)[act]
    settled = t > 5.0
    assert np.max(np.abs(n[settled])) < 0.15
    ay = np.asarray(res.lateral_acceleration)[act][settled]
    u = np.asarray(res.speed)[act][settled]
    # steady cornering: a_y = u^2 / R (R = 80 m plus the small offset)
    np.testing.assert_allclose(ay, u**2 / (80.0 + n[settled]), rtol=0.01)
    # the tanh speed law holds the target to within ~1 m/s (its steady-state error)
    v_t = np.asarray(res.v_target)[act][settled]
    assert np.all(np.abs(u - v_t) < 1.0)


def test_car_forced_off_track_is_flagged_and_finite(car):
    narrow = _ring(40.0, width=0.3)
    blind = drv.make_driver(car, kp=0.0, omega=0.1, xi=0.2, skill=3.0)
    res = simulate.simulate_lap(car, blind, narrow, sp.SpeedProfileParams(a_lat_max=6.0), FAST)
    assert bool(res.off_track)
    assert 0.0 <= float(res.off_track_s) < float(narrow.length)
    assert float(res.max_excess_offset) > 0
    assert np.all(np.isfinite(np.asarray(res.offset)))


def test_car_driven_into_a_spin_is_flagged_and_finite(car):
    ring = _ring(30.0, width=8.0)
    crazy = sp.SpeedProfileParams(a_lat_max=25.0, v_max=40.0)  # far beyond the tyres
    res = simulate.simulate_lap(car, drv.make_driver(car), ring, crazy, FAST)
    assert bool(res.spun) or bool(res.off_track)
    assert not bool(res.completed) or bool(res.off_track)
    for name in ("offset", "speed", "yaw_rate", "lateral_acceleration"):
        assert np.all(np.isfinite(np.asarray(getattr(res, name))))


def test_second_call_with_other_parameters_does_not_recompile(car, stadium):
    limits = sp.SpeedProfileParams(a_lat_max=6.0, v_max=30.0)
    before = simulate._simulate_jit._cache_size()
    simulate.simulate_lap(car, drv.make_driver(car, kp=2.5), stadium, limits, FAST)
    mid = simulate._simulate_jit._cache_size()
    other_car = presets.get_preset("oversteer")
    simulate.simulate_lap(
        other_car,
        drv.make_driver(other_car, skill=1.5),
        stadium,
        sp.SpeedProfileParams(a_lat_max=7.0, v_max=28.0),
        FAST,
    )
    assert simulate._simulate_jit._cache_size() == mid
    assert mid <= before + 1  # at most the first compilation for this config


def test_n_steps_is_static_and_rounded(stadium):
    n = simulate.n_steps_for(stadium.length, FAST)
    assert n % FAST.record_every == 0
    assert n == simulate.n_steps_for(float(stadium.length) + 1.0, FAST)
    lim = sp.SpeedProfileParams(a_lat_max=6.0, v_max=30.0)
    n1 = simulate.n_steps_for(stadium, FAST, lim)
    t_ref = float(sp.profile_lap_time(stadium, sp.speed_profile(stadium, lim)))
    assert n1 * FAST.dt >= 1.3 * t_ref + 20.0
    assert n1 == simulate.n_steps_for(
        stadium, FAST, sp.SpeedProfileParams(a_lat_max=6.05, v_max=30.0)
    )


def test_bad_config_rejected():
    with pytest.raises(ValueError, match="dt"):
        simulate.SimConfig(dt=-1.0)
    with pytest.raises(ValueError, match="integrator"):
        simulate.SimConfig(method="leapfrog")


@pytest.mark.slow
def test_thesis_course_completed_and_dt_converged(car):
    trk, _ = track_io.load_track("windsor_f463")
    d = drv.make_driver(car)
    r2 = simulate.simulate_lap(car, d, trk, config=FAST)
    r1 = simulate.simulate_lap(
        car, d, trk, config=simulate.SimConfig(dt=1e-3, method="euler", record_every=20)
    )
    assert bool(r2.completed) and not bool(r2.off_track)
    assert abs(float(r2.lap_time) / float(r1.lap_time) - 1) < 1e-3
    assert abs(float(r2.max_abs_offset) / float(r1.max_abs_offset) - 1) < 0.05
    t_profile = float(sp.profile_lap_time(trk, sp.speed_profile(trk, sp.SpeedProfileParams())))
    assert float(r2.lap_time) >= t_profile


def test_vmap_over_driver_skill(car, stadium):
    limits = sp.SpeedProfileParams(a_lat_max=6.0, v_max=30.0)
    skills = jnp.array([1.0, 1.5])
    drivers = jax.vmap(lambda s: drv.make_driver(car, skill=s))(skills)
    n = simulate.n_steps_for(stadium, FAST, limits)
    batch = jax.vmap(lambda d: simulate._simulate_jit(car, d, stadium, limits, FAST, n).lap_time)(
        drivers
    )
    one = simulate.simulate_lap(car, drv.make_driver(car, skill=1.5), stadium, limits, FAST)
    assert float(batch[1]) == pytest.approx(float(one.lap_time), rel=1e-9)


@pytest.mark.parametrize(
    "passes, cold", [(4, True), (2, False)], ids=["4 cold passes", "2 warm passes (default)"]
)
def test_fewer_jacking_passes_give_the_same_lap(car, stadium, passes, cold):
    """The normal-load fixed point with 4 cold passes, or with the default 2 passes
    warm-started from the previous step, against the SPEC's 10 cold passes: the same lap
    within 1 ms, the same normal loads within 1 N at every record."""
    from diffveh.model import vehicle

    limits = sp.SpeedProfileParams(a_lat_max=6.0, v_max=30.0)
    d = drv.make_driver(car)
    ref = dataclasses.replace(FAST, jacking_passes=None)  # 10 cold passes
    r10 = simulate.simulate_lap(car, d, stadium, limits, ref)
    if cold:
        cfg = dataclasses.replace(
            ref, vehicle=vehicle.VehicleConfig(n_jacking_iter=passes), jacking_passes=None
        )
    else:
        cfg = dataclasses.replace(FAST, jacking_passes=passes)
    r = simulate.simulate_lap(car, d, stadium, limits, cfg)
    assert float(r.lap_time) == pytest.approx(float(r10.lap_time), abs=1e-3)
    assert float(r.max_abs_offset) == pytest.approx(float(r10.max_abs_offset), rel=1e-3)
    np.testing.assert_allclose(r.history.fz, r10.history.fz, atol=1.0)  # N
    # and the cold single pass does not (the test can fail)
    one = dataclasses.replace(
        ref, vehicle=vehicle.VehicleConfig(n_jacking_iter=1), jacking_passes=None
    )
    r1 = simulate.simulate_lap(car, d, stadium, limits, one)
    assert np.max(np.abs(np.asarray(r1.history.fz) - np.asarray(r10.history.fz))) > 1.0


def test_early_exit_and_full_scan_give_the_same_lap(car, stadium):
    """The while_loop that ends at the finish and the scan over the whole step budget (the
    reverse-mode path) give the same histories and summary, record for record."""
    limits = sp.SpeedProfileParams(a_lat_max=6.0, v_max=30.0)
    d = drv.make_driver(car)
    fast = simulate.simulate_lap(
        car, d, stadium, limits, dataclasses.replace(FAST, early_exit=True)
    )
    full = simulate.simulate_lap(car, d, stadium, limits, FAST)
    assert bool(fast.completed)
    for a, b in zip(jax.tree_util.tree_leaves(fast), jax.tree_util.tree_leaves(full), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-12, atol=1e-12)
    # after the finish the records repeat the state of the crossing step, inactive
    act = np.asarray(fast.history.active)
    s = np.asarray(fast.history.s)
    assert act[0] and not act[-1]
    assert np.all(s[~act] == s[-1]) and s[act][-1] <= s[-1] < float(stadium.length)


def test_lap_result_reads_summary_then_history(car, stadium):
    limits = sp.SpeedProfileParams(a_lat_max=6.0, v_max=30.0)
    res = simulate.simulate_lap(car, drv.make_driver(car), stadium, limits, FAST)
    assert res.lap_time is res.summary.lap_time
    assert res.speed is res.history.speed
    assert res.off_track is res.summary.off_track
    with pytest.raises(AttributeError, match="no field"):
        _ = res.no_such_field


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(track_io.shipped_tracks()))
def test_every_shipped_circuit_completed_and_not_faster_than_profile(name):
    """Every preset but oversteer-linear (whose critical speed, ~45 m/s, lies within the
    default profile's 50 m/s) completes every circuit on track, never faster than the
    profile, with the machine driver; the expert (0.1 s delay, 0.05 s lag) completes every
    circuit on the understeer preset too. (oversteer-linear, measured with
    scripts/preset_laps.py: completes ten of the eleven with about twice the offsets, and
    spins on Spa, where the profile reaches 50 m/s.)"""
    trk, _ = track_io.load_track(name)
    limits = sp.SpeedProfileParams()
    cfg = simulate.SimConfig(dt=2e-3, method="euler", record_every=50)
    t_profile = float(sp.profile_lap_time(trk, sp.speed_profile(trk, limits)))
    who = (
        ("default", "machine"),
        ("understeer", "machine"),
        ("understeer", "expert"),
        ("oversteer", "machine"),
    )
    cars = [presets.get_preset(preset) for preset, _ in who]
    drivers = [drv.make_driver(c, profile=p) for c, (_, p) in zip(cars, who, strict=True)]
    stack = lambda xs: jax.tree_util.tree_map(lambda *a: jnp.stack(a), *xs)  # noqa: E731
    n = simulate.n_steps_for(trk, cfg, limits)
    # the four laps as one batch (one compilation per circuit)
    res = jax.jit(jax.vmap(lambda c, d: simulate._simulate(c, d, trk, limits, cfg, n)))(
        stack(cars), stack(drivers)
    )
    for i, w in enumerate(who):
        ok = bool(res.completed[i]) and not bool(res.off_track[i]) and not bool(res.spun[i])
        assert ok, w
        assert float(res.lap_time[i]) >= t_profile, w


@pytest.mark.slow
@pytest.mark.parametrize("setup", ["understeer", "oversteer"])
def test_thesis_presets_and_multipliers_stay_on_track(setup):
    """The thesis's cases: its law (eq. 3.10) and multipliers, with the law's tuned gains
    (Heilmeier's form at the same multipliers: notebook 03, executed in CI)."""
    trk, _ = track_io.load_track("windsor_f463")
    car = presets.get_preset(setup)
    cfg = simulate.SimConfig(dt=2e-3, method="euler", record_every=50)
    for profile in ("thesis-1.0", "thesis-1.25", "thesis-1.5"):
        res = simulate.simulate_lap(car, drv.make_driver(car, profile=profile), trk, config=cfg)
        ok = bool(res.completed) and not bool(res.off_track) and not bool(res.spun)
        assert ok, (setup, profile)
