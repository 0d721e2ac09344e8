"""Tests of the vectorisable atan/sin/cos/atan2 (diffveh.numerics.fastmath): accuracy and
derivatives.

References are numpy's functions in extended precision (``np.longdouble``; where that is only
float64, the float64 tolerances are widened by the reference's own error). The tests run with
x64 enabled (conftest); float32 inputs are created explicitly.
"""

import dataclasses
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.test_util import check_grads

from diffveh.io import tire_sets
from diffveh.model import tire
from diffveh.numerics import fastmath as fm
from diffveh.numerics.safe import smooth_max, smooth_min

LD = np.longdouble
_EXTENDED = np.finfo(LD).eps < 1e-18
_REF_ERR64 = 0.0 if _EXTENDED else 2.3e-16

# Max absolute error allowed per dtype (measured: atan 1.10e-7 / 2.12e-16, sin/cos 1.05e-7 /
# 1.92e-16, atan2 2.65e-7 / 4.89e-16). One ulp of 1 is 1.19e-7 / 2.22e-16; atan2 reaches pi.
TOL = {
    "atan": {np.float32: 1.5e-7, np.float64: 3.0e-16 + _REF_ERR64},
    "sin": {np.float32: 1.5e-7, np.float64: 2.5e-16 + _REF_ERR64},
    "atan2": {np.float32: 3.0e-7, np.float64: 6.0e-16 + 2 * _REF_ERR64},
}
SIN_RANGE = {np.float32: 1e5, np.float64: 2e8}  # the documented domain of sin/cos
DTYPES = (np.float32, np.float64)


def _tiny(dtype):
    return np.finfo(dtype).smallest_subnormal


def _atan_points(dtype):
    rng = np.random.default_rng(1)
    fi = np.finfo(dtype)
    edges = [0.0, 1.0, np.sqrt(2) - 1, np.sqrt(2) + 1, 1e-3, 0.5, 2.0, 10.0]
    edges = np.array(edges, dtype=dtype)
    near = np.concatenate([np.nextafter(edges, dtype(np.inf)), np.nextafter(edges, dtype(0))])
    special = np.array([_tiny(dtype), fi.tiny, 1e-30, 1e10, 1e30, fi.max, np.inf], dtype=dtype)
    pos = np.concatenate(
        [
            edges,
            near,
            special,
            np.linspace(0.0, 5.0, 50001, dtype=dtype),
            np.geomspace(1e-20, 1e20, 50001).astype(dtype),
            np.abs(rng.standard_normal(20000) * 4).astype(dtype),
        ]
    )
    return np.concatenate([pos, -pos])


def _sin_points(dtype):
    lim = SIN_RANGE[dtype]
    rng = np.random.default_rng(2)
    k = np.arange(-64, 65)
    quadrant_edges = (k * (np.pi / 4)).astype(dtype)  # boundaries of the reduction (k odd)
    near = np.concatenate(
        [np.nextafter(quadrant_edges, dtype(np.inf)), np.nextafter(quadrant_edges, -dtype(np.inf))]
    )
    big_k = np.array([1e3, 1e4, 6.3e4, 1.2e8], dtype=np.float64)
    big_k = big_k[big_k * np.pi / 2 <= lim]
    far = (big_k * (np.pi / 2)).astype(dtype)  # large multiples of pi/2: sin or cos ~ 0
    pos = np.concatenate(
        [
            np.array([0.0, _tiny(dtype), np.finfo(dtype).tiny, 1e-30, 1e-8, 1.0], dtype=dtype),
            quadrant_edges,
            near,
            far,
            np.linspace(0.0, 20.0, 50001, dtype=dtype),
            np.geomspace(1e-20, lim, 50001).astype(dtype),
            rng.uniform(0, lim, 20000).astype(dtype),
        ]
    )
    return np.concatenate([pos, -pos])


def _max_abs_err(got, ref):
    return float(np.max(np.abs(np.asarray(got).astype(LD) - ref)))


_jit_atan, _jit_sin, _jit_cos, _jit_atan2 = map(jax.jit, (fm.atan, fm.sin, fm.cos, fm.atan2))


# --------------------------------------------------------------------------------------------
# Values
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("dtype", DTYPES)
def test_atan_accuracy(dtype):
    x = _atan_points(dtype)
    got = _jit_atan(jnp.asarray(x))
    assert got.dtype == dtype
    assert _max_abs_err(got, np.arctan(x.astype(LD))) <= TOL["atan"][dtype]


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize(
    ("name", "fn", "ref"), [("sin", _jit_sin, np.sin), ("cos", _jit_cos, np.cos)]
)
def test_sin_cos_accuracy(dtype, name, fn, ref):
    x = _sin_points(dtype)
    got = fn(jnp.asarray(x))
    assert got.dtype == dtype
    assert _max_abs_err(got, ref(x.astype(LD))) <= TOL["sin"][dtype], name


