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
# # Gradients of a whole lap
#
# Because every step of the lap is a smooth `jax.numpy` function and the lap is a fixed-length
# `lax.scan`, a lap's cost is differentiable in every parameter of the car, the driver and the
# speed profile. This notebook computes the gradient of two costs of one lap by reverse-mode
# automatic differentiation and checks it against central finite differences:
#
# * the lap time `T` (the finish-line crossing interpolated within its step), and
# * the optimiser's default objective (`diffveh.sim.costs.objective` with `CostWeights()`):
#   `J = T + 10 s/m * RMS(n) + 1000 1/m^2 * P`, with `RMS(n)` the root mean square of the lateral
#   offset over the lap and `P = integral (tau softplus(excess / tau))^2 dt` (`tau` = 0.05 m) the
#   smooth track-limit penalty (~0 on track).
#
# The five parameters the optimiser may move (docs/optimisation.md): the front share of the
# total roll stiffness (`balance.with_roll_front_share`: the anti-roll bars change, the total
# stays fixed), the driver gains `xi` (damping of the desired offset decay), `omega` (its
# natural frequency) and `K_p` (curvature feedback), and the lateral limit `a_lat_max` of the
# reference speed profile.
#
# **Reverse mode**: `jax.jacrev` of `p -> (J, T)` runs the lap forward once and then backward;
# `jax.checkpoint` on each step (on by default in `SimConfig`) stores one carry per step and
# recomputes the step in the backward pass, which keeps the memory small at the price of
# recomputation (its cost in forward laps is measured below).
# **Central differences**: `dJ/dp_i ~ (J(p + h e_i) - J(p - h e_i)) / (2 h)` with
# `h = 1e-4 |p_i|`; the truncation error is `O(h^2)`, the rounding error about
# `eps |J| / h` (`eps` = 2.2e-16 in float64), both far below the gradients here. Two laps per
# parameter.
#
# Why the lap is smooth enough for either: fixed time steps, the pose integrated in track
# coordinates (no nearest-point search), the smooth (softmax) gear choice (`smooth_gear=True`),
# smooth limits in the tyre, driver and speed profile, and a C1 engine map, clutch and rev
# limiter (`diffveh.model.powertrain`), and offset statistics weighted by the time each step
# spends before the finish line (the finish-crossing step counts with its fraction), so that the
# RMS offset is continuous in the lap time too (see the section on `a_lat_max` below).
#
# Every number quoted in the text comes from a code cell's output. `DIFFVEH_NB_QUICK=1` (the
# default, what CI runs) selects the quick settings, `DIFFVEH_NB_QUICK=0` the full ones
# ([README](README.md)).

# %%
# %matplotlib inline
import time

import jax
import jax.numpy as jnp
import numpy as np
from IPython.display import Markdown, display

from diffveh.driving import driver
from diffveh.driving import speed_profile as sp
from diffveh.io import presets, track_io
from diffveh.model import balance
from diffveh.plot import subplots
from diffveh.sim import costs, simulate
from studies import notebook_setup
from studies.thesis import markdown_table

# the XLA flag, float64, 72 dpi figures; DIFFVEH_NB_QUICK: "1" (default, CI) quick, "0" full
QUICK = notebook_setup.configure()
print("quick settings" if QUICK else "full settings")

# %% [markdown]
# ## The lap as a function of five parameters
#
# Norisring (the shortest shipped circuit) with the quick settings, the thesis course with the
# full ones; the default car and driver; the settings of the gradient runs: explicit Euler at
# 2 ms, smooth gear choice, one record every 50 steps.

# %%
TRACK = "Norisring" if QUICK else "windsor_f463"
trk, _ = track_io.load_track(TRACK)
car = presets.get_preset("default")
limits = sp.SpeedProfileParams()
config = simulate.SimConfig(dt=2e-3, method="euler", smooth_gear=True, record_every=50)
n_steps = simulate.n_steps_for(trk, config, limits)
lap = simulate.lap_function(trk, config, n_steps)
print(f"{TRACK}: {float(trk.length):.0f} m, {n_steps} steps of {config.dt * 1e3:g} ms")

