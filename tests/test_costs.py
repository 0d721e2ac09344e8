"""The ranking cost and the corner-cutting weight (diffveh.sim.costs; docs/optimisation.md,
"Ranking laps and drivers")."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from diffveh.driving import centreline
from diffveh.sim import costs


def test_ranking_cost_of_valid_and_invalid_laps():
    # a valid lap: its time + 10 s/m x its RMS offset
    assert float(costs.ranking_cost(100.0, 0.25, True, 150.0, 5.0)) == pytest.approx(102.5)
    assert float(costs.ranking_cost(100.0, 0.25, True, 150.0, 5.0, rms_weight=4.0)) == 101.0
    # invalid (any reason, any lap time, even a non-finite one): the budget + 10 s/m x 5 m
    for lap, rms in ((90.0, 0.1), (float("nan"), float("nan")), (150.0, 40.0)):
        assert float(costs.ranking_cost(lap, rms, False, 150.0, 5.0)) == 200.0
    # a lap flagged valid whose numbers are not finite is not ranked as valid
    assert float(costs.ranking_cost(float("nan"), 0.1, True, 150.0, 5.0)) == 200.0
    # batched, as a sweep's rows
    got = costs.ranking_cost(
        jnp.array([80.0, 81.0]), jnp.array([0.1, 0.2]), jnp.array([True, False]), 120.0, 4.0
    )
    np.testing.assert_allclose(np.asarray(got), [81.0, 160.0])


@settings(max_examples=200, deadline=None)
@given(
    budget=st.floats(10.0, 1e4),
    frac=st.floats(0.01, 0.999),
    half=st.floats(0.5, 20.0),
    rms_frac=st.floats(0.0, 1.0),
    bad_lap=st.floats(0.0, 1e6),
    bad_rms=st.floats(0.0, 1e3),
)
def test_every_valid_lap_ranks_before_every_invalid_one(
    budget, frac, half, rms_frac, bad_lap, bad_rms
):
    """A valid lap finishes within the budget and stays within the half-width, so its ranking
    cost is below that of any invalid lap, whatever the invalid lap's numbers."""
    good = costs.ranking_cost(frac * budget, rms_frac * half, True, budget, half)
    bad = costs.ranking_cost(bad_lap, bad_rms, False, budget, half)
    assert float(good) < float(bad)


def _path_time_saving(track, v, n):
    """[s] the time an offset n(s) saves at the speed v(s) along the centreline: the path is
    (1 - n kappa) ds long (left offset, left curvature positive), so dt = n kappa ds / v."""
    return float(np.sum(n * np.asarray(track.curvature) / v * float(track.ds)))


def _time_rms(track, v, n):
    """[m] the time-weighted RMS of the offset, as the lap's RMS offset is (per step)."""
    dt = float(track.ds) / v
    return math.sqrt(float(np.sum(n**2 * dt) / np.sum(dt)))


def test_corner_cutting_weight_is_2_pi_over_v_on_a_circle_and_a_constant_offset_attains_it():
    """On a circle of radius R at a constant speed v: T = 2 pi R / v and integral(kappa^2 /
    v ds) = 2 pi / (R v), so the weight is 2 pi / v whatever R; a constant offset n0 towards
    the centre saves 2 pi n0 / v: the Cauchy-Schwarz bound is attained (its RMS is n0)."""
    for radius, v in ((40.0, 15.0), (120.0, 30.0)):
        theta = np.linspace(0.0, 2 * np.pi, 400, endpoint=False)
        xy = np.stack([radius * np.cos(theta), radius * np.sin(theta)], axis=1)
        w = np.full(len(xy), 5.0)
        track = centreline.process(xy, w, w, correct_widths=False)
        vs = np.full(track.n_points, v)
        w_star = float(costs.corner_cutting_weight(track, vs))
        assert w_star == pytest.approx(2 * np.pi / v, rel=2e-3)
        n = np.full(track.n_points, 0.7)  # towards the centre of a counter-clockwise circle
        saving = _path_time_saving(track, vs, n)
        assert saving == pytest.approx(w_star * 0.7, rel=2e-3)


def test_no_offset_saves_more_than_the_weight_times_its_rms(stadium):
    """On the stadium at a varying speed, random smooth offsets (and the worst one, n
    proportional to kappa, which attains the bound) never save more time than
    corner_cutting_weight x their RMS offset."""
    s = np.asarray(stadium.s)
    kappa = np.asarray(stadium.curvature)
    v = 12.0 + 6.0 * np.cos(2 * np.pi * s / float(stadium.length))
    w_star = float(costs.corner_cutting_weight(stadium, v))
    rng = np.random.default_rng(3)
    ratios = []
    for _ in range(50):
        k = rng.integers(1, 8, size=3)
        a = rng.normal(size=3)
        n = sum(
            ai * np.sin(2 * np.pi * ki * s / float(stadium.length) + ki)
            for ai, ki in zip(a, k, strict=True)
        )
        ratios.append(_path_time_saving(stadium, v, n) / _time_rms(stadium, v, n))
    assert max(ratios) <= w_star * (1 + 1e-9)
    worst = 0.5 * kappa / np.max(np.abs(kappa))
    assert _path_time_saving(stadium, v, worst) / _time_rms(stadium, v, worst) == pytest.approx(
        w_star, rel=1e-9
    )


@pytest.mark.slow
def test_the_objectives_rms_weight_exceeds_the_corner_cutting_weight_on_every_shipped_track():
    """The objective's 10 s/m (CostWeights.rms_offset, the ranking cost's weight) is above the
    corner-cutting weight of every shipped circuit at the fixed-limit speed profile, the
    driver's target in a sweep: on them no corner cut lowers the ranking cost."""
    import diffveh
    from diffveh.driving import speed_profile as sp
    from diffveh.io import track_io

    weights = {}
    for name in track_io.shipped_tracks():
        track, _ = diffveh.load_track(name)
        v = np.asarray(sp.speed_profile(track, sp.SpeedProfileParams()))
        weights[name] = float(costs.corner_cutting_weight(track, v))
    assert all(1.0 < w < costs.CostWeights().rms_offset for w in weights.values()), weights
