"""The thesis's experiments (docs/driver.md, "The thesis's four cases"): understeer and
oversteer setups driven by drivers of internal-model multipliers 1.0, 1.25 and 1.5 on the
thesis course.

The drivers are the profiles ``thesis-1.0``, ``thesis-1.25``, ``thesis-1.5``
(:data:`diffveh.driving.driver.PROFILES`): the thesis's own lateral law (eq. 3.10) with its believed
mass times the multiplier, no delay. ``law`` replaces the law (e.g. ``"heilmeier"`` for the
form used before, whose correction barely sees the multiplier).

* Case 1: understeer setup, multipliers 1.0, 1.25, 1.5.
* Case 2: oversteer setup, the same multipliers.
* Case 3: understeer vs oversteer at multiplier 1.0.
* Case 4: understeer vs oversteer at multiplier 1.5.

:func:`run_cases` simulates the six laps (one compilation: only parameter values differ),
:func:`case_table` summarises them, :func:`case_figures` draws one figure per signal and case
like the thesis's figures 5.1-5.22.

Example:
    >>> results = run_cases()
    >>> rows = case_table(results)
"""

from __future__ import annotations

import numpy as np

from diffveh.driving import driver
from diffveh.driving import speed_profile as sp
from diffveh.io import presets, track_io
from diffveh.sim import engine, simulate

SETUPS = ("understeer", "oversteer")
MULTIPLIERS = (1.0, 1.25, 1.5)
CASES = {
    1: [("understeer", m) for m in MULTIPLIERS],
    2: [("oversteer", m) for m in MULTIPLIERS],
    3: [("understeer", 1.0), ("oversteer", 1.0)],
    4: [("understeer", 1.5), ("oversteer", 1.5)],
}


#: The thesis's profile of each multiplier.
PROFILE_OF = {1.0: "thesis-1.0", 1.25: "thesis-1.25", 1.5: "thesis-1.5"}


def run_cases(
    track_name: str = "windsor_f463",
    limits: sp.SpeedProfileParams | None = None,
    config: simulate.SimConfig | None = None,
    law: str | None = None,
    **gains,
):
    """Simulate every (setup, multiplier) pair; returns ``(results, track)``.

    ``results`` maps ``(setup, multiplier)`` to a :class:`~diffveh.sim.simulate.LapResult`.
    ``law`` and ``gains`` replace the thesis profiles' (default: the thesis law and its
    tuned gains, :data:`diffveh.driving.driver.DEFAULT_GAINS`).
    """
    limits = sp.SpeedProfileParams() if limits is None else limits
    config = simulate.SimConfig(dt=2e-3, method="euler") if config is None else config
    track, _ = track_io.load_track(track_name)
    results = {}
    for setup in SETUPS:
        car = presets.get_preset(setup)
        for mult in MULTIPLIERS:
            drv = driver.make_driver(car, profile=PROFILE_OF[mult], law=law, **gains)
            results[(setup, mult)] = engine.simulate_lap(car, drv, track, limits, config)
    return results, track


def case_table(results) -> list[dict]:
    """One row per (setup, multiplier): lap time, RMS/peak offset, peak steer, peak lateral
    acceleration, peak tyre utilisation, completion and off-track flags."""
    rows = []
    for (setup, mult), res in results.items():
        act = np.asarray(res.history.active)
        rows.append(
            {
                "setup": setup,
                "multiplier": mult,
                "lap_time_s": round(float(res.summary.lap_time), 3),
                "rms_offset_m": round(float(res.summary.rms_offset), 4),
                "max_abs_offset_m": round(float(res.summary.max_abs_offset), 4),
                "max_abs_steer_deg": round(
                    float(np.degrees(np.max(np.abs(np.asarray(res.history.steer)[act])))), 3
                ),
                "max_lateral_acceleration_mps2": round(
                    float(res.summary.max_lateral_acceleration), 3
                ),
                "max_tyre_utilisation": round(float(res.summary.max_utilisation), 4),
                "completed": bool(res.summary.completed),
                "off_track": bool(res.summary.off_track),
            }
        )
    return rows


def markdown_table(rows: list[dict]) -> str:
    """The case table as Markdown."""
    keys = list(rows[0])
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(str(r[k]) for k in keys) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def case_figures(results):
    """Yield ``(file_stem, figure)`` for each case and signal (thesis figs. 5.1-5.22)."""
    from diffveh.plot import lap as plot_lap

    for case, members in CASES.items():
        for name, label, scale in plot_lap.SIGNALS:
            subset = {f"{s}, multiplier {m:g}": results[(s, m)] for s, m in members}
            title = f"Case {case}: {label.split(' [')[0]}"
            yield (
                f"case{case}_{name}",
                plot_lap.comparison_figure(subset, name, label, scale, title),
            )
