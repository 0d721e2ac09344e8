"""The lap engine: one compiled lap program per shape, used by every way of running a lap.

A lap is three pieces (:func:`~diffveh.sim.simulate.start_lap`,
:func:`~diffveh.sim.simulate.advance_lap` over a chunk of recording intervals,
:func:`~diffveh.sim.simulate.finish_lap`). This module compiles each piece once per
*shape* and static setting and keeps the compiled program: the car, the driver, the track
and the speed limits are all traced arguments, so the only things a program depends on are

* the lap settings (:class:`~diffveh.sim.simulate.SimConfig`), the step budget and the chunk
  length (static integers: the budget is rounded to 30 s of simulated time by
  :func:`~diffveh.sim.simulate.n_steps_for`);
* the track's sample count, which :func:`diffveh.driving.centreline.process` rounds up to a
  size bucket (eight per octave), so circuits of similar length share one program;
* the batch size of a batch, the dtype (float32 / float64) and the kind of speed target
  (fixed limits or the car's envelope).

Everything that runs a lap goes through it: :func:`simulate_lap` (the library), ``diffveh
lap`` (the command line, :class:`ChunkedLap`), :func:`run_batch` (every sweep, study and
batched optimiser evaluation; a batch is the ``vmap`` of the same pieces, sharded over
devices). A host loop (:func:`diffveh.sim.chunked.run_chunks`) calls the compiled
``advance`` until every lap is done: progress between chunks, Ctrl-C keeps what is done,
and a batch ends with its slowest lap. The same lap, run by the library or by the command
line, is therefore the same compiled computation's result (bit-identical;
``tests/test_engine.py``).

What differentiates is the pure lap, :func:`diffveh.sim.simulate.lap` (the same pieces in
one traced function, for ``jit``, ``vmap``, ``grad`` and ``jacfwd``): :func:`simulate_lap`
called with traced arguments (inside ``jax.grad``, say) runs that instead of the host loop.

Example:
    >>> import numpy as np
    >>> from diffveh.driving import centreline, driver
    >>> from diffveh.driving.speed_profile import SpeedProfileParams
    >>> from diffveh.io import presets
    >>> ring = centreline.process(centreline.circle_points(50.0, 100), np.full(100, 4.0),
    ...                           np.full(100, 4.0), correct_widths=False)
    >>> car = presets.default_car()
    >>> d = driver.make_driver(car)
    >>> res = simulate_lap(car, d, ring)
    >>> n = compilation_count()
    >>> wider = centreline.process(centreline.circle_points(52.0, 100), np.full(100, 4.0),
    ...                            np.full(100, 4.0), correct_widths=False)
    >>> res2 = simulate_lap(car, d, wider)  # 327 m against 314 m: the same size bucket
    >>> compilation_count() == n, bool(res2.summary.lap_time > res.summary.lap_time)
    (True, True)
"""

from __future__ import annotations

import functools
import math
import threading
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from diffveh.driving import speed_profile as sp
from diffveh.sim import chunked, devices, simulate
from diffveh.sim.chunked import ChunkedRun
from diffveh.sim.lap_result import LapResult

__all__ = [
    "ChunkedLap",
    "compilation_count",
    "compiled",
    "run_batch",
    "run_lap",
    "simulate_lap",
]

_CACHE: dict = {}
_LOCK = threading.Lock()


def _aval_key(tree):
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    return treedef, tuple(
        (tuple(np.shape(x)), str(jnp.result_type(x)), bool(getattr(x, "weak_type", False)))
        for x in leaves
    )


def _as_arrays(tree):
    """Every leaf a JAX array: the compiled programs are keyed and called on arrays.

    A Python float leaf (``dataclasses.replace(car, mass=1250.0)``) would be a weakly typed
    scalar, a different argument type from the strongly typed leaf it replaced, and so a
    new compilation of the same lap; it takes the floating dtype of the other leaves
    instead (the dtype a weak scalar computes in beside them, so no value changes)."""
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    arrays = [jnp.asarray(x) for x in leaves]
    strong = [a.dtype for a in arrays if not a.weak_type and jnp.issubdtype(a.dtype, jnp.floating)]
    if strong:
        dtype = jnp.result_type(*strong)
        arrays = [
            a.astype(dtype) if a.weak_type and jnp.issubdtype(a.dtype, jnp.floating) else a
            for a in arrays
        ]
    return jax.tree_util.tree_unflatten(treedef, arrays)


@functools.cache
def _pieces(config: simulate.SimConfig, n_steps: int, k: int, batched: bool):
    """The three traceable pieces of a lap (batched: ``vmap`` over car, driver, limits and
    the carry; the track shared)."""

    def start(car, driver, track, limits):
        return simulate.start_lap(car, driver, track, limits, config, n_steps)

    def advance(car, driver, track, ctx, carry):
        return simulate.advance_lap(car, driver, track, ctx, carry, config, n_steps, k)

    def finish(carry):
        return simulate.finish_lap(carry, config, n_steps)

    if batched:
        start = jax.vmap(start, in_axes=(0, 0, None, 0))
        advance = jax.vmap(advance, in_axes=(0, 0, None, 0, 0))
        finish = jax.vmap(finish)
    return {"start": start, "advance": advance, "finish": finish}


