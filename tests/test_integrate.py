"""Integrators: exactness on simple systems, pytree states, measured convergence order on the
vehicle model, and the accuracy of the default step."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffveh.io import presets
from diffveh.model import equilibrium, pedals
from diffveh.model import vehicle as V
from diffveh.numerics import integrate


def test_scalar_decay_matches_exponential():
    for method, tol in (("rk4", 1e-9), ("heun", 1e-4), ("euler", 5e-3)):
        y, ys = integrate.integrate(lambda y, t: -y, jnp.array(1.0), 0.01, 100, method)
        assert float(y) == pytest.approx(np.exp(-1.0), abs=tol), method
        assert ys.shape == (100,)
        assert float(ys[-1]) == float(y)


@pytest.mark.parametrize("method, expected", [("rk4", 4), ("heun", 2), ("euler", 1)])
def test_measured_convergence_order_on_the_harmonic_oscillator(method, expected):
    """x'' = -x from (1, 0) over 2 s, exact (cos t, -sin t): halving dt three times, log2 of
    the successive error ratios is the method's order within 0.1 (the vehicle's own check,
    below, is in the ci tier)."""

    def rhs(y, t):
        return jnp.stack([y[1], -y[0]])

    errors = []
    for k in range(4):
        n = 40 * 2**k
        y, _ = integrate.integrate(rhs, jnp.array([1.0, 0.0]), 2.0 / n, n, method)
        errors.append(float(jnp.max(jnp.abs(y - jnp.array([np.cos(2.0), -np.sin(2.0)])))))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - expected) < 0.1), (errors, orders)


def test_time_argument_and_observe():
    # dy/dt = cos t from 0 to pi/2: y = sin t; RK4 integrates it (a quadrature) very exactly.
    y, obs = integrate.integrate(
        lambda y, t: jnp.cos(t), jnp.array(0.0), np.pi / 200, 100, "rk4", observe=lambda y, t: t
    )
    assert float(y) == pytest.approx(1.0, abs=1e-10)
    assert float(obs[-1]) == pytest.approx(np.pi / 2, rel=1e-12)
    assert float(obs[0]) == pytest.approx(np.pi / 200, rel=1e-12)


def test_any_pytree_state_and_jit_grad():
    """A dict-of-tuple state (harmonic oscillator); jit, and gradient w.r.t. the frequency."""

    def run(omega):
        def f(y, t):
            x, v = y["xv"]
            return {"xv": (v, -(omega**2) * x), "t": jnp.ones_like(y["t"])}

        y0 = {"xv": (jnp.array(1.0), jnp.array(0.0)), "t": jnp.array(0.0)}
        y, _ = integrate.integrate(f, y0, 0.001, 1000, "rk4")
        return y

    y = jax.jit(run)(2.0)
    assert float(y["xv"][0]) == pytest.approx(np.cos(2.0), abs=1e-10)
    assert float(y["t"]) == pytest.approx(1.0, rel=1e-12)
    grad = jax.grad(lambda w: run(w)["xv"][0])(2.0)
    assert float(grad) == pytest.approx(-np.sin(2.0) * 1.0, abs=1e-8)  # d cos(w t)/dw


def test_bad_method_and_config():
    with pytest.raises(ValueError, match="unknown integrator"):
        integrate.step(lambda y, t: y, jnp.array(1.0), 0.0, 0.1, "rk45")
    with pytest.raises(ValueError, match="positive step"):
        integrate.IntegratorConfig(dt=0.0)
    assert integrate.order("rk4") == 4 and integrate.order("heun") == 2


# --------------------------------------------------------------------------------------------
# The vehicle model
# --------------------------------------------------------------------------------------------

_CAR = presets.default_car()


def _manoeuvre(amplitude, frequency, torque):
    """Sinusoidal steer at constant rear drive torque from 20 m/s straight running."""

    def rhs(y, t):
        steer = amplitude * jnp.sin(2 * jnp.pi * frequency * t)
        c = V.Controls.straight(steer, drive_torque=jnp.array([0.0, 0.0, torque, torque]))
        return V.derivatives(y, c, _CAR)

    return rhs


_SMOOTH = _manoeuvre(0.03, 0.5, 150.0)
_TEN_S = _manoeuvre(0.04, 0.3, 200.0)


@functools.partial(jax.jit, static_argnames=("rhs", "method"))
def _run(rhs, dt, n, method):
    """n fixed steps; n is traced (fori_loop -> while) so that each method compiles once."""
    y0 = equilibrium.static_state(_CAR, 20.0)
    return jax.lax.fori_loop(0, n, lambda k, y: integrate.step(rhs, y, k * dt, dt, method), y0)


def _vec(y):
    return np.concatenate([np.ravel(np.asarray(x)) for x in jax.tree_util.tree_leaves(y)])


@pytest.fixture(scope="module")
def reference():
    """RK4 at T/32000 for the 1 s manoeuvre."""
    return _vec(_run(_SMOOTH, 1.0 / 32000, 32000, "rk4"))


@pytest.mark.slow  # three integrator programs of the 10-DOF car and a 32 000-step reference
@pytest.mark.parametrize(
    "method, dt0, expected",
    [("rk4", 2e-3, 4), ("heun", 1e-3, 2), ("euler", 1e-3, 1)],
)
def test_measured_convergence_order_on_the_vehicle(reference, method, dt0, expected):
    """Halve dt three times; log2 of successive error ratios within +-0.5 of the order.

    Error: max over the state of |y - y_ref| / (|y_ref| + 1) after 1 s of a sinusoidal-steer
    manoeuvre at 20 m/s (RK4 reference at 1/32 ms). RK4 starts at 2 ms: at 1/8 ms its error
    (1e-13) is still well above the reference's and round-off."""
    errors = []
    for k in range(4):
        dt = dt0 / 2**k
        y = _vec(_run(_SMOOTH, dt, round(1.0 / dt), method))
        errors.append(np.max(np.abs(y - reference) / (np.abs(reference) + 1.0)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - expected) < 0.5), (errors, orders)


