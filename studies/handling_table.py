"""The presets' handling figures and handling diagrams as Markdown tables (docs/physics.md 3a).

Runs the ISO 4138 constant-radius test (R = 100 m, RK4 1 ms) for every preset and prints
(1) the table of gradients, roll gradient, maximum lateral acceleration and critical speed,
(2) the handling diagram: road-wheel steer [deg] at every 1 m/s^2 of lateral acceleration.
Usage: ``python studies/handling_table.py [--presets default,understeer]``. The command line
enables float64.
"""

from __future__ import annotations

import argparse
import math


def _f(x, fmt="{:.2f}"):
    return "none" if x is None or (isinstance(x, float) and not math.isfinite(x)) else fmt.format(x)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default="default,understeer,oversteer,oversteer-linear")
    args = ap.parse_args()
    import jax
    import numpy as np

    jax.config.update("jax_enable_x64", True)
    from diffveh.io import presets
    from diffveh.sim import steady_state

    cfg = steady_state.SteadyStateConfig()
    results = {}
    for name in args.presets.split(","):
        p = presets.get_preset(name)
        results[name] = steady_state.summarise(p, steady_state.constant_radius_test(p, cfg), cfg)
    print(
        "| preset | linear K_us [deg/g] | measured 0.5-2 m/s^2 | at 4 m/s^2 | near the limit | "
        "roll gradient [deg/g] | a_y,max [m/s^2] | critical speed [m/s] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name, r in results.items():
        print(
            f"| {name} | {_f(r['linear_model_understeer_gradient_deg_per_g'])} | "
            f"{_f(r['understeer_gradient_deg_per_g'])} | "
            f"{_f(r['understeer_gradient_at_4mps2_deg_per_g'])} | "
            f"{_f(r['limit_understeer_gradient_deg_per_g'])} | "
            f"{_f(r['roll_gradient_deg_per_g'])} | {_f(r['max_lateral_acceleration_mps2'])} | "
            f"{_f(r['critical_speed_mps'], '{:.1f}')} |"
        )
    grid = np.arange(1.0, 10.0)
    print()
    print("| a_y [m/s^2] | " + " | ".join(results) + " |")
    print("|---|" + "---|" * len(results))
    for g in grid:
        cells = []
        for r in results.values():
            table = {round(a, 3): s for a, s in r["steer_vs_ay"]}
            cells.append(_f(table.get(round(float(g), 3)), "{:.3f}"))
        print(f"| {g:.0f} | " + " | ".join(cells) + " |")
    print("\nsteer in deg of road-wheel angle on R = 100 m (kinematic L/R = 1.478 deg)")


if __name__ == "__main__":
    main()
