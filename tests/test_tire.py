"""Tests of the Pacejka '89 tyre (diffveh.model.tire), docs/physics.md sec. 2."""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from diffveh.io.tire_sets import load_tire_set, tire_set_names
from diffveh.model import tire
from diffveh.model.tire import (
    TireParams,
    combined,
    cornering_stiffness,
    forces,
    longitudinal_stiffness,
    peak_forces,
    peak_slips,
    pure_lateral,
    pure_longitudinal,
    slips,
    utilisation,
)

DEG = np.pi / 180.0

# Set S1 as printed in the source table (params-source/pacejka89-classic-sets), typed in here
# independently of the csv reader.
S1_TABLE = dict(a1=-49.0, a2=1216.0, a9=-0.002, a10=0.0, b1=-48.0, b2=1338.0, b9=0.0, b10=0.0)


@pytest.fixture(scope="module")
def s1():
    return load_tire_set("S1")


def no_shifts(p: TireParams) -> TireParams:
    """The set with every shift that survives zero camber set to zero."""
    return dataclasses.replace(p, a9=0.0, a10=0.0, a12=0.0, a13=0.0, b9=0.0, b10=0.0)


# --------------------------------------------------------------------------------------------
# Spot values and signs
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("alpha_deg", "fy_n"), [(1.0, 1022.9), (5.0, 3607.4), (10.0, 4078.2)])
def test_lateral_spot_values_iso_sign(s1, alpha_deg, fy_n):
    fy = float(pure_lateral(s1, alpha_deg * DEG, 4000.0))
    assert fy == pytest.approx(-fy_n, abs=0.1)  # positive slip angle -> negative Fy (ISO)
    _, fy_c = forces(s1, alpha_deg * DEG, 0.0, 4000.0)
    assert float(fy_c) == pytest.approx(-fy_n, abs=0.1)
    assert float(pure_lateral(s1, -alpha_deg * DEG, 4000.0)) > 0.0


@pytest.mark.parametrize(("kappa_pct", "fx_n"), [(2.0, 3030.9), (10.0, 4580.0)])
def test_longitudinal_spot_values(s1, kappa_pct, fx_n):
    assert float(pure_longitudinal(s1, kappa_pct / 100.0, 4000.0)) == pytest.approx(fx_n, abs=0.1)
    fx_c, _ = forces(s1, 0.0, kappa_pct / 100.0, 4000.0)
    assert float(fx_c) == pytest.approx(fx_n, abs=0.1)
    assert float(pure_longitudinal(s1, -kappa_pct / 100.0, 4000.0)) < 0.0  # braking


def test_odd_symmetry_without_shifts(s1):
    p = no_shifts(s1)
    alpha = jnp.linspace(0.0, 25.0, 51) * DEG
    kappa = jnp.linspace(0.0, 0.6, 51)
    for fz in (1500.0, 4000.0, 7000.0):
        np.testing.assert_allclose(pure_lateral(p, -alpha, fz), -pure_lateral(p, alpha, fz))
        np.testing.assert_allclose(
            pure_longitudinal(p, -kappa, fz), -pure_longitudinal(p, kappa, fz)
        )
        fx, fy, u = combined(p, alpha, kappa, fz)
        fx_m, fy_m, u_m = combined(p, -alpha, -kappa, fz)
        np.testing.assert_allclose(fx_m, -fx, atol=1e-9)
        np.testing.assert_allclose(fy_m, -fy, atol=1e-9)
        np.testing.assert_allclose(u_m, u, atol=1e-12)
    # ... while the real set is not odd: its shift a9 Fz is visible at small slip.
    d = pure_lateral(s1, -0.1 * DEG, 4000.0) + pure_lateral(s1, 0.1 * DEG, 4000.0)
    assert abs(float(d)) > 1.0


