"""Benchmark (not a test): sweep throughput with one and with two host devices.

    python scripts/bench_devices.py [--batch 8] [--track windsor_f463] [--dtype float32]

Each device count runs in a fresh process with
``XLA_FLAGS=--xla_force_host_platform_device_count=N`` (plus the small-while flag of SPEC sec.
10) and times the same batched sweep (roll_front_share values x one skill) after compilation.
"""

import argparse
import json
import os
import subprocess
import sys

CHILD = r"""
import json, sys, time
import jax
jax.config.update("jax_enable_x64", sys.argv[1] == "float64")
import numpy as np
from diffveh import batch, presets, track_io
track, _ = track_io.load_track(sys.argv[2])
b = int(sys.argv[3])
car = presets.get_preset("default")
grid = {"roll_front_share": np.linspace(0.3, 0.7, b)}
batch.sweep(track, car, grid, skills=[1.0])                 # compile (and warm up)
t0 = time.perf_counter()
rows = batch.sweep(track, car, grid, skills=[1.0])
dt = time.perf_counter() - t0
print(json.dumps({"devices": len(jax.devices()), "laps": b, "run_s": rows[0]["run_s"],
                  "wall_s": round(dt, 3), "completed": sum(r["completed"] for r in rows)}))
"""

FLAG = "--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=1000000000"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--track", default="windsor_f463")
    ap.add_argument("--dtype", default="float32", choices=["float32", "float64"])
    args = ap.parse_args()
    print(f"{args.batch} laps of {args.track}, {args.dtype}, {os.cpu_count()} cores")
    for n in (1, 2):
        env = dict(os.environ)
        env["XLA_FLAGS"] = f"--xla_force_host_platform_device_count={n} {FLAG}"
        out = (
            subprocess.run(
                [sys.executable, "-c", CHILD, args.dtype, args.track, str(args.batch)],
                capture_output=True,
                text=True,
                env=env,
                check=True,
            )
            .stdout.strip()
            .splitlines()[-1]
        )
        r = json.loads(out)
        print(
            f"{r['devices']} device(s): batch of {r['laps']} in {r['run_s']:.2f} s = "
            f"{r['laps'] / r['run_s']:.2f} laps/s ({r['completed']} completed)"
        )


if __name__ == "__main__":
    main()
