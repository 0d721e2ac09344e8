"""Open-loop manoeuvres: step steer, sine steer and brake stop (physics), and their command.

The module-scoped fixtures share the compiled simulations: a step-steer run, its mirror image
(same compiled function), sine-steer runs and brake stops. The command-line tests reuse the
same static settings, so their runs hit the jit cache.
"""

import dataclasses
import json
import math

import numpy as np
import pytest

from diffveh import cli
from diffveh.io import presets
from diffveh.model import bicycle, suspension, tire
from diffveh.sim import manoeuvres, sine_steer

G = suspension.GRAVITY_MPS2
SMALL_STEER = 0.01  # [rad] ~0.6 deg: ~1 m/s^2 at 20 m/s, well inside the linear range


@pytest.fixture(scope="module")
def car():
    return presets.default_car()


@pytest.fixture(scope="module")
def step(car):
    return manoeuvres.step_steer(car, 20.0, SMALL_STEER)


@pytest.fixture(scope="module")
def step_left_right(car, step):
    return step, manoeuvres.step_steer(car, 20.0, -SMALL_STEER)


# --------------------------------------------------------------------------------------------
# Step steer
# --------------------------------------------------------------------------------------------


def test_step_steer_steady_gain_matches_linear_bicycle_model(car, step):
    linear = float(bicycle.yaw_rate_gain(car, 20.0))
    assert step.linear_model_yaw_rate_gain_per_s == pytest.approx(linear)
    assert step.steady_yaw_rate_gain_per_s == pytest.approx(linear, rel=0.10)
    # steady: the yaw rate in the averaging window is flat and the speed was held
    last = step.history.t >= step.history.t[-1] - 1.0
    r = step.history.yaw_rate[last]
    assert np.ptp(r) < 0.01 * abs(step.steady_yaw_rate_rad_s)
    assert step.final_speed_mps == pytest.approx(20.0, abs=0.05)
    # steady turn: a_y = u r (kinematics of steady circular motion)
    assert step.lateral_acceleration_steady_mps2 == pytest.approx(
        20.0 * step.steady_yaw_rate_rad_s, rel=0.01
    )


def test_step_steer_transient_figures(step):
    assert 0.0 < step.yaw_rate_response_time_s < 1.0
    assert 0.0 < step.lateral_acceleration_response_time_s < 1.5
    # the yaw mode of a road car at 20 m/s is underdamped: the yaw rate overshoots its steady
    # value by a few per cent (a figure clipped at 0 would pass a ">= 0" test whatever the
    # run did), and the figure is the history's peak over the steady level
    h, r_ss = step.history, step.steady_yaw_rate_rad_s
    peak = float(np.max(h.yaw_rate[h.t > 0.5]))
    assert step.yaw_rate_overshoot_pct == pytest.approx((peak - r_ss) / r_ss * 100.0, rel=1e-9)
    assert 1.0 < step.yaw_rate_overshoot_pct < 25.0
    assert step.yaw_rate_peak_time_s > step.yaw_rate_response_time_s  # after the 90 % rise
    # the yaw rate does not move before the steer does
    before = step.history.t < 0.5
    assert np.max(np.abs(step.history.yaw_rate[before])) < 1e-6


def test_step_steer_signs_and_mirror_symmetry(step_left_right):
    left, right = step_left_right
    # positive steer = left turn: positive yaw rate (CCW) and positive (leftward) a_y
    assert left.steady_yaw_rate_rad_s > 0 and left.lateral_acceleration_steady_mps2 > 0
    assert left.history.y[-1] > 0  # the car ends up to the left of its start line
    assert right.steady_yaw_rate_rad_s < 0 and right.lateral_acceleration_steady_mps2 < 0
    # mirror image: same gain and timing both ways (mirrored tyres, symmetric car)
    assert right.steady_yaw_rate_gain_per_s == pytest.approx(
        left.steady_yaw_rate_gain_per_s, rel=1e-3
    )
    assert right.yaw_rate_response_time_s == pytest.approx(left.yaw_rate_response_time_s, abs=2e-3)


# --------------------------------------------------------------------------------------------
# Sine steer
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def sines(car):
    return {f: manoeuvres.sine_steer(car, 20.0, SMALL_STEER, f) for f in (0.1, 1.0)}


