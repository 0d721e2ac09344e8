"""Driver model: signs, preview, internal model and skill, smoothness."""

import math

import jax
import jax.numpy as jnp
import jax.test_util
import numpy as np
import pytest

from diffveh import bicycle, presets
from diffveh import driver as drv
from diffveh import track as T


@pytest.fixture(scope="module")
def car():
    return presets.get_preset("default")


@pytest.fixture(scope="module")
def circle():
    xy = T.circle_points(100.0, 300)
    return T.process(xy, np.full(300, 4.0), np.full(300, 4.0), correct_widths=False)


def test_car_left_of_line_steers_right(car):
    d = drv.make_driver(car)
    steer = drv.lateral_control(d, 1.0, 0.0, 20.0, 0.0, 0.0)
    assert float(steer) < 0
    steer = drv.lateral_control(d, -1.0, 0.0, 20.0, 0.0, 0.0)
    assert float(steer) > 0


def test_heading_left_of_path_steers_right(car):
    d = drv.make_driver(car)
    assert float(drv.lateral_control(d, 0.0, 0.05, 20.0, 0.0, 0.0)) < 0


def test_yaw_rate_feedback_counters_excess_rotation(car):
    d = drv.make_driver(car)
    k = 0.01
    base = drv.lateral_control(d, 0.0, 0.0, 20.0, 20.0 * k, k)
    spinning = drv.lateral_control(d, 0.0, 0.0, 20.0, 2 * 20.0 * k, k)
    assert float(spinning) < float(base)  # yawing too fast: less left steer (countersteer)


def test_feedforward_is_inverse_bicycle_model(car):
    """Perfect knowledge, no errors, r = u kappa: steer = L kappa + K_us u^2 kappa."""
    d = drv.make_driver(car, kp=0.0)
    u, kappa = 20.0, 0.01
    steer = float(drv.lateral_control(d, 0.0, 0.0, u, u * kappa, kappa))
    expected = float(bicycle.steady_steer(car, 1.0 / kappa, u * u * kappa))
    limit = float(d.max_steer)
    # (1e-4: the smooth lower bound on u shifts u by eps^2/(4 u) ~ 3 mm/s)
    assert steer == pytest.approx(limit * math.tanh(expected / limit), rel=1e-4)
    assert steer == pytest.approx(expected, rel=2e-3)  # the smooth limit barely acts here


def test_skill_multiplier_scales_internal_understeer_gradient(car):
    k1 = float(drv.internal_model(car, 1.0).understeer_gradient())
    k15 = float(drv.internal_model(car, 1.5).understeer_gradient())
    assert k15 == pytest.approx(1.5 * k1, rel=1e-12)
    assert k1 == pytest.approx(float(bicycle.understeer_gradient(car)), rel=1e-12)
    im = drv.internal_model(car, 1.0, {"c_front": 0.5})
    assert float(im.c_front) == pytest.approx(0.5 * float(bicycle.axle_cornering_stiffness(car)[0]))
    with pytest.raises(ValueError, match="unknown key"):
        drv.internal_model(car, 1.0, {"inertia": 2.0})
    with pytest.raises(ValueError, match="unknown gain"):
        drv.make_driver(car, gain=1.0)


def test_steering_limit_is_smooth_and_bounded(car):
    d = drv.make_driver(car)
    big = drv.lateral_control(d, -50.0, 0.0, 5.0, 0.0, 0.2)
    assert 0 < float(big) <= float(d.max_steer)
    g = jax.grad(lambda x: drv.lateral_control(d, x, 0.0, 5.0, 0.0, 0.2))(-50.0)
    assert np.isfinite(float(g))


def test_too_slow_opens_throttle_too_fast_brakes(car):
    d = drv.make_driver(car)
    assert float(drv.longitudinal_control(d, 20.0, 18.0)) > 0.5
    assert float(drv.longitudinal_control(d, 20.0, 22.0)) < -0.5
    assert float(drv.longitudinal_control(d, 20.0, 20.0)) == 0.0
    # thesis eq. 3.11: tanh(0.2 e^3)
    assert float(drv.longitudinal_control(d, 21.0, 20.0)) == pytest.approx(math.tanh(0.2))


def test_preview_reads_the_track_ahead(car, circle):
    d = drv.make_driver(car)
    v_ref = jnp.full(circle.n_points, 25.0)
    pv = drv.preview(d, circle, v_ref, jnp.asarray(10.0), jnp.asarray(20.0))
    assert float(pv.distance) == pytest.approx(5.0 + 0.5 * 20.0, abs=1e-3)
    assert float(pv.kappa_target) == pytest.approx(0.01, rel=1e-3)
    assert float(pv.v_target) == pytest.approx(25.0, abs=1e-9)
    # the smooth minimum sees a slow point ahead
    v_ref = v_ref.at[(jnp.arange(circle.n_points) > 20) & (jnp.arange(circle.n_points) < 24)].set(
        15.0
    )
    pv = drv.preview(d, circle, v_ref, jnp.asarray(10.0), jnp.asarray(20.0))
    assert 15.0 <= float(pv.v_target) < 15.5


def test_lateral_control_gradients_match_finite_differences(car):
    d = drv.make_driver(car)

    def f(xi, omega, kp):
        dd = drv.DriverParams(**{**vars(d), "xi": xi, "omega": omega, "kp": kp})
        return drv.lateral_control(dd, 0.4, 0.02, 18.0, 0.15, 0.01)

    jax.test_util.check_grads(f, (1.0, 1.5, 2.0), order=1, modes=("fwd", "rev"))


def test_driver_jits_and_vmaps_over_skill(car):
    skills = jnp.array([1.0, 1.25, 1.5])
    drivers = jax.vmap(lambda s: drv.make_driver(car, skill=s))(skills)
    steer = jax.jit(jax.vmap(lambda dd: drv.lateral_control(dd, 0.0, 0.0, 20.0, 0.2, 0.01)))(
        drivers
    )
    one = [
        float(drv.lateral_control(drv.make_driver(car, skill=s), 0.0, 0.0, 20.0, 0.2, 0.01))
        for s in [1.0, 1.25, 1.5]
    ]
    np.testing.assert_allclose(steer, one, rtol=1e-12)
    assert float(steer[2]) > float(steer[0])  # believes heavier: more understeer, more steer


def test_validate_rejects_out_of_range_gains(car):
    d = drv.make_driver(car, xi=10.0)
    with pytest.raises(ValueError, match="xi"):
        drv.validate(d)
