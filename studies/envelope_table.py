"""The envelope of every preset, and the QSS lap times against a peer QSS simulator.

Prints two Markdown tables (docs/envelope.md):

1. per preset: the lateral, drive and braking limits at 10, 30 and 50 m/s and the top speed
   (where drag takes all the drive force);
2. the QSS lap time of the ``default`` car on Monza, Spa, Norisring and the thesis course
   against TUM's laptime-simulation (figures of the issue that asked for this comparison:
   the same car's mass, CG, tracks, drag, rolling resistance, rear drive, six gears, S1 per
   axle, the project's centrelines), for the car as modelled and with each modelling
   difference from the peer removed in turn (per-axle wheel forces, the best gear, no
   cornering drag).

Usage::

    python studies/envelope_table.py
"""

from __future__ import annotations

import dataclasses
import sys

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np

from diffveh.driving import speed_profile as sp
from diffveh.io import presets, track_io
from diffveh.model import envelope

#: Peer QSS lap times [s] (TUM laptime-simulation, no corner-speed margin).
PEER = {"Monza": 144.51, "Spa": 196.14, "Norisring": 74.10, "windsor_f463": 96.53}
SPEEDS = (10.0, 30.0, 50.0)


def top_speed(env) -> float:
    v, drive = np.asarray(env.speeds), np.asarray(env.max_drive[:, 0])
    i = int(np.argmax(drive <= 0.0))
    return float(np.interp(0.0, drive[i : i - 2 : -1], v[i : i - 2 : -1]))


def preset_table() -> None:
    print(
        "| preset | a_y,max at 10 / 30 / 50 m/s [m/s^2] | drive at 10 / 30 / 50 | "
        "braking at 10 / 30 / 50 | top speed [m/s] |"
    )
    print("|---|---|---|---|---|")
    for name in presets.preset_names():
        env = envelope.cached_envelope(presets.get_preset(name))
        v = np.asarray(env.speeds)

        def at(col, v=v):
            return " / ".join(f"{np.interp(s, v, col):.2f}" for s in SPEEDS)

        print(
            f"| {name} | {at(env.max_lateral)} | {at(env.max_drive[:, 0])} | "
            f"{at(env.max_brake[:, 0])} | {top_speed(env):.1f} |"
        )


def peer_table() -> None:
    car = presets.default_car()
    base = envelope.EnvelopeConfig()
    variants = {
        "as modelled (open differential, car's gear, cornering drag)": base,
        "per-axle wheel forces": dataclasses.replace(base, wheel_split="load"),
        "+ best gear": dataclasses.replace(base, wheel_split="load", gear="best"),
        "+ no cornering drag": dataclasses.replace(
            base, wheel_split="load", gear="best", cornering_drag=False
        ),
    }
    tracks = {n: track_io.load_track(n)[0] for n in PEER}
    print("| envelope | " + " | ".join(PEER) + " |")
    print("|---|" + "---|" * len(PEER))
    print("| peer QSS [s] | " + " | ".join(f"{t:.2f}" for t in PEER.values()) + " |")
    for label, cfg in variants.items():
        env = envelope.cached_envelope(car, cfg)
        cells = []
        for n, t_peer in PEER.items():
            t = float(sp.profile_lap_time(tracks[n], sp.envelope_profile(tracks[n], env, 1.0)))
            cells.append(f"{t:.2f} ({100 * (t / t_peer - 1):+.2f} %)")
        print(f"| {label} | " + " | ".join(cells) + " |", flush=True)


def main() -> int:
    preset_table()
    print()
    peer_table()
    return 0


if __name__ == "__main__":
    sys.exit(main())
