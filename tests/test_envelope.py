"""The g-g-v envelope and the QSS speed profile: hand calculations, the 10-DOF model's steady
state, the profile's consistency with the envelope, gradients, jit/vmap, command line."""

import json
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffveh
from diffveh import cli
from diffveh.driving import speed_profile as sp
from diffveh.io import presets
from diffveh.model import balance, envelope, equilibrium, pedals, suspension, tire, vehicle, wheel
from diffveh.sim import steady_state

G = suspension.GRAVITY_MPS2
SMALL = envelope.EnvelopeConfig(n_speeds=4, n_fractions=3, v_max=60.0)


@pytest.fixture(scope="module")
def car():
    return presets.default_car()


@pytest.fixture(scope="module")
def env(car):
    return envelope.cached_envelope(car)


@pytest.fixture(scope="module")
def windsor():
    return diffveh.load_track("windsor_f463")[0]


#: the tyre's peak forces, jitted once: the hand calculations below call it in 80-step
#: bisections (eager dispatch of each call would cost seconds)
_peak_forces = jax.jit(tire.peak_forces)


def _resistance(car, v):
    r = car.resistance
    drag = 0.5 * float(r.air_density) * float(r.drag_area) * v * v
    return drag + float(r.rolling_resistance) * float(car.mass) * G


def _bisect(f, lo, hi, n=80):
    """Largest x with f(x) >= 0 for a decreasing f (numpy, independent of the library)."""
    for _ in range(n):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if f(mid) >= 0 else (lo, mid)
    return 0.5 * (lo + hi)


def test_lateral_limit_equals_the_hand_calculation_at_low_speed(car, env):
    """Textbook steady-state load transfer (Milliken & Milliken 1995, ch. 18: elastic part by
    roll stiffness, geometric part through the roll centres), each tyre's peak side force at
    its load, and the drive force that holds the speed against the side forces' drag (``Y
    tan(alpha)``, here at the peak slip angle: an upper bound, the envelope uses the slip
    angle the axle needs): the limiting axle's capacity equals its share m a_y b / L."""
    tp = wheel.axle_tire(car.wheels)
    s = car.suspension
    kf, kr = suspension.axle_roll_stiffness(s)
    length = car.a + car.b
    share = np.array([kf, kr]) / (kf + kr)
    h_rc = np.array([s.h_rc_front, s.h_rc_rear])
    track = np.array([s.track_front, s.track_rear])
    v = float(env.speeds[0])

    static = np.array([car.mass * G * car.b, car.mass * G * car.a]) / length
    alpha = np.asarray(tire.peak_slips(tp, jnp.asarray(np.repeat(static / 2, 2)))[1])[::2]

    def margin(ay, with_drag):
        y = car.mass * ay * np.array([car.b, car.a]) / length
        x = _resistance(car, v) + (np.sum(y * np.tan(alpha)) if with_drag else 0.0)
        axle = static + np.array([-1.0, 1.0]) * car.h_cg * x / length
        moment = np.sum((car.h_cg - h_rc) * y)
        transfer = (share * moment + h_rc * y) / track
        fz = np.array([0.5 * axle - transfer, 0.5 * axle + transfer]).T.ravel()
        fx_peak, fy_peak = (np.asarray(f) for f in _peak_forces(tp, jnp.asarray(fz)))
        fx = np.array([0.0, 0.0, x, x]) * fz / np.repeat(axle, 2)  # rear drive, by load
        lateral = fy_peak * np.sqrt(np.clip(1.0 - (fx / fx_peak) ** 2, 0.0, None))
        capacity = np.array([lateral[0] + lateral[1], lateral[2] + lateral[3]])
        return np.min(capacity - y)

    no_drag = _bisect(lambda ay: margin(ay, False), 0.0, 20.0)
    drag_at_peak = _bisect(lambda ay: margin(ay, True), 0.0, 20.0)
    got = float(env.max_lateral[0])
    # 9.07 <= 9.28 <= 9.63 m/s^2 for the default car
    assert drag_at_peak <= got <= no_drag
    assert no_drag - drag_at_peak < 0.07 * got


def test_traction_limit_at_low_speed_is_the_driven_axles_grip(car, env):
    tp = wheel.axle_tire(car.wheels)
    length = car.a + car.b
    v = float(env.speeds[0])

    def spare(x):  # rear drive: each rear wheel carries x / 2 at its load
        fz_rear = (car.mass * G * car.a + car.h_cg * x) / (2.0 * length)
        fx_peak = float(_peak_forces(tp, jnp.full(4, fz_rear))[0][2])
        return fx_peak - 0.5 * x

    x_grip = _bisect(spare, 0.0, 3.0 * float(car.mass) * G)
    engine, _ = pedals.full_pedal_forces(car, equilibrium.static_state(car, v), smooth=True)
    assert float(engine) > x_grip  # first gear has more torque than the tyres can take
    expected = (x_grip - _resistance(car, v)) / float(car.mass)
    assert float(env.max_drive[0, 0]) == pytest.approx(expected, rel=5e-3)