# --------------------------------------------------------------------------------------------
# Peaks
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("fz_kn", [2.0, 4.0, 6.0])
def test_peaks_match_dense_sweep_and_table(s1, fz_kn):
    t = S1_TABLE
    fz_n = fz_kn * 1000.0
    dy_table = (t["a1"] * fz_kn + t["a2"]) * fz_kn  # D = (a1 Fz + a2) Fz, S_v = 0 here
    dx_table = (t["b1"] * fz_kn + t["b2"]) * fz_kn
    fxp, fyp = peak_forces(s1, fz_n)
    assert float(fxp) == pytest.approx(dx_table, abs=1e-6)
    assert float(fyp) == pytest.approx(dy_table, abs=0.01)

    alpha = jnp.linspace(0.0, 30.0, 30001) * DEG  # 0.001 deg
    fy = -pure_lateral(s1, alpha, fz_n)
    kappa = jnp.linspace(0.0, 0.5, 50001)  # 0.001 %
    fx = pure_longitudinal(s1, kappa, fz_n)
    kp, ap = peak_slips(s1, fz_n)
    assert float(jnp.max(fy)) == pytest.approx(dy_table, abs=1e-3)
    assert float(jnp.max(fx)) == pytest.approx(dx_table, abs=1e-3)
    assert float(alpha[jnp.argmax(fy)]) == pytest.approx(float(ap), abs=0.001 * DEG)
    assert float(kappa[jnp.argmax(fx)]) == pytest.approx(float(kp), abs=1e-5)
    # the peak lies inside the sweep, not at its end
    assert 0.0 < float(ap) < 20 * DEG and 0.0 < float(kp) < 0.4


@pytest.mark.parametrize("name", ["S1", "S2", "S3"])
@pytest.mark.parametrize("fz_n", [500.0, 2000.0, 4000.0, 6000.0])
@pytest.mark.parametrize("camber_deg", [0.0, 2.0])
def test_peak_slips_are_stationary_points(name, fz_n, camber_deg):
    # The Newton solution is the peak: dF/dslip vanishes there (also with shifts and S_v).
    p = load_tire_set(name)
    g = camber_deg * DEG
    kp, ap = peak_slips(p, fz_n, g)
    dfy = jax.grad(pure_lateral, argnums=1)(p, ap, fz_n, g)
    dfx = jax.grad(pure_longitudinal, argnums=1)(p, kp, fz_n)
    d2fy = jax.grad(jax.grad(pure_lateral, argnums=1), argnums=1)(p, ap, fz_n, g)
    d2fx = jax.grad(jax.grad(pure_longitudinal, argnums=1), argnums=1)(p, kp, fz_n)
    assert float(d2fy) > 0.0 and float(d2fx) < 0.0  # a maximum of |F|
    # one Newton step on dF/dslip from the solution moves it by a negligible amount
    # (1e-7: the smooth bounds on C and E in the solver shift it by ~1e-8 relative)
    assert abs(float(dfy / d2fy)) < 1e-7 * float(ap)
    assert abs(float(dfx / d2fx)) < 1e-7 * float(kp)
    fxp, fyp = peak_forces(p, fz_n, g)
    assert float(pure_longitudinal(p, kp, fz_n)) == pytest.approx(float(fxp), abs=1e-6)
    # the curve reaches D + S_v there (the side where S_v adds, as checked by the sign)
    fy_at_peak = -float(pure_lateral(p, ap, fz_n, g))
    assert fy_at_peak <= float(fyp) + 1e-6
    _, _, fz_kn, gamma_deg = tire._formula_units(0.0, 0.0, fz_n, g)
    sv = float(tire._lateral_curve(p, fz_kn, gamma_deg).sv)
    assert fy_at_peak == pytest.approx(float(fyp) - (abs(sv) - sv), abs=1e-2)


