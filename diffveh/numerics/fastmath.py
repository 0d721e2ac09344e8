"""Vectorisable arctangent, sine and cosine for the tyre's hot path, accurate to the dtype.

Why: XLA's CPU backend does not vectorise ``atan`` and ``sin``/``cos``. Measured (jax 0.10.2,
jitted, 1e6 float32 elements): ``jnp.arctan`` ~7.2 ns and ``jnp.sin`` ~4.5 ns per element,
against ~0.3 ns for ``tanh`` or ``exp``, which XLA vectorises, and for a range-reduced
polynomial arctangent. On a shared 2-core machine: ``jnp.arctan`` 18.9 ns, ``jnp.sin`` 12.6 ns,
``jnp.arctan2`` 40.5 ns against 1.3, 1.2 and 3.1 ns for :func:`atan`, :func:`sin` and
:func:`atan2` here (``tanh`` 1.0 ns). The Pacejka Magic Formula (:mod:`diffveh.model.tire`) is two
arctangents and a sine per force, plus the arctangents of the peak-slip Newton solver, four
tyres, several times per time step, so these dominate its cost.

The functions here are built only from ``+ - * /``, ``floor``, ``abs``, ``copysign``,
comparisons and ``where``, all of which XLA CPU vectorises:

* :func:`atan`: Cephes-style reduction of ``|x|`` to ``|r| <= tan(pi/8)`` (``|x| > tan(3pi/8)``:
  ``pi/2 + atan(-1/|x|)``; ``|x| > tan(pi/8)``: ``pi/4 + atan((|x| - 1)/(|x| + 1))``), one
  division for all three branches, then the odd polynomial ``r + r s P(s)``, ``s = r^2``, and
  the sign of ``x`` copied back. The offsets are added as ``hi + (lo + atan(r))`` (two-part
  pi/2 and pi/4).
* :func:`sin`, :func:`cos`: Cody-Waite reduction ``r = x - k pi/2``, ``k = floor(2x/pi + 1/2)``,
  with pi/2 split into four parts (the first three with few significant bits so that ``k p_i``
  is exact), then ``sin r = r + r s S(s)`` and ``cos r = 1 - s/2 + s^2 C(s)`` on
  ``|r| <= pi/4`` and a quadrant select.
* :func:`atan2`: the same core on ``min(|x|, |y|) / max(|x|, |y|)`` plus octant corrections.

The polynomial is chosen by dtype (float16/bfloat16 are computed in float32):

========  =====================  ==========================  =============================
dtype     atan: P degree (odd    sin: S / cos: C degree      fit error (minimax, relative
          polynomial degree)     (odd / even degree)         for atan, sin; absolute cos)
========  =====================  ==========================  =============================
float32   3  (9)                 2 / 2  (7 / 8)              2.1e-8, 4.1e-9, 1.0e-10
float64   9  (21)                5 / 5  (13 / 14)            3.5e-17, 3.6e-18, 4.7e-20
========  =====================  ==========================  =============================

Measured maximum absolute errors of the evaluated functions (rounding included) are in
``tests/test_fastmath.py``: about one ulp of the result (float32 ~1.2e-7, float64 ~2.2e-16).

Coefficients: computed for this module by a Remez exchange (weighted minimax, alternation on a
20000-point Chebyshev grid) in x87 extended precision (``numpy.longdouble``, eps 1.1e-19),
with the targets from their Taylor series (60 terms, no cancellation): for atan
``P(s) ~ (atan(r) - r) / (r s)`` weighted for the relative error of atan on
``s in [0, tan(pi/8)^2]``; for sin ``S(s) ~ (sin r - r) / (r s)`` (relative error) and for cos
``C(s) ~ (cos r - 1 + s/2) / s^2`` (absolute error) on ``|r| <= 0.7925`` (float32: pi/4
widened by the rounding of ``k`` for ``|x| <= 1e5``) and ``|r| <= pi/4 + 1e-7`` (float64).
The Cody-Waite parts and the hi/lo offsets were split from a 80-digit pi with exact rational
arithmetic (``fractions.Fraction``); every literal below is exactly representable in its dtype.

Domain: ``atan`` and ``atan2`` are accurate for all finite and infinite inputs
(``atan(+-inf) = +-pi/2``; ``atan2(0, 0) = 0``, like :func:`diffveh.numerics.safe.safe_atan2`,
and ``atan2`` of two infinities gives the IEEE multiple of pi/4). ``sin``/``cos`` are accurate
for ``|x| <= 1e5`` (float32) and ``|x| <= 2e8`` (float64), where ``k p_i`` is exact; beyond
that the reduction loses accuracy (the result stays in about [-1, 1]; ``sin(inf)`` is NaN).
``atan(-0) = -0``, but ``sin(-0)`` gives ``+0`` (keeping that sign would cost a select).

Subnormal inputs: XLA CPU runs with subnormals flushed to zero (FTZ/DAZ) in arithmetic, so
they act as zeros of their sign here (an absolute error below the smallest normal number).

Derivatives: every function is a :func:`jax.custom_jvp` with the exact derivative
(``1/(1 + x^2)``, ``cos``, ``-sin``, ``(x dy - y dx)/(x^2 + y^2)``), written with these same
functions, so forward and reverse mode and higher derivatives work and are as accurate as the
values. No division by zero is ever evaluated, also not in an untaken ``where`` branch
(double-``where`` pattern), so gradients are NaN-free; ``atan2`` has a zero gradient at the
origin.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

__all__ = ["atan", "atan2", "cos", "sin"]


@dataclasses.dataclass(frozen=True)
class _Consts:
    """Per-dtype constants (Python floats, each exactly representable in its dtype)."""

    atan_p: tuple[float, ...]  # P(s), low order first
    sin_s: tuple[float, ...]  # S(s)
    cos_c: tuple[float, ...]  # C(s)
    pi2_hi: float  # pi/2 = hi + lo
    pi2_lo: float
    pi4_hi: float  # pi/4 = hi + lo
    pi4_lo: float
    pi_hi: float  # pi = hi + lo
    pi_lo: float
    two_over_pi: float
    cw: tuple[float, float, float, float]  # Cody-Waite parts of pi/2 (sum = pi/2 to 2^-98 rel.)
    r_max: float  # bound of the reduced sine argument (fit interval)


_F32 = _Consts(
    atan_p=(
        -3.3332949138647274815e-01,
        1.9977710026076690519e-01,
        -1.387767873763837509e-01,
        8.053722698779556357e-02,
    ),
    sin_s=(-1.6666653936685957609e-01, 8.332117672609525553e-03, -1.950937057279034534e-04),
    cos_c=(4.1666645771739459126e-02, -1.3887312010286042831e-03, 2.4431902097035470374e-05),
    pi2_hi=1.5707963705062866,
    pi2_lo=-4.371138828673793e-08,
    pi4_hi=0.7853981852531433,
    pi4_lo=-2.1855694143368964e-08,
    pi_hi=3.1415927410125732,
    pi_lo=-8.742277657347586e-08,
    two_over_pi=0.6366197466850281,
    # 8 + 8 + 8 significant bits, then 24: k p_i exact for |k| < 2^16 (|x| < 1.03e5)
    cw=(1.5703125, 0.0004825592041015625, 1.2665987014770508e-06, 9.92093629470503e-10),
    r_max=0.7925,
)

_F64 = _Consts(
    atan_p=(
        -3.33333333333301508e-01,
        1.999999999908896465e-01,
        -1.4285714195261970058e-01,
        1.11111066536118762506e-01,
        -9.0907824129913627637e-02,
        7.690068307218670792e-02,
        -6.641121241746886989e-02,
        5.6925392082544081382e-02,
        -4.3590957473650303865e-02,
        2.1259848910984286451e-02,
    ),
    sin_s=(
        -1.6666666666666630718e-01,
        8.3333333333221159926e-03,
        -1.9841269829587679818e-04,
        2.755731362080906184e-06,
        -2.5050747681982516171e-08,
        1.5896225950407445977e-10,
    ),
    cos_c=(
        4.166666666666659944e-02,
        -1.3888888888874119163e-03,
        2.4801587289480269087e-05,
        -2.7557314352072545446e-07,
        2.0875723274946762077e-09,
        -1.1359649653213383089e-11,
    ),
    pi2_hi=1.5707963267948966,
    pi2_lo=6.123233995736766e-17,
    pi4_hi=0.7853981633974483,
    pi4_lo=3.061616997868383e-17,
    pi_hi=3.141592653589793,
    pi_lo=1.2246467991473532e-16,
    two_over_pi=0.6366197723675814,
    # 26 + 26 + 26 significant bits, then 53: k p_i exact for |k| < 2^27 (|x| < 2.1e8)
    cw=(1.5707963109016418, 1.5893254712295857e-08, 6.123233932053594e-17, 6.36831716351095e-25),
    r_max=0.78539826,
)

_TAN_PI_8 = 0.41421356237309503  # sqrt(2) - 1
_TAN_3PI_8 = 2.414213562373095  # sqrt(2) + 1


def _as_float(x):
    """``x`` as a real floating array (integers and bools -> JAX's default float dtype)."""
    x = jnp.asarray(x)
    if jnp.issubdtype(x.dtype, jnp.complexfloating):
        raise TypeError(f"fastmath: real input expected, got dtype {x.dtype}")
    if not jnp.issubdtype(x.dtype, jnp.floating):
        x = x.astype(jnp.result_type(float))
    return x


def _consts(dtype) -> _Consts:
    return _F64 if jnp.dtype(dtype).itemsize >= 8 else _F32


def _in_float32(impl):
    """Run ``impl`` in float32 for half-precision inputs (cast back), else in the input dtype."""

    def run(*args):
        dtype = args[0].dtype
        if jnp.dtype(dtype).itemsize < 4:
            return impl(*(a.astype(jnp.float32) for a in args)).astype(dtype)
        return impl(*args)

    return run


def _horner(coeffs, s):
    acc = coeffs[-1]
    for c in coeffs[-2::-1]:
        acc = acc * s + c
    return acc


def _atan_reduced(r, c: _Consts):
    """atan(r) for |r| <= tan(pi/8): the minimax odd polynomial."""
    s = r * r
    return r + r * s * _horner(c.atan_p, s)


# --------------------------------------------------------------------------------------------
# atan
# --------------------------------------------------------------------------------------------


@_in_float32
def _atan_value(x):
    c = _consts(x.dtype)
    ax = jnp.abs(x)
    big = ax > _TAN_3PI_8
    mid = ax > _TAN_PI_8
    # One division for the three branches; its denominator is |x| > 2.4, |x| + 1 or 1 > 0.
    num = jnp.where(big, -1.0, jnp.where(mid, ax - 1.0, ax))
    den = jnp.where(big, ax, jnp.where(mid, ax + 1.0, 1.0))
    r = num / den
    zero = jnp.zeros_like(x)
    hi = jnp.where(big, zero + c.pi2_hi, jnp.where(mid, zero + c.pi4_hi, zero))
    lo = jnp.where(big, zero + c.pi2_lo, jnp.where(mid, zero + c.pi4_lo, zero))
    a = hi + (lo + _atan_reduced(r, c))
    return jnp.copysign(a, x)  # odd; keeps atan(-0) = -0 and NaN


@jax.custom_jvp
def _atan(x):
    return _atan_value(x)


@_atan.defjvp
def _atan_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    return _atan(x), dx / (1.0 + x * x)  # 1 + x^2 >= 1; overflows to inf -> 0 at large |x|


def atan(x):
    """Arctangent, vectorisable on XLA CPU, accurate to about one ulp of the dtype.

    Args:
        x: (...) [-] any real array (float32, float64; integers use the default float type).

    Returns:
        (...) [rad] ``atan(x)`` in [-pi/2, pi/2], dtype of ``x``; exact derivative
        ``1 / (1 + x^2)`` (forward, reverse and higher order).

    Example:
        >>> round(float(atan(1.0)), 6)
        0.785398
    """
    return _atan(_as_float(x))


# --------------------------------------------------------------------------------------------
# sin, cos
# --------------------------------------------------------------------------------------------


def _sincos_parts(x, c: _Consts):
    """sin r, cos r and the quadrant q = k mod 4 in {0, 1, 2, 3} with x = k pi/2 + r."""
    k = jnp.floor(x * c.two_over_pi + 0.5)
    r = x - k * c.cw[0]  # exact (k cw[0] is exact and close to x)
    r = r - k * c.cw[1]
    r = r - k * c.cw[2]
    r = r - k * c.cw[3]
    r = jnp.clip(r, -c.r_max, c.r_max)  # no-op in the domain; keeps |sin| <~ 1 outside it
    s = r * r
    sin_r = r + r * s * _horner(c.sin_s, s)
    cos_r = (1.0 - 0.5 * s) + s * s * _horner(c.cos_c, s)
    q = k - 4.0 * jnp.floor(0.25 * k)
    return sin_r, cos_r, q


@_in_float32
def _sin_value(x):
    sin_r, cos_r, q = _sincos_parts(x, _consts(x.dtype))
    odd = (q == 1.0) | (q == 3.0)
    base = jnp.where(odd, cos_r, sin_r)
    return jnp.where(q >= 2.0, -base, base)  # quadrants 2, 3: sin(r + pi) = -sin r


@_in_float32
def _cos_value(x):
    sin_r, cos_r, q = _sincos_parts(x, _consts(x.dtype))
    odd = (q == 1.0) | (q == 3.0)
    base = jnp.where(odd, sin_r, cos_r)
    return jnp.where((q == 1.0) | (q == 2.0), -base, base)  # cos(r + pi/2) = -sin r, ...


@jax.custom_jvp
def _sin(x):
    return _sin_value(x)


@jax.custom_jvp
def _cos(x):
    return _cos_value(x)


@_sin.defjvp
def _sin_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    return _sin(x), _cos(x) * dx


@_cos.defjvp
def _cos_jvp(primals, tangents):
    (x,), (dx,) = primals, tangents
    return _cos(x), -_sin(x) * dx


def sin(x):
    """Sine, vectorisable on XLA CPU, accurate to about one ulp of 1 in the dtype.

    Args:
        x: (...) [rad] real array; accurate for |x| <= 1e5 (float32) or 2e8 (float64).

    Returns:
        (...) [-] ``sin(x)``, dtype of ``x``; exact derivative ``cos(x)``.

    Example:
        >>> round(float(sin(jnp.pi / 6)), 6)
        0.5
    """
    return _sin(_as_float(x))


def cos(x):
    """Cosine, vectorisable on XLA CPU, accurate to about one ulp of 1 in the dtype.

    Args:
        x: (...) [rad] real array; accurate for |x| <= 1e5 (float32) or 2e8 (float64).

    Returns:
        (...) [-] ``cos(x)``, dtype of ``x``; exact derivative ``-sin(x)``.

    Example:
        >>> round(float(cos(jnp.pi / 3)), 6)
        0.5
    """
    return _cos(_as_float(x))


# --------------------------------------------------------------------------------------------
# atan2
# --------------------------------------------------------------------------------------------


@_in_float32
def _atan2_value(y, x):
    c = _consts(x.dtype)
    ax, ay = jnp.abs(x), jnp.abs(y)
    both_inf = jnp.isinf(ax) & jnp.isinf(ay)  # inf/inf: use the ratio 1 (an odd multiple of pi/4)
    ax = jnp.where(both_inf, 1.0, ax)
    ay = jnp.where(both_inf, 1.0, ay)
    big, small = jnp.maximum(ax, ay), jnp.minimum(ax, ay)
    origin = big == 0.0
    t = small / jnp.where(origin, 1.0, big)  # in [0, 1]; the untaken branch divides by 1
    mid = t > _TAN_PI_8
    r = jnp.where(mid, t - 1.0, t) / jnp.where(mid, t + 1.0, 1.0)
    a = jnp.where(mid, c.pi4_hi + (c.pi4_lo + _atan_reduced(r, c)), _atan_reduced(r, c))
    a = jnp.where(ay > ax, c.pi2_hi + (c.pi2_lo - a), a)  # octant above the diagonal
    a = jnp.where(x < 0.0, c.pi_hi + (c.pi_lo - a), a)  # left half plane
    return jnp.where(origin, jnp.zeros_like(a), jnp.copysign(a, y))


@jax.custom_jvp
def _atan2(y, x):
    return _atan2_value(y, x)


@_atan2.defjvp
def _atan2_jvp(primals, tangents):
    (y, x), (dy, dx) = primals, tangents
    # (x dy - y dx) / (x^2 + y^2), scaled by m = max(|x|, |y|) against overflow and underflow
    # (the expression is homogeneous of degree 0 in m, so m carries no derivative).
    m = jax.lax.stop_gradient(jnp.maximum(jnp.abs(x), jnp.abs(y)))
    origin = m == 0.0
    m_safe = jnp.where(origin, 1.0, m)
    xs, ys = x / m_safe, y / m_safe
    r2 = jnp.where(origin, 1.0, xs * xs + ys * ys)  # >= 1 away from the origin
    d = jnp.where(origin, 0.0, (xs * dy - ys * dx) / (m_safe * r2))
    return _atan2(y, x), d


def atan2(y, x):
    """Four-quadrant arctangent of ``y / x``, vectorisable on XLA CPU, about one ulp accurate.

    Args:
        y: (...) [-] ordinate (any real array, broadcast with ``x``).
        x: (...) [-] abscissa.

    Returns:
        (...) [rad] the angle of ``(x, y)`` in [-pi, pi]; 0 with a zero gradient at the origin
        (unlike IEEE atan2, which gives +-pi for ``x = -0``); exact derivative
        ``(x dy - y dx) / (x^2 + y^2)``.

    Example:
        >>> round(float(atan2(1.0, -1.0)), 6)
        2.356194
    """
    y, x = _as_float(y), _as_float(x)
    dtype = jnp.result_type(y, x)
    y, x = jnp.broadcast_arrays(y.astype(dtype), x.astype(dtype))
    return _atan2(y, x)
