"""Driver model: signs, preview, internal model and skill, smoothness."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import jax.test_util
import numpy as np
import pytest

import diffveh
from diffveh.driving import centreline
from diffveh.driving import driver as drv
from diffveh.io import presets
from diffveh.model import bicycle, tire
from diffveh.model.suspension import GRAVITY_MPS2


@pytest.fixture(scope="module")
def car():
    return diffveh.get_preset("default")


@pytest.fixture(scope="module")
def circle():
    # 50 m: the size bucket of the tests' 309 m stadium (one processing program)
    xy = centreline.circle_points(50.0, 300)
    return centreline.process(xy, np.full(300, 4.0), np.full(300, 4.0), correct_widths=False)


def _steer(d, car, *args):
    """The law's command of driver ``d`` on ``car`` (its internal model from ``car``)."""
    return drv.lateral_control(d, drv.internal_model(car, d.multipliers), *args)


def test_car_left_of_line_steers_right(car):
    d = diffveh.make_driver(car)
    steer = _steer(d, car, 1.0, 0.0, 20.0, 0.0, 0.0)
    assert float(steer) < 0
    steer = _steer(d, car, -1.0, 0.0, 20.0, 0.0, 0.0)
    assert float(steer) > 0


def test_heading_left_of_path_steers_right(car):
    d = diffveh.make_driver(car)
    assert float(_steer(d, car, 0.0, 0.05, 20.0, 0.0, 0.0)) < 0


def test_yaw_rate_feedback_counters_excess_rotation(car):
    d = diffveh.make_driver(car)
    k = 0.01
    base = _steer(d, car, 0.0, 0.0, 20.0, 20.0 * k, k)
    spinning = _steer(d, car, 0.0, 0.0, 20.0, 2 * 20.0 * k, k)
    assert float(spinning) < float(base)  # yawing too fast: less left steer (countersteer)


def _hand_understeer_gradient(car):
    """Linear understeer gradient [rad per m/s^2] as a sum of Gillespie's (1992, ch. 6)
    understeer contributions, from the parameters alone:

    * tyres: ``(m / L)(b / C_f - a / C_r)`` with the tyres' axle cornering stiffness at the
      static loads, ``C = 2 * scale * C_alpha(W / 2)`` (the axle scale multiplies a3, hence BCD);
    * lateral-force compliance steer: ``(c_f W_f + c_r W_r) / g`` (W the static axle loads);
    * roll steer: ``(eps_f + eps_r) m (h_cg - h_r) / K_phi`` with the roll-axis height at the
      mass centre ``h_r = (h_rf b + h_rr a) / L`` and the presets' total roll stiffness.
    """
    g = GRAVITY_MPS2
    m, a, b, h = (float(x) for x in (car.mass, car.a, car.b, car.h_cg))
    length = a + b
    wh, st, su = car.wheels, car.steering, car.suspension
    w_f, w_r = m * g * b / length, m * g * a / length
    c_f = 2 * float(wh.cornering_scale_front) * float(tire.cornering_stiffness(wh.tire, w_f / 2))
    c_r = 2 * float(wh.cornering_scale_rear) * float(tire.cornering_stiffness(wh.tire, w_r / 2))
    tyres = m / length * (b / c_f - a / c_r)
    compliance = (
        float(st.compliance_steer_front) * w_f + float(st.compliance_steer_rear) * w_r
    ) / g
    h_r = (float(su.h_rc_front) * b + float(su.h_rc_rear) * a) / length
    k_phi = presets.TOTAL_ROLL_STIFFNESS_NM_PER_RAD
    roll = (float(st.roll_steer_front) + float(st.roll_steer_rear)) * m * (h - h_r) / k_phi
    return tyres + compliance + roll, roll


