"""pytest configuration for the tests and the doctests: float64, XLA flags, compilation cache,
the test tiers, and what is not collected.

At the repository root so that it applies to ``tests/`` and to the doctests of ``diffveh/`` and
``optimise/`` alike (``testpaths`` and ``--doctest-modules`` in pyproject.toml).

Tiers (each test is in exactly one; README "Development" lists what each covers):

* **fast** (plain ``pytest``, the README's command): unit tests, physics checks and one
  compiled program of each kind on small tracks.
* **ci** (``@pytest.mark.slow``; run when ``CI=true``, as in ``.ci/run``, or
  ``DIFFVEH_SLOW=1``): adds full laps on the thesis course and Monza, gradients against
  central differences, the command line end to end, devices, distributed runs, Ctrl-C and
  the notebooks' quick settings.
* **release** (``@pytest.mark.release``; only with ``DIFFVEH_SLOW=all``): every shipped
  circuit, reverse-mode gradients of the whole thesis lap, the notebooks' full settings;
  run before a release.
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
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
# the same cache for child processes (devices, regression, distributed, notebooks, Ctrl-C,
# the command line run as a subprocess): JAX reads these variables at start
os.environ["JAX_COMPILATION_CACHE_DIR"] = jax.config.jax_compilation_cache_dir
os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0.5"
os.environ["DIFFVEH_CACHE_DIR"] = jax.config.jax_compilation_cache_dir

# Not collected, not even by ``pytest --doctest-modules .``: the study and tool scripts run
# their work on import, the notebooks are executed by tests/test_notebooks.py, and
# ``python -m diffveh.cli`` is the command line itself.
collect_ignore = ["studies", "scripts", "notebooks", "diffveh/cli/__main__.py"]


def tier() -> str:
    """``"fast"``, ``"ci"`` or ``"all"`` from ``CI`` and ``DIFFVEH_SLOW`` (module docstring)."""
    slow = os.environ.get("DIFFVEH_SLOW", "").strip().lower()
    if slow == "all":
        return "all"
    if os.environ.get("CI", "").lower() in {"1", "true", "yes"} or slow not in {"", "0"}:
        return "ci"
    return "fast"


# the tier for the test files (tests/test_properties.py sizes its example counts by it)
os.environ["DIFFVEH_TEST_TIER"] = tier()


def pytest_report_header(config):
    return f"diffveh test tier: {tier()} (DIFFVEH_SLOW=1: ci, DIFFVEH_SLOW=all: release)"


#: Scheduling hints for the two xdist workers (``--dist loadfile --no-loadscope-reorder``,
#: pyproject.toml): the files are handed out in this order, the heaviest first (longest
#: processing time first, so that the last files to run are short ones and both workers end
#: together), then the others in collection order. Ordered by their test-seconds measured on
#: the 2-core machine (CI run and fast-tier run of fb64d0d, fresh compilation cache); a wrong
#: order costs only balance. xdist's default instead hands out the files with the most tests
#: first, which left the two-test thesis-course regression and the notebooks to the end.
HEAVY_FILES = {
    "ci": (
        "tests/test_notebooks.py",
        "tests/test_gradients.py",
        "tests/test_vehicle.py",
        "tests/test_handling.py",
        "tests/test_optimise.py",
        "tests/test_lap_regression.py",
        "tests/test_envelope.py",
        "tests/test_steady_state.py",
        "tests/test_tire.py",
        "tests/test_simulate.py",
        "tests/test_manoeuvres.py",
        "tests/test_api.py",
        "diffveh/sim/steady_state.py",
        "tests/test_track.py",
        "tests/test_integrate.py",
        "tests/test_reliability.py",
        "tests/test_smoothness.py",
        "tests/test_distributed.py",
        "tests/test_limit_laps.py",
        "tests/test_batch.py",
        "tests/test_fastmath.py",
        "tests/test_human_driver.py",
        "tests/test_devices.py",
    ),
    "fast": (
        "tests/test_vehicle.py",
        "tests/test_tire.py",
        "tests/test_optimise.py",
        "tests/test_track.py",
        "tests/test_envelope.py",
        "tests/test_smoothness.py",
        "tests/test_fastmath.py",
        "tests/test_manoeuvres.py",
        "tests/test_simulate.py",
        "tests/test_batch.py",
        "tests/test_reliability.py",
    ),
}


def _heaviest_first(items, level: str) -> None:
    """Sort ``items`` in place by :data:`HEAVY_FILES` (stable: a file's tests keep their order)."""
    order = HEAVY_FILES["ci" if level == "all" else level]
    rank = {name: i for i, name in enumerate(order)}

    def key(item):
        return rank.get(item.nodeid.split("::", 1)[0], len(order))

    items.sort(key=key)


def pytest_collection_modifyitems(config, items):
    level = tier()
    _heaviest_first(items, level)
    skip_slow = pytest.mark.skip(reason="ci tier: set DIFFVEH_SLOW=1 (CI=true runs it)")
    skip_release = pytest.mark.skip(reason="release tier: set DIFFVEH_SLOW=all")
    for item in items:
        # the doctests that compile a whole rig run in the ci tier (the tests cover them)
        if item.name in SLOW_DOCTESTS:
            item.add_marker(pytest.mark.slow)
        if "release" in item.keywords and level != "all":
            item.add_marker(skip_release)
        elif "slow" in item.keywords and level == "fast":
            item.add_marker(skip_slow)


#: Doctests in the ci tier: each compiles a steady-state or manoeuvre rig of its own (10-20 s
#: on the 2-core machine); tests/test_steady_state.py and tests/test_manoeuvres.py run the
#: same rigs in the fast tier.
SLOW_DOCTESTS = {
    "diffveh.sim.steady_state",
    "diffveh.sim.steady_state.constant_radius_test",
    "diffveh.sim.steady_state.hold_circle",
    "diffveh.sim.steady_state.hold_steer",
    "diffveh.sim.step_steer",
    "diffveh.sim.sine_steer",
    "diffveh.sim.manoeuvre_rig",
    "diffveh.sim.manoeuvres",
    "diffveh.plot.manoeuvre.manoeuvre_figure",
}
