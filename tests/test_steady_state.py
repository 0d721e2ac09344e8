"""The linear bicycle model, the constant-radius test (ISO 4138) and its command line."""

import json
import math

import numpy as np
import pytest

import diffveh
from diffveh import cli
from diffveh.io import presets
from diffveh.model import balance, bicycle, suspension
from diffveh.sim import steady_state

G = suspension.GRAVITY_MPS2


# --------------------------------------------------------------------------------------------
# Bicycle model
# --------------------------------------------------------------------------------------------


def test_bicycle_model_from_first_principles():
    """Axle stiffness from the tyre's BCD at static load with the axle scales, compliance steer
    as a series compliance, roll steer times the roll gradient (Gillespie 1992, ch. 6)."""
    p = presets.default_car()
    m, a, b = float(p.mass), float(p.a), float(p.b)
    L = a + b
    tp, wh, st, sp = p.wheels.tire, p.wheels, p.steering, p.suspension

    def c_alpha(fz_n, scale):  # BCD = a3 sin(2 atan(Fz / a4)) [N/deg], zero camber, Fz in kN
        a3 = float(tp.a3) * scale
        return a3 * math.sin(2 * math.atan(fz_n / 1000 / float(tp.a4))) * 180 / math.pi

    wf, wr = 0.5 * m * G * b / L, 0.5 * m * G * a / L
    cf_t = 2 * c_alpha(wf, float(wh.cornering_scale_front))
    cr_t = 2 * c_alpha(wr, float(wh.cornering_scale_rear))
    got_t = [float(x) for x in bicycle.tyre_cornering_stiffness(p)]
    # rel 1e-7: the tyre smooths |camber| with a width of 1e-6 deg (a5 term, 6e-9 relative).
    assert got_t == pytest.approx([cf_t, cr_t], rel=1e-7)
    # Compliance steer: the front steers out by c_f Y_f, so Y_f = C (alpha - c_f Y_f).
    cf = cf_t / (1 + cf_t * float(st.compliance_steer_front))
    cr = cr_t / (1 - cr_t * float(st.compliance_steer_rear))
    got_f, got_r = (float(x) for x in bicycle.axle_cornering_stiffness(p))
    assert got_f == pytest.approx(cf, rel=1e-7) and got_r == pytest.approx(cr, rel=1e-7)
    k_phi = sum(float(k) for k in balance.roll_stiffness(p))
    h_r = (float(sp.h_rc_front) * b + float(sp.h_rc_rear) * a) / L
    roll_gradient = m * (float(p.h_cg) - h_r) / k_phi  # rad per m/s^2
    eps = float(st.roll_steer_front) + float(st.roll_steer_rear)
    k_us = m / L * (b / cf - a / cr) + eps * roll_gradient
    assert float(bicycle.understeer_gradient(p)) == pytest.approx(k_us, rel=1e-5)
    assert float(bicycle.understeer_gradient_deg_per_g(p)) == pytest.approx(
        k_us * G * 180 / math.pi, rel=1e-5
    )
    for u in (10.0, 30.0):
        assert float(bicycle.yaw_rate_gain(p, u)) == pytest.approx(u / (L + k_us * u * u))
    assert float(bicycle.steady_steer(p, 100.0, 4.0)) == pytest.approx(L / 100 + k_us * 4.0)
    # A road car's understeer (about 1-4 deg/g; the default is asked to lie in 1.5-3).
    assert 1.5 < float(bicycle.understeer_gradient_deg_per_g(p)) < 3.0
    assert math.isinf(float(bicycle.critical_speed(p)))
    # The linear-range oversteerer: critical speed sqrt(-L / K_us).
    q = diffveh.get_preset("oversteer-linear")
    k_q = float(bicycle.understeer_gradient(q))
    assert k_q < 0
    L_q = float(q.a + q.b)
    assert float(bicycle.critical_speed(q)) == pytest.approx(math.sqrt(-L_q / k_q), rel=1e-9)


# --------------------------------------------------------------------------------------------
# Constant-radius test
# --------------------------------------------------------------------------------------------


def test_short_constant_radius_run_low_ay_figures():
    """Ramp up to 3.5 m/s^2 only (fast): the radius is held, the steer intercept is the
    kinematic L/R, the roll gradient is the formula's, the gradient is the linear model's.
    Explicit Euler at 2 ms (the lap's scheme; the default RK4 at 1 ms runs in the ci tier's
    full ramps; its figures here agree with Euler's to 0.05 %): the ramp is quasi-static."""
    p = presets.default_car()
    cfg = steady_state.SteadyStateConfig(ay_end_mps2=3.5, dt_s=2e-3, method="euler")
    run = steady_state.constant_radius_test(p, cfg)
    assert run.valid.all()  # nothing failed below the limit
    s = steady_state.summarise(p, run, cfg)
    assert s["steer_at_low_ay_deg"] == pytest.approx(s["kinematic_steer_deg"], abs=0.02)
    assert s["roll_gradient_deg_per_g"] == pytest.approx(
        s["linear_roll_gradient_deg_per_g"], rel=0.01
    )
    assert s["understeer_gradient_deg_per_g"] == pytest.approx(
        s["linear_model_understeer_gradient_deg_per_g"], rel=0.10
    )
    assert 1.5 < s["understeer_gradient_deg_per_g"] < 3.0  # a road car (1-4 deg/g)
    assert 3.0 < s["roll_gradient_deg_per_g"] < 7.0
    assert s["critical_speed_mps"] is None
    ramp = run.t > cfg.settle_s + 2.0
    assert np.max(np.abs(run.offset[ramp])) < 0.1  # holds the 100 m radius within 10 cm
    assert np.max(run.ay) == pytest.approx(3.5, abs=0.1)
    assert not s["limit_reached"]


