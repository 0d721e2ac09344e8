"""The answer to the thesis's question, beyond it: the optimal setup per driver profile, checked
by brute force, and one robust setup for the whole population (optimise/population.py).

    python studies/profile_setup_study.py --out runs/profile-study [--track windsor_f463]
        [--steps 20] [--robust-steps 20] [--grid 9]

Writes into the new folder ``--out``: ``study.json`` (every step, the optima, the brute-force
grid, the robust setup and the cross costs), ``tables.md`` (printed too), ``convergence.png``
and ``bruteforce.png``. Sets the XLA CPU flag of docs/performance.md (before JAX starts;
:func:`diffveh.numerics.xla.configure`) and float64.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from diffveh.io.output import save_figure, write_new_json, write_new_text
from diffveh.numerics import xla
from optimise.plots import study_figures
from optimise.population import run_study, summary_tables

xla.configure()  # before the first JAX computation


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--track", default="windsor_f463")
    ap.add_argument("--vehicle", default="understeer")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--robust-steps", type=int, default=20)
    ap.add_argument("--grid", type=int, default=9)
    args = ap.parse_args()
    out = Path(args.out)
    if out.exists() and any(out.iterdir()):
        sys.exit(f"--out {out}: exists and is not empty (choose a new folder)")
    result = run_study(
        args.track,
        args.vehicle,
        steps=args.steps,
        robust_steps=args.robust_steps,
        grid=args.grid,
    )
    md = summary_tables(result)
    print(md)
    write_new_text(out / "tables.md", md)
    write_new_json(out / "study.json", result)
    conv, bf = study_figures(result)
    save_figure(conv, out / "convergence.png")
    save_figure(bf, out / "bruteforce.png")
    print(f"study took {result['wall_s']} s; wrote {out}/", file=sys.stderr)


if __name__ == "__main__":
    main()