NAMES = ["roll_front_share", "xi", "omega", "kp", "a_lat_max"]
UNITS = ["-", "-", "rad/s", "rad m", "m/s^2"]
p0 = jnp.array([float(balance.roll_front_share(car)), 0.8, 4.0, 4.0, float(limits.a_lat_max)])


def lap_costs(p):
    """(J, T) of the lap at parameters p = (share, xi, omega, kp, a_lat_max)."""
    c = balance.with_roll_front_share(car, p[0])
    d = driver.make_driver(c, xi=p[1], omega=p[2], kp=p[3])
    lim = sp.SpeedProfileParams(a_lat_max=p[4])
    res = lap(c, d, lim)
    return jnp.stack([costs.objective(res, costs.CostWeights()), res.summary.lap_time])


forward = jax.jit(lap_costs)
t0 = time.perf_counter()
jt0 = np.asarray(jax.block_until_ready(forward(p0)))
t_compile = time.perf_counter() - t0
t0 = time.perf_counter()
jax.block_until_ready(forward(p0))
t_forward = time.perf_counter() - t0
print(f"J = {jt0[0]:.4f} s, T = {jt0[1]:.4f} s")
print(f"forward lap: first call {t_compile:.1f} s (with compilation), then {t_forward:.2f} s")

# %% [markdown]
# ## Reverse mode

# %%
jacobian = jax.jit(jax.jacrev(lap_costs))
t0 = time.perf_counter()
jac = np.asarray(jax.block_until_ready(jacobian(p0)))
t_jac_compile = time.perf_counter() - t0
t0 = time.perf_counter()
jax.block_until_ready(jacobian(p0))
t_jac = time.perf_counter() - t0
print(f"reverse-mode Jacobian (2 costs x 5 parameters): first call {t_jac_compile:.1f} s,")
print(f"then {t_jac:.2f} s")
print(f"= {t_jac / t_forward:.1f} forward laps")

# %% [markdown]
# ## Central finite differences

# %%
REL_STEP = 1e-4
fd = np.zeros((2, len(NAMES)))
t0 = time.perf_counter()
for i in range(len(NAMES)):
    h = REL_STEP * abs(float(p0[i]))
    e = jnp.zeros(len(NAMES)).at[i].set(h)
    fd[:, i] = (np.asarray(forward(p0 + e)) - np.asarray(forward(p0 - e))) / (2 * h)
print(f"{2 * len(NAMES)} laps in {time.perf_counter() - t0:.1f} s")


def rel(a, b):
    return abs(a - b) / max(abs(a), abs(b), 1e-300)


rel_diff = np.array([[rel(jac[k, i], fd[k, i]) for i in range(len(NAMES))] for k in (0, 1)])
rows = []
for i, (n, u) in enumerate(zip(NAMES, UNITS, strict=True)):
    rows.append(
        {
            "parameter": f"{n} [{u}]",
            "value": round(float(p0[i]), 4),
            "dJ/dp AD": f"{jac[0, i]:.6g}",
            "dJ/dp FD": f"{fd[0, i]:.6g}",
            "rel. diff J": f"{rel_diff[0, i]:.1e}",
            "dT/dp AD": f"{jac[1, i]:.6g}",
            "dT/dp FD": f"{fd[1, i]:.6g}",
            "rel. diff T": f"{rel_diff[1, i]:.1e}",
        }
    )
display(Markdown(markdown_table(rows)))

# %% [markdown]
# ## `a_lat_max` at four step sizes
#
# The lateral limit of the speed profile moves the whole speed history of the lap, and with it
# the lap time, so a central difference's `+-h` can move the finish across several 2 ms steps.
# The objective stays continuous there: the RMS offset weights each step by its time before the
# finish line, the finish-crossing step with its fraction. Below: the central differences of
# both costs at four step sizes beside the reverse-mode values, and how far each step moves the
# lap time.

# %%
a0 = float(p0[4])
fd_a = {}
t0 = time.perf_counter()
for rel_h in (1e-3, 1e-4, 1e-5, 1e-6):
    e = jnp.zeros(len(NAMES)).at[4].set(rel_h * a0)
    fd_a[rel_h] = (np.asarray(forward(p0 + e)) - np.asarray(forward(p0 - e))) / (2 * rel_h * a0)
