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
# # The tyre and the car: Magic Formula curves and the steady-state circle test
#
# This notebook looks at the two pieces of physics that decide the handling balance: the tyre
# (how its force grows and saturates with slip and with load) and the whole car in a steady turn
# (how the front/rear roll-stiffness distribution moves lateral load transfer between the axles,
# and with it the understeer).
#
# **Pacejka '89 Magic Formula** (Bakker, Nyborg & Pacejka 1987; coefficient set S1 from Genta,
# *Motor Vehicle Dynamics*, p. 63; [docs/physics.md](../docs/physics.md)). In the formula's own
# units (Fz in kN, slip angle in deg, slip ratio in %, force in N):
#
# * `F = D sin(C atan(B x - E (B x - atan(B x)))) + S_v`, `x = slip + S_h`, `B = BCD / (C D)`;
# * lateral: `C = a0`, `D = (a1 Fz + a2) Fz`, `BCD = a3 sin(2 atan(Fz / a4)) (1 - a5 |gamma|)`,
#   `E = a6 Fz + a7`, `S_h = a8 gamma + a9 Fz + a10`, `S_v = a11 Fz gamma + a12 Fz + a13`;
# * longitudinal: `C = b0`, `D = (b1 Fz + b2) Fz`, `BCD = (b3 Fz^2 + b4 Fz) exp(-b5 Fz)`,
#   `E = b6 Fz^2 + b7 Fz + b8`, `S_h = b9 Fz + b10`, `S_v = 0`.
#
# ISO signs: a positive slip angle (contact point sliding left) gives a negative lateral force,
# `Fy_iso = -F`; a positive (driving) slip ratio gives a forward force.
#
# **Combined slip** (`diffveh.model.tire.combined`): the normalised slip-vector ("similarity")
# method. Each shifted slip is divided by the slip at its own pure-slip peak,
# `rho_x = x_x / x_peak,x`, `rho_y = x_y / x_peak,y`, `rho = |(rho_x, rho_y)|`; each pure-slip
# curve is evaluated at the fraction `rho` of its peak slip and the force is shared along the
# normalised slip direction, `Fx = Fx_pure(rho) rho_x / rho`, `Fy = Fy_pure(rho) rho_y / rho`.
# So `(Fx / D_x)^2 + (Fy / D_y)^2 <= 1`: a friction ellipse with the pure-slip peaks as
# semi-axes. The **utilisation** is `sqrt((Fx / Fx_peak)^2 + (Fy / Fy_peak)^2)`: 0 unloaded, 1 at
# the peak.
#
# **Steady-state circle** (ISO 4138 constant radius): steer against lateral acceleration; the
# linear yaw-plane model gives `delta = L / R + K_us a_y` (thesis eq. 3.5) with
# `K_us = (m / L)(b / C_f - a / C_r) + (eps_f + eps_r) dphi/da_y` (thesis eq. 3.3 plus roll
# steer, `diffveh.model.bicycle`): the axle cornering stiffnesses are taken at static load, with
# the axle's cornering-stiffness scale and softened (front) or stiffened (rear) by the
# lateral-force compliance steer; `eps` are the roll-steer coefficients. The lateral load
# transfer per axle is
# `dFz_f = m a_y / t_f [ (h_cg - h_r) K_phi,f / (K_phi,f + K_phi,r) + (b / L) h_rf ]` (rear
# likewise): raising the front share of the roll stiffness moves load transfer to the front
# axle, and because the tyre's grip grows less than linearly with load, that axle loses grip:
# more understeer.
#
# Every number quoted in the text comes from a code cell's output. This notebook has no quick
# settings: it runs the same with `DIFFVEH_NB_QUICK=1` and `0` ([README](README.md)).

# %%
# %matplotlib inline
import itertools
import time

import jax.numpy as jnp
import numpy as np
from IPython.display import Markdown, display

from diffveh.io import presets, tire_sets
from diffveh.model import balance, bicycle, tire
from diffveh.plot import subplots
from diffveh.plot.steady import handling_figure
from diffveh.sim import steady_state as ss
from studies import notebook_setup
from studies.thesis import markdown_table

