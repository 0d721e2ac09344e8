"""Rerun the thesis's cases 1-4 on the thesis course; write the comparison figures and table.

    python studies/thesis_cases.py --out cases/ [--law thesis] [--gains xi=0.4,omega=1.8,kp=0.5]

The drivers are the thesis profiles (its law, eq. 3.10, and multipliers 1.0/1.25/1.5 on the
believed mass); ``--law`` and ``--gains`` replace the law and its gains.

Writes one PNG per case and signal (lateral offset, steer, lateral velocity, lateral
acceleration, yaw rate, tyre utilisation), ``table.md`` and ``table.json`` (new files only).
Sets the XLA CPU flag of docs/performance.md for speed (a script may; the library never does).
"""

import argparse
import time
from pathlib import Path

import jax
import matplotlib.pyplot as plt

from diffveh.io.output import save_figure, write_new_json, write_new_text
from diffveh.numerics import xla
from studies import thesis as experiments

xla.configure()  # before the first JAX computation


def main():
    jax.config.update("jax_enable_x64", True)
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="cases")
    ap.add_argument("--track", default="windsor_f463")
    ap.add_argument("--law", default=None, help="lateral law (default: the profiles', thesis)")
    ap.add_argument("--gains", default="", help="e.g. xi=0.4,omega=1.8,kp=0.5")
    args = ap.parse_args()
    gains = {
        k: float(v) for k, v in (item.split("=") for item in filter(None, args.gains.split(",")))
    }
    out = Path(args.out)
    t0 = time.time()
    results, _ = experiments.run_cases(args.track, law=args.law, **gains)
    print(f"6 laps in {time.time() - t0:.1f} s (including one compilation)")
    rows = experiments.case_table(results)
    md = experiments.markdown_table(rows)
    print(md)
    print("wrote", write_new_text(out / "table.md", md))
    print("wrote", write_new_json(out / "table.json", rows))
    for stem, fig in experiments.case_figures(results):
        save_figure(fig, out / f"{stem}.png")
        plt.close(fig)
    print(f"wrote {4 * 6} figures to {out}/")


if __name__ == "__main__":
    main()
