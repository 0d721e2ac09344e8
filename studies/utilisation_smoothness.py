"""Step-to-step smoothness of the tyre utilisation on a lap (issue: correct at low speed).

Runs closed-loop laps recording every step and prints the largest change of any tyre's
utilisation between consecutive steps, overall and below 10 m/s, and the peak utilisation.
Usage: ``python studies/utilisation_smoothness.py [--track T] [--vehicle V]
[--a-lat-max 2.5,4,7] [--method euler] [--dt 0.002]``. The command line enables float64.
"""

from __future__ import annotations

import argparse

import jax
import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--track", default="windsor_f463")
    ap.add_argument("--vehicle", default="default")
    ap.add_argument("--a-lat-max", default="2.5,4,7")
    ap.add_argument("--method", default="euler")
    ap.add_argument("--dt", type=float, default=2e-3)
    args = ap.parse_args()
    jax.config.update("jax_enable_x64", True)
    from diffveh.driving import driver
    from diffveh.driving import speed_profile as sp
    from diffveh.io import params_io, track_io
    from diffveh.sim import engine, simulate

    track, _ = track_io.load_track(args.track)
    car = params_io.get_vehicle(args.vehicle)
    drv = driver.make_driver(car)
    cfg = simulate.SimConfig(dt=args.dt, method=args.method, record_every=1)
    print("a_lat_max  max|d util|/step  below 10 m/s  peak util  lap [s]  completed")
    for a in (float(x) for x in args.a_lat_max.split(",")):
        res = engine.simulate_lap(car, drv, track, sp.SpeedProfileParams(a_lat_max=a), cfg)
        active = np.asarray(res.history.active)
        util = np.asarray(res.history.utilisation)[active]
        speed = np.asarray(res.history.speed)[active]
        jump = np.max(np.abs(np.diff(util, axis=0)), axis=1)
        slow = speed[1:] < 10.0
        slow_max = float(jump[slow].max()) if slow.any() else float("nan")
        print(
            f"{a:9.2f}  {jump.max():16.4f}  {slow_max:12.4f}  {util.max():9.3f}  "
            f"{float(res.summary.lap_time):7.2f}  {bool(res.summary.completed)}"
        )


if __name__ == "__main__":
    main()
