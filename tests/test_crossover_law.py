"""The crossover law: gains designed from the driver's internal model (docs/driver.md, "The
crossover law"). The design is checked against the single-track model written here
independently, as state-space matrices evaluated with complex arithmetic in NumPy."""

import dataclasses

import jax
import jax.numpy as jnp
import jax.test_util
import numpy as np
import pytest

import diffveh
from diffveh.driving import driver as drv

#: The design and its schedule, compiled once for the file (eager, the root searches run op
#: by op).
design = jax.jit(drv.crossover_gains)
schedule = jax.jit(drv.with_gain_schedule)


@pytest.fixture(scope="module")
def car():
    return diffveh.get_preset("default")


def _model(car, profile="expert", **kw):
    d = diffveh.make_driver(car, profile=profile, law="crossover", **kw)
    return d, drv.internal_model(car, d.multipliers)


def _plant(im, u, w):
    """(a_y / delta, r / delta) of the single-track model at s = jw (state: v, r)."""
    m, iz, a, b = im.mass, im.yaw_inertia, im.a, im.b
    cf, cr = im.c_front, im.c_rear
    A = np.array(
        [
            [-(cf + cr) / (m * u), -(a * cf - b * cr) / (m * u) - u],
            [-(a * cf - b * cr) / (iz * u), -(a * a * cf + b * b * cr) / (iz * u)],
        ]
    )
    B = np.array([cf / m, a * cf / iz])
    x = np.linalg.solve(1j * w * np.eye(2) - A, B)  # (v, r) per unit steer
    a_y = 1j * w * x[0] + u * x[1]
    return a_y, x[1]


def _floats(im):
    return dataclasses.replace(
        im, **{f.name: float(getattr(im, f.name)) for f in dataclasses.fields(im)
               if f.name != "schedule"}
    )  # fmt: skip


@pytest.mark.parametrize("u", [15.0, 30.0, 45.0])
def test_vehicle_delay_is_the_low_frequency_phase_slope(car, u):
    _, im = _model(car)
    im = _floats(im)
    w = 1e-4
    a_y, _ = _plant(im, u, w)
    delay = -np.angle(a_y) / w
    assert delay > 0.05  # the car's lateral response lags at these speeds
    # the smooth floor at 0 adds < 4e-6 s
    assert float(drv.vehicle_delay(im, u)) == pytest.approx(delay, rel=1e-4)


@pytest.mark.parametrize("profile, u", [("expert", 25.0), ("average", 30.0), ("novice", 20.0)])
def test_both_loops_keep_the_crossover_models_margins(car, profile, u):
    """At the designed gains the curvature loop, built here from the state-space model, the
    delay and the two lags, keeps the phase margin and the gain margin pi / (pi - 2 pm) (2 at
    45 deg, the crossover model's own), the gain margin binding at these speeds; the offset
    loop through it has |L| = 1 and the phase margin."""
    d, im = _model(car, profile)
    im = _floats(im)
    g = design(d, im, u)
    pm, xi = float(d.phase_margin), float(d.xi)
    tau, lag, t_s = float(d.reaction_delay_s), float(d.steer_lag_s), im.relaxation_length / u
    lb = im.a + im.b + float(im.understeer_gradient()) * u * u
    kp, omega = float(g.kp), float(g.omega)
    assert kp < float(d.kp) - 0.5 and omega < float(d.omega) - 0.5  # not at the ceilings

    def act(w):
        return np.exp(-1j * w * tau) / ((1 + 1j * w * lag) * (1 + 1j * w * t_s))

    def inner(w):
        return kp * act(w) * _plant(im, u, w)[1] / u

    # the phase of the curvature loop falls through -pi once: its phase crossover
    w = np.exp(np.linspace(-3.0, 5.0, 20001))
    phase = np.unwrap(np.angle([inner(x) for x in w]))
    i = int(np.argmax(phase < -np.pi))
    assert i > 0 and np.all(phase[i:] < -np.pi)
    w180 = float(np.exp(np.interp(-np.pi, phase[i : i - 2 : -1], np.log(w[i : i - 2 : -1]))))
    gm = np.pi / (np.pi - 2.0 * pm)
    assert 1.0 / abs(inner(w180)) == pytest.approx(gm, rel=1e-3)  # the gain margin binds
    # ... so the gain crossover comes earlier, with more than the phase margin
    j = int(np.argmax(np.abs([inner(x) for x in w]) < 1.0))
    assert phase[j] > -np.pi + pm + 0.05
    # the phase-margin gain the design turned down: higher, crossing at omega_i
    wi = float(g.omega_i)
    li = act(wi) * _plant(im, u, wi)[1] / u
    assert np.angle(li) == pytest.approx(-np.pi + pm, abs=2e-5)
    assert 1.0 / abs(li) > 1.2 * kp

    wc = float(g.omega_c)
    a_y, r = _plant(im, u, wc)
    inner = kp * act(wc) * r / u
    h = act(wc) * a_y / u**2 * (lb + kp) / (1 + inner)
    lo = (omega**2 + 2j * xi * omega * wc) / (1j * wc) ** 2 * h
    assert abs(lo) == pytest.approx(1.0, rel=5e-4)  # omega's smooth ceiling: 2e-4
    # the smooth ceiling of omega moves it by < 2e-4 of its value
    assert np.angle(lo) == pytest.approx(-np.pi + pm, abs=1e-4)


