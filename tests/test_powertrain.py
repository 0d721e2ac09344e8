"""Powertrain and brakes: engine map, gear choice (hard and smooth), torque split, bias, pedal.

The smoothness of the map, the soft rev limiter and the pedal blend are tested in
``tests/test_smoothness.py``.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffveh.io import presets
from diffveh.model import brakes, pedals
from diffveh.model import powertrain as pt

RPM = pt.RPM_TO_RAD_S


@pytest.fixture(scope="module")
def car():
    return presets.default_car()


@pytest.fixture(scope="module")
def ptp(car):
    return car.powertrain


@pytest.fixture(scope="module")
def radius(car):
    return float(car.wheels.wheel_radius)


def test_engine_map_interpolates_the_chrono_sedan_points(ptp):
    # exact at the map points (away from the clutch blend and the rev limiter band)
    assert float(pt.engine_torque(ptp, 3000 * RPM)) == pytest.approx(370.0, rel=1e-12)
    assert float(pt.engine_torque(ptp, 1500 * RPM)) == pytest.approx(355.2, rel=1e-12)
    assert float(pt.engine_torque(ptp, 5200 * RPM)) == pytest.approx(339.7, rel=1e-12)
    assert float(pt.engine_torque(ptp, 6500 * RPM)) == pytest.approx(244.6, rel=1e-12)
    # between two points: between their values (monotone interpolant, no overshoot)
    mid = float(pt.engine_torque(ptp, 5100 * RPM))
    assert 339.7 < mid < 353.3
    # slipping clutch below 1000 rpm: the engine is held at 1000 rpm (exactly, below the
    # 50 rpm blend around it)
    assert float(pt.engine_torque(ptp, 0.0)) == pytest.approx(236.8, rel=1e-12)
    assert float(pt.engine_torque(ptp, 900 * RPM)) == pytest.approx(236.8, rel=1e-12)
    # soft rev limiter: faded to 0 over 6500 .. 6750 rpm
    assert 0.0 < float(pt.engine_torque(ptp, 6600 * RPM)) < 244.6
    assert float(pt.engine_torque(ptp, 6750 * RPM)) == 0.0
    assert float(pt.engine_torque(ptp, 8000 * RPM)) == 0.0


def test_engine_map_matches_scipy_pchip(ptp):
    interp = pytest.importorskip("scipy.interpolate")
    xs, ys = np.asarray(ptp.engine_speeds), np.asarray(ptp.engine_torques)
    q = np.linspace(1100 * RPM, xs[-1], 2001)  # above the clutch blend, below the limiter
    ref = interp.PchipInterpolator(xs, ys)(q)
    np.testing.assert_allclose(np.asarray(pt.engine_torque(ptp, q)), ref, rtol=1e-12)
    np.testing.assert_allclose(
        np.asarray(pt.pchip_slopes(xs, ys)),
        interp.PchipInterpolator(xs, ys).derivative()(xs),
        rtol=1e-10,
        atol=1e-12,
    )


def test_gear_choice_by_speed(ptp, radius):
    tops = np.asarray(pt.gear_top_speeds(ptp, radius))
    assert np.all(np.diff(tops) > 0)
    # Top of first gear: 6000 rpm / (3.774 * 5.0) * 0.344 m = 11.45 m/s.
    assert tops[0] == pytest.approx(6000 * float(RPM) * 0.344 / (5.0 / 0.265), rel=1e-12)
    assert int(pt.select_gear(ptp, radius, 0.0)) == 0
    assert int(pt.select_gear(ptp, radius, tops[0] - 0.01)) == 0
    assert int(pt.select_gear(ptp, radius, tops[0] + 0.01)) == 1
    assert int(pt.select_gear(ptp, radius, 30.0)) == 2
    assert int(pt.select_gear(ptp, radius, 500.0)) == len(tops) - 1
    np.testing.assert_array_equal(
        np.asarray(pt.select_gear(ptp, radius, jnp.array([5.0, 30.0]))), [0, 2]
    )


def test_smooth_gear_weights(ptp, radius):
    tops = np.asarray(pt.gear_top_speeds(ptp, radius))
    for speed in (3.0, 16.0, 27.0, 70.0):
        w = np.asarray(pt.smooth_gear_weights(ptp, radius, speed))
        assert w.sum() == pytest.approx(1.0, rel=1e-12)
        hard = int(pt.select_gear(ptp, radius, speed))
        assert w[hard] > 0.99, (speed, w)
    at_shift = np.asarray(pt.smooth_gear_weights(ptp, radius, tops[1]))
    assert at_shift[1] == pytest.approx(0.5, abs=5e-3)  # hyperbolic tails of smooth_relu
    assert at_shift[2] == pytest.approx(0.5, abs=5e-3)
    dw = jax.jacfwd(lambda u: pt.smooth_gear_weights(ptp, radius, u))(tops[1])
    assert np.all(np.isfinite(np.asarray(dw))) and float(dw[2]) > 0


def test_drive_torque_split_and_size(ptp, radius):
    speed = 20.0
    omega = jnp.full(4, speed / radius)
    tau = np.asarray(pt.drive_torques(ptp, radius, 1.0, omega, speed))
    assert tau[0] == 0.0 and tau[1] == 0.0  # rear-wheel drive
    assert tau[2] == pytest.approx(tau[3])
    gear = int(pt.select_gear(ptp, radius, speed))
    ratio = float(ptp.gear_ratios[gear] * ptp.final_drive)
    engine = float(pt.engine_torque(ptp, speed / radius * ratio))
    assert tau.sum() == pytest.approx(engine * ratio * 0.9, rel=1e-12)
    half = np.asarray(pt.drive_torques(ptp, radius, 0.5, omega, speed))
    np.testing.assert_allclose(half, 0.5 * tau)
    awd = dataclasses.replace(ptp, drive_front_share=jnp.asarray(0.5))
    tau_awd = np.asarray(pt.drive_torques(awd, radius, 1.0, omega, speed))
    np.testing.assert_allclose(tau_awd, np.full(4, tau.sum() / 4))
    # Smooth gear choice: the same several widths away from the shift speeds (11.4, 21.1 m/s),
    # and differentiable in speed.
    omega16 = jnp.full(4, 16.0 / radius)
    np.testing.assert_allclose(
        np.asarray(pt.drive_torques(ptp, radius, 1.0, omega16, 16.0, smooth=True)),
        np.asarray(pt.drive_torques(ptp, radius, 1.0, omega16, 16.0)),
        rtol=1e-3,
    )

    def total(u):
        return pt.drive_torques(ptp, radius, 1.0, jnp.full(4, u / radius), u, True).sum()

    assert np.isfinite(float(jax.grad(total)(20.0)))


def test_brake_torque_bias(car):
    bp = car.brakes
    tau = np.asarray(brakes.brake_torques(bp, 0.8))
    assert tau.sum() == pytest.approx(0.8 * float(bp.brake_torque_max))
    assert (tau[0] + tau[1]) / tau.sum() == pytest.approx(float(bp.brake_bias_front))
    assert tau[0] == tau[1] and tau[2] == tau[3]
    assert np.asarray(brakes.brake_torques(bp, 1.5)).sum() == pytest.approx(5000.0)  # clipped
    assert np.asarray(brakes.brake_torques(bp, -1.0)).sum() == 0.0


def test_pedal_mapping(car):
    omega = jnp.full(4, 20.0 / 0.344)
    drive, brake = pedals.pedal_torques(car, 0.4, omega, 20.0)
    assert float(brake.sum()) == 0.0 and float(drive.sum()) > 0.0
    drive, brake = pedals.pedal_torques(car, -0.4, omega, 20.0)
    assert float(drive.sum()) == 0.0
    assert float(brake.sum()) == pytest.approx(0.4 * 5000.0)
    # Smooth version: outside the pedal blend (|t| >= PEDAL_BLEND) the split is exact (the
    # gear choice is the smooth one: compare with the smooth-gear drive torque).
    d_s, b_s = pedals.pedal_torques(car, -0.4, omega, 20.0, smooth=True)
    assert float(b_s.sum()) == pytest.approx(2000.0, rel=1e-12)
    assert float(d_s.sum()) == 0.0  # never throttle and brake at once
    d_s, b_s = pedals.pedal_torques(car, 0.4, omega, 20.0, smooth=True)
    r = car.wheels.wheel_radius
    d_ref = pt.drive_torques(car.powertrain, r, 0.4, omega, 20.0, smooth=True)
    assert float(b_s.sum()) == 0.0
    np.testing.assert_allclose(np.asarray(d_s), np.asarray(d_ref), rtol=1e-12)


def test_explicit_gear(car, ptp, radius):
    omega = jnp.full(4, 20.0 / radius)
    per_gear = np.asarray(pt.wheel_torque_per_gear(ptp, omega))
    for g in range(len(per_gear)):
        tau = np.asarray(pt.drive_torques(ptp, radius, 1.0, omega, 20.0, gear=g))
        assert tau.sum() == pytest.approx(per_gear[g])
    # First gear at 20 m/s is past the rev limit (and its soft-cut band): no torque.
    assert per_gear[0] == 0.0 and per_gear[1] > per_gear[2] > 0
    drive, _ = pedals.pedal_torques(car, 1.0, omega, 20.0, gear=2)
    assert float(drive.sum()) == pytest.approx(per_gear[2])
