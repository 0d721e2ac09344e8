"""Test configuration: float64 everywhere, and the slow-test switch.

Slow tests (full laps, long manoeuvres) are marked ``@pytest.mark.slow``. They are skipped in a
plain local ``pytest`` run and run when ``CI=true`` (as in ``.ci/run``) or ``DIFFVEH_SLOW=1``.
"""

import os

import jax
import pytest

jax.config.update("jax_enable_x64", True)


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
