"""``diffveh manoeuvre``: open-loop step steer, sine steer and brake stop.

The command-line face of :mod:`diffveh.sim.manoeuvres`.

Registered into the main command line by ``diffveh.cli`` through :func:`register`::

    diffveh manoeuvre step-steer --vehicle default --speed 20 --json
    diffveh manoeuvre sine-steer --speed 20 --frequency-hz 1 --plot sine.png
    diffveh manoeuvre brake --speed 30 --method rk4 --dt 1e-3

Defaults: ``--speed`` 20 m/s for the steering manoeuvres and 100 km/h (27.78 m/s) for the
brake stop; ``--steer-deg`` the road-wheel angle that gives 4 m/s^2 of steady lateral
acceleration in the linear bicycle model at the test speed (the ISO 7401 reference level,
:func:`diffveh.sim.manoeuvres.default_steer`); ``--frequency-hz`` 1 Hz; ``--pedal`` -1 (full
brake); explicit Euler at 2 ms. ``--json`` prints one strict-JSON object (no NaN: undefined
figures are ``null``, and non-finite ones are also listed under ``"null_values"``); ``--plot``
writes the time histories (never overwriting a file). Errors in the input (a number outside its
range, a ``--plot`` that cannot be written) raise ``ValueError`` before any computation (one
``diffveh: error:`` line, exit status 2 via ``diffveh.cli``); if the figure cannot be written
after the run, the results are printed first, then the error.
"""

from __future__ import annotations

import argparse
import math
import time

from diffveh.numerics import integrate

__all__ = ["register", "run_manoeuvre"]