@pytest.mark.parametrize("dtype", DTYPES)
def test_atan2_accuracy_all_quadrants(dtype):
    rng = np.random.default_rng(3)
    mag = np.geomspace(1e-6, 1e6, 40000)
    y = (rng.choice([-1, 1], mag.size) * mag).astype(dtype)
    x = (rng.choice([-1, 1], mag.size) * rng.permutation(mag)).astype(dtype)
    grid = np.linspace(-3.0, 3.0, 121, dtype=dtype)  # axes, diagonals (|x| = |y|), octant edges
    gy, gx = (a.ravel() for a in np.meshgrid(grid, grid))
    keep = (gx != 0) | (gy != 0)
    y, x = np.concatenate([y, gy[keep]]), np.concatenate([x, gx[keep]])
    got = _jit_atan2(jnp.asarray(y), jnp.asarray(x))
    assert got.dtype == dtype
    err = _max_abs_err(got, np.arctan2(y.astype(LD), x.astype(LD)))
    assert err <= TOL["atan2"][dtype]


@pytest.mark.parametrize("dtype", DTYPES)
def test_atan2_special_values(dtype):
    inf = np.inf
    y = np.array([0.0, 0.0, -0.0, 1.0, -1.0, inf, inf, -inf, -inf, 1.0, -1.0, inf, 5.0], dtype)
    x = np.array([1.0, -1.0, -1.0, 0.0, -0.0, inf, -inf, inf, -inf, inf, -inf, 1.0, -inf], dtype)
    got = np.asarray(_jit_atan2(jnp.asarray(y), jnp.asarray(x)))
    np.testing.assert_allclose(got, np.arctan2(y, x), rtol=0, atol=TOL["atan2"][dtype])
    assert float(_jit_atan2(jnp.asarray(dtype(0)), jnp.asarray(dtype(0)))) == 0.0  # origin
    assert float(_jit_atan2(jnp.asarray(dtype(0)), jnp.asarray(-dtype(0)))) == 0.0
    assert np.isnan(float(_jit_atan2(jnp.asarray(dtype(np.nan)), jnp.asarray(dtype(1)))))
    assert np.isnan(float(_jit_atan2(jnp.asarray(dtype(1)), jnp.asarray(dtype(np.nan)))))


@pytest.mark.parametrize("dtype", DTYPES)
def test_special_values_signs_and_small_arguments(dtype):
    tiny = np.array([np.finfo(dtype).tiny, 1e-30, 1e-20, 1e-10], dtype=dtype)[
        : 3 + (dtype == np.float64)
    ]
    for x in (tiny, -tiny):  # atan(x) = sin(x) = x exactly below sqrt(eps / 3)
        np.testing.assert_array_equal(np.asarray(_jit_atan(jnp.asarray(x))), x)
        np.testing.assert_array_equal(np.asarray(_jit_sin(jnp.asarray(x))), x)
        np.testing.assert_array_equal(np.asarray(_jit_cos(jnp.asarray(x))), np.ones_like(x))
    # Subnormals: XLA CPU flushes them to zero in arithmetic (FTZ/DAZ), so x or a zero are
    # both accepted.
    sub = np.array([_tiny(dtype), 7 * _tiny(dtype), np.finfo(dtype).tiny / 3], dtype=dtype)
    for x in (sub, -sub):
        for fn in (_jit_atan, _jit_sin):
            got = np.asarray(fn(jnp.asarray(x)))
            assert np.all((got == x) | (got == 0))
    assert np.signbit(np.asarray(_jit_atan(jnp.asarray(-dtype(0)))))
    assert float(_jit_sin(jnp.asarray(-dtype(0)))) == 0.0  # +0 (the sign is not kept)
    infs = jnp.asarray(np.array([np.inf, -np.inf], dtype))
    np.testing.assert_allclose(np.asarray(_jit_atan(infs)), [np.pi / 2, -np.pi / 2], rtol=1e-7)
    assert np.isnan(np.asarray(_jit_sin(infs))).all()
    assert np.isnan(np.asarray(_jit_cos(infs))).all()
    nan = jnp.asarray(dtype(np.nan))
    assert all(np.isnan(float(f(nan))) for f in (_jit_atan, _jit_sin, _jit_cos))


