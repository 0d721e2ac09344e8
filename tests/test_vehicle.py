"""Physics tests of the 10-DOF vehicle model (float64; conftest enables x64).

Each test compares against a value derived independently of the implementation (statics, the
linear bicycle model, the textbook load-transfer split, the roll-gradient formula), so that a
sign or factor error in the model makes it fail.
"""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

import diffveh
from diffveh.io import presets
from diffveh.model import balance, bicycle, equilibrium, pedals, suspension
from diffveh.model import vehicle as V
from diffveh.numerics import integrate
from diffveh.sim import steady_state

G = suspension.GRAVITY_MPS2

# The model jitted once for the checks below (the config static): called eagerly, each of its
# several hundred operations is compiled on its own the first time, seconds per test. The
# eager call is checked against the jitted one in test_jit_and_vmap_over_cars_match_a_loop.
evaluate = jax.jit(V.evaluate, static_argnames="config")
derivatives = jax.jit(V.derivatives, static_argnames="config")
outputs = jax.jit(V.outputs, static_argnames="config")


@pytest.fixture(scope="module")
def car():
    return presets.default_car()


def _max_abs(tree):
    return max(float(jnp.max(jnp.abs(leaf))) for leaf in jax.tree_util.tree_leaves(tree))


def _stack(trees):
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *trees)


@functools.partial(jax.jit, static_argnames=("n_steps",))
def _simulate(params, state, controls, dt, n_steps):
    """Fixed controls, explicit Euler (the lap's scheme; these checks are signs and mirror
    symmetry, which every consistent scheme keeps: RK4 compiled four times the model for
    nothing); returns the final state and the per-step pitch/roll/yaw/heave."""

    def rhs(y, t):
        return derivatives(y, controls, params)

    def observe(y, t):
        return jnp.stack([y.phi, y.theta, y.r, y.z, y.psi, y.y])

    return integrate.integrate(rhs, state, dt, n_steps, "euler", observe=observe)


# --------------------------------------------------------------------------------------------
# Statics
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["default", "understeer", "oversteer"])
def test_static_equilibrium_every_derivative_vanishes(name):
    p = diffveh.get_preset(name)
    ds, out = evaluate(equilibrium.static_state(p, 0.0), V.Controls.straight(), p)
    # Relative to g (accelerations), and to g / L for the angular accelerations: < 1e-9.
    for field in dataclasses.fields(ds):
        value = float(jnp.max(jnp.abs(getattr(ds, field.name))))
        assert value < 1e-9 * G, (field.name, value)
    m_g = float(p.mass) * G
    wheelbase = float(p.a + p.b)
    assert float(out.fz.sum()) == pytest.approx(m_g, rel=1e-12)
    assert float(out.fz[0] + out.fz[1]) == pytest.approx(m_g * float(p.b) / wheelbase, rel=1e-12)
    assert float(out.fz[2] + out.fz[3]) == pytest.approx(m_g * float(p.a) / wheelbase, rel=1e-12)
    assert float(out.fz[0]) == pytest.approx(float(out.fz[1]), rel=1e-14)
    np.testing.assert_allclose(np.asarray(out.f_jack), 0.0, atol=1e-12)


def test_static_equilibrium_with_other_springs_and_roll_centres(car):
    p = V.replace_fields(
        car,
        k_spring_front=car.suspension.k_spring_front * 1.7,
        h_rc_front=car.suspension.h_rc_front + 0.05,
    )
    p = balance.with_roll_front_share(p, 0.6)
    ds = derivatives(equilibrium.static_state(p, 0.0), V.Controls.straight(), p)
    assert _max_abs(ds) < 1e-9 * G


