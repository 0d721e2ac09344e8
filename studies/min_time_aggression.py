"""Minimum lap time beyond a uniform aggression: the aggression as a function of distance,
optimised with gradients through the closed-loop lap.

The limit driver (``--driver limit``) follows the car's QSS profile at an aggression that
varies along the lap,

    A(s) = A_lo + (A_hi - A_lo) sigmoid(sum_k c_k phi_k(s)),

with ``K`` periodic raised-cosine bumps ``phi_k`` (a partition of unity over the lap, centred
every ``L / K``): a smooth, ``K``-parameter shape. Steps:

1. the best *uniform* aggression on track, from a batch of laps over a grid of values;
2. Adam (optax) on ``c`` from that uniform value, minimising
   ``lap_time + w * track_limit_penalty`` (the smooth penalty of :mod:`diffveh.sim.simulate`),
   with forward-mode gradients (one batched lap of ``K`` tangents per step);
3. the best on-track lap seen, against the best uniform one.

Usage::

    python studies/min_time_aggression.py --track windsor_f463 --steps 12 --out runs/min-time.json
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp
import numpy as np
import optax

from diffveh.driving import driver as drv
from diffveh.io import presets, track_io
from diffveh.io.output import write_new_json
from diffveh.model import envelope
from diffveh.sim import simulate

CONFIG = simulate.SimConfig(dt=2e-3, method="euler", record_every=200, checkpoint=False)
A_LO, A_HI = 0.85, 1.1


def bumps(track, k: int):
    """(K, M) periodic raised-cosine bumps over the lap, summing to 1 at every sample."""
    s = np.asarray(track.s) / float(track.length)
    centres = np.arange(k) / k
    d = (s[None, :] - centres[:, None] + 0.5) % 1.0 - 0.5  # signed distance, periodic
    phi = np.where(np.abs(d) < 1.0 / k, 0.5 * (1.0 + np.cos(math.pi * d * k)), 0.0)
    return jnp.asarray(phi / phi.sum(axis=0, keepdims=True))


def aggression_of(c, phi):
    return A_LO + (A_HI - A_LO) * jax.nn.sigmoid(c @ phi)


def logit(a):
    p = (a - A_LO) / (A_HI - A_LO)
    return math.log(p / (1.0 - p))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--track", default="windsor_f463")
    ap.add_argument("--vehicle", default="default")
    ap.add_argument("--bumps", type=int, default=8)
    ap.add_argument("--steps", type=int, default=12)
    ap.add_argument("--lr", type=float, default=0.3)
    ap.add_argument("--penalty-weight", type=float, default=20.0, help="[s per m^2 s]")
    ap.add_argument("--uniform", default="0.9,0.95,1.0,1.05", help="uniform values to try")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.out is not None and args.out.exists():
        ap.error(f"--out {args.out}: exists; choose a new file")
    car = presets.get_preset(args.vehicle)
    env = envelope.cached_envelope(car)
    track, raw = track_io.load_track(args.track)
    base = drv.make_driver(car, profile="limit")
    n_steps = simulate.n_steps_for(track, CONFIG, env, A_LO)
    lap = simulate.lap_function(track, CONFIG, n_steps)
    phi = bumps(track, args.bumps)

    def with_aggression(a):
        return dataclasses.replace(base, aggression=a)

    # 1. best uniform aggression (one batch)
    uniform = [float(x) for x in args.uniform.split(",")]
    batch = jax.jit(jax.vmap(lambda a: lap(car, with_aggression(a), env)))
    t0 = time.perf_counter()
    res = batch(jnp.asarray(uniform))
    print(f"uniform aggressions ({time.perf_counter() - t0:.0f} s):")
    best_u = None
    rows_u = []
    for i, a in enumerate(uniform):
        ok = (
            bool(res.summary.completed[i])
            and not bool(res.summary.off_track[i])
            and not bool(res.summary.spun[i])
        )
        t = float(res.summary.lap_time[i])
        print(
            f"  A = {a:.3f}: lap {t:.3f} s, on track {ok}, "
            f"max |n| {float(res.summary.max_abs_offset[i]):.2f} m"
        )
        rows_u.append({"aggression": a, "lap_time_s": t, "on_track": ok})
        if ok and (best_u is None or t < best_u[1]):
            best_u = (a, t)
    if best_u is None:
        print("no uniform aggression stays on track", file=sys.stderr)
        return 1

    # 2. Adam on the bump coefficients, forward-mode gradients
    def objective(c):
        r = lap(car, with_aggression(aggression_of(c, phi)), env)
        cost = r.summary.lap_time + args.penalty_weight * r.summary.track_limit_penalty
        return cost, r

    def value_and_grad(c):
        eye = jnp.eye(c.shape[0], dtype=c.dtype)
        (cost, r), (dcost, _) = jax.vmap(
            lambda t: jax.jvp(objective, (c,), (t,)), out_axes=((None, None), (0, 0))
        )(eye)
        return cost, dcost, r

    step_fn = jax.jit(value_and_grad)
    c = jnp.full((args.bumps,), logit(best_u[0]))
    opt = optax.adam(args.lr)
    state = opt.init(c)
    best = (best_u[1], best_u[0], None)
    history = []
    for k in range(args.steps):
        t0 = time.perf_counter()
        cost, grad, r = step_fn(c)
        ok = (
            bool(r.summary.completed) and not bool(r.summary.off_track) and not bool(r.summary.spun)
        )
        t = float(r.summary.lap_time)
        a_s = aggression_of(c, phi)
        history.append(
            {
                "step": k,
                "lap_time_s": t,
                "cost": float(cost),
                "on_track": ok,
                "aggression": np.asarray(
                    aggression_of(c, phi)[:: max(1, phi.shape[1] // 50)]
                ).tolist(),
            }
        )
        print(
            f"step {k:2d}: lap {t:.3f} s, cost {float(cost):.3f}, on track {ok}, "
            f"A in [{float(a_s.min()):.3f}, {float(a_s.max()):.3f}] "
            f"({time.perf_counter() - t0:.0f} s)",
            flush=True,
        )
        if ok and t < best[0]:
            best = (t, None, np.asarray(c).tolist())
        updates, state = opt.update(grad, state, c)
        c = optax.apply_updates(c, updates)
    gain = best_u[1] - best[0]
    print(
        f"best uniform: A = {best_u[0]:.3f}, {best_u[1]:.3f} s; best A(s): {best[0]:.3f} s; "
        f"gain {gain * 1e3:.0f} ms ({100 * gain / best_u[1]:.2f} %)"
    )
    if args.out is not None:
        write_new_json(
            args.out,
            {
                "track": raw.name,
                "vehicle": args.vehicle,
                "bumps": args.bumps,
                "uniform": rows_u,
                "best_uniform": {"aggression": best_u[0], "lap_time_s": best_u[1]},
                "best_lap_time_s": best[0],
                "best_coefficients": best[2],
                "gain_s": gain,
                "history": history,
            },
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
