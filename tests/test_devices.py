"""Multi-device sweeps: two forced host devices give the same results as one."""

import json
import os
import subprocess
import sys
import textwrap

import jax.numpy as jnp
import numpy as np
import pytest

from diffveh.sim import devices

CHILD = textwrap.dedent(
    """
    import json, math
    import jax
    jax.config.update("jax_enable_x64", True)
    import numpy as np
    import diffveh
    from diffveh.sim import batch, devices
    from diffveh.io import presets
    from diffveh.driving import centreline
    assert len(jax.devices()) == 2, jax.devices()
    n = 160
    xy = centreline.circle_points(50.0, n)
    ring = centreline.process(xy, np.full(n, 4.0), np.full(n, 4.0), correct_widths=False)
    car = diffveh.get_preset("default")
    grid = {"roll_front_share": [0.3, 0.5, 0.7]}
    out = {}
    for name, devs in (("one", jax.devices()[:1]), ("two", jax.devices())):
        rows = batch.sweep(ring, car, grid, skills=[1.0, 1.5], mesh=devices.batch_mesh(devs))
        out[name] = [[r["lap_time_s"], r["rms_offset_m"], r["max_abs_offset_m"]] for r in rows]
    print("RESULT " + json.dumps(out))
    """
)


@pytest.mark.slow
def test_two_host_devices_give_the_same_sweep_as_one():
    env = dict(os.environ)
    env["XLA_FLAGS"] = "--xla_force_host_platform_device_count=2"
    proc = subprocess.run(
        [sys.executable, "-c", CHILD], capture_output=True, text=True, env=env, timeout=900
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = next(x for x in proc.stdout.splitlines() if x.startswith("RESULT "))
    out = json.loads(line[len("RESULT ") :])
    assert len(out["two"]) == 6  # 3 shares x 2 skills, an odd count per device after padding
    np.testing.assert_allclose(out["two"], out["one"], rtol=1e-12, atol=0)


def test_sharded_pads_and_trims_on_one_device():
    run = devices.sharded(lambda a, x: a * x, n_shared=1)
    np.testing.assert_allclose(run(2.0, jnp.arange(5.0)), 2.0 * np.arange(5.0))
