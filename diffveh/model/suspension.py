"""Lumped suspension: corner deflections, spring/damper/anti-roll-bar forces, jacking forces and
the normal-load fixed point (docs/physics.md sec. 4; thesis eqs. 2.22-2.27).

Conventions (ISO 8855, z up): wheel order FL, FR, RL, RR; corner positions relative to the mass
centre ``x_i = (a, a, -b, -b)``, ``y_i = (t_f/2, -t_f/2, t_r/2, -t_r/2)``. Heave ``z`` is the
rise of the mass centre above its static height, roll ``phi`` is positive right side down,
pitch ``theta`` is positive nose down. The body corner *rises* by (thesis 2.24, small angles)::

    dz_i = z + y_i phi - x_i theta

and the suspension force that the corner spring, damper and anti-roll bar push the body up with
is (thesis 2.23 and 2.27, signs derived for z up)::

    F_susp_i = P_i - k_i dz_i - c_i d(dz_i)/dt - K_arb,axle * phi * y_i / (t^2 / 2)

with the anti-roll bar given as an *axle roll stiffness* K_arb [N m/rad] (each bar pushes the
two ends of its axle apart with +-K_arb phi / t, a roll moment of -K_arb phi) and the static
preload ``P_i`` chosen so that the smoothed normal load equals the static corner load
``W_i = m g (b, b, a, a)_i / (2 L)`` exactly (see :func:`static_preload`). An axle's total roll
stiffness is therefore ``K_phi = k t^2 / 2 + K_arb``.

The deflection *rate* uses the Euler-angle rates (d phi/dt, d theta/dt), the exact time
derivative of ``dz_i``, rather than the body rates (p, q) of thesis 2.25: in a steady turn with
roll the body pitch rate is ``q = r sin(phi)`` although nothing pitches, and 2.25 would damp it.

Jacking (docs/physics.md sec. 4): the linkage carries a lateral tyre force ``Y_i`` (body frame,
y left) to the roll centre at height ``h_rc`` on the axle centreline, so it also carries the
vertical component ``F_jack_i = -Y_i h_rc / y_i``: ``-Y h_rc/(t/2)`` at a left wheel and
``+Y h_rc/(t/2)`` at a right wheel. In a left turn (Y > 0 at all wheels) the outer right
wheels lift the body and the inner left ones pull it down; the sum lifts the body when the
outer tyres carry more lateral force. The jacking force acts through the roll centre, so it has
no roll moment about the mass centre, but it does change the normal loads
``Fz_i = smooth_relu(F_susp_i + F_jack_i)`` (smooth wheel lift). Normal load depends on the
lateral force and the lateral force on the normal load; :func:`solve_normal_loads` iterates this
a fixed number of times from zero jacking force in a rolled ``lax.fori_loop``.

Named simplifications: no unsprung masses (the whole mass is sprung; wheels have spin inertia
only); linear springs, dampers and bars (thesis 2.27); small-angle corner kinematics; roll
centres fixed to the body at their static heights; no tyre vertical compliance.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp

from diffveh.numerics.fields import param
from diffveh.numerics.safe import smooth_relu

__all__ = [
    "GRAVITY_MPS2",
    "CornerGeometry",
    "SuspensionParams",
    "axle_roll_stiffness",
    "corner_deflection",
    "corner_deflection_rate",
    "corner_geometry",
    "jacking_forces",
    "normal_loads",
    "per_wheel",
    "roll_axis_height",
    "roll_gradient",
    "solve_normal_loads",
    "solve_normal_loads_and_forces",
    "spring_roll_stiffness",
    "static_corner_loads",
    "static_preload",
    "suspension_forces",
]

GRAVITY_MPS2 = 9.81
"""Gravitational acceleration [m/s^2] (the value the CommonRoad parameter sets use)."""


def per_wheel(front, rear, *, left_right_sign: bool = False):
    """(4,) array FL, FR, RL, RR from axle values; ``left_right_sign`` negates the right wheels.

    Built with ``jnp.stack`` so that the result has the parameters' own float type (float32
    stays float32, float64 stays float64; no constant arrays that could promote or demote).
    """
    front, rear = jnp.asarray(front), jnp.asarray(rear)
    if left_right_sign:
        return jnp.stack([front, -front, rear, -rear])
    return jnp.stack([front, front, rear, rear])


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SuspensionParams:
    """Suspension parameters per axle (a pytree of float leaves, SI units).

    Attributes:
        track_front: () [m] front track width t_f.
        track_rear: () [m] rear track width t_r.
        h_rc_front: () [m] front roll-centre height h_rf.
        h_rc_rear: () [m] rear roll-centre height h_rr.
        k_spring_front: () [N/m] front corner spring rate (at the wheel).
        k_spring_rear: () [N/m] rear corner spring rate.
        c_damper_front: () [N s/m] front corner damper coefficient.
        c_damper_rear: () [N s/m] rear corner damper coefficient.
        k_arb_front: () [N m/rad] front anti-roll bar as axle roll stiffness (>= 0).
        k_arb_rear: () [N m/rad] rear anti-roll bar as axle roll stiffness (>= 0).
    """

    track_front: float = param("m", 0.0, 5.0, "front track width", lo_open=True)
    track_rear: float = param("m", 0.0, 5.0, "rear track width", lo_open=True)
    h_rc_front: float = param("m", -1.0, 5.0, "front roll-centre height")
    h_rc_rear: float = param("m", -1.0, 5.0, "rear roll-centre height")
    k_spring_front: float = param("N/m", 0.0, 10000000.0, "front corner spring rate", lo_open=True)
    k_spring_rear: float = param("N/m", 0.0, 10000000.0, "rear corner spring rate", lo_open=True)
    c_damper_front: float = param("N s/m", 0.0, 1000000.0, "front corner damper")
    c_damper_rear: float = param("N s/m", 0.0, 1000000.0, "rear corner damper")
    k_arb_front: float = param(
        "N m/rad", 0.0, 10000000.0, "front anti-roll bar (axle roll stiffness)"
    )
    k_arb_rear: float = param(
        "N m/rad", 0.0, 10000000.0, "rear anti-roll bar (axle roll stiffness)"
    )


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class CornerGeometry:
    """Per-corner quantities, wheel order FL, FR, RL, RR (computed from the parameters).

    Attributes:
        x: (4,) [m] longitudinal corner position from the mass centre (a, a, -b, -b).
        y: (4,) [m] lateral corner position, left positive (t_f/2, -t_f/2, t_r/2, -t_r/2).
        k: (4,) [N/m] corner (wheel-rate) spring stiffness.
        c: (4,) [N s/m] corner damper coefficient.
        arb: (4,) [N/(m rad)] anti-roll-bar force per radian of roll per metre of lateral
            offset: ``K_arb / (t^2 / 2)`` of the corner's axle, so ``F_arb = -arb * y * phi``.
        h_rc: (4,) [m] roll-centre height of the corner's axle.
        static_load: (4,) [N] static normal load ``W_i`` (thesis 2.23).
    """

    x: jax.Array
    y: jax.Array
    k: jax.Array
    c: jax.Array
    arb: jax.Array
    h_rc: jax.Array
    static_load: jax.Array


def static_corner_loads(mass, a, b):
    """Static normal load per corner, thesis eq. 2.23: ``0.5 m g / L * (b, b, a, a)``.

    Args:
        mass: [kg] vehicle mass.
        a, b: [m] mass centre to front and rear axle.

    Returns:
        (4,) [N] loads FL, FR, RL, RR; they sum to ``m g``.

    Example:
        >>> [round(float(w)) for w in static_corner_loads(1093.3, 1.156, 1.423)]
        [2959, 2959, 2404, 2404]
    """
    wheelbase = a + b
    return 0.5 * mass * GRAVITY_MPS2 / wheelbase * per_wheel(b, a)


def static_preload(static_load, fz_eps):
    """Spring preload ``P`` whose smoothed normal load is exactly the static load.

    ``smooth_relu(P, eps) = W`` is solved in closed form, ``P = W - eps^2 / (4 W)`` (the
    inverse of ``0.5 (P + sqrt(P^2 + eps^2))``), so that a car at rest is in exact static
    equilibrium despite the smooth wheel-lift clamp.

    Args:
        static_load: [N] static corner loads (> 0).
        fz_eps: [N] smoothing width of the normal-load clamp.

    Returns:
        [N] preloads, same shape.
    """
    return static_load - fz_eps * fz_eps / (4.0 * static_load)


def corner_geometry(susp: SuspensionParams, mass, a, b) -> CornerGeometry:
    """Assemble the per-corner arrays from the axle parameters.

    Args:
        susp: suspension parameters.
        mass: [kg] vehicle mass.
        a, b: [m] mass centre to front and rear axle.

    Returns:
        The :class:`CornerGeometry` (all fields shape (4,)).
    """
    params = susp
    tf, tr = params.track_front, params.track_rear
    x = per_wheel(a, -b)
    y = 0.5 * per_wheel(tf, tr, left_right_sign=True)
    k = per_wheel(params.k_spring_front, params.k_spring_rear)
    c = per_wheel(params.c_damper_front, params.c_damper_rear)
    arb = 2.0 * per_wheel(params.k_arb_front / (tf * tf), params.k_arb_rear / (tr * tr))
    h_rc = per_wheel(params.h_rc_front, params.h_rc_rear)
    return CornerGeometry(
        x=x, y=y, k=k, c=c, arb=arb, h_rc=h_rc, static_load=static_corner_loads(mass, a, b)
    )


def corner_deflection(geom: CornerGeometry, z, phi, theta):
    """Rise of each body corner [m] from heave, roll and pitch (thesis 2.24, ISO signs).

    ``dz_i = z + y_i phi - x_i theta``: positive roll lowers the right side, positive pitch
    lowers the nose. A positive value extends the corner spring.
    """
    return z + geom.y * phi - geom.x * theta


def corner_deflection_rate(geom: CornerGeometry, w, phi_dot, theta_dot):
    """Time derivative of :func:`corner_deflection` [m/s] (thesis 2.25 with Euler-angle rates)."""
    return w + geom.y * phi_dot - geom.x * theta_dot


def suspension_forces(geom: CornerGeometry, z, phi, theta, w, phi_dot, theta_dot, fz_eps):
    """Upward force of spring + damper + anti-roll bar + preload on each body corner [N].

    Thesis 2.23 and 2.27 in ISO signs (module docstring): ``P_i - k_i dz_i - c_i dz_i' -
    arb_i y_i phi``.

    Args:
        geom: corner geometry.
        z: [m] heave. phi: [rad] roll. theta: [rad] pitch.
        w: [m/s] heave rate. phi_dot, theta_dot: [rad/s] Euler-angle rates.
        fz_eps: [N] smoothing width of the wheel-lift clamp (sets the preload).

    Returns:
        (4,) [N] suspension forces (before jacking; may be negative when a wheel would lift).
    """
    dz = corner_deflection(geom, z, phi, theta)
    dz_rate = corner_deflection_rate(geom, w, phi_dot, theta_dot)
    preload = static_preload(geom.static_load, fz_eps)
    return preload - geom.k * dz - geom.c * dz_rate - geom.arb * geom.y * phi


def jacking_forces(geom: CornerGeometry, lateral_force_body):
    """Vertical linkage (jacking) force on the body at each corner [N], up positive.

    ``F_jack_i = -Y_i h_rc / y_i``: ``-Y h_rc / (t/2)`` at a left wheel, ``+Y h_rc / (t/2)`` at
    a right wheel (docs/physics.md sec. 4), with ``Y_i`` the lateral tyre force in the body frame.

    Example:
        >>> import jax.numpy as jnp
        >>> from diffveh.io.presets import default_car
        >>> p = default_car()
        >>> geom = corner_geometry(p.suspension, p.mass, p.a, p.b)
        >>> # left turn, Y = 1 kN at every wheel: right (outer) wheels lift, left ones pull down
        >>> [round(float(f)) for f in jacking_forces(geom, jnp.full(4, 1000.0))]
        [-115, 115, -176, 176]
    """
    return -lateral_force_body * geom.h_rc / geom.y


def normal_loads(f_susp, f_jack, fz_eps):
    """Tyre normal loads ``smooth_relu(F_susp + F_jack)`` [N]: a lifted wheel carries ~0."""
    return smooth_relu(f_susp + f_jack, fz_eps)


def solve_normal_loads(
    geom: CornerGeometry,
    f_susp,
    lateral_force_fn: Callable,
    n_iter: int,
    fz_eps: float,
    aux_init=None,
    f_jack_init=None,
):
    """Normal-load / lateral-force fixed point with jacking (docs/physics.md sec. 4).

    Starting from zero jacking force (or ``f_jack_init``, e.g. the previous time step's
    solution: a warm start), ``n_iter`` passes of::

        Fz = smooth_relu(F_susp + F_jack);  Y = lateral_force_fn(Fz);  F_jack = -Y h_rc / y

    in a rolled ``lax.fori_loop`` with static bounds (differentiated through every pass; never
    unrolled in Python: docs/performance.md, "The XLA CPU flag and rolled loops"). The map
    contracts by about ``mu h_rc / (t/2)`` (~0.15 for a passenger car) per pass, so the
    default 10 passes converge to ~1e-8.

    Args:
        geom: corner geometry.
        f_susp: (4,) [N] suspension forces (:func:`suspension_forces`).
        lateral_force_fn: maps (4,) normal loads [N] to (4,) body-frame lateral tyre forces
            [N]; with ``aux_init`` it maps ``(fz, aux)`` to ``(forces, aux)``, so that
            other quantities that depend on the tyre forces (the compliance steer) are
            iterated jointly with the loads.
        n_iter: number of passes (static; 0 gives no jacking).
        fz_eps: [N] smoothing width of the wheel-lift clamp.
        aux_init: optional pytree, the starting value of the jointly iterated quantities.
        f_jack_init: optional (4,) [N] starting jacking forces (default zero).

    Returns:
        ``(fz, f_jack)``: (4,) normal loads from the final jacking forces and those forces [N]
        (with ``aux_init``: ``(fz, f_jack, aux)``). Evaluate the tyres once more at ``fz``
        for the forces that go with them.
    """
    with_aux = aux_init is not None

    def body(_, carry):
        f_jack, aux = carry
        fz = normal_loads(f_susp, f_jack, fz_eps)
        if with_aux:
            y, aux = lateral_force_fn(fz, aux)
        else:
            y = lateral_force_fn(fz)
        return jacking_forces(geom, y), aux

    f_jack0 = jnp.zeros_like(f_susp) if f_jack_init is None else f_jack_init
    init = (f_jack0, aux_init if with_aux else jnp.zeros(()))
    f_jack, aux = jax.lax.fori_loop(0, n_iter, body, init)
    fz = normal_loads(f_susp, f_jack, fz_eps)
    return (fz, f_jack, aux) if with_aux else (fz, f_jack)


def solve_normal_loads_and_forces(
    geom: CornerGeometry,
    f_susp,
    tyre_fn: Callable,
    n_iter: int,
    fz_eps: float,
    aux_init,
    f_jack_init=None,
):
    """:func:`solve_normal_loads` with the final tyre evaluation as the loop's last pass.

    ``tyre_fn(fz, aux) -> (lateral_force_body, aux, outputs)`` runs ``n_iter + 1`` times in
    one rolled ``fori_loop``; the last pass's ``outputs`` are the tyres at the loads of the
    ``n_iter``-th jacking forces, exactly what :func:`solve_normal_loads` followed by one more
    tyre evaluation gives, with the tyre code compiled once instead of twice (the loop body
    and the evaluation after it).

    Args:
        geom, f_susp, n_iter, fz_eps, aux_init, f_jack_init: as :func:`solve_normal_loads`.
        tyre_fn: the tyres at given loads and jointly iterated quantities, see above.

    Returns:
        ``(fz, f_jack, aux, outputs)``: the loads of the final jacking forces, those forces
        [N], the jointly iterated quantities they were evaluated with, and ``tyre_fn``'s
        outputs there.
    """
    f_jack0 = jnp.zeros_like(f_susp) if f_jack_init is None else f_jack_init
    shapes = jax.eval_shape(tyre_fn, f_susp, aux_init)[2]
    out0 = jax.tree_util.tree_map(lambda sd: jnp.zeros(sd.shape, sd.dtype), shapes)

    def body(_, carry):
        f_jack, _, aux, _ = carry
        fz = normal_loads(f_susp, f_jack, fz_eps)
        y, aux_next, out = tyre_fn(fz, aux)
        return jacking_forces(geom, y), f_jack, aux_next, (fz, aux, out)

    init = (f_jack0, f_jack0, aux_init, (f_susp, aux_init, out0))
    _, f_jack, _, (fz, aux, out) = jax.lax.fori_loop(0, n_iter + 1, body, init)
    return fz, f_jack, aux, out


def spring_roll_stiffness(params: SuspensionParams):
    """Roll stiffness of the corner springs alone per axle, ``k t^2 / 2`` [N m/rad].

    Returns:
        ``(front, rear)`` [N m/rad].
    """
    return (
        0.5 * params.k_spring_front * params.track_front**2,
        0.5 * params.k_spring_rear * params.track_rear**2,
    )


def axle_roll_stiffness(params: SuspensionParams):
    """Total roll stiffness per axle, ``K_phi = k t^2 / 2 + K_arb`` [N m/rad].

    Returns:
        ``(front, rear)`` [N m/rad].
    """
    sf, sr = spring_roll_stiffness(params)
    return sf + params.k_arb_front, sr + params.k_arb_rear


def roll_axis_height(params: SuspensionParams, a, b):
    """Roll-axis height at the mass centre, ``h_r = (h_rf b + h_rr a) / L`` [m] (thesis 2.22).

    Args:
        params: suspension parameters (roll-centre heights).
        a, b: [m] mass centre to front and rear axle.
    """
    return (params.h_rc_front * b + params.h_rc_rear * a) / (a + b)


def roll_gradient(params: SuspensionParams, mass, a, b, h_cg):
    """Steady roll angle per lateral acceleration, ``m (h_cg - h_r) / K_phi`` [rad per m/s^2].

    The roll moment of the lateral tyre forces about the roll axis over the total roll
    stiffness (the overturning moment of the displaced mass centre is neglected).
    """
    kf, kr = axle_roll_stiffness(params)
    return mass * (h_cg - roll_axis_height(params, a, b)) / (kf + kr)
