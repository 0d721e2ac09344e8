"""A table that depends on a few parameters, read with its derivative to those parameters.

A lap reads its reference speed profile (``M`` ~ 3 000 samples) ten times per step. The
profile is a function of four speed-profile limits. Differentiated in reverse mode through
the time loop, every read's cotangent is scattered into a dense ``(M,)`` cotangent of the
whole profile, and the loop's transpose adds those arrays step after step: on a 2.5 km lap
that was two thirds of the reverse gradient's time (docs/performance.md, "Gradients").

:class:`LowRank` stores the table with its Jacobian ``jac = d values / d theta`` (one
forward-mode pass with ``P`` tangents, once per lap) and :func:`read` gives every read the
exact first derivative ``d read = interp'(values, q) dq + interp(dvalues, q) +
interp(jac, q) . dtheta``: the cotangent of a read goes to the ``P`` parameters (a ``(P,)``
vector per step), not to the ``M`` samples. The values keep their derivative to everything
else (e.g. the track the profile is computed on); only the parameters' share of it is
carried by ``jac``. Second derivatives through a read are not provided (``jac`` is a
constant of the read).

Example:
    >>> import jax, jax.numpy as jnp
    >>> def table(theta):  # a table that depends on two parameters
    ...     x = jnp.linspace(0.0, 1.0, 5)
    ...     return theta[0] * x + theta[1] * x * x
    >>> def at(values, i):
    ...     return values[i]
    >>> def f(theta):
    ...     return read(at, of(table, theta), 3)
    >>> theta = jnp.array([2.0, 3.0])
    >>> [float(g) for g in jax.grad(f)(theta)]  # d/dtheta of theta0 x3 + theta1 x3^2
    [0.75, 0.5625]
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import jax
import jax.numpy as jnp
from jax.custom_derivatives import SymbolicZero

__all__ = ["LowRank", "constant", "of", "read"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class LowRank:
    """A table and its derivative to the parameters it is computed from.

    Attributes:
        values: (M, ...) the table (its derivative to the parameters removed, see :func:`of`).
        theta: (P,) the parameters (their tangents and cotangents pass through :func:`read`).
        jac: (M, ..., P) ``d values / d theta`` (a constant: no derivative of its own).
    """

    values: jax.Array
    theta: jax.Array
    jac: jax.Array


def of(fn: Callable, theta) -> LowRank:
    """The table ``fn(theta)`` with its Jacobian (``P`` forward-mode tangents).

    ``fn`` may close over other differentiable inputs; their derivative stays in ``values``.
    """
    fixed = jax.lax.stop_gradient(theta)
    # the values as fn computes them (bit for bit; the Jacobian's pass batches its own copy),
    # the Jacobian only where a derivative reads it (dead code in a plain run)
    jac = jax.lax.stop_gradient(jax.jacfwd(fn)(fixed))
    return LowRank(values=fn(fixed), theta=theta, jac=jac)


def constant(values) -> LowRank:
    """A table with no parameters of its own (``P = 0``): every derivative stays in
    ``values``, read as a plain array."""
    values = jnp.asarray(values)
    return LowRank(
        values=values,
        theta=jnp.zeros((0,), values.dtype),
        jac=jnp.zeros((*values.shape, 0), values.dtype),
    )


@functools.partial(jax.custom_jvp, nondiff_argnums=(0,))
def read(interp: Callable, table: LowRank, *args):
    """``interp(table.values, *args)``, with the derivative to ``table.theta`` through
    ``table.jac`` (module docstring). ``interp`` must be linear in the table."""
    return interp(table.values, *args)


def _zero(t) -> bool:
    return isinstance(t, SymbolicZero)


def _read_jvp(interp, primals, tangents):
    table, *args = primals
    dtable, *dargs = tangents
    y = interp(table.values, *args)
    # the derivative through the values and the query arguments that have a tangent
    live = [i for i, d in enumerate([dtable.values, *dargs]) if not _zero(d)]
    prim = [table.values, *args]
    tang = [dtable.values, *dargs]
    dy = jnp.zeros_like(y)
    if live:

        def part(*xs):
            full = list(prim)
            for i, x in zip(live, xs, strict=True):
                full[i] = x
            return interp(full[0], *full[1:])

        _, dy = jax.jvp(part, [prim[i] for i in live], [tang[i] for i in live])
    if not _zero(dtable.theta) and table.theta.shape[0] > 0:
        # the parameters' share: interpolate each column of the Jacobian (linear in the table)
        cols = jax.vmap(lambda col: interp(col, *args), in_axes=-1, out_axes=-1)(table.jac)
        dy = dy + jnp.sum(cols * dtable.theta, axis=-1)
    return y, dy


read.defjvp(_read_jvp, symbolic_zeros=True)
