"""``diffveh steady-state``: the ISO 4138 constant-radius test and the handling diagram.

Registered into the main command line by ``diffveh.cli`` through :func:`register`::

    diffveh steady-state --vehicle understeer --radius 100 --json --plot handling.png

Reports the understeer gradient at low lateral acceleration (fit of steer vs a_y over
0.5..3 m/s^2), the linear bicycle-model prediction beside it, the gradient near the limit, the
maximum steady lateral acceleration and the roll gradient. ``--json`` prints one JSON object;
``--plot`` writes the handling diagram (steer vs a_y with the linear model line; never
overwrites a file). Errors in the input (numbers outside their ranges, :data:`RADIUS_RANGE_M`
and beside it; an output path that cannot be written) raise ``ValueError`` before the run (one
line, exit status 2 via ``diffveh.cli``). The JSON is strict: a figure the run could not
determine is ``null`` and listed under ``"null_values"``. If the figure cannot be written after
the run, the results are printed first, then the error.
"""

from __future__ import annotations

import argparse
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
    p.add_argument(
        "--radius", type=float, default=100.0, help="[m] circle radius in [10, 1000] (default 100)"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE", help="write the handling diagram (.png/.pdf/.svg)")
    p.add_argument(
        "--speed-rate",
        type=float,
        default=0.12,
        help="[m/s^2] rate of the speed ramp in [0.01, 2] (smaller = closer to steady state, "
        "slower)",
    )
    p.add_argument(
        "--ay-max",
        type=float,
        default=12.0,
        help="[m/s^2] end of the lateral-acceleration ramp in (0.5, 30] (beyond the limit by "
        "default)",
    )
    p.set_defaults(func=run_steady_state)
    return p


#: [m] accepted circle radii. Below 10 m the kinematic steer L/R of a 2.6 m wheelbase is
#: already ~15 deg of the shipped cars' 25 deg max_steer (at 5 m it exceeds it: the circle
#: cannot be held); ISO 4138 uses skid-pad circles of 30-100 m. Above 1 km the ramp needs
#: more than 63 m/s (228 km/h) for the 4 m/s^2 point and 110 m/s for its 12 m/s^2 end, beyond a
#: road car's top speed, and its simulated time grows as sqrt(R).
RADIUS_RANGE_M = (10.0, 1000.0)
#: [m/s^2] speed-ramp rates: below 0.01 the ramp is 12x slower than the (already
#: quasi-static) default 0.12 without changing the figures; above 2 it is no longer
#: quasi-static (and the drive force dwarfs the rolling resistance).
SPEED_RATE_RANGE_MPS2 = (0.01, 2.0)
#: [m/s^2] end of the lateral-acceleration ramp: above the 0.5 m/s^2 start of the fit range
#: and at most 30 m/s^2 (3 g, beyond any car on these tyres).
AY_MAX_RANGE_MPS2 = (0.5, 30.0)
#: [s] longest simulated ramp accepted (at 1 ms RK4 steps, a few minutes of computing).
MAX_SIMULATED_S = 3600.0


def _number(flag: str, value, lo: float, hi: float, unit: str, what: str, *, open_lo=False):
    """``value`` as a float in [lo, hi] (``open_lo``: (lo, hi]), else ``ValueError`` naming
    the flag, the value and the range."""
    x = float(value)
    if not (math.isfinite(x) and (x > lo if open_lo else x >= lo) and x <= hi):
        bracket = "(" if open_lo else "["
        raise ValueError(
            f"--{flag} {value}: expected a positive {what} in {bracket}{lo:g}, {hi:g}] {unit}"
        )
    return x


def _validate(args):
    """The car and the checked numbers of the command line; the output path is checked too,
    so that every mistake is reported before the (long) run."""
    from diffveh.io.output import FIGURE_SUFFIXES, check_output_file
    from diffveh.io.params_io import get_vehicle

    radius = _number("radius", args.radius, *RADIUS_RANGE_M, "m", "radius")
    rate = _number(
        "speed-rate", args.speed_rate, *SPEED_RATE_RANGE_MPS2, "m/s^2", "rate of the speed ramp"
    )
    ay_max = _number(
        "ay-max", args.ay_max, *AY_MAX_RANGE_MPS2, "m/s^2", "lateral acceleration", open_lo=True
    )
    if args.plot is not None:
        check_output_file(args.plot, "--plot", FIGURE_SUFFIXES)
    params = get_vehicle(args.vehicle)
    from diffveh.sim import steady_state as ss

    cfg = ss.SteadyStateConfig(radius_m=radius, speed_rate_mps2=rate, ay_end_mps2=ay_max)
    if cfg.duration_s > MAX_SIMULATED_S:
        raise ValueError(
            f"--radius {args.radius} --ay-max {args.ay_max} --speed-rate {args.speed_rate}: the "
            f"ramp lasts {cfg.duration_s:.0f} s of simulated driving; at most "
            f"{MAX_SIMULATED_S:g} s (raise --speed-rate or lower --radius / --ay-max)"
        )
    return params, cfg


def run_steady_state(args) -> int:
    """Handler of ``diffveh steady-state`` (returns the exit status)."""
    params, cfg = _validate(args)
    radius = cfg.radius_m

    import jax

    jax.config.update("jax_enable_x64", True)
    from diffveh.cli.progress import Phases
    from diffveh.io.output import dumps
    from diffveh.sim import steady_state as ss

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
    write_error = None
    if args.plot:
        from diffveh.io.output import save_figure
        from diffveh.plot.steady import handling_figure

        phases.start("writing the plot")
        try:
            result["plot"] = str(
                save_figure(handling_figure(summary, str(args.vehicle)), args.plot)
            )
        except OSError as err:  # the figures are printed all the same, then the error
            write_error = err
            result["plot_error"] = str(err)
    phases.close()
    if args.json:
        print(dumps(result))
    else:
        _print_text(args, radius, elapsed, result)
    if write_error is not None:
        raise ValueError(f"--plot: {write_error}")
    return 0


def _print_text(args, radius, elapsed, result) -> None:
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
    if "plot" in result:
        print(f"wrote {result['plot']}")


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
