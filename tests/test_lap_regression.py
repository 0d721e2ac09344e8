"""The fast lap path against the reference settings: same lap within 1 ms and 1 mm.

Reference: 10 cold passes of the normal-load / jacking fixed point at every evaluation (the
thesis's form, ``SimConfig(jacking_passes=None)``) and the scan over the whole step budget.
Fast: the defaults (2 passes warm-started from the previous step) on the lap engine, and the
pure lap's early exit (a while_loop that ends at the finish, what a forward-mode gradient
runs). Thesis course and Monza, default car and driver, Euler at 2 ms, float64 here and
float32 in a child process (x64 is process-wide).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import dataclasses, json, sys
import jax
jax.config.update("jax_enable_x64", sys.argv[1] == "float64")
import diffveh
from diffveh.driving import driver
from diffveh.io import presets, track_io
from diffveh.sim import simulate
from diffveh.driving import speed_profile as sp
car = diffveh.get_preset("default")
drv = diffveh.make_driver(car)
base = diffveh.SimConfig(dt=2e-3, method="euler")
configs = {
    "reference": dataclasses.replace(base, jacking_passes=None, early_exit=False),
    "default": base,
    "early_exit": dataclasses.replace(base, early_exit=True),
}
out = {}
lim = sp.SpeedProfileParams()
for name in ("windsor_f463", "Monza"):
    trk, _ = diffveh.load_track(name)
    for key, cfg in configs.items():
        if key == "early_exit":  # the pure lap (one program), its while_loop to the finish
            n = simulate.n_steps_for(trk, cfg, lim, drv.aggression)
            r = jax.jit(lambda c, d, t, l: simulate.lap(c, d, t, l, cfg, n))(car, drv, trk, lim)
        else:  # the lap engine (the library's and the command line's lap)
            r = diffveh.simulate_lap(car, drv, trk, lim, cfg)
        m = r.summary
        out[f"{name}/{key}"] = [float(m.lap_time), float(m.rms_offset), bool(m.completed)]
print(json.dumps(out))
"""


@pytest.mark.slow
@pytest.mark.parametrize("dtype", ["float64", "float32"])
def test_fast_settings_give_the_reference_lap(dtype):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, dtype],
        capture_output=True,
        text=True,
        env=env,
        timeout=900,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    laps = json.loads(proc.stdout.strip().splitlines()[-1])
    for track in ("windsor_f463", "Monza"):
        t_ref, rms_ref, done_ref = laps[f"{track}/reference"]
        assert done_ref
        for key in ("default", "early_exit"):
            t, rms, done = laps[f"{track}/{key}"]
            assert done
            assert abs(t - t_ref) <= 1e-3, (track, key, t, t_ref)  # s
            assert abs(rms - rms_ref) <= 1e-3, (track, key, rms, rms_ref)  # m