print(f"{2 * len(fd_a)} laps in {time.perf_counter() - t0:.0f} s")
rows = []
for k, label in enumerate(["objective J", "lap time T"]):
    row = {"d/d a_lat_max": label, "AD (jacrev)": f"{jac[k, 4]:.6g}"}
    for rel_h, d in fd_a.items():
        row[f"FD h = {rel_h:g} a"] = f"{d[k]:.6g}"
    rows.append(row)
row = {"d/d a_lat_max": "lap-time shift +-h dT/da [ms]", "AD (jacrev)": ""}
for rel_h in fd_a:
    row[f"FD h = {rel_h:g} a"] = f"{1e3 * abs(jac[1, 4]) * rel_h * a0:.3g}"
rows.append(row)
display(Markdown(markdown_table(rows)))

# %% [markdown]
# ## What a 1 % change is worth
#
# The gradient times 1 % of each parameter's value: the change of the objective and of the lap
# time for a 1 % increase (a first-order estimate). Parameters of different units become
# comparable this way.

# %%
per_pct = jac * np.asarray(p0)[None, :] / 100.0
fig, ax = subplots(figsize=(9, 3.6), constrained_layout=True)
x = np.arange(len(NAMES))
ax.bar(x - 0.2, 1e3 * per_pct[0], width=0.4, label="objective J")
ax.bar(x + 0.2, 1e3 * per_pct[1], width=0.4, label="lap time T")
ax.set_xticks(x, NAMES)
ax.set_ylabel("change per +1 % of the parameter [ms]")
ax.axhline(0, color="0.4", lw=0.6)
ax.grid(alpha=0.3, axis="y")
ax.legend(fontsize=8)
display(fig)
rows = [
    {
        "parameter": n,
        "dJ per +1 % [ms]": round(1e3 * per_pct[0, i], 3),
        "dT per +1 % [ms]": round(1e3 * per_pct[1, i], 3),
    }
    for i, n in enumerate(NAMES)
]
display(Markdown(markdown_table(rows)))

# %% [markdown]
# ## The gradient is the tangent: a scan of the roll-stiffness share
#
# The objective and the lap time at a few front shares around the default, with the tangent
# lines that the reverse-mode gradient at the default share predicts.

# %%
n_scan = 5 if QUICK else 9
shares = float(p0[0]) + np.linspace(-0.04, 0.04, n_scan)
scan = np.array([np.asarray(forward(p0.at[0].set(s))) for s in shares])
fig, axes = subplots(1, 2, figsize=(11, 3.6), constrained_layout=True)
for k, (ax, label) in enumerate(zip(axes, ["objective J [s]", "lap time T [s]"], strict=True)):
    ax.plot(shares, scan[:, k], "o-", label="laps")
    ax.plot(shares, jt0[k] + jac[k, 0] * (shares - float(p0[0])), "--", label="tangent from AD")
    ax.set_xlabel("front roll-stiffness share [-]")
    ax.set_ylabel(label)
    ax.ticklabel_format(useOffset=False)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
display(fig)
for s_, (j_, t_) in zip(shares, scan, strict=True):
    print(f"share {s_:.3f}: J = {j_:.4f} s, T = {t_:.4f} s")

# %% [markdown]
# ## What the gradients say
#
# Rendered from the results above.

# %%
I_A = NAMES.index("a_lat_max")
others = [i for i in range(len(NAMES)) if i != I_A]
k_w, i_w = np.unravel_index(np.argmax(rel_diff[:, others]), (2, len(others)))
i_w = others[i_w]
COST = ["objective", "lap time"]
ms = 1e3 * per_pct  # [ms] per +1 %, (cost, parameter)
strongest = int(np.argmax(np.abs(ms[1])))
fd_j = [d[0] for d in fd_a.values()]
fd_t = [d[1] for d in fd_a.values()]
hs = list(fd_a)
err_j = [abs(v - jac[0, I_A]) for v in fd_j]
err_t = [abs(v - jac[1, I_A]) for v in fd_t]
shift_ms = [1e3 * abs(jac[1, I_A]) * h * a0 for h in hs]
i_min_j = int(np.argmin(scan[:, 0]))
t_span_ms = 1e3 * float(np.ptp(scan[:, 1]))


