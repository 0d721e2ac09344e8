"""The setup-versus-driver study: the optimal setup per driver profile, and one robust setup.

For each human profile (:data:`diffveh.driving.driver.HUMAN_PROFILES`: ``machine``, ``expert``,
``average``, ``novice``) the balance levers of the car (:data:`LEVERS`) and the driver's gains
(:data:`GAINS`) are optimised by gradient through whole laps (optax Adam on the sigmoid
reparametrisation of the documented box, forward-mode gradients). All profiles optimise in
*one* batched computation (``vmap`` over the profiles; Adam is element-wise, so the rows stay
independent optimisations). Each profile keeps its own reaction delay, steering lag and
belief (:data:`FIXED`). Then:

* **brute force**: a grid over the roll share with every other parameter at each profile's
  optimum, one batch for all profiles; its best valid lap should lie within a grid step of the
  optimiser's roll share;
* **robust setup**: the levers alone, minimising the *mean* cost over the profiles (each
  driving with its own optimal gains), one batched lap per step for the whole population;
* **cross costs**: every profile driving every profile's optimal setup and the robust one.

The objective is :func:`diffveh.sim.costs.objective` (lap time + 10 s/m RMS offset + 1000 x the
track-limit penalty), the same as ``diffveh optimise``. A lap that leaves the track, spins or
does not finish is not *valid*; the best point of an optimisation is its lowest-cost valid one.

Example (a whole study, minutes of laps, so not run as a doctest):
    >>> study = run_study("windsor_f463", steps=2, robust_steps=2, grid=3)  # doctest: +SKIP

The parameters of the study: the levers a setup shares, the gains each profile chooses, and
what a profile is and does not choose:
    >>> len(NAMES) == len(LEVERS) + len(GAINS) + len(FIXED), FIXED[0]
    (True, 'reaction_delay_s')

The base car is the ``understeer`` preset: every profile completes the thesis course on it (the
novice spins ``default`` and ``oversteer``, docs/driver.md); an optimisation needs a valid start.

Why this module is longer than 400 lines: the study (:class:`Study`: the batched per-profile
and robust objectives), its run with checkpoints and its report tables are one unit that
shares the result layout; the optimiser itself is :mod:`optimise.adam`.
"""

from __future__ import annotations

import math
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
import optax
from tqdm import tqdm

from diffveh.driving import driver as drv
from diffveh.driving import speed_profile as sp
from diffveh.io import presets, track_io
from diffveh.sim.parameters import current_values
from optimise.adam import forward_value_and_grad, zero_non_finite
from optimise.problem import GRAD_CONFIG, LapProblem
from optimise.space import Space

#: The car's balance levers (docs/physics.md sec. 3b), shared by a setup.
LEVERS = (
    "roll_front_share",
    "weight_front_share",
    "roll_steer_front",
    "roll_steer_rear",
    "compliance_steer_front",
    "compliance_steer_rear",
)
#: The driver's gains, optimised per profile.
GAINS = ("xi", "omega", "kp")
#: What a profile is and does not choose: its delay, lag and belief.
FIXED = ("reaction_delay_s", "steer_lag_s", "multiplier_mass")
NAMES = LEVERS + GAINS + FIXED


def _say(msg: str, progress: bool) -> None:
    if progress:
        print(msg, file=sys.stderr, flush=True)


def _valid(aux) -> np.ndarray:
    """Which laps of a batch are valid: completed, on track, not spun, finite."""
    a = {k: np.asarray(aux[k]) for k in ("completed", "off_track", "spun", "non_finite")}
    return a["completed"] & ~a["off_track"] & ~a["spun"] & ~a["non_finite"]


def _adam_loop(evaluate, z, steps, lr, lr_final, record, progress=True, desc=""):
    """optax Adam with a half-cosine learning rate from ``lr`` to ``lr_final``
    (``optax.cosine_decay_schedule`` over the ``steps`` updates), after the finite-gradient
    guard :func:`optimise.adam.zero_non_finite` (a lap that went non-finite has its gradient
    entries zeroed rather than poisoning the optimiser state): ``steps`` updates of ``z``;
    ``evaluate(z) -> (cost, aux, grad)``; ``record(k, z, cost, aux) -> text`` sees every
    evaluated point, the last one included, and returns the progress bar's text (a tqdm bar
    on stderr, ``desc`` its description, shown if ``progress``)."""
    opt = optax.chain(
        zero_non_finite(),
        optax.adam(optax.cosine_decay_schedule(lr, max(steps, 1), lr_final / lr)),
    )
    state = opt.init(z)
    with tqdm(
        total=steps + 1,
        desc=desc or None,
        unit="lap",
        file=sys.stderr,
        disable=not progress,
        dynamic_ncols=True,
    ) as bar:
        for k in range(steps + 1):
            c, aux, g = jax.block_until_ready(evaluate(z))
            bar.set_postfix_str(record(k, z, c, aux), refresh=False)
            bar.update(1)
            if k == steps:
                break
            updates, state = opt.update(g, state, z)
            z = optax.apply_updates(z, updates)