@pytest.mark.slow
def test_presets_show_understeer_and_oversteer_on_the_circle():
    """Full ramp to the limit for the three presets (about 20 s each)."""
    cfg = steady_state.SteadyStateConfig()
    results = {}
    for name in ("understeer", "default", "oversteer"):
        p = diffveh.get_preset(name)
        results[name] = steady_state.summarise(p, steady_state.constant_radius_test(p, cfg), cfg)
    us, df, os_ = results["understeer"], results["default"], results["oversteer"]
    for r in results.values():
        assert r["limit_reached"]
        assert 7.5 < r["max_lateral_acceleration_mps2"] < 10.5
        assert r["roll_gradient_deg_per_g"] == pytest.approx(
            r["linear_roll_gradient_deg_per_g"], rel=0.01
        )
    # Low a_y: more front roll stiffness, more understeer.
    assert (
        us["understeer_gradient_deg_per_g"]
        > df["understeer_gradient_deg_per_g"]
        > os_["understeer_gradient_deg_per_g"]
    )
    # At the limit: the understeer car needs ever more steer, the oversteer car counter-steers.
    assert us["limit_understeer_gradient_deg_per_g"] > 3.0
    assert os_["limit_understeer_gradient_deg_per_g"] < -3.0
    assert df["limit_understeer_gradient_deg_per_g"] > 0.0
    assert np.min(os_["curve"]["steer_deg"]) < 0.0  # counter-steer before the spin


@pytest.mark.release
def test_cheap_integrator_gives_the_same_handling_figures():
    """Heun at 1 ms vs RK4 at 1 ms on the full default run: quasi-static figures agree."""
    p = presets.default_car()
    rk4 = steady_state.SteadyStateConfig()
    heun = steady_state.SteadyStateConfig(method="heun")
    a = steady_state.summarise(p, steady_state.constant_radius_test(p, rk4), rk4)
    b = steady_state.summarise(p, steady_state.constant_radius_test(p, heun), heun)
    assert b["understeer_gradient_deg_per_g"] == pytest.approx(
        a["understeer_gradient_deg_per_g"], abs=0.01
    )
    assert b["max_lateral_acceleration_mps2"] == pytest.approx(
        a["max_lateral_acceleration_mps2"], rel=0.01
    )


def test_config_validation():
    with pytest.raises(ValueError, match="positive radius"):
        steady_state.SteadyStateConfig(radius_m=0.0)
    with pytest.raises(ValueError, match="ramp"):
        steady_state.SteadyStateConfig(ay_start_mps2=3.0, ay_end_mps2=2.0)


# --------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["--vehicle", "racecar"], "unknown vehicle 'racecar'"),
        (["--radius", "0"], "--radius 0"),
        (["--radius", "-5"], "positive radius"),
        (["--radius", "nan"], "positive radius"),
        (["--vehicle", "no/such/file.toml"], "not found"),
        (["--plot", "diagram.txt"], ".png"),
        (["--ay-max", "0.1"], "--ay-max"),
    ],
)
def test_cli_bad_input_gives_one_error_line_and_status_2(capsys, argv, fragment):
    status = cli.main(["steady-state", *argv])
    captured = capsys.readouterr()
    assert status == 2
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1, captured.err
    assert fragment in lines[0] and "Traceback" not in captured.err
    assert captured.out == ""


@pytest.mark.slow
def test_cli_json_and_plot(capsys, tmp_path):
    plot = tmp_path / "handling.png"
    status = cli.main(
        [
            "steady-state",
            "--vehicle",
            "oversteer",
            "--radius",
            "60",
            "--ay-max",
            "2.5",
            "--json",
            "--plot",
            str(plot),
        ]
    )
    captured = capsys.readouterr()
    assert status == 0
    result = json.loads(captured.out, parse_constant=lambda c: pytest.fail(f"bare {c} in JSON"))
    for key in (
        "understeer_gradient_at_4mps2_deg_per_g",
        "critical_speed_mps",
        "understeer_gradient_deg_per_g",
        "linear_model_understeer_gradient_deg_per_g",
        "max_lateral_acceleration_mps2",
        "roll_gradient_deg_per_g",
        "vehicle",
        "radius_m",
    ):
        assert key in result
    assert result["vehicle"] == "oversteer" and result["radius_m"] == 60.0
    assert result["critical_speed_mps"] is None  # the thesis's oversteer car understeers here
    assert result["understeer_gradient_at_4mps2_deg_per_g"] is None  # the run stops at 2.5
    assert result["max_lateral_acceleration_mps2"] == pytest.approx(2.5, abs=0.1)
    p = presets.oversteer_car()
    assert result["roll_gradient_deg_per_g"] == pytest.approx(
        float(balance.roll_gradient(p)) * G * 180 / math.pi, rel=0.02
    )
    assert plot.exists() and plot.stat().st_size > 10_000
    assert "steady-state:" in captured.err  # progress message
