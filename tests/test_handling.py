"""Handling balance of the realistic car: the levers' signs, the linear model against the
10-DOF car, roll about the roll axis, mirror symmetry of a lap.

Every expected value comes from outside the code under test: the sign conventions of
Gillespie (1992, ch. 6) and Milliken & Milliken (1995, ch. 5), the linear model's own
formulas, and the mirror symmetry of the equations.
"""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffveh
from diffveh.driving import centreline
from diffveh.driving import driver as drv
from diffveh.driving import speed_profile as sp
from diffveh.io import presets
from diffveh.model import balance, bicycle, equilibrium
from diffveh.model import vehicle as V
from diffveh.numerics import integrate
from diffveh.sim import steady_state

DEG_PER_KN = math.pi / 180.0 / 1000.0


def _stack(trees):
    return jax.tree_util.tree_map(lambda *xs: jnp.stack(xs), *trees)


@pytest.fixture(scope="module")
def car():
    return presets.default_car()


@pytest.fixture(scope="module")
def lever_turns(car):
    """Steady turns on R = 100 m at 20 m/s (a_y = 4 m/s^2): the base car and one lever moved
    towards understeer each."""
    cars = {
        "base": car,
        "rear cornering stiffness +20 %": V.replace_fields(
            car, cornering_scale_rear=car.wheels.cornering_scale_rear * 1.2
        ),
        "front roll steer +0.1": V.replace_fields(
            car, roll_steer_front=car.steering.roll_steer_front + 0.1
        ),
        "rear roll steer +0.1": V.replace_fields(
            car, roll_steer_rear=car.steering.roll_steer_rear + 0.1
        ),
        "front compliance +0.1 deg/kN": V.replace_fields(
            car, compliance_steer_front=car.steering.compliance_steer_front + 0.1 * DEG_PER_KN
        ),
        "rear compliance +0.1 deg/kN": V.replace_fields(
            car, compliance_steer_rear=car.steering.compliance_steer_rear + 0.1 * DEG_PER_KN
        ),
    }
    run = jax.vmap(lambda p: steady_state.hold_circle(p, 100.0, 20.0, duration_s=10.0))
    _state, out, steer = run(_stack(list(cars.values())))
    return list(cars), cars, np.asarray(steer), np.asarray(out.ay)


@pytest.mark.slow
def test_every_lever_towards_understeer_needs_more_steer(lever_turns):
    names, cars, steer, ay = lever_turns
    np.testing.assert_allclose(ay, 4.0, rtol=0.02)
    base = steer[0]
    for i, name in enumerate(names[1:], start=1):
        # Same radius and speed: more steer = more understeer. Clearly more (> 0.05 deg).
        assert steer[i] - base > math.radians(0.05), name
        # And by what the linear model says the lever adds, within 20 %.
        added = float(bicycle.understeer_gradient(cars[name])) - float(
            bicycle.understeer_gradient(cars["base"])
        )
        assert steer[i] - base == pytest.approx(added * ay[i], rel=0.2), name


def test_weight_split_lever_moves_the_mass_centre_at_fixed_wheelbase(car):
    p = balance.with_weight_front_share(car, 0.45)
    assert float(p.a + p.b) == pytest.approx(float(car.a + car.b), rel=1e-12)
    assert float(balance.weight_front_share(p)) == pytest.approx(0.45, rel=1e-12)
    d = jax.grad(lambda s: balance.with_weight_front_share(car, s).b)(0.5)
    assert float(d) == pytest.approx(float(car.a + car.b), rel=1e-12)
    with pytest.raises(ValueError, match="weight front share"):
        balance.with_weight_front_share(car, 0.9)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["default", "understeer", "oversteer", "oversteer-linear"])
def test_linear_model_matches_the_measured_gradient(name):
    """ISO 4138 constant radius (R = 100 m), discrete-speed method: steady turns at
    a_y = 0.5, 1, 1.5, 2 m/s^2 (20 s each, vmapped); the slope of steer against a_y is
    within 10 % of the bicycle model's gradient, and so is the critical speed."""
    p = diffveh.get_preset(name)
    ays = np.array([0.5, 1.0, 1.5, 2.0])
    speeds = jnp.asarray(np.sqrt(ays * 100.0))
    _, out, steer = jax.vmap(lambda u: steady_state.hold_circle(p, 100.0, u, duration_s=20.0))(
        speeds
    )
    ay = np.asarray(out.ay)
    np.testing.assert_allclose(ay, ays, rtol=0.02)
    measured = float(np.polyfit(ay, np.asarray(steer), 1)[0])  # rad per m/s^2
    linear = float(bicycle.understeer_gradient(p))
    assert measured == pytest.approx(linear, rel=0.10)
    length = float(p.a + p.b)
    if linear < 0:
        assert math.sqrt(-length / measured) == pytest.approx(
            float(bicycle.critical_speed(p)), rel=0.10
        )
    else:
        assert measured > 0


