"""The figure of a parameter sweep (:func:`diffveh.sim.batch.sweep` rows)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from diffveh.plot import subplots


def sweep_figure(rows: list[dict], names: Sequence[str], title: str = ""):
    """Lap time and peak offset over the grid: lines (one swept parameter, one line per
    skill), heat maps (two parameters, one row per skill), else against the grid index."""

    names = list(names)
    skills = sorted({r["driver_skill"] for r in rows})
    metrics = [("lap_time_s", "lap time [s]"), ("max_abs_offset_m", "peak |offset| [m]")]

    def val(r, k):
        v = r.get(k)
        return np.nan if v is None else float(v)

    if len(names) == 2:
        xs = sorted({r[names[0]] for r in rows})
        ys = sorted({r[names[1]] for r in rows})
        fig, axes = subplots(
            len(skills), 2, figsize=(11, 3.6 * len(skills)), squeeze=False, constrained_layout=True
        )
        for si, s in enumerate(skills):
            for mi, (key, label) in enumerate(metrics):
                z = np.full((len(ys), len(xs)), np.nan)
                bad = np.zeros_like(z, dtype=bool)
                for r in rows:
                    if r["driver_skill"] != s:
                        continue
                    ix, iy = xs.index(r[names[0]]), ys.index(r[names[1]])
                    z[iy, ix] = val(r, key)
                    bad[iy, ix] = not r.get("valid", r["completed"] and not r["off_track"])
                ax = axes[si, mi]
                im = ax.imshow(
                    z,
                    origin="lower",
                    aspect="auto",
                    extent=[xs[0], xs[-1], ys[0], ys[-1]] if len(xs) > 1 and len(ys) > 1 else None,
                    cmap="viridis",
                )
                fig.colorbar(im, ax=ax, label=label)
                if len(xs) > 1 and len(ys) > 1:
                    yy, xx = np.nonzero(bad)
                    ax.plot(
                        np.asarray(xs)[xx],
                        np.asarray(ys)[yy],
                        "rx",
                        label="invalid (off track, spun, DNF)",
                    )
                ax.set_xlabel(names[0])
                ax.set_ylabel(names[1])
                ax.set_title(f"skill {s:g}: {label}")
    else:
        fig, axes = subplots(2, 1, figsize=(9, 7), sharex=True, constrained_layout=True)
        xkey = names[0] if len(names) == 1 else ("driver_skill" if not names else "index")
        for s in skills:
            sel = [r for r in rows if r["driver_skill"] == s] if xkey != "driver_skill" else rows
            x = np.array([r[xkey] for r in sel], dtype=float)
            for ax, (key, label) in zip(axes, metrics, strict=True):
                y = np.array([val(r, key) for r in sel])
                ax.plot(x, y, "-o", ms=4, label=f"skill {s:g}" if xkey != "driver_skill" else None)
                bad = np.array(
                    [not r.get("valid", r["completed"] and not r["off_track"]) for r in sel]
                )
                if bad.any():
                    ax.plot(x[bad], y[bad], "rx", ms=9)
                ax.set_ylabel(label)
                ax.grid(True, alpha=0.3)
            if xkey == "driver_skill":
                break
        axes[-1].set_xlabel(xkey)
        if xkey != "driver_skill":
            axes[0].legend(loc="best")
    if title:
        fig.suptitle(title)
    return fig


def seeds_figure(setups: list[dict], names: Sequence[str], title: str = ""):
    """``diffveh sweep --seeds``: the probability of a valid lap and the ranking cost (mean,
    with the 90th percentile as the bar's top; :func:`diffveh.sim.costs.ranking_cost`) per
    setup (:func:`diffveh.sim.batch.seed_statistics`), against the first swept parameter (else
    the setup index), one line per skill."""
    names = list(names)
    xkey = names[0] if names else None
    skills = sorted({st["driver_skill"] for st in setups})
    fig, axes = subplots(2, 1, figsize=(9, 7), sharex=True, constrained_layout=True)
    for s in skills:
        sel = [st for st in setups if st["driver_skill"] == s]
        x = np.array([st[xkey] if xkey else i for i, st in enumerate(sel)], dtype=float)
        axes[0].plot(x, [st["p_valid"] for st in sel], "-o", ms=4, label=f"skill {s:g}")
        mean = np.array(
            [np.nan if st["rank_cost_mean"] is None else st["rank_cost_mean"] for st in sel]
        )
        p90 = np.array(
            [np.nan if st["rank_cost_p90"] is None else st["rank_cost_p90"] for st in sel]
        )
        axes[1].errorbar(x, mean, yerr=[np.zeros_like(mean), p90 - mean], fmt="-o", ms=4, capsize=3)
    axes[0].set_ylabel("P(valid lap)")
    axes[0].set_ylim(-0.05, 1.05)
    axes[1].set_ylabel("ranking cost [s]: mean, bar to p90")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[-1].set_xlabel(xkey or "setup")
    axes[0].legend(loc="best")
    if title:
        fig.suptitle(title)
    return fig