def test_feedforward_is_inverse_bicycle_model(car):
    """Perfect knowledge, no errors, r = u kappa: steer = L kappa + K_us u^2 kappa, with K_us
    the linear model's including compliance and roll steer (~1.65 deg/g for the default car)."""
    k_us, _roll = _hand_understeer_gradient(car)
    assert float(bicycle.understeer_gradient(car)) == pytest.approx(k_us, rel=1e-12)
    # the preset's design figure (commit 45563cf): tyres 0.40 + compliance 0.83 + roll 0.41
    assert k_us * bicycle.RAD_PER_MPS2_TO_DEG_PER_G == pytest.approx(1.65, abs=0.01)
    d = diffveh.make_driver(car, kp=0.0)
    u, kappa = 20.0, 0.01
    steer = float(_steer(d, car, 0.0, 0.0, u, u * kappa, kappa))
    # The driver divides by a speed bounded smoothly below by 1 m/s, smooth_max(u, 1, 0.5),
    # which is eps^2/(4 (u - 1)) ~ 3 mm/s above u; with the larger K_us its effect on the
    # steer (~1e-4) is no longer negligible, so the hand calculation uses that speed.
    u_s = 0.5 * (u + 1.0 + math.sqrt((u - 1.0) ** 2 + 0.5**2))
    expected = (float(car.a) + float(car.b)) * kappa + k_us * u_s**2 * kappa
    assert float(bicycle.steady_steer(car, 1.0 / kappa, u_s**2 * kappa)) == pytest.approx(
        expected, rel=1e-12
    )
    limit = float(d.max_steer)
    assert steer == pytest.approx(limit * math.tanh(expected / limit), rel=1e-12)
    # The smooth limit barely acts here: tanh(x) / x = 1 - x^2 / 3 + ..., x = delta / limit
    # ~ 0.086 (2.5e-3; with the stiffer K_us the steer is larger than the old 2e-3 allowed).
    x = expected / limit
    assert steer == pytest.approx(expected, rel=0.5 * x * x)
    assert steer < expected


def test_internal_model_is_the_bicycle_model_and_takes_multipliers(car):
    im = drv.internal_model(car, 1.0)
    assert float(im.understeer_gradient()) == pytest.approx(
        float(bicycle.understeer_gradient(car)), rel=1e-12
    )
    k_us, roll = _hand_understeer_gradient(car)
    assert float(im.mass * im.roll_steer) == pytest.approx(roll, rel=1e-12)
    assert float(im.understeer_gradient()) == pytest.approx(k_us, rel=1e-12)
    cf, cr = bicycle.axle_cornering_stiffness(car)
    assert float(im.c_front) == pytest.approx(float(cf)) and float(im.c_rear) == float(cr)
    im = drv.internal_model(car, {"c_front": 0.5})
    assert float(im.c_front) == pytest.approx(0.5 * float(cf))
    no_roll = drv.internal_model(car, {"roll_steer": 0.0})
    assert float(no_roll.understeer_gradient()) == pytest.approx(k_us - roll, rel=1e-12)
    scaled = drv.internal_model(car, {"understeer_gradient": 0.5})
    assert float(scaled.understeer_gradient()) == pytest.approx(0.5 * k_us, rel=1e-12)
    with pytest.raises(ValueError, match="unknown key"):
        drv.internal_model(car, {"inertia": 2.0})
    with pytest.raises(ValueError, match="unknown setting"):
        diffveh.make_driver(car, gain=1.0)


def test_skill_multiplier_scales_internal_understeer_gradient(car):
    """Skill multiplies the believed mass (docs/physics.md: "m_int = skill * m, so K_us,int
    scales with it"). Every understeer contribution is proportional to the mass (tyres m / L
    (...), compliance c W / g = c m b / L, roll steer eps m (h_cg - h_r) / K_phi), so a driver
    who believes the car 1.5 times heavier believes 1.5 times the gradient."""
    k1 = float(drv.internal_model(car, 1.0).understeer_gradient())
    k15 = float(drv.internal_model(car, 1.5).understeer_gradient())
    assert k15 == pytest.approx(1.5 * k1, rel=1e-12)


def test_steering_limit_is_smooth_and_bounded(car):
    d = diffveh.make_driver(car)
    big = _steer(d, car, -50.0, 0.0, 5.0, 0.0, 0.2)
    assert 0 < float(big) <= float(d.max_steer)
    g = jax.grad(lambda x: _steer(d, car, x, 0.0, 5.0, 0.0, 0.2))(-50.0)
    assert np.isfinite(float(g))


def test_too_slow_opens_throttle_too_fast_brakes(car):
    d = diffveh.make_driver(car)
    assert float(drv.longitudinal_control(d, 20.0, 18.0)) > 0.5
    assert float(drv.longitudinal_control(d, 20.0, 22.0)) < -0.5
    assert float(drv.longitudinal_control(d, 20.0, 20.0)) == 0.0
    # thesis eq. 3.11: tanh(0.2 e^3)
    assert float(drv.longitudinal_control(d, 21.0, 20.0)) == pytest.approx(math.tanh(0.2))


