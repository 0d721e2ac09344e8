"""Setup optimisation end to end: problem, Adam loop, results file, plots, resume.

:class:`SetupOptimiser` holds one compiled problem (track, parameter names, settings) and runs
it for any driver skill without recompiling; :meth:`SetupOptimiser.run` optimises from the
base setup or continues a results file, and (with ``out_dir``) writes ``results.json``, a
checkpoint every few steps, a convergence plot and before/after lap plots. Ctrl-C during the
loop writes ``results.json`` with everything evaluated so far (``status = "interrupted"``) and
then re-raises ``KeyboardInterrupt``. See docs/optimisation.md.

Why this module is longer than 400 lines: creating the problem, the Adam loop with its
checkpoints, and the results file that a resumed run reads back are one unit whose parts
share the file format; the optimiser's pieces themselves live in :mod:`optimise.adam`.

Example (a whole optimisation, minutes on the thesis course, so not run as a doctest):
    >>> opt = SetupOptimiser.create("windsor_f463", names=["roll_front_share", "a_lat_max"])
    >>> res = opt.run(skill=1.25, steps=20, out_dir="runs/windsor-1.25")  # doctest: +SKIP
    >>> res["best"]["params"]["roll_front_share"]  # doctest: +SKIP
    0.6...

Creating the optimiser loads the track and car and builds the problem, nothing is compiled:
    >>> opt.space.names, opt.grad_mode, opt.problem.n_steps > 0
    (('roll_front_share', 'a_lat_max'), 'forward', True)
"""

from __future__ import annotations

import contextlib
import dataclasses
import sys
import time
from pathlib import Path

import jax
import numpy as np

from diffveh.driving import driver as drv
from diffveh.driving import speed_profile as sp
from diffveh.io import params_io, report, track_io
from diffveh.model import envelope
from diffveh.sim import costs, simulate
from optimise import results as rio
from optimise.adam import Adam, OptRun, is_valid_lap, lr_schedule
from optimise.problem import DEFAULT_WEIGHTS, GRAD_CONFIG, GRAD_MODES, LapProblem

#: Parameters optimised when none are named.
DEFAULT_NAMES = ("roll_front_share", "xi", "omega", "kp", "a_lat_max")


def _say(msg: str, progress: bool) -> None:
    if progress:
        print(msg, file=sys.stderr, flush=True)


def config_dict(config: simulate.SimConfig) -> dict:
    return {
        "dt": config.dt,
        "method": config.method,
        "t_max": config.t_max,
        "record_every": config.record_every,
        "smooth_gear": config.smooth_gear,
        "checkpoint": config.checkpoint,
    }


def check_skill(skill, flag: str = "--driver-skill") -> float:
    s = float(skill)
    if not (s > 0 and np.isfinite(s)):
        raise ValueError(f"{flag} {skill}: expected a positive multiplier (1.0 = perfect model)")
    return s