# --------------------------------------------------------------------------------------------
# Roll about the roll axis
# --------------------------------------------------------------------------------------------


def _free_roll_frequency(p, speed, dt=5e-4, duration=3.0):
    """Free roll from an initial roll rate of 0.2 rad/s, no inputs: frequency [Hz] from the
    mean spacing of the first zero crossings of the roll angle."""
    s0 = dataclasses.replace(equilibrium.static_state(p, speed), p=jnp.asarray(0.2))
    c = V.Controls.straight()
    n = round(duration / dt)
    _, phi = jax.jit(
        lambda s: integrate.integrate(
            lambda y, t: V.derivatives(y, c, p), s, dt, n, "rk4", observe=lambda y, t: y.phi
        )
    )(s0)
    phi = np.asarray(phi)
    t = np.arange(1, phi.size + 1) * dt
    crossings = np.nonzero(np.diff(np.sign(phi - phi.mean())) != 0)[0][:6]
    assert crossings.size >= 4
    return 0.5 / float(np.mean(np.diff(t[crossings])))


def _textbook_roll_frequency(p, inertia):
    """Damped frequency [Hz] of ``inertia phi'' + c phi' + K phi = 0`` (suspension alone)."""
    k = sum(float(x) for x in balance.roll_stiffness(p))
    sp_ = p.suspension
    c = 2 * float(sp_.c_damper_front) * (float(sp_.track_front) / 2) ** 2
    c += 2 * float(sp_.c_damper_rear) * (float(sp_.track_rear) / 2) ** 2
    wn = math.sqrt(k / inertia)
    zeta = c / (2 * math.sqrt(k * inertia))
    return wn * math.sqrt(1 - zeta * zeta) / (2 * math.pi)


@pytest.mark.slow
def test_body_rolls_about_the_roll_axis_when_the_tyres_hold_the_roll_centres(car):
    """The wheels are linked to the body at the roll centres: with laterally stiff tyres
    (cornering stiffness x 20, which holds the roll centres in place) the free roll at speed
    has the frequency about the roll axis, inertia I_xx + m h'^2 (parallel-axis theorem;
    2.10 Hz for the default car), not the one about the mass centre (2.97 Hz). Roll and
    compliance steer are switched off so that the roll does not steer the car."""
    zero = jnp.asarray(0.0)
    stiff = V.replace_fields(
        car,
        cornering_scale_front=car.wheels.cornering_scale_front * 20.0,
        cornering_scale_rear=car.wheels.cornering_scale_rear * 20.0,
        roll_steer_front=zero,
        roll_steer_rear=zero,
        compliance_steer_front=zero,
        compliance_steer_rear=zero,
    )
    h = float(car.h_cg) - float(balance.roll_axis_height(car))
    f_axis = _textbook_roll_frequency(car, float(car.i_xx) + float(car.mass) * h * h)
    f_cg = _textbook_roll_frequency(car, float(car.i_xx))
    f = _free_roll_frequency(stiff, 20.0)
    assert f == pytest.approx(f_axis, rel=0.05)
    assert f < 0.8 * f_cg


# --------------------------------------------------------------------------------------------
# Mirror symmetry of a lap
# --------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_mirrored_track_gives_a_mirrored_lap(car):
    xy = centreline.stadium_points(250.0, 50.0)
    n = len(xy)
    width = np.full(n, 4.0)
    ccw = centreline.process(xy, width, width, correct_widths=False)
    # Mirror in y: the same circuit, driven clockwise from the mirrored start point.
    mirrored = np.stack([xy[:, 0], -xy[:, 1]], axis=1)
    cw = centreline.process(mirrored, width, width, correct_widths=False)
    cfg = diffveh.SimConfig(dt=2e-3, method="euler", record_every=5)
    limits = sp.SpeedProfileParams(a_lat_max=6.0, v_max=30.0)
    d = diffveh.make_driver(car)
    a = diffveh.simulate_lap(car, d, ccw, limits, cfg)
    b = diffveh.simulate_lap(car, d, cw, limits, cfg)
    assert bool(a.summary.completed) and bool(b.summary.completed)
    # Exact mirror symmetry (mirrored tyres, mirrored track): equal to rounding error. Tyre
    # shifts (S_h, S_v) of one sign on all four tyres would break it.
    assert float(b.summary.lap_time) == pytest.approx(float(a.summary.lap_time), abs=1e-9)
    assert float(b.summary.rms_offset) == pytest.approx(float(a.summary.rms_offset), rel=1e-9)
    k = (
        min(int(np.sum(np.asarray(a.history.active))), int(np.sum(np.asarray(b.history.active))))
        - 1
    )
    np.testing.assert_allclose(
        np.asarray(b.history.offset)[:k], -np.asarray(a.history.offset)[:k], atol=1e-9
    )
    np.testing.assert_allclose(
        np.asarray(b.history.yaw_rate)[:k], -np.asarray(a.history.yaw_rate)[:k], atol=1e-9
    )


