"""Closed-loop laps of every preset on every shipped circuit at the default speed profile.

Prints one row per (circuit, preset): lap time, completed / on track / spun, RMS and peak
offset, and the profile's own lap time. Usage: ``python studies/preset_laps.py [--tracks
A,B] [--presets default,understeer]``. The command line enables float64.
"""

from __future__ import annotations

import argparse


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tracks", default="", help="comma-separated names (default: all shipped)")
    ap.add_argument("--presets", default="default,understeer,oversteer,oversteer-linear")
    args = ap.parse_args()
    import jax

    jax.config.update("jax_enable_x64", True)
    from diffveh.driving import driver
    from diffveh.driving import speed_profile as sp
    from diffveh.io import presets, track_io
    from diffveh.sim import engine, simulate

    names = [t for t in args.tracks.split(",") if t] or sorted(track_io.shipped_tracks())
    cfg = simulate.SimConfig(dt=2e-3, method="euler", record_every=50)
    limits = sp.SpeedProfileParams()
    print(
        "circuit        preset            lap [s]  completed  off track  spun  RMS off [m]  "
        "peak off [m]  profile [s]"
    )
    for name in names:
        trk, _ = track_io.load_track(name)
        t_profile = float(sp.profile_lap_time(trk, sp.speed_profile(trk, limits)))
        for preset in args.presets.split(","):
            car = presets.get_preset(preset)
            r = engine.simulate_lap(car, driver.make_driver(car), trk, limits, cfg).summary
            print(
                f"{name:14s} {preset:16s} {float(r.lap_time):8.2f}  {bool(r.completed)!s:9s}  "
                f"{bool(r.off_track)!s:9s}  {bool(r.spun)!s:5s} {float(r.rms_offset):11.4f}  "
                f"{float(r.max_abs_offset):12.4f}  {t_profile:10.2f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