# the XLA flag, float64, 72 dpi figures; DIFFVEH_NB_QUICK: "1" (default, CI) quick, "0" full
QUICK = notebook_setup.configure()
print("quick settings" if QUICK else "full settings")

# %% [markdown]
# ## Spot values of set S1
#
# The implementation beside reference values of set S1 at Fz = 4 kN and zero camber (the
# values `tests/test_tire.py` pins).

# %%
p = tire_sets.load_tire_set("S1")
FZ = 4000.0
spots = [
    ("Fy(alpha = 1 deg)", -float(tire.pure_lateral(p, jnp.deg2rad(1.0), FZ)), 1022.9),
    ("Fy(alpha = 5 deg)", -float(tire.pure_lateral(p, jnp.deg2rad(5.0), FZ)), 3607.4),
    ("Fy(alpha = 10 deg)", -float(tire.pure_lateral(p, jnp.deg2rad(10.0), FZ)), 4078.2),
    ("Fx(kappa = 2 %)", float(tire.pure_longitudinal(p, 0.02, FZ)), 3030.9),
    ("Fx(kappa = 10 %)", float(tire.pure_longitudinal(p, 0.10, FZ)), 4580.0),
]
rows = [{"force [N], 4 kN": n, "diffveh": round(v, 1), "reference": ref} for n, v, ref in spots]
display(Markdown(markdown_table(rows)))

# %% [markdown]
# ## Pure slip at four loads
#
# Lateral force against slip angle and longitudinal force against slip ratio (ISO signs). The
# table gives, per load, the peak forces, the slips at the peaks, the friction coefficients
# `D / Fz` and the cornering stiffness `BCD`.

# %%
loads = np.array([2000.0, 4000.0, 6000.0, 8000.0])
alpha = jnp.deg2rad(jnp.linspace(-15.0, 15.0, 301))
kappa = jnp.linspace(-0.3, 0.3, 301)
fig, (ax1, ax2) = subplots(1, 2, figsize=(11, 4), constrained_layout=True)
for fz in loads:
    ax1.plot(np.degrees(alpha), tire.pure_lateral(p, alpha, fz), label=f"Fz = {fz / 1e3:g} kN")
    ax2.plot(100 * kappa, tire.pure_longitudinal(p, kappa, fz), label=f"Fz = {fz / 1e3:g} kN")
ax1.set_xlabel("slip angle alpha [deg]")
ax1.set_ylabel("lateral force Fy [N] (ISO)")
ax2.set_xlabel("slip ratio kappa [%]")
ax2.set_ylabel("longitudinal force Fx [N]")
for ax in (ax1, ax2):
    ax.grid(alpha=0.3)
    ax.axhline(0, color="0.5", lw=0.6)
    ax.axvline(0, color="0.5", lw=0.6)
ax1.legend(fontsize=8)
display(fig)

fxp, fyp = (np.asarray(f) for f in tire.peak_forces(p, loads))
kp_, ap_ = tire.peak_slips(p, loads)
c_alpha = np.asarray(tire.cornering_stiffness(p, loads))
rows = [
    {
        "Fz [kN]": fz / 1e3,
        "Fx peak [N]": round(float(fx), 0),
        "kappa at peak [%]": round(100 * float(k), 2),
        "mu_x": round(float(fx) / fz, 3),
        "Fy peak [N]": round(float(fy), 0),
        "alpha at peak [deg]": round(float(np.degrees(a)), 2),
        "mu_y": round(float(fy) / fz, 3),
        "C_alpha [kN/rad]": round(float(c) / 1e3, 1),
    }
    for fz, fx, k, fy, a, c in zip(loads, fxp, kp_, fyp, ap_, c_alpha, strict=True)
]
display(Markdown(markdown_table(rows)))

# %% [markdown]
# ## Load sensitivity: why load transfer costs grip
#
# The friction coefficient `D / Fz = a1 Fz + a2` falls with load (`a1 < 0`) and the cornering
# stiffness `a3 sin(2 atan(Fz / a4))` saturates. An axle whose two wheels share a fixed total
# load therefore produces less peak lateral force, and less cornering stiffness, the more
# unevenly the load is shared: lateral load transfer costs that axle grip.

