"""The map a user wants: reaction delay x front roll share, per circuit.

    python studies/delay_map.py --out runs/delay-map [--tracks windsor_f463,Norisring,BrandsHatch]
        [--delays 0:0.4:9] [--shares 0.28,0.4,0.55,0.65,0.75] [--driver average]

The ``understeer`` and ``oversteer`` presets differ only in the front roll-stiffness share
(0.75 and 0.28; ``default`` 0.55), so one grid of shares that contains theirs covers both
setups: for each circuit, one batched computation over (reaction delay 0-0.4 s) x (front roll
share, default: the oversteer, default and understeer presets' shares and two between),
driven by ``--driver`` (default the ``average`` profile: its gains, lag and belief; only the
delay is swept). Prints, per circuit, the critical delay of every share: the smallest delay of
the grid at which the lap is no longer completed on track (leaves the track or spins);
``> max`` if every delay of the grid completes.

Writes into the new folder ``--out``: ``delay-map-<track>.png`` (lap time and RMS offset
over the grid, failures crossed out, the critical delay drawn),
``delay-map.json`` (every lap and the critical delays) and ``critical-delays.md``. Sets the
XLA CPU flag of docs/performance.md (before JAX starts; :func:`diffveh.numerics.xla.configure`)
and float64.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from diffveh.driving import speed_profile as sp
from diffveh.io import driver_io, presets, track_io
from diffveh.io.output import save_figure, write_new_json, write_new_text
from diffveh.model import balance
from diffveh.numerics import xla
from diffveh.sim import batch
from diffveh.sim.parameters import ROLL_SHARE_BOX

xla.configure()  # before the first JAX computation

#: The presets' front roll shares (diffveh.io.presets), marked in the table.
PRESET_SHARES = {0.28: "oversteer", 0.55: "default", 0.75: "understeer"}


def valid(row) -> bool:
    return bool(row["completed"] and not row["off_track"] and not row["spun"])


def critical_delays(rows, delays, shares):
    """{share: smallest failing delay or None} from one setup's rows."""
    out = {}
    for s in shares:
        bad = [d for d in delays if not valid(next(r for r in rows if _eq(r, d, s)))]
        out[float(s)] = min(bad) if bad else None
    return out


def _eq(r, d, s):
    return abs(r["reaction_delay_s"] - d) < 1e-9 and abs(r["roll_front_share"] - s) < 1e-9


def figure(track_name, by_setup, delays, shares, driver_name):
    fig, axes = plt.subplots(
        len(by_setup),
        2,
        figsize=(12, 4.2 * len(by_setup)),
        squeeze=False,
        constrained_layout=True,
    )
    for i, (rows, crit) in enumerate(by_setup.values()):
        for j, (key, label) in enumerate(
            (("lap_time_s", "lap time [s]"), ("rms_offset_m", "RMS offset [m]"))
        ):
            ax = axes[i, j]
            z = np.full((len(delays), len(shares)), np.nan)
            for a, d in enumerate(delays):
                for b, s in enumerate(shares):
                    r = next(r for r in rows if _eq(r, d, s))
                    if valid(r) and r[key] is not None:
                        z[a, b] = r[key]
            im = ax.pcolormesh(shares, delays, z, shading="nearest", cmap="viridis")
            fig.colorbar(im, ax=ax, label=label)
            for a, d in enumerate(delays):
                for b, s in enumerate(shares):
                    if np.isnan(z[a, b]):
                        ax.plot(s, d, "rx", ms=9)
            cs = [crit[float(s)] if crit[float(s)] is not None else np.nan for s in shares]
            ax.plot(shares, cs, "w--", lw=1.5, label="critical delay")
            ax.set_xlabel("front roll-stiffness share [-]")
            ax.set_ylabel("reaction delay [s]")
            ax.set_title(f"{label} (x: off track or spun)")
            for share, name in PRESET_SHARES.items():
                ax.annotate(name, (share, delays[-1]), color="w", fontsize=8, ha="center", va="top")
            if j == 0:
                ax.legend(loc="upper right", fontsize=8)
    fig.suptitle(f"{track_name}: reaction delay x roll share, driver {driver_name}")
    return fig