def test_preview_reads_the_track_ahead(car, circle):
    d = diffveh.make_driver(car)
    v_ref = jnp.full(circle.n_points, 25.0)
    pv = drv.preview(d, circle, v_ref, jnp.asarray(10.0), jnp.asarray(20.0))
    assert float(pv.distance) == pytest.approx(5.0 + 0.5 * 20.0, abs=1e-3)
    assert float(pv.kappa_target) == pytest.approx(1.0 / 50.0, rel=1e-3)
    assert float(pv.v_target) == pytest.approx(25.0, abs=1e-9)
    # the smooth minimum sees a slow point ahead
    # 15 m/s from 20 to 24 m: around the preview point 10 + 0.8 * 15 = 22 m
    v_ref = v_ref.at[(circle.s > 20.0) & (circle.s < 24.0)].set(15.0)
    pv = drv.preview(d, circle, v_ref, jnp.asarray(10.0), jnp.asarray(20.0))
    assert 15.0 <= float(pv.v_target) < 15.5


def test_lateral_control_gradients_match_finite_differences(car):
    d = diffveh.make_driver(car)

    def f(xi, omega, kp):
        dd = dataclasses.replace(d, xi=xi, omega=omega, kp=kp)
        return _steer(dd, car, 0.4, 0.02, 18.0, 0.15, 0.01)

    jax.test_util.check_grads(f, (1.0, 1.5, 2.0), order=1, modes=("fwd", "rev"))


def test_driver_jits_and_vmaps_over_skill(car):
    skills = jnp.array([1.0, 1.25, 1.5])
    drivers = jax.vmap(lambda s: diffveh.make_driver(car, skill=s))(skills)
    steer = jax.jit(jax.vmap(lambda dd: _steer(dd, car, 0.0, 0.0, 20.0, 0.2, 0.01)))(drivers)
    one = [
        float(_steer(diffveh.make_driver(car, skill=s), car, 0.0, 0.0, 20.0, 0.2, 0.01))
        for s in [1.0, 1.25, 1.5]
    ]
    np.testing.assert_allclose(steer, one, rtol=1e-12)
    assert float(steer[2]) > float(steer[0])  # believes heavier: more understeer, more steer


def test_validate_rejects_out_of_range_gains(car):
    d = diffveh.make_driver(car, xi=10.0)
    with pytest.raises(ValueError, match="xi"):
        drv.validate(d)


# --- the three laws, hand-computed -------------------------------------------------------


def _hand(car, d):
    """(L, K_us, u_s) the laws see: believed wheelbase and understeer gradient, and the
    smoothly bounded speed ``smooth_max(u, 1, 0.5)`` at u = 20 m/s."""
    im = drv.internal_model(car, d.multipliers)
    u = 20.0
    u_s = 0.5 * (u + 1.0 + math.sqrt((u - 1.0) ** 2 + 0.5**2))
    return float(im.a + im.b), float(im.understeer_gradient()), u_s


@pytest.mark.parametrize("law", drv.LAWS)
def test_every_law_steers_back_to_the_line_in_iso_signs(car, law):
    d = diffveh.make_driver(car, law=law)
    # left of the line (d > 0) or heading left of it (dpsi > 0): steer right (negative)
    assert float(_steer(d, car, 0.5, 0.0, 20.0, 0.0, 0.0)) < 0
    assert float(_steer(d, car, -0.5, 0.0, 20.0, 0.0, 0.0)) > 0
    assert float(_steer(d, car, 0.0, 0.05, 20.0, 0.0, 0.0)) < 0
    # on the line, on heading, in a left curve: steer left
    assert float(_steer(d, car, 0.0, 0.0, 20.0, 0.2, 0.01)) > 0


def test_thesis_law_is_eq_3_10(car):
    """delta = L kappa_t + (k_us/g)(2 xi omega u tan(dpsi_th) + omega^2 d_th) + K_p (kappa_t -
    r/u) with the thesis's d_th = -d, dpsi_th = -dpsi (measured from the car to the line)."""
    d = diffveh.make_driver(car, law="thesis", xi=0.4, omega=1.8, kp=0.5)
    length, k_us, u_s = _hand(car, d)
    n, dpsi, r, kappa = 0.6, -0.03, 0.22, 0.012
    hand = (
        length * kappa
        + k_us * (2 * 0.4 * 1.8 * u_s * math.tan(-dpsi) + 1.8**2 * (-n))
        + 0.5 * (kappa - r / u_s)
    )
    limit = float(d.max_steer)
    got = float(_steer(d, car, n, dpsi, 20.0, r, kappa))
    assert got == pytest.approx(limit * math.tanh(hand / limit), rel=1e-12)
    # magnitude: 0.6 m left of the line costs K_us omega^2 * 0.6 ~ 9.5 mrad/m * 0.6 of steer
    assert k_us * 1.8**2 == pytest.approx(0.0095, rel=0.05)


