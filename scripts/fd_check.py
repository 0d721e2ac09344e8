"""Finite differences vs forward-mode gradients of a full lap, for every optimisable parameter.

    python scripts/fd_check.py [--track windsor_f463] [--vehicle default] [--skill 1.0]
                               [--steps 1e-2,1e-3,1e-4] [--names roll_front_share,...]
                               [--json out.json]

The lap is the optimiser's (:class:`optimise.problem.LapProblem` with
:data:`optimise.problem.GRAD_CONFIG`: explicit Euler at 2 ms, smooth gear choice), at the
base setup (default driver gains and speed-profile limits), in float64. For each parameter
of :data:`diffveh.sim.parameters.NAMES` it prints the forward-mode derivative (``jax.jvp``,
one tangent per parameter) of the lap time and of the RMS lateral offset beside the central
differences ``(f(x + h w) - f(x - h w)) / (2 h w)`` with ``w`` the parameter's box width
(:func:`diffveh.sim.parameters.bounds`) and ``h`` each of ``--steps``, and the relative difference
``|fd - grad| / |grad|`` of each. (The lap's offset statistics weight the finish-crossing step
by its fraction, so they are continuous in the finish time; with an integer step count the
RMS offset's differences missed the gradient by 9-15 % for the speed-profile limits.)

A lap costs ~2-4 s on two CPU cores; the default run (7 parameters, 3 steps: 42 laps plus 7
tangent laps) takes ~5 min.

Every flag is checked before the first lap (``fd_check: error: ...``, exit status 2): ``--skill``
in the driver's multiplier range, ``--steps`` in [1e-8, 0.1], ``--json`` a new strict-JSON file
(never overwritten; if it cannot be written after all, the numbers are printed as JSON first).
"""

import argparse
import math
import sys
import time

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp
import numpy as np

from diffveh.driving import driver as drv
from diffveh.driving import speed_profile as sp
from diffveh.io import params_io, track_io
from diffveh.io.output import check_output_file, dumps, write_new_json
from diffveh.sim import parameters
from optimise.problem import LapProblem

OUTPUTS = ("lap_time", "rms_offset")
#: Central-difference steps relative to the box width: above a tenth of the box the difference
#: is no longer local (and x0 +- h w may leave the box); below 1e-8 the lap time's float64
#: round-off (~1e-16 of ~100 s over h w) swamps it.
STEP_RANGE = (1e-8, 0.1)


def check_args(args):
    """The checked ``(steps, names)`` of the command line; ``ValueError`` naming the flag."""
    lo, hi = drv.MULTIPLIER_BOUNDS
    if not (math.isfinite(args.skill) and lo <= args.skill <= hi):
        raise ValueError(f"--skill {args.skill}: expected a mass multiplier in [{lo:g}, {hi:g}]")
    try:
        steps = tuple(float(s) for s in args.steps.split(","))
    except ValueError:
        steps = ()
    if not steps or not all(STEP_RANGE[0] <= h <= STEP_RANGE[1] for h in steps):
        raise ValueError(
            f"--steps {args.steps}: expected comma-separated steps in "
            f"[{STEP_RANGE[0]:g}, {STEP_RANGE[1]:g}] (relative to the box width)"
        )
    names = parameters.check_names(args.names.split(","))
    if args.json is not None:
        check_output_file(args.json, "--json", (".json",))
    return steps, names