# --------------------------------------------------------------------------------------------
# Combined slip
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["S1", "S2", "S3", "S3b"])
@pytest.mark.parametrize("camber_deg", [0.0, -3.0, 3.0])
def test_combined_never_exceeds_pure_peaks(name, camber_deg):
    p = load_tire_set(name)
    a, k, f = jnp.meshgrid(
        jnp.linspace(-30.0, 30.0, 41) * DEG,
        jnp.linspace(-1.0, 1.0, 41),
        jnp.array([300.0, 2000.0, 4000.0, 6000.0, 8000.0]),
        indexing="ij",
    )
    g = camber_deg * DEG
    fx, fy, u = combined(p, a, k, f, g)
    fxp, fyp = peak_forces(p, f, g)
    assert bool(jnp.all(jnp.abs(fx) <= fxp * (1 + 1e-12)))
    assert bool(jnp.all(jnp.abs(fy) <= fyp * (1 + 1e-12)))
    # friction ellipse of the core curves (the vertical shift removed)
    _, _, fz_kn, gamma_deg = tire._formula_units(0.0, 0.0, f, g)
    cy = tire._lateral_curve(p, fz_kn, gamma_deg)
    cx = tire._longitudinal_curve(p, fz_kn)
    ellipse = (fx / cx.d) ** 2 + ((-fy - cy.sv) / cy.d) ** 2
    assert float(jnp.max(ellipse)) <= 1.0 + 1e-12
    # some grid point is at (or very near) the limit: the test is not vacuous
    assert float(jnp.max(ellipse)) > 0.99
    if camber_deg == 0.0 and name == "S1":  # S_v = 0: resultant and utilisation within 1
        assert float(jnp.max((fx / fxp) ** 2 + (fy / fyp) ** 2)) <= 1.0 + 1e-9
        assert float(jnp.max(u)) <= 1.0 + 1e-9


def test_combined_recovers_pure_slip(s1):
    alpha = jnp.linspace(-20.0, 20.0, 81) * DEG
    kappa = jnp.linspace(-0.5, 0.5, 81)
    for fz in (1000.0, 4000.0, 7000.0):
        # S1 has no longitudinal shift: kappa = 0 gives pure lateral slip, both signs.
        _, fy, _ = combined(s1, alpha, 0.0, fz)
        np.testing.assert_allclose(fy, pure_lateral(s1, alpha, fz), rtol=0, atol=1e-6)
        # alpha = -S_hy (zero shifted lateral slip) gives pure longitudinal slip exactly ...
        sh_deg = S1_TABLE["a9"] * fz / 1000.0 + S1_TABLE["a10"]
        fx, _, _ = combined(s1, -sh_deg * DEG, kappa, fz)
        np.testing.assert_allclose(fx, pure_longitudinal(s1, kappa, fz), rtol=0, atol=1e-6)
        # ... and alpha = 0 to second order in S_hy / alpha_peak (<< 0.1 N)
        fx0, _, _ = combined(s1, 0.0, kappa, fz)
        np.testing.assert_allclose(fx0, pure_longitudinal(s1, kappa, fz), rtol=0, atol=0.05)
    for kappa_spot in (0.02, 0.10):
        fx_spot, _, _ = combined(s1, 0.0, kappa_spot, 4000.0)
        fx_pure = pure_longitudinal(s1, kappa_spot, 4000.0)
        assert float(fx_spot) == pytest.approx(float(fx_pure), abs=0.01)
    # a set with a longitudinal shift: zero *shifted* slip recovers pure lateral
    p3 = load_tire_set("S3")
    sh_x = (float(p3.b9) * 4.0 + float(p3.b10)) / 100.0
    _, fy3, _ = combined(p3, alpha, -sh_x, 4000.0)
    np.testing.assert_allclose(fy3, pure_lateral(p3, alpha, 4000.0), rtol=0, atol=1e-6)


def test_combined_slip_reduces_forces(s1):
    a = 4.0 * DEG
    _, fy_pure, _ = combined(s1, a, 0.0, 4000.0)
    _, fy_brake, _ = combined(s1, a, -0.08, 4000.0)
    fx_brake_pure, _, _ = combined(s1, 0.0, -0.08, 4000.0)
    fx_brake, _, _ = combined(s1, a, -0.08, 4000.0)
    assert abs(float(fy_brake)) < 0.8 * abs(float(fy_pure))
    assert abs(float(fx_brake)) < abs(float(fx_brake_pure))
    assert float(fy_brake) < 0.0 and float(fx_brake) < 0.0  # signs kept


