# ---
# jupyter:
#   jupytext:
#     cell_metadata_filter: -all
#     formats: ipynb,py:percent
#     notebook_metadata_filter: -jupytext.text_representation.jupytext_version
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # The thesis's four cases: setup against driver skill
#
# S. Zhang's thesis (2020, ch. 5) drives an understeer and an oversteer setup of the same car
# around the Windsor course with drivers whose *internal model* of the car is more or less
# accurate, and compares six signals over the lap:
#
# | case | setups | internal-model multipliers |
# |---|---|---|
# | 1 | understeer | 1.0, 1.25, 1.5 |
# | 2 | oversteer | 1.0, 1.25, 1.5 |
# | 3 | understeer vs oversteer | 1.0 |
# | 4 | understeer vs oversteer | 1.5 |
#
# The setups differ only in the front share of the total roll stiffness (0.75 and 0.28). The
# drivers are the profiles `thesis-1.0`, `thesis-1.25`, `thesis-1.5`: the thesis's own lateral
# law (eq. 3.10, in ISO signs),
# `delta = L kappa_t - K_us,int (2 xi omega u tan(dpsi) + omega^2 d) + K_p (kappa_t - r / u)`,
# with `K_us,int = (m_int / L)(b / C_f - a / C_r) + roll steer` (thesis eq. 3.3) and the
# believed mass `m_int = multiplier * m`. The path correction passes through the internal
# understeer gradient alone, so a driver with multiplier 1.5 corrects an offset 1.5 times
# harder: this is how skill acts in the thesis. The gains are the law's, tuned the thesis's way
# (`studies/tune_driver.py`, docs/driver.md: xi 1.5, omega 5 rad/s, K_p 0); within the thesis's
# own gain range (xi 0.3-0.5, omega 1.6-2.0) the car leaves the 7 m wide course, see
# docs/driver.md for why. The last section repeats the cases with Heilmeier's form of the law
# (the form used before).
#
# The signals are those of the thesis's figures 5.1-5.22: lateral offset, steer angle, lateral
# velocity, lateral acceleration, yaw rate and tyre utilisation. `studies.thesis` runs the
# six laps (one compilation; only parameter values differ) and draws one figure per signal and
# case (24 figures); a representative subset is shown here.
#
# Every number quoted in the text comes from a code cell's output. `DIFFVEH_NB_QUICK=1` (the
# default, what CI runs) selects the quick settings, `DIFFVEH_NB_QUICK=0` the full ones
# ([README](README.md)).

# %%
# %matplotlib inline
import time

import jax
import numpy as np
from IPython.display import Markdown, display

from diffveh.driving import driver
from diffveh.io import presets
from diffveh.model import bicycle
from diffveh.plot import lap as plot_lap
from diffveh.sim import simulate
from studies import notebook_setup
from studies import thesis as experiments
from studies.thesis import markdown_table

# the XLA flag, float64, 72 dpi figures; DIFFVEH_NB_QUICK: "1" (default, CI) quick, "0" full
QUICK = notebook_setup.configure()
print("quick settings" if QUICK else "full settings")

# %% [markdown]
# ## The six laps
#
# Explicit Euler at 2 ms (the command line's default) with the quick settings, RK4 at 1 ms
# with the full ones; default speed-profile limits (a_lat 7, brake 7, drive 3 m/s^2).

# %%
config = (
    simulate.SimConfig(dt=2e-3, method="euler")
    if QUICK
    else simulate.SimConfig(dt=1e-3, method="rk4")
)
t0 = time.perf_counter()
results, trk = experiments.run_cases(track_name="windsor_f463", config=config)
jax.block_until_ready(results)
wall = time.perf_counter() - t0
print(f"{len(results)} laps of {float(trk.length):.0f} m in {wall:.1f} s (with compilation)")
display(Markdown(markdown_table(experiments.case_table(results))))

# %% [markdown]
# ## What the drivers believe
#
# The understeer gradient of the linear model at static load, and the one each driver's internal
# model uses. The linear model takes the axle cornering stiffnesses at static load, which do not
# depend on the roll-stiffness distribution, so both setups have the same true `K_us` and the
# same internal models: the feedforward cannot tell the setups apart, only the feedback can.