class Study:
    """The compiled pieces of the study for one track and base car (see the module doc)."""

    def __init__(self, track, car, limits, profiles, config=GRAD_CONFIG):
        self.track, self.car, self.limits, self.profiles = track, car, limits, tuple(profiles)
        self.problem = LapProblem.create(track, car, limits, NAMES, config=config)
        self.moving = Space.create(LEVERS + GAINS, car)
        self.levers = Space.create(LEVERS, car)
        self.base_driver = drv.make_driver(car)
        self.x0 = np.array(
            [
                self.problem.space.vector(
                    current_values(car, drv.make_driver(car, profile=p), limits, NAMES)
                )
                for p in self.profiles
            ]
        )
        self.fixed = self.x0[:, len(LEVERS + GAINS) :]

        def loss(x):
            return self.problem.loss(x, car, self.base_driver, limits)

        # forward mode in the unconstrained z: the sigmoid map inside the differentiated
        # function (optimise.adam.forward_value_and_grad)
        def profile_loss(z, fixed):
            return loss(jnp.concatenate([self.moving.from_unconstrained(z), fixed]))

        def robust_loss(zl, gains, fixed):
            lev = self.levers.from_unconstrained(zl)
            xs = jnp.concatenate(
                [jnp.broadcast_to(lev, (gains.shape[0], lev.shape[0])), gains, fixed], axis=1
            )
            c, aux = jax.vmap(loss)(xs)
            return jnp.mean(c), (c, aux)

        profile_vg = forward_value_and_grad(profile_loss)
        robust_vg = forward_value_and_grad(robust_loss)

        def per_profile(z, fixed):
            (c, aux), g = profile_vg(z, fixed)
            return c, aux, g

        def robust(zl, gains, fixed):
            (_, (c, aux)), g = robust_vg(zl, gains, fixed)
            return c, aux, g

        self.per_profile = jax.jit(jax.vmap(per_profile))
        self.robust = jax.jit(robust)
        self.evaluate = jax.jit(jax.vmap(loss))

    # ------------------------------------------------------------------ optimisations
    def optimise_profiles(self, steps, lr=0.1, lr_final=0.02, progress=True):
        """Adam per profile (one batch); returns per-profile history and best points
        (``progress``: a tqdm bar on stderr, one tick per evaluated batch)."""
        n_move = self.moving.size
        z0 = jnp.asarray(np.stack([self.moving.to_unconstrained(x[:n_move]) for x in self.x0]))
        fixed = jnp.asarray(self.fixed)
        history = [[] for _ in self.profiles]
        best = [None for _ in self.profiles]

        def record(k, z, c, aux):
            x_move = np.asarray(jax.vmap(self.moving.from_unconstrained)(z))
            ok = _valid(aux)
            for i in range(len(self.profiles)):
                entry = {
                    "step": k,
                    "cost": float(c[i]),
                    "lap_time_s": float(aux["lap_time"][i]),
                    "rms_offset_m": float(aux["rms_offset"][i]),
                    "valid": bool(ok[i]),
                    "params": self.moving.floats(x_move[i]),
                }
                history[i].append(entry)
                if ok[i] and math.isfinite(entry["cost"]):
                    if best[i] is None or entry["cost"] < best[i]["cost"]:
                        best[i] = entry
            return "cost " + ", ".join(
                f"{p} {float(c[i]):.3f}{'' if ok[i] else '*'}" for i, p in enumerate(self.profiles)
            )

        _adam_loop(
            lambda z: self.per_profile(z, fixed),
            z0,
            steps,
            lr,
            lr_final,
            record,
            progress,
            "profiles",
        )
        return history, best

    def optimise_robust(self, gains, steps, lr=0.1, lr_final=0.02, progress=True):
        """Adam on the levers for the mean cost over the profiles (each with ``gains``)."""
        z0 = self.levers.to_unconstrained(self.x0[0, : len(LEVERS)])
        gains = jnp.asarray(gains)
        fixed = jnp.asarray(self.fixed)
        history, best = [], []

        def record(k, z, c, aux):
            ok = _valid(aux)
            entry = {
                "step": k,
                "mean_cost": float(jnp.mean(c)),
                "costs": [float(v) for v in c],
                "valid": bool(np.all(ok)),
                "params": self.levers.floats(self.levers.from_unconstrained(z)),
            }
            history.append(entry)
            if entry["valid"] and (not best or entry["mean_cost"] < best[0]["mean_cost"]):
                best[:] = [entry]
            return (
                f"mean cost {entry['mean_cost']:.3f}"
                f"{'' if entry['valid'] else ' (a lap not valid)'}"
            )

        _adam_loop(
            lambda z: self.robust(z, gains, fixed),
            z0,
            steps,
            lr,
            lr_final,
            record,
            progress,
            "robust",
        )
        return history, (best[0] if best else None)

    # ------------------------------------------------------------------ checks
    def full_vector(self, levers: dict, gains: dict, i: int) -> np.ndarray:
        """The parameter vector of profile ``i`` driving ``levers`` with ``gains``."""
        return np.concatenate(
            [[levers[n] for n in LEVERS], [gains[n] for n in GAINS], self.fixed[i]]
        )

    def laps(self, xs, size: int = 0):
        """Costs and lap figures of many parameter vectors, one batch (padded to ``size`` by
        repeating the last vector, the extra laps dropped: one program for both sizes)."""
        n = len(xs)
        xs = np.asarray(list(xs) + [xs[-1]] * max(size - n, 0))
        c, aux = jax.block_until_ready(self.evaluate(jnp.asarray(xs)))
        c, aux = c[:n], {k: v[:n] for k, v in aux.items()}
        ok = _valid(aux)
        return [
            {
                "cost": float(c[j]),
                "lap_time_s": float(aux["lap_time"][j]),
                "rms_offset_m": float(aux["rms_offset"][j]),
                "max_abs_offset_m": float(aux["max_abs_offset"][j]),
                "valid": bool(ok[j]),
            }
            for j in range(len(c))
        ]