# %%
fz_grid = np.linspace(200.0, 10000.0, 200)
fxp_g, fyp_g = tire.peak_forces(p, fz_grid)
fig, (ax1, ax2) = subplots(1, 2, figsize=(11, 3.6), constrained_layout=True)
ax1.plot(fz_grid / 1e3, np.asarray(fyp_g) / fz_grid, label="lateral, mu_y")
ax1.plot(fz_grid / 1e3, np.asarray(fxp_g) / fz_grid, label="longitudinal, mu_x")
ax1.set_xlabel("normal load Fz [kN]")
ax1.set_ylabel("peak force / load [-]")
ax1.legend(fontsize=8)
ax2.plot(fz_grid / 1e3, np.asarray(tire.cornering_stiffness(p, fz_grid)) / 1e3)
ax2.set_xlabel("normal load Fz [kN]")
ax2.set_ylabel("cornering stiffness [kN/rad]")
for ax in (ax1, ax2):
    ax.grid(alpha=0.3)
display(fig)

axle = {}  # load transfer [N] -> (axle peak Fy [N], axle cornering stiffness [N/rad])
for dfz in (0.0, 1000.0, 2000.0, 3000.0):
    pair = np.array([4000.0 - dfz, 4000.0 + dfz])
    axle[dfz] = (
        float(jnp.sum(tire.peak_forces(p, pair)[1])),
        float(jnp.sum(tire.cornering_stiffness(p, pair))),
    )
rows = [
    {
        "wheel loads [kN]": f"{(4000.0 - dfz) / 1e3:g} + {(4000.0 + dfz) / 1e3:g}",
        "axle peak Fy [N]": round(fy, 0),
        "axle C_alpha [kN/rad]": round(c / 1e3, 1),
    }
    for dfz, (fy, c) in axle.items()
]
display(Markdown(markdown_table(rows)))

# %% [markdown]
# ## Combined slip: the friction ellipse
#
# Left: the force vector (Fx, Fy) of one tyre at 4 kN as the slip ratio sweeps -50 % .. 50 % at
# fixed slip angles, inside the ellipse spanned by the pure-slip peaks. Right: the utilisation
# over (slip ratio, slip angle). The two dashed contours (utilisation 0.999) bound the narrow
# ring in which the tyre works at its peak: inside it the tyre has grip in reserve, outside it
# slides, and the utilisation falls slowly with the sliding force.

# %%
k_sweep = jnp.linspace(-0.5, 0.5, 401)
fig, (ax1, ax2) = subplots(1, 2, figsize=(11, 4.6), constrained_layout=True)
for a_deg in (1.0, 2.0, 4.0, 8.0):
    fx, fy, _ = tire.combined(p, jnp.deg2rad(a_deg), k_sweep, FZ)
    ax1.plot(fx, fy, label=f"alpha = {a_deg:g} deg")
fxp4, fyp4 = (float(v) for v in tire.peak_forces(p, FZ))
th = np.linspace(0, 2 * np.pi, 200)
ax1.plot(fxp4 * np.cos(th), fyp4 * np.sin(th), "k--", lw=0.8, label="pure-slip peaks (ellipse)")
ax1.set_aspect("equal")
ax1.set_xlabel("Fx [N]")
ax1.set_ylabel("Fy [N] (ISO)")
ax1.legend(fontsize=7, loc="upper right")
ax1.grid(alpha=0.3)

kk, aa = np.meshgrid(np.linspace(-0.3, 0.3, 121), np.radians(np.linspace(-12, 12, 121)))
util = np.asarray(tire.utilisation(p, aa, kk, FZ))
levels = [0.0, 0.2, 0.4, 0.6, 0.8, 0.9, 0.95, 0.99, 1.0]
cs = ax2.contourf(100 * kk, np.degrees(aa), util, levels=levels, extend="max")
ax2.contour(100 * kk, np.degrees(aa), util, levels=[0.999], colors="k", linestyles="--")
fig.colorbar(cs, ax=ax2, label="utilisation [-]")
ax2.set_xlabel("slip ratio kappa [%]")
ax2.set_ylabel("slip angle alpha [deg]")
display(fig)
fx, fy, _ = tire.combined(p, jnp.deg2rad(4.0), k_sweep, FZ)
ellipse = float(jnp.max((fx / fxp4) ** 2 + (fy / fyp4) ** 2))
print(f"largest (Fx/Dx)^2 + (Fy/Dy)^2 on the alpha = 4 deg sweep: {ellipse:.4f}")

