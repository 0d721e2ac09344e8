"""``diffveh sweep`` split over several processes with ``jax.distributed``.

Run the same command in every process (one per host or per GPU); the options below come
first, every other argument is one of ``diffveh sweep``'s::

    python scripts/distributed_sweep.py [--coordinator HOST:PORT] [--num-processes N]
        [--process-id I] [--local-device-ids IDS] [--print-from main|all]
        --track windsor_f463 --param roll_front_share=0.3:0.7:8 [--json] [--plot FILE]

Unset options are read from ``JAX_COORDINATOR_ADDRESS``, ``JAX_NUM_PROCESSES``,
``JAX_PROCESS_ID`` or detected under SLURM / Open MPI. Process 0 prints the rows and writes
the figure. The same as ``python -m diffveh.cli.distributed``
(:func:`diffveh.cli.distributed.main`);
docs/distributed.md has a cluster recipe.
"""

import sys

from diffveh.cli import distributed

if __name__ == "__main__":
    sys.exit(distributed.main())