def test_utilisation_is_one_at_the_peak(s1):
    kp, ap = peak_slips(s1, 4000.0)
    assert float(utilisation(s1, ap, 0.0, 4000.0)) == pytest.approx(1.0, abs=1e-6)
    assert float(utilisation(s1, 0.0, kp, 4000.0)) == pytest.approx(1.0, abs=1e-4)
    assert float(utilisation(s1, 0.0, 0.0, 4000.0)) < 1e-2
    assert float(utilisation(s1, 0.5 * ap, 0.5 * kp, 4000.0)) < 1.0
    # combined slip at the peak of both: rho = sqrt(2), past the peak, but well used
    assert 0.9 < float(utilisation(s1, ap, kp, 4000.0)) < 1.0
    # Fy/Fy_peak matches the forces it is made of
    fx, fy, u = combined(s1, 3 * DEG, 0.04, 3000.0)
    fxp, fyp = peak_forces(s1, 3000.0)
    assert float(u) == pytest.approx(float(jnp.hypot(fx / fxp, fy / fyp)), abs=1e-6)


# --------------------------------------------------------------------------------------------
# Smoothness: finite values and gradients everywhere
# --------------------------------------------------------------------------------------------


@jax.jit
def _combined_stacked(p, alpha, kappa, fz, gamma):
    """``combined`` as one array, jitted with the coefficients traced: the derivative checks
    below share its programs across coefficient sets and points."""
    return jnp.stack(combined(p, alpha, kappa, fz, gamma))


def _stacked(p):
    return functools.partial(_combined_stacked, p)


@pytest.mark.parametrize("name", ["S1", "S3"])
@pytest.mark.parametrize(
    "point",
    [
        (3.0 * DEG, 0.05, 4000.0, 0.01),
        (-8.0 * DEG, -0.2, 2500.0, -0.03),
        (0.5 * DEG, 0.0, 6e3, 0.005),
    ],
)
def test_gradients_match_finite_differences(name, point):
    p = load_tire_set(name)
    args = tuple(jnp.asarray(x, dtype=float) for x in point)
    check_grads(_stacked(p), args, order=1, modes=("fwd", "rev"), eps=1e-6)
    # and with respect to the coefficients
    check_grads(
        lambda q: _combined_stacked(q, *args), (p,), order=1, modes=("fwd", "rev"), eps=1e-6
    )


def test_peak_slips_gradients_match_finite_differences(s1):
    check_grads(lambda f: jnp.stack(peak_slips(s1, f, 0.01)), (3000.0,), order=1)
    check_grads(lambda q: jnp.stack(peak_slips(q, 3000.0)), (s1,), order=1)


KINKS = [
    (0.0, 0.0, 4000.0, 0.0),  # zero slip, zero camber
    (0.0, 0.0, 0.0, 0.0),  # zero load, zero slip
    (5.0 * DEG, 0.1, 0.0, 0.0),  # zero load with slip
    (5.0 * DEG, 0.1, 0.0, 0.02),
    (0.0, 0.3, 4000.0, 0.0),
    (30.0 * DEG, 0.0, 1e-3, 0.0),  # nearly unloaded
]


@jax.jit
def _kink_derivatives(p, args):
    """Value, jacfwd and jacrev in the slips, load and camber, jacrev in the coefficients and
    the load derivative of the peak slips and forces: one program for every coefficient set
    and point (the coefficients are traced), so the 24 cases below compile once."""
    f = _stacked(p)
    return (
        f(*args),
        jax.jacfwd(f, argnums=(0, 1, 2, 3))(*args),
        jax.jacrev(f, argnums=(0, 1, 2, 3))(*args),
        jax.jacrev(lambda q: _combined_stacked(q, *args))(p),
        [
            jax.jacfwd(lambda fz, fn=fn: jnp.stack(fn(p, fz)))(args[2])
            for fn in (peak_slips, peak_forces)
        ],
    )


