"""Figures of an optimisation: convergence (cost, lap time, parameters per step)."""

from __future__ import annotations

import numpy as np

from diffveh.plot import subplots


def convergence_figure(results: dict):
    """Cost and lap time per step (invalid laps marked), and each parameter scaled to its box.

    Args:
        results: a results dict (:mod:`optimise.results`).
    """
    hist = results.get("history", [])
    steps = np.array([h["step"] for h in hist], dtype=float)
    cost = np.array([h["cost"] for h in hist], dtype=float)
    lap = np.array(
        [np.nan if h.get("lap_time") is None else h["lap_time"] for h in hist], dtype=float
    )
    valid = np.array(
        [
            bool(h.get("completed", True))
            and not h.get("off_track", False)
            and not h.get("spun", False)
            for h in hist
        ],
        dtype=bool,
    )
    fig, axes = subplots(3, 1, figsize=(9, 10), sharex=True, constrained_layout=True)
    ax = axes[0]
    ax.plot(steps, cost, "-o", ms=3, label="cost")
    if (~valid).any():
        ax.plot(steps[~valid], cost[~valid], "x", color="red", label="invalid lap")
    best = results.get("best")
    if best:
        ax.axhline(best["cost"], color="grey", ls="--", lw=0.8, label=f"best {best['cost']:.3f}")
    ax.set_ylabel("cost [-]")
    ax.legend(loc="best")
    ax.grid(True, alpha=0.3)
    ax = axes[1]
    ax.plot(steps, lap, "-o", ms=3, color="C1")
    ax.set_ylabel("lap time [s]")
    ax.grid(True, alpha=0.3)
    ax = axes[2]
    bounds = results.get("bounds", {})
    for name in results.get("names", []):
        vals = np.array([h["params"][name] for h in hist], dtype=float)
        lo, hi = bounds.get(name, (np.nanmin(vals), np.nanmax(vals)))
        width = (hi - lo) or 1.0
        ax.plot(steps, (vals - lo) / width, "-", label=f"{name} [{lo:.4g}, {hi:.4g}]")
    ax.set_ylim(-0.05, 1.05)
    ax.set_ylabel("parameter, scaled to its box [-]")
    ax.set_xlabel("Adam step")
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)
    title = (
        f"{results.get('track', '')}, {results.get('vehicle', '')}, "
        f"skill {results.get('driver_skill', '')}: {results.get('status', '')}"
    )
    fig.suptitle(title)
    return fig


def study_figures(result: dict):
    """(convergence, brute force) figures of a setup-versus-driver study
    (:func:`optimise.population.run_study`)."""
    fig, ax = subplots(figsize=(7, 4), constrained_layout=True)
    for p, hist in result["history"].items():
        ax.plot([h["step"] for h in hist], [h["cost"] for h in hist], "o-", ms=3, label=p)
    rh = result["robust"]["history"]
    ax.plot([h["step"] for h in rh], [h["mean_cost"] for h in rh], "k--", label="robust (mean)")
    ax.set_xlabel("Adam step")
    ax.set_ylabel("cost [s]")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(f"{result['track']}: optimisation per profile")
    conv = fig
    fig, ax = subplots(figsize=(7, 4), constrained_layout=True)
    for p, bf in result["brute_force"].items():
        costs = [lap["cost"] if lap["valid"] else float("nan") for lap in bf["laps"]]
        (line,) = ax.plot(bf["shares"], costs, "o-", label=p)
        ax.axvline(bf["optimiser_share"], color=line.get_color(), ls=":")
    ax.set_xlabel("front roll-stiffness share [-]")
    ax.set_ylabel("cost [s] (other parameters at the optimum)")
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title("brute force over the roll share (dotted: the optimiser's)")
    return conv, fig
