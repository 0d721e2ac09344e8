"""``diffveh steady-state``: the ISO 4138 constant-radius test and the handling diagram.

Registered into the main command line by ``diffveh.cli`` through :func:`register`::

    diffveh steady-state --vehicle understeer --radius 100 --json --plot handling.png

Reports the understeer gradient at low lateral acceleration (fit of steer vs a_y over
0.5..3 m/s^2), the linear bicycle-model prediction beside it, the gradient near the limit, the
maximum steady lateral acceleration and the roll gradient. ``--json`` prints one JSON object;
``--plot`` writes the handling diagram (steer vs a_y with the linear model line; never
overwrites a file). Errors in the input raise ``ValueError`` (one line, exit status 2 via
``diffveh.cli``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

__all__ = ["register", "run_steady_state"]


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``steady-state`` sub-command to an argparse subparsers object.

    Example:
        >>> import argparse
        >>> parser = argparse.ArgumentParser(prog="diffveh")
        >>> _ = register(parser.add_subparsers(dest="command"))
        >>> args = parser.parse_args(["steady-state", "--radius", "50"])
        >>> args.radius, args.func.__name__
        (50.0, 'run_steady_state')
    """
    p = subparsers.add_parser(
        "steady-state",
        help="constant-radius steady-state test (ISO 4138) and handling diagram",
        description=(
            "Drive a car on a circle with slowly rising speed (closed-loop steer holds the "
            "radius) and report steer vs lateral acceleration: understeer gradient, linear "
            "bicycle-model prediction, maximum lateral acceleration, roll gradient."
        ),
    )
    p.add_argument(
        "--vehicle",
        default="default",
        help="preset name (default, understeer, oversteer) or a vehicle .toml file",
    )
    p.add_argument("--radius", type=float, default=100.0, help="[m] circle radius (> 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE", help="write the handling diagram (.png/.pdf/.svg)")
    p.add_argument(
        "--speed-rate",
        type=float,
        default=0.12,
        help="[m/s^2] rate of the speed ramp (smaller = closer to steady state, slower)",
    )
    p.add_argument(
        "--ay-max",
        type=float,
        default=12.0,
        help="[m/s^2] end of the lateral-acceleration ramp (beyond the limit by default)",
    )
    p.set_defaults(func=run_steady_state)
    return p


def _validate(args):
    from diffveh.io.params_io import get_vehicle

    radius = float(args.radius)
    if not (math.isfinite(radius) and radius > 0):
        raise ValueError(f"--radius {args.radius}: expected a positive radius in m")
    if radius < 10:
        raise ValueError(f"--radius {args.radius}: expected at least 10 m (a drivable circle)")
    rate = float(args.speed_rate)
    if not (math.isfinite(rate) and 0 < rate <= 2):
        raise ValueError(f"--speed-rate {args.speed_rate}: expected a rate in (0, 2] m/s^2")
    ay_max = float(args.ay_max)
    if not (math.isfinite(ay_max) and 0.5 < ay_max <= 30):
        raise ValueError(f"--ay-max {args.ay_max}: expected a lateral acceleration in (0.5, 30]")
    if args.plot and not str(args.plot).lower().endswith((".png", ".pdf", ".svg")):
        raise ValueError(f"--plot {args.plot}: expected a .png, .pdf or .svg file name")
    return get_vehicle(args.vehicle), radius, rate, ay_max


def run_steady_state(args) -> int:
    """Handler of ``diffveh steady-state`` (returns the exit status)."""
    params, radius, rate, ay_max = _validate(args)

    import jax

    jax.config.update("jax_enable_x64", True)
    from diffveh.cli.progress import Phases
    from diffveh.sim import steady_state as ss

    cfg = ss.SteadyStateConfig(radius_m=radius, speed_rate_mps2=rate, ay_end_mps2=ay_max)
    phases = Phases("steady-state", 2 + bool(args.plot))
    phases.start(
        f"{args.vehicle} on a {radius:g} m circle, up to {cfg.duration_s:.0f} s of simulated "
        "driving (compiling and running, typically 15-30 s)"
    )
    start = time.perf_counter()
    run = ss.constant_radius_test(params, cfg)
    phases.start("summarising")
    summary = ss.summarise(params, run, cfg)
    elapsed = time.perf_counter() - start

    result = {k: v for k, v in summary.items() if k != "curve"}
    result = {"vehicle": str(args.vehicle), **result, "wall_time_s": round(elapsed, 2)}
    if args.plot:
        from diffveh.io.output import save_figure
        from diffveh.plot.steady import handling_figure

        phases.start("writing the plot")
        written = save_figure(handling_figure(summary, str(args.vehicle)), args.plot)
        result["plot"] = str(written)
    phases.close()
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"vehicle {args.vehicle}, radius {radius:g} m ({elapsed:.1f} s)")
    print(
        f"  understeer gradient (0.5..3 m/s^2): {result['understeer_gradient_deg_per_g']:8.3f}"
        f" deg/g   linear bicycle model: "
        f"{result['linear_model_understeer_gradient_deg_per_g']:.3f} deg/g"
    )
    print(
        "  gradient near the limit (75..95 %): "
        f"{result['limit_understeer_gradient_deg_per_g']:8.3f} deg/g"
    )
    print(
        f"  max steady lateral acceleration:    {result['max_lateral_acceleration_mps2']:8.3f}"
        " m/s^2"
    )
    print(
        f"  roll gradient:                      {result['roll_gradient_deg_per_g']:8.3f} deg/g"
        f"   model formula: {result['linear_roll_gradient_deg_per_g']:.3f} deg/g"
    )
    print("  steer vs lateral acceleration (steady samples):")
    print("    a_y [m/s^2]  steer [deg]")
    for ay, steer in result["steer_vs_ay"]:
        print(f"    {ay:11.1f}  {steer:11.3f}")
    if args.plot:
        print(f"wrote {result['plot']}")
    return 0


def main(argv=None) -> int:
    """Stand-alone entry (``python -m diffveh.cli.steady ...``), same behaviour as the CLI."""
    parser = argparse.ArgumentParser(prog="diffveh")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, FileExistsError) as err:
        print(f"diffveh: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
