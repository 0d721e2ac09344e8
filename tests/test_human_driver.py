"""The human driver in whole laps: a zero delay is today's lap, the delay is differentiable,
and a delay degrades tracking as physics says it must."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffveh import driver as drv
from diffveh import presets, simulate, track_io
from diffveh import speed_profile as sp
from diffveh import track as T
from optimise.problem import GRAD_CONFIG, LapProblem
from optimise.space import current_values

LIMITS = sp.SpeedProfileParams(a_lat_max=7.0, v_max=30.0)
#: Measured at commit 4b62c42 (before the human driver existed): the understeer preset on the
#: thesis course, default driver, Euler at 2 ms, float64.
LAP_TIME_BEFORE_S = 124.54401295011151
RMS_OFFSET_BEFORE_M = 0.13269506774940326


@pytest.fixture(scope="module")
def car():
    return presets.get_preset("understeer")


@pytest.fixture(scope="module")
def stadium():
    xy = T.stadium_points(60.0, 30.0)
    n = len(xy)
    return T.process(xy, np.full(n, 4.0), np.full(n, 4.0), correct_widths=False)


def test_delay_gradient_matches_central_differences(car, stadium):
    """d(cost)/d(reaction delay) and d/d(steer lag) by forward and reverse mode against
    central differences (2 %). The delay sits mid-way between two steps (0.1211 s = 60.55
    steps of 2 ms) and the FD step (1e-5 s) stays inside that interval, where the
    interpolated command is linear in the delay."""
    names = ("reaction_delay_s", "steer_lag_s")
    config = dataclasses.replace(GRAD_CONFIG, t_max=30.0)
    problem = LapProblem.create(stadium, car, LIMITS, names, config=config)
    d = drv.make_driver(car, profile="expert", reaction_delay_s=0.1211, steer_lag_s=0.05)
    x0 = jnp.array([current_values(car, d, LIMITS, names)[n] for n in names])

    def costs(x):
        r = problem.lap(x, car, d, LIMITS)
        return jnp.stack([r.rms_offset, r.smooth_max_offset, r.lap_time])

    f = jax.jit(costs)
    base = np.asarray(f(x0))
    assert np.all(np.isfinite(base))
    jac_fwd = np.asarray(jax.jit(jax.jacfwd(costs))(x0))
    jac_rev = np.asarray(jax.jit(jax.jacrev(costs))(x0))
    np.testing.assert_allclose(jac_fwd, jac_rev, rtol=1e-8, atol=1e-12)
    h = 1e-5
    for i, name in enumerate(names):
        e = jnp.zeros(2).at[i].set(h)
        fd = (np.asarray(f(x0 + e)) - np.asarray(f(x0 - e))) / (2 * h)
        for k in range(2):  # the offset costs (the lap time barely depends on the delay)
            assert jac_fwd[k, i] == pytest.approx(fd[k], rel=0.02), (name, k)
    # the delay matters: more delay, worse tracking
    assert jac_fwd[0, 0] > 0


@pytest.mark.slow
def test_zero_delay_reproduces_the_laps_before_the_human_driver(car):
    trk, _ = track_io.load_track("windsor_f463")
    cfg = simulate.SimConfig(dt=2e-3, method="euler")
    res = simulate.simulate_lap(car, drv.make_driver(car, profile="machine"), trk, None, cfg)
    assert float(res.lap_time) == pytest.approx(LAP_TIME_BEFORE_S, abs=1e-9)
    assert float(res.rms_offset) == pytest.approx(RMS_OFFSET_BEFORE_M, rel=1e-9)


@pytest.mark.slow
def test_a_quarter_second_delay_worsens_tracking_on_the_thesis_course(car):
    """Same car, same gains (the average profile's), same belief: only the delay differs."""
    trk, _ = track_io.load_track("windsor_f463")
    cfg = simulate.SimConfig(dt=2e-3, method="euler", record_every=50)
    gains = drv.PROFILES["average"]["gains"]["heilmeier"]
    lap = jax.jit(
        jax.vmap(
            lambda tau: simulate._simulate(
                car,
                drv.make_driver(car, reaction_delay_s=tau, **gains),
                trk,
                sp.SpeedProfileParams(),
                cfg,
                simulate.n_steps_for(trk, cfg, sp.SpeedProfileParams()),
            )
        )
    )
    res = lap(jnp.array([0.0, 0.25]))
    assert bool(np.all(res.completed))
    rms, peak = np.asarray(res.rms_offset), np.asarray(res.max_abs_offset)
    assert rms[1] > 1.2 * rms[0] and peak[1] > peak[0]