def compiled(
    piece: str,
    config: simulate.SimConfig,
    n_steps: int,
    k: int,
    args: tuple,
    *,
    batched: bool = False,
    mesh=None,
):
    """The compiled program of one piece (``"start"``, ``"advance"``, ``"finish"``) for
    these argument shapes, compiled on first use and kept for the process.

    ``mesh`` (batched only): the batch axis is sharded over its devices, the track
    replicated (:mod:`diffveh.sim.devices`).
    """
    key = (piece, config, int(n_steps), int(k), batched, mesh, _aval_key(args))
    with _LOCK:
        prog = _CACHE.get(key)
    if prog is not None:
        return prog
    fn = _pieces(config, int(n_steps), int(k), batched)[piece]
    if mesh is not None:
        rep, split = devices.shardings(mesh)
        ins = {
            "start": (split, split, rep, split),
            "advance": (split, split, rep, split, split),
            "finish": (split,),
        }[piece]
        jitted = jax.jit(fn, in_shardings=ins, out_shardings=split)
    else:
        jitted = jax.jit(fn)
    prog = jitted.lower(*args).compile()
    with _LOCK:
        _CACHE.setdefault(key, prog)
    return prog


def compilation_count() -> int:
    """How many lap programs (pieces) this process has compiled: a no-recompile check."""
    return len(_CACHE)


class ChunkedLap:
    """One lap's (or a batch's) compiled pieces, to run in chunks
    (:func:`~diffveh.sim.chunked.run_chunks`).

    Compiling (or fetching the programs compiled before for these shapes) happens in the
    constructor, so a caller can time it apart from the run; :meth:`run` never recompiles
    for parameters of the same shapes.

    Args:
        vehicle_params, driver, track, limits: as for :func:`simulate_lap` (their shapes fix
            the program); with ``batched``, the car, driver and limits carry a leading batch
            axis and the track is shared.
        config: the lap settings.
        n_steps: the static step budget (:func:`~diffveh.sim.simulate.n_steps_for`).
        records_per_chunk: recording intervals per chunk (default
            :func:`~diffveh.sim.chunked.chunk_records` for the batch size).
        batched: run the ``vmap`` of the pieces.
        mesh: (batched only) the device mesh the batch axis is sharded over.
    """

    def __init__(
        self,
        vehicle_params,
        driver,
        track,
        limits,
        config: simulate.SimConfig,
        n_steps: int,
        records_per_chunk: int | None = None,
        *,
        batched: bool = False,
        mesh=None,
    ):
        self.config, self.n_steps = config, int(n_steps)
        self.batched = batched
        size = int(jax.tree_util.tree_leaves(vehicle_params)[0].shape[0]) if batched else 1
        self.n_records = self.n_steps // config.record_every
        self.records_per_chunk = (
            chunked.chunk_records(config, self.n_steps, size)
            if records_per_chunk is None
            else int(records_per_chunk)
        )
        self.n_chunks = math.ceil(self.n_records / self.records_per_chunk)
        self._place = lambda args: args
        if mesh is not None and not mesh.is_multi_process:
            # placed once, as the programs expect them (else every chunk would copy them)
            rep, split = devices.shardings(mesh)
            self._place = lambda args: jax.device_put(args, (split, split, rep, split))
        args = self._arguments(vehicle_params, driver, track, limits)
        cfg, n, k = config, self.n_steps, self.records_per_chunk
        kw = {"batched": batched, "mesh": mesh}
        self._start = compiled("start", cfg, n, k, args, **kw)
        ctx, carry = self._start.out_info
        self._advance = compiled("advance", cfg, n, k, (*args[:3], ctx, carry), **kw)
        self._finish = compiled("finish", cfg, n, k, (carry,), **kw)

    def _arguments(self, vehicle_params, driver, track, limits):
        return self._place(_as_arrays((vehicle_params, driver, track, limits)))

    def run(
        self, vehicle_params, driver, track, limits, on_chunk: Callable | None = None
    ) -> ChunkedRun:
        """Run the lap(s); ``on_chunk(k, carry)`` after each chunk (e.g. a progress bar)."""
        car, drv, trk, lim = self._arguments(vehicle_params, driver, track, limits)
        ctx, carry = self._start(car, drv, trk, lim)
        carry, recs, interrupted = chunked.run_chunks(
            # the carry is not donated: after an interrupt the last complete one is read
            lambda c: self._advance(car, drv, trk, ctx, c),
            carry,
            self.n_chunks,
            # every process's laps (a multi-process mesh; as it is on one process)
            done=lambda c: bool(np.all(devices.gather(c.done))),
            on_chunk=on_chunk,
            fetch=lambda r: jax.device_get(devices.gather(r)),
        )
        summary, frozen = jax.device_get(devices.gather(self._finish(carry)))
        hist = chunked.assemble(recs, frozen, self.n_records, axis=1 if self.batched else 0)
        steps = len(recs) * self.records_per_chunk * self.config.record_every
        return ChunkedRun(
            result=LapResult(history=hist, summary=summary),
            interrupted=interrupted,
            n_chunks=len(recs),
            steps_run=min(steps, self.n_steps),
            context=ctx,
        )