def test_straight_running_is_symmetric_and_shifts_cancel_left_to_right(car):
    """At speed, no steer: no lateral motion with a tyre without shifts (left/right symmetric
    model); with S1's shifts (S_h, S_v) the mirrored right tyres cancel the left ones: each
    tyre carries a small side force, the car none (no pull to one side)."""
    tp = car.wheels.tire
    no_shift = V.replace_fields(
        car, tire=dataclasses.replace(tp, a9=jnp.asarray(0.0), a10=jnp.asarray(0.0))
    )
    ds, out = evaluate(equilibrium.static_state(no_shift, 25.0), V.Controls.straight(), no_shift)
    for name in ("v", "r", "p", "phi", "y"):
        assert abs(float(getattr(ds, name))) < 1e-9, name
    assert float(ds.u) < 0  # drag and rolling resistance decelerate a coasting car
    assert float(out.drag) == pytest.approx(0.5 * 1.2 * 0.63 * 25.0**2, rel=1e-3)
    # Mirror symmetry under steer.
    s25 = equilibrium.static_state(no_shift, 25.0)
    d_pos = derivatives(s25, V.Controls.straight(0.01), no_shift)
    d_neg = derivatives(s25, V.Controls.straight(-0.01), no_shift)
    for name in ("v", "r", "p"):
        assert float(getattr(d_pos, name)) == pytest.approx(-float(getattr(d_neg, name)), rel=1e-12)
    # S1 has lateral shifts: every tyre carries a side force at zero slip (~5 N at 25 m/s,
    # the formula's S_h and S_v) ...
    ds_s1, out_s1 = evaluate(equilibrium.static_state(car, 25.0), V.Controls.straight(), car)
    fy = np.asarray(out_s1.fy_tire)
    assert np.all(np.abs(fy) > 1.0)
    # ... mirrored on the right: zero net side force, yaw and roll moment.
    assert fy[0] == pytest.approx(-fy[1], rel=1e-12) and fy[2] == pytest.approx(-fy[3], rel=1e-12)
    for name in ("v", "r", "p"):
        assert abs(float(getattr(ds_s1, name))) < 1e-9, name
    assert abs(float(out_s1.ay)) < 1e-9


# --------------------------------------------------------------------------------------------
# Signs
# --------------------------------------------------------------------------------------------


def test_positive_steer_turns_left_and_rolls_to_the_outside(car):
    steer = 0.03
    u0 = 15.0
    drive = jnp.array([0.0, 0.0, 60.0, 60.0])  # roughly holds the speed
    controls = V.Controls.straight(steer, drive_torque=drive)
    # 3 s in 2000 steps (1.5 ms): the step count of the pitch test below, one program
    s, _hist = _simulate(car, equilibrium.static_state(car, u0), controls, 1.5e-3, 2000)
    assert float(s.r) > 0.1  # yaw rate positive: counter-clockwise seen from above
    assert float(s.psi) > 0.3  # heading has turned left
    assert float(s.y) > 5.0  # and the car has moved to the left
    # Left turn: centrifugal load to the right; positive ISO roll = right side down.
    assert float(s.phi) > 0.005
    out = outputs(s, controls, car)
    assert float(out.fz[1]) > float(out.fz[0]) and float(out.fz[3]) > float(out.fz[2])
    assert float(out.ay) > 0  # acceleration towards the centre (left)
    # Negative steer mirrors everything (up to S1's small ply steer).
    s_neg, _ = _simulate(
        car, equilibrium.static_state(car, u0), V.Controls.straight(-steer, drive), 1.5e-3, 2000
    )
    assert float(s_neg.r) == pytest.approx(-float(s.r), rel=5e-3)
    assert float(s_neg.phi) == pytest.approx(-float(s.phi), rel=5e-3)


def test_nose_dips_under_braking_and_lifts_under_drive(car):
    s0 = equilibrium.static_state(car, 20.0)
    brake = V.Controls.straight(0.0, brake_torque=jnp.array([900.0, 900.0, 270.0, 270.0]))
    s_b, _hist_b = _simulate(car, s0, brake, 5e-4, 2000)  # 1 s
    drive = V.Controls.straight(0.0, drive_torque=jnp.array([0.0, 0.0, 900.0, 900.0]))
    s_d, _hist_d = _simulate(car, s0, drive, 5e-4, 2000)
    # ISO pitch is positive nose down.
    assert float(s_b.theta) > 0.003
    assert float(s_d.theta) < -0.003
    assert float(s_b.u) < 20.0 - 1.0 and float(s_d.u) > 20.0 + 1.0
    # Longitudinal load transfer: braking loads the front axle.
    out_b = outputs(s_b, brake, car)
    w = suspension.static_corner_loads(car.mass, car.a, car.b)
    assert float(out_b.fz[0]) > float(w[0]) + 100.0


