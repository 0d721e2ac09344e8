"""Sweeps over several processes (hosts, GPUs) on JAX's multi-process runtime.

A sweep that outgrows one machine runs as the *same program* in ``N`` processes (one per host
or one per GPU), joined by ``jax.distributed``:

1. every process calls :func:`initialize` before any JAX computation; afterwards
   ``jax.devices()`` lists the devices of *all* processes and ``jax.local_devices()`` its own;
2. every process builds the same grid and calls :func:`diffveh.sim.batch.sweep`, whose default
   mesh (:func:`diffveh.sim.devices.batch_mesh`, here also :func:`global_mesh`) now spans every
   process. The batch axis is padded to a multiple of the device count and split over that
   1-D mesh; each process holds and integrates only the slices of its own devices (global
   ``jax.Array`` inputs, :func:`diffveh.sim.devices.put_batched`), with no communication;
3. the results are all-gathered (``jax.experimental.multihost_utils.process_allgather``,
   :func:`diffveh.sim.devices.gather`), so every process ends with the full list of rows, in batch
   order and equal to a single-process run's (``compile_s`` and ``run_s`` are each process's
   own timings). Only process 0 should print or write files (:func:`is_main_process`).

Where the settings of :func:`initialize` come from, first found first:

* its arguments (command line: ``--coordinator``, ``--num-processes``, ``--process-id``);
* the environment: ``JAX_COORDINATOR_ADDRESS`` (``host:port`` of process 0; read by JAX
  itself), ``JAX_NUM_PROCESSES`` and ``JAX_PROCESS_ID`` (read here), ``JAX_LOCAL_DEVICE_IDS``
  (read by JAX);
* JAX's cluster auto-detection: under SLURM (``srun``: ``SLURM_NTASKS``, ``SLURM_PROCID``, the
  first node of ``SLURM_STEP_NODELIST`` as coordinator, a port derived from
  ``SLURM_JOB_ID``), Open MPI (``mpirun``) and on Cloud TPU nothing needs to be given.

One process (``num_processes = 1``, given or from ``JAX_NUM_PROCESSES``) skips
``jax.distributed`` altogether: the same command is then a plain single-process sweep.

On CPU, the all-gather of the results is a cross-process collective, which needs a CPU
collectives implementation: :func:`initialize` selects ``gloo``
(``jax_cpu_collectives_implementation``; ``"mpi"`` is the other choice). GPUs use NCCL.

Command line (every process runs the same command; the arguments after the distributed ones
are those of ``diffveh sweep``)::

    python -m diffveh.cli.distributed --coordinator 127.0.0.1:12355 --num-processes 2 \\
        --process-id 0 --track windsor_f463 --param roll_front_share=0.3:0.7:8 --json
    # ... and the same with --process-id 1 (scripts/distributed_sweep.py is the same command)

See ``docs/distributed.md`` for a cluster recipe and measured throughput.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import sys
from collections.abc import Sequence

import jax

from diffveh.numerics import xla
from diffveh.sim import devices

#: Environment variables read by :func:`initialize` (besides JAX's own).
ENV_NUM_PROCESSES = "JAX_NUM_PROCESSES"
ENV_PROCESS_ID = "JAX_PROCESS_ID"
ENV_COORDINATOR = "JAX_COORDINATOR_ADDRESS"


@dataclasses.dataclass(frozen=True)
class ProcessInfo:
    """Where this process stands in the run.

    Attributes:
        process_id: this process's index (0 is the coordinator and the one that writes).
        num_processes: the number of processes.
        local_devices: the number of devices of this process.
        global_devices: the number of devices of all processes (the sweep's mesh size).
    """

    process_id: int
    num_processes: int
    local_devices: int
    global_devices: int


def _env_int(name: str) -> int | None:
    text = os.environ.get(name, "").strip()
    if not text:
        return None
    try:
        return int(text)
    except ValueError:
        raise ValueError(f"{name}={text!r}: expected a whole number") from None


def initialize(
    coordinator_address: str | None = None,
    num_processes: int | None = None,
    process_id: int | None = None,
    *,
    local_device_ids: Sequence[int] | None = None,
    cluster_detection_method: str | None = None,
    cpu_collectives: str = "gloo",
    initialization_timeout: int = 300,
) -> ProcessInfo:
    """Join this process to a multi-process JAX run (``jax.distributed.initialize``).

    Call it once per process, before any JAX computation (JAX refuses it afterwards).
    Arguments left ``None`` are taken from ``JAX_COORDINATOR_ADDRESS``, ``JAX_NUM_PROCESSES``,
    ``JAX_PROCESS_ID`` (and ``JAX_LOCAL_DEVICE_IDS``), else auto-detected by JAX under SLURM,
    Open MPI or on Cloud TPU (module docstring). With one process nothing is initialized.

    Args:
        coordinator_address: ``host:port`` of process 0, reachable from every process (process
            0 listens on that port).
        num_processes: the number of processes.
        process_id: this process's index, ``0 <= process_id < num_processes``.
        local_device_ids: the local devices this process uses (e.g. ``[0]`` for one GPU per
            process on a multi-GPU host); default: JAX's (under SLURM / Open MPI on GPUs one
            per process, otherwise all).
        cluster_detection_method: passed to JAX (``"slurm"``, ``"ompi"``, ``"mpi4py"``,
            ``"deactivate"``); default: try every known cluster environment.
        cpu_collectives: ``jax_cpu_collectives_implementation`` for CPU devices (``"gloo"``
            or ``"mpi"``); ``None`` leaves JAX's setting.
        initialization_timeout: [s] how long to wait for all processes to connect.

    Returns:
        This process's :class:`ProcessInfo`.

    Raises:
        ValueError: an inconsistent or missing setting (with the variable to set).
        RuntimeError: called after JAX's backend started, or twice with other settings.
    """
    if num_processes is None:
        num_processes = _env_int(ENV_NUM_PROCESSES)
    if process_id is None:
        process_id = _env_int(ENV_PROCESS_ID)
    if num_processes is not None and num_processes < 1:
        raise ValueError(f"num_processes: expected a positive count, got {num_processes}")
    if process_id is not None and num_processes is not None:
        if not 0 <= process_id < num_processes:
            raise ValueError(
                f"process_id {process_id}: expected 0 <= process_id < num_processes "
                f"({num_processes})"
            )
    if jax.distributed.is_initialized():
        info = process_info()
        if (num_processes not in (None, info.num_processes)) or (
            process_id not in (None, info.process_id)
        ):
            raise RuntimeError(
                f"jax.distributed is already initialized as process {info.process_id} of "
                f"{info.num_processes}"
            )
        return info
    if num_processes == 1:
        return process_info()
    if cpu_collectives is not None:
        jax.config.update("jax_cpu_collectives_implementation", cpu_collectives)
    try:
        jax.distributed.initialize(
            coordinator_address=coordinator_address,
            num_processes=num_processes,
            process_id=process_id,
            local_device_ids=None if local_device_ids is None else list(local_device_ids),
            cluster_detection_method=cluster_detection_method,
            initialization_timeout=initialization_timeout,
        )
    except ValueError as err:
        raise ValueError(
            f"jax.distributed.initialize: {err} Give the coordinator address, the number of "
            f"processes and this process's id (or set {ENV_COORDINATOR}, {ENV_NUM_PROCESSES}, "
            f"{ENV_PROCESS_ID}), or run under SLURM (srun) / Open MPI (mpirun)."
        ) from None
    return process_info()


def shutdown() -> None:
    """Leave the multi-process run (``jax.distributed.shutdown``; a no-op if not joined).

    JAX also does this at exit; call it to release the coordinator early.
    """
    if jax.distributed.is_initialized():
        jax.distributed.shutdown()


def process_info() -> ProcessInfo:
    """This process's :class:`ProcessInfo` (starts JAX's backend if it has not started)."""
    return ProcessInfo(
        process_id=jax.process_index(),
        num_processes=jax.process_count(),
        local_devices=jax.local_device_count(),
        global_devices=jax.device_count(),
    )


def is_main_process() -> bool:
    """Whether this is process 0, the one that prints and writes files."""
    return jax.process_index() == 0


def global_mesh():
    """The sweep's 1-D batch mesh over the devices of all processes."""
    return devices.batch_mesh(jax.devices())


