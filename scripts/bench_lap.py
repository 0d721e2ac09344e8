"""Benchmark (not a test): compile and run time of one lap, single car, float32 and float64.

    python scripts/bench_lap.py [--tracks windsor_f463,Monza] [--method euler] [--dt 0.002]

Each dtype runs in its own process (x64 is a process-wide switch). Sets the XLA CPU flag of
SPEC sec. 10 unless XLA_FLAGS is already set (``--no-flag`` to measure without it).
"""

import argparse
import json
import os
import subprocess
import sys

FLAG = "--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=1000000000"

CHILD = r"""
import json, sys, time
import jax
jax.config.update("jax_enable_x64", sys.argv[1] == "float64")
from diffveh import driver, presets, simulate, track_io, vehicle
from diffveh import speed_profile as sp
track_name, method, dt, jack = sys.argv[2], sys.argv[3], float(sys.argv[4]), int(sys.argv[5])
car = presets.get_preset("understeer")
drv = driver.make_driver(car)
trk, _ = track_io.load_track(track_name)
limits = sp.SpeedProfileParams()
cfg = simulate.SimConfig(dt=dt, method=method, vehicle=vehicle.VehicleConfig(n_jacking_iter=jack))
n = simulate.n_steps_for(trk, cfg, limits)
t0 = time.perf_counter()
comp = simulate._simulate_jit.lower(car, drv, trk, limits, cfg, n).compile()
t_compile = time.perf_counter() - t0
runs = []
for _ in range(3):
    t0 = time.perf_counter()
    res = jax.block_until_ready(comp(car, drv, trk, limits))
    runs.append(time.perf_counter() - t0)
steps = float(res.lap_time) / dt
print(json.dumps({"track": track_name, "dtype": sys.argv[1], "method": method, "dt_s": dt,
    "jacking_iterations": jack, "compile_s": round(t_compile, 2), "run_s": round(min(runs), 3),
    "lap_time_s": round(float(res.lap_time), 3), "completed": bool(res.completed),
    "us_per_step": round(min(runs) / steps * 1e6, 2)}))
"""


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tracks", default="windsor_f463,Monza")
    ap.add_argument("--method", default="euler")
    ap.add_argument("--dt", type=float, default=2e-3)
    ap.add_argument("--jacking", default="10", help="comma list of jacking iteration counts")
    ap.add_argument("--no-flag", action="store_true")
    args = ap.parse_args()
    env = dict(os.environ)
    if not args.no_flag:
        env.setdefault("XLA_FLAGS", FLAG)
    print(f"XLA_FLAGS={env.get('XLA_FLAGS', '')!r}; cores: {os.cpu_count()}")
    print(
        f"{'track':<13} {'dtype':<8} {'jack':>4} {'compile [s]':>11} {'run [s]':>8} "
        f"{'us/step':>8} {'lap [s]':>8}"
    )
    for track in args.tracks.split(","):
        for jack in args.jacking.split(","):
            for dtype in ("float32", "float64"):
                out = (
                    subprocess.run(
                        [
                            sys.executable,
                            "-c",
                            CHILD,
                            dtype,
                            track,
                            args.method,
                            str(args.dt),
                            jack,
                        ],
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
                    f"{r['track']:<13} {r['dtype']:<8} {jack:>4} {r['compile_s']:>11.2f} "
                    f"{r['run_s']:>8.3f} {r['us_per_step']:>8.2f} {r['lap_time_s']:>8.2f}"
                )


if __name__ == "__main__":
    main()