def test_thesis_law_correction_scales_with_the_believed_mass(car):
    """The thesis's skill mechanism: the path correction passes through the internal K_us
    alone, so 1.5 times the believed mass is exactly 1.5 times the correction (Heilmeier's
    form changes it by < 5 %)."""
    args = (0.5, 0.02, 20.0, 0.0, 0.0)  # off the line on a straight, no yaw

    def correction(law, skill):
        return float(_steer(diffveh.make_driver(car, skill=skill, law=law, kp=0.0), car, *args))

    limit = float(car.steering.max_steer)
    ratio = math.atanh(correction("thesis", 1.5) / limit) / math.atanh(
        correction("thesis", 1.0) / limit
    )
    assert ratio == pytest.approx(1.5, rel=1e-12)
    heil = correction("heilmeier", 1.5) / correction("heilmeier", 1.0)
    assert 1.0 < heil < 1.5


def test_heilmeier_law_by_hand(car):
    d = diffveh.make_driver(car, law="heilmeier", xi=0.8, omega=4.0, kp=4.0)
    length, k_us, u_s = _hand(car, d)
    n, dpsi, r, kappa = 0.3, 0.01, 0.21, 0.01
    kappa_ref = kappa - (2 * 0.8 * 4.0 * u_s * math.sin(dpsi) + 16.0 * n) / u_s**2
    hand = (length + k_us * u_s**2) * kappa_ref + 4.0 * (kappa_ref - r / u_s)
    limit = float(d.max_steer)
    got = float(_steer(d, car, n, dpsi, 20.0, r, kappa))
    assert got == pytest.approx(limit * math.tanh(hand / limit), rel=1e-12)


def test_eom_law_is_the_windsor_driver(car):
    """steer = L kappa + 1.1 heading error + 0.1 offset error (EoM_F463.jl), lag 10 1/s."""
    d = diffveh.make_driver(car, law="eom")
    assert float(d.steer_lag_s) == pytest.approx(0.1)
    length = float(car.a + car.b)
    n, dpsi, kappa = 0.4, 0.02, 0.01
    hand = length * kappa - 1.1 * dpsi - 0.1 * n
    limit = float(d.max_steer)
    got = float(_steer(d, car, n, dpsi, 20.0, 0.3, kappa))
    assert got == pytest.approx(limit * math.tanh(hand / limit), rel=1e-12)


def test_unknown_law_and_profile_are_rejected(car):
    with pytest.raises(ValueError, match="law 'pid'"):
        diffveh.make_driver(car, law="pid")
    with pytest.raises(ValueError, match="profile 'pro'"):
        diffveh.make_driver(car, profile="pro")


# --- the human: delay and lag ---------------------------------------------------------------


def _run_human(d, commands, dt):
    state = drv.initial_driver_state(commands[0], dt)
    out = []
    for c in commands:
        steer, state = drv.human_steer(d, state, jnp.asarray(c), dt)
        out.append(float(steer))
    return np.array(out)


def test_zero_delay_and_lag_pass_the_command_exactly(car):
    d = diffveh.make_driver(car, profile="machine")
    cmds = np.sin(np.arange(50) * 0.37) * 0.1
    np.testing.assert_array_equal(_run_human(d, cmds, 2e-3), cmds)


def test_reaction_delay_reads_the_past_with_linear_interpolation(car):
    dt = 2e-3
    cmds = 0.001 * np.arange(100.0) ** 1.5  # any non-linear ramp
    d = diffveh.make_driver(car, reaction_delay_s=3 * dt)
    out = _run_human(d, cmds, dt)
    np.testing.assert_allclose(out[3:], cmds[:-3], rtol=1e-12)
    d = diffveh.make_driver(car, reaction_delay_s=2.5 * dt)
    out = _run_human(d, cmds, dt)
    np.testing.assert_allclose(out[3:], 0.5 * (cmds[1:-2] + cmds[:-3]), rtol=1e-12)
    # before the history is filled the driver repeats its initial command
    assert out[0] == cmds[0]
    # the buffer holds the longest documented delay
    assert drv.history_length(dt) * dt > drv.MAX_REACTION_DELAY_S


