"""Pacejka '89 Magic Formula tyre (docs/physics.md sec. 2), smooth and differentiable.

Formula (Bakker, Nyborg & Pacejka 1987; Bakker, Pacejka & Lidner 1989, the "PAC89" set of the
MSC Adams / Racer / Genta tradition)::

    F = D sin(C atan(B x - E (B x - atan(B x)))) + S_v,   x = slip + S_h,   B = BCD / (C D)

    lateral:      C = a0   D = (a1 Fz + a2) Fz   BCD = a3 sin(2 atan(Fz / a4)) (1 - a5 |gamma|)
                  E = a6 Fz + a7   S_h = a8 gamma + a9 Fz + a10
                  S_v = a11_eff Fz gamma + a12 Fz + a13,  a11_eff = a11 + a111 Fz + a112
    longitudinal: C = b0   D = (b1 Fz + b2) Fz   BCD = (b3 Fz^2 + b4 Fz) exp(-b5 Fz)
                  E = b6 Fz^2 + b7 Fz + b8   S_h = b9 Fz + b10   S_v = 0

The formula's own units are Fz in kN, slip angle and camber in degrees, slip ratio in percent,
force in N. Everything outside this module is SI (rad, unit slip ratio, N); the conversion is
done in exactly one place, :func:`_formula_units`.

``a11_eff`` covers both published forms of the camber term of S_v: the Adams form
``a11 Fz gamma`` (a111 = a112 = 0) and the Racer form ``(a111 Fz + a112) gamma Fz`` (a11 = 0,
as in the default set S1). Blank cells of the shipped csv are 0.0.

Sign conventions (ISO 8855, x forward, y left, z up):

* The formula gives a force along +slip. Longitudinally that is the ISO sign already: a
  positive (driving) slip ratio gives a positive (forward) Fx.
* Laterally the ISO slip angle ``alpha = atan(v_y / |v_x|)`` is positive when the contact
  point slides to the left, and the tyre pushes back to the right, so
  ``Fy_iso = -(formula value)``. This negation is done in one place (:func:`_lateral_iso`).
* Camber enters the formula as it is given; its sign convention is that of the coefficient
  set. The shipped sets disagree: S1 (Racer) has ``a11_eff < 0`` and S3 (Adams) ``a11 > 0``, so
  the same camber angle gives camber thrust of opposite ISO sign with the two sets.

Smoothness (docs/physics.md sec. 1: no raw abs/sign/max/where on a differentiated path):

* ``|gamma|`` is :func:`~diffveh.numerics.safe.smooth_abs` with a width of 1e-6 deg.
* ``B = BCD / (C D)`` is 0/0 at zero load (both vanish linearly in Fz). B is evaluated at a
  load bounded smoothly away from zero (``smooth_max(Fz, 1e-3 kN, 1e-3 kN)``, i.e. 1 N);
  D uses the true load, so the force still goes to zero with the load. Above about 0.1 kN
  the bounded load equals the true one to better than 1e-5 kN.
* Normal loads are *not* clamped at zero: a negative ``fz_n`` makes D negative and reverses
  the force. Callers clamp lifted wheels themselves (e.g. ``smooth_relu``); the public
  :func:`forces` rejects concrete negative loads.
* Sets with ``a13 != 0`` (S3) keep a residual lateral force ``a13`` at zero load: that is a
  property of the formula, kept as published.

Combined slip uses the normalised slip-vector ("similarity") method, see :func:`combined`.

Speed: the formula's arctangents and sines (and those of the peak-slip solver) are the
vectorisable :mod:`diffveh.numerics.fastmath` versions, accurate to about one ulp of the dtype (XLA
CPU does not vectorise ``jnp.arctan``/``jnp.sin``: ~7.2 / ~4.5 ns per float32 element against
~0.3 ns for vectorised code).
``sin(2 atan(Fz / a4))`` in BCD is evaluated by the exact identity ``2 t / (1 + t^2)``.

Why this module is longer than 400 lines: it is one model, the Magic Formula with its combined-
slip weighting, its peak-slip solver and the stiffnesses derived from it; they share the private
curve helpers and the regularisation constants, and the shipped coefficient sets are read
elsewhere (:mod:`diffveh.io.tire_sets`).
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from diffveh.numerics import fastmath
from diffveh.numerics.safe import smooth_abs, smooth_max, smooth_min

__all__ = [
    "TireParams",
    "combined",
    "cornering_stiffness",
    "forces",
    "longitudinal_stiffness",
    "peak_forces",
    "peak_slip_angle",
    "peak_slip_ratio",
    "peak_slips",
    "pure_lateral",
    "pure_longitudinal",
    "slips",
    "utilisation",
]

# Regularisation widths, each in the unit of the quantity it smooths.
_CAMBER_EPS_DEG = 1e-6  # smooth |gamma| [deg]
_FZ_MIN_KN = 1e-3  # lower bound of the load used for B [kN] (1 N)
_FZ_EPS_KN = 1e-3  # smoothing width of that bound [kN]
_C_MIN = 1.02  # peak solver: C is bounded smoothly below by this (C <= 1 has no peak)
_C_EPS = 1e-4
_E_MAX = 0.99  # peak solver: E is bounded smoothly above by this (E >= 1: see peak_slips)
_E_EPS = 1e-4
_NEWTON_ITERATIONS = 6  # rel. error < 1e-9 for C in [1.05, 3], E in [-5, 0.99]; 1e-15 for E <= 0.95
_RHO_EPS = 1e-6  # combined slip: smooth |rho| near zero normalised slip [-]
_UTIL_EPS = 1e-6  # smooth norm of the utilisation vector [-]
_SV_EPS = 1e-6  # smooth |S_v| in the peak-force magnitude [N] (N/kN inside utilisation)
_V_EPS = 1.0  # default low-speed slip regularisation [m/s]


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class TireParams:
    """Pacejka '89 coefficients of one tyre (a pytree; every field is a float leaf).

    Units are those of the formula: Fz in kN, alpha and gamma in deg, kappa in %, force in N.

    Attributes:
        a0: () [-] lateral shape factor C.
        a1: () [N/kN^2] load dependency of the lateral peak factor, D = (a1 Fz + a2) Fz.
        a2: () [N/kN] lateral friction coefficient times 1000 at zero load.
        a3: () [N/deg] maximum cornering stiffness, BCD = a3 sin(2 atan(Fz/a4)) (1 - a5|gamma|).
        a4: () [kN] load at which the cornering stiffness is maximal.
        a5: () [1/deg] camber sensitivity of the cornering stiffness.
        a6: () [1/kN] load dependency of the lateral curvature factor, E = a6 Fz + a7.
        a7: () [-] lateral curvature factor at zero load.
        a8: () [deg/deg] camber dependency of the lateral horizontal shift S_h.
        a9: () [deg/kN] load dependency of the lateral horizontal shift S_h.
        a10: () [deg] lateral horizontal shift at zero load and camber.
        a11: () [N/(kN deg)] camber dependency of the lateral vertical shift (Adams form),
            S_v = a11_eff Fz gamma + a12 Fz + a13 with a11_eff = a11 + a111 Fz + a112.
        a111: () [N/(kN^2 deg)] load term of the camber vertical shift (Racer form).
        a112: () [N/(kN deg)] constant term of the camber vertical shift (Racer form).
        a12: () [N/kN] load dependency of the lateral vertical shift.
        a13: () [N] lateral vertical shift at zero load and camber.
        b0: () [-] longitudinal shape factor C.
        b1: () [N/kN^2] load dependency of the longitudinal peak factor, D = (b1 Fz + b2) Fz.
        b2: () [N/kN] longitudinal friction coefficient times 1000 at zero load.
        b3: () [N/(% kN^2)] quadratic term of BCD = (b3 Fz^2 + b4 Fz) exp(-b5 Fz).
        b4: () [N/(% kN)] linear term of the longitudinal stiffness BCD.
        b5: () [1/kN] exponential decay of the longitudinal stiffness with load.
        b6: () [1/kN^2] quadratic term of the curvature factor, E = b6 Fz^2 + b7 Fz + b8.
        b7: () [1/kN] linear term of the longitudinal curvature factor.
        b8: () [-] longitudinal curvature factor at zero load.
        b9: () [%/kN] load dependency of the longitudinal horizontal shift, S_h = b9 Fz + b10.
        b10: () [%] longitudinal horizontal shift at zero load.
    """

    a0: float
    a1: float
    a2: float
    a3: float
    a4: float
    a5: float
    a6: float
    a7: float
    a8: float
    a9: float
    a10: float
    a11: float
    a111: float
    a112: float
    a12: float
    a13: float
    b0: float
    b1: float
    b2: float
    b3: float
    b4: float
    b5: float
    b6: float
    b7: float
    b8: float
    b9: float
    b10: float


# --------------------------------------------------------------------------------------------
# The formula, in its own units
# --------------------------------------------------------------------------------------------


def _formula_units(slip_angle_rad=0.0, slip_ratio=0.0, fz_n=0.0, camber_rad=0.0):
    """SI -> formula units, the one conversion point: (alpha deg, kappa %, Fz kN, gamma deg)."""
    deg = 180.0 / math.pi
    return (
        jnp.asarray(slip_angle_rad) * deg,
        jnp.asarray(slip_ratio) * 100.0,
        jnp.asarray(fz_n) * 1e-3,
        jnp.asarray(camber_rad) * deg,
    )


def _load_floor(fz_kn):
    """Load bounded smoothly away from zero, used only where B = BCD/(C D) is 0/0."""
    return smooth_max(fz_kn, _FZ_MIN_KN, _FZ_EPS_KN)


@dataclasses.dataclass(frozen=True)
class _Curve:
    """One Magic Formula curve at a given load (formula units)."""

    b: jax.Array  # stiffness factor B [1/deg] or [1/%], from the load-bounded BCD and D
    c: jax.Array  # shape factor C [-]
    d: jax.Array  # peak factor D [N] (true load)
    e: jax.Array  # curvature factor E [-]
    bcd: jax.Array  # slope at x = 0 [N/deg] or [N/%] (true load)
    sh: jax.Array  # horizontal shift [deg] or [%]
    sv: jax.Array  # vertical shift [N]


def _lateral_curve(p: TireParams, fz, gamma) -> _Curve:
    abs_gamma = smooth_abs(gamma, _CAMBER_EPS_DEG)

    def bcd_at(f):  # BCD = a3 sin(2 atan(Fz/a4)) (1 - a5 |gamma|)
        # sin(2 atan t) = 2 sin(atan t) cos(atan t) = 2 t / (1 + t^2), exactly (t = Fz / a4):
        # no transcendentals, and 1 + t^2 >= 1.
        t = f / p.a4
        return p.a3 * (2.0 * t / (1.0 + t * t)) * (1.0 - p.a5 * abs_gamma)

    def d_at(f):  # D = (a1 Fz + a2) Fz
        return (p.a1 * f + p.a2) * f

    c = p.a0 * jnp.ones_like(fz)  # C = a0
    fb = _load_floor(fz)
    a11_eff = p.a11 + p.a111 * fz + p.a112  # Adams (a11) and Racer (a111, a112) forms
    return _Curve(
        b=bcd_at(fb) / (c * d_at(fb)),  # B = BCD / (C D), at the bounded load
        c=c,
        d=d_at(fz),
        e=p.a6 * fz + p.a7,  # E = a6 Fz + a7
        bcd=bcd_at(fz),
        sh=p.a8 * gamma + p.a9 * fz + p.a10,  # S_h = a8 gamma + a9 Fz + a10
        sv=a11_eff * fz * gamma + p.a12 * fz + p.a13,  # S_v = a11 Fz gamma + a12 Fz + a13
    )


def _longitudinal_curve(p: TireParams, fz) -> _Curve:
    def bcd_at(f):  # BCD = (b3 Fz^2 + b4 Fz) exp(-b5 Fz)
        return (p.b3 * f * f + p.b4 * f) * jnp.exp(-p.b5 * f)

    def d_at(f):  # D = (b1 Fz + b2) Fz
        return (p.b1 * f + p.b2) * f

    c = p.b0 * jnp.ones_like(fz)  # C = b0
    fb = _load_floor(fz)
    return _Curve(
        b=bcd_at(fb) / (c * d_at(fb)),  # B = BCD / (C D), at the bounded load
        c=c,
        d=d_at(fz),
        e=(p.b6 * fz + p.b7) * fz + p.b8,  # E = b6 Fz^2 + b7 Fz + b8
        bcd=bcd_at(fz),
        sh=p.b9 * fz + p.b10,  # S_h = b9 Fz + b10
        sv=jnp.zeros_like(fz),  # S_v = 0
    )


def _shape(curve: _Curve, bx):
    """sin(C atan(Bx - E (Bx - atan Bx))) as a function of Bx: the normalised curve, odd."""
    atan = fastmath.atan  # vectorisable, see the module docstring
    return fastmath.sin(curve.c * atan(bx - curve.e * (bx - atan(bx))))


def _peak_bx(curve: _Curve):
    """B x at the peak of the (unshifted) curve, by a fixed number of Newton steps.

    The peak is where C atan(y - E (y - atan y)) = pi/2 with y = B x, i.e. the root of
    g(y) = (1 - E) y + E atan(y) - tan(pi / (2 C)). For E < 1, g is increasing and either
    concave (E > 0) or convex (E < 0) on y > 0, so Newton converges monotonically from the
    start used here, max(t, (t - E pi/2)/(1 - E)): both are lower bounds of the root for
    0 < E < 1 and upper bounds for E < 0.

    Simplifications (documented limits): a curve with C <= 1 never reaches pi/2 (no peak; the
    force rises monotonically) and is treated as C = 1.02 (peak at large slip); E is bounded
    above by 0.99 (for E >= 1, g need not have a root and the force can fall below zero at
    large slip). Both bounds are smooth (smooth_max/smooth_min) and affect the peak solver
    only, not the force law. The fixed iteration count keeps the solver differentiable: the
    Newton map has zero derivative at its root, so the unrolled gradient is the implicit one.
    """
    c = smooth_max(curve.c, _C_MIN, _C_EPS)
    e = smooth_min(curve.e, _E_MAX, _E_EPS)
    h = 0.5 * jnp.pi / c  # in (0, 1.54] for c >= 1.02: cos(h) >= 0.03, no division by ~0
    t = fastmath.sin(h) / fastmath.cos(h)  # tan(pi / (2 C)), vectorisable
    y = smooth_max(t, (t - 0.5 * jnp.pi * e) / (1.0 - e), 1e-3)
    for _ in range(_NEWTON_ITERATIONS):  # fixed count, see docstring
        g = (1.0 - e) * y + e * fastmath.atan(y) - t
        dg = (1.0 - e) + e / (1.0 + y * y)  # >= min(1 - E, 1) > 0
        y = y - g / dg
    return y


def _lateral_iso(formula_value):
    """ISO sign of the lateral force: the formula pushes along +alpha, the tyre the other way."""
    return -formula_value


# --------------------------------------------------------------------------------------------
# Pure slip
# --------------------------------------------------------------------------------------------


def pure_lateral(p: TireParams, slip_angle_rad, fz_n, camber_rad=0.0):
    """Lateral force under pure side slip, ISO sign (positive slip angle -> negative Fy).

    Args:
        p: tyre coefficients.
        slip_angle_rad: ISO slip angle [rad] (positive: contact point sliding to the left).
        fz_n: normal load [N], >= 0 (not checked; see the module docstring).
        camber_rad: camber angle [rad], in the convention of the coefficient set.

    Returns:
        Lateral force Fy [N] in ISO wheel axes (y left); broadcasts over its arguments.

    Example:
        >>> from diffveh.io.tire_sets import load_tire_set
        >>> round(float(pure_lateral(load_tire_set("S1"), jnp.deg2rad(1.0), 4000.0)), 1)
        -1022.9
    """
    alpha, _, fz, gamma = _formula_units(slip_angle_rad, 0.0, fz_n, camber_rad)
    cy = _lateral_curve(p, fz, gamma)
    fy_formula = cy.d * _shape(cy, cy.b * (alpha + cy.sh)) + cy.sv  # F = D sin(...) + S_v
    return _lateral_iso(fy_formula)


def pure_longitudinal(p: TireParams, slip_ratio, fz_n):
    """Longitudinal force under pure longitudinal slip (positive slip ratio -> positive Fx).

    Args:
        p: tyre coefficients.
        slip_ratio: slip ratio [-] (positive: driving, wheel faster than the ground).
        fz_n: normal load [N], >= 0 (not checked).

    Returns:
        Longitudinal force Fx [N] (forward positive); broadcasts over its arguments.

    Example:
        >>> from diffveh.io.tire_sets import load_tire_set
        >>> round(float(pure_longitudinal(load_tire_set("S1"), 0.02, 4000.0)), 1)
        3030.9
    """
    _, kappa, fz, _ = _formula_units(0.0, slip_ratio, fz_n, 0.0)
    cx = _longitudinal_curve(p, fz)
    return cx.d * _shape(cx, cx.b * (kappa + cx.sh)) + cx.sv  # F = D sin(...) + S_v


# --------------------------------------------------------------------------------------------
# Combined slip
# --------------------------------------------------------------------------------------------


def combined(p: TireParams, slip_angle_rad, slip_ratio, fz_n, camber_rad=0.0):
    """Combined-slip forces and utilisation (internal: no input checks; jit/vmap/grad-safe).

    Normalised slip-vector ("similarity") method, after Bakker, Nyborg & Pacejka (1987, SAE
    870421) and Pacejka, "Tire and Vehicle Dynamics", 3rd ed. (2012), sec. 4.3.2. Working in
    the shifted slips x_x = kappa + S_hx [%] and x_y = alpha + S_hy [deg], each is divided by
    the shifted slip at its own pure-slip peak (x_peak = y_peak / B, see :func:`peak_slips`)::

        rho_x = x_x / x_peak_x,  rho_y = x_y / x_peak_y,  rho = sqrt(rho_x^2 + rho_y^2 + eps^2)
        Fx = D_x sin(C_x atan(...))|_(B_x x = rho y_peak_x) * rho_x / rho
        Fy = -(D_y sin(C_y atan(...))|_(B_y x = rho y_peak_y) * rho_y / rho + S_vy)

    Each pure-slip curve is evaluated at the same fraction rho of its peak slip and the force
    is shared out along the direction of the normalised slip vector. Consequences:

    * (Fx / D_x)^2 + ((Fy_formula - S_v) / D_y)^2 <= 1, so |Fx| <= D_x and
      |Fy| <= D_y + |S_vy|: the resultant never exceeds the pure-slip peaks.
    * With the other *shifted* slip zero, pure slip is recovered to O(D eps^2) (eps = 1e-6),
      for both signs of slip, and the residual forces of the shifts are kept. When the other
      shift is not zero (S_hy != 0 at alpha = 0, e.g. -0.008 deg at 4 kN for S1) the deviation
      from pure slip is of second order in S_h / x_peak (S1, alpha = 0: at most 6.5e-3 N at
      4 kN, 0.06 N at 8 kN, largest at small slip ratios).
    * The vertical shift S_vy (camber thrust, ply steer) is added unweighted: a documented
      simplification.
    * Working in shifted slips (rather than kappa / kappa_peak) keeps the core curve odd, which
      is what makes the two bullets above exact.

    Args:
        p: tyre coefficients.
        slip_angle_rad: ISO slip angle [rad].
        slip_ratio: slip ratio [-].
        fz_n: normal load [N] (not clamped: callers clamp lifted wheels).
        camber_rad: camber angle [rad].

    Returns:
        ``(fx_n, fy_n, utilisation)``: ISO wheel-frame forces [N] and the used / available
        grip sqrt((Fx / Fx_peak)^2 + (Fy / Fy_peak)^2) [-] with the peaks of
        :func:`peak_forces` (<= 1 without S_v, can exceed 1 slightly with S_v; beyond the peak
        slip it falls with the sliding force). At zero load, where this is 0/0, the
        utilisation is its limit for Fz -> 0+ (it depends on the slips, not on the load), so
        it is continuous in the load. All outputs broadcast over the arguments.

    Example:
        >>> from diffveh.io.tire_sets import load_tire_set
        >>> fx, fy, u = combined(load_tire_set("S1"), jnp.deg2rad(3.0), 0.05, 4000.0)
        >>> round(float(fx)), round(float(fy)), round(float(u), 2)
        (3959, -1788, 0.97)
    """
    alpha, kappa, fz, gamma = _formula_units(slip_angle_rad, slip_ratio, fz_n, camber_rad)
    cx = _longitudinal_curve(p, fz)
    cy = _lateral_curve(p, fz, gamma)
    yx = _peak_bx(cx)  # B_x x at the peak
    yy = _peak_bx(cy)
    rho_x = cx.b * (kappa + cx.sh) / yx  # = x_x / x_peak_x
    rho_y = cy.b * (alpha + cy.sh) / yy  # = x_y / x_peak_y
    rho = jnp.sqrt(rho_x * rho_x + rho_y * rho_y + _RHO_EPS * _RHO_EPS)
    sx = _shape(cx, rho * yx) * (rho_x / rho)  # Fx / D_x
    sy = _shape(cy, rho * yy) * (rho_y / rho)  # (Fy_formula - S_v) / D_y
    fx = cx.d * sx
    fy = _lateral_iso(cy.d * sy + cy.sv)

    # Utilisation without 0/0 at zero load: Fx / D_x = sx exactly (S_vx = 0), and
    # Fy_formula / (D_y + |S_v|) with D_y = m Fz, S_v = q Fz + a13 divided through by Fz;
    # only a13 / Fz needs the bounded load (exact for a13 = 0).
    m = p.a1 * fz + p.a2
    q = (p.a11 + p.a111 * fz + p.a112) * gamma + p.a12 + p.a13 / _load_floor(fz)
    uy = (m * sy + q) / (m + smooth_abs(q, _SV_EPS))
    # Smooth norm n^2 / sqrt(n^2 + eps^2): 0 with zero gradient at n = 0, within eps^2 / (2 n)
    # of n elsewhere (sqrt(n^2) itself has a NaN gradient at zero slip).
    n2 = sx * sx + uy * uy
    util = n2 / jnp.sqrt(n2 + _UTIL_EPS * _UTIL_EPS)
    return fx, fy, util


def _is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def forces(p: TireParams, slip_angle_rad, slip_ratio, fz_n, camber_rad=0.0):
    """Combined-slip tyre forces in ISO wheel axes (public, checked version of :func:`combined`).

    Args:
        p: tyre coefficients.
        slip_angle_rad: ISO slip angle [rad] (positive: contact point sliding left).
        slip_ratio: slip ratio [-] (positive: driving).
        fz_n: normal load [N]; must be >= 0. Checked when concrete; under ``jit``/``grad``
            tracing the check is skipped and the forces are simply computed.
        camber_rad: camber angle [rad].

    Returns:
        ``(fx_n, fy_n)`` [N]; broadcasts over the arguments.

    Raises:
        ValueError: a concrete ``fz_n`` is negative.

    Example:
        >>> from diffveh.io.tire_sets import load_tire_set
        >>> fx, fy = forces(load_tire_set("S1"), jnp.deg2rad(2.0), 0.03, 4000.0)
        >>> round(float(fx)), round(float(fy))
        (3451, -1616)
    """
    if _is_concrete(fz_n):
        fz = np.asarray(fz_n, dtype=float)
        if np.any(fz < 0) or np.any(np.isnan(fz)):
            got = fz.item() if fz.ndim == 0 else f"an array with minimum {np.nanmin(fz)}"
            raise ValueError(f"fz_n: expected a non-negative normal load in N, got {got}")
    fx, fy, _ = combined(p, slip_angle_rad, slip_ratio, fz_n, camber_rad)
    return fx, fy


def utilisation(p: TireParams, slip_angle_rad, slip_ratio, fz_n, camber_rad=0.0):
    """Tyre utilisation, used / available grip [-] (0 unloaded ... 1 at the peak, 1+ possible).

    ``sqrt((Fx / Fx_peak)^2 + (Fy / Fy_peak)^2)`` with the combined-slip forces and the peaks
    of :func:`peak_forces`; see :func:`combined`.

    Example:
        >>> from diffveh.io.tire_sets import load_tire_set
        >>> round(float(utilisation(load_tire_set("S1"), jnp.deg2rad(3.0), 0.05, 4000.0)), 2)
        0.97
    """
    return combined(p, slip_angle_rad, slip_ratio, fz_n, camber_rad)[2]


# --------------------------------------------------------------------------------------------
# Characteristic values
# --------------------------------------------------------------------------------------------


def peak_forces(p: TireParams, fz_n, camber_rad=0.0):
    """Largest force magnitudes of the pure-slip curves at this load.

    Args:
        p: tyre coefficients.
        fz_n: normal load [N].
        camber_rad: camber angle [rad].

    Returns:
        ``(fx_peak_n, fy_peak_n)`` [N]: ``D_x`` and ``D_y + |S_vy|`` (S_vx = 0; the lateral
        curve reaches D_y + |S_v| on the side where S_v adds to it).

    Example:
        >>> from diffveh.io.tire_sets import load_tire_set
        >>> fxp, fyp = peak_forces(load_tire_set("S1"), 4000.0)
        >>> round(float(fxp), 1), round(float(fyp), 1)
        (4584.0, 4080.0)
    """
    _, _, fz, gamma = _formula_units(0.0, 0.0, fz_n, camber_rad)
    cx = _longitudinal_curve(p, fz)
    cy = _lateral_curve(p, fz, gamma)
    return cx.d, cy.d + smooth_abs(cy.sv, _SV_EPS)


def peak_slips(p: TireParams, fz_n, camber_rad=0.0):
    """Slips at which the pure-slip curves peak (on their positive-slip side).

    Solves C atan(B x - E (B x - atan(B x))) = pi/2 for the shifted slip x by a fixed number
    of Newton steps (differentiable), then removes the shift: slip = x - S_h. For C <= 1 and
    E >= 1 the solver uses smoothly bounded C and E (see ``_peak_bx``).

    Args:
        p: tyre coefficients.
        fz_n: normal load [N].
        camber_rad: camber angle [rad] (lateral curve only).

    Returns:
        ``(slip_ratio_at_peak, slip_angle_rad_at_peak)``: the slip ratio [-] of the largest
        Fx and the ISO slip angle [rad] of the most negative Fy.

    Example:
        >>> from diffveh.io.tire_sets import load_tire_set
        >>> kp, ap = peak_slips(load_tire_set("S1"), 4000.0)
        >>> round(float(kp), 3), round(float(ap), 3)  # 9.1 % slip, 10.6 deg
        (0.091, 0.185)
    """
    return peak_slip_ratio(p, fz_n), peak_slip_angle(p, fz_n, camber_rad)


def peak_slip_ratio(p: TireParams, fz_n):
    """Slip ratio [-] of the largest pure-slip Fx: the longitudinal half of :func:`peak_slips`.

    Example:
        >>> from diffveh.io.tire_sets import load_tire_set
        >>> round(float(peak_slip_ratio(load_tire_set("S1"), 4000.0)), 3)  # 9.1 % slip
        0.091
    """
    _, _, fz, _ = _formula_units(0.0, 0.0, fz_n, 0.0)
    cx = _longitudinal_curve(p, fz)
    return (_peak_bx(cx) / cx.b - cx.sh) / 100.0


def peak_slip_angle(p: TireParams, fz_n, camber_rad=0.0):
    """ISO slip angle [rad] of the most negative pure-slip Fy: the lateral half of
    :func:`peak_slips`, for callers that need only it (it traces one Newton solve, not two).

    Example:
        >>> from diffveh.io.tire_sets import load_tire_set
        >>> round(float(peak_slip_angle(load_tire_set("S1"), 4000.0)), 3)  # 10.6 deg
        0.185
    """
    _, _, fz, gamma = _formula_units(0.0, 0.0, fz_n, camber_rad)
    cy = _lateral_curve(p, fz, gamma)
    return jnp.deg2rad(_peak_bx(cy) / cy.b - cy.sh)


def cornering_stiffness(p: TireParams, fz_n, camber_rad=0.0):
    """Cornering stiffness |dFy/dalpha| at zero shifted slip [N/rad] (positive).

    ``BCD`` of the lateral curve [N/deg] times 180/pi. It is the slope at x = alpha + S_h = 0,
    i.e. at alpha = -S_h, which is alpha = 0 when the shifts vanish.

    Example:
        >>> from diffveh.io.tire_sets import load_tire_set
        >>> round(float(cornering_stiffness(load_tire_set("S1"), 4000.0)))  # N/rad
        60063
    """
    _, _, fz, gamma = _formula_units(0.0, 0.0, fz_n, camber_rad)
    return _lateral_curve(p, fz, gamma).bcd * (180.0 / math.pi)


def longitudinal_stiffness(p: TireParams, fz_n):
    """Longitudinal slip stiffness dFx/dkappa at zero shifted slip [N per unit slip ratio].

    ``BCD`` of the longitudinal curve [N/%] times 100.

    Example:
        >>> from diffveh.io.tire_sets import load_tire_set
        >>> round(float(longitudinal_stiffness(load_tire_set("S1"), 4000.0)))  # N per unit slip
        188480
    """
    _, _, fz, _ = _formula_units(0.0, 0.0, fz_n, 0.0)
    return _longitudinal_curve(p, fz).bcd * 100.0


# --------------------------------------------------------------------------------------------
# Slip from wheel kinematics
# --------------------------------------------------------------------------------------------


def slips(vx_wheel, vy_wheel, omega_rad_s, radius_m, v_eps=_V_EPS):
    """Slip angle and slip ratio from the wheel-frame contact-point velocity and wheel spin.

    ISO wheel axes (x along the wheel heading, y left)::

        alpha = atan(v_y / |v_x|_eps),   kappa = (omega R - v_x) / |v_x|_eps,
        |v_x|_eps = sqrt(v_x^2 + v_eps^2)

    A contact point sliding to the left (v_y > 0) has a positive slip angle, for which
    :func:`pure_lateral` gives a negative (rightward) force: the force opposes the sliding,
    also when reversing (|v_x| is used). A wheel turning faster than the ground speed has a
    positive slip ratio and gives a forward force.

    Simplification: *low-speed slip regularisation*. ``|v_x|`` is replaced by the smooth
    ``|v_x|_eps >= v_eps``, so zero speed and zero wheel speed give finite slips and finite
    gradients. The relative slip error is about v_eps^2 / (2 v_x^2): 0.5 % at 10 m/s and
    0.06 % at 30 m/s for the default v_eps = 1 m/s. Below a few m/s the slips are no longer
    the textbook ones (at standstill a spinning wheel has kappa = omega R / v_eps); the
    wheel-spin dynamics stay stiff there (docs/physics.md sec. 3b), which this does not
    remove.

    Args:
        vx_wheel: contact-point velocity along the wheel heading [m/s].
        vy_wheel: contact-point velocity to the left of the wheel heading [m/s].
        omega_rad_s: wheel spin rate [rad/s] (positive rolling forward).
        radius_m: effective rolling radius [m].
        v_eps: regularisation speed [m/s], > 0.

    Returns:
        ``(slip_angle_rad, slip_ratio)``; broadcasts over its arguments.

    Example:
        >>> alpha, kappa = slips(20.0, 0.5, 70.0, 0.3)
        >>> round(float(alpha), 3), round(float(kappa), 3)
        (0.025, 0.05)
    """
    vx = jnp.asarray(vx_wheel)
    vx_abs = smooth_abs(vx, v_eps)  # sqrt(vx^2 + v_eps^2) >= v_eps > 0
    slip_angle = jnp.arctan(jnp.asarray(vy_wheel) / vx_abs)
    slip_ratio = (jnp.asarray(omega_rad_s) * radius_m - vx) / vx_abs
    return slip_angle, slip_ratio
