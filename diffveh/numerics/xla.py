"""The XLA flags diffveh runs with: one source for the command line, scripts, notebooks, tests.

On the CPU backend XLA runs a small ``while`` loop (the jacking fixed point inside every time
step) as a separate thunk unless its body is below a byte threshold; raising the threshold
runs it inline, which makes a lap about 1.5x faster (docs/performance.md). The flag must be in
``XLA_FLAGS`` before the first JAX computation of the process (XLA reads it when the backend
starts), so call :func:`configure` first thing.

Example:
    >>> env = {}
    >>> configure(env)
    '--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=1000000000'
    >>> configure({"XLA_FLAGS": "--xla_backend_extra_options=mine"})  # the user's own wins
    '--xla_backend_extra_options=mine'
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping

#: The option diffveh sets, and its value.
OPTION = "--xla_backend_extra_options"
VALUE = "xla_cpu_small_while_loop_byte_threshold=1000000000"
FLAG = f"{OPTION}={VALUE}"


def configure(environ: MutableMapping[str, str] | None = None) -> str:
    """Add :data:`FLAG` to ``XLA_FLAGS`` (unless the variable already sets ``OPTION``, which is
    then left as the user wrote it); returns the resulting value.

    Args:
        environ: the environment to change (default ``os.environ``).
    """
    env = os.environ if environ is None else environ
    current = env.get("XLA_FLAGS", "")
    if OPTION not in current:
        env["XLA_FLAGS"] = f"{current} {FLAG}".strip()
    return env["XLA_FLAGS"]
