"""Lap-time error of the time step, through the command line (docs/physics.md, "Time step").

Runs ``diffveh lap --json`` for each method and step on each track and prints the lap time,
the flags, the peak lateral acceleration and the RMS offset against RK4 at 1 ms (the
accuracy reference), and the largest stable step the command line computes for the car
(:func:`diffveh.sim.time_step.max_stable_dt`). Steps above that limit are refused by the
command line; this study runs them with ``--unstable-dt`` to show what they would give.

    python studies/time_step.py --track windsor_f463 --track Norisring
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

STEPS_MS = (1.0, 2.0, 4.0, 6.0, 8.0, 10.0)


def lap(track: str, method: str, dt_ms: float, vehicle: str) -> dict:
    cmd = [sys.executable, "-m", "diffveh.cli", "lap", "--track", track, "--vehicle", vehicle]
    cmd += ["--method", method, "--dt", f"{dt_ms / 1e3:g}", "--json", "--unstable-dt"]
    run = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if run.returncode != 0:
        return {"error": run.stderr.strip().splitlines()[-1]}
    return json.loads(run.stdout)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--track", action="append", default=None)
    ap.add_argument("--vehicle", default="default")
    ap.add_argument("--methods", default="euler,heun,rk4")
    args = ap.parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)
    from diffveh.io import params_io
    from diffveh.sim import time_step

    car = params_io.get_vehicle(args.vehicle)
    methods = args.methods.split(",")
    limits = {m: time_step.max_stable_dt(car, m) for m in methods}
    print(
        "largest stable step: "
        + ", ".join(f"{m} {limits[m] * 1e3:.2f} ms" for m in methods)
        + f" ({args.vehicle})"
    )
    for track in args.track or ["windsor_f463"]:
        ref = lap(track, "rk4", 1.0, args.vehicle)
        print(f"\n{track}: RK4 at 1 ms {ref['lap_time_s']:.3f} s (reference)")
        print(
            f"{'method':>6} {'dt [ms]':>7} {'stable':>6} {'lap [s]':>9} {'error [ms]':>10} "
            f"{'valid':>5} {'peak a_y':>8} {'RMS [m]':>7}"
        )
        for method in methods:
            for dt in STEPS_MS:
                r = lap(track, method, dt, args.vehicle)
                stable = "yes" if dt / 1e3 <= limits[method] else "no"
                if "error" in r:
                    print(f"{method:>6} {dt:>7g} {stable:>6} {r['error']}")
                    continue
                t = r["lap_time_s"]
                err = "-" if t is None else f"{(t - ref['lap_time_s']) * 1e3:.1f}"
                ts = "-" if t is None else f"{t:.3f}"
                print(
                    f"{method:>6} {dt:>7g} {stable:>6} {ts:>9} {err:>10} {r['valid']!s:>5} "
                    f"{r['max_lateral_acceleration_mps2']:>8.2f} {r['rms_offset_m']:>7.3f}"
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