@pytest.mark.parametrize("dtype", DTYPES)
def test_relative_accuracy_near_zero(dtype):
    x = np.geomspace(1e-12, 0.4, 20001).astype(dtype)
    eps = np.finfo(dtype).eps
    for fn, ref in ((_jit_atan, np.arctan), (_jit_sin, np.sin)):
        exact = ref(x.astype(LD))
        rel = np.max(np.abs(np.asarray(fn(jnp.asarray(x))).astype(LD) / exact - 1))
        assert float(rel) <= 2.5 * eps + (_REF_ERR64 if dtype == np.float64 else 0.0)


def test_dtypes_and_inputs():
    assert fm.atan(1).dtype == jnp.float64  # ints: the default float type (x64 in the tests)
    assert fm.sin(jnp.float32(1.0)).dtype == jnp.float32
    assert fm.atan2(jnp.float32(1.0), 2.0).dtype == jnp.float32  # Python float is weak
    for half in (jnp.float16, jnp.bfloat16):  # computed in float32, returned in the half type
        x = jnp.linspace(-3.0, 3.0, 101, dtype=half)
        for fn, ref in ((fm.atan, jnp.arctan), (fm.sin, jnp.sin), (fm.cos, jnp.cos)):
            got = jax.jit(fn)(x)
            assert got.dtype == half
            np.testing.assert_allclose(
                np.asarray(got, np.float32),
                np.asarray(ref(x), np.float32),
                rtol=0,
                atol=float(jnp.finfo(half).eps),
            )
    with pytest.raises(TypeError, match="real input"):
        fm.sin(jnp.asarray(1.0 + 1.0j))
    assert fm.atan2(jnp.ones(3), 1.0).shape == (3,)  # broadcasting


_TRIG_OPS = re.compile(r"\b(?:stablehlo|chlo)\.(?:atan2?|sine|cosine|tan)\b")


def _has_trig_ops(fn, *args):
    return bool(_TRIG_OPS.search(jax.jit(fn).lower(*args).as_text()))


def test_no_unvectorised_ops_reach_xla():
    """The point of the module: no atan/atan2/sine/cosine/tan ops in the lowered program."""
    x = jnp.ones(4, jnp.float32)
    assert _has_trig_ops(jnp.arctan, x) and _has_trig_ops(jnp.sin, x)  # the check can fail
    for fn, args in (
        (fm.atan, (x,)),
        (fm.sin, (x,)),
        (fm.cos, (x,)),
        (fm.atan2, (x, x)),
        (jax.grad(lambda v: jnp.sum(fm.sin(fm.atan(v)) + fm.atan2(v, 2 * v))), (x,)),
        (jax.hessian(lambda v: jnp.sum(fm.cos(v) * fm.atan(v))), (x,)),
    ):
        assert not _has_trig_ops(fn, *args), fn
    # the tyre's Magic Formula and its peak solver, with their derivatives
    p = jax.tree_util.tree_map(lambda v: jnp.asarray(v, jnp.float32), tire_sets.load_tire_set("S1"))
    fz = jnp.full(4, 4000.0, jnp.float32)

    def tyre(alpha):
        return jnp.sum(jnp.stack(tire.combined(p, alpha, 0.5 * alpha, fz)))

    assert not _has_trig_ops(jax.value_and_grad(tyre), 0.01 * x)


# --------------------------------------------------------------------------------------------
# The tests can fail: one coefficient fewer (e.g. a 3-term atan for float32) misses them
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("dtype", DTYPES)
@pytest.mark.parametrize("poly", ["atan_p", "sin_s", "cos_c"])
def test_tolerances_reject_one_term_less(dtype, poly, monkeypatch):
    """Dropping the last coefficient of any polynomial breaks the accuracy tests."""
    name = "_F64" if dtype == np.float64 else "_F32"
    full = getattr(fm, name)
    monkeypatch.setattr(fm, name, dataclasses.replace(full, **{poly: getattr(full, poly)[:-1]}))
    if poly == "atan_p":
        x = _atan_points(dtype)
        got = jax.jit(lambda v: fm._atan_value(v))(jnp.asarray(x))  # a fresh trace
        assert _max_abs_err(got, np.arctan(x.astype(LD))) > TOL["atan"][dtype]
    else:
        x = _sin_points(dtype)
        got = jax.jit(lambda v: fm._sin_value(v))(jnp.asarray(x))
        assert _max_abs_err(got, np.sin(x.astype(LD))) > TOL["sin"][dtype]


