"""Fixed-step integrators for any pytree state, and a ``lax.scan`` driver.

Right-hand sides have the form ``f(y, t) -> dy/dt`` with ``y`` any pytree of float arrays
(e.g. a :class:`~diffveh.model.vehicle.VehicleState`) and ``dy/dt`` a pytree of the same structure.

Schemes (``method``):

* ``"rk4"``: classical 4th-order Runge-Kutta, 4 evaluations per step.
* ``"heun"``: Heun's method (explicit trapezoid, 2nd order), 2 evaluations per step: the
  cheap scheme.
* ``"euler"``: explicit (forward) Euler, 1st order, 1 evaluation: the default of every lap,
  sweep, optimisation and manoeuvre (:data:`DEFAULT_METHOD` at :data:`DEFAULT_DT`).

Stability note for the vehicle model: the wheel-spin dynamics are stiff at low speed (the
slip-stiffness eigenvalue is about ``-C_kappa R_w^2 / (I_w u)``, ~ -9400/u 1/s for the default
car, where ``u`` is bounded below by the tyre's 1 m/s slip regularisation). Explicit schemes
are stable for ``dt |lambda|`` below 2.785 (RK4) or 2 (Heun, Euler), so at ``dt = 1 ms`` RK4
is stable above about 3.4 m/s and Heun above about 4.7 m/s, at ``dt = 2 ms`` RK4 above
about 6.7 m/s. The relaxed tyre slips (:mod:`diffveh.model.wheel`) bound those modes, so
explicit Euler at 2 ms is stable down to rest (``tests/test_integrate.py``); its lap times agree
with RK4 at 1 ms within the tolerance of ``tests/test_simulate.py``.
:data:`REFERENCE_CONFIG` (RK4 at 1 ms) is the accuracy reference the tests converge to.

Example:
    >>> import jax.numpy as jnp
    >>> y, ys = integrate(lambda y, t: -y, jnp.array(1.0), 0.01, 100, "rk4")
    >>> round(float(y), 6)  # exp(-1)
    0.367879
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp

__all__ = [
    "DEFAULT_DT",
    "DEFAULT_METHOD",
    "METHODS",
    "REFERENCE_CONFIG",
    "IntegratorConfig",
    "euler_step",
    "heun_step",
    "integrate",
    "order",
    "rk4_step",
    "step",
]


#: The integrator of every lap, sweep, optimisation and manoeuvre: explicit Euler ...
DEFAULT_METHOD = "euler"
#: ... at 2 ms [s].
DEFAULT_DT = 2e-3


def _axpy(y, a, dy):
    """``y + a * dy`` leaf by leaf."""
    return jax.tree_util.tree_map(lambda yi, di: yi + a * di, y, dy)


def _combine(y, a, terms):
    """``y + a * sum(w_k * k_k)`` leaf by leaf for weighted stages ``terms = [(w, k), ...]``."""

    def leaf(yi, *ks):
        acc = sum(w * ki for (w, _), ki in zip(terms, ks, strict=True))
        return yi + a * acc

    return jax.tree_util.tree_map(leaf, y, *[k for _, k in terms])


def _no_aux(f: Callable) -> Callable:
    """``f(y, t) -> dy`` as ``f(y, t) -> (dy, None)``."""
    return lambda y, t: (f(y, t), None)


def euler_step(f: Callable, y, t, dt, has_aux: bool = False):
    """One explicit Euler step: ``y + dt f(y, t)`` (order 1).

    With ``has_aux`` ``f`` returns ``(dy, aux)`` and the step ``(y_next, aux)``, ``aux`` of
    the first stage, i.e. at the start ``(y, t)`` of the step (so are the other schemes').
    """
    k1, aux = (f if has_aux else _no_aux(f))(y, t)
    y_next = _axpy(y, dt, k1)
    return (y_next, aux) if has_aux else y_next


def heun_step(f: Callable, y, t, dt, has_aux: bool = False):
    """One Heun step (explicit trapezoid, order 2)::

    k1 = f(y, t);  k2 = f(y + dt k1, t + dt);  y + dt (k1 + k2) / 2
    """
    g = f if has_aux else _no_aux(f)
    k1, aux = g(y, t)
    k2, _ = g(_axpy(y, dt, k1), t + dt)
    y_next = _combine(y, dt, [(0.5, k1), (0.5, k2)])
    return (y_next, aux) if has_aux else y_next


def rk4_step(f: Callable, y, t, dt, has_aux: bool = False):
    """One classical Runge-Kutta step (order 4)."""
    g = f if has_aux else _no_aux(f)
    half = 0.5 * dt
    k1, aux = g(y, t)
    k2, _ = g(_axpy(y, half, k1), t + half)
    k3, _ = g(_axpy(y, half, k2), t + half)
    k4, _ = g(_axpy(y, dt, k3), t + dt)
    y_next = _combine(y, dt / 6.0, [(1.0, k1), (2.0, k2), (2.0, k3), (1.0, k4)])
    return (y_next, aux) if has_aux else y_next


METHODS: dict[str, Callable] = {"rk4": rk4_step, "heun": heun_step, "euler": euler_step}
"""Step functions by name."""

_ORDERS = {"rk4": 4, "heun": 2, "euler": 1}


def order(method: str) -> int:
    """Formal order of accuracy of a method."""
    return _ORDERS[_check(method)]


def _check(method: str) -> str:
    if method not in METHODS:
        raise ValueError(f"unknown integrator {method!r}; expected one of {', '.join(METHODS)}")
    return method


def step(f: Callable, y, t, dt, method: str = DEFAULT_METHOD, has_aux: bool = False):
    """One fixed step of the named method.

    Args:
        f: right-hand side ``f(y, t) -> dy/dt`` (pytree in, same pytree out); with
            ``has_aux``, ``f(y, t) -> (dy/dt, aux)``.
        y: state pytree at time ``t``.
        t: time [s].
        dt: step [s].
        method: ``"rk4"``, ``"heun"`` or ``"euler"`` (static).
        has_aux: whether ``f`` returns auxiliary outputs.

    Returns:
        The state at ``t + dt``; with ``has_aux`` ``(state, aux)``, ``aux`` from the first
        stage, evaluated at ``(y, t)`` (every scheme here starts there), so recording a
        step's outputs costs no extra evaluation.

    Example:
        >>> import jax.numpy as jnp
        >>> y1 = step(lambda y, t: -y, jnp.array(1.0), 0.0, 0.1, "heun")
        >>> round(float(y1), 6)  # 1 - dt + dt^2 / 2
        0.905
    """
    return METHODS[_check(method)](f, y, t, dt, has_aux)


@dataclasses.dataclass(frozen=True)
class IntegratorConfig:
    """Static integrator settings (hashable; pass as a static argument).

    Attributes:
        method: ``"rk4"``, ``"heun"`` or ``"euler"``.
        dt: [s] fixed time step.
    """

    method: str = DEFAULT_METHOD
    dt: float = DEFAULT_DT

    def __post_init__(self):
        _check(self.method)
        if not (self.dt > 0):
            raise ValueError(f"integrator dt: expected a positive step in s, got {self.dt}")


REFERENCE_CONFIG = IntegratorConfig(method="rk4", dt=1e-3)
"""The accuracy reference for the vehicle model: RK4 at 1 ms (halving it changes the final state of
a 10 s manoeuvre by < 1e-6 m in position; see ``tests/test_integrate.py``)."""


def integrate(
    f: Callable,
    y0,
    dt,
    n_steps: int,
    method: str = "rk4",
    *,
    t0=0.0,
    observe: Callable | None = None,
):
    """Integrate ``dy/dt = f(y, t)`` with ``n_steps`` fixed steps in a ``lax.scan``.

    Differentiable (forward and reverse) in ``y0``, ``dt`` and anything ``f`` closes over.
    Jit it from outside with ``f``, ``n_steps``, ``method`` and ``observe`` static.

    Args:
        f: right-hand side ``f(y, t) -> dy/dt``.
        y0: initial state pytree.
        dt: [s] step.
        n_steps: number of steps (static).
        method: integrator name (static), see :data:`METHODS`.
        t0: [s] initial time.
        observe: optional ``observe(y, t) -> pytree`` recorded after every step; by default the
            state itself is recorded.

    Returns:
        ``(y_final, history)``: the final state and the stacked per-step records (leading axis
        ``n_steps``; entry k is taken at ``t0 + (k + 1) dt``).

    Example:
        >>> import jax, jax.numpy as jnp
        >>> run = jax.jit(integrate, static_argnums=(0, 3, 4))
        >>> y, ys = run(lambda y, t: jnp.stack([y[1], -y[0]]), jnp.array([1.0, 0.0]), 0.01,
        ...             628, "rk4")
        >>> round(float(y[0]), 4), round(float(y[1]), 4), ys.shape  # t = 6.28 s, about one period
        (1.0, 0.0032, (628, 2))
    """
    stepper = METHODS[_check(method)]
    n_steps = int(n_steps)
    if n_steps < 0:
        raise ValueError(f"n_steps: expected a non-negative number of steps, got {n_steps}")
    record = observe if observe is not None else (lambda y, t: y)
    t0 = jnp.asarray(t0, dtype=jnp.result_type(float))

    def body(carry, k):
        y = carry
        t = t0 + k * dt
        y_next = stepper(f, y, t, dt)
        return y_next, record(y_next, t + dt)

    return jax.lax.scan(body, y0, jnp.arange(n_steps))
