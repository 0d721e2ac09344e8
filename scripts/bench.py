"""Benchmark (not a test): what a lap, a batch and a gradient cost, with two baselines.

    python scripts/bench.py [--json OUT.json] [--quick] [--sections lap,batch,...]
                            [--track windsor_f463] [--batches 1,8,32,64,256]

Sections, each measured in a fresh child process (``cli`` runs the command itself; x64, the
host device count and the peak resident memory are per process; the XLA CPU small-while flag
of docs/performance.md is set unless ``XLA_FLAGS`` is already set):

* ``cli``: ``diffveh lap`` and ``diffveh sweep`` (the largest of ``--batches`` roll shares,
  two host devices) as a user runs them, each twice with a fresh compilation cache: wall time,
  the commands' own ``compile_s`` and ``run_s``, laps/s.
* ``tracks``: a lap on each shipped circuit in one process: how many lap programs the engine
  compiles for them.
* ``lap``: one lap of the default car with the default driver, fixed-limit profile, explicit
  Euler at 2 ms (the ``diffveh lap`` settings), float32 and float64: compile time, run time
  (best of three), us per step, and XLA's cost analysis of one step (FLOPs, transcendentals)
  against the machine's peak FLOP rate.
* ``batch``: ``diffveh.sim.batch.batched_laps`` over roll-stiffness shares, float32, batch
  sizes ``--batches`` on one device and on two host devices (one per core): laps/s and the
  cost of a batched lap relative to the single lap.
* ``grad``: the objective's gradient w.r.t. the seven optimisable parameters
  (roll_front_share, xi, omega, kp, a_lat_max, a_brake_max, a_drive_max) in forward mode
  (``jax.jacfwd``) and reverse mode (``jax.value_and_grad``, a checkpoint per step), float64,
  against one forward evaluation of the objective in the same process, with peak RSS.
* ``envelope``: the g-g-v envelope of the default car at the default ``EnvelopeConfig``
  (float64): trace and lowering, XLA compilation, the HLO text's size and the run time.
* ``baselines``: the same model without this project's loop: scipy's ``solve_ivp`` (RK45)
  over the jitted vector field with the driver in the loop (the route a user would take),
  and a Python loop of jitted single steps; both over the first ``--baseline-s`` seconds of
  the lap, extrapolated to the lap's duration (float64).

Prints one table per section and the ratios; ``--json`` writes every figure to a new file
(strict JSON: ``{"rows": [...]}``, a figure that is not a number is ``null`` and listed under
``"null_values"``). Bad flags (a ``--json`` that cannot be written, a batch size or horizon out of
range) are refused before anything runs; if the file cannot be written at the end, the rows are
printed as JSON on stdout before the error.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from diffveh.io.output import check_output_file, dumps, write_new_json
from diffveh.numerics import xla  # the flag only (no JAX computation in the parent)

GRAD_NAMES = "roll_front_share,xi,omega,kp,a_lat_max,a_brake_max,a_drive_max"


# --------------------------------------------------------------------------- child side
def _setup(dtype: str):
    import jax

    jax.config.update("jax_enable_x64", dtype == "float64")
    from diffveh.driving import driver
    from diffveh.driving import speed_profile as sp
    from diffveh.io import presets, track_io
    from diffveh.sim import simulate

    car = presets.get_preset("default")
    return jax, car, driver.make_driver(car), sp.SpeedProfileParams(), simulate, track_io


def _rss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _best(fn, repeats=3):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


LAP_CONFIG = dict(dt=2e-3, method="euler")


def _single_lap(jax, simulate, car, drv, trk, limits, cfg):
    """The engine's lap (the library's simulate_lap and the command line's lap): compile,
    then the best of three runs of the compiled pieces in chunks."""
    from diffveh.sim import engine

    n = simulate.n_steps_for(trk, cfg, limits, drv.aggression)
    t0 = time.perf_counter()
    lap = engine.ChunkedLap(car, drv, trk, limits, cfg, n)
    t_compile = time.perf_counter() - t0
    t_run, run = _best(lambda: lap.run(car, drv, trk, limits))
    return n, t_compile, t_run, run.result


def child_lap(args):
    jax, car, drv, limits, simulate, track_io = _setup(args.dtype)
    import jax.numpy as jnp

    trk, _ = track_io.load_track(args.track)
    cfg = simulate.SimConfig(**LAP_CONFIG)
    n, t_compile, t_run, res = _single_lap(jax, simulate, car, drv, trk, limits, cfg)
    steps = float(res.summary.lap_time) / cfg.dt
    # XLA's cost analysis of one step (the whole lap's loop counts its body once)
    ctx, carry = simulate.start_lap(car, drv, trk, limits, cfg, n)
    one = jax.jit(lambda c: simulate._live_step(car, drv, ctx, trk, cfg, c)[0])
    cost = one.lower(carry).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost
    flops = float(cost.get("flops", float("nan")))
    trans = float(cost.get("transcendentals", float("nan")))
    del jnp
    return {
        "section": "lap",
        "track": args.track,
        "dtype": args.dtype,
        "n_steps_budget": n,
        "steps": round(steps),
        "compile_s": round(t_compile, 2),
        "run_s": round(t_run, 4),
        "us_per_step": round(t_run / steps * 1e6, 3),
        "lap_time_s": round(float(res.summary.lap_time), 4),
        "rms_offset_m": round(float(res.summary.rms_offset), 6),
        "completed": bool(res.summary.completed),
        "flops_per_step": flops,
        "transcendentals_per_step": trans,
        "gflops_achieved": round(flops * steps / t_run / 1e9, 3),
        "peak_rss_mb": round(_rss_mb(), 1),
    }


def child_batch(args):
    import numpy as np

    jax, car, drv, limits, simulate, track_io = _setup(args.dtype)
    from diffveh.sim import batch

    trk, _ = track_io.load_track(args.track)
    cfg = batch.SWEEP_CONFIG
    _, _, t_single, res1 = _single_lap(jax, simulate, car, drv, trk, limits, cfg)
    rows = []
    for b in [int(x) for x in args.batches.split(",")]:
        shares = np.linspace(0.35, 0.65, b).reshape(b, 1)
        skills = np.ones(b)
        # compiled apart from the run (timing["compile_s"] / ["run_s"])
        res, _, timing = batch.batched_laps(
            trk, car, drv, limits, ["roll_front_share"], shares, skills, cfg
        )
        t_run = timing["run_s"]
        rows.append(
            {
                "section": "batch",
                "dtype": args.dtype,
                "devices": timing["devices"],
                "batch": b,
                "compile_s": round(timing["compile_s"], 2),
                "run_s": round(t_run, 3),
                "laps_per_s": round(b / t_run, 3),
                "s_per_lap": round(t_run / b, 4),
                "single_lap_s": round(t_single, 4),
                "batched_over_single": round(t_run / b / t_single, 3),
                "completed": int(np.sum(np.asarray(res.summary.completed))),
                "peak_rss_mb": round(_rss_mb(), 1),
            }
        )
    del res1
    return rows


def child_grad(args):
    jax, car, drv, limits, _, track_io = _setup("float64")
    import jax.numpy as jnp

    from diffveh.sim.parameters import current_values
    from optimise.problem import LapProblem

    trk, _ = track_io.load_track(args.track)
    names = GRAD_NAMES.split(",")
    prob = LapProblem.create(trk, car, limits, names)
    x = jnp.asarray([current_values(car, drv, limits, names)[n] for n in names])
    fwd = jax.jit(prob.loss)
    f = fwd if args.mode == "objective" else jax.jit(prob.value_and_grad(args.mode))
    t0 = time.perf_counter()
    out = jax.block_until_ready(f(x, car, drv, limits))
    t_compile = time.perf_counter() - t0
    t_run, out = _best(lambda: jax.block_until_ready(f(x, car, drv, limits)))
    rss = _rss_mb()
    jax.block_until_ready(fwd(x, car, drv, limits))
    t_obj, _ = _best(lambda: jax.block_until_ready(fwd(x, car, drv, limits)))
    grad = None if args.mode == "objective" else [float(g) for g in out[1]]
    return {
        "section": "grad",
        "mode": args.mode,
        "n_params": len(names),
        "compile_s": round(t_compile, 2),
        "run_s": round(t_run, 3),
        "objective_s": round(t_obj, 3),
        "over_objective": round(t_run / t_obj, 2),
        "peak_rss_mb": round(rss, 1),
        "grad": grad,
    }


def child_baselines(args):
    import numpy as np
    from scipy.integrate import solve_ivp

    jax, car, drv, limits, simulate, track_io = _setup("float64")
    import jax.numpy as jnp
    from jax.flatten_util import ravel_pytree

    from diffveh.sim import frenet

    trk, _ = track_io.load_track(args.track)
    cfg = simulate.SimConfig(**LAP_CONFIG)
    _, _, t_lap, res = _single_lap(jax, simulate, car, drv, trk, limits, cfg)
    lap_time = float(res.summary.lap_time)
    v_ref = simulate.reference_speed(trk, limits, drv.aggression)
    model = simulate.drv.internal_model(car, drv.multipliers)
    c0 = simulate._initial_carry(car, drv, model, trk, v_ref, cfg, 100.0)
    horizon = float(args.baseline_s)

    # (1) a Python loop of jitted single steps (the project's step, driver and all)
    one = jax.jit(lambda c: simulate._live_step(car, drv, model, trk, v_ref, cfg, c)[0])
    c = jax.block_until_ready(one(c0))
    n = round(horizon / cfg.dt)
    t0 = time.perf_counter()
    c = c0
    for _ in range(n):
        c = one(c)
    jax.block_until_ready(c)
    t_loop = (time.perf_counter() - t0) * lap_time / horizon

    # (2) solve_ivp (RK45) over the jitted vector field, the driver evaluated inside it (its
    # delay and lag states are the project's discrete ones, so here the law acts directly)
    y0, unravel = ravel_pytree(c0.state)

    def vf(y):
        st = unravel(y)
        ctrl = simulate.controls(car, drv, model, trk, v_ref, st, c0.memory, cfg)[0]
        d_car, _ = simulate.vehicle.evaluate(st.car, ctrl, car, cfg.vehicle)
        kappa = simulate.interpolate(trk, st.s).curvature
        s_dot, n_dot, dpsi_dot = frenet.pose_rates(st, d_car, kappa)
        return ravel_pytree(simulate.LapState(car=d_car, s=s_dot, n=n_dot, dpsi=dpsi_dot))[0]

    vf_jit = jax.jit(vf)
    vf_jit(y0).block_until_ready()
    calls = [0]

    def rhs(t, y):
        calls[0] += 1
        return np.asarray(vf_jit(jnp.asarray(y)))

    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, horizon), np.asarray(y0), method="RK45", rtol=1e-6, atol=1e-8)
    t_ivp = (time.perf_counter() - t0) * lap_time / horizon
    return {
        "section": "baselines",
        "horizon_s": horizon,
        "lap_s": round(t_lap, 3),
        "python_loop_lap_s": round(t_loop, 2),
        "solve_ivp_lap_s": round(t_ivp, 2),
        "solve_ivp_rhs_calls": calls[0],
        "solve_ivp_status": int(sol.status),
        "python_loop_over_lap": round(t_loop / t_lap, 1),
        "solve_ivp_over_lap": round(t_ivp / t_lap, 1),
    }


def child_tracks(args):
    """One lap on each shipped circuit (fixed limits, float32): how many lap programs the
    engine compiles for them (three pieces per size bucket)."""
    _, car, drv, limits, simulate, track_io = _setup("float32")
    from diffveh.sim import engine

    cfg = simulate.SimConfig(**LAP_CONFIG)
    names = track_io.shipped_tracks()
    t0 = time.perf_counter()
    buckets = set()
    for name in names:
        trk, _ = track_io.load_track(name)
        buckets.add(trk.n_points)
        engine.simulate_lap(car, drv, trk, limits, cfg)
    return {
        "section": "tracks",
        "circuits": len(names),
        "size_buckets": len(buckets),
        "lap_programs": engine.compilation_count(),
        "wall_s": round(time.perf_counter() - t0, 1),
    }


def child_envelope(args):
    """The envelope's program: trace + lowering, compilation, HLO size, one run (float64)."""
    import jax

    jax.config.update("jax_enable_x64", True)
    from diffveh.io import presets
    from diffveh.model import envelope

    car, cfg = presets.default_car(), envelope.EnvelopeConfig()
    t0 = time.perf_counter()
    lowered = envelope._envelope_jit.trace(car, cfg).lower()
    t1 = time.perf_counter()
    compiled = lowered.compile()
    t2 = time.perf_counter()
    env = jax.block_until_ready(compiled(car))
    t3 = time.perf_counter()
    return {
        "section": "envelope",
        "trace_lower_s": round(t1 - t0, 2),
        "compile_s": round(t2 - t1, 2),
        "hlo_mb": round(len(lowered.as_text()) / 1e6, 2),
        "run_s": round(t3 - t2, 3),
        "max_lateral_30_mps": round(float(envelope.max_lateral_at(env, 30.0)), 3),
    }


