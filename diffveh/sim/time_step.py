"""The largest time step an explicit integrator resolves for a car: its fastest modes.

An explicit scheme is stable for a linear mode ``dy/dt = lambda y`` while ``|R(dt lambda)| <=
1``, with ``R`` the scheme's stability polynomial (``1 + z`` for Euler, ``1 + z + z^2/2`` for
Heun, the Taylor polynomial of degree 4 for RK4). A step past that makes the mode grow by
``|R| > 1`` every step: the car's fastest modes ring instead of decaying, until the tyres'
saturation bounds them. The lap then still finishes, with a wrong time (docs/physics.md,
"Time step").

The fastest modes of this model are the wheel-tyre modes: each wheel's spin couples to its
relaxed longitudinal slip (:mod:`diffveh.model.wheel`). Linearised in straight running at
speed ``u`` (slip stiffness ``C_k`` at the static load, rolling radius ``R``, spin inertia
``I_w``, relaxation length ``sigma_k``, carcass damping ``tau``)::

    lambda^2 + (|u| / sigma_k + b tau) lambda + b = 0,     b = C_k R^2 / (sigma_k I_w),

a pair with ``|lambda|^2 = b`` (about 190 rad/s for the default car) damped by the carcass at
rest and by the speed when rolling. Euler's limit is then ``dt < tau + |u| I_w / (C_k R^2)``:
4.0 ms at rest, 8 ms at 40 m/s; at high speed the pair splits and its fast real root
``~ -|u| / sigma_k`` binds again (5.4 ms at 80 m/s). :func:`wheel_mode_eigenvalues` is this
formula (cheap: the command line checks every run's ``--dt`` with it);
:func:`eigenvalues` takes the eigenvalues of the whole model's Jacobian (every state: body,
suspension, lateral slips) at the same speeds, about 20 s to compile, and
tests/test_time_step.py checks that the formula's limit is the whole model's.

Named simplification: straight running with the wheels rolling freely. Cornering and braking
lower the tyres' local slip stiffness (past the peak it falls), which slows these modes, so
straight running is where they are fastest.
"""

from __future__ import annotations

import functools

import jax
import jax.flatten_util
import jax.numpy as jnp
import numpy as np

from diffveh.model import equilibrium, suspension, tire, vehicle

__all__ = [
    "SPEEDS_MPS",
    "STABILITY",
    "TOP_SPEED_MPS",
    "check_time_step",
    "eigenvalues",
    "max_stable_dt",
    "wheel_mode_eigenvalues",
]

#: [m/s] The fastest speed checked: beyond any road car's lap.
TOP_SPEED_MPS = 90.0
#: [m/s] The straight-running speeds whose modes are checked.
SPEEDS_MPS = (0.0, 1.0, 2.0, 5.0, 10.0, 15.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0)
#: Stability polynomial coefficients ``R(z) = sum c_k z^k`` of each scheme.
STABILITY = {
    "euler": (1.0, 1.0),
    "heun": (1.0, 1.0, 0.5),
    "rk4": (1.0, 1.0, 0.5, 1.0 / 6.0, 1.0 / 24.0),
}


@functools.partial(jax.jit, static_argnames="n_speeds")
def _jacobians(car, speeds, n_speeds: int):
    def one(u):
        s0 = equilibrium.static_state(car, u)
        flat, unravel = jax.flatten_util.ravel_pytree(s0)

        def f(y):
            ds = vehicle.derivatives(unravel(y), vehicle.Controls.straight(0.0), car)
            return jax.flatten_util.ravel_pytree(ds)[0]

        return jax.jacfwd(f)(flat)

    return jax.vmap(one)(speeds)


def eigenvalues(car: vehicle.VehicleParams, speeds=SPEEDS_MPS) -> np.ndarray:
    """(n_speeds, n_states) complex eigenvalues [1/s] of the model's Jacobian in straight
    running at each speed (zero controls), in the car's float type (the eigenvalues are
    taken in float64 on the host)."""
    speeds_a = jnp.asarray(speeds, jnp.asarray(car.mass).dtype)
    jac = np.asarray(_jacobians(car, speeds_a, len(speeds)), dtype=np.float64)
    return np.linalg.eigvals(jac)


