"""Gradients through whole laps: reverse vs forward mode vs central finite differences.

Every cost of :mod:`diffveh.sim.costs` (lap time, RMS offset, smooth peak offset, track-limit
penalty) is differentiated w.r.t. the seven optimisable parameters (roll_front_share, xi,
omega, kp, a_lat_max, a_brake_max, a_drive_max) with ``jax.jacrev`` and ``jax.jacfwd`` and
compared with central finite differences in float64. On the stadium the human driver's
reaction delay and steering lag are two more parameters (the driver has a delay of 0.1211 s,
mid-way between two 2 ms steps, and a lag of 0.05 s), so the same harness checks the delayed
command's interpolation in both modes.

Finite differences: step ``h = rel * (box width)``; the lap's step count (the finish-line
crossing step) is read from the lap time, and if ``x + h`` or ``x - h`` finishes in a different
step than ``x`` the one-sided difference on the unchanged side is used. Reason: the RMS and peak
offsets average over the active steps, so they jump by O(1/N) when the crossing moves to the
next step (a true, tiny discontinuity of those costs, of order 1e-6 m, invisible to a gradient
but not to a difference quotient at small h). Tolerance: 2 % relative (plus an absolute floor
of 1e-6 of the Jacobian's largest entry, for entries that are ~0).
"""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffveh
from diffveh.driving import speed_profile as sp
from diffveh.sim.parameters import NAMES, current_values
from optimise.problem import GRAD_CONFIG, LapProblem

#: The stadium's parameters: the optimiser's seven and the human driver's delay and lag.
HUMAN_NAMES = ("reaction_delay_s", "steer_lag_s")
STADIUM_NAMES = NAMES + HUMAN_NAMES

COSTS = ("lap_time", "rms_offset", "peak_offset", "track_limits")
LIMITS = sp.SpeedProfileParams(a_lat_max=7.0, v_max=30.0)


def cost_vector(problem, x, car, driver, limits, track=None):
    """(4,) the cost terms at x (the track may be swapped for another of the same size)."""
    p = problem if track is None else dataclasses.replace(problem, track=track)
    r = p.lap(x, car, driver, limits)
    return jnp.stack(
        [
            r.summary.lap_time,
            r.summary.rms_offset,
            r.summary.smooth_max_offset,
            r.summary.track_limit_penalty,
        ]
    )


class Setup:
    """Compiled cost, Jacobians (reverse and forward) for one problem; track as an argument."""

    def __init__(self, problem, car, driver, limits):
        self.problem, self.car, self.driver, self.limits = problem, car, driver, limits
        self.names = problem.space.names
        self.x0 = np.array([current_values(car, driver, limits, self.names)[n] for n in self.names])

        def f(x, trk):
            return cost_vector(problem, x, car, driver, limits, trk)

        self.f = jax.jit(f)
        self.rev = jax.jit(jax.jacrev(f))
        self.fwd = jax.jit(jax.jacfwd(f))
        self._base = {}
        self._c0 = {}

    def jacobian(self, trk, mode):
        """The ``"reverse"`` or ``"forward"`` Jacobian at x0 on ``trk`` (once per track)."""
        key = (id(trk), mode)
        if key not in self._base:
            fn = self.rev if mode == "reverse" else self.fwd
            self._base[key] = np.asarray(fn(jnp.asarray(self.x0), trk))
        return self._base[key]

    def base_jacobians(self, trk):
        """(reverse, forward) Jacobians at x0 on ``trk`` (computed once per track)."""
        return self.jacobian(trk, "reverse"), self.jacobian(trk, "forward")

    def fd(self, x, trk, i, h, dt):
        """Count-aware central difference of the cost vector along parameter i."""
        e = np.zeros_like(x)
        e[i] = h
        key = (id(trk), x.tobytes())
        if key not in self._c0:
            self._c0[key] = np.asarray(self.f(jnp.asarray(x), trk))
        c0 = self._c0[key]
        cp = np.asarray(self.f(jnp.asarray(x + e), trk))
        cm = np.asarray(self.f(jnp.asarray(x - e), trk))
        k0, kp, km = (math.floor(c[0] / dt) for c in (c0, cp, cm))
        if kp == k0 and km == k0:
            return (cp - cm) / (2 * h), "central"
        if kp == k0:
            return (cp - c0) / h, "forward"
        if km == k0:
            return (c0 - cm) / h, "backward"
        return (cp - cm) / (2 * h), "central (both sides changed step)"


