"""The public API (README "API"): every exported name resolves, and the README's Python
example runs as printed."""

from __future__ import annotations

import math
import re
from pathlib import Path

import jax
import numpy as np
import pytest

import diffveh

ROOT = Path(__file__).resolve().parents[1]


def test_every_exported_name_exists_and_is_documented_in_the_readme():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    api = readme[readme.index("## API") :]
    api = api[: api.index("\n## ", 4)]
    for name in diffveh.__all__:
        assert getattr(diffveh, name) is not None
        assert f"`{name}" in api, f"{name} is exported but not in the README's API table"


def test_the_api_runs_a_short_lap():
    track, _ = diffveh.load_track("windsor_f463")
    car = diffveh.get_preset("default")
    res = diffveh.simulate_lap(
        car, diffveh.make_driver(car), track, config=diffveh.SimConfig(t_max=2.0)
    )
    assert isinstance(res, diffveh.LapResult)
    # 2 s from the start speed, no flag raised: the distance along the (nearly straight)
    # start is the integral of the forward speed over the 2 s, and the lap is not finished
    act = np.asarray(res.history.active)
    t, u = np.asarray(res.history.t)[act], np.asarray(res.history.speed)[act]
    covered = float(np.sum(0.5 * (u[1:] + u[:-1]) * np.diff(t))) + float(u[-1]) * (2.0 - t[-1])
    assert float(res.summary.distance) == pytest.approx(covered, rel=0.02)
    assert 15.0 < float(u[0]) and float(res.summary.distance) > 2.0 * 0.9 * float(u[0])
    assert not bool(res.summary.completed)
    assert float(res.summary.lap_time) == pytest.approx(2.0)  # an unfinished lap: the budget
    assert not bool(res.summary.off_track) and not bool(res.summary.non_finite)


@pytest.mark.slow
def test_the_readme_python_example_runs(capsys):
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme[readme.index("## Python example") :]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    exec(compile(code, "README.md", "exec"), {})
    lines = capsys.readouterr().out.strip().splitlines()
    lap_time, completed, _ = lines[0].split()
    assert completed == "True" and 40.0 < float(lap_time) < 200.0
    grad = float(lines[1])
    assert math.isfinite(grad) and grad != 0.0
    assert jax.config.jax_enable_x64  # the example switched it on (tests run in x64 anyway)
    assert np.isfinite(grad)