# %% [markdown]
# ## The steady-state circle test
#
# `steady_state.constant_radius_test` drives each preset on a 100 m circle (left turn) while a
# slow speed ramp raises the lateral acceleration quasi-statically, with a closed-loop steer
# that holds the radius, until the car can no longer hold it. RK4 at 1 ms.

# %%
cfg = ss.SteadyStateConfig(radius_m=100.0)
lo, hi = cfg.fit_range_mps2
PRESETS = ["understeer", "default", "oversteer"]
runs, summaries = {}, {}
t0 = time.perf_counter()
for name in PRESETS:
    car = presets.get_preset(name)
    runs[name] = ss.constant_radius_test(car, cfg)
    summaries[name] = ss.summarise(car, runs[name], cfg)
print(f"three circle tests in {time.perf_counter() - t0:.0f} s")
rows = []
for name, sm in summaries.items():
    rows.append(
        {
            "preset": name,
            "roll front share": round(sm["roll_front_share"], 3),
            "K_us linear model [deg/g]": round(sm["linear_model_understeer_gradient_deg_per_g"], 3),
            f"K_us 10-DOF, {lo:g}-{hi:g} m/s^2 [deg/g]": round(
                sm["understeer_gradient_deg_per_g"], 3
            ),
            "K_us near the limit [deg/g]": round(sm["limit_understeer_gradient_deg_per_g"], 2),
            "max a_y [m/s^2]": round(sm["max_lateral_acceleration_mps2"], 3),
            "roll gradient [deg/g]": round(sm["roll_gradient_deg_per_g"], 3),
            "roll gradient formula [deg/g]": round(sm["linear_roll_gradient_deg_per_g"], 3),
        }
    )
display(Markdown(markdown_table(rows)))

# %% [markdown]
# The handling diagrams of the understeer and the oversteer presets (`handling_figure`, the
# figure of `diffveh steady-state --plot`), then all three presets on one diagram.

# %%
display(handling_figure(summaries["understeer"], "understeer"))
display(handling_figure(summaries["oversteer"], "oversteer"))

fig, ax = subplots(figsize=(8, 4.5), constrained_layout=True)
for name, sm in summaries.items():
    ax.plot(sm["curve"]["ay_mps2"], sm["curve"]["steer_deg"], label=f"{name} (10-DOF)")
sm = summaries["default"]
ay_line = np.linspace(0, 9, 10)
k_lin = sm["linear_model_understeer_gradient_deg_per_g"] / 9.81
ax.plot(
    ay_line,
    sm["kinematic_steer_deg"] + k_lin * ay_line,
    "k--",
    lw=1,
    label="linear model (all three)",
)
ax.axhline(sm["kinematic_steer_deg"], color="0.6", lw=0.8, label="kinematic steer L/R")
ax.set_xlabel("lateral acceleration a_y [m/s^2]")
ax.set_ylabel("road-wheel steer [deg]")
ax.set_title("Handling diagrams, R = 100 m")
ax.grid(alpha=0.3)
ax.legend(fontsize=8)
display(fig)

# %% [markdown]
# ## Lateral load transfer per axle: model against the textbook split
#
# At the sample nearest `a_y = 4 m/s^2` of each run: the per-wheel load transfer
# `(Fz_outer - Fz_inner) / 2` of each axle in the 10-DOF model (left turn, so the right wheels
# are outside) beside the formula of the introduction. The roll-stiffness share moves load
# transfer between the axles while the total, `m a_y h_cg`, stays the same.