# --------------------------------------------------------------------------------------------
# Linear limit: steady yaw-rate gain vs the bicycle model
# --------------------------------------------------------------------------------------------


def test_small_steer_yaw_rate_gain_matches_bicycle_model(car):
    """At 10, 20, 30 m/s and +-1 mrad of steer the steady yaw-rate gain is within 3 % of
    u / (L + K_us u^2) with axle cornering stiffness from the tyre BCD at static load.

    Drag and rolling resistance are set to zero: the bicycle model has no longitudinal force,
    and at 30 m/s the drag's pitch load transfer alone shifts the gain by ~4 %. The +-steer
    difference cancels the tyre's small ply-steer offset (S_h).
    """
    p = V.replace_fields(car, drag_area=jnp.asarray(0.0), rolling_resistance=jnp.asarray(0.0))
    speeds = jnp.array([10.0, 20.0, 30.0, 10.0, 20.0, 30.0])
    delta = 1e-3
    steers = jnp.array([delta] * 3 + [-delta] * 3)
    # Euler at 2 ms (the lap's scheme): a steady state is a root of the derivatives, the same
    # for every consistent one-step scheme, so the integrator does not enter the gain
    run = jax.vmap(
        lambda u, d: steady_state.hold_steer(p, u, d, duration_s=6.0, dt_s=2e-3, method="euler")
    )
    s = run(speeds, steers)
    psi_dot = (s.q * jnp.sin(s.phi) + s.r * jnp.cos(s.phi)) / jnp.cos(s.theta)
    gain = (psi_dot[:3] - psi_dot[3:]) / (2 * delta)
    u_final = 0.5 * (s.u[:3] + s.u[3:])
    expected = bicycle.yaw_rate_gain(p, u_final)
    np.testing.assert_allclose(np.asarray(u_final), [10.0, 20.0, 30.0], rtol=2e-3)
    np.testing.assert_allclose(np.asarray(gain), np.asarray(expected), rtol=0.03)
    # ... and the gain is not simply kinematic (u / L) at 30 m/s: the model must see K_us.
    assert abs(float(gain[2]) - 30.0 / float(p.a + p.b)) > 0.005 * float(gain[2])


# --------------------------------------------------------------------------------------------
# Steady cornering: load transfer, roll, jacking, balance
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def steady_turns(car):
    """Four steady turns on R = 100 m, vmapped: a_y = 4 m/s^2 with and without roll centres,
    and a_y = 6 m/s^2 at front roll shares 0.35 and 0.70."""
    no_rc = V.replace_fields(car, h_rc_front=jnp.asarray(0.0), h_rc_rear=jnp.asarray(0.0))
    cars = [
        car,
        no_rc,
        balance.with_roll_front_share(car, 0.35),
        balance.with_roll_front_share(car, 0.70),
    ]
    speeds = jnp.array([20.0, 20.0, 24.5, 24.5])
    # Euler at 2 ms (the lap's scheme): the steady turn is a root of the derivatives, the same
    # for every consistent one-step scheme (test_small_steer_yaw_rate_gain_...)
    # jitted as a whole: the eager vmap would dispatch the set-up around the rig op by op
    # (measured 13.9 s against 10.1 s, most of it compilation)
    run = jax.jit(
        jax.vmap(
            lambda p, u: steady_state.hold_circle(
                p, 100.0, u, duration_s=12.0, dt_s=2e-3, method="euler"
            )
        )
    )
    return cars, run(_stack(cars), speeds)