def fd_table(
    track_name="windsor_f463",
    vehicle="default",
    skill=1.0,
    steps=(1e-2, 1e-3, 1e-4),
    names=parameters.NAMES,
    progress=True,
):
    """Gradients and central differences of the lap time and RMS offset (module docstring).

    Returns:
        ``{"x0": {...}, "box": {...}, "rows": [{"name", "output", "grad", "fd": {h: value},
        "rel": {h: value}}, ...], "lap_time": t0, "rms_offset": r0, "seconds": ...}``.
    """
    t_start = time.perf_counter()
    trk, _ = track_io.load_track(track_name)
    car = params_io.get_vehicle(vehicle)
    driver = drv.make_driver(car, skill=skill)
    limits = sp.SpeedProfileParams()
    names = tuple(names)
    prob = LapProblem.create(trk, car, limits, names)
    box = parameters.bounds(car)
    x0 = np.array([parameters.current_values(car, driver, limits, names)[n] for n in names])

    def outputs(x):
        res = prob.lap(x, car, driver, limits)
        return jnp.stack([res.summary.lap_time, res.summary.rms_offset])

    f = jax.jit(outputs)
    jvp = jax.jit(lambda x, v: jax.jvp(outputs, (x,), (v,)))

    def say(msg):
        if progress:
            print(msg, flush=True)

    y0 = np.asarray(f(jnp.asarray(x0)))
    say(
        f"base lap: {y0[0]:.4f} s, RMS offset {y0[1]:.5f} m, {prob.n_steps} steps "
        f"({time.perf_counter() - t_start:.0f} s incl. compile)"
    )
    rows = []
    for i, name in enumerate(names):
        lo, hi = box[name]
        width = hi - lo
        e = np.zeros(len(names))
        e[i] = 1.0
        _, grad = jvp(jnp.asarray(x0), jnp.asarray(e))
        grad = np.asarray(grad)
        fd = {}
        for h in steps:
            step = h * width
            yp = np.asarray(f(jnp.asarray(x0 + step * e)))
            ym = np.asarray(f(jnp.asarray(x0 - step * e)))
            fd[h] = (yp - ym) / (2.0 * step)
        for k, out in enumerate(OUTPUTS):
            g = float(grad[k])
            row = {
                "name": name,
                "output": out,
                "grad": g,
                "fd": {h: float(fd[h][k]) for h in steps},
                "rel": {h: abs(float(fd[h][k]) - g) / max(abs(g), 1e-300) for h in steps},
            }
            rows.append(row)
        say(f"  {name}: done ({time.perf_counter() - t_start:.0f} s)")
    return {
        "track": track_name,
        "vehicle": vehicle,
        "skill": skill,
        "x0": dict(zip(names, map(float, x0), strict=True)),
        "box": {n: list(box[n]) for n in names},
        "steps": list(steps),
        "lap_time": float(y0[0]),
        "rms_offset": float(y0[1]),
        "rows": rows,
        "seconds": time.perf_counter() - t_start,
    }


def format_table(result) -> str:
    """The table of :func:`fd_table` as text (one line per parameter and output)."""
    steps = result["steps"]
    head = f"{'parameter':<17}{'output':<11}{'gradient':>13}"
    for h in steps:
        head += f"{'fd h=' + format(h, 'g'):>13}{'rel':>9}"
    lines = [head, "-" * len(head)]
    for row in result["rows"]:
        line = f"{row['name']:<17}{row['output']:<11}{row['grad']:>13.5g}"
        for h in steps:
            line += f"{row['fd'][h]:>13.5g}{100 * row['rel'][h]:>8.2f}%"
        lines.append(line)
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--track", default="windsor_f463")
    ap.add_argument("--vehicle", default="default")
    ap.add_argument("--skill", type=float, default=1.0)
    ap.add_argument("--steps", default="1e-2,1e-3,1e-4", help="relative to the box width")
    ap.add_argument("--names", default=",".join(parameters.NAMES))
    ap.add_argument("--json", default=None, help="also write the numbers to this file")
    args = ap.parse_args(argv)
    try:
        steps, names = check_args(args)
        params_io.get_vehicle(args.vehicle)  # a wrong name fails now, not after the compile
    except (ValueError, FileNotFoundError) as err:
        print(f"fd_check: error: {err}", file=sys.stderr)
        return 2
    res = fd_table(args.track, args.vehicle, args.skill, steps, names)
    print()
    print(
        f"{args.track}, vehicle {args.vehicle}, skill {args.skill}: lap {res['lap_time']:.4f} s, "
        f"RMS offset {res['rms_offset']:.5f} m; steps h relative to the box width"
    )
    print(format_table(res))
    print(f"({res['seconds']:.0f} s)")
    if args.json:
        try:
            print(f"wrote {write_new_json(args.json, res)}")
        except OSError as err:  # nothing computed is lost: the numbers go to stdout first
            print(dumps(res))
            print(f"fd_check: error: --json: {err}", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
