"""Smoothness of the powertrain and pedal blend, and of the full lap in every optimisable parameter.

Fast tests: the C1 engine map (monotone cubic Hermite, exact at the map points, no ringing on
the plateau), the clutch blend, the soft rev limiter and the pedal blend, each with continuous
one-sided difference quotients and finite gradients at every knot and band edge.

Slow test: on the thesis course with the optimiser's lap settings, the central difference at
1e-3 of each parameter's box width agrees with the forward-mode gradient of the lap time within
2 % (``scripts/fd_check.py`` prints the whole table).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffveh
from diffveh.io import presets
from diffveh.model import pedals
from diffveh.model import powertrain as pt

RPM = pt.RPM_TO_RAD_S


@pytest.fixture(scope="module")
def car():
    return presets.default_car()


@pytest.fixture(scope="module")
def ptp(car):
    return car.powertrain


def _torque(ptp):
    return jax.jit(lambda w: pt.engine_torque(ptp, w))


def _one_sided(f, x, h):
    """Left and right difference quotients of a scalar function at x."""
    fx = float(f(x))
    return (fx - float(f(x - h))) / h, (float(f(x + h)) - fx) / h


# --------------------------------------------------------------------------------------------
# Engine map
# --------------------------------------------------------------------------------------------


def test_map_exact_at_the_map_points(ptp):
    xs, ys = np.asarray(ptp.engine_speeds), np.asarray(ptp.engine_torques)
    np.testing.assert_allclose(np.asarray(pt.pchip(xs, ys, xs)), ys, rtol=1e-14)
    # engine_torque: exact at every map point outside the clutch blend around the first one
    outside = xs > float(ptp.engine_min_speed) + 0.5 * pt.CLUTCH_BLEND
    assert outside.sum() == xs.size - 1
    np.testing.assert_allclose(np.asarray(pt.engine_torque(ptp, xs[outside])), ys[outside], 1e-14)
    # at the first point the clutch blend lifts the speed by CLUTCH_BLEND / 8 (6.25 rpm)
    first = float(pt.engine_torque(ptp, xs[0]))
    assert first == pytest.approx(float(pt.pchip(xs, ys, xs[0] + pt.CLUTCH_BLEND / 8)), 1e-12)
    assert 0.0 < first - ys[0] < 0.01 * ys[0]


def test_map_no_overshoot_on_the_plateau(ptp):
    # the Chrono sedan map is flat at 370 N m from 1600 to 4500 rpm: no ringing
    q = np.linspace(1600 * RPM, 4500 * RPM, 4001)
    np.testing.assert_allclose(np.asarray(pt.engine_torque(ptp, q)), 370.0, rtol=0, atol=1e-12)
    # monotone between every pair of map points: within their values
    xs, ys = np.asarray(ptp.engine_speeds), np.asarray(ptp.engine_torques)
    for k in range(1, xs.size - 1):
        q = np.linspace(xs[k], xs[k + 1], 201)
        t = np.asarray(pt.engine_torque(ptp, q))
        lo, hi = min(ys[k], ys[k + 1]), max(ys[k], ys[k + 1])
        assert t.min() >= lo - 1e-12 and t.max() <= hi + 1e-12, k
        assert np.all(np.diff(t) * np.sign(ys[k + 1] - ys[k]) >= -1e-12), k
    assert float(jnp.max(pt.engine_torque(ptp, jnp.linspace(0.0, 800.0, 8001)))) <= 370.0 + 1e-9


def test_map_is_c1_at_the_knots_and_band_edges(ptp):
    f = _torque(ptp)
    df = jax.jit(jax.grad(lambda w: pt.engine_torque(ptp, w)))
    xs = np.asarray(ptp.engine_speeds)
    w_min, w_cut = float(ptp.engine_min_speed), float(xs[-1])
    points = [*xs[1:], w_min - 0.5 * pt.CLUTCH_BLEND, w_min + 0.5 * pt.CLUTCH_BLEND, w_min]
    points += [w_cut + pt.REV_LIMIT_BAND, w_cut + 0.5 * pt.REV_LIMIT_BAND]
    h = 1e-4  # rad/s (1e-3 rpm)
    for x in points:
        left, right = _one_sided(f, x, h)
        g = float(df(x))
        assert np.isfinite(g)
        # O(h) agreement of the one-sided quotients (the curvature is < 1 N m / (rad/s)^2);
        # a kink of the linear map would differ by its change of slope (~0.1-1 N m s/rad)
        assert abs(left - right) < 1e-3, (x / RPM, left, right)
        assert abs(0.5 * (left + right) - g) < 1e-3, (x / RPM, left, right, g)
    # the old piecewise-linear map has kinks there: the check above would see them
    lin = jax.jit(lambda w: jnp.interp(w, ptp.engine_speeds, ptp.engine_torques))
    left, right = _one_sided(lin, float(xs[4]), h)  # 1600 rpm, start of the plateau
    assert abs(left - right) > 0.5


def test_soft_rev_limiter(ptp):
    f = _torque(ptp)
    w_cut = float(ptp.engine_speeds[-1])
    band = np.linspace(w_cut, w_cut + pt.REV_LIMIT_BAND, 501)
    t = np.asarray(f(band))
    assert t[0] == pytest.approx(float(ptp.engine_torques[-1]), rel=1e-14)
    assert np.all(np.diff(t) <= 1e-12) and np.all(t >= 0.0)  # fades monotonically to 0
    assert t[-1] == pytest.approx(0.0, abs=1e-9)
    above = np.linspace(w_cut + pt.REV_LIMIT_BAND * 1.0001, 3.0 * w_cut, 100)
    assert np.all(np.asarray(f(above)) == 0.0)
    # a soft cut over a few hundred rpm, not the old cut at the last map point
    assert 200 * RPM <= pt.REV_LIMIT_BAND <= 300 * RPM
    assert float(f(w_cut + 0.5 * pt.REV_LIMIT_BAND)) > 0.3 * float(ptp.engine_torques[-1])


def test_clutch_blend(ptp):
    w_min, w = float(ptp.engine_min_speed), pt.CLUTCH_BLEND
    q = jnp.linspace(w_min - 2 * w, w_min + 2 * w, 2001)
    floor = np.asarray(pt.clutch_floor(q, w_min))
    exact = np.maximum(np.asarray(q), w_min)
    assert np.all(floor >= exact - 1e-12)
    assert np.max(floor - exact) == pytest.approx(w / 8, rel=1e-3)
    outside = np.abs(np.asarray(q) - w_min) >= 0.5 * w
    np.testing.assert_allclose(floor[outside], exact[outside], rtol=0, atol=1e-12)
    assert 40 * RPM <= w <= 60 * RPM  # a clutch's slip fades over a few tens of rpm


def test_gradients_finite_everywhere(ptp):
    xs = np.asarray(ptp.engine_speeds)
    w_min, w_cut = float(ptp.engine_min_speed), float(xs[-1])
    q = np.concatenate(
        [
            np.linspace(0.0, 900.0, 3001),
            xs,
            [w_min + s * pt.CLUTCH_BLEND for s in (-0.5, 0.0, 0.5)],
            [w_cut + s * pt.REV_LIMIT_BAND for s in (0.0, 0.5, 1.0)],
        ]
    )
    g = jax.jit(jax.vmap(jax.grad(lambda w: pt.engine_torque(ptp, w))))(jnp.asarray(q))
    assert np.all(np.isfinite(np.asarray(g)))

    # in the map values and speeds too (plateau knots included), and vmappable over maps
    def at(speeds, torques, w):
        return pt.engine_torque(
            pt.PowertrainParams(
                speeds,
                torques,
                ptp.engine_min_speed,
                ptp.shift_speed,
                ptp.gear_ratios,
                ptp.final_drive,
                ptp.driveline_efficiency,
                ptp.drive_front_share,
            ),
            w,
        )

    grad_at = jax.jit(jax.grad(at, argnums=(0, 1)))  # one program for every speed
    for w in (*xs[1:], 3000 * RPM, 6600 * RPM):
        gs, gt = grad_at(ptp.engine_speeds, ptp.engine_torques, w)
        assert np.all(np.isfinite(np.asarray(gs))) and np.all(np.isfinite(np.asarray(gt)))
    # at a knot the torque depends on that map value only, with weight 1
    _, gt = grad_at(ptp.engine_speeds, ptp.engine_torques, xs[8])
    np.testing.assert_allclose(np.asarray(gt), np.eye(xs.size)[8], atol=1e-14)
    scales = jnp.array([0.9, 1.0, 1.1])
    batch = jax.jit(jax.vmap(lambda s: at(ptp.engine_speeds, s * ptp.engine_torques, 3000 * RPM)))(
        scales
    )
    np.testing.assert_allclose(np.asarray(batch), 370.0 * np.asarray(scales), rtol=1e-14)


# --------------------------------------------------------------------------------------------
# Pedal blend
# --------------------------------------------------------------------------------------------


def test_pedal_ramp_is_c1_and_exact_outside_the_blend():
    w = pedals.PEDAL_BLEND
    assert 0.02 <= w <= 0.05  # sized by the actuators' free travel, not by numerics
    t = np.linspace(-1.0, 1.0, 4001)
    r = np.asarray(pt.pedal_ramp(t, w))
    assert np.all(r[t <= 0.0] == 0.0)
    np.testing.assert_allclose(r[t >= w], t[t >= w], rtol=1e-15)
    assert np.all(np.diff(r) >= 0.0) and np.all(r <= np.maximum(t, 0.0) + 1e-15)
    f = jax.jit(lambda x: pt.pedal_ramp(x, w))
    for x in (0.0, 0.5 * w, w):
        left, right = _one_sided(f, x, 1e-7)
        assert abs(left - right) < 1e-4, (x, left, right)
    g = jax.vmap(jax.grad(lambda x: pt.pedal_ramp(x, w)))(jnp.asarray([-1.0, 0.0, w, 1.0]))
    np.testing.assert_allclose(np.asarray(g), [0.0, 0.0, 1.0, 1.0], atol=1e-12)


def test_smooth_pedal_split(car):
    w = pedals.PEDAL_BLEND
    omega = jnp.full(4, 20.0 / 0.344)

    def sums(t):
        drive, brake = pedals.pedal_torques(car, t, omega, 20.0, smooth=True)
        return jnp.stack([drive.sum(), brake.sum()])

    ts = jnp.linspace(-1.0, 1.0, 2001)
    out = np.asarray(jax.jit(jax.vmap(sums))(ts))
    assert np.all(out[:, 0] * out[:, 1] == 0.0)  # never throttle and brake at once
    assert np.all(out >= 0.0)
    np.testing.assert_allclose(out[np.asarray(ts) <= -w, 1], -5000.0 * np.asarray(ts)[ts <= -w])
    # the net wheel torque is C1 in the pedal through t = 0 and the band edges
    net = jax.jit(lambda t: sums(t)[0] - sums(t)[1])
    for x in (-w, 0.0, w):
        left, right = _one_sided(net, x, 1e-7)
        scale = 5000.0
        assert abs(left - right) < 1e-3 * scale, (x, left, right)
    g = jax.grad(net)(0.0)
    assert np.isfinite(float(g)) and float(g) == 0.0


# --------------------------------------------------------------------------------------------
# Full lap: central differences vs gradients for every optimisable parameter
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def lap_setup():
    from diffveh.driving import speed_profile as sp
    from diffveh.io import params_io
    from diffveh.sim import parameters as space
    from optimise.problem import LapProblem

    trk, _ = diffveh.load_track("windsor_f463")
    car = params_io.get_vehicle("default")
    driver = diffveh.make_driver(car)
    limits = sp.SpeedProfileParams()
    prob = LapProblem.create(trk, car, limits, space.NAMES)
    x0 = np.array([space.current_values(car, driver, limits)[n] for n in space.NAMES])

    def costs(x):
        res = prob.lap(x, car, driver, limits)
        return jnp.stack([res.summary.lap_time, res.summary.rms_offset])

    f = jax.jit(costs)
    jvp = jax.jit(lambda x, v: jax.jvp(costs, (x,), (v,))[1])
    return {"f": f, "jvp": jvp, "x0": x0, "box": space.bounds(car), "names": space.NAMES}


@pytest.mark.slow
@pytest.mark.parametrize(
    "name", ["roll_front_share", "xi", "omega", "kp", "a_lat_max", "a_brake_max", "a_drive_max"]
)
def test_lap_costs_central_difference_matches_gradient(lap_setup, name):
    """Lap time and RMS offset on the thesis course: central differences at 1e-3 of the
    box agree with forward-mode AD within 2 % (smooth engine map, pedal blend and gear
    choice; offset statistics weighted by the finish-crossing fraction)."""
    s = lap_setup
    i = s["names"].index(name)
    lo, hi = s["box"][name]
    e = np.zeros(len(s["names"]))
    e[i] = 1.0
    h = 1e-3 * (hi - lo)
    grad = np.asarray(s["jvp"](jnp.asarray(s["x0"]), jnp.asarray(e)))
    fd = np.asarray(s["f"](jnp.asarray(s["x0"] + h * e))) - np.asarray(
        s["f"](jnp.asarray(s["x0"] - h * e))
    )
    fd /= 2.0 * h
    assert np.all(np.isfinite(grad))
    for k, what in enumerate(("lap_time", "rms_offset")):
        assert abs(fd[k] - grad[k]) <= 0.02 * abs(grad[k]), (name, what, grad[k], fd[k])
