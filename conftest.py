"""pytest configuration for the tests and the doctests: float64, XLA flags, compilation cache,
the slow-test switch, and what is not collected.

At the repository root so that it applies to ``tests/`` and to the doctests of ``diffveh/`` and
``optimise/`` alike (``testpaths`` and ``--doctest-modules`` in pyproject.toml).

Slow tests (full laps, long manoeuvres) are marked ``@pytest.mark.slow``. They are skipped in a
plain local ``pytest`` run and run when ``CI=true`` (as in ``.ci/run``) or ``DIFFVEH_SLOW=1``.
"""

import os
import tempfile

import jax
import pytest

from diffveh.numerics import xla

# The XLA flags of the command line (diffveh.numerics.xla): before the first JAX computation.
xla.configure()

jax.config.update("jax_enable_x64", True)
# A persistent compilation cache shared by the test processes (and by later runs): a lap
# compiled by one test file is loaded, not recompiled, by the next.
jax.config.update(
    "jax_compilation_cache_dir",
    os.environ.get("DIFFVEH_JAX_CACHE", os.path.join(tempfile.gettempdir(), "diffveh-jax-cache")),
)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)

# Not collected, not even by ``pytest --doctest-modules .``: the study and tool scripts run
# their work on import, the notebooks are executed by tests/test_notebooks.py, and
# ``python -m diffveh.cli`` is the command line itself.
collect_ignore = ["studies", "scripts", "notebooks", "diffveh/cli/__main__.py"]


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