KINDS = ("step-steer", "sine-steer", "brake")
_DEFAULT_STEER_SPEED = 20.0  # [m/s]
_DEFAULT_BRAKE_SPEED = 100.0 / 3.6  # [m/s], the usual 100-0 km/h figure
#: [m/s] slowest test speed: below walking pace the tyres' slip angles and ratios (v/u, slip
#: over |u|) are ill-conditioned and none of the three tests means anything.
MIN_SPEED_MPS = 1.0
#: [s] smallest integrator step: 1/200 of the 2 ms default, far below every time constant of
#: the model (tyre relaxation, wheel spin, ~1 ms and up).
MIN_DT_S = 1e-5
#: [Hz] lowest sine-steer frequency: the run is at least 3 periods (60 s at 0.05 Hz); ISO
#: 7401's frequency response starts at 0.1 Hz.
MIN_FREQUENCY_HZ = 0.05
#: [-] lightest brake pedal: at 5 % a stop from 100 km/h already takes about a minute of
#: simulated time; below it the rolling resistance, not the brake, stops the car.
MIN_PEDAL = 0.05
#: most integrator steps of one run (a few minutes of computing at the explicit-Euler cost).
MAX_STEPS = 2_000_000


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``manoeuvre`` sub-command to an argparse subparsers object.

    Example:
        >>> import argparse
        >>> parser = argparse.ArgumentParser(prog="diffveh")
        >>> _ = register(parser.add_subparsers(dest="command"))
        >>> args = parser.parse_args(["manoeuvre", "brake", "--vehicle", "understeer"])
        >>> args.kind, args.vehicle
        ('brake', 'understeer')
    """
    p = subparsers.add_parser(
        "manoeuvre",
        help="open-loop step steer (ISO 7401), sine steer, or brake stop",
        description=(
            "Open-loop test manoeuvres from straight running: step steer (yaw-rate gain, "
            "response time, overshoot), sinusoidal steer (yaw-rate gain and phase at one "
            "frequency), straight-line brake stop (stopping distance, mean deceleration)."
        ),
    )
    p.add_argument("kind", choices=KINDS, help="the manoeuvre")
    p.add_argument(
        "--vehicle",
        default="default",
        help="preset name (default, understeer, oversteer) or a vehicle .toml file",
    )
    p.add_argument(
        "--speed",
        type=float,
        default=None,
        help="[m/s] test speed in [1, 100]; default 20 (steering) or 27.78 = 100 km/h (brake)",
    )
    p.add_argument(
        "--steer-deg",
        type=float,
        default=None,
        help="[deg] road-wheel steer (step size or sine amplitude); default: the angle for "
        "4 m/s^2 in the linear model",
    )
    p.add_argument(
        "--frequency-hz",
        type=float,
        default=None,
        help="[Hz] sine-steer frequency in [0.05, 5] (default 1)",
    )
    p.add_argument(
        "--pedal", type=float, default=None, help="brake pedal in [-1, -0.05] (default -1, full)"
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        help="[s] simulated time in (0, 600] (step steer: >= 2.6; optional)",
    )
    p.add_argument(
        "--fixed-pedal",
        action="store_true",
        help="steering manoeuvres: keep the straight-running pedal fixed (ISO 7401) instead "
        "of holding the speed",
    )
    p.add_argument(
        "--dt", type=float, default=integrate.DEFAULT_DT, help="[s] integrator step in [1e-5, 0.01]"
    )
    p.add_argument(
        "--method", default=integrate.DEFAULT_METHOD, help="integrator: euler, heun or rk4"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE", help="write the time histories (.png/.pdf/.svg)")
    p.set_defaults(func=run_manoeuvre)
    return p


def _only_for(args, flag: str, value, kinds: tuple[str, ...]) -> None:
    if value is not None and args.kind not in kinds:
        raise ValueError(f"{flag} applies to {' and '.join(kinds)} only, not to {args.kind}")


def _validate(args):
    """The car and the checked numbers of the command line (``ValueError`` naming the flag)."""
    from diffveh.io.output import FIGURE_SUFFIXES, check_output_file
    from diffveh.io.params_io import get_vehicle
    from diffveh.sim import manoeuvres as mn

    _only_for(args, "--steer-deg", args.steer_deg, ("step-steer", "sine-steer"))
    _only_for(args, "--frequency-hz", args.frequency_hz, ("sine-steer",))
    _only_for(args, "--pedal", args.pedal, ("brake",))
    _only_for(args, "--duration", args.duration, ("step-steer", "brake"))
    if args.fixed_pedal and args.kind == "brake":
        raise ValueError("--fixed-pedal applies to step-steer and sine-steer only, not to brake")
    default_speed = _DEFAULT_BRAKE_SPEED if args.kind == "brake" else _DEFAULT_STEER_SPEED
    speed = mn.check_speed(default_speed if args.speed is None else args.speed, "--speed")
    if speed < MIN_SPEED_MPS:
        raise ValueError(
            f"--speed {args.speed}: expected a speed in [{MIN_SPEED_MPS:g}, "
            f"{mn.MAX_SPEED_MPS:g}] m/s"
        )
    dt = mn.check_dt(args.dt, "--dt")
    if dt < MIN_DT_S:
        raise ValueError(
            f"--dt {args.dt}: expected a time step in [{MIN_DT_S:g}, {mn.MAX_DT_S:g}] s"
        )
    method = mn.check_method(args.method, "--method")
    if args.plot is not None:  # before any computation, as every other mistake
        check_output_file(args.plot, "--plot", FIGURE_SUFFIXES)
    params = get_vehicle(args.vehicle)
    from diffveh.sim import time_step

    time_step.check_time_step(params, method, dt, "--dt")
    run = {"speed": speed, "dt": dt, "method": method}
    if args.kind != "brake":
        if args.steer_deg is None:
            run["steer"] = mn.default_steer(params, speed)
        else:
            run["steer"] = mn.check_steer(params, args.steer_deg, "--steer-deg", 180.0 / math.pi)
    if args.kind == "sine-steer":
        freq = 1.0 if args.frequency_hz is None else args.frequency_hz
        run["frequency"] = mn.check_frequency(freq, "--frequency-hz")
        if run["frequency"] < MIN_FREQUENCY_HZ:
            raise ValueError(
                f"--frequency-hz {args.frequency_hz}: expected a frequency in "
                f"[{MIN_FREQUENCY_HZ:g}, {mn.MAX_FREQUENCY_HZ:g}] Hz"
            )
    if args.kind == "brake":
        pedal = -1.0 if args.pedal is None else float(args.pedal)
        if not (math.isfinite(pedal) and -1.0 <= pedal <= -MIN_PEDAL):
            raise ValueError(
                f"--pedal {args.pedal}: expected a brake pedal in [-1, -{MIN_PEDAL:g}] "
                "(-1 = full brake)"
            )
        run["pedal"] = pedal
    if args.duration is not None:
        duration = float(args.duration)
        shortest = _STEP_SETTLE_S if args.kind == "step-steer" else 0.0
        if not (math.isfinite(duration) and shortest <= duration <= 600 and duration > 0):
            lo = f"[{shortest:g}" if shortest else "(0"
            raise ValueError(f"--duration {args.duration}: expected a time in {lo}, 600] s")
        run["duration"] = duration
    simulated = _simulated_s(args.kind, params, run)
    steps = simulated / dt
    if steps > MAX_STEPS:
        raise ValueError(
            f"--dt {args.dt}: {steps:.3g} steps for {simulated:g} s of "
            f"simulated time; at most {MAX_STEPS:.0e} (raise --dt or shorten the run)"
        )
    return params, run


#: [s] shortest step-steer run: the step at 0.5 s, its 0.1 s ramp and 2 s of settling
#: (:func:`diffveh.sim.manoeuvres.step_steer`'s defaults).
_STEP_SETTLE_S = 2.6


def _simulated_s(kind: str, params, run: dict) -> float:
    """[s] simulated time of the run (the library's defaults where no --duration is given)."""
    if kind == "step-steer":
        return run.get("duration", 6.0)
    if kind == "sine-steer":  # the library's default: >= 2 s skipped, >= 3 s fitted
        f = run["frequency"]
        return (max(2, math.ceil(2.0 * f - 1e-9)) + max(1, math.ceil(3.0 * f - 1e-9))) / f
    if "duration" in run:
        return run["duration"]
    decel = (
        abs(run["pedal"])
        * float(params.brakes.brake_torque_max)
        / (float(params.mass) * float(params.wheels.wheel_radius))
    )
    return run["speed"] / min(0.8 * decel, 5.0) + 3.0


def _simulate(args, params, run):
    from diffveh.sim import manoeuvres as mn

    common = {"dt": run["dt"], "method": run["method"]}
    if args.kind == "step-steer":
        extra = {"duration_s": run["duration"]} if "duration" in run else {}
        return mn.step_steer(
            params,
            run["speed"],
            run["steer"],
            speed_control=not args.fixed_pedal,
            **common,
            **extra,
        )
    if args.kind == "sine-steer":
        return mn.sine_steer(
            params,
            run["speed"],
            run["steer"],
            run["frequency"],
            speed_control=not args.fixed_pedal,
            **common,
        )
    return mn.brake_stop(
        params, run["speed"], pedal=run["pedal"], duration_s=run.get("duration"), **common
    )


def _print_text(kind: str, vehicle_name: str, s: dict) -> None:
    def num(key, fmt):
        v = s.get(key)
        return "n/a" if v is None else format(v, fmt)

    print(
        f"{kind}: vehicle {vehicle_name}, {s['speed_mps']:.2f} m/s ({s['method']}, "
        f"dt {s['dt_s'] * 1e3:g} ms, {s['wall_time_s']:.1f} s)"
    )
    if kind == "step-steer":
        print(f"  steer:                     {math.degrees(s['steer_rad']):9.3f} deg")
        print(
            f"  steady yaw-rate gain:      {num('steady_yaw_rate_gain_per_s', '9.4f')} 1/s"
            f"   linear model: {num('linear_model_yaw_rate_gain_per_s', '.4f')} 1/s"
        )
        print(f"  yaw-rate response time:    {num('yaw_rate_response_time_s', '9.4f')} s")
        print(f"  yaw-rate peak time:        {num('yaw_rate_peak_time_s', '9.4f')} s")
        print(f"  yaw-rate overshoot:        {num('yaw_rate_overshoot_pct', '9.2f')} %")
        print(
            f"  steady lateral accel.:     {num('lateral_acceleration_steady_mps2', '9.3f')} m/s^2"
        )
    elif kind == "sine-steer":
        print(
            f"  steer amplitude:           {math.degrees(s['steer_rad']):9.3f} deg at "
            f"{s['frequency_hz']:g} Hz"
        )
        print(
            f"  yaw-rate gain:             {num('yaw_rate_gain_per_s', '9.4f')} 1/s"
            f"   (steady linear model {num('linear_model_yaw_rate_gain_per_s', '.4f')} 1/s)"
        )
        print(f"  yaw-rate phase:            {num('yaw_rate_phase_deg', '9.2f')} deg")
        print(
            f"  lateral accel. gain:       "
            f"{num('lateral_acceleration_gain_mps2_per_rad', '9.2f')} m/s^2/rad, phase "
            f"{num('lateral_acceleration_phase_deg', '.2f')} deg"
        )
    else:
        print(f"  stopping distance:         {num('stopping_distance_m', '9.3f')} m")
        print(
            f"  mean deceleration:         {num('mean_deceleration_mps2', '9.3f')} m/s^2"
            f" (u0^2/2d; MFDD {num('mfdd_mps2', '.3f')} m/s^2)"
        )
        print(
            f"  time to rest:              {num('time_to_rest_s', '9.3f')} s"
            f" (stopped after {num('time_to_stop_s', '.3f')} s)"
        )
        print(
            f"  final speed:               {num('final_speed_mps', '9.2e')} m/s, wheels "
            f"{num('final_wheel_speed_rad_s', '.2e')} rad/s, a_x "
            f"{num('final_ax_mps2', '.2e')} m/s^2"
        )
    if "plot" in s:
        print(f"wrote {s['plot']}")


def run_manoeuvre(args) -> int:
    """Handler of ``diffveh manoeuvre`` (returns the exit status)."""
    params, run = _validate(args)

    import jax

    jax.config.update("jax_enable_x64", True)
    from diffveh.cli.progress import Phases

    phases = Phases(f"manoeuvre {args.kind}", 1 + bool(args.plot))
    phases.start(
        f"{args.vehicle} at {run['speed']:.2f} m/s (compiling and running, typically 5-20 s)"
    )
    start = time.perf_counter()
    result = _simulate(args, params, run)
    elapsed = time.perf_counter() - start
    summary = {"vehicle": str(args.vehicle), **result.summary()}
    summary["manoeuvre"] = args.kind
    if "steer_rad" in summary:
        summary["steer_deg"] = math.degrees(summary["steer_rad"])
    summary["wall_time_s"] = round(elapsed, 2)
    write_error = None
    if args.plot:
        from diffveh.io.output import save_figure

        title = f"{args.kind}, {args.vehicle}, {run['speed']:.1f} m/s"
        from diffveh.plot.manoeuvre import manoeuvre_figure

        phases.start("writing the plot")
        fig = manoeuvre_figure(result, title, float(params.wheels.wheel_radius))
        try:
            summary["plot"] = str(save_figure(fig, args.plot))
        except OSError as err:  # the figures are printed all the same, then the error
            write_error = err
            summary["plot_error"] = str(err)
    phases.close()
    if args.json:
        from diffveh.io.output import dumps

        print(dumps({"manoeuvre": summary.pop("manoeuvre"), **summary}))
    else:
        _print_text(args.kind, str(args.vehicle), summary)
    if write_error is not None:
        raise ValueError(f"--plot: {write_error}")
    return 0
