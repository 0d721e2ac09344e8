"""Tune the driver's lateral gains the way the thesis did: one-at-a-time sweeps of xi, omega and
K_p around a base point, each judged by the lateral offset over a lap of the thesis course.

Each sweep is one batched (``vmap``) lap computation. Prints a table and writes a figure of
RMS and peak |offset| against each gain.

    python studies/tune_driver.py --law thesis --out tuning-thesis.png [--track windsor_f463]
        [--vehicle understeer] [--profile expert] [--base xi=0.4,omega=3,kp=1]
        [--values omega=1,2,3,4]

``--law`` picks the lateral law (diffveh.driving.driver.LAWS), ``--profile`` a named driver (its
delay, lag and internal model; the swept gains replace the profile's), ``--values`` replaces
the default sweep values of a gain. A lap that leaves the track or spins is marked with a
red cross in the figure and ``off``/``spun`` in the table.

It sets the XLA CPU flag of docs/performance.md for speed (a script may; the library never does).
"""

import argparse
import time

import jax
import jax.numpy as jnp
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from diffveh.driving import driver as drv
from diffveh.driving import speed_profile as sp
from diffveh.io import presets, track_io
from diffveh.io.output import save_figure
from diffveh.numerics import xla
from diffveh.sim import simulate

xla.configure()  # before the first JAX computation

SWEEPS = {
    "xi": [0.4, 0.6, 0.8, 1.0, 1.3, 1.6, 2.0],
    "omega": [0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
    "kp": [0.0, 1.0, 2.0, 4.0, 6.0, 10.0, 15.0],
}


def main():
    jax.config.update("jax_enable_x64", True)
    ap = argparse.ArgumentParser()
    ap.add_argument("--track", default="windsor_f463")
    ap.add_argument("--vehicle", default="understeer")
    ap.add_argument(
        "--skill", type=float, default=None, help="mass multiplier (default: profile's)"
    )
    ap.add_argument("--out", default="tuning.png")
    ap.add_argument("--base", default="", help="base gains, e.g. xi=1,omega=2,kp=2")
    ap.add_argument("--law", default=drv.DEFAULT_LAW, choices=drv.LAWS)
    ap.add_argument("--profile", default=None, choices=tuple(drv.PROFILES))
    ap.add_argument("--values", action="append", default=[], help="NAME=v1,v2,... sweep values")
    args = ap.parse_args()
    sweeps = dict(SWEEPS)
    for item in args.values:
        k, v = item.split("=")
        sweeps[k] = [float(x) for x in v.split(",")]

    car = presets.get_preset(args.vehicle)
    trk, _ = track_io.load_track(args.track)
    limits = sp.SpeedProfileParams()
    cfg = simulate.SimConfig(dt=2e-3, method="euler", record_every=50)
    n = simulate.n_steps_for(trk, cfg, limits)
    base = dict(drv.DEFAULT_GAINS[args.law])
    for item in filter(None, args.base.split(",")):
        k, v = item.split("=")
        base[k] = float(v)
    print(
        f"law {args.law}, profile {args.profile}, base gains {base}; {args.vehicle} on "
        f"{args.track}, skill {args.skill}"
    )

    run = jax.jit(
        jax.vmap(
            lambda d: simulate.lap_function(trk, cfg, n)(car, d, limits),
        )
    )
    fig, axes = plt.subplots(1, 3, figsize=(14, 4), constrained_layout=True)
    for ax, (name, values) in zip(axes, sweeps.items(), strict=True):
        gains = {k: jnp.full(len(values), v) for k, v in base.items()}
        gains[name] = jnp.asarray(values)
        drivers = jax.vmap(
            lambda g: drv.make_driver(
                car, skill=args.skill, law=args.law, profile=args.profile, **g
            )
        )(gains)
        t0 = time.time()
        res = run(drivers)
        jax.block_until_ready(res.summary.lap_time)
        print(f"\nsweep {name} ({len(values)} laps batched, {time.time() - t0:.1f} s)")
        print(
            f"{name:>6} {'rms|n| [m]':>10} {'max|n| [m]':>10} {'lap [s]':>8} {'done':>5}"
            f" {'off':>5} {'spun':>5}"
        )
        m = res.summary
        for i, v in enumerate(values):
            print(
                f"{v:>6.2f} {float(m.rms_offset[i]):>10.3f} {float(m.max_abs_offset[i]):>10.3f}"
                f" {float(m.lap_time[i]):>8.2f} {bool(m.completed[i])!s:>5}"
                f" {bool(m.off_track[i])!s:>5} {bool(m.spun[i])!s:>5}"
            )
        ok = (
            np.asarray(res.summary.completed)
            & ~np.asarray(res.summary.off_track)
            & ~np.asarray(res.summary.spun)
        )
        ax.plot(values, res.summary.rms_offset, "o-", label="RMS |offset|")
        ax.plot(values, res.summary.max_abs_offset, "s--", label="peak |offset|")
        ax.plot(np.asarray(values)[~ok], np.asarray(res.summary.max_abs_offset)[~ok], "rx", ms=10)
        ax.axvline(base[name], color="0.5", lw=0.8)
        ax.set_xlabel(name)
        ax.set_ylabel("offset [m]")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
        ax.set_title(f"sweep of {name} (others at base)")
    axes[0].legend()
    who = f"profile {args.profile}" if args.profile else f"skill {args.skill}"
    fig.suptitle(f"Driver gain sweeps, {args.law} law: {args.vehicle} car, {args.track}, {who}")
    print("\nwrote", save_figure(fig, args.out))


if __name__ == "__main__":
    main()