def check_fd(setup, trk, rel_h, costs, tol=0.02, mode="reverse"):
    """Compare the ``mode`` Jacobian with finite differences; returns the worst errors."""
    x = setup.x0
    jac = setup.jacobian(trk, mode)
    width = np.asarray(setup.problem.space.hi) - np.asarray(setup.problem.space.lo)
    worst = {}
    rel_h = np.broadcast_to(np.asarray(rel_h, dtype=float), width.shape)
    for i, name in enumerate(setup.names):
        fd, kind = setup.fd(x, trk, i, rel_h[i] * width[i], setup.problem.config.dt)
        for k in costs:
            floor = 1e-6 * np.max(np.abs(jac[k]))
            err = abs(fd[k] - jac[k, i])
            assert err <= tol * abs(jac[k, i]) + floor, (
                f"d {COSTS[k]} / d {name}: gradient {jac[k, i]:.6g}, finite difference "
                f"{fd[k]:.6g} ({kind}, h = {rel_h[i] * width[i]:.3g})"
            )
            worst[(COSTS[k], name)] = err / max(abs(jac[k, i]), 1e-300)
    return worst


@pytest.fixture(scope="module")
def car():
    return diffveh.get_preset("default")


@pytest.fixture(scope="module")
def tracks(stadium):
    wide = stadium
    # half width 8 cm: the car crosses the edges, the track-limit penalty is active
    narrow = dataclasses.replace(
        wide, w_left=jnp.full_like(wide.w_left, 0.08), w_right=jnp.full_like(wide.w_right, 0.08)
    )
    return wide, narrow


@pytest.fixture(scope="module")
def setup(car, tracks):
    # 36 s of simulated time: the slowest box corner laps in ~27 s (the default budget,
    # from the slowest limits, would be 60 s: reverse mode pays for every step)
    config = dataclasses.replace(GRAD_CONFIG, t_max=36.0)
    problem = LapProblem.create(tracks[0], car, LIMITS, STADIUM_NAMES, config=config)
    # a delay of 60.55 steps: the finite-difference steps (4e-6 s, 3e-6 s) stay inside one
    # step interval, where the interpolated delayed command is linear in the delay
    driver = diffveh.make_driver(car, profile="expert", reaction_delay_s=0.1211, steer_lag_s=0.05)
    return Setup(problem, car, driver, LIMITS)


def test_lap_is_a_valid_base_point(setup, tracks):
    c = np.asarray(setup.f(jnp.asarray(setup.x0), tracks[0]))
    assert 15.0 < c[0] < 30.0
    assert c[1] < 0.3 and c[3] < 1e-20  # on track: the penalty is ~0
    c = np.asarray(setup.f(jnp.asarray(setup.x0), tracks[1]))
    assert c[3] > 1e-6  # the narrow track's penalty is active


@pytest.mark.slow
def test_reverse_mode_equals_forward_mode(setup, tracks):
    for trk in tracks:
        rev, fwd = setup.base_jacobians(trk)
        assert np.all(np.isfinite(rev))
        scale = np.max(np.abs(fwd), axis=1, keepdims=True)
        np.testing.assert_allclose(rev, fwd, rtol=1e-7, atol=0)
        assert np.all(scale > 0)


@pytest.mark.slow
def test_gradients_match_central_differences_on_track(setup, tracks):
    """Lap time, RMS and peak offset on the 4 m wide stadium (all nine parameters)."""
    worst = check_fd(setup, tracks[0], 1e-5, costs=(0, 1, 2))
    assert max(worst.values()) < 0.02
    # the delay matters: more delay, worse tracking
    jac = setup.jacobian(tracks[0], "reverse")
    assert jac[1, setup.names.index("reaction_delay_s")] > 0


@pytest.mark.slow
def test_track_limit_penalty_gradient_matches_central_differences(setup, tracks):
    """All four costs on the 8 cm track, where the car leaves the track and the penalty acts."""
    check_fd(setup, tracks[1], 1e-5, costs=(0, 1, 2, 3))