# %%
rows = []
for name, run in runs.items():
    car = presets.get_preset(name)
    ok = np.asarray(run.valid) & (np.asarray(run.t) > cfg.settle_s)
    i = np.flatnonzero(ok)[np.argmin(np.abs(np.asarray(run.ay)[ok] - 4.0))]
    ay, fz = float(run.ay[i]), np.asarray(run.fz[i])
    kf, kr = (float(k) for k in balance.roll_stiffness(car))
    m, a, b, hcg = float(car.mass), float(car.a), float(car.b), float(car.h_cg)
    hf, hr = float(car.suspension.h_rc_front), float(car.suspension.h_rc_rear)
    tf, tr = float(car.suspension.track_front), float(car.suspension.track_rear)
    L = a + b
    h_r = (hf * b + hr * a) / L
    share = kf / (kf + kr)
    dfz_f = m * ay / tf * ((hcg - h_r) * share + b / L * hf)
    dfz_r = m * ay / tr * ((hcg - h_r) * (1 - share) + a / L * hr)
    rows.append(
        {
            "preset": name,
            "a_y [m/s^2]": round(ay, 3),
            "front dFz model [N]": round((fz[1] - fz[0]) / 2, 1),
            "front dFz formula [N]": round(dfz_f, 1),
            "rear dFz model [N]": round((fz[3] - fz[2]) / 2, 1),
            "rear dFz formula [N]": round(dfz_r, 1),
        }
    )
transfer = rows
display(Markdown(markdown_table(rows)))

# %% [markdown]
# ## What the numbers say
#
# Rendered from the results above.

# %%
spot_err = max(abs(round(v, 1) - ref) for _, v, ref in spots)
mu_y, mu_x = fyp / loads, fxp / loads
base_fy, base_c = axle[0.0]
sms = [summaries[n] for n in PRESETS]
k_lin_all = [sm["linear_model_understeer_gradient_deg_per_g"] for sm in sms]
k_low = {n: summaries[n]["understeer_gradient_deg_per_g"] for n in PRESETS}
k_top = {n: summaries[n]["limit_understeer_gradient_deg_per_g"] for n in PRESETS}
ay_max = {n: summaries[n]["max_lateral_acceleration_mps2"] for n in PRESETS}
share = {n: summaries[n]["roll_front_share"] for n in PRESETS}
car0 = presets.get_preset("default")
eps = float(car0.steering.roll_steer_front + car0.steering.roll_steer_rear)
k_roll_steer = float(bicycle.roll_steer_gradient(car0)) * bicycle.RAD_PER_MPS2_TO_DEG_PER_G
roll_lin = summaries["default"]["linear_roll_gradient_deg_per_g"]
roll_model = [sm["roll_gradient_deg_per_g"] for sm in sms]
k_total = sum(float(k) for k in balance.roll_stiffness(car0))
by_share = sorted(PRESETS, key=lambda n: share[n], reverse=True)
ordered = all(k_low[a] >= k_low[b] for a, b in itertools.pairwise(by_share))
curve = summaries["oversteer"]["curve"]
i_turn = int(np.argmax(curve["steer_deg"]))
ay_turn = float(curve["ay_mps2"][i_turn])
best = max(PRESETS, key=lambda n: ay_max[n])
lt_err = max(
    abs(r[f"{axle_} dFz model [N]"] - r[f"{axle_} dFz formula [N]"])
    for r in transfer
    for axle_ in ("front", "rear")
)


def pct(x, ref):
    return f"{100 * (x / ref - 1):+.1f} %"