# --------------------------------------------------------------------------------------------
# Derivatives
# --------------------------------------------------------------------------------------------

_GRAD_POINTS = np.array(
    [0.0, 1e-300, 1e-8, 0.3, np.sqrt(2) - 1, 0.5, 1.0, np.sqrt(2) + 1, 3.0, 1e3, 1e12, 1e200]
)
_GRAD_POINTS = np.concatenate([_GRAD_POINTS, -_GRAD_POINTS])
_SIN_GRAD_POINTS = np.concatenate(
    [np.arange(-12, 13) * (np.pi / 4), np.linspace(-20.0, 20.0, 401), [1e-300, 1e5, -3e7]]
)


@pytest.mark.parametrize("dtype", DTYPES)
def test_first_derivatives_exact(dtype):
    with np.errstate(over="ignore"):  # 1e200 -> inf in float32: dropped below
        xa = _GRAD_POINTS.astype(dtype)
    xs = _SIN_GRAD_POINTS.astype(dtype)
    xs = xs[np.abs(xs) <= SIN_RANGE[dtype]]
    xa = xa[np.isfinite(xa)]
    tol = 4 * np.finfo(dtype).eps
    d_atan = jax.jit(jax.vmap(jax.grad(fm.atan)))(jnp.asarray(xa))
    exact = (1.0 / (1.0 + xa.astype(LD) ** 2)).astype(dtype)  # 0 where it underflows
    assert d_atan.dtype == dtype
    np.testing.assert_allclose(np.asarray(d_atan), exact, rtol=tol, atol=0)
    d_sin = jax.jit(jax.vmap(jax.grad(fm.sin)))(jnp.asarray(xs))
    d_cos = jax.jit(jax.vmap(jax.grad(fm.cos)))(jnp.asarray(xs))
    assert _max_abs_err(d_sin, np.cos(xs.astype(LD))) <= TOL["sin"][dtype]
    assert _max_abs_err(d_cos, -np.sin(xs.astype(LD))) <= TOL["sin"][dtype]
    # forward mode, with a tangent that is not 1
    jvp = jax.jit(lambda f, x, t: jax.jvp(f, (x,), (t,))[1], static_argnums=0)
    jv = jvp(fm.atan, jnp.asarray(xa), jnp.full(xa.shape, 3.0, dtype))
    np.testing.assert_allclose(np.asarray(jv), 3.0 * exact, rtol=tol, atol=0)
    jv = jvp(fm.sin, jnp.asarray(xs), jnp.full(xs.shape, -2.0, dtype))
    assert _max_abs_err(jv, -2.0 * np.cos(xs.astype(LD))) <= 2 * TOL["sin"][dtype]


def test_atan2_derivatives_exact():
    rng = np.random.default_rng(4)
    y = np.concatenate([rng.standard_normal(200), [0.0, 1.0, -1.0, 1e-200, 1e200, 3.0]])
    x = np.concatenate([rng.standard_normal(200), [-2.0, 1.0, -1.0, 1e-200, -1e200, 0.0]])
    grad2 = jax.jit(jax.vmap(jax.grad(fm.atan2, argnums=(0, 1))))
    gy, gx = grad2(jnp.asarray(y), jnp.asarray(x))
    # exact partials, in a form that neither overflows nor underflows
    m = np.maximum(np.abs(x), np.abs(y))
    xs, ys = x / m, y / m
    np.testing.assert_allclose(np.asarray(gy), xs / (xs * xs + ys * ys) / m, rtol=1e-14)
    np.testing.assert_allclose(np.asarray(gx), -ys / (xs * xs + ys * ys) / m, rtol=1e-14)
    # the origin: value 0, gradient 0 (not NaN), also in float32 and at second order
    for dtype in DTYPES:
        z = jnp.asarray(dtype(0))
        g = jax.jit(jax.grad(fm.atan2, argnums=(0, 1)))(z, z)
        assert [float(v) for v in g] == [0.0, 0.0]
        h = jax.jit(jax.hessian(fm.atan2, argnums=(0, 1)))(z, z)
        assert np.all(np.isfinite(np.asarray(jax.tree_util.tree_leaves(h))))


