"""The time loop shared by the lap and the steady-state rig: recording intervals, early exit.

A run is ``n_records`` *chunks*; a chunk advances the carry by one recording interval (a
fixed number of integrator steps, the caller's ``lax.scan`` or ``fori_loop``) and returns
one record. :func:`run` strings the chunks together in *blocks* of ``block`` chunks:

* ``early_exit=True``: a ``lax.while_loop`` over blocks that stops once ``stop(carry)`` is
  true. Under ``vmap`` the loop's predicate becomes "any lap not stopped", so a batch ends
  when its slowest member does, not at the step budget; the members already stopped are
  held by the batching rule's select (the caller's chunk must leave a stopped carry as it
  is, or harmlessly frozen). Blocks of several chunks amortise that select over the
  history buffers. Differentiable in forward mode (``jvp``); reverse mode does not
  go through a ``while_loop``.
* ``early_exit=False``: one ``lax.scan`` over every chunk (reverse-mode differentiable; the
  caller checkpoints its steps; ``block`` is not used).

Records are written into preallocated ``(n_records, ...)`` buffers (``dynamic_update_slice``
at the block's index, in place); records the run never reached are left as ``fill``
provides them, and :func:`run` returns how many chunks ran so the caller can fill the rest.

Example:
    >>> import jax.numpy as jnp
    >>> def chunk(c, k):  # one interval: c += 1; record c
    ...     return c + 1.0, c + 1.0
    >>> c, recs, n = run(chunk, jnp.zeros(()), 5, stop=lambda c: c >= 3.0, block=2)
    >>> int(n), float(c)  # stops after the block in which c reached 3
    (4, 4.0)
"""

from __future__ import annotations

import math
from collections.abc import Callable

import jax
import jax.numpy as jnp

__all__ = ["run"]


def run(
    chunk: Callable,
    carry0,
    n_records: int,
    *,
    stop: Callable | None = None,
    early_exit: bool = True,
    block: int = 1,
    fill: Callable | None = None,
):
    """Run ``n_records`` chunks of ``chunk(carry, k) -> (carry, record)``.

    Args:
        chunk: one recording interval; ``k`` is the chunk's index (int32 scalar).
        carry0: the initial carry (any pytree).
        n_records: number of chunks (static).
        stop: ``stop(carry) -> bool``; with ``early_exit`` the loop ends after the first
            block at whose end it holds. Default: never.
        early_exit: a ``while_loop`` (forward-mode differentiable) instead of a ``scan``
            (both modes).
        block: chunks per loop iteration (static).
        fill: ``fill(shape_dtype) -> array``, the initial content of the record buffers
            (default zeros).

    Returns:
        ``(carry, records, n_run)``: the final carry, the records with leading axis
        ``n_records``, and the number of chunks run (int32; ``n_records`` unless stopped
        early).
    """
    n_records = int(n_records)
    block = max(1, min(int(block), n_records))
    n_blocks = math.ceil(n_records / block)
    index = jnp.zeros((), jnp.int32)
    shapes = jax.eval_shape(chunk, carry0, index)[1]
    fill = (lambda sd: jnp.zeros(sd.shape, sd.dtype)) if fill is None else fill
    zero_rec = jax.tree_util.tree_map(lambda sd: jnp.zeros(sd.shape, sd.dtype), shapes)

    def guarded(c, k):
        # the last block may reach past n_records: those chunks do nothing
        return jax.lax.cond(k < n_records, chunk, lambda c, _: (c, zero_rec), c, k)

    def one_block(c, b):
        def inner(c, j):
            return guarded(c, b * block + j)

        c, recs = jax.lax.scan(inner, c, jnp.arange(block, dtype=jnp.int32))
        return c, recs

    if not early_exit:  # one flat scan (no blocks, no guard): the leanest for reverse mode
        carry, recs = jax.lax.scan(chunk, carry0, jnp.arange(n_records, dtype=jnp.int32))
        return carry, recs, jnp.asarray(n_records, jnp.int32)

    stop = (lambda c: jnp.zeros((), bool)) if stop is None else stop
    buffers = jax.tree_util.tree_map(
        lambda sd: fill(jax.ShapeDtypeStruct((n_blocks * block, *sd.shape), sd.dtype)), shapes
    )

    def cond(state):
        b, c, _ = state
        return (b < n_blocks) & ~stop(c)

    def body(state):
        b, c, buf = state
        c, recs = one_block(c, b)
        buf = jax.tree_util.tree_map(
            lambda x, r: jax.lax.dynamic_update_slice_in_dim(x, r, b * block, axis=0), buf, recs
        )
        return b + 1, c, buf

    b, carry, buf = jax.lax.while_loop(cond, body, (index, carry0, buffers))
    buf = jax.tree_util.tree_map(lambda x: x[:n_records], buf)
    return carry, buf, jnp.minimum(b * block, n_records).astype(jnp.int32)
