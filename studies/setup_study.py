"""The setup study: optimal roll-stiffness share and gains per driver skill, checked by brute force.

    python studies/setup_study.py --out runs/setup-study [--tracks windsor_f463,Norisring]
        [--skills 1.0,1.25,1.5] [--steps 30] [--lr 0.1] [--lr-final 0.02] [--grid 9]

For every track and driver skill (internal-model mass multiplier):

1. the default setup (preset ``default``: roll front share 0.55, default gains and speed
   limits) is the starting point and the baseline;
2. Adam (:mod:`optimise`) moves all seven parameters (roll_front_share, xi, omega, kp,
   a_lat_max, a_brake_max, a_drive_max) within their documented bounds to minimise
   lap time + 10 s/m RMS offset + 1000 x track-limit penalty; the best completed, on-track lap
   is kept;
3. brute force: a grid of ``--grid`` roll shares over the whole box, with every other
   parameter at that skill's optimum, runs as one batched computation (all skills of a track
   in one batch, same lap settings and step count as the optimiser); its best valid lap (by
   the same objective) must lie within one grid step of the optimiser's roll share.

Writes into the new folder ``--out``: one optimisation folder per track and skill
(results.json, convergence and lap plots), ``bruteforce-<track>.png``, ``study.json``, and
prints a Markdown table (copied into docs/optimisation.md). Sets the XLA CPU flag of
docs/performance.md (before JAX starts; :func:`diffveh.numerics.xla.configure`) and float64.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from diffveh.io.output import save_figure, write_new_json
from diffveh.numerics import xla
from diffveh.sim import batch, costs
from diffveh.sim.parameters import NAMES
from optimise.run import SetupOptimiser

xla.configure()  # before the first JAX computation


def say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def brute_force(opt: SetupOptimiser, best_by_skill: dict, n_grid: int):
    """Roll-share grid per skill around each skill's optimum, one batch for all skills."""
    space = opt.space
    i_share = space.names.index("roll_front_share")
    lo, hi = space.lo[i_share], space.hi[i_share]
    shares = np.linspace(lo, hi, n_grid)
    rows, skills = [], []
    for skill, best in best_by_skill.items():
        x = space.vector(best["params"])
        for s in shares:
            xx = x.copy()
            xx[i_share] = s
            rows.append(xx)
            skills.append(skill)
    values = np.array(rows)
    res, _, timing = batch.batched_laps(
        opt.track,
        opt.car,
        opt.driver(1.0),
        opt.limits,
        space.names,
        values,
        np.array(skills),
        opt.problem.config,
        opt.problem.n_steps,
        progress=True,
    )
    obj = np.asarray(costs.objective(res, opt.problem.weights))
    lap = np.asarray(res.summary.lap_time)
    valid = (
        np.asarray(res.summary.completed)
        & ~np.asarray(res.summary.off_track)
        & ~np.asarray(res.summary.spun)
        & ~np.asarray(res.summary.non_finite)
    )
    out = {}
    k = 0
    step = shares[1] - shares[0]
    for skill, best in best_by_skill.items():
        sl = slice(k, k + n_grid)
        k += n_grid
        o, lt, v = obj[sl], lap[sl], valid[sl]
        opt_share = best["params"]["roll_front_share"]
        if v.any():
            j = int(np.argmin(np.where(v, o, np.inf)))
            grid_best = float(shares[j])
            ok = abs(grid_best - opt_share) <= step + 1e-12
            j_lap = int(np.argmin(np.where(v, lt, np.inf)))
        else:
            j, grid_best, ok, j_lap = None, None, False, None
        out[skill] = {
            "shares": shares.tolist(),
            "cost": o.tolist(),
            "lap_time_s": lt.tolist(),
            "valid": v.tolist(),
            "grid_step": float(step),
            "grid_best_share": grid_best,
            "grid_best_cost": None if j is None else float(o[j]),
            "grid_best_lap_time_s": None if j is None else float(lt[j]),
            "grid_fastest_share": None if j_lap is None else float(shares[j_lap]),
            "grid_fastest_lap_time_s": None if j_lap is None else float(lt[j_lap]),
            "fastest_within_one_step": j_lap is not None
            and abs(float(shares[j_lap]) - opt_share) <= step + 1e-12,
            "optimiser_share": opt_share,
            "optimiser_cost": best["cost"],
            "within_one_step": bool(ok),
        }
    return out, timing


def bruteforce_row(track: str, skill: float, b: dict) -> str:
    """One Markdown row of the brute-force check."""

    def f(v, fmt):
        return "-" if v is None else format(v, fmt)

    return (
        f"| {track} | {skill:g} | {b['optimiser_share']:.3f} | {f(b['grid_best_share'], '.3f')} "
        f"| {'yes' if b['within_one_step'] else 'NO'} | {b['optimiser_cost']:.4f} | "
        f"{f(b['grid_best_cost'], '.4f')} | {f(b.get('grid_fastest_share'), '.3f')} | "
        f"{'yes' if b.get('fastest_within_one_step') else 'NO'} | "
        f"{f(b.get('grid_fastest_lap_time_s'), '.3f')} |"
    )