def test_second_derivatives_exact():
    x = jnp.asarray(np.linspace(-6.0, 6.0, 241))
    d2_atan = jax.jit(jax.vmap(jax.grad(jax.grad(fm.atan))))(x)
    np.testing.assert_allclose(d2_atan, -2 * x / (1 + x * x) ** 2, rtol=1e-14, atol=1e-16)
    d2_sin = jax.jit(jax.vmap(jax.hessian(fm.sin)))(x)
    np.testing.assert_allclose(d2_sin, -np.sin(np.asarray(x)), rtol=0, atol=1e-15)
    d3_cos = jax.jit(jax.vmap(jax.grad(jax.grad(jax.grad(fm.cos)))))(x)
    np.testing.assert_allclose(d3_cos, np.sin(np.asarray(x)), rtol=0, atol=1e-15)


@pytest.mark.parametrize("dtype", DTYPES)
def test_gradients_finite_at_zero_and_boundaries(dtype):
    points = [0.0, -0.0, np.sqrt(2) - 1, np.sqrt(2) + 1, 1.0, np.pi / 4, 3 * np.pi / 4, 1e30]
    x = jnp.asarray(np.array(points + [-p for p in points], dtype=dtype))
    for fn in (fm.atan, fm.sin, fm.cos, lambda v: fm.atan2(v, 1.0), lambda v: fm.atan2(1.0, v)):
        for deriv in (jax.grad(fn), jax.grad(jax.grad(fn))):
            vals = np.asarray(jax.jit(jax.vmap(deriv))(x))
            assert np.all(np.isfinite(vals)), fn
    assert float(jax.grad(fm.atan)(jnp.asarray(dtype(0)))) == 1.0
    assert float(jax.grad(fm.atan)(jnp.asarray(dtype(np.inf)))) == 0.0
    assert float(jax.grad(fm.sin)(jnp.asarray(dtype(0)))) == 1.0


def test_check_grads_float64():
    # elementwise functions: one check on a vector of points checks all of them
    x0 = jnp.asarray([0.0, 0.3, np.sqrt(2) - 1, 1.0, np.sqrt(2) + 1, -7.5, 40.0])
    for fn in (fm.atan, fm.sin, fm.cos):
        check_grads(fn, (x0,), order=2, modes=("fwd", "rev"))
    y0 = jnp.asarray([0.5, 1.0, 1.0, -0.2, 2.0, 0.0])
    x0 = jnp.asarray([1.0, 0.5, -1.0, -3.0, 0.0, 1.0])  # not on the branch cut (y = 0, x < 0)
    check_grads(fm.atan2, (y0, x0), order=2, modes=("fwd", "rev"))


def test_vmap_and_jit_agree_with_eager():
    x = jnp.asarray(np.linspace(-9.0, 9.0, 37))
    tol = dict(rtol=0, atol=4e-16)  # fusion under jit may contract a * b + c (one ulp)
    for fn in (fm.atan, fm.sin, fm.cos):
        np.testing.assert_allclose(jax.vmap(fn)(x), fn(x), **tol)
        np.testing.assert_allclose(jax.jit(fn)(x), fn(x), **tol)
    np.testing.assert_allclose(jax.vmap(fm.atan2)(x, x[::-1]), fm.atan2(x, x[::-1]), **tol)


# --------------------------------------------------------------------------------------------
# The tyre's use of them
# --------------------------------------------------------------------------------------------


def test_magic_formula_matches_exact_transcendentals():
    """tire's fastmath Magic Formula and BCD identity agree with the jnp.arctan/jnp.sin forms."""
    p = tire_sets.load_tire_set("S1")
    fz = jnp.linspace(0.0, 12.0, 25)  # kN
    bx = jnp.linspace(-40.0, 40.0, 801)[:, None]

    @jax.jit
    def formula(p, fz, bx):
        cy = tire._lateral_curve(p, fz, jnp.zeros_like(fz))
        return cy.bcd, cy.c, cy.e, tire._shape(cy, bx), tire._peak_bx(cy)

    bcd, c, e, shape, y = formula(p, fz, bx)
    bcd_exact = p.a3 * jnp.sin(2.0 * jnp.arctan(fz / p.a4)) * (1.0 - p.a5 * 1e-6)
    np.testing.assert_allclose(bcd, bcd_exact, rtol=1e-13, atol=1e-9)
    exact = jnp.sin(c * jnp.arctan(bx - e * (bx - jnp.arctan(bx))))
    np.testing.assert_allclose(shape, exact, rtol=0, atol=2e-15)
    # the peak solver still lands on C atan(...) = pi/2
    c = smooth_max(c, tire._C_MIN, tire._C_EPS)  # the solver's smoothly bounded C and E
    e = smooth_min(e, tire._E_MAX, tire._E_EPS)
    np.testing.assert_allclose(c * jnp.arctan(y - e * (y - jnp.arctan(y))), np.pi / 2, rtol=1e-12)