def run_lap(
    vehicle_params, driver, track, limits, config: simulate.SimConfig, n_steps: int, **kw
) -> ChunkedRun:
    """One lap on the engine (compiled once per shape), in chunks: a :class:`ChunkedRun`."""
    lap = ChunkedLap(vehicle_params, driver, track, limits, config, n_steps)
    return lap.run(vehicle_params, driver, track, limits, **kw)


def run_batch(
    cars,
    drivers,
    track,
    limits,
    config: simulate.SimConfig,
    n_steps: int,
    *,
    mesh=None,
    on_chunk: Callable | None = None,
    on_compiled: Callable | None = None,
):
    """A batch of laps on one track: ``cars``, ``drivers`` and ``limits`` carry a leading
    batch axis (already padded to whole slices of ``mesh``'s devices by the caller:
    :func:`diffveh.sim.batch.batched_laps`), the track is shared. ``on_chunk(n)`` after each
    chunk of ``n`` steps; ``on_compiled()`` once the programs are ready.

    Returns:
        The batched :class:`~diffveh.sim.chunked.ChunkedRun` (its ``context`` holds each
        lap's reference speed).
    """
    lap = ChunkedLap(cars, drivers, track, limits, config, n_steps, batched=True, mesh=mesh)
    if on_compiled is not None:
        on_compiled()
    steps = lap.records_per_chunk * config.record_every
    tick = None if on_chunk is None else (lambda i, c: on_chunk(steps))
    return lap.run(cars, drivers, track, limits, on_chunk=tick)


def _traced(tree) -> bool:
    return any(isinstance(x, jax.core.Tracer) for x in jax.tree_util.tree_leaves(tree))


def simulate_lap(
    vehicle_params,
    driver,
    track,
    limits: sp.SpeedProfileParams | None = None,
    config: simulate.SimConfig | None = None,
) -> LapResult:
    """Simulate one lap (compiled once per shape: tracks of similar length share it).

    Args:
        vehicle_params: the car.
        driver: the driver (gains and internal model), see
            :func:`diffveh.driving.driver.make_driver`.
        track: the processed track.
        limits: what the driver's reference speed is built from: fixed limits
            (:class:`~diffveh.driving.speed_profile.SpeedProfileParams`, the default ones if
            None) or the car's :class:`~diffveh.model.envelope.Envelope` (QSS profile at the
            driver's aggression).
        config: static settings (``SimConfig()`` if None).

    Returns:
        :class:`~diffveh.sim.lap_result.LapResult` (host arrays). Called with traced
        arguments (inside ``jit``, ``grad``, ``vmap``) it returns the pure lap's traced
        result (:func:`diffveh.sim.simulate.lap`).

    Example:
        >>> import numpy as np
        >>> from diffveh.driving import centreline, driver
        >>> from diffveh.io import presets
        >>> ring = centreline.process(centreline.circle_points(50.0, 100), np.full(100, 4.0),
        ...                           np.full(100, 4.0), correct_widths=False)
        >>> car = presets.get_preset("understeer")
        >>> res = simulate_lap(car, driver.make_driver(car), ring)
        >>> bool(res.summary.completed and not res.summary.off_track)
        True
    """
    limits = sp.SpeedProfileParams() if limits is None else limits
    config = simulate.SimConfig() if config is None else config
    if _traced((vehicle_params, driver, track, limits)):
        # inside a transformation: the pure lap, its budget from whatever is concrete
        try:
            n_steps = simulate.n_steps_for(track, config, limits, driver.aggression)
        except jax.errors.ConcretizationTypeError:
            try:
                n_steps = simulate.n_steps_for(track, config)
            except jax.errors.ConcretizationTypeError:
                raise ValueError(
                    "simulate_lap: with a traced track the step budget cannot be chosen; set "
                    "SimConfig.t_max (or call diffveh.sim.simulate.lap with n_steps)"
                ) from None
        return simulate.lap(vehicle_params, driver, track, limits, config, n_steps)
    n_steps = simulate.n_steps_for(track, config, limits, driver.aggression)
    return run_lap(vehicle_params, driver, track, limits, config, n_steps).result