@pytest.mark.slow
def test_sine_steer_low_frequency_is_quasi_steady_and_lag_grows(step, sines):
    slow, fast = sines[0.1], sines[1.0]
    assert slow.yaw_rate_gain_per_s == pytest.approx(step.steady_yaw_rate_gain_per_s, rel=0.10)
    assert -10.0 < slow.yaw_rate_phase_deg < 0.0  # a small lag
    assert fast.yaw_rate_phase_deg < slow.yaw_rate_phase_deg < 0.0  # more lag at 1 Hz
    for res in (slow, fast):
        assert res.yaw_rate_fit_residual_pct < 5.0  # a clean sinusoid: linear, settled
        assert res.lateral_acceleration_gain_mps2_per_rad > 0
    # quasi-steady at 0.1 Hz: a_y = u r
    assert slow.lateral_acceleration_gain_mps2_per_rad == pytest.approx(
        20.0 * slow.yaw_rate_gain_per_s, rel=0.02
    )


def test_sine_fit_recovers_amplitude_and_phase():
    t = np.linspace(0.0, 2.0, 401)[:-1]
    w = 2 * np.pi * 1.5
    amp, phase, resid = sine_steer._sine_fit(t, 3.0 * np.sin(w * t - 0.4) + 0.2, w)
    assert amp == pytest.approx(3.0) and phase == pytest.approx(-0.4) and resid < 1e-12
    assert sine_steer._wrap_deg(math.radians(190.0)) == pytest.approx(-170.0)


# --------------------------------------------------------------------------------------------
# Brake stop
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def brake_runs(car):
    return {}


def _brake(car, brake_runs, method, dt):
    key = (method, dt)
    if key not in brake_runs:
        brake_runs[key] = manoeuvres.brake_stop(car, 30.0, method=method, dt=dt)
    return brake_runs[key]


@pytest.mark.parametrize(
    "method, dt",
    [("euler", 2e-3), pytest.param("rk4", 1e-3, marks=pytest.mark.slow)],
)
def test_brake_stop_from_30_comes_to_rest(car, brake_runs, method, dt):
    res = _brake(car, brake_runs, method, dt)
    # below the friction limit of tyre set S1 (~1.1 g with the load transfer; the pure-slip
    # peak at static load is higher still), above a hard stop's 6 m/s^2
    w = suspension.static_corner_loads(car.mass, car.a, car.b)
    fx_peak, _ = tire.peak_forces(car.wheels.tire, w)
    limit = min(1.1 * G, float(np.sum(fx_peak)) / float(car.mass))
    assert 6.0 < res.mean_deceleration_mps2 < limit
    assert 6.0 < res.mfdd_mps2 < limit
    assert res.stopping_distance_m == pytest.approx(30.0**2 / (2 * res.mean_deceleration_mps2))
    # at rest, and staying there
    assert res.final_speed_mps < 0.01
    assert res.final_wheel_speed_rad_s < 0.01
    assert abs(res.final_ax_mps2) < 0.05
    assert math.isfinite(res.time_to_rest_s) and res.stays_at_rest
    assert res.time_to_stop_s <= res.time_to_rest_s < res.duration_s
    # no creeping: the position does not change over the last 2 s
    late = res.history.t >= res.history.t[-1] - 2.0
    assert np.ptp(res.history.x[late]) < 1e-3
    assert abs(res.history.y[-1]) < 1e-6  # straight line (symmetric car)


@pytest.mark.slow
def test_brake_stop_agrees_between_integrators(car, brake_runs):
    euler = _brake(car, brake_runs, "euler", 2e-3)
    rk4 = _brake(car, brake_runs, "rk4", 1e-3)
    assert euler.stopping_distance_m == pytest.approx(rk4.stopping_distance_m, rel=0.01)


# --------------------------------------------------------------------------------------------
# Validation and JSON
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda p: manoeuvres.step_steer(p, 0.0, 0.01), "speed_mps"),
        (lambda p: manoeuvres.step_steer(p, 120.0, 0.01), r"\(0, 100\] m/s"),
        (lambda p: manoeuvres.step_steer(p, 20.0, 0.5), "max_steer"),
        (lambda p: manoeuvres.step_steer(p, 20.0, 0.0), "steer_rad"),
        (lambda p: manoeuvres.step_steer(p, 20.0, 0.01, dt=0.02), r"dt .*\(0, 0.01\]"),
        (lambda p: manoeuvres.step_steer(p, 20.0, 0.01, method="rk2"), "method 'rk2'"),
        (lambda p: manoeuvres.step_steer(p, 20.0, 0.01, duration_s=1.0), "duration_s"),
        (lambda p: manoeuvres.sine_steer(p, 20.0, 0.01, 0.0), "frequency_hz"),
        (lambda p: manoeuvres.sine_steer(p, 20.0, 0.01, 6.0), r"\(0, 5\] Hz"),
        (lambda p: manoeuvres.sine_steer(p, 20.0, 0.01, 1.0, fit_periods=0), "fit_periods"),
        (lambda p: manoeuvres.brake_stop(p, 20.0, pedal=0.5), "pedal"),
        (lambda p: manoeuvres.brake_stop(p, float("nan")), "speed_mps"),
    ],
)
def test_bad_arguments_name_the_argument(car, call, match):
    with pytest.raises(ValueError, match=match):
        call(car)