# %%
rows = []
k_int = {}  # multiplier -> K_us,int [deg/g]
for setup in experiments.SETUPS:
    car = presets.get_preset(setup)
    for m in experiments.MULTIPLIERS:
        d = driver.make_driver(car, profile=experiments.PROFILE_OF[m])
        im = driver.internal_model(car, m)
        k_int[m] = float(im.understeer_gradient()) * bicycle.RAD_PER_MPS2_TO_DEG_PER_G
        rows.append(
            {
                "setup": setup,
                "multiplier": m,
                "law": d.law,
                "xi / omega / K_p": f"{float(d.xi):g} / {float(d.omega):g} / {float(d.kp):g}",
                "believed mass [kg]": round(float(im.mass), 1),
                "K_us true [deg/g]": round(float(bicycle.understeer_gradient_deg_per_g(car)), 4),
                "K_us,int [deg/g]": round(k_int[m], 4),
            }
        )
display(Markdown(markdown_table(rows)))

# %% [markdown]
# ## Comparison figures
#
# Lateral offset and steer angle for every case (the thesis's main comparison), then the yaw
# rate of case 3 and the tyre utilisation of case 4. `case_figures` yields all 24; the others
# are dropped unseen (`python studies/thesis_cases.py` writes them all to files).

# %%
SHOWN = {f"case{c}_{sig}" for c in (1, 2, 3, 4) for sig in ("offset", "steer")}
SHOWN |= {"case3_yaw_rate", "case4_utilisation"}
stems = []
for stem, fig in experiments.case_figures(results):  # one figure at a time
    stems.append(stem)
    if stem in SHOWN:
        display(fig)
print(f"{len(stems)} figures drawn, {len(SHOWN)} shown")

# %% [markdown]
# ## Where the tyres reach their limit
#
# The case table gives each lap's largest tyre utilisation (1 = the tyre at its peak). Per lap:
# the share of the records in which the most loaded tyre is above 0.95, which wheel that is
# most often, and how often the driver is on the throttle there.

# %%
WHEELS = ["FL", "FR", "RL", "RR"]
hot_stats = {}  # (setup, multiplier) -> (share above 0.95 [%], wheel, on throttle [%] or None)
for (setup, mult), r in results.items():
    act = np.asarray(r.history.active)
    util = np.asarray(r.history.utilisation)[act]
    pedal = np.asarray(r.history.pedal)[act]
    hot = util.max(axis=1) > 0.95
    counts = np.bincount(util.argmax(axis=1)[hot], minlength=4)
    hot_stats[(setup, mult)] = (
        100 * float(hot.mean()),
        WHEELS[int(counts.argmax())] if hot.any() else None,
        100 * float(np.mean(pedal[hot] > 0)) if hot.any() else None,
    )
rows = [
    {
        "setup": setup,
        "multiplier": mult,
        "records above 0.95 [%]": round(share, 2),
        "wheel most often": wheel or "-",
        "on throttle there [%]": "-" if throttle is None else round(throttle, 1),
    }
    for (setup, mult), (share, wheel, throttle) in hot_stats.items()
]
display(Markdown(markdown_table(rows)))

# %% [markdown]
# ## How large are the differences?
#
# For each pair of laps in a case: the largest and the RMS difference of the lateral offset and
# of the steer angle, interpolated onto a common distance grid, and the lap-time difference.

# %%
grid = np.linspace(0.0, float(trk.length) - 1.0, 5000)


def on_grid(res, name, scale=1.0):
    s, v = plot_lap.signal(res, name)
    return np.interp(grid, s, v * scale)


rows = []
for case, members in experiments.CASES.items():
    ref = members[0]
    for other in members[1:]:
        a, b = results[ref], results[other]
        d_off = on_grid(b, "offset") - on_grid(a, "offset")
        d_steer = on_grid(b, "steer", 180 / np.pi) - on_grid(a, "steer", 180 / np.pi)
        rows.append(
            {
                "case": case,
                "lap": f"{other[0]} {other[1]:g}",
                "against": f"{ref[0]} {ref[1]:g}",
                "max |d offset| [m]": round(float(np.max(np.abs(d_off))), 4),
                "RMS d offset [m]": round(float(np.sqrt(np.mean(d_off**2))), 4),
                "max |d steer| [deg]": round(float(np.max(np.abs(d_steer))), 3),
                "RMS d steer [deg]": round(float(np.sqrt(np.mean(d_steer**2))), 3),
                "d lap time [s]": round(float(b.summary.lap_time - a.summary.lap_time), 4),
            }
        )
