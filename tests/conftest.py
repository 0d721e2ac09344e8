"""Test configuration: float64 everywhere, and the slow-test switch.

Slow tests (full laps, long manoeuvres) are marked ``@pytest.mark.slow``. They are skipped in a
plain local ``pytest`` run and run when ``CI=true`` (as in ``.ci/run``) or ``DIFFVEH_SLOW=1``.
"""

import os
import tempfile

# The XLA CPU flag the command line sets (diffveh/cli.py; docs/performance.md): small while
# loops (the jacking fixed point) run inline instead of as separate thunks, 1.5x faster laps.
os.environ.setdefault(
    "XLA_FLAGS", "--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=1000000000"
)

import jax
import pytest

jax.config.update("jax_enable_x64", True)
# A persistent compilation cache shared by the test processes (and by later runs): a lap
# compiled by one test file is loaded, not recompiled, by the next.
jax.config.update(
    "jax_compilation_cache_dir",
    os.environ.get("DIFFVEH_JAX_CACHE", os.path.join(tempfile.gettempdir(), "diffveh-jax-cache")),
)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def _run_slow() -> bool:
    return os.environ.get("CI", "").lower() in {"1", "true", "yes"} or os.environ.get(
        "DIFFVEH_SLOW", ""
    ) not in {"", "0"}


def pytest_collection_modifyitems(config, items):
    if _run_slow():
        return
    skip = pytest.mark.skip(reason="slow: set DIFFVEH_SLOW=1 (CI=true runs it)")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