@pytest.mark.slow
def test_gradients_finite_over_the_box(setup, tracks):
    """Cost and forward-mode gradient finite at the box corners (2 % inside) and at random
    points; reverse mode equal to forward mode at an on-track point.

    At the corners the car leaves the track by metres (weak or extreme gains): the gradient
    is finite there but ill-conditioned (reverse and forward mode, compiled differently, then
    differ by a few percent), so the two modes are compared on track only. The corners and
    the random points move the optimiser's seven parameters with no delay and no lag (with
    the base point's 0.12 s delay the box's high-gain corner, kp 19.6, is unstable, as a
    delayed high-gain loop must be, and the lap does not finish in the step budget); the last
    point is the corner of all nine, where only finiteness is asked.
    """
    n = len(NAMES)
    pts = setup.problem.space.sample(3, seed=3, edge=0.02)
    pts[:, n:] = 0.0
    for k, x in enumerate(pts):
        x = jnp.asarray(x)
        fwd = np.asarray(setup.fwd(x, tracks[0]))
        assert np.all(np.isfinite(np.asarray(setup.f(x, tracks[0]))))
        assert np.all(np.isfinite(fwd)), (x, fwd)
        assert np.asarray(setup.f(x, tracks[0]))[0] < 35.0  # the lap finished in time
        if k == 2:  # on track
            rev = np.asarray(setup.rev(x, tracks[0]))
            np.testing.assert_allclose(rev, fwd, rtol=1e-6, atol=1e-12 * np.max(np.abs(fwd)))
    hi = jnp.asarray(setup.problem.space.sample(2, edge=0.02)[1])
    assert np.all(np.isfinite(np.asarray(setup.f(hi, tracks[0]))))
    assert np.all(np.isfinite(np.asarray(setup.fwd(hi, tracks[0]))))


# ------------------------------------------------------------------------------ full laps
@pytest.fixture(scope="module")
def thesis(car):

    trk, _ = diffveh.load_track("windsor_f463")
    limits = sp.SpeedProfileParams()
    problem = LapProblem.create(trk, car, limits, NAMES, config=GRAD_CONFIG)
    return Setup(problem, car, diffveh.make_driver(car), limits), trk


@pytest.mark.slow
def test_thesis_course_forward_gradients_match_central_differences(thesis):
    """Whole thesis-course lap (2.5 km): the forward-mode Jacobian (what the optimiser uses)
    against central differences.

    On the full lap the costs have a fine ripple: the local slope w.r.t. the speed-profile
    limits varies by up to ~10 % over parameter changes of 1e-6 of the box (the sharp smooth
    throttle/brake split of the pedal, width 1e-3, see docs/optimisation.md). The difference
    quotient matches the pointwise gradient only below that scale: h = 1e-7 of the box width
    for the limits, 1e-6 for the vehicle and driver parameters (smaller h there is noise:
    d lap_time / d roll_front_share is only -0.0035 s).
    """
    setup, trk = thesis
    rel_h = [1e-6, 1e-6, 1e-6, 1e-6, 1e-7, 1e-7, 1e-7]
    check_fd(setup, trk, rel_h, costs=(0, 1, 2), mode="forward")


@pytest.mark.release
def test_thesis_course_reverse_mode_equals_forward_mode(thesis):
    """Whole thesis-course lap: reverse mode (a checkpoint per step) == forward mode."""
    setup, trk = thesis
    rev, fwd = setup.base_jacobians(trk)
    # measured: 1.4e-5 at most (the two compiled programs round differently and the long
    # closed-loop lap amplifies it; on the 300 m stadium they agree to 1e-14)
    np.testing.assert_allclose(rev, fwd, rtol=1e-4, atol=1e-9 * np.max(np.abs(fwd)))


@pytest.mark.slow
def test_thesis_course_gradients_finite_over_the_box(thesis):
    setup, trk = thesis
    for x in setup.problem.space.sample(3, seed=1, edge=0.02):
        x = jnp.asarray(x)
        assert np.all(np.isfinite(np.asarray(setup.fwd(x, trk))))