@dataclasses.dataclass(eq=False)
class SetupOptimiser:
    """One compiled optimisation problem, reusable for any driver skill (module docstring).

    Attributes:
        track_name: shipped name or CSV path (recorded in the results).
        vehicle_name: preset name or TOML path (recorded in the results).
        track: the processed track.
        car: the base vehicle.
        limits: base speed-profile limits (those not optimised stay at these).
        gains: base driver gains (defaults of :func:`diffveh.driving.driver.make_driver`
        overridden).
        driver_profile: the driver's profile name (:data:`diffveh.driving.driver.PROFILES`).
        law: the driver's lateral law (None: the profile's).
        problem: the :class:`~optimise.problem.LapProblem`.
        adam: the :class:`~optimise.adam.Adam` optimiser.
    """

    track_name: str
    vehicle_name: str
    track: object
    car: object
    limits: sp.SpeedProfileParams
    gains: dict
    problem: LapProblem
    adam: Adam
    grad_mode: str
    driver_profile: str = "machine"
    law: str | None = None

    @classmethod
    def create(
        cls,
        track_name: str,
        *,
        vehicle: str = "default",
        names=DEFAULT_NAMES,
        limits: sp.SpeedProfileParams | None = None,
        gains: dict | None = None,
        lr: float = 0.1,
        grad_mode: str = "forward",
        config: simulate.SimConfig = GRAD_CONFIG,
        weights: costs.CostWeights = DEFAULT_WEIGHTS,
        track=None,
        car=None,
        driver_profile: str = "machine",
        law: str | None = None,
    ) -> SetupOptimiser:
        """Load the track and vehicle and build the problem (nothing is compiled yet).

        ``gains`` with an ``aggression`` drive on the car's own QSS profile (the envelope
        of the car being optimised, :class:`~optimise.problem.LapProblem`) instead of the
        fixed ``limits``; ``gains`` may also give the ``speed_law``.
        """
        if grad_mode not in GRAD_MODES:
            raise ValueError(f"gradient mode {grad_mode!r}: expected one of {GRAD_MODES}")
        if track is None:
            track, _ = track_io.load_track(track_name)
        if car is None:
            car = params_io.get_vehicle(vehicle)
        limits = sp.validate(limits or sp.SpeedProfileParams(), where="base limits")
        gains = dict(gains or {})
        base_driver = drv.validate(
            drv.make_driver(car, law=law, profile=driver_profile, **gains), where="base driver"
        )
        on_envelope = "aggression" in gains
        problem = LapProblem.create(
            track,
            car,
            limits,
            names,
            config=config,
            weights=weights,
            envelope_config=envelope.EnvelopeConfig() if on_envelope else None,
            aggression=float(base_driver.aggression),
        )
        adam = Adam(
            problem.loss,
            problem.space,
            lr=lr,
            grad_mode=grad_mode,
            value_and_grad=problem.value_and_grad(grad_mode),
        )
        return cls(
            track_name=str(track_name),
            vehicle_name=str(vehicle),
            track=track,
            car=car,
            limits=limits,
            gains=gains,
            problem=problem,
            adam=adam,
            grad_mode=grad_mode,
            driver_profile=driver_profile,
            law=law,
        )

    @property
    def space(self):
        return self.problem.space

    def driver(self, skill: float | None) -> drv.DriverParams:
        """The driver (profile, law and gains) with mass multiplier ``skill`` (None: the
        profile's)."""
        skill = None if skill is None else check_skill(skill)
        return drv.make_driver(
            self.car, skill=skill, law=self.law, profile=self.driver_profile, **self.gains
        )

    def args(self, skill: float) -> tuple:
        """The optimiser's arguments after ``x``: (car, driver, limits, track); the track is
        an argument of the compiled programs, not a constant."""
        return (self.car, self.driver(skill), self.limits, self.track)

    def base_values(self, skill: float = 1.0) -> np.ndarray:
        """The base setup's values of the optimised parameters (must lie in the box)."""
        from diffveh.sim.parameters import current_values

        vals = current_values(self.car, self.driver(skill), self.limits, self.space.names)
        return self.space.check(self.space.vector(vals), flag="initial setup")

    def lap(self, x, skill: float) -> simulate.LapResult:
        """Forward lap at box values ``x`` (compiled once)."""
        res = self.problem.jitted("lap")(jax.numpy.asarray(x), *self.args(skill))
        return jax.block_until_ready(res)

    # ------------------------------------------------------------------ results
    def _point(self, entry: dict | None, lap: simulate.LapResult | None) -> dict | None:
        if entry is None:
            return None
        out = {
            "step": entry["step"],
            "params": entry["params"],
            "cost": entry["cost"],
            "costs": entry.get("costs", {}),
            "lap_time_s": entry.get("lap_time"),
            "completed": entry.get("completed"),
            "off_track": entry.get("off_track"),
            "spun": entry.get("spun"),
            "valid": is_valid_lap(entry),
        }
        if lap is not None:
            out["lap"] = report.lap_summary(lap)
        return out

    def results_dict(
        self,
        skill: float,
        run: OptRun,
        *,
        settings: dict,
        initial: dict | None,
        best_lap=None,
        resumed_from: str | None = None,
        files: dict | None = None,
    ) -> dict:
        hist = run.history
        return {
            "format": rio.FORMAT,
            "status": run.status,
            "track": self.track_name,
            "length_m": round(float(self.track.length), 2),
            "vehicle": self.vehicle_name,
            "driver_skill": skill,
            "driver": self.driver_profile,
            "law": self.driver(skill).law,
            "names": list(self.space.names),
            "bounds": {n: list(b) for n, b in self.space.bounds_dict().items()},
            "settings": settings,
            "base": {
                "limits": {
                    f.name: float(getattr(self.limits, f.name))
                    for f in dataclasses.fields(self.limits)
                },
                "gains": self.gains,
            },
            "initial": initial,
            "final": self._point(hist[-1] if hist else None, None),
            "best": self._point(run.best, best_lap),
            "n_evaluations": len(hist),
            "history": hist,
            "state": self.adam.state_to_json(run.state),
            "resumed_from": resumed_from,
            "files": files or {},
        }

    # ------------------------------------------------------------------ run
    def run(
        self,
        skill: float | None = None,
        steps: int = 30,
        *,
        out_dir: str | Path | None = None,
        resume: dict | None = None,
        resumed_from: str | None = None,
        x0=None,
        lr: float | None = None,
        lr_final: float | None = None,
        tol: float = 1e-4,
        patience: int = 3,
        checkpoint_every: int = 5,
        plots: bool = True,
        progress: bool = True,
    ) -> dict:
        """Optimise for one driver skill; returns the results dict (written if ``out_dir``).

        Args:
            skill: internal-model mass multiplier of the driver (None: the profile's).
            steps: maximum number of Adam steps (more steps for a resumed run).
            out_dir: new folder for results.json, checkpoint.json and plots (refused if it
                already has results).
            resume: a results dict (:func:`optimise.results.read_results`) to continue: its
                optimiser state, step count, history and initial point are carried over.
            resumed_from: where ``resume`` was read from (recorded).
            x0: starting values (default: the base setup's).
            lr: learning rate (default: the optimiser's, or the resumed run's).
            lr_final: if given, the learning rate falls from ``lr`` to ``lr_final`` over the
                ``steps`` of this run (half cosine); else it stays constant.
            tol, patience: early stop (relative cost change below ``tol`` for ``patience``
                consecutive steps).
            checkpoint_every: rewrite checkpoint.json every this many steps (0: never).
            plots: write the convergence and before/after lap plots (needs ``out_dir``).
            progress: messages and a tqdm progress bar on stderr.
        """
        skill = float(self.driver(skill).multipliers.mass)
        if steps < 0:
            raise ValueError(f"--steps {steps}: expected a non-negative number of steps")
        # the folder is held from here to the end: a second run into it is refused
        claimed = rio.claim_out(out_dir) if out_dir is not None else contextlib.nullcontext()
        with claimed as claim:
            if claim is not None:
                out_dir = claim.folder
            args = self.args(skill)
            history: list = []
            initial = None
            if resume is not None:
                state = self.adam.state_from_json(resume["state"])
                history = list(resume.get("history", []))
                initial = resume.get("initial")
                if lr is None:
                    lr = float(resume.get("settings", {}).get("lr", self.adam.lr))
            else:
                x_start = self.base_values(skill) if x0 is None else self.space.check(x0)
                state = self.adam.init(x_start)
            lr0 = float(self.adam.lr if lr is None else lr)
            state = self.adam.set_lr(state, lr0)
            schedule = None
            if lr_final is not None:
                if not (lr_final > 0 and np.isfinite(lr_final)):
                    raise ValueError(f"--lr-final {lr_final}: expected a positive learning rate")
                schedule = lr_schedule(lr0, lr_final, steps)  # optax.cosine_decay_schedule

            settings = {
                "lr": lr0,
                "lr_final": lr_final,
                "tol": tol,
                "patience": patience,
                "grad_mode": self.grad_mode,
                "steps_requested": steps,
                "start_step": state.step,
                "n_steps": self.problem.n_steps,
                "config": config_dict(self.problem.config),
                "weights": dataclasses.asdict(self.problem.weights),
            }

            def write_ckpt(run_so_far: OptRun):
                done = len(run_so_far.history) - len(history)
                if out_dir is not None and checkpoint_every and done % checkpoint_every == 0:
                    res = self.results_dict(
                        skill,
                        run_so_far,
                        settings=settings,
                        initial=initial or _first(run_so_far),
                        resumed_from=resumed_from,
                    )
                    rio.write_checkpoint(out_dir, res)

            def _first(r: OptRun):
                return self._point(r.history[0], None) if r.history else None

            what = "continuing" if resume is not None else "starting"
            _say(
                f"{self.track_name}, skill {skill:g}: {what} at step {state.step}, up to {steps} "
                f"Adam steps on {', '.join(self.space.names)} ({self.grad_mode} mode, "
                f"{self.problem.n_steps} lap steps); the first step compiles...",
                progress,
            )
            t0 = time.perf_counter()
            run = self.adam.run(
                args,
                steps,
                state,
                tol=tol,
                patience=patience,
                history=history,
                on_step=write_ckpt,
                progress=progress,
                label=f"skill {skill:g} ",
                lr_schedule=schedule,
            )
            if schedule is not None:  # a resumed run starts again from the initial rate
                run.state = self.adam.set_lr(run.state, lr0)
            wall = time.perf_counter() - t0
            settings["wall_s"] = round(wall, 2)
            if initial is None:
                initial = _first(run)
            interrupted = run.status == "interrupted"
            files: dict = {}
            best_lap = lap0 = None
            if not interrupted:
                # before/after laps (forward, full summaries), evaluated once each
                if initial is not None:
                    x_init = self.space.vector(initial["params"])
                    lap0 = self.lap(x_init, skill)
                    initial = {**initial, "lap": report.lap_summary(lap0)}
                target = run.best or (run.history[-1] if run.history else None)
                if target is not None:
                    best_lap = self.lap(self.space.vector(target["params"]), skill)
            results = self.results_dict(
                skill,
                run,
                settings=settings,
                initial=initial,
                best_lap=best_lap,
                resumed_from=resumed_from,
                files=files,
            )
            if out_dir is not None:
                plot_error = None
                if plots and not interrupted:
                    try:  # figures first, so that results.json lists them ...
                        self._plots(out_dir, results, lap0, best_lap, files)
                    except Exception as err:  # ... but never lose the results to a plotting error
                        plot_error = err
                        results["plot_error"] = str(err)
                results["files"] = dict(files)  # every figure written, even before a failure
                try:
                    written = rio.write_results(out_dir, results)
                except OSError as err:  # a full disk, a name taken meanwhile: keep the checkpoint
                    results["write_error"] = str(err)
                    written = rio.write_results_elsewhere(out_dir, results)
                    results["files"]["results"] = None if written is None else str(written)
                    where = "nowhere" if written is None else str(written)
                    _say(f"could not write the results ({err}); saved them to {where}", True)
                else:
                    results["files"]["results"] = str(written)
                    (Path(out_dir) / rio.CHECKPOINT).unlink(missing_ok=True)
                for f in [*files.values(), *([str(written)] if written else [])]:
                    _say(f"wrote {f}", progress)
                if plot_error is not None and "write_error" not in results:
                    raise plot_error
            if interrupted:
                raise KeyboardInterrupt
            return results

    def _plots(self, out_dir, results, lap0, lap1, files: dict) -> dict:
        from diffveh.io.output import save_figure
        from diffveh.plot import lap as plot_lap
        from optimise import plots

        out = Path(out_dir)  # ``files`` gets each figure as it is written
        fig = plots.convergence_figure(results)
        files["convergence_plot"] = str(save_figure(fig, out / "convergence.png"))
        skill = results["driver_skill"]
        if lap0 is not None:
            fig = plot_lap.lap_figure(
                lap0, self.track, f"{self.track_name}, skill {skill:g}: initial setup"
            )
            files["before_plot"] = str(save_figure(fig, out / "lap_before.png"))
        if lap1 is not None:
            label = "best" if results["best"] and results["best"]["valid"] else "final"
            fig = plot_lap.lap_figure(
                lap1, self.track, f"{self.track_name}, skill {skill:g}: {label} setup"
            )
            files["after_plot"] = str(save_figure(fig, out / "lap_after.png"))
        return files