def test_braking_limit_at_low_speed_from_bias_and_load_transfer(car, env):
    tp = wheel.axle_tire(car.wheels)
    length = car.a + car.b
    bias = car.brakes.brake_bias_front
    v = float(env.speeds[0])

    def spare(x):
        fz_f = (car.mass * G * car.b + car.h_cg * x) / (2.0 * length)
        fz_r = (car.mass * G * car.a - car.h_cg * x) / (2.0 * length)
        fx = np.asarray(_peak_forces(tp, jnp.asarray([fz_f, fz_f, fz_r, fz_r]))[0])
        return min(fx[0] - 0.5 * bias * x, fx[2] - 0.5 * (1.0 - bias) * x)

    x_grip = _bisect(spare, 0.0, 3.0 * float(car.mass) * G)
    r = _resistance(car, v)
    m_eff = car.mass + 4.0 * car.wheels.wheel_inertia / car.wheels.wheel_radius**2
    torque_limit = (car.brakes.brake_torque_max / car.wheels.wheel_radius + r) / m_eff
    expected = float(min((x_grip + r) / car.mass, torque_limit))
    assert float(env.max_brake[0, 0]) == pytest.approx(expected, rel=5e-3)


@pytest.mark.release
def test_the_10dof_model_holds_a_circle_just_below_the_envelope_and_not_above(car, env):
    """Pure cornering on a flat road: the full model, held on R = 100 m at constant speed by
    the steady-state rig, keeps the circle at 97 % of the envelope's lateral limit and loses
    it at 103 % (the ISO 4138 ramp test finds 9.30 m/s^2; docs/physics.md)."""
    radius = 100.0
    ay_env = float(envelope.max_lateral_at(env, math.sqrt(9.2 * radius)))
    assert ay_env == pytest.approx(9.30, rel=0.02)
    speeds = jnp.sqrt(jnp.array([0.97, 1.03]) * ay_env * radius)
    hold = jax.jit(
        jax.vmap(
            lambda u: steady_state.hold_circle(
                car, radius, u, duration_s=20.0, dt_s=2e-3, method="heun"
            )
        )
    )
    state, out, _ = hold(speeds)
    offset = radius - np.hypot(np.asarray(state.x), np.asarray(state.y) - radius)
    assert abs(offset[0]) < 1.0 and float(out.ay[0]) == pytest.approx(0.97 * ay_env, rel=0.01)
    assert abs(offset[1]) > 2.0


def test_qss_profile_never_asks_more_than_the_envelope(env, windsor):
    for aggression in (1.0, 0.8):
        v = np.asarray(sp.envelope_profile(windsor, env, aggression))
        kappa = np.abs(np.asarray(windsor.curvature))
        ay = v * v * kappa
        ay_lim = aggression * np.asarray(envelope.max_lateral_at(env, jnp.asarray(v)))
        assert np.all(ay <= ay_lim * (1.0 + 1e-3) + 1e-3)
        ds = float(windsor.ds)
        ax = (np.roll(v, -1) ** 2 - v**2) / (2.0 * ds)
        drive = aggression * np.asarray(
            jax.vmap(envelope.drive_at, in_axes=(None, 0, 0))(env, v, ay / aggression)
        )
        v_next = np.roll(v, -1)
        brake = aggression * np.asarray(
            jax.vmap(envelope.brake_at, in_axes=(None, 0, 0))(
                env, v_next, np.roll(ay, -1) / aggression
            )
        )
        assert np.all(ax <= drive + 0.02)
        assert np.all(-ax <= brake + 0.02)
        # and it uses the envelope: the lateral limit is reached in the corners
        assert np.max(ay / ay_lim) > 0.99


def test_qss_has_no_speed_cap_and_reaches_the_power_limited_top_speed(car, env):
    monza = diffveh.load_track("Monza")[0]
    v = sp.envelope_profile(monza, env, 1.0)
    speeds, drive = np.asarray(env.speeds), np.asarray(env.max_drive[:, 0])
    v_top = float(speeds[np.argmax(drive <= 0.0)])  # drag takes all the drive force
    assert 0.9 * v_top < float(v.max()) < v_top
    assert 60.0 < float(v.max()) < 75.0  # the peer's power- and drag-limited car: 67 m/s