def _textbook_transfer(p, ay):
    """dFz per wheel, front and rear: m a_y / t [(h_cg - h_r) K_i / (K_f + K_r) + (l_j/L) h_ri]."""
    kf, kr = (float(k) for k in balance.roll_stiffness(p))
    m, a, b = float(p.mass), float(p.a), float(p.b)
    wheelbase = a + b
    sp = p.suspension
    h_r = (float(sp.h_rc_front) * b + float(sp.h_rc_rear) * a) / wheelbase
    arm = float(p.h_cg) - h_r
    front = (
        m
        * ay
        / float(sp.track_front)
        * (arm * kf / (kf + kr) + b / wheelbase * float(sp.h_rc_front))
    )
    rear = (
        m * ay / float(sp.track_rear) * (arm * kr / (kf + kr) + a / wheelbase * float(sp.h_rc_rear))
    )
    return front, rear


@pytest.mark.parametrize("index", [0, 1])
def test_lateral_load_transfer_matches_textbook_split(steady_turns, index):
    cars, (_state, out, _) = steady_turns
    p = cars[index]
    ay = float(out.ay[index])
    assert ay == pytest.approx(4.0, rel=0.02)
    fz = np.asarray(out.fz[index])
    # Left turn: the right wheels are the outer ones.
    measured_f = 0.5 * (fz[1] - fz[0])
    measured_r = 0.5 * (fz[3] - fz[2])
    front, rear = _textbook_transfer(p, ay)
    assert measured_f == pytest.approx(front, rel=0.05)
    assert measured_r == pytest.approx(rear, rel=0.05)
    assert float(fz.sum()) == pytest.approx(float(p.mass) * G, rel=1e-4)


@pytest.mark.parametrize("index", [0, 1])
def test_steady_roll_angle_matches_roll_gradient(steady_turns, index):
    cars, (state, out, _) = steady_turns
    p = cars[index]
    ay = float(out.ay[index])
    kf, kr = (float(k) for k in balance.roll_stiffness(p))
    wheelbase = float(p.a + p.b)
    sp = p.suspension
    h_r = (float(sp.h_rc_front) * float(p.b) + float(sp.h_rc_rear) * float(p.a)) / wheelbase
    expected = float(p.mass) * (float(p.h_cg) - h_r) * ay / (kf + kr)
    assert float(state.phi[index]) == pytest.approx(expected, rel=0.05)
    assert float(balance.roll_gradient(p)) * ay == pytest.approx(expected, rel=1e-12)


def test_jacking_lifts_the_body_in_a_turn_and_vanishes_without_roll_centres(steady_turns):
    _cars, (state, out, _) = steady_turns
    # With roll centres above ground the outer wheels' jacking wins: the body rises.
    assert float(state.z[0]) > 1e-3
    jack = np.asarray(out.f_jack[0])
    assert jack[1] > 0 and jack[3] > 0  # outer (right) wheels push the body up
    assert jack[0] < 0 and jack[2] < 0  # inner (left) wheels pull it down
    assert jack.sum() > 100.0
    # Zero roll-centre heights: no jacking force, heave ~0 (only pitch coupling, < 0.1 mm).
    np.testing.assert_allclose(np.asarray(out.f_jack[1]), 0.0, atol=1e-9)
    assert abs(float(state.z[1])) < 1e-4


def test_moving_roll_stiffness_forward_increases_understeer(steady_turns):
    _cars, (_state, out, steer) = steady_turns
    ay_lo, ay_hi = float(out.ay[2]), float(out.ay[3])
    assert ay_lo == pytest.approx(6.0, rel=0.02) and ay_hi == pytest.approx(ay_lo, rel=1e-3)
    # Same speed and radius: more steer = more understeer. Clearly more (> 0.1 deg).
    assert float(steer[3]) - float(steer[2]) > np.radians(0.1)
    # The mechanism: the front axle carries more of the load transfer.
    fz = np.asarray(out.fz)
    assert fz[3, 1] - fz[3, 0] > fz[2, 1] - fz[2, 0] + 300.0


# --------------------------------------------------------------------------------------------
# Normal-load fixed point
# --------------------------------------------------------------------------------------------