def test_summary_is_strict_json_with_none_for_undefined(step):
    undefined = dataclasses.replace(step, yaw_rate_peak_time_s=float("nan"))
    s = undefined.summary()
    assert s["manoeuvre"] == "step-steer" and s["yaw_rate_peak_time_s"] is None
    text = json.dumps(undefined.summary(include_history=True), allow_nan=False)
    assert len(json.loads(text)["history"]["t"]) == step.history.t.size


def test_default_steer_gives_the_iso_lateral_acceleration(car):
    steer = manoeuvres.default_steer(car, 20.0)
    radius = 20.0**2 / 4.0
    assert steer == pytest.approx(float(bicycle.steady_steer(car, radius, 4.0)))


# --------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------


def _reject_nan(name):
    raise ValueError(f"non-strict JSON constant {name}")


def run_cli(capsys, *argv):
    code = cli.main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_step_steer_json(capsys, step):
    code, out, _ = run_cli(capsys, "manoeuvre", "step-steer", "--speed", "20", "--json")
    assert code == 0
    data = json.loads(out, parse_constant=_reject_nan)
    for key in (
        "manoeuvre",
        "vehicle",
        "speed_mps",
        "steady_yaw_rate_gain_per_s",
        "yaw_rate_response_time_s",
        "yaw_rate_overshoot_pct",
    ):
        assert key in data
    assert data["manoeuvre"] == "step-steer" and data["vehicle"] == "default"
    assert data["speed_mps"] == 20.0
    # the default steer (4 m/s^2 in the linear model) is larger than the fixture's; the gain
    # is nearly the same (the car is close to linear at 4 m/s^2)
    assert data["steady_yaw_rate_gain_per_s"] == pytest.approx(
        step.steady_yaw_rate_gain_per_s, rel=0.05
    )
    assert data["lateral_acceleration_steady_mps2"] == pytest.approx(4.0, rel=0.10)


def test_cli_brake_json_and_plot_never_overwrites(capsys, tmp_path, car, brake_runs):
    ref = _brake(car, brake_runs, "euler", 2e-3)  # same compiled run as the CLI's
    target = tmp_path / "brake.png"
    argv = ("manoeuvre", "brake", "--speed", "30", "--json", "--plot", str(target))
    code, out, _ = run_cli(capsys, *argv)
    assert code == 0
    data = json.loads(out, parse_constant=_reject_nan)
    for key in ("stopping_distance_m", "mean_deceleration_mps2", "final_speed_mps"):
        assert key in data
    assert data["time_to_rest_s"] == pytest.approx(ref.time_to_rest_s)
    assert data["stopping_distance_m"] == pytest.approx(ref.stopping_distance_m)
    assert target.stat().st_size > 10_000 and data["plot"] == str(target)
    first = target.read_bytes()
    code, out, _ = run_cli(capsys, *argv)
    assert code == 0 and target.read_bytes() == first
    assert json.loads(out)["plot"] == str(tmp_path / "brake-1.png")


@pytest.mark.parametrize(
    "argv, match",
    [
        (["step-steer", "--speed", "-5"], "--speed -5.0: expected a speed in (0, 100] m/s"),
        (["brake", "--speed", "150"], "--speed 150.0"),
        (["step-steer", "--steer-deg", "40"], "--steer-deg 40.0"),
        (["sine-steer", "--frequency-hz", "9"], "--frequency-hz 9.0"),
        (["sine-steer", "--dt", "0.5"], "--dt 0.5"),
        (["sine-steer", "--method", "midpoint"], "--method 'midpoint'"),
        (["brake", "--frequency-hz", "1"], "--frequency-hz applies to sine-steer only"),
        (["brake", "--pedal", "0.3"], "--pedal 0.3"),
        (["step-steer", "--plot", "x.txt"], "--plot x.txt"),
        (["step-steer", "--vehicle", "lorry"], "unknown vehicle"),
    ],
)
def test_cli_bad_input_one_line_status_2(capsys, argv, match):
    code, out, err = run_cli(capsys, "manoeuvre", *argv)
    assert code == 2 and out == ""
    assert err.startswith("diffveh: error: ") and err.count("\n") == 1
    assert match in err and "Traceback" not in err
