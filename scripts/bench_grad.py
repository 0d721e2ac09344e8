"""Benchmark (not a test): cost of one gradient of a whole lap vs one forward lap.

    python scripts/bench_grad.py [--track windsor_f463] [--names roll_front_share,xi,...]
                                 [--repeats 3] [--modes forward,reverse,jacfwd]

Modes, each in a fresh subprocess (so ``ru_maxrss`` is that mode's peak resident memory):

* ``forward``: one lap, the objective only (``LapProblem.loss``, jitted);
* ``reverse``: ``jax.value_and_grad`` of the objective w.r.t. the named parameters, with the
  per-step ``jax.checkpoint`` of :data:`optimise.problem.GRAD_CONFIG`;
* ``jacfwd``: forward-mode gradient (``jax.jacfwd``, one pass with one tangent per parameter);
* ``reverse4``: reverse mode w.r.t. the vehicle and driver parameters only
  (``roll_front_share, xi, omega, kp``): the speed-profile limits enter the lap through the
  reference-speed array, whose cotangent reverse mode accumulates at every step (the costly
  part of ``reverse``).

All in float64 with :data:`optimise.problem.GRAD_CONFIG` (Euler, 2 ms, smooth gear). Prints
compile time, best-of-``repeats`` run time, the ratio to the forward lap, and peak RSS. Sets
the XLA CPU flag of SPEC sec. 10 unless ``XLA_FLAGS`` is already set. The machine may be
shared: run times are the minimum over the repeats, and the forward lap is re-measured in
every child for the ratio (same process, same load).
"""

import argparse
import json
import os
import subprocess
import sys

FLAG = "--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=1000000000"

CHILD = r"""
import json, resource, sys, time
import jax
jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
from diffveh import driver, presets, track_io
from diffveh import speed_profile as sp
from optimise.problem import LapProblem
mode, track_name, repeats = sys.argv[1], sys.argv[2], int(sys.argv[4])
names = sys.argv[3].split(",")
if mode == "reverse4":
    names = [n for n in names if n in ("roll_front_share", "xi", "omega", "kp")]
car = presets.get_preset("default")
drv = driver.make_driver(car)
trk, _ = track_io.load_track(track_name)
limits = sp.SpeedProfileParams()
prob = LapProblem.create(trk, car, limits, names)
from optimise.space import current_values
x = jnp.asarray([current_values(car, drv, limits, names)[n] for n in names])
fwd = jax.jit(prob.loss)
if mode == "forward":
    f = fwd
elif mode in ("reverse", "reverse4"):
    f = jax.jit(prob.value_and_grad("reverse"))
elif mode == "jacfwd":
    f = jax.jit(prob.value_and_grad("forward"))
def timed(fn):
    t0 = time.perf_counter(); out = jax.block_until_ready(fn(x, car, drv, limits))
    return time.perf_counter() - t0, out
t_compile, out = timed(f)
runs = [timed(f)[0] for _ in range(repeats)]
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
jax.block_until_ready(fwd(x, car, drv, limits))
t_fwd = min(timed(fwd)[0] for _ in range(repeats))
grad = None
if mode != "forward":
    (c, aux), g = out
    grad = [float(v) for v in g]
else:
    c, aux = out
print(json.dumps({"mode": mode, "names": names, "n_steps": prob.n_steps,
    "compile_s": round(t_compile, 2), "run_s": round(min(runs), 3),
    "forward_s_same_process": round(t_fwd, 3), "ratio": round(min(runs) / t_fwd, 2),
    "max_rss_mb": round(rss, 1), "cost": float(c), "lap_time_s": float(aux["lap_time"]),
    "grad": grad}))
"""


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--track", default="windsor_f463")
    ap.add_argument(
        "--names", default="roll_front_share,xi,omega,kp,a_lat_max,a_brake_max,a_drive_max"
    )
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--modes", default="forward,reverse,reverse4,jacfwd")
    ap.add_argument("--json", help="also write the rows to this new JSON file")
    args = ap.parse_args()
    env = dict(os.environ)
    env.setdefault("XLA_FLAGS", FLAG)
    print(f"XLA_FLAGS={env.get('XLA_FLAGS', '')!r}; cores: {os.cpu_count()}; track {args.track}")
    try:
        print(f"load average before: {os.getloadavg()}")
    except OSError:
        pass
    rows = []
    for mode in args.modes.split(","):
        proc = subprocess.run(
            [sys.executable, "-c", CHILD, mode, args.track, args.names, str(args.repeats)],
            capture_output=True,
            text=True,
            env=env,
        )
        if proc.returncode != 0:
            print(proc.stderr, file=sys.stderr)
            raise SystemExit(f"mode {mode} failed")
        rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    fwd = next((r for r in rows if r["mode"] == "forward"), None)
    print(
        f"{'mode':<9} {'params':>6} {'compile [s]':>11} {'run [s]':>8} {'fwd here [s]':>12} "
        f"{'ratio':>6} {'peak RSS [MB]':>13}"
    )
    for r in rows:
        print(
            f"{r['mode']:<9} {len(r['names']):>6} {r['compile_s']:>11.1f} {r['run_s']:>8.3f} "
            f"{r['forward_s_same_process']:>12.3f} {r['ratio']:>6.2f} {r['max_rss_mb']:>13.0f}"
        )
    if fwd:
        print(f"forward lap: {fwd['run_s']:.3f} s, lap time {fwd['lap_time_s']:.3f} s")
    for r in rows:
        if r["grad"]:
            print(f"{r['mode']} gradient: {dict(zip(r['names'], r['grad'], strict=True))}")
    try:
        print(f"load average after: {os.getloadavg()}")
    except OSError:
        pass
    if args.json:
        sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        from diffveh.output import write_new_json

        print(f"wrote {write_new_json(args.json, rows)}")


if __name__ == "__main__":
    main()