def change(v, what):
    """'raises the objective by 1.2 ms' from a signed change in ms."""
    return f"{'raises' if v > 0 else 'lowers'} the {what} by {abs(v):.3g} ms"


def effect(name):
    i = NAMES.index(name)
    return f"{change(ms[0, i], 'objective')} and {change(ms[1, i], 'lap time')}"


lines = [
    f"* Reverse-mode AD and central differences (h = {REL_STEP:g} of the value) agree for all "
    f"five parameters and both costs, through {n_steps} steps of the car, the jacking fixed "
    "point, the tyres, the driver and the speed profile: to "
    f"{rel_diff[:, others].max():.1e} relative or better for the four parameters other than "
    f"`a_lat_max` (worst: the {COST[k_w]} derivative of `{NAMES[i_w]}`), to "
    f"{rel_diff[0, I_A]:.1e} (objective) and {rel_diff[1, I_A]:.1e} (lap time) for "
    f"`a_lat_max`. The Jacobian of both costs (two backward passes) cost "
    f"{t_jac / t_forward:.1f} forward laps in this run, about {t_jac / t_forward / 2:.1f} per "
    f"cost (the timings vary from run to run on a shared machine); its first call, compilation "
    f"included, {t_jac_compile:.0f} s.",
    "* `a_lat_max` moves the finish by whole steps (a shift of "
    + ", ".join(f"{s:.3g}" for s in shift_ms)
    + f" ms at h = {', '.join(f'{h:g}' for h in hs)} of the value, against "
    f"{config.dt * 1e3:g} ms steps), and the objective's differences follow its gradient all the "
    "same: "
    + ", ".join(f"{v:.6g}" for v in fd_j)
    + f" against the AD value {jac[0, I_A]:.6g}. The lap time's own differences ("
    + ", ".join(f"{v:.6g}" for v in fd_t)
    + f" against {jac[1, I_A]:.6g}) lie "
    + (
        "as far from its gradient at the larger steps, so that remainder belongs to the lap "
        "time, not to a jump of the RMS offset where the finish crosses a step boundary."
        if max(err_t[:2]) >= 0.5 * max(err_j[:2])
        else "closer to its gradient than the objective's: the RMS-offset term adds to the "
        "error at the larger steps."
    ),
    f"* What the gradients say about each parameter, at the default setup on {TRACK}:",
    f"  * `a_lat_max`: +1 % ({a0 / 100:.3g} m/s^2) {effect('a_lat_max')}, "
    f"{abs(jac[1, I_A]):.2f} s of lap time per m/s^2."
    + (
        " How hard the reference profile asks is by far the strongest lever."
        if strongest == I_A and abs(ms[1, I_A]) > 10 * np.sort(np.abs(ms[1]))[-2]
        else ""
    ),
    f"  * `omega`: +1 % {effect('omega')}; `xi`: +1 % {effect('xi')}."
    + (
        " The loop gains trade precision against time: a looser loop lets the car drift "
        "towards the inside of corners, where `ds/dt = (...) / (1 - n kappa)` advances faster "
        "(a likely reason); the lap time rewards that, the RMS-offset term penalises it."
        if np.sign(ms[0, NAMES.index("omega")]) != np.sign(ms[1, NAMES.index("omega")])
        else ""
    ),
    f"  * `K_p`: +1 % {effect('kp')}.",
    f"  * The roll-stiffness share: +1 % {effect('roll_front_share')}. In the scan "
    f"({shares[0]:.2f}-{shares[-1]:.2f}) the objective is lowest at share {shares[i_min_j]:.2f} "
    f"({scan[i_min_j, 0]:.4f} s), and the lap time varies by {t_span_ms:.2g} ms over the scan "
    f"({scan[:, 1].min():.4f}-{scan[:, 1].max():.4f} s). "
    "Notebook 05 asks how the balance matters when the driver is a human with a delay.",
]
display(Markdown("\n".join(lines)))

# %% [markdown]
# Next: [05_setup_vs_skill](05_setup_vs_skill.ipynb) uses these gradients to find the best
# setup for each driver profile.