diffs = rows
display(Markdown(markdown_table(rows)))

# %% [markdown]
# ## The same cases with Heilmeier's form of the law
#
# Heilmeier et al.'s law passes the correction through `L + K_us u^2 + K_p` rather than
# `K_us` alone (docs/driver.md), with its own gains (printed below). The spread of each figure
# over the three multipliers, per setup and law:

# %%
heil, _ = experiments.run_cases(track_name="windsor_f463", config=config, law="heilmeier")
d_heil = driver.make_driver(presets.get_preset("understeer"), profile="thesis-1.0", law="heilmeier")
print(
    f"Heilmeier's law: xi {float(d_heil.xi):g}, omega {float(d_heil.omega):g} rad/s, "
    f"K_p {float(d_heil.kp):g}"
)
spread = {}  # (law, setup) -> lap times, RMS offsets, peak offsets over the multipliers
rows = []
for law, res_law in (("thesis", results), ("heilmeier", heil)):
    for setup in experiments.SETUPS:
        laps = [res_law[(setup, m)] for m in experiments.MULTIPLIERS]
        lt = [float(r.summary.lap_time) for r in laps]
        rms = [float(r.summary.rms_offset) for r in laps]
        peak = [float(r.summary.max_abs_offset) for r in laps]
        on_track = all(
            bool(r.summary.completed) and not bool(r.summary.off_track) and not bool(r.summary.spun)
            for r in laps
        )
        spread[(law, setup)] = (lt, rms, peak, on_track)
        rows.append(
            {
                "law": law,
                "setup": setup,
                "lap time 1.0 / 1.5 [s]": f"{lt[0]:.3f} / {lt[2]:.3f}",
                "RMS offset 1.0 / 1.25 / 1.5 [m]": " / ".join(f"{v:.3f}" for v in rms),
                "peak offset 1.0 / 1.5 [m]": f"{peak[0]:.3f} / {peak[2]:.3f}",
                "RMS change 1.0 -> 1.5 [%]": round(100 * (rms[2] / rms[0] - 1), 1),
                "all on track": on_track,
            }
        )
display(Markdown(markdown_table(rows)))

# %% [markdown]
# ## What the numbers say
#
# Rendered from the results above.

# %%
US, OS = experiments.SETUPS
M0, M1 = experiments.MULTIPLIERS[0], experiments.MULTIPLIERS[-1]
lap_t = {key: float(r.summary.lap_time) for key, r in results.items()}
d_setup_ms = [
    1e3 * abs(lap_t[(US, m)] - lap_t[(OS, m)]) for m in experiments.MULTIPLIERS
]  # setup effect at each multiplier
skill = [r for r in diffs if r["case"] in (1, 2)]  # another multiplier, same setup
setup_rows = {r["against"].split()[-1]: r for r in diffs if r["case"] in (3, 4)}
max_skill = max(r["max |d offset| [m]"] for r in skill)
max_setup = max(r["max |d offset| [m]"] for r in setup_rows.values())
rms_skill = max(r["RMS d offset [m]"] for r in skill)
steer_skill = max(r["max |d steer| [deg]"] for r in skill)
all_on = all(spread[("thesis", s)][3] for s in experiments.SETUPS)


def rms_change(law, setup):
    rms = spread[(law, setup)][1]
    return 100 * (1 - rms[-1] / rms[0]), rms[0], rms[-1]


def lap_gain_ms(law, setup):
    lt = spread[(law, setup)][0]
    return 1e3 * (lt[0] - lt[-1])


def falls(a, b, unit):
    """'falls by 3 and 2 %' for the decreases a and b (negative: an increase)."""
    if a >= 0 and b >= 0:
        return f"falls by {a:.0f} and {b:.0f} {unit}"
    if a < 0 and b < 0:
        return f"rises by {-a:.0f} and {-b:.0f} {unit}"
    return f"changes by {-a:+.0f} and {-b:+.0f} {unit}"