def wheel_mode_eigenvalues(car: vehicle.VehicleParams, speeds=SPEEDS_MPS) -> np.ndarray:
    """(n_speeds, 4) complex eigenvalues [1/s] of the front and rear wheel-tyre modes (two
    roots per axle) at each speed, from the formula of the module docstring."""
    w = car.wheels
    fz = np.asarray(suspension.static_corner_loads(car.mass, car.a, car.b), float)
    ck = np.array([float(tire.longitudinal_stiffness(w.tire, fz[i])) for i in (0, 2)])
    sigma, tau = float(w.relaxation_length_longitudinal), float(w.carcass_damping)
    b = ck * float(w.wheel_radius) ** 2 / (sigma * float(w.wheel_inertia))  # (2,) [1/s^2]
    u = np.abs(np.asarray(speeds, float))[:, None]
    a = u / sigma + b * tau  # (n, 2)
    root = np.sqrt((a * a - 4.0 * b).astype(complex))
    return np.concatenate([(-a + root) / 2.0, (-a - root) / 2.0], axis=1)


def _growth(method: str, z: np.ndarray) -> np.ndarray:
    coeffs = STABILITY[method]
    r = np.zeros_like(z)
    for c in reversed(coeffs):  # Horner
        r = r * z + c
    return np.abs(r)


def max_stable_dt(
    car: vehicle.VehicleParams, method: str = "euler", lam: np.ndarray | None = None
) -> float:
    """[s] The largest step for which ``method`` keeps every decaying mode of ``car`` decaying
    (``|R(dt lambda)| <= 1`` for every eigenvalue with a negative real part, at every speed of
    :data:`SPEEDS_MPS`). Neutral modes (positions, heading) and the modes that grow in the
    physics itself (an oversteering car above its critical speed) are not the integrator's.

    Args:
        car: the vehicle.
        method: ``"euler"``, ``"heun"`` or ``"rk4"``.
        lam: eigenvalues to check (default: :func:`wheel_mode_eigenvalues`; pass
            :func:`eigenvalues` for the whole model's).

    Example:
        >>> from diffveh.io.presets import default_car
        >>> round(max_stable_dt(default_car(), "euler") * 1e3, 1)  # [ms] at rest
        4.0
    """
    if method not in STABILITY:
        raise ValueError(f"method {method!r}: expected one of {', '.join(STABILITY)}")
    lam = wheel_mode_eigenvalues(car) if lam is None else np.asarray(lam)
    lam = lam[np.real(lam) < -1e-6]
    if lam.size == 0:
        return float("inf")

    def stable(dt: float) -> bool:
        return bool(np.all(_growth(method, dt * lam) <= 1.0 + 1e-12))

    grid = np.geomspace(1e-5, 1.0, 600)  # the first unstable step on a fine grid ...
    bad = next((dt for dt in grid if not stable(dt)), None)
    if bad is None:
        return float(grid[-1])
    lo = float(grid[max(np.searchsorted(grid, bad) - 1, 0)])
    hi = float(bad)
    for _ in range(60):  # ... then bisected
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


def check_time_step(car: vehicle.VehicleParams, method: str, dt: float, where: str) -> float:
    """Refuse (``ValueError``) a step above the largest stable one of ``method`` for ``car``;
    returns that limit [s]. ``where`` names the input (``--dt``)."""
    limit = max_stable_dt(car, method)
    if dt > limit:
        others = ", ".join(
            f"{m} {max_stable_dt(car, m) * 1e3:.2f} ms" for m in STABILITY if m != method
        )
        raise ValueError(
            f"{where} {dt:g}: {method} is unstable for this car's wheel-tyre modes above "
            f"{limit * 1e3:.2f} ms (their fastest time constants; {others}); expected a step "
            "below that (the default 0.002 s resolves them; docs/physics.md, 'Time step')"
        )
    return limit