CHILDREN = {
    "tracks": child_tracks,
    "envelope": child_envelope,
    "lap": child_lap,
    "batch": child_batch,
    "grad": child_grad,
    "baselines": child_baselines,
}


# --------------------------------------------------------------------------- parent side
def _child(section, env, **kw):
    cmd = [sys.executable, os.path.abspath(__file__), "--child", section]
    for k, v in kw.items():
        cmd += [f"--{k.replace('_', '-')}", str(v)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        sys.stderr.write(proc.stderr)
        raise SystemExit(f"bench: section {section} {kw} failed")
    return _rows_from_child(proc.stdout.strip().splitlines()[-1])


def _rows_from_child(line: str) -> list[dict]:
    """The rows of a child's strict-JSON line, its nulls for non-finite figures back to NaN.

    Example:
        >>> _rows_from_child('{"rows": [{"a": null, "b": 1}], "null_values": {"rows[0].a": "nan"}}')
        [{'a': nan, 'b': 1}]
    """
    out = json.loads(line)
    rows = out["rows"]
    for where, what in out.get("null_values", {}).items():
        m = re.fullmatch(r"rows\[(\d+)\]\.(\w+)", where)
        if m:
            rows[int(m.group(1))][m.group(2)] = float(what)
    return rows


def _child_line(out) -> str:
    """One strict-JSON line of a child's result (a row or a list of rows)."""
    return dumps({"rows": out if isinstance(out, list) else [out]}, indent=None)


SECTIONS = (*CHILDREN, "cli")


def _cli(argv: list[str], env: dict) -> dict:
    """Run ``diffveh ARGV --json`` (the installed command line's path: its XLA flag, float64,
    its compilation cache); its wall time and the JSON it prints."""
    cmd = [sys.executable, "-m", "diffveh.cli", *argv, "--json"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        sys.stderr.write(proc.stderr)
        raise SystemExit(f"bench: {' '.join(argv)} failed")
    out = json.loads(proc.stdout)
    first = out[0] if isinstance(out, list) else out
    return {"wall_s": round(wall, 2), "compile_s": first["compile_s"], "run_s": first["run_s"]}


def cli_rows(track: str, batch: int) -> list[dict]:
    """The command line's own path: ``diffveh lap`` twice with a fresh compilation cache (the
    first run compiles, the second loads), and ``diffveh sweep`` of ``batch`` roll shares on
    two host devices, twice likewise."""
    import tempfile

    rows = []
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, DIFFVEH_CACHE_DIR=cache)
        env.pop("XLA_FLAGS", None)  # the command line sets its own flag
        for run in ("first", "second"):
            r = _cli(["lap", "--track", track], env)
            rows.append({"section": "cli", "command": "lap", "run": run, **r})
        env_d = dict(env, XLA_FLAGS="--xla_force_host_platform_device_count=2")
        sweep = ["sweep", "--track", track, "--param", f"roll_front_share=0.3:0.7:{batch}"]
        for run in ("first", "second"):
            r = _cli(sweep, env_d)
            r["laps_per_s"] = round(batch / r["run_s"], 2)
            rows.append({"section": "cli", "command": f"sweep B={batch}", "run": run, **r})
    return rows


MAX_BATCH = 4096  # [laps] beyond it a batch's histories outgrow the memory of a workstation
BASELINE_RANGE_S = (0.1, 60.0)  # [s] of simulated time for the baselines (both are slow)


def _check_args(args) -> None:
    """Every flag checked before anything runs (``ValueError`` naming the flag)."""
    sections = [s for s in args.sections.split(",") if s]
    unknown = [s for s in sections if s not in SECTIONS]
    if not sections or unknown:
        raise ValueError(
            f"--sections {args.sections}: expected a comma-separated list of {', '.join(SECTIONS)}"
        )
    try:
        batches = [int(b) for b in args.batches.split(",")]
    except ValueError:
        batches = []
    if not batches or not all(1 <= b <= MAX_BATCH for b in batches):
        raise ValueError(
            f"--batches {args.batches}: expected comma-separated batch sizes in [1, {MAX_BATCH}]"
        )
    lo, hi = BASELINE_RANGE_S
    if not (math.isfinite(args.baseline_s) and lo <= args.baseline_s <= hi):
        raise ValueError(
            f"--baseline-s {args.baseline_s}: expected a simulated time in [{lo:g}, {hi:g}] s"
        )
    if args.json is not None:
        check_output_file(args.json, "--json", (".json",))


def _peak_gflops() -> tuple[float, str]:
    """Peak float32 FLOP rate of the machine's cores (AVX2 + FMA: 2 x 8-lane FMA = 32 FLOPs per
    cycle and core; AVX-512: 64), from /proc/cpuinfo; float64 is half."""
    try:
        text = open("/proc/cpuinfo").read()
    except OSError:
        return float("nan"), "unknown"
    mhz = [float(line.split(":")[1]) for line in text.splitlines() if line.startswith("cpu MHz")]
    per_cycle = 64 if "avx512f" in text else 32 if "fma" in text else 8
    cores = os.cpu_count() or 1
    ghz = (max(mhz) if mhz else float("nan")) / 1e3
    return cores * ghz * per_cycle, f"{cores} cores x {ghz:.2f} GHz x {per_cycle} FLOP/cycle"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--sections", default="cli,tracks,lap,batch,grad,baselines")
    ap.add_argument("--track", default="windsor_f463")
    ap.add_argument("--batches", default="1,8,32,64,256")
    ap.add_argument("--baseline-s", type=float, default=2.0)
    ap.add_argument("--quick", action="store_true", help="batches 1,8 only; 1 s baselines")
    ap.add_argument("--json", help="also write every figure to this new JSON file")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--dtype", default="float32", help=argparse.SUPPRESS)
    ap.add_argument("--mode", default="objective", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        out = CHILDREN[args.child](args)
        print(_child_line(out))
        return 0
    if args.quick:
        args.batches, args.baseline_s = "1,8", 1.0
    try:
        _check_args(args)
    except ValueError as err:
        print(f"bench: error: {err}", file=sys.stderr)
        return 2
    env = dict(os.environ)
    xla.configure(env)
    peak32, peak_how = _peak_gflops()
    print(f"XLA_FLAGS={env.get('XLA_FLAGS', '')!r}; {peak_how}: peak {peak32:.0f} GFLOP/s f32")
    print(f"load average before: {os.getloadavg()}")
    rows: list[dict] = []
    sections = args.sections.split(",")
    if "cli" in sections:
        b = max(int(x) for x in args.batches.split(","))
        print(f"\n## the command line (diffveh lap / sweep on {args.track}, fresh cache)")
        print(f"{'command':<14}{'run':>7}{'wall s':>8}{'compile s':>10}{'run s':>8}{'laps/s':>8}")
        for r in cli_rows(args.track, b):
            rows.append(r)
            print(
                f"{r['command']:<14}{r['run']:>7}{r['wall_s']:>8.2f}{r['compile_s']:>10.2f}"
                f"{r['run_s']:>8.3f}{r.get('laps_per_s', float('nan')):>8.2f}"
            )
    if "tracks" in sections:
        (r,) = _child("tracks", env)
        rows.append(r)
        print(
            f"\n## the shipped circuits: {r['circuits']} circuits in {r['size_buckets']} size "
            f"buckets, {r['lap_programs']} lap programs compiled ({r['wall_s']:.0f} s in all)"
        )
    if "envelope" in sections:
        (r,) = _child("envelope", env)
        rows.append(r)
        print(
            f"\n## the envelope (default car and EnvelopeConfig, float64): trace + lowering "
            f"{r['trace_lower_s']:.1f} s, compile {r['compile_s']:.1f} s, HLO {r['hlo_mb']} MB, "
            f"run {r['run_s']:.2f} s (max lateral at 30 m/s {r['max_lateral_30_mps']} m/s^2)"
        )
    if "lap" in sections:
        print(f"\n## one lap ({args.track}, default car, Euler 2 ms)")
        print(
            f"{'dtype':<8}{'compile s':>10}{'run s':>8}{'us/step':>9}{'lap s':>10}"
            f"{'FLOP/step':>10}{'GFLOP/s':>9}{'of peak':>8}"
        )
        for dtype in ("float32", "float64"):
            (r,) = _child("lap", env, dtype=dtype, track=args.track)
            peak = peak32 if dtype == "float32" else peak32 / 2
            r["fraction_of_peak"] = round(r["gflops_achieved"] / peak, 4)
            rows.append(r)
            print(
                f"{dtype:<8}{r['compile_s']:>10.2f}{r['run_s']:>8.3f}{r['us_per_step']:>9.2f}"
                f"{r['lap_time_s']:>10.3f}{r['flops_per_step']:>10.0f}"
                f"{r['gflops_achieved']:>9.2f}{r['fraction_of_peak']:>8.2%}"
            )
    if "batch" in sections:
        print(f"\n## batches (float32, {args.track}, roll-share sweep)")
        print(
            f"{'devices':<8}{'B':>5}{'compile s':>10}{'run s':>8}{'laps/s':>8}"
            f"{'batched/single':>15}"
        )
        for n_dev in (1, 2):
            env_d = dict(env)
            env_d["XLA_FLAGS"] = (
                env["XLA_FLAGS"] + f" --xla_force_host_platform_device_count={n_dev}"
            )
            batches = (
                args.batches
                if n_dev == 1
                else ",".join(b for b in args.batches.split(",") if int(b) >= 8)
            )
            for r in _child("batch", env_d, track=args.track, batches=batches):
                rows.append(r)
                print(
                    f"{r['devices']:<8}{r['batch']:>5}{r['compile_s']:>10.1f}"
                    f"{r['run_s']:>8.2f}{r['laps_per_s']:>8.2f}"
                    f"{r['batched_over_single']:>15.2f}"
                )
    if "grad" in sections:
        print(f"\n## gradient w.r.t. {GRAD_NAMES} (float64)")
        print(
            f"{'mode':<10}{'compile s':>10}{'run s':>8}{'objective s':>12}{'ratio':>7}"
            f"{'peak RSS MB':>12}"
        )
        for mode in ("objective", "forward", "reverse"):
            (r,) = _child("grad", env, mode=mode, track=args.track)
            rows.append(r)
            print(
                f"{mode:<10}{r['compile_s']:>10.1f}{r['run_s']:>8.3f}{r['objective_s']:>12.3f}"
                f"{r['over_objective']:>7.2f}{r['peak_rss_mb']:>12.0f}"
            )
    if "baselines" in sections:
        print(f"\n## baselines (float64, first {args.baseline_s:g} s extrapolated to the lap)")
        (r,) = _child("baselines", env, track=args.track, baseline_s=args.baseline_s)
        rows.append(r)
        print(
            f"this project's lap: {r['lap_s']:.3f} s; Python loop of jitted steps: "
            f"{r['python_loop_lap_s']:.1f} s ({r['python_loop_over_lap']:.0f}x); solve_ivp RK45: "
            f"{r['solve_ivp_lap_s']:.1f} s ({r['solve_ivp_over_lap']:.0f}x, "
            f"{r['solve_ivp_rhs_calls']} vector-field calls)"
        )
    print(f"\nload average after: {os.getloadavg()}")
    if args.json:
        try:
            print(f"wrote {write_new_json(args.json, {'rows': rows})}")
        except OSError as err:  # nothing measured is lost: the rows go to stdout first
            print(dumps({"rows": rows}))
            print(f"bench: error: --json: {err}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