(ch_us, a_us, b_us), (ch_os, a_os, b_os) = rms_change("thesis", US), rms_change("thesis", OS)
(h_us, _, _), (h_os, _, _) = rms_change("heilmeier", US), rms_change("heilmeier", OS)
os_hot = [hot_stats[(OS, m)] for m in experiments.MULTIPLIERS]
us_hot = [hot_stats[(US, m)] for m in experiments.MULTIPLIERS]
os_wheels = {w for _, w, _ in os_hot if w}
os_throttle = [t for _, _, t in os_hot if t is not None]
a_lat = 7.0  # the profile's lateral limit [m/s^2]
lines = [
    f"* With the thesis's law (eq. 3.10) and its tuned gains ({config.method}, "
    f"{config.dt * 1e3:g} ms), "
    + ("all six laps complete on track" if all_on else "not every lap completes on track")
    + f". The understeer setup laps in {min(lap_t[(US, m)] for m in experiments.MULTIPLIERS):.3f}"
    f"-{max(lap_t[(US, m)] for m in experiments.MULTIPLIERS):.3f} s, the oversteer setup in "
    f"{min(lap_t[(OS, m)] for m in experiments.MULTIPLIERS):.3f}-"
    f"{max(lap_t[(OS, m)] for m in experiments.MULTIPLIERS):.3f} s: at each multiplier the two "
    f"setups differ by {min(d_setup_ms):.0f}-{max(d_setup_ms):.0f} ms.",
    "* "
    + (
        "The driver's skill matters more than the setup here. "
        if max_skill > max_setup
        else "The setup matters more than the driver's skill here. "
    )
    + f"From multiplier {M0:g} to {M1:g} the RMS offset {falls(ch_us, ch_os, '%')} "
    f"(understeer {a_us:.3f} to {b_us:.3f} m, oversteer {a_os:.3f} to {b_os:.3f} m), "
    f"the path moves by up to {max_skill:.2f} m (RMS up to {100 * rms_skill:.1f} cm), the steer "
    f"by up to {steer_skill:.1f} deg, and the lap time "
    f"{falls(lap_gain_ms('thesis', US), lap_gain_ms('thesis', OS), 'ms')} (understeer, "
    "oversteer). Understeer against oversteer at the same "
    f"multiplier moves the path by at most {max_setup:.2f} m (RMS "
    + " and ".join(f"{100 * r['RMS d offset [m]']:.1f}" for r in setup_rows.values())
    + " cm at multipliers "
    + " and ".join(setup_rows)
    + ").",
    "* Why: in the thesis's law the path correction passes through the internal understeer "
    "gradient alone, `K_us,int omega^2` per metre of offset, and the multiplier scales it ("
    + ", ".join(f"{k_int[m]:.4f}" for m in experiments.MULTIPLIERS)
    + " deg/g): the driver who believes the car heavier corrects harder. With Heilmeier's form "
    "(last table) the correction passes through `L + K_us,int u^2 + K_p`, and the same change "
    f"of multiplier changes the RMS offset by {-h_us:+.1f} % and {-h_os:+.1f} % and the lap time "
    f"by {-lap_gain_ms('heilmeier', US):+.0f} and {-lap_gain_ms('heilmeier', OS):+.0f} ms.",
    "* The understeer car's most loaded tyre is above 0.95 utilisation in "
    + " / ".join(f"{share:.2f}" for share, _, _ in us_hot)
    + f" % of the records (multipliers {', '.join(f'{m:g}' for m in experiments.MULTIPLIERS)}), "
    "the oversteer car's in "
    + " / ".join(f"{share:.2f}" for share, _, _ in os_hot)
    + " %"
    + (
        f", almost always the {'/'.join(sorted(os_wheels))} wheel, with the driver on the "
        f"throttle in {min(os_throttle):.0f}-{max(os_throttle):.0f} % of those records"
        if os_throttle
        else ""
    )
    + (
        ": with more of the load transfer at the rear, the rear tyres run out of grip first "
        "when they also drive."
        if os_wheels and os_wheels <= {"RL", "RR"} and min(os_throttle) > 50
        else "."
    ),
    "* Within the thesis's own gain range (omega 1.6-2.0 rad/s) the standing offset of the "
    f"thesis's law in a steady turn, `a_y / omega^2`, is {a_lat / 2.0**2:.1f}-"
    f"{a_lat / 1.6**2:.1f} m at {a_lat:g} m/s^2, a large part of the "
    f"{float(np.min(trk.w_left)):.1f} m half width before any transient: the cars leave the "
    "course there (docs/driver.md).",
]
display(Markdown("\n".join(lines)))

# %% [markdown]
# Next: [04_gradients](04_gradients.ipynb) differentiates a lap with respect to the car's and
# the driver's parameters.