@pytest.mark.slow
def test_default_step_is_converged_on_a_ten_second_manoeuvre():
    """Halving the default step (RK4, 1 ms) changes the final state of a 10 s sinusoidal-steer
    manoeuvre by < 1e-6 m in position, < 1e-8 m/s in speed and < 1e-9 rad in the angles
    (measured with relaxed tyre slips: 2e-11 m, 4e-12 m/s, 1e-13 rad). The cheap scheme
    (Heun) at 2 ms stays within 1e-3 m (measured 3e-5 m) of it."""
    cfg = integrate.REFERENCE_CONFIG
    assert cfg.method == "rk4" and cfg.dt == pytest.approx(1e-3)
    n = round(10.0 / cfg.dt)
    y1 = _run(_TEN_S, cfg.dt, n, cfg.method)
    y2 = _run(_TEN_S, cfg.dt / 2, 2 * n, cfg.method)
    assert float(y1.x) > 150.0 and abs(float(y1.y)) > 5.0  # the car did go somewhere
    assert np.hypot(float(y1.x - y2.x), float(y1.y - y2.y)) < 1e-6
    assert abs(float(y1.u - y2.u)) < 1e-8 and abs(float(y1.v - y2.v)) < 1e-8
    for name in ("psi", "phi", "theta"):
        assert abs(float(getattr(y1, name) - getattr(y2, name))) < 1e-9, name
    y_heun = _run(_TEN_S, 2e-3, n // 2, "heun")
    assert np.hypot(float(y_heun.x - y2.x), float(y_heun.y - y2.y)) < 1e-3


def _launch(y, t):
    """Standing start at 30 % throttle through the powertrain (gear by speed)."""
    c = pedals.controls_from_pedals(_CAR, y, 0.0, 0.3)
    return V.derivatives(y, c, _CAR)


@functools.partial(jax.jit, static_argnames=("method",))
def _run_from_rest(dt, n, method):
    y0 = equilibrium.static_state(_CAR, 0.0)
    return jax.lax.fori_loop(0, n, lambda k, y: integrate.step(_launch, y, k * dt, dt, method), y0)


@pytest.mark.slow
def test_standing_start_stays_finite_and_converges():
    """From standstill: with the relaxed slip ratio (diffveh.model.wheel) the wheel-spin mode at
    rest
    is bounded by sqrt(C R^2 / (sigma I_w)) ~ 180 1/s for a rear wheel (C ~ 1.1e5 N at the
    static load, sigma = 0.25 m, I_w = 1.7 kg m^2), |lambda dt| ~ 0.2 at 1 ms, well inside
    RK4's stability limit (the old kinematic slip, regularised at 1 m/s, made it ~ -9500
    1/s). The run stays finite and after 3 s the speed agrees with a 0.2 ms run to 0.01 %."""
    fine = _run_from_rest(2e-4, 15000, "rk4")
    default = _run_from_rest(1e-3, 3000, "rk4")
    for y in (fine, default):
        assert np.all(np.isfinite(_vec(y)))
    assert float(fine.u) > 8.0
    assert float(default.u) == pytest.approx(float(fine.u), rel=1e-4)
    wheel_speed = float(default.omega[2]) * float(_CAR.wheels.wheel_radius)
    assert abs(wheel_speed - float(default.u)) < 0.5  # driven wheel not spinning away
