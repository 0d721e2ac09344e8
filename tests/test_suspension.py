"""Suspension: deflection signs, roll stiffness, static preload, jacking and the fixed point."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffveh.io import presets
from diffveh.model import suspension as S
from diffveh.model import vehicle
from diffveh.numerics.safe import smooth_relu

EPS = 10.0  # [N] wheel-lift smoothing width used below


@pytest.fixture(scope="module")
def car():
    return presets.default_car()


@pytest.fixture(scope="module")
def geom(car):
    return S.corner_geometry(car.suspension, car.mass, car.a, car.b)


def test_corner_positions(car, geom):
    np.testing.assert_allclose(np.asarray(geom.x), [car.a, car.a, -car.b, -car.b])
    tf, tr = float(car.suspension.track_front), float(car.suspension.track_rear)
    np.testing.assert_allclose(np.asarray(geom.y), [tf / 2, -tf / 2, tr / 2, -tr / 2])


def test_deflection_signs(geom):
    # Positive ISO roll: right side down.
    dz = np.asarray(S.corner_deflection(geom, 0.0, 0.01, 0.0))
    assert dz[0] > 0 and dz[2] > 0 and dz[1] < 0 and dz[3] < 0
    # Positive ISO pitch: nose down.
    dz = np.asarray(S.corner_deflection(geom, 0.0, 0.0, 0.01))
    assert dz[0] < 0 and dz[1] < 0 and dz[2] > 0 and dz[3] > 0
    # Heave: all corners rise.
    np.testing.assert_allclose(np.asarray(S.corner_deflection(geom, 0.02, 0.0, 0.0)), 0.02)
    rate = np.asarray(S.corner_deflection_rate(geom, 0.1, 0.2, -0.1))
    np.testing.assert_allclose(rate, np.asarray(S.corner_deflection(geom, 0.1, 0.2, -0.1)))


def test_static_loads_and_preload(car, geom):
    w = np.asarray(S.static_corner_loads(car.mass, car.a, car.b))
    m_g = float(car.mass) * S.GRAVITY_MPS2
    assert w.sum() == pytest.approx(m_g, rel=1e-14)
    assert (w[0] + w[1]) == pytest.approx(m_g * float(car.b / (car.a + car.b)), rel=1e-14)
    f = S.suspension_forces(geom, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, EPS)
    # The smooth wheel-lift clamp returns exactly the static load at rest.
    np.testing.assert_allclose(np.asarray(smooth_relu(f, EPS)), w, rtol=1e-14)


def test_roll_and_pitch_stiffness(car, geom):
    phi = 0.02
    f = S.suspension_forces(geom, 0.0, phi, 0.0, 0.0, 0.0, 0.0, EPS)
    f0 = S.suspension_forces(geom, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, EPS)
    roll_moment = float(jnp.sum(geom.y * (f - f0)))
    susp = car.suspension
    kf, kr = S.axle_roll_stiffness(susp)
    assert roll_moment == pytest.approx(-float(kf + kr) * phi, rel=1e-12)
    sf, _sr = S.spring_roll_stiffness(susp)
    assert float(sf) == pytest.approx(
        0.5 * float(susp.k_spring_front) * float(susp.track_front) ** 2
    )
    # Front-only roll moment = K_f phi (springs plus bar).
    front = float(jnp.sum((geom.y * (f - f0))[:2]))
    assert front == pytest.approx(-float(kf) * phi, rel=1e-12)
    # Heave: the springs push the body down when it rises.
    f_h = S.suspension_forces(geom, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0, EPS)
    assert float(jnp.sum(f_h - f0)) == pytest.approx(-0.01 * float(jnp.sum(geom.k)), rel=1e-12)
    # Dampers oppose the deflection rate.
    f_d = S.suspension_forces(geom, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, EPS)
    np.testing.assert_allclose(np.asarray(f_d - f0), -0.1 * np.asarray(geom.c), rtol=1e-12)


def test_jacking_signs(car, geom):
    # Left turn: positive lateral force at every wheel, the outer (right) ones larger.
    y = jnp.array([1000.0, 2000.0, 800.0, 1600.0])
    jack = np.asarray(S.jacking_forces(geom, y))
    susp = car.suspension
    hf, hr = float(susp.h_rc_front), float(susp.h_rc_rear)
    tf, tr = float(susp.track_front), float(susp.track_rear)
    np.testing.assert_allclose(
        jack,
        [-1000 * hf / (tf / 2), 2000 * hf / (tf / 2), -800 * hr / (tr / 2), 1600 * hr / (tr / 2)],
        rtol=1e-12,
    )
    assert jack.sum() > 0  # the body is lifted
    # Equal forces left and right: the jacking forces cancel, no net lift.
    assert float(jnp.sum(S.jacking_forces(geom, jnp.full(4, 500.0)))) == pytest.approx(
        0.0, abs=1e-9
    )


def test_fixed_point_converges_and_is_consistent(car, geom):
    f_susp = S.suspension_forces(geom, 0.0, 0.03, 0.0, 0.0, 0.0, 0.0, EPS)

    def lateral(fz):  # a load-proportional lateral force, 0.5 g
        return 0.5 * fz

    fz, jack = S.solve_normal_loads(geom, f_susp, lateral, 10, EPS)
    np.testing.assert_allclose(
        np.asarray(S.jacking_forces(geom, lateral(fz))), np.asarray(jack), atol=1e-6
    )
    np.testing.assert_allclose(
        np.asarray(fz), np.asarray(smooth_relu(f_susp + jack, EPS)), rtol=1e-14
    )
    _fz0, jack0 = S.solve_normal_loads(geom, f_susp, lateral, 0, EPS)
    np.testing.assert_allclose(np.asarray(jack0), 0.0)
    no_rc_car = vehicle.replace_fields(car, h_rc_front=jnp.asarray(0.0), h_rc_rear=jnp.asarray(0.0))
    no_rc = S.corner_geometry(no_rc_car.suspension, no_rc_car.mass, no_rc_car.a, no_rc_car.b)
    _fz_n, jack_n = S.solve_normal_loads(no_rc, f_susp, lateral, 10, EPS)
    np.testing.assert_allclose(np.asarray(jack_n), 0.0)


def test_fixed_point_iterates_an_auxiliary_quantity_jointly(geom):
    """With ``aux_init`` the lateral-force function maps ``(fz, aux)`` to ``(forces, aux)``;
    the loads are those of the plain form and the auxiliary has passed through every pass."""
    f_susp = S.suspension_forces(geom, 0.0, 0.03, 0.0, 0.0, 0.0, 0.0, EPS)
    fz, jack = S.solve_normal_loads(geom, f_susp, lambda fz: 0.5 * fz, 10, EPS)
    fz_a, jack_a, passes = S.solve_normal_loads(
        geom, f_susp, lambda fz, n: (0.5 * fz, n + 1.0), 10, EPS, aux_init=jnp.asarray(0.0)
    )
    np.testing.assert_allclose(np.asarray(fz_a), np.asarray(fz), rtol=1e-14)
    np.testing.assert_allclose(np.asarray(jack_a), np.asarray(jack), rtol=1e-14, atol=1e-12)
    assert float(passes) == 10.0


def test_fixed_point_is_a_rolled_loop_and_differentiable(geom):
    f_susp = S.suspension_forces(geom, 0.0, 0.03, 0.0, 0.0, 0.0, 0.0, EPS)

    def total_jack(gain, n):
        return jnp.sum(S.solve_normal_loads(geom, f_susp, lambda fz: gain * fz, n, EPS)[1])

    text = str(jax.make_jaxpr(lambda g: total_jack(g, 10))(0.5))
    text25 = str(jax.make_jaxpr(lambda g: total_jack(g, 25))(0.5))
    assert "length=10" in text and "length=25" in text25
    assert abs(len(text) - len(text25)) < 10  # the body is not repeated
    d_rev = jax.grad(total_jack)(0.5, 10)
    d_fwd = jax.jacfwd(total_jack)(0.5, 10)
    h = 1e-6
    fd = (total_jack(0.5 + h, 10) - total_jack(0.5 - h, 10)) / (2 * h)
    assert float(d_rev) == pytest.approx(float(fd), rel=1e-6)
    assert float(d_fwd) == pytest.approx(float(fd), rel=1e-6)


def test_wheel_lift_is_smooth(geom):
    f_susp = jnp.array([-500.0, 3000.0, -1.0, 2500.0])
    fz = np.asarray(S.normal_loads(f_susp, jnp.zeros(4), EPS))
    assert np.all(fz > 0)
    assert fz[0] < 0.1 and fz[2] == pytest.approx(0.5 * (-1 + np.sqrt(1 + EPS**2)))
    g = jax.grad(lambda f: jnp.sum(S.normal_loads(f, jnp.zeros(4), EPS)))(f_susp)
    assert np.all(np.isfinite(np.asarray(g))) and float(g[0]) < 1e-3 and float(g[1]) > 0.999