#: The study's lap settings: :data:`~optimise.problem.GRAD_CONFIG` (2 warm-started jacking
#: passes per step: the same lap as 10 cold ones within 1 ms and 1 N, tests/test_simulate.py).
STUDY_CONFIG = GRAD_CONFIG


def run_study(
    track_name: str = "windsor_f463",
    vehicle: str = "understeer",
    profiles=drv.HUMAN_PROFILES,
    steps: int = 20,
    robust_steps: int = 20,
    grid: int = 9,
    lr: float = 0.1,
    lr_final: float = 0.02,
    progress: bool = True,
    track=None,
    config=None,
) -> dict:
    """Run the whole study (module docstring); returns a JSON-ready dict.

    Args:
        track_name: shipped track name or CSV path.
        vehicle: preset name of the base car (its levers are every optimisation's start).
        profiles: the driver profiles.
        steps: Adam steps per profile (all profiles in one batch).
        robust_steps: Adam steps of the robust setup.
        grid: roll shares of the brute-force check.
        lr, lr_final: learning rate (logit units), falling by a half cosine.
        progress: messages and tqdm progress bars on stderr.
        track: a processed track instead of loading ``track_name`` (tests).
        config: lap settings (default :data:`STUDY_CONFIG`).
    """
    t_all = time.perf_counter()
    if track is None:
        track, raw = track_io.load_track(track_name)
        name = raw.name
    else:
        name = str(track_name)
    car = presets.get_preset(vehicle)
    limits = sp.SpeedProfileParams()
    study = Study(track, car, limits, profiles, config or STUDY_CONFIG)
    _say(f"{name}: {len(profiles)} profiles x {study.moving.size} parameters", progress)
    hist, best = study.optimise_profiles(steps, lr, lr_final, progress)
    missing = [p for p, b in zip(profiles, best, strict=True) if b is None]
    if missing:
        raise RuntimeError(f"no valid lap found for profile(s) {missing}")
    opt_gains = np.array([[b["params"][n] for n in GAINS] for b in best])
    # brute force over the roll share around each optimum
    i_share = LEVERS.index("roll_front_share")
    lo, hi = study.moving.lo[i_share], study.moving.hi[i_share]
    shares = np.linspace(lo, hi, grid)
    # the brute-force grid and the cross costs (own, base, robust setups) as one batch size
    batch = max(len(profiles) * grid, len(profiles) * (len(profiles) + 2))
    rows = []
    for i, b in enumerate(best):
        for s in shares:
            lev = dict(b["params"], roll_front_share=float(s))
            rows.append(study.full_vector(lev, b["params"], i))
    bf = study.laps(rows, size=batch)
    brute = {}
    for i, p in enumerate(profiles):
        mine = bf[i * grid : (i + 1) * grid]
        ok = [j for j, r in enumerate(mine) if r["valid"]]
        j_best = min(ok, key=lambda j: mine[j]["cost"]) if ok else None
        brute[p] = {
            "shares": [float(s) for s in shares],
            "laps": mine,
            "best_share": None if j_best is None else float(shares[j_best]),
            "optimiser_share": best[i]["params"]["roll_front_share"],
            "within_one_step": j_best is not None
            and abs(float(shares[j_best]) - best[i]["params"]["roll_front_share"])
            <= (hi - lo) / (grid - 1) + 1e-9,
        }
    # robust setup
    r_hist, r_best = study.optimise_robust(opt_gains, robust_steps, lr, lr_final, progress)
    # cross costs: row = setup, column = driver (with its own optimal gains)
    setups = {p: best[i]["params"] for i, p in enumerate(profiles)}
    setups["base"] = study.moving.floats(study.x0[0, : study.moving.size])
    if r_best is not None:
        setups["robust"] = r_best["params"]
    xs, keys = [], []
    for s_name, lev in setups.items():
        for i, p in enumerate(profiles):
            xs.append(study.full_vector(lev, best[i]["params"], i))
            keys.append((s_name, p))
    laps = study.laps(xs, size=batch)
    cross = {s: {} for s in setups}
    for (s_name, p), lap in zip(keys, laps, strict=True):
        cross[s_name][p] = lap
    return {
        "track": name,
        "vehicle": vehicle,
        "profiles": list(profiles),
        "levers": list(LEVERS),
        "gains": list(GAINS),
        "bounds": {
            n: [lo_, hi_]
            for n, lo_, hi_ in zip(
                study.moving.names, study.moving.lo, study.moving.hi, strict=True
            )
        },
        "fixed": {
            p: dict(zip(FIXED, map(float, study.fixed[i]), strict=True))
            for i, p in enumerate(profiles)
        },
        "settings": {
            "steps": steps,
            "robust_steps": robust_steps,
            "grid": grid,
            "lr": lr,
            "lr_final": lr_final,
        },
        "best": dict(zip(profiles, best, strict=True)),
        "history": dict(zip(profiles, hist, strict=True)),
        "brute_force": brute,
        "robust": {"best": r_best, "history": r_hist},
        "cross": cross,
        "wall_s": round(time.perf_counter() - t_all, 1),
    }