def brute_force_figure(track: str, bf: dict):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5), constrained_layout=True)
    for skill, r in bf.items():
        s = np.array(r["shares"])
        v = np.array(r["valid"])
        for ax, key in zip(axes, ("cost", "lap_time_s"), strict=True):
            y = np.array(r[key], dtype=float)
            (line,) = ax.plot(s, np.where(v, y, np.nan), "-o", ms=4, label=f"skill {skill:g}")
            if (~v).any() and v.any():  # invalid laps: marked at the top of the valid range
                ax.plot(
                    s[~v], np.full((~v).sum(), np.nanmax(y[v])), "x", color=line.get_color(), ms=9
                )
            if key == "cost":
                ax.plot(
                    [r["optimiser_share"]],
                    [r["optimiser_cost"]],
                    "*",
                    ms=14,
                    color=line.get_color(),
                )
    axes[0].set_ylabel("objective [-] (star: optimiser)")
    axes[1].set_ylabel("lap time [s]")
    for ax in axes:
        ax.set_xlabel("roll front share [-]")
        ax.grid(True, alpha=0.3)
        ax.legend()
    fig.suptitle(
        f"{track}: roll-share grid at each skill's optimum (x: off track / not completed, "
        "drawn at the top of the range)"
    )
    return fig


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--out", required=True, help="new output folder")
    ap.add_argument("--tracks", default="windsor_f463,Norisring")
    ap.add_argument("--skills", default="1.0,1.25,1.5")
    ap.add_argument("--names", default=",".join(NAMES))
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--lr", type=float, default=0.1)
    ap.add_argument("--lr-final", type=float, default=0.02)
    ap.add_argument("--grid", type=int, default=9)
    ap.add_argument("--grad-mode", default="forward", choices=["forward", "reverse"])
    args = ap.parse_args()
    out = Path(args.out)
    if out.exists() and any(out.iterdir()):
        raise SystemExit(f"--out {out}: exists and is not empty; choose a new folder")
    skills = [float(s) for s in args.skills.split(",")]
    names = args.names.split(",")
    t_start = time.perf_counter()
    study = {"settings": vars(args), "tracks": {}}
    for track in args.tracks.split(","):
        t_track = time.perf_counter()
        opt = SetupOptimiser.create(track, names=names, lr=args.lr, grad_mode=args.grad_mode)
        per_skill, best_by_skill = {}, {}
        for skill in skills:
            res = opt.run(
                skill=skill,
                steps=args.steps,
                out_dir=out / f"{track}-skill{skill:g}",
                lr_final=args.lr_final,
                tol=1e-5,
                patience=4,
            )
            ini, best = res["initial"], res["best"]
            if best is None:
                say(f"{track} skill {skill}: no valid lap found")
                per_skill[skill] = {"initial": ini, "best": None, "status": res["status"]}
                continue
            best_by_skill[skill] = best
            per_skill[skill] = {
                "status": res["status"],
                "steps": res["state"]["step"],
                "wall_s": res["settings"]["wall_s"],
                "initial_lap_time_s": ini["lap"]["lap_time_s"],
                "initial_cost": ini["cost"],
                "initial_on_track": not ini["lap"]["off_track"] and ini["lap"]["completed"],
                "best_step": best["step"],
                "best_lap_time_s": best["lap"]["lap_time_s"],
                "best_cost": best["cost"],
                "best_on_track": not best["lap"]["off_track"] and best["lap"]["completed"],
                "best_rms_offset_m": best["lap"]["rms_offset_m"],
                "best_max_abs_offset_m": best["lap"]["max_abs_offset_m"],
                "gain_s": round(ini["lap"]["lap_time_s"] - best["lap"]["lap_time_s"], 4),
                "best_params": best["params"],
                "initial_params": ini["params"],
            }
        bf, timing = brute_force(opt, best_by_skill, args.grid) if best_by_skill else ({}, {})
        if bf:
            save_figure(brute_force_figure(track, bf), out / f"bruteforce-{track}.png")
        study["tracks"][track] = {
            "length_m": round(float(opt.track.length), 1),
            "n_steps": opt.problem.n_steps,
            "skills": per_skill,
            "bruteforce": bf,
            "bruteforce_timing": timing,
            "wall_s": round(time.perf_counter() - t_track, 1),
        }
        say(f"{track}: done in {time.perf_counter() - t_track:.0f} s")
    study["wall_s"] = round(time.perf_counter() - t_start, 1)
    write_new_json(out / "study.json", study, exact=True)

    # Markdown tables
    print(
        "| track | skill | default lap [s] | optimised lap [s] | gain [s] | on track | "
        "roll share | xi | omega | kp | a_lat | a_brake | a_drive | steps |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for track, t in study["tracks"].items():
        for skill, r in t["skills"].items():
            if r.get("best_params") is None:
                print(f"| {track} | {skill:g} | - | - | - | no valid lap | | | | | | | | |")
                continue
            p = r["best_params"]
            print(
                f"| {track} | {skill:g} | {r['initial_lap_time_s']:.3f} | "
                f"{r['best_lap_time_s']:.3f} | {r['gain_s']:.3f} | "
                f"{'yes' if r['best_on_track'] else 'NO'} | {p.get('roll_front_share', 0):.3f} | "
                f"{p.get('xi', float('nan')):.3f} | {p.get('omega', float('nan')):.3f} | "
                f"{p.get('kp', float('nan')):.3f} | {p.get('a_lat_max', float('nan')):.2f} | "
                f"{p.get('a_brake_max', float('nan')):.2f} | "
                f"{p.get('a_drive_max', float('nan')):.2f} | {r['steps']} |"
            )
    print()
    print(
        "| track | skill | optimiser share | grid best share (objective) | within one step | "
        "optimiser cost | grid best cost | grid fastest share | within one step | "
        "grid fastest lap [s] |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for track, t in study["tracks"].items():
        for skill, b in t["bruteforce"].items():
            print(bruteforce_row(track, skill, b))
    print(f"\nwhole study: {study['wall_s']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