def test_jacking_fixed_point_is_converged_after_ten_passes(steady_turns, car):
    _cars, (state, _, steer) = steady_turns
    s = jax.tree_util.tree_map(lambda x: x[0], state)
    controls = V.Controls.straight(steer[0], drive_torque=jnp.array([0, 0, 100.0, 100.0]))
    out10 = outputs(s, controls, car, V.VehicleConfig(n_jacking_iter=10))
    out40 = outputs(s, controls, car, V.VehicleConfig(n_jacking_iter=40))
    out0 = outputs(s, controls, car, V.VehicleConfig(n_jacking_iter=0))
    np.testing.assert_allclose(np.asarray(out10.fz), np.asarray(out40.fz), atol=1e-6)
    np.testing.assert_allclose(np.asarray(out0.f_jack), 0.0, atol=0.0)
    assert float(jnp.max(jnp.abs(out10.fz - out0.fz))) > 10.0  # jacking matters


def test_jacking_loop_is_rolled_not_unrolled(car):
    """The jaxpr holds one rolled loop (fori_loop with static bounds lowers to a scan of
    length n + 1: n jacking passes and the final tyre evaluation as its last pass) whose
    body does not grow with the number of passes."""
    s = equilibrium.static_state(car, 20.0)
    c = V.Controls.straight(0.02)

    def jaxpr_text(n):
        cfg = V.VehicleConfig(n_jacking_iter=n)
        return str(jax.make_jaxpr(lambda s: V.derivatives(s, c, car, cfg))(s))

    t10, t30 = jaxpr_text(10), jaxpr_text(30)
    assert "length=11" in t10 and "length=31" in t30
    assert ("scan[" in t10) or ("while[" in t10)
    assert abs(len(t10) - len(t30)) < 10  # only the loop length differs


# --------------------------------------------------------------------------------------------
# Handling balance parameter
# --------------------------------------------------------------------------------------------


def test_with_roll_front_share_keeps_total_and_is_differentiable(car):
    total = sum(float(k) for k in balance.roll_stiffness(car))
    for share in (0.3, 0.5, 0.75):
        p = balance.with_roll_front_share(car, share)
        assert float(balance.roll_front_share(p)) == pytest.approx(share, rel=1e-12)
        assert sum(float(k) for k in balance.roll_stiffness(p)) == pytest.approx(total, rel=1e-12)
        assert float(p.suspension.k_arb_front) >= 0 and float(p.suspension.k_arb_rear) >= 0
    d = jax.grad(lambda s: balance.roll_front_share(balance.with_roll_front_share(car, s)))(0.6)
    assert float(d) == pytest.approx(1.0, rel=1e-12)
    kf_grad = jax.grad(lambda s: balance.with_roll_front_share(car, s).suspension.k_arb_front)(0.6)
    assert float(kf_grad) == pytest.approx(total, rel=1e-12)
    lo, hi = balance.achievable_roll_share_range(car)
    # the presets (0.28 .. 0.75) lie inside it at 85 kN m/rad of total roll stiffness
    assert lo <= presets.OVERSTEER_ROLL_FRONT_SHARE and hi >= presets.UNDERSTEER_ROLL_FRONT_SHARE


@pytest.mark.parametrize("share", [0.0, 1.0, -0.2, 0.1, 0.95, float("nan")])
def test_with_roll_front_share_rejects_unreachable_shares(car, share):
    with pytest.raises(ValueError, match="roll front share"):
        balance.with_roll_front_share(car, share)


def test_presets_differ_only_in_roll_distribution():
    base = presets.default_car()
    names = [n for n in V.field_names() if n != "tire"]
    for other in (presets.understeer_car(), presets.oversteer_car()):
        diff = [
            n
            for n in names
            if not np.array_equal(
                np.asarray(V.get_field(base, n)), np.asarray(V.get_field(other, n))
            )
        ]
        assert sorted(diff) == ["k_arb_front", "k_arb_rear"]
    names = presets.preset_names()
    share = {n: float(balance.roll_front_share(diffveh.get_preset(n))) for n in names}
    assert share["understeer"] > share["default"] > share["oversteer"]


