"""Sharding a batch of laps over every available JAX device (a 1-D mesh over the batch axis).

A batched computation ``f(*shared, *batched)`` — shared arguments (the base car, driver,
limits) replicated on every device, batched arguments split along their leading axis — runs
under ``jax.jit`` with ``NamedSharding``: XLA partitions the ``vmap``-ed lap so each device
integrates its slice of the batch, with no communication until the results are gathered.
The batch is padded to a multiple of the device count (by repeating its last point) and the
padding is dropped from the results, so the output equals the one-device result exactly.

On one CPU this uses every host "device" JAX sees. To give a multi-core CPU several devices,
set ``XLA_FLAGS=--xla_force_host_platform_device_count=N`` before JAX starts. On a GPU
machine the same code shards over the GPUs (``jax.devices()`` lists them). Across several
hosts, call ``jax.distributed.initialize()`` on every host first: ``jax.devices()`` then lists
the devices of all hosts and :func:`batch_mesh` spans them (each host must run the same
program; see the JAX multi-process documentation and :mod:`diffveh.cli.distributed`). On such a
multi-process mesh :func:`put_batched` turns the (identical) host copies of the batched inputs
into global arrays and :func:`gather` brings every process's slice of the results back to
every process (``multihost_utils.process_allgather``); on one process both leave the arrays
as they are.

Example:
    >>> run = sharded(lambda a, x: a * x, n_shared=1)
    >>> [float(y) for y in run(2.0, jnp.arange(5.0))]  # split over the devices
    [0.0, 2.0, 4.0, 6.0, 8.0]
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from jax.experimental import multihost_utils
from jax.sharding import Mesh, NamedSharding, PartitionSpec

BATCH_AXIS = "batch"


def batch_mesh(devices=None) -> Mesh:
    """A 1-D mesh named ``"batch"`` over ``devices`` (all of ``jax.devices()`` by default)."""
    devs = jax.devices() if devices is None else list(devices)
    return Mesh(np.array(devs), (BATCH_AXIS,))


def shardings(mesh: Mesh) -> tuple[NamedSharding, NamedSharding]:
    """``(replicated, split)``: every device holds the whole array, or its slice of the
    leading batch axis."""
    return NamedSharding(mesh, PartitionSpec()), NamedSharding(mesh, PartitionSpec(BATCH_AXIS))


def put_batched(mesh: Mesh, *arrays):
    """Host arrays (or pytrees of them) -> arrays split along their leading axis over ``mesh``.

    On a single-process mesh the arrays are returned as they are (``jax.jit`` places them).
    On a multi-process mesh (after ``jax.distributed.initialize``) every process must hold
    the same full arrays; each becomes one global ``jax.Array`` of which this process
    stores only the slices of its own devices (``jax.make_array_from_callback``). The
    leading size must divide by the mesh size (pad first).

    Returns:
        The arrays, in order (a tuple).
    """
    if not mesh.is_multi_process:
        return arrays
    split = NamedSharding(mesh, PartitionSpec(BATCH_AXIS))

    def put(x):
        x = np.asarray(x)
        x = x.astype(jax.dtypes.canonicalize_dtype(x.dtype), copy=False)
        return jax.make_array_from_callback(x.shape, split, lambda idx, x=x: x[idx])

    return tuple(jax.tree_util.tree_map(put, a) for a in arrays)


def gather(tree):
    """Every leaf of ``tree`` in full on every process (host ``numpy`` arrays).

    Leaves that span several processes (global arrays sharded over a multi-process mesh)
    are all-gathered with ``jax.experimental.multihost_utils.process_allgather`` (every
    process must call this, in the same order); a tree with no such leaf is returned as it
    is, so single-process results stay ``jax.Array``.
    """
    leaves = jax.tree_util.tree_leaves(tree)
    if all(not isinstance(y, jax.Array) or y.is_fully_addressable for y in leaves):
        return tree
    return multihost_utils.process_allgather(tree, tiled=True)


def _pad(x, n_pad):
    if n_pad == 0:
        return x
    last = jnp.repeat(x[-1:], n_pad, axis=0)
    return jnp.concatenate([x, last], axis=0)


def sharded(f, n_shared: int, mesh: Mesh | None = None):
    """Wrap ``f(*shared, *batched)`` to run with its batch axis sharded over ``mesh``.

    Args:
        f: a pure function whose first ``n_shared`` arguments are shared (any pytrees) and
            whose remaining arguments are pytrees of arrays with a common leading batch axis;
            it must return pytrees with that batch axis leading (e.g. a ``vmap``).
        n_shared: number of leading shared arguments.
        mesh: a 1-D mesh (:func:`batch_mesh` by default).

    Returns:
        ``g(*shared, *batched)`` with the same results as ``f``, computed on all devices.
    """
    mesh = batch_mesh() if mesh is None else mesh
    n_dev = mesh.devices.size
    replicated, split = shardings(mesh)

    @functools.cache
    def compiled(n_batched):
        in_shardings = (replicated,) * n_shared + (split,) * n_batched
        return jax.jit(f, in_shardings=in_shardings, out_shardings=split)

    def g(*args):
        shared, batched = args[:n_shared], args[n_shared:]
        leaves = jax.tree_util.tree_leaves(batched)
        if not leaves:
            raise ValueError("sharded: no batched argument given")
        size = int(np.shape(leaves[0])[0])
        n_pad = (-size) % n_dev
        batched = jax.tree_util.tree_map(lambda x: _pad(jnp.asarray(x), n_pad), batched)
        out = compiled(len(batched))(*shared, *batched)
        return jax.tree_util.tree_map(lambda y: y[:size], out)

    return g
