"""The human driver in whole laps: a zero delay is today's lap, and a delay degrades tracking
as physics says it must. (The gradients w.r.t. the delay and the lag, forward and reverse mode
against central differences, are in tests/test_gradients.py's stadium harness.)"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffveh
from diffveh.driving import centreline
from diffveh.driving import driver as drv
from diffveh.driving import speed_profile as sp

LIMITS = sp.SpeedProfileParams(a_lat_max=7.0, v_max=30.0)
#: Measured at commit 4b62c42 (before the human driver existed): the understeer preset on the
#: thesis course, default driver, Euler at 2 ms, float64.
LAP_TIME_BEFORE_S = 124.54401295011151
RMS_OFFSET_BEFORE_M = 0.13269506774940326


@pytest.fixture(scope="module")
def car():
    return diffveh.get_preset("understeer")


@pytest.mark.slow
def test_zero_delay_reproduces_the_laps_before_the_human_driver(car):
    _, raw = diffveh.load_track("windsor_f463")
    # the track as it was then: round(length / ds) samples (2500), not the size bucket (2656)
    length = centreline.polygon_length(raw.xy)
    trk = centreline.process(
        raw.xy, raw.w_right, raw.w_left, correct_widths=raw.has_widths, n_samples=round(length)
    )
    # the settings of those laps: 10 cold jacking passes (the warm-started default gives the
    # same lap within 1 ms, tests/test_lap_regression.py, but not to 1e-9 s)
    cfg = diffveh.SimConfig(dt=2e-3, method="euler", jacking_passes=None)
    res = diffveh.simulate_lap(car, diffveh.make_driver(car, profile="machine"), trk, None, cfg)
    assert float(res.summary.lap_time) == pytest.approx(LAP_TIME_BEFORE_S, abs=1e-9)
    assert float(res.summary.rms_offset) == pytest.approx(RMS_OFFSET_BEFORE_M, rel=1e-9)


@pytest.mark.slow
def test_a_quarter_second_delay_worsens_tracking_on_the_thesis_course(car):
    """Against the machine driver on the same car: with the machine's gains a 0.25 s delay
    spins the car (the stiff loop loses its phase margin); with gains a delayed driver can
    use (the average profile's, omega 1 rad/s) the lap completes, but the RMS offset is
    several times the machine's and, at the same gains, the peak offset grows with the delay.
    (The RMS offset at those low gains *falls* with the delay, 0.84 -> 0.72 m: the preview's
    mean curvature anticipates a curve by about half the look-ahead and a delay re-times it;
    docs/driver.md.)"""
    trk, _ = diffveh.load_track("windsor_f463")
    cfg = diffveh.SimConfig(dt=2e-3, method="euler", record_every=50)
    limits = sp.SpeedProfileParams()
    n = diffveh.n_steps_for(trk, cfg, limits)
    slow = drv.PROFILES["average"]["gains"]["heilmeier"]
    drivers = [
        diffveh.make_driver(car, profile="machine"),
        diffveh.make_driver(car, profile="machine", reaction_delay_s=0.25),
        diffveh.make_driver(car, profile="machine", **slow),
        diffveh.make_driver(car, profile="machine", reaction_delay_s=0.25, **slow),
    ]
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *drivers)
    lap = jax.jit(jax.vmap(lambda d: diffveh.lap_function(trk, cfg, n)(car, d, limits)))
    res = lap(stacked)
    ok = (
        np.asarray(res.summary.completed)
        & ~np.asarray(res.summary.off_track)
        & ~np.asarray(res.summary.spun)
    )
    rms, peak = np.asarray(res.summary.rms_offset), np.asarray(res.summary.max_abs_offset)
    # the machine's loop with a 0.25 s delay: spins (the flag, not merely "some failure")
    assert (
        ok[0]
        and bool(np.asarray(res.summary.spun)[1])
        and not bool(np.asarray(res.summary.completed)[1])
    )
    assert ok[3] and rms[3] > 3.0 * rms[0] and peak[3] > 3.0 * peak[0]
    assert peak[3] > peak[2]  # same gains: the delay's worst moment is worse


def test_a_new_delay_does_not_recompile(car, stadium):
    cfg = diffveh.SimConfig(dt=2e-3, method="euler", record_every=50, t_max=30.0)
    lap = diffveh.lap_function(stadium, cfg, diffveh.n_steps_for(stadium, cfg))
    traces = []  # one entry per trace: a new program would need a new trace

    def counted(*args):
        traces.append(1)
        return lap(*args)

    f = jax.jit(counted)
    for tau in (0.0, 0.1, 0.27):
        jax.block_until_ready(f(car, diffveh.make_driver(car, reaction_delay_s=tau), LIMITS))
    assert len(traces) == 1


@pytest.mark.release
def test_population_study_runs_and_humans_cost_more(stadium):
    """The setup-per-driver study at its smallest (two profiles, one step each) on the
    stadium: every profile finds a valid optimum, the brute-force grid and the cross costs are
    complete, and on the base setup the novice's cost exceeds the machine's."""
    from optimise import population

    cfg = dataclasses.replace(population.STUDY_CONFIG, t_max=30.0)
    profiles = ("machine", "novice")  # the extremes (all four: notebook 05, docs/driver.md)
    r = population.run_study(
        "stadium",
        profiles=profiles,
        steps=1,
        robust_steps=1,
        grid=3,
        track=stadium,
        config=cfg,
        progress=False,
    )
    assert set(r["best"]) == set(profiles)
    assert all(b["valid"] for b in r["best"].values())
    assert all(b["best_share"] is not None for b in r["brute_force"].values())
    assert set(r["cross"]) == {*profiles, "base", "robust"}
    base = r["cross"]["base"]
    assert base["novice"]["cost"] > base["machine"]["cost"]
    text = population.summary_tables(r)
    assert "robust" in text and "novice" in text
