"""The host side of a chunked run: the chunk loop, the assembled history, the size estimate.

A compiled lap (:mod:`diffveh.sim.engine`) is three pieces (:func:`~diffveh.sim.simulate.start_lap`,
:func:`~diffveh.sim.simulate.advance_lap` over ``chunk_records`` recording intervals,
:func:`~diffveh.sim.simulate.finish_lap`); :func:`run_chunks` is the Python loop that calls
the middle one until every lap is done. Between chunks the loop reports progress, and a
``KeyboardInterrupt`` (Ctrl-C) ends it with what is done: the records so far, the metrics so
far, and ``interrupted`` set. A chunk is a fraction of a second (:func:`chunk_records`), so
Ctrl-C takes effect within that.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import numpy as np

from diffveh.sim import simulate
from diffveh.sim.lap_result import LapResult

__all__ = [
    "CHUNK_STEPS",
    "RECORD_BYTES",
    "STEP_COST_S",
    "ChunkedRun",
    "assemble",
    "chunk_records",
    "estimate",
    "run_chunks",
]

#: Integrator steps of all laps together in one chunk: about 0.15 s on this project's 2-core
#: CPU for the 10-DOF car (4 000 steps of one lap took 35 ms), so Ctrl-C and progress
#: respond within a fraction of a second, while the per-call cost (tens of microseconds)
#: stays far below a chunk's.
CHUNK_STEPS = 16000


#: [s] One integrator step of one lap on one core of this project's 2-core x86 CPU (Euler
#: 4 000 steps in 35 ms, measured with ``ChunkedLap`` on the Windsor track; Heun and RK4
#: evaluate the car two and four times per step). An estimate for the size check of the
#: command line (an accelerator is faster), not a promise.
STEP_COST_S = {"euler": 9e-6, "heun": 1.8e-5, "rk4": 3.6e-5}

#: [B] Host memory per record of one lap: the 26 float64 values of a
#: :class:`~diffveh.sim.lap_result.History` record, held three times (the chunks' device
#: copies, their host copies, the assembled history).
RECORD_BYTES = 3 * 26 * 8


def estimate(config: simulate.SimConfig, n_steps: int, batch: int = 1) -> dict:
    """The size of a run before it starts: ``steps`` (per lap), ``records`` (per lap),
    ``seconds`` (at most, on one CPU core, :data:`STEP_COST_S`) and ``bytes`` (history
    memory, :data:`RECORD_BYTES`).

    Example:
        >>> e = estimate(simulate.SimConfig(dt=1e-6), 150_000_000)
        >>> round(e["seconds"] / 60), round(e["bytes"] / 1e9, 1)  # --dt 1e-6 on a 2.5 km track
        (22, 9.4)
    """
    n_records = n_steps // config.record_every
    return {
        "steps": int(n_steps),
        "records": int(n_records),
        "seconds": n_steps * batch * STEP_COST_S.get(config.method, STEP_COST_S["rk4"]),
        "bytes": n_records * batch * RECORD_BYTES,
    }


def chunk_records(config: simulate.SimConfig, n_steps: int, batch: int = 1) -> int:
    """Recording intervals per chunk: about :data:`CHUNK_STEPS` steps over the ``batch``
    laps, at least one interval, at most the whole lap."""
    per_lap = max(1, CHUNK_STEPS // max(1, int(batch)))
    n_records = n_steps // config.record_every
    return int(min(n_records, max(1, round(per_lap / config.record_every))))


@dataclasses.dataclass(frozen=True)
class ChunkedRun:
    """The outcome of a chunked run.

    Attributes:
        result: the :class:`~diffveh.sim.lap_result.LapResult` (host arrays); after an
            interrupt, the records so far (the rest repeat the last one, ``active`` False)
            and the summary of the distance covered (``completed`` False unless it finished).
        interrupted: stopped by Ctrl-C (``KeyboardInterrupt``) before every lap was done.
        n_chunks: chunks run.
        steps_run: integrator steps run per lap (``n_chunks * chunk_records * record_every``).
        context: the lap's :class:`~diffveh.sim.simulate.LapContext` (the reference speeds
            and the driver's internal model; device arrays, batched for a batch).
    """

    result: LapResult
    interrupted: bool
    n_chunks: int
    steps_run: int
    context: object = None


def run_chunks(
    advance: Callable,
    carry,
    n_chunks: int,
    *,
    done: Callable,
    on_chunk: Callable | None = None,
    fetch: Callable = jax.device_get,
):
    """Call ``carry, rec = advance(carry)`` up to ``n_chunks`` times, stopping once
    ``done(carry)`` holds; a ``KeyboardInterrupt`` between or during chunks stops it too.
    ``fetch`` copies a chunk's records to the host (``jax.device_get``; an all-gather on a
    multi-process mesh).

    Returns:
        ``(carry, records, interrupted)``: the last complete carry, the host copies of the
        chunks' records (a list, in order) and whether an interrupt stopped the loop.
    """
    recs: list = []
    try:
        for k in range(n_chunks):
            if done(carry):
                break
            new_carry, rec = advance(carry)
            rec = fetch(rec)  # waits for the chunk
            # one statement: an interrupt leaves the carry and its records consistent
            carry, recs = new_carry, [*recs, rec]
            if on_chunk is not None:
                on_chunk(k + 1, carry)
    except KeyboardInterrupt:
        return carry, recs, True
    return carry, recs, False


def assemble(recs: list, frozen, n_records: int, axis: int = 0):
    """The full history from the chunks' records: concatenated along ``axis`` (0 for one
    lap, 1 under a batch axis), cut at ``n_records``, the records never reached filled
    with ``frozen`` (the last record, ``active`` False)."""
    frozen = jax.device_get(frozen)

    def one(f, *hs):
        f = np.asarray(f)
        h = np.concatenate(hs, axis=axis) if hs else np.zeros_like(np.expand_dims(f, axis)[:0])
        h = np.take(h, np.arange(min(h.shape[axis], n_records)), axis=axis)
        missing = n_records - h.shape[axis]
        if missing:
            shape = list(np.expand_dims(f, axis).shape)
            shape[axis] = missing
            pad = np.broadcast_to(np.expand_dims(f, axis), shape)
            h = np.concatenate([h, pad.astype(h.dtype)], axis=axis)
        return h

    return jax.tree_util.tree_map(one, frozen, *recs)