lines = [
    "* The implementation reproduces the five spot values of set S1 "
    + (
        "to the 0.1 N they are given to."
        if spot_err < 0.05
        else f"to {spot_err:.1f} N (the references are given to 0.1 N)."
    ),
    f"* Load sensitivity: the lateral friction coefficient falls from {mu_y[0]:.3f} at "
    f"{loads[0] / 1e3:g} kN to {mu_y[-1]:.3f} at {loads[-1] / 1e3:g} kN (longitudinal "
    f"{mu_x[0]:.3f} to {mu_x[-1]:.3f}), and the cornering stiffness grows only from "
    f"{c_alpha[0] / 1e3:.1f} to {c_alpha[-1] / 1e3:.1f} kN/rad while the load grows "
    f"{loads[-1] / loads[0]:g}-fold. So an axle loaded 4 + 4 kN gives {base_fy:.0f} N of peak "
    f"lateral force, 2 + 6 kN only {axle[2000.0][0]:.0f} N ({pct(axle[2000.0][0], base_fy)}) "
    f"and 1 + 7 kN {axle[3000.0][0]:.0f} N ({pct(axle[3000.0][0], base_fy)}); its cornering "
    f"stiffness goes from {base_c / 1e3:.1f} to {axle[2000.0][1] / 1e3:.1f} and "
    f"{axle[3000.0][1] / 1e3:.1f} kN/rad."
    + (" Lateral load transfer costs grip." if axle[3000.0][0] < base_fy else ""),
    "* Combined slip "
    + ("stays inside" if ellipse <= 1.0 + 1e-6 else "leaves")
    + " the friction ellipse of the pure-slip peaks: the largest "
    f"`(Fx/D_x)^2 + (Fy/D_y)^2` on the 4 deg sweep is {ellipse:.4f}.",
    f"* Circle test: the linear bicycle model gives {min(k_lin_all):.3g}"
    + ("" if max(k_lin_all) - min(k_lin_all) < 5e-4 else f"-{max(k_lin_all):.3g}")
    + f" deg/g of understeer for the three presets ({k_roll_steer:.2f} deg/g of it roll steer, "
    f"{eps:.2f} rad/rad x {roll_lin:.2f} deg/g of roll; the rest from the tyres and the "
    "compliance steer): it takes the cornering stiffnesses at static load and cannot see the "
    f"roll-stiffness distribution. The 10-DOF model, with load transfer, gives at {lo:g}-{hi:g} "
    "m/s^2 "
    + ", ".join(f"{k_low[n]:.3f} deg/g ({n}, share {share[n]:.2f})" for n in by_share)
    + (": the more front roll stiffness, the more understeer." if ordered else ".")
    + " Near the limit they part: "
    + ", ".join(f"{k_top[n]:+.2f} ({n})" for n in PRESETS)
    + " deg/g; the oversteer preset's steer "
    + (
        f"peaks at about {ay_turn:.1f} m/s^2 and falls after it."
        if i_turn < len(curve["steer_deg"]) - 1
        else "rises up to its limit."
    )
    + f" The {best} preset holds the most lateral acceleration, {ay_max[best]:.2f} "
    "m/s^2, against "
    + " and ".join(f"{ay_max[n]:.2f} ({n})" for n in PRESETS if n != best)
    + (": each extreme saturates one axle first." if best == "default" else "."),
    "* The roll gradient is "
    + (
        f"{roll_model[0]:.2f} deg/g for every preset"
        if max(roll_model) - min(roll_model) < 0.005
        else f"{min(roll_model):.3f}-{max(roll_model):.3f} deg/g for the three presets"
    )
    + f" (total roll stiffness fixed at {k_total:.0f} N m/rad), against the model formula's "
    f"{roll_lin:.3f} deg/g.",
    f"* At about {transfer[0]['a_y [m/s^2]']:.1f} m/s^2 the model's per-wheel load transfer "
    f"matches the textbook split within {lt_err:.1f} N on every axle (front "
    + " / ".join(f"{r['front dFz model [N]']:.1f}" for r in transfer)
    + " N against "
    + " / ".join(f"{r['front dFz formula [N]']:.1f}" for r in transfer)
    + " N, rear "
    + " / ".join(f"{r['rear dFz model [N]']:.1f}" for r in transfer)
    + " N against "
    + " / ".join(f"{r['rear dFz formula [N]']:.1f}" for r in transfer)
    + f" N, for {', '.join(PRESETS)}): the roll-stiffness share moves load transfer between "
    "the axles, the jacking fixed point supplies the geometric part.",
]
display(Markdown("\n".join(lines)))

# %% [markdown]
# Next: [03_thesis_cases](03_thesis_cases.ipynb) drives the understeer and oversteer presets
# around the thesis course with drivers of different skill.