@pytest.mark.parametrize("name", ["S1", "S2", "S3", "S3b"])
@pytest.mark.parametrize("point", KINKS)
def test_finite_values_and_gradients_at_kinks(name, point):
    p = load_tire_set(name)
    args = tuple(jnp.asarray(x, dtype=float) for x in point)
    value, *derivatives = _kink_derivatives(p, args)
    assert bool(jnp.all(jnp.isfinite(value)))
    for group in derivatives:
        leaves = jax.tree.leaves(group)
        assert leaves and all(bool(jnp.all(jnp.isfinite(x))) for x in leaves)


def test_smooth_through_zero_camber(s1):
    # |gamma| in BCD is smoothed: dFy/dgamma has no jump at gamma = 0 (a raw abs would jump
    # by 2 x the a5 sensitivity, about 970 N/rad here).
    dfy = jax.grad(pure_lateral, argnums=3)
    a = 5.0 * DEG
    jump = float(dfy(s1, a, 4000.0, 1e-12) - dfy(s1, a, 4000.0, -1e-12))
    p = dataclasses.replace(s1, a111=0.0, a112=0.0, a8=0.0)  # only the a5 |gamma| term left
    one_sided = float(dfy(p, a, 4000.0, 0.01))
    assert abs(one_sided) > 100.0
    assert abs(jump) < 1e-3 * abs(one_sided)


def test_forces_vanish_at_zero_load(s1):
    fx, fy, u = combined(s1, 5 * DEG, 0.1, 0.0, 0.02)
    assert float(fx) == 0.0 and float(fy) == 0.0
    # continuous: a tiny load gives a tiny force, and the utilisation is the Fz -> 0+ limit
    fx1, fy1, u1 = combined(s1, 5 * DEG, 0.1, 1.0, 0.02)
    assert abs(float(fx1)) < 2.0 and abs(float(fy1)) < 2.0
    assert float(u) == pytest.approx(float(u1), abs=1e-3) and 0.5 < float(u) < 1.1
    assert float(combined(s1, 0.0, 0.0, 0.0)[2]) == 0.0


def test_zero_load_gradients_are_the_limits(s1):
    # dF/dFz at zero load is the finite one-sided limit, not 0/0
    g0 = jax.grad(lambda f: combined(s1, 5 * DEG, 0.1, f)[1])(0.0)
    g1 = jax.grad(lambda f: combined(s1, 5 * DEG, 0.1, f)[1])(50.0)
    assert np.isfinite(float(g0)) and float(g0) < 0.0
    assert float(g0) == pytest.approx(float(g1), rel=0.1)


# --------------------------------------------------------------------------------------------
# Slips from kinematics
# --------------------------------------------------------------------------------------------


def test_slips_sign_conventions(s1):
    r = 0.3
    _, k_drive = slips(20.0, 0.0, 1.05 * 20.0 / r, r)  # wheel faster than the ground
    _, k_brake = slips(20.0, 0.0, 0.9 * 20.0 / r, r)
    a_free, k_free = slips(20.0, 0.0, 20.0 / r, r)
    assert float(k_drive) > 0.0 and float(k_brake) < 0.0
    assert float(k_free) == pytest.approx(0.0, abs=1e-12) and float(a_free) == 0.0
    assert float(pure_longitudinal(s1, k_drive, 4000.0)) > 0.0  # drives forward
    # contact point sliding left: positive slip angle, force to the right (opposes sliding)
    for vx in (20.0, -20.0):  # also when reversing
        a, _ = slips(vx, 1.0, vx / r, r)
        assert float(a) > 0.0
        fy = pure_lateral(s1, a, 4000.0)
        assert float(fy) < 0.0  # opposite to vy > 0
    # textbook values at speed (regularisation error ~ v_eps^2 / (2 vx^2))
    a, k = slips(30.0, -1.5, 1.02 * 30.0 / r, r)
    assert float(a) == pytest.approx(np.arctan(-1.5 / 30.0), rel=1e-3)
    assert float(k) == pytest.approx(0.02, rel=1e-3)