def parse_delays(text):
    lo, hi, n = text.split(":")
    return np.linspace(float(lo), float(hi), int(n))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--tracks", default="windsor_f463,Norisring,BrandsHatch")
    ap.add_argument("--delays", default="0:0.4:9", help="LO:HI:N reaction delays [s]")
    ap.add_argument("--shares", default="0.28,0.4,0.55,0.65,0.75", help="front roll shares")
    ap.add_argument("--driver", default="average", help="profile or driver TOML")
    args = ap.parse_args()
    out = Path(args.out)
    if out.exists() and any(out.iterdir()):
        sys.exit(f"--out {out}: exists and is not empty (choose a new folder)")
    delays = parse_delays(args.delays)
    limits = sp.SpeedProfileParams()
    config = batch.SWEEP_CONFIG
    all_rows, table = [], []
    t_start = time.time()
    for track_name in args.tracks.split(","):
        track, raw = track_io.load_track(track_name)
        by_setup = {}
        car = presets.get_preset("understeer")
        lo, hi = balance.achievable_roll_share_range(car)
        shares = np.array([float(x) for x in args.shares.split(",")])
        if np.any(shares < max(lo, ROLL_SHARE_BOX[0])) or np.any(
            shares > min(hi, ROLL_SHARE_BOX[1])
        ):
            sys.exit(f"--shares: expected shares in the achievable range {lo:.3f}..{hi:.3f}")
        drv = driver_io.get_driver(args.driver, car)
        t0 = time.time()
        rows = batch.sweep(
            track,
            car,
            {"reaction_delay_s": list(delays), "roll_front_share": list(shares)},
            [float(drv.multipliers.mass)],
            limits,
            config,
            driver=drv,
            track_name=raw.name,
            vehicle_name="understeer preset, roll share swept",
            progress=True,
        )
        crit = critical_delays(rows, delays, shares)
        by_setup["roll share"] = (rows, crit)
        all_rows += rows
        print(
            f"{raw.name}: {len(rows)} laps in {time.time() - t0:.0f} s", file=sys.stderr, flush=True
        )
        for s in shares:
            c = crit[float(s)]
            table.append(
                {
                    "track": raw.name,
                    "roll_front_share": float(s),
                    "preset": PRESET_SHARES.get(round(float(s), 2), ""),
                    "critical_delay_s": c,
                    "rms_offset_at_0_m": next(r for r in rows if _eq(r, 0.0, s))["rms_offset_m"],
                    "lap_time_at_0_s": next(r for r in rows if _eq(r, 0.0, s))["lap_time_s"],
                }
            )
        fig = figure(raw.name, by_setup, delays, shares, args.driver)
        save_figure(fig, out / f"delay-map-{raw.name}.png")
        plt.close(fig)
    step = delays[1] - delays[0] if len(delays) > 1 else 0.0
    lines = [
        f"Critical reaction delay (grid step {step:.3g} s; '> {delays[-1]:g}': every delay "
        f"of the grid completes), driver {args.driver}:",
        "",
        "| track | roll front share | preset | critical delay [s] | RMS offset at 0 s [m] "
        "| lap at 0 s [s] |",
        "|---|---|---|---|---|---|",
    ]
    for t in table:
        c = t["critical_delay_s"]
        lines.append(
            f"| {t['track']} | {t['roll_front_share']:.3f} | {t['preset']} | "
            f"{f'> {delays[-1]:g}' if c is None else f'{c:.3f}'} | "
            f"{t['rms_offset_at_0_m']:.3f} | {t['lap_time_at_0_s']:.3f} |"
        )
    md = "\n".join(lines) + "\n"
    print(md)
    write_new_text(out / "critical-delays.md", md)
    write_new_json(out / "delay-map.json", {"rows": all_rows, "critical": table})
    print(f"total {time.time() - t_start:.0f} s; wrote {out}/", file=sys.stderr)


if __name__ == "__main__":
    main()