# --------------------------------------------------------------------------------------------
# The levers in the sweep and the optimiser; low speed
# --------------------------------------------------------------------------------------------

LEVERS = (
    "weight_front_share",
    "cornering_scale_front",
    "cornering_scale_rear",
    "roll_steer_front",
    "roll_steer_rear",
    "compliance_steer_front",
    "compliance_steer_rear",
)


def test_every_lever_is_a_bounded_differentiable_parameter_of_the_optimiser(car):
    from diffveh.sim import parameters
    from optimise import space

    s = space.Space.create(("roll_front_share", *LEVERS), car)
    for name, lo, hi in zip(s.names, s.lo, s.hi, strict=True):
        assert lo < hi, name
    d = diffveh.make_driver(car)
    limits = sp.SpeedProfileParams()
    values = parameters.current_values(car, d, limits, s.names)
    assert values["weight_front_share"] == pytest.approx(float(balance.weight_front_share(car)))

    def k_us(x):
        new_car, new_drv, _ = parameters.apply(dict(zip(s.names, x, strict=True)), car, d, limits)
        # the driver's internal model follows the car it drives
        return bicycle.understeer_gradient(new_car), drv.internal_model(
            new_car, new_drv.multipliers
        ).understeer_gradient()

    x0 = jnp.array([values[n] for n in s.names])
    k_true, k_int = k_us(x0)
    assert float(k_int) == pytest.approx(float(k_true), rel=1e-12)
    grad = np.asarray(jax.grad(lambda x: k_us(x)[0])(x0))
    assert np.all(np.isfinite(grad))
    g = dict(zip(s.names, grad, strict=True))
    # Signs (Gillespie 1992 ch. 6): more rear cornering stiffness, roll understeer and
    # compliance understeer all add understeer; more front cornering stiffness removes it.
    for name in ("cornering_scale_rear", "roll_steer_front", "roll_steer_rear"):
        assert g[name] > 0, name
    assert g["compliance_steer_front"] > 0 and g["compliance_steer_rear"] > 0
    assert g["cornering_scale_front"] < 0
    # The roll split does not move the linear gradient (it acts through load transfer).
    assert abs(g["roll_front_share"]) < 1e-12


def test_sweep_grid_accepts_the_levers_and_rejects_values_out_of_range(car):
    from diffveh.sim import batch

    grid = {
        "cornering_scale_rear": [0.9, 1.2],
        "roll_steer_front": [0.0, 0.1],
        "compliance_steer_front": [0.0, 0.2 * DEG_PER_KN],
        "weight_front_share": [0.45, 0.55],
    }
    checked = batch.check_grid(grid, car)
    assert sorted(checked) == sorted(grid)
    with pytest.raises(ValueError, match="cornering_scale_rear"):
        batch.check_grid({"cornering_scale_rear": [5.0]}, car)
    with pytest.raises(ValueError, match="weight_front_share"):
        batch.check_grid({"weight_front_share": [0.9]}, car)


@pytest.mark.release
def test_car_held_at_5_mps_on_a_straight_is_steady(car):
    """Low speed, where the instantaneous slips used to chatter: with the PI speed hold the
    state after 25 s and after 26 s agree (no limit cycle) with either integrator."""
    for method, dt in (("euler", 2e-3), ("rk4", 1e-3)):
        a = steady_state.hold_steer(car, 5.0, 0.0, duration_s=25.0, dt_s=dt, method=method)
        b = steady_state.hold_steer(car, 5.0, 0.0, duration_s=26.0, dt_s=dt, method=method)
        assert float(a.u) == pytest.approx(5.0, abs=0.01), method
        assert float(b.u) == pytest.approx(float(a.u), abs=1e-4), method
        np.testing.assert_allclose(np.asarray(b.omega), np.asarray(a.omega), atol=1e-3)
        np.testing.assert_allclose(np.asarray(b.slip_long), np.asarray(a.slip_long), atol=1e-5)
        assert abs(float(b.r)) < 1e-6 and abs(float(b.v)) < 1e-6, method