def test_steering_lag_is_a_first_order_response(car):
    """Step of the command: delta_k = 1 - exp(-k dt / T) (the exact discretisation)."""
    dt, lag = 2e-3, 0.15
    d = diffveh.make_driver(car, steer_lag_s=lag)
    cmds = np.r_[0.0, np.ones(200)]
    out = _run_human(d, cmds, dt)
    k = np.arange(1, 201)
    np.testing.assert_allclose(out[1:], 1.0 - np.exp(-k * dt / lag), rtol=1e-12)
    # 63 % after one time constant
    assert out[round(lag / dt)] == pytest.approx(1 - math.exp(-1), rel=1e-9)


def test_human_steer_is_differentiable_in_delay_and_lag(car):
    dt = 2e-3
    cmds = jnp.asarray(np.sin(np.arange(120) * 0.05))

    def last(delay, lag):
        d = diffveh.make_driver(car, reaction_delay_s=delay, steer_lag_s=lag)
        state = drv.initial_driver_state(cmds[0], dt)

        def body(st, c):
            steer, st = drv.human_steer(d, st, c, dt)
            return st, steer

        _, out = jax.lax.scan(body, state, cmds)
        return jnp.sum(out)

    jax.test_util.check_grads(last, (0.1233, 0.08), order=1, modes=("fwd", "rev"), eps=1e-6)


def test_profiles_have_their_documented_limitations(car):
    machine = diffveh.make_driver(car, profile="machine")
    assert float(machine.reaction_delay_s) == 0.0 and float(machine.steer_lag_s) == 0.0
    delays = [
        float(diffveh.make_driver(car, profile=p).reaction_delay_s) for p in drv.HUMAN_PROFILES
    ]
    assert delays == sorted(delays) and delays[-1] <= drv.MAX_REACTION_DELAY_S
    for m in (1.0, 1.25, 1.5):
        t = diffveh.make_driver(car, profile=f"thesis-{m:g}" if m != 1.0 else "thesis-1.0")
        assert t.law == "thesis" and float(t.multipliers.mass) == m
    # --law and explicit settings win over the profile
    d = diffveh.make_driver(car, profile="thesis-1.25", law="heilmeier", reaction_delay_s=0.2)
    assert d.law == "heilmeier" and float(d.reaction_delay_s) == 0.2
    assert float(d.multipliers.mass) == 1.25
    for p in drv.PROFILES:
        drv.validate(diffveh.make_driver(car, profile=p))


def test_validate_rejects_out_of_range_delay_and_multipliers(car):
    with pytest.raises(ValueError, match="reaction_delay_s"):
        drv.validate(diffveh.make_driver(car, reaction_delay_s=0.5))
    with pytest.raises(ValueError, match="multiplier mass"):
        drv.validate(diffveh.make_driver(car, skill=0.1))


# ------------------------------------------------------------------ the limit driver (speed)


def test_feedforward_pedal_by_hand(car):
    d = diffveh.make_driver(car, profile="limit")
    assert d.speed_law == "feedforward" and d.aggression == 1.0
    mass, drive, brake, resist = 1200.0, 6000.0, 14000.0, 300.0
    # on the profile (no speed error): the force of the profile's acceleration plus drag
    got = drv.feedforward_pedal(d, mass, 20.0, 2.0, 20.0, resist, drive, brake)
    force = mass * 2.0 + resist
    w = 1.0 / (1.0 + math.exp(-force / 50.0))
    # (the smooth clip to [-1, 1] moves values inside it by < 2e-4)
    assert float(got) == pytest.approx(force * (w / drive + (1 - w) / brake), rel=2e-3)
    assert float(got) == pytest.approx(force / drive, rel=2e-3)  # far from the blend
    # braking: 1 m/s too fast and a -8 m/s^2 profile
    got = drv.feedforward_pedal(d, mass, 20.0, -8.0, 21.0, resist, drive, brake)
    force = mass * (-8.0 + float(d.speed_kp) * -1.0) + resist
    assert float(got) == pytest.approx(force / brake, rel=2e-3)
    # more force than the car has: a full pedal, never more
    assert float(drv.feedforward_pedal(d, mass, 20.0, 20.0, 20.0, 0.0, drive, brake)) <= 1.0