def _device_ids(text: str) -> list[int]:
    try:
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected comma-separated integers") from None


def _check_args(args) -> None:
    """The distributed options' ranges (``ValueError`` naming the flag, the value, the range)."""
    n, pid = args.num_processes, args.process_id
    if n is not None and n < 1:
        raise ValueError(f"--num-processes {n}: expected a whole number >= 1")
    if pid is not None and pid < 0:
        raise ValueError(f"--process-id {pid}: expected a whole number >= 0")
    if n is not None and pid is not None and pid >= n:
        raise ValueError(f"--process-id {pid}: expected 0..{n - 1} (--num-processes {n})")
    ids = args.local_device_ids
    if ids is not None:
        if not ids or min(ids) < 0 or len(set(ids)) != len(ids):
            text = ",".join(map(str, ids))
            raise ValueError(f"--local-device-ids {text!r}: expected distinct device indices >= 0")


def build_parser() -> argparse.ArgumentParser:
    """The distributed options; every other argument is passed to ``diffveh sweep``."""
    p = argparse.ArgumentParser(
        prog="python -m diffveh.cli.distributed",
        allow_abbrev=False,
        description=(
            "diffveh sweep split over several processes with jax.distributed: run the same "
            "command in every process (one per host or per GPU). Arguments other than those "
            "below are those of `diffveh sweep` (see `diffveh sweep --help`). Process 0 "
            "prints the rows and writes the figure."
        ),
        epilog=(
            "Unset options come from JAX_COORDINATOR_ADDRESS, JAX_NUM_PROCESSES, "
            "JAX_PROCESS_ID, JAX_LOCAL_DEVICE_IDS, or are detected under SLURM / Open MPI."
        ),
    )
    p.add_argument("--coordinator", metavar="HOST:PORT", help="address of process 0")
    p.add_argument("--num-processes", type=int, metavar="N", help="number of processes")
    p.add_argument("--process-id", type=int, metavar="I", help="this process, 0..N-1")
    p.add_argument(
        "--local-device-ids",
        type=_device_ids,
        metavar="IDS",
        help="comma-separated local devices of this process (e.g. one GPU each: 0)",
    )
    p.add_argument(
        "--print-from",
        choices=["main", "all"],
        default="main",
        help="processes that print the rows (default main: process 0 only)",
    )
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: join the run, then ``diffveh sweep`` with the remaining arguments.

    Returns:
        The exit status (2 for a bad setting, as ``diffveh``).
    """
    args, rest = build_parser().parse_known_args(argv)
    try:
        _check_args(args)
    except ValueError as err:  # before joining: every process refuses the same settings
        print(f"diffveh: error: {err}", file=sys.stderr)
        return 2
    xla.configure()  # before JAX's backend starts
    try:
        info = initialize(
            args.coordinator,
            args.num_processes,
            args.process_id,
            local_device_ids=args.local_device_ids,
        )
    except (ValueError, RuntimeError) as err:
        print(f"diffveh: error: {err}", file=sys.stderr)
        return 2
    print(
        f"distributed sweep: process {info.process_id} of {info.num_processes}, "
        f"{info.local_devices} local device(s) of {info.global_devices}",
        file=sys.stderr,
        flush=True,
    )
    from diffveh.cli import app as cli

    sweep_argv = ["sweep", *rest]
    if info.process_id != 0:
        plot = getattr(cli.build_parser().parse_known_args(sweep_argv)[0], "plot", None)
        if plot and plot.lower().endswith((".png", ".pdf", ".svg")):
            # only process 0 writes the figure: the others' --plot is emptied (a flag may be
            # given once; a bad name still fails in every process, as in process 0, instead
            # of leaving process 0 waiting)
            sweep_argv = _without_plot(sweep_argv)
    quiet = info.process_id != 0 and args.print_from == "main"
    with _stdout_for_rows_only(quiet):
        return cli.main(sweep_argv)


def _without_plot(argv: list[str]) -> list[str]:
    """``argv`` with the value of its ``--plot`` emptied (``--plot X`` or ``--plot=X``).

    Example:
        >>> _without_plot(["sweep", "--plot", "a.png", "--json"])
        ['sweep', '--plot', '', '--json']
    """
    out, skip = [], False
    for i, word in enumerate(argv):
        if skip:
            skip = False
            continue
        if word == "--plot" and i + 1 < len(argv):
            out += ["--plot", ""]
            skip = True
        elif word.startswith("--plot="):
            out.append("--plot=")
        else:
            out.append(word)
    return out


@contextlib.contextmanager
def _stdout_for_rows_only(quiet: bool):
    """Python's stdout on the real stdout (``quiet``: discarded), native prints on stderr.

    Native libraries print to file descriptor 1 (gloo: ``[Gloo] Rank 0 is connected to 1
    peer ranks...`` at the first collective), which would corrupt ``--json`` output; here
    descriptor 1 points at stderr meanwhile.
    """
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        target = os.devnull if quiet else saved
        with (
            open(target, "w", closefd=quiet) as stream,
            contextlib.redirect_stdout(stream),
        ):
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


if __name__ == "__main__":
    sys.exit(main())