@jax.jit
def _slips_and_forces(p, vx, vy, om, r):
    """Slips and forces at 3 kN as one array (jitted once for the five states below)."""
    a, k = slips(vx, vy, om, r)
    return jnp.stack([a, k, *forces(p, a, k, 3000.0)])


@pytest.mark.parametrize(
    "state", [(0.0, 0.0, 0.0), (0.0, 0.0, 30.0), (0.0, 0.7, 0.0), (-0.2, 0.0, 0.0), (5, 0, 0)]
)
def test_slips_finite_at_zero_speed(s1, state):
    vx, vy, om = state
    args = tuple(jnp.asarray(x, dtype=float) for x in (vx, vy, om, 0.3))
    a, k = slips(*args)
    assert bool(jnp.isfinite(a)) and bool(jnp.isfinite(k))
    f = functools.partial(_slips_and_forces, s1)

    for jac in (jax.jacfwd, jax.jacrev):
        j = jac(f, argnums=(0, 1, 2, 3))(*args)
        assert all(bool(jnp.all(jnp.isfinite(x))) for x in j)
    check_grads(f, args, order=1, modes=("fwd", "rev"), eps=1e-6)  # slips are smooth even at vx = 0


# --------------------------------------------------------------------------------------------
# Bad input, loading
# --------------------------------------------------------------------------------------------


def test_negative_load_rejected(s1):
    with pytest.raises(ValueError, match="fz_n"):
        forces(s1, 0.01, 0.0, -100.0)
    with pytest.raises(ValueError, match="non-negative normal load in N"):
        forces(s1, 0.01, 0.0, jnp.array([3000.0, -1.0]))
    with pytest.raises(ValueError, match="fz_n"):
        forces(s1, 0.01, 0.0, np.nan)
    forces(s1, 0.01, 0.0, 0.0)  # zero load is fine
    # traced loads are not checked: it simply computes
    _, fy = jax.jit(lambda f: forces(s1, 0.01, 0.0, f))(-100.0)
    assert np.isfinite(float(fy))


def test_unknown_set_lists_available():
    with pytest.raises(ValueError, match="S7") as err:
        load_tire_set("S7")
    msg = str(err.value)
    for name in tire_set_names():
        assert name in msg
    assert "S3b" in msg


def test_set_names_and_loading():
    names = tire_set_names()
    assert names == [
        "S1_Racer_default_GentaP63",
        "S2_Beckman_Genta_Ferrari",
        "S3_AdamsPAC89_Chrono",
        "S3b_AdamsPAC89_variant",
    ]
    s1 = load_tire_set()
    assert float(load_tire_set("s1_racer_DEFAULT_gentap63").a3) == float(s1.a3) == 1632.0
    assert float(load_tire_set("s3B").b0) == 2.37272  # short prefix, case-insensitive
    assert float(load_tire_set("S3").b0) == 1.67272  # "S3" is not "S3b"
    assert float(s1.a11) == 0.0 and float(s1.a111) == -11.0  # blank cell -> 0.0 (Racer form)
    assert float(load_tire_set("S3").a111) == 0.0 and float(load_tire_set("S3").a11) == 19.1656
    assert len(jax.tree.leaves(s1)) == len(dataclasses.fields(TireParams)) == 27
    with pytest.raises(dataclasses.FrozenInstanceError):
        s1.a0 = 2.0


