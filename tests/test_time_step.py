"""The largest stable time step (diffveh/sim/time_step.py; issue 27, case 9).

Before: ``diffveh lap --dt 0.01`` ran and called its lap valid, 1 s slower than at 2 ms, with
a peak lateral acceleration of 10.4 m/s^2 against 7.5 (explicit Euler past the stability
limit of the wheel-tyre modes). Now a step above the method's limit for the car is refused.
"""

from __future__ import annotations

import numpy as np
import pytest

import diffveh
from diffveh.cli.app import main
from diffveh.sim import time_step


@pytest.fixture(scope="module")
def car():
    return diffveh.get_preset("default")


def test_stability_limits_of_the_schemes_on_the_real_axis(car):
    # |R(z)| <= 1 on the negative real axis up to z = -2 (Euler, Heun) and -2.785 (RK4)
    lam = np.array([-100.0 + 0j])
    assert time_step.max_stable_dt(car, "euler", lam) == pytest.approx(0.02, rel=1e-9)
    assert time_step.max_stable_dt(car, "heun", lam) == pytest.approx(0.02, rel=1e-9)
    assert time_step.max_stable_dt(car, "rk4", lam) == pytest.approx(0.02785, rel=1e-3)
    # a complex pair: Euler keeps |1 + dt lambda| <= 1 up to dt = -2 Re(lambda) / |lambda|^2
    lam = np.array([-80.0 + 180.0j, -80.0 - 180.0j])
    assert time_step.max_stable_dt(car, "euler", lam) == pytest.approx(160.0 / (80**2 + 180**2))
    with pytest.raises(ValueError, match="expected one of euler, heun, rk4"):
        time_step.max_stable_dt(car, "midpoint")


def test_euler_limit_is_the_carcass_damping_at_rest_and_grows_with_speed(car):
    """The formula's closed form: Euler's limit is ``tau + |u| I_w / (C_k R^2)`` while the
    wheel-tyre pair is complex (at rest it is the carcass damping ratio tau)."""
    w = car.wheels
    tau = float(w.carcass_damping)
    at_rest = time_step.max_stable_dt(car, "euler", time_step.wheel_mode_eigenvalues(car, [0.0]))
    assert at_rest == pytest.approx(tau, rel=1e-6)
    lam20 = time_step.wheel_mode_eigenvalues(car, [20.0])
    assert np.all(np.abs(lam20.imag) > 0)  # still a complex pair at 20 m/s
    from diffveh.model import suspension, tire

    fz = np.asarray(suspension.static_corner_loads(car.mass, car.a, car.b))
    ck = float(tire.longitudinal_stiffness(w.tire, fz[0]))  # the front: the stiffer axle binds
    expected = tau + 20.0 * float(w.wheel_inertia) / (ck * float(w.wheel_radius) ** 2)
    assert time_step.max_stable_dt(car, "euler", lam20) == pytest.approx(expected, rel=1e-6)
    # every preset: the default 2 ms is inside every scheme's limit
    for name in diffveh.preset_names():
        for method in time_step.STABILITY:
            assert time_step.max_stable_dt(diffveh.get_preset(name), method) > 0.002


@pytest.mark.slow
def test_the_formula_is_the_whole_models_limit(car):
    """The wheel-tyre formula against the eigenvalues of the whole model's Jacobian (every
    state) at every checked speed, for the default car and one with lighter wheels and less
    carcass damping (a lower limit): within 1.5 % for every scheme."""
    from diffveh.model.vehicle import replace_fields

    light = replace_fields(car, wheel_inertia=0.5 * car.wheels.wheel_inertia, carcass_damping=0.002)
    for c in (car, light):
        lam = time_step.eigenvalues(c)
        for method in time_step.STABILITY:
            whole = time_step.max_stable_dt(c, method, lam)
            formula = time_step.max_stable_dt(c, method)
            assert formula == pytest.approx(whole, rel=0.015), (method, formula, whole)
    assert time_step.max_stable_dt(light, "euler") < 0.6 * time_step.max_stable_dt(car, "euler")


def test_the_command_line_refuses_a_step_above_the_limit(capsys):
    rc = main(["lap", "--track", "windsor_f463", "--dt", "0.01", "--dry-run"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "--dt 0.01: euler is unstable for this car's wheel-tyre modes above 4.00 ms" in err
    rc = main(["lap", "--track", "windsor_f463", "--dt", "0.006", "--method", "rk4", "--dry-run"])
    assert rc == 0  # RK4's limit is 6.6 ms
    rc = main(["sweep", "--track", "windsor_f463", "--param", "mass=1000,1100", "--dt", "0.005",
               "--dry-run"])  # fmt: skip
    assert rc == 2 and "--dt 0.005" in capsys.readouterr().err