@pytest.mark.slow
def test_envelope_gradient_matches_central_differences():
    car = presets.default_car()

    def lateral(k):
        return envelope.envelope(vehicle.replace_fields(car, k_arb_front=k), SMALL).max_lateral

    f = jax.jit(lateral)
    k0 = float(car.suspension.k_arb_front)
    _, tangent = jax.jit(lambda k: jax.jvp(lateral, (k,), (1.0,)))(k0)
    h = 50.0
    fd = (f(k0 + h) - f(k0 - h)) / (2.0 * h)
    np.testing.assert_allclose(np.asarray(tangent), np.asarray(fd), rtol=2e-3, atol=1e-9)
    assert np.all(np.asarray(tangent) < 0)  # more front roll stiffness: less front grip


def test_qss_lap_time_gradient_in_aggression_matches_central_differences(env, windsor):
    def lap(a):
        return sp.profile_lap_time(windsor, sp.envelope_profile(windsor, env, a))

    g = float(jax.jit(jax.grad(lap))(0.9))
    f = jax.jit(lap)
    fd = (float(f(0.9 + 1e-4)) - float(f(0.9 - 1e-4))) / 2e-4
    assert g == pytest.approx(fd, rel=1e-4)
    assert g < 0


@pytest.mark.release
def test_envelope_under_vmap_equals_one_car_at_a_time():
    cars = [balance.with_roll_front_share(presets.default_car(), s) for s in (0.35, 0.7)]
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *cars)
    batch = jax.jit(jax.vmap(lambda c: envelope.envelope(c, SMALL)))(stacked)
    for i, c in enumerate(cars):
        one = envelope.cached_envelope(c, SMALL)
        np.testing.assert_allclose(batch.max_lateral[i], one.max_lateral, rtol=1e-10)
        np.testing.assert_allclose(batch.max_brake[i], one.max_brake, rtol=1e-10)
    # the split changes the lateral limit (load transfer and load sensitivity)
    assert abs(float(batch.max_lateral[0, 0] - batch.max_lateral[1, 0])) > 0.1


@pytest.mark.release
def test_cached_envelope_is_per_car(car):
    a = envelope.cached_envelope(car, SMALL)
    assert envelope.cached_envelope(car, SMALL) is a
    other = vehicle.replace_fields(car, mass=float(car.mass) + 1.0)
    assert envelope.cached_envelope(other, SMALL) is not a


def test_envelope_config_rejects_bad_settings():
    with pytest.raises(ValueError, match="wheel_split"):
        envelope.EnvelopeConfig(wheel_split="diagonal")
    with pytest.raises(ValueError, match="v_min"):
        envelope.EnvelopeConfig(v_min=10.0, v_max=5.0)


@pytest.mark.release
def test_load_split_is_at_least_the_open_differential(car, env):
    by_load = envelope.cached_envelope(car, envelope.EnvelopeConfig(wheel_split="load"))
    assert np.all(np.asarray(by_load.max_drive) >= np.asarray(env.max_drive) - 1e-6)
    np.testing.assert_allclose(by_load.max_lateral, env.max_lateral)


def _cli(capsys, *argv):
    code = cli.main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_envelope_command_json_and_plot(capsys, tmp_path, env):
    target = tmp_path / "ggv.png"
    code, out, _ = _cli(capsys, "envelope", "--json", "--plot", str(target))
    assert code == 0
    data = json.loads(out)
    for key in ("speeds_mps", "max_lateral_mps2", "max_drive_mps2", "max_brake_mps2"):
        assert len(data[key]) == env.speeds.shape[0]
    assert data["max_lateral_mps2"][0] == pytest.approx(float(env.max_lateral[0]), abs=1e-4)
    assert target.stat().st_size > 0
    before = target.read_bytes()
    code, out, _ = _cli(capsys, "envelope", "--plot", str(target))
    assert code == 0 and target.read_bytes() == before  # never overwritten: a new name
    assert str(target) not in out.split("wrote ")[-1]


def test_qss_command_json(capsys, env, windsor):
    code, out, _ = _cli(capsys, "qss", "--track", "windsor_f463", "--aggression", "0.9", "--json")
    assert code == 0
    data = json.loads(out)
    assert set(data) >= {"track", "vehicle", "lap_time_s", "max_speed_mps", "min_speed_mps"}
    expected = float(sp.profile_lap_time(windsor, sp.envelope_profile(windsor, env, 0.9)))
    assert data["lap_time_s"] == pytest.approx(expected, abs=1e-3)
    code, _, err = _cli(capsys, "qss", "--track", "windsor_f463", "--aggression", "0")
    assert code == 2 and "--aggression" in err