# --------------------------------------------------------------------------------------------
# Gradients
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cornering_state(steady_turns):
    _, (state, _, steer) = steady_turns
    s = jax.tree_util.tree_map(lambda x: x[0], state)
    # Perturb the rates a little so that every term of the model is active.
    s = dataclasses.replace(s, w=s.w + 0.01, p=s.p + 0.02, q=s.q - 0.01, v=s.v + 0.05)
    controls = V.Controls(
        steer=steer[0],
        drive_torque=jnp.array([0.0, 0.0, 150.0, 160.0]),
        brake_torque=jnp.array([20.0, 20.0, 5.0, 5.0]),
    )
    return s, controls


def _flat(ds):
    return jnp.concatenate([jnp.ravel(x) for x in jax.tree_util.tree_leaves(ds)])


@pytest.mark.slow
def test_check_grads_with_respect_to_parameters(car, cornering_state):
    """Forward and reverse mode against central differences (order 1).

    Inputs are O(1) multipliers / the share itself, so that JAX's default step (1e-4 in
    float64) is a relative step; tolerances atol = rtol = 1e-4 (finite-difference error of the
    smooth model at that step is ~1e-7 relative)."""
    s, c = cornering_state

    def f(mass_scale, share, k_scale, h_scale):
        p = V.replace_fields(
            car,
            mass=car.mass * mass_scale,
            k_spring_front=car.suspension.k_spring_front * k_scale,
            h_rc_rear=car.suspension.h_rc_rear * h_scale,
        )
        p = balance.with_roll_front_share(p, share)
        return _flat(derivatives(s, c, p))

    args = (1.0, 0.55, 1.0, 1.0)
    check_grads(jax.jit(f), args, order=1, modes=("fwd", "rev"), atol=1e-4, rtol=1e-4)


@pytest.mark.slow
def test_check_grads_with_respect_to_state(car, cornering_state):
    s, c = cornering_state

    def f(u, v, r, phi, theta, z, omega, steer):
        state = dataclasses.replace(s, u=u, v=v, r=r, phi=phi, theta=theta, z=z, omega=omega)
        return _flat(derivatives(state, dataclasses.replace(c, steer=steer), car))

    args = (s.u, s.v, s.r, s.phi, s.theta, s.z, s.omega, c.steer)
    check_grads(jax.jit(f), args, order=1, modes=("fwd", "rev"), atol=1e-4, rtol=1e-4)


@jax.jit
def _low_speed_gradients(car, s, c):
    def loss_state(state):
        return jnp.sum(_flat(derivatives(state, c, car)) ** 2)

    def loss_params(mass, share, crr, drag):
        p = V.replace_fields(car, mass=mass, rolling_resistance=crr, drag_area=drag)
        return jnp.sum(_flat(derivatives(s, c, balance.with_roll_front_share(p, share))) ** 2)

    value = _flat(derivatives(s, c, car))
    g_state = _flat(jax.grad(loss_state)(s))
    g_params = jnp.stack(
        jax.grad(loss_params, argnums=(0, 1, 2, 3))(
            car.mass, 0.55, car.resistance.rolling_resistance, car.resistance.drag_area
        )
    )
    jac = jax.jacfwd(lambda u: _flat(derivatives(dataclasses.replace(s, u=u), c, car)))(s.u)
    return value, g_state, g_params, jac


@pytest.mark.parametrize(
    "speed, omega",
    [(0.0, 0.0), (0.0, 3.0), (0.3, 0.0), (-0.5, -1.0)],
    ids=["standstill", "spin", "creep", "reverse"],
)
@pytest.mark.slow
def test_gradients_are_finite_at_low_speed(car, speed, omega):
    """Values, reverse-mode gradients (state and parameters) and forward-mode Jacobian."""
    s = dataclasses.replace(equilibrium.static_state(car, speed), omega=jnp.full(4, omega))
    c = V.Controls.straight(
        0.1, drive_torque=jnp.array([0, 0, 50.0, 50.0]), brake_torque=jnp.full(4, 10.0)
    )
    for result in _low_speed_gradients(car, s, c):
        assert np.all(np.isfinite(np.asarray(result)))


