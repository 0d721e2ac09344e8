"""Benchmark of the 10-DOF model's right-hand side (not a test).

Times one evaluation of :func:`diffveh.vehicle.derivatives`, jitted, for a single car and
vmapped over 128 cars, in float32 and float64, two ways:

* ``call``: one jitted call per evaluation from Python (includes dispatch overhead),
* ``scan``: 2000 evaluations inside one jitted ``lax.scan`` (explicit Euler steps), the way a
  simulation runs it; the figure is per evaluation (per car-evaluation for the batch too).

Every timing ends with ``block_until_ready``; compile time is excluded (reported separately).
XLA's cost analysis gives the FLOPs and transcendentals of one evaluation.

SPEC section 10 suggests the XLA flag
``--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=1000000000`` for small
scan bodies on CPU. This script does not set it by default; ``--small-while-flag`` sets it in
``XLA_FLAGS`` before JAX starts (a benchmark may, the library never does), so that both can be
compared.

Usage::

    python scripts/bench_derivatives.py [--small-while-flag] [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def _parse():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--small-while-flag", action="store_true", help="set the XLA CPU flag")
    parser.add_argument("--repeats", type=int, default=5, help="timing repeats (best is kept)")
    parser.add_argument("--batch", type=int, default=128, help="cars in the vmapped batch")
    return parser.parse_args()


ARGS = _parse()
if ARGS.small_while_flag:
    flag = "--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=1000000000"
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + flag).strip()

import jax  # noqa: E402  (after XLA_FLAGS)
import jax.numpy as jnp  # noqa: E402

jax.config.update("jax_enable_x64", True)

from diffveh import presets  # noqa: E402
from diffveh import vehicle as V  # noqa: E402

SCAN_STEPS = 2000


def _cast(tree, dtype):
    return jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype=dtype), tree)


def _best(fn, repeats):
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        best = min(best, time.perf_counter() - t0)
    return best


def _inputs(dtype, batch):
    car = presets.default_car()
    state = V.static_state(car, 20.0)
    state = V.VehicleState(**{**state.__dict__, "r": jnp.asarray(0.15), "v": jnp.asarray(-0.2)})
    controls = V.Controls(
        steer=jnp.asarray(0.03),
        drive_torque=jnp.array([0.0, 0.0, 150.0, 150.0]),
        brake_torque=jnp.zeros(4),
    )
    shares = jnp.linspace(0.3, 0.75, batch)
    cars = jax.vmap(lambda s: V.with_roll_front_share(car, s))(shares)
    return _cast(car, dtype), _cast(cars, dtype), _cast(state, dtype), _cast(controls, dtype)


def _scan_fn(single: bool):
    def run(params, state, controls):
        def body(s, _):
            d = V.derivatives(s, controls, params)
            return jax.tree_util.tree_map(lambda a, b: a + 1e-4 * b, s, d), None

        return jax.lax.scan(body, state, None, length=SCAN_STEPS)[0]

    if single:
        return jax.jit(run)
    return jax.jit(jax.vmap(run, in_axes=(0, None, None)))


def _bench_dtype(dtype, batch):
    """One row of the table for one float type."""
    car, cars, state, controls = _inputs(dtype, batch)
    single = jax.jit(V.derivatives)
    batched = jax.jit(jax.vmap(V.derivatives, in_axes=(None, None, 0)))
    t0 = time.perf_counter()
    jax.block_until_ready(single(state, controls, car))
    compile_single = time.perf_counter() - t0
    jax.block_until_ready(batched(state, controls, cars))
    n_calls = 200
    t_single = _best(lambda: [single(state, controls, car) for _ in range(n_calls)], ARGS.repeats)
    t_batch = _best(lambda: [batched(state, controls, cars) for _ in range(n_calls)], ARGS.repeats)
    cost = single.lower(state, controls, car).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, list) else cost

    scan1, scanb = _scan_fn(True), _scan_fn(False)
    jax.block_until_ready(scan1(car, state, controls))
    jax.block_until_ready(scanb(cars, state, controls))
    t_scan1 = _best(lambda: scan1(car, state, controls), ARGS.repeats)
    t_scanb = _best(lambda: scanb(cars, state, controls), ARGS.repeats)
    return dict(
        dtype=jnp.dtype(dtype).name,
        call1=t_single / n_calls * 1e6,
        callb=t_batch / n_calls * 1e6,
        scan1=t_scan1 / SCAN_STEPS * 1e6,
        scanb=t_scanb / SCAN_STEPS * 1e6,
        compile=compile_single,
        flops=cost.get("flops", float("nan")),
        transcendentals=cost.get("transcendentals", float("nan")),
    )


def main() -> int:
    print(f"jax {jax.__version__}, backend {jax.default_backend()}, devices {jax.devices()}")
    print(f"XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r}")
    batch = ARGS.batch
    rows = [_bench_dtype(dtype, batch) for dtype in (jnp.float32, jnp.float64)]
    print()
    head = ("dtype", "call 1 car", f"call x{batch}", "scan 1 car", f"scan x{batch}", "per car")
    print(
        f"{head[0]:<8}" + "".join(f"{h:>12}" for h in head[1:]) + f"{'compile':>9}"
        f"{'flops':>8}{'transc.':>8}"
    )
    print(f"{'':<8}" + "".join(f"{'[us]':>12}" for _ in head[1:]) + f"{'[s]':>9}")
    for r in rows:
        print(
            f"{r['dtype']:<8}{r['call1']:>12.1f}{r['callb']:>12.1f}{r['scan1']:>12.2f}"
            f"{r['scanb']:>12.1f}{r['scanb'] / batch:>12.3f}{r['compile']:>9.2f}"
            f"{r['flops']:>8.0f}{r['transcendentals']:>8.0f}"
        )
    print()
    print(f"times per derivative evaluation (x{batch}: per evaluation of the whole batch);")
    print("call: one jitted call from Python each (dispatch included);")
    print(
        f"scan: {SCAN_STEPS} evaluations inside one jitted lax.scan; "
        f"per car = scan x{batch} / {batch}."
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