def test_slip_control_fades_the_throttle_and_each_wheels_brake_past_the_tyre_peak(car):
    d = diffveh.make_driver(car, profile="limit")
    driven = jnp.array([False, False, True, True])
    calm = jnp.full(4, 0.3)

    def control(pedal, rho):
        p, scale = drv.slip_control(d, pedal, rho, driven)
        return float(p), np.asarray(scale)

    assert control(0.8, calm)[0] == pytest.approx(0.8, rel=1e-9)
    p, scale = control(-0.8, calm)
    assert p == pytest.approx(-0.8, rel=1e-9) and np.all(scale == 1.0)
    spinning = jnp.array([0.3, 0.3, 0.3, d.slip_limit + drv.SLIP_CONTROL_WIDTH + 0.1])
    assert abs(control(0.8, spinning)[0]) < 1e-6  # traction control
    # ABS: the locking wheel's brake alone is released (four channels), the pedal kept
    locking_front = jnp.array([d.slip_limit + 0.5, 0.3, 0.3, 0.3])
    p, scale = control(-0.8, locking_front)
    assert p == pytest.approx(-0.8, rel=1e-9)
    np.testing.assert_allclose(scale, [0.0, 1.0, 1.0, 1.0], atol=1e-12)
    # half-way through the fade: smoothstep(1/2) = 1/2
    mid = jnp.array([0.3, d.slip_limit + 0.5 * drv.SLIP_CONTROL_WIDTH, 0.3, 0.3])
    assert control(-0.8, mid)[1][1] == pytest.approx(0.5, rel=1e-9)
    # a locking front wheel does not cut the throttle (it is not driven)
    assert control(0.8, locking_front)[0] == pytest.approx(0.8, rel=1e-6)


def test_profiles_carry_an_aggression_and_the_speed_law_is_checked(car):
    values = [diffveh.make_driver(car, profile=p).aggression for p in drv.HUMAN_PROFILES]
    assert values == sorted(values, reverse=True) and values[0] == 1.0
    with pytest.raises(ValueError, match="speed law"):
        diffveh.make_driver(car, speed_law="cruise")
    with pytest.raises(ValueError, match="aggression"):
        drv.validate(diffveh.make_driver(car, aggression=2.0))


def test_countersteer_acts_once_the_rear_tyres_pass_their_peak(car):
    """Nothing below the rear tyres' peak slip angle (the tyre model's own, at the static rear
    load), then the gain times the slip past it, towards the slide: a car whose rear slides
    out of a left turn (rear slip angle below -alpha_p, ISO) is steered right."""
    from diffveh.model import suspension, tire, wheel

    d = diffveh.make_driver(car, profile="limit")
    model = drv.internal_model(car)
    static = suspension.static_corner_loads(car.mass, car.a, car.b)
    ap = float(tire.peak_slip_angle(wheel.axle_tire(car.wheels), static)[3])
    assert float(model.rear_peak_slip) == pytest.approx(ap, rel=1e-9)
    assert 0.1 < ap < 0.25  # S1: ~10 deg
    u, b, r = 25.0, float(model.b), 0.3
    k = float(d.sideslip_gain)

    def cs(alpha_r):  # the lateral velocity that gives this rear slip angle
        return float(drv.countersteer(d, model, u, u * math.tan(alpha_r) + b * r, r))

    # below the peak: the softplus tail only (0.04 deg at 2 deg below it, 4 smoothing widths)
    assert abs(cs(-0.8 * ap)) < 1e-3 and abs(cs(0.5 * ap)) < 1e-5
    past = math.radians(5.0)
    # (rel 1e-3: the law's speed is smoothly bounded below, 25.003 m/s for 25)
    assert cs(-ap - past) == pytest.approx(-k * past, rel=2e-3)
    assert cs(ap + past) == pytest.approx(k * past, rel=2e-3)
    # steering against the yaw rate (stabilising): more yaw at the same lateral velocity
    v = u * math.tan(-ap - past) + b * r
    more_yaw = float(drv.countersteer(d, model, u, v, r + 0.1))
    assert more_yaw < cs(-ap - past)
    # off for the drivers without it (the humans, the thesis drivers)
    for name in ("machine", "expert", "average", "novice", "thesis-1.0"):
        assert float(diffveh.make_driver(car, profile=name).sideslip_gain) == 0.0