def test_camber_terms_used(s1):
    # Racer form: S_v = (a111 Fz + a112) gamma Fz; at 4 kN and 1 deg: (-11 * 4 + 0.045) * 4 N
    g = 1.0 * DEG
    fy = float(pure_lateral(s1, 0.0, 4000.0, g))
    fy_no_sv = float(pure_lateral(dataclasses.replace(s1, a111=0.0, a112=0.0), 0.0, 4000.0, g))
    sv = (-11.0 * 4.0 + 0.045) * 1.0 * 4.0
    assert -fy == pytest.approx(-fy_no_sv + sv, abs=1e-6)  # ISO: Fy = -(formula)
    # the Adams form a11 Fz gamma with a11 = a111 Fz + a112 gives the same force
    q = dataclasses.replace(s1, a11=-11.0 * 4.0 + 0.045, a111=0.0, a112=0.0)
    assert float(pure_lateral(q, 0.0, 4000.0, g)) == pytest.approx(fy, abs=1e-9)
    # camber also lowers the cornering stiffness by (1 - a5 |gamma|), symmetric in gamma
    c0 = float(cornering_stiffness(s1, 4000.0))
    for sign in (1.0, -1.0):
        c = float(cornering_stiffness(s1, 4000.0, sign * 2.0 * DEG))
        assert c == pytest.approx(c0 * (1 - 0.006 * 2.0), rel=1e-7)  # smooth |0| = 1e-6 deg


# --------------------------------------------------------------------------------------------
# Transformations
# --------------------------------------------------------------------------------------------


def test_jit_and_vmap_match_eager(s1):
    alpha, kappa, g = 4.0 * DEG, -0.06, 0.01
    loads = jnp.linspace(0.0, 8000.0, 9)
    eager = combined(s1, alpha, kappa, loads, g)
    jitted = jax.jit(combined)(s1, alpha, kappa, loads, g)
    vmapped = jax.vmap(combined, in_axes=(None, None, None, 0, None))(s1, alpha, kappa, loads, g)
    for e, j, v in zip(eager, jitted, vmapped, strict=True):
        np.testing.assert_allclose(j, e, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(v, e, rtol=1e-12, atol=1e-9)
    one = jax.jit(combined)  # scalar loads: broadcasting gives the same values
    for i, fz in enumerate(loads):
        fx, fy, u = one(s1, alpha, kappa, float(fz), g)
        np.testing.assert_allclose([fx, fy, u], [e[i] for e in eager], rtol=1e-12, atol=1e-9)
    # vmap over stacked coefficient sets
    sets = [load_tire_set(n) for n in ("S1", "S2", "S3")]
    stacked = jax.tree.map(lambda *x: jnp.stack(x), *sets)
    out = jax.vmap(combined, in_axes=(0, None, None, None))(stacked, alpha, kappa, 4000.0)
    for i, p in enumerate(sets):
        np.testing.assert_allclose(
            [o[i] for o in out], combined(p, alpha, kappa, 4000.0), rtol=1e-12
        )


# --------------------------------------------------------------------------------------------
# Stiffnesses
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["S1", "S2", "S3"])
@pytest.mark.parametrize("fz_n", [1000.0, 4000.0, 7000.0])
def test_stiffnesses_equal_finite_differences(name, fz_n):
    p = no_shifts(load_tire_set(name))
    h = 1e-5
    dfy = (pure_lateral(p, h, fz_n) - pure_lateral(p, -h, fz_n)) / (2 * h)
    dfx = (pure_longitudinal(p, h, fz_n) - pure_longitudinal(p, -h, fz_n)) / (2 * h)
    c_alpha = float(cornering_stiffness(p, fz_n))
    assert c_alpha > 0.0 and float(dfy) < 0.0  # ISO: the slope of Fy(alpha) is negative
    assert c_alpha == pytest.approx(-float(dfy), rel=1e-7)
    assert float(longitudinal_stiffness(p, fz_n)) == pytest.approx(float(dfx), rel=1e-7)


def test_cornering_stiffness_value(s1):
    # a3 sin(2 atan(Fz / a4)) [N/deg] -> N/rad, from the table
    expected = 1632.0 * np.sin(2 * np.arctan(4.0 / 11.0)) * 180 / np.pi
    assert float(cornering_stiffness(s1, 4000.0)) == pytest.approx(expected, rel=1e-7)
    expected_x = (6.8 * 16.0 + 444.0 * 4.0) * 100.0
    assert float(longitudinal_stiffness(s1, 4000.0)) == pytest.approx(expected_x, rel=1e-12)