def test_more_delay_gives_lower_gains(car):
    """The crossover model's adaptation: a slower driver closes both loops slower."""
    gains = []
    for delay in (0.05, 0.1, 0.2, 0.3):
        d, im = _model(car, reaction_delay_s=delay)
        g = design(d, im, 30.0)
        gains.append((float(g.omega_c), float(g.omega), float(g.kp)))
    gains = np.array(gains)
    assert np.all(np.diff(gains, axis=0) < 0), gains


def test_a_wrong_belief_changes_the_design(car):
    """The design follows the car the driver believes in: a heavier believed car is slower
    to answer, so the driver closes its loops slower."""
    d, im = _model(car)
    d2, im2 = _model(car, skill=1.5)
    g, g2 = design(d, im, 30.0), design(d2, im2, 30.0)
    assert float(g2.omega_c) < float(g.omega_c)
    assert float(drv.vehicle_delay(im2, 30.0)) > float(drv.vehicle_delay(im, 30.0))


def test_schedule_is_the_design_at_its_speeds_and_interpolates_between(car):
    d, im = _model(car)
    model = schedule(d, im)
    read = jax.jit(drv.scheduled_gains)
    for k in (5, 12, 20):
        u = drv.SCHEDULE_SPEEDS[k]
        g = design(d, im, u)
        om, kp = read(d, model, u)
        assert float(om) == pytest.approx(float(g.omega), rel=1e-9)
        assert float(kp) == pytest.approx(float(g.kp), rel=1e-9)
    # between two speeds: within 3 % of the design there
    u = 0.5 * (drv.SCHEDULE_SPEEDS[12] + drv.SCHEDULE_SPEEDS[13])
    g = design(d, im, u)
    om, kp = read(d, model, u)
    assert float(om) == pytest.approx(float(g.omega), rel=0.03)
    assert float(kp) == pytest.approx(float(g.kp), rel=0.03)
    # other laws carry no schedule
    h = diffveh.make_driver(car, profile="expert")
    assert drv.with_gain_schedule(h, im).schedule is None


@pytest.mark.slow
def test_design_gradients_match_finite_differences(car):
    """d(omega, kp)/d(delay, lag, believed mass) through both root searches (the implicit
    Newton step): forward and reverse mode against central differences (compiled: eager,
    the bisections run op by op)."""
    d, im0 = _model(car)
    im0 = _floats(im0)

    def gains(x):
        dd = dataclasses.replace(d, reaction_delay_s=x[0], steer_lag_s=x[1])
        # a believed-mass multiplier x[2]: the believed mass and yaw inertia scale with it
        im = dataclasses.replace(im0, mass=im0.mass * x[2], yaw_inertia=im0.yaw_inertia * x[2])
        g = drv.crossover_gains(dd, im, 27.0)
        return jnp.stack([g.omega, g.kp])

    x0 = jnp.array([0.1, 0.05, 1.1])  # (the internal model is not differentiated here)
    fwd = np.asarray(jax.jit(jax.jacfwd(gains))(x0))
    rev = np.asarray(jax.jit(jax.jacrev(gains))(x0))
    np.testing.assert_allclose(fwd, rev, rtol=1e-10, atol=1e-12)
    f, h = jax.jit(gains), 1e-6
    for i in range(3):
        e = jnp.zeros(3).at[i].set(h)
        fd = (np.asarray(f(x0 + e)) - np.asarray(f(x0 - e))) / (2 * h)
        np.testing.assert_allclose(fwd[:, i], fd, rtol=1e-5, atol=1e-8)
    assert np.all(fwd[:, 0] < 0)  # more delay: lower gains


def test_crossover_law_steers_back_to_the_line_and_jits(car):
    d, im = _model(car)
    model = schedule(d, im)
    f = jax.jit(lambda n: drv.lateral_control(d, model, n, 0.0, 25.0, 0.0, 0.0))
    assert float(f(1.0)) < 0 < float(f(-1.0))