def summary_tables(result: dict) -> str:
    """Markdown: the optimum per profile, and the cross costs (setup rows, driver columns)."""
    profiles = result["profiles"]
    names = result["levers"] + result["gains"]

    def fmt(n, v):  # compliance steer shown in deg/kN, as the TOML files give it
        return f"{v * 180.0 / math.pi * 1000.0:.3g}" if n.startswith("compliance") else f"{v:.4g}"

    labels = [n + " [deg/kN]" if n.startswith("compliance") else n for n in names]
    head = "| profile | " + " | ".join(labels) + " | lap [s] | RMS off [m] | cost | grid share |"
    lines = [head, "|" + "---|" * (len(names) + 5)]
    for p in profiles:
        b = result["best"][p]
        bf = result["brute_force"][p]
        lines.append(
            f"| {p} | "
            + " | ".join(fmt(n, b["params"][n]) for n in names)
            + f" | {b['lap_time_s']:.3f} | {b['rms_offset_m']:.3f} | {b['cost']:.3f} | "
            + f"{bf['best_share'] if bf['best_share'] is None else round(bf['best_share'], 3)} |"
        )
    rb = result["robust"]["best"]
    if rb is not None:
        lines.append(
            "| robust (levers) | "
            + " | ".join(fmt(n, rb["params"][n]) for n in result["levers"])
            + f" | own | own | own | - | - | {rb['mean_cost']:.3f} (mean) | - |"
        )
    lines += [
        "",
        "Cost (lap time + 10 s/m RMS offset + penalty) of each driver (columns) on each "
        "setup (rows), each driver with its own optimal gains; * = lap not valid:",
        "",
    ]
    lines.append("| setup \\ driver | " + " | ".join(profiles) + " |")
    lines.append("|" + "---|" * (len(profiles) + 1))
    for s_name, row in result["cross"].items():
        cells = []
        for p in profiles:
            lap = row[p]
            cells.append(
                f"{lap['cost']:.3f} ({lap['lap_time_s']:.2f} s){'' if lap['valid'] else '*'}"
            )
        lines.append(f"| {s_name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