# --------------------------------------------------------------------------------------------
# jit / vmap
# --------------------------------------------------------------------------------------------


def test_jit_and_vmap_over_cars_match_a_loop(car, cornering_state):
    s, c = cornering_state
    cars = [
        balance.with_roll_front_share(car, 0.3),
        balance.with_roll_front_share(car, 0.55),
        balance.with_roll_front_share(dataclasses.replace(car, mass=car.mass * 1.2), 0.7),
        V.replace_fields(car, h_rc_front=jnp.zeros(()), drag_area=jnp.zeros(())),  # float64
    ]
    # the loop runs the jitted single-car program (compared with the eager call below)
    single = jax.jit(V.derivatives, static_argnames="config")
    loop = [_flat(single(s, c, p, config=V.VehicleConfig())) for p in cars]
    batched = jax.jit(jax.vmap(V.derivatives, in_axes=(None, None, 0)))(s, c, _stack(cars))
    for i, expected in enumerate(loop):
        got = _flat(jax.tree_util.tree_map(lambda x, i=i: x[i], batched))
        np.testing.assert_allclose(np.asarray(got), np.asarray(expected), rtol=1e-12, atol=1e-9)
    eager = _flat(V.derivatives(s, c, car))
    jitted = single(s, c, car, config=V.VehicleConfig())
    np.testing.assert_allclose(np.asarray(_flat(jitted)), np.asarray(eager), rtol=1e-12, atol=1e-12)


def test_pedal_controls_drive_the_rear_wheels(car):
    s = equilibrium.static_state(car, 20.0)
    c = pedals.controls_from_pedals(car, s, 0.01, 0.5)
    assert float(c.drive_torque[0]) == 0.0 and float(c.drive_torque[2]) > 100.0
    c_b = pedals.controls_from_pedals(car, s, 0.0, -0.5)
    assert float(c_b.brake_torque.sum()) == pytest.approx(0.5 * float(car.brakes.brake_torque_max))
    ds = derivatives(s, c_b, car)
    # The brake torque first decelerates the wheels (the tyre force follows with the slip).
    # (The brake torque turns against the rotation through a smooth sign of width
    # VehicleConfig.omega_eps_rad_s: at 58 rad/s it carries 99.76 % of the torque.)
    omega = np.asarray(s.omega)
    sign = omega / np.sqrt(omega**2 + V.VehicleConfig().omega_eps_rad_s ** 2)
    expected = -np.asarray(c_b.brake_torque) * sign / float(car.wheels.wheel_inertia)
    np.testing.assert_allclose(np.asarray(ds.omega), expected, rtol=1e-3)


def test_float_type_is_preserved(car):
    """float32 parameters and state give float32 derivatives (no float64 constants inside);
    Python-float parameter overrides do not demote a float64 model to float32."""
    to32 = functools.partial(jax.tree_util.tree_map, lambda x: jnp.asarray(x, jnp.float32))
    p32 = to32(car)
    s32 = to32(equilibrium.static_state(car, 20.0))
    c32 = to32(V.Controls.straight(0.02, drive_torque=jnp.array([0.0, 0.0, 80.0, 80.0])))
    d32 = derivatives(s32, c32, p32)
    assert {x.dtype for x in jax.tree_util.tree_leaves(d32)} == {jnp.dtype(jnp.float32)}
    d64 = derivatives(equilibrium.static_state(car, 20.0), V.Controls.straight(0.02), car)
    assert float(d32.r) == pytest.approx(float(d64.r), rel=1e-4)
    weak = dataclasses.replace(car, a=1.1561957064, mass=1093.2952334674046)
    d_weak = derivatives(equilibrium.static_state(weak, 20.0), V.Controls.straight(0.02), weak)
    assert {x.dtype for x in jax.tree_util.tree_leaves(d_weak)} == {jnp.dtype(jnp.float64)}
    assert float(d_weak.r) == pytest.approx(float(d64.r), rel=1e-12)
