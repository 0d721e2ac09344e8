"""Powertrain and brakes: engine map, gear choice (hard and smooth), torque split, bias."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffveh import powertrain as pt
from diffveh import presets

RPM = pt.RPM_TO_RAD_S


@pytest.fixture(scope="module")
def car():
    return presets.default_car()


def test_engine_map_interpolates_the_chrono_sedan_points(car):
    assert float(pt.engine_torque(car, 3000 * RPM)) == pytest.approx(370.0)
    assert float(pt.engine_torque(car, 1500 * RPM)) == pytest.approx(355.2)
    assert float(pt.engine_torque(car, 5100 * RPM)) == pytest.approx(0.5 * (353.3 + 339.7))
    # Slipping clutch below 1000 rpm: the engine is held at 1000 rpm.
    assert float(pt.engine_torque(car, 0.0)) == pytest.approx(236.8)
    # Rev limiter above 6500 rpm.
    assert float(pt.engine_torque(car, 6600 * RPM)) == 0.0
    assert float(pt.engine_torque(car, 6500 * RPM)) == pytest.approx(244.6)


def test_gear_choice_by_speed(car):
    tops = np.asarray(pt.gear_top_speeds(car))
    assert np.all(np.diff(tops) > 0)
    # Top of first gear: 6000 rpm / (3.774 * 5.0) * 0.344 m = 11.45 m/s.
    assert tops[0] == pytest.approx(6000 * float(RPM) * 0.344 / (5.0 / 0.265), rel=1e-12)
    assert int(pt.select_gear(car, 0.0)) == 0
    assert int(pt.select_gear(car, tops[0] - 0.01)) == 0
    assert int(pt.select_gear(car, tops[0] + 0.01)) == 1
    assert int(pt.select_gear(car, 30.0)) == 2
    assert int(pt.select_gear(car, 500.0)) == len(tops) - 1
    np.testing.assert_array_equal(np.asarray(pt.select_gear(car, jnp.array([5.0, 30.0]))), [0, 2])


def test_smooth_gear_weights(car):
    tops = np.asarray(pt.gear_top_speeds(car))
    for speed in (3.0, 16.0, 27.0, 70.0):
        w = np.asarray(pt.smooth_gear_weights(car, speed))
        assert w.sum() == pytest.approx(1.0, rel=1e-12)
        hard = int(pt.select_gear(car, speed))
        assert w[hard] > 0.99, (speed, w)
    at_shift = np.asarray(pt.smooth_gear_weights(car, tops[1]))
    assert at_shift[1] == pytest.approx(0.5, abs=5e-3)  # hyperbolic tails of smooth_relu
    assert at_shift[2] == pytest.approx(0.5, abs=5e-3)
    dw = jax.jacfwd(lambda u: pt.smooth_gear_weights(car, u))(tops[1])
    assert np.all(np.isfinite(np.asarray(dw))) and float(dw[2]) > 0


def test_drive_torque_split_and_size(car):
    speed = 20.0
    omega = jnp.full(4, speed / float(car.wheel_radius))
    tau = np.asarray(pt.drive_torques(car, 1.0, omega, speed))
    assert tau[0] == 0.0 and tau[1] == 0.0  # rear-wheel drive
    assert tau[2] == pytest.approx(tau[3])
    gear = int(pt.select_gear(car, speed))
    ratio = float(car.gear_ratios[gear] * car.final_drive)
    engine = float(pt.engine_torque(car, speed / float(car.wheel_radius) * ratio))
    assert tau.sum() == pytest.approx(engine * ratio * 0.9, rel=1e-12)
    half = np.asarray(pt.drive_torques(car, 0.5, omega, speed))
    np.testing.assert_allclose(half, 0.5 * tau)
    awd = dataclasses.replace(car, drive_front_share=jnp.asarray(0.5))
    tau_awd = np.asarray(pt.drive_torques(awd, 1.0, omega, speed))
    np.testing.assert_allclose(tau_awd, np.full(4, tau.sum() / 4))
    # Smooth gear choice: the same several widths away from the shift speeds (11.4, 21.1 m/s),
    # and differentiable in speed.
    omega16 = jnp.full(4, 16.0 / float(car.wheel_radius))
    np.testing.assert_allclose(
        np.asarray(pt.drive_torques(car, 1.0, omega16, 16.0, smooth=True)),
        np.asarray(pt.drive_torques(car, 1.0, omega16, 16.0)),
        rtol=1e-3,
    )
    g = jax.grad(lambda u: pt.drive_torques(car, 1.0, jnp.full(4, u / 0.344), u, True).sum())
    assert np.isfinite(float(g(20.0)))


def test_brake_torque_bias(car):
    tau = np.asarray(pt.brake_torques(car, 0.8))
    assert tau.sum() == pytest.approx(0.8 * float(car.brake_torque_max))
    assert (tau[0] + tau[1]) / tau.sum() == pytest.approx(float(car.brake_bias_front))
    assert tau[0] == tau[1] and tau[2] == tau[3]
    assert np.asarray(pt.brake_torques(car, 1.5)).sum() == pytest.approx(5000.0)  # clipped
    assert np.asarray(pt.brake_torques(car, -1.0)).sum() == 0.0


def test_pedal_mapping(car):
    omega = jnp.full(4, 20.0 / 0.344)
    drive, brake = pt.pedal_torques(car, 0.4, omega, 20.0)
    assert float(brake.sum()) == 0.0 and float(drive.sum()) > 0.0
    drive, brake = pt.pedal_torques(car, -0.4, omega, 20.0)
    assert float(drive.sum()) == 0.0
    assert float(brake.sum()) == pytest.approx(0.4 * 5000.0)
    # Smooth version: close to the hard one away from zero pedal.
    d_s, b_s = pt.pedal_torques(car, -0.4, omega, 20.0, smooth=True)
    assert float(b_s.sum()) == pytest.approx(2000.0, rel=1e-3)
    assert float(d_s.sum()) < 1.0


def test_explicit_gear(car):
    omega = jnp.full(4, 20.0 / float(car.wheel_radius))
    per_gear = np.asarray(pt.wheel_torque_per_gear(car, omega))
    for g in range(len(per_gear)):
        tau = np.asarray(pt.drive_torques(car, 1.0, omega, 20.0, gear=g))
        assert tau.sum() == pytest.approx(per_gear[g])
    # First gear at 20 m/s is past the rev limit: no torque.
    assert per_gear[0] == 0.0 and per_gear[1] > per_gear[2] > 0
    drive, _ = pt.pedal_torques(car, 1.0, omega, 20.0, gear=2)
    assert float(drive.sum()) == pytest.approx(per_gear[2])
