"""Write the notebooks in ``notebooks/`` from the cell sources below, and execute them in place.

The notebooks are committed *with* their outputs (so that they read well on a code host); this
script is how they are made. Each notebook is a list of markdown and code cells; the code is
kept ruff-formatted (the script runs ``ruff format`` on the written files when ruff is
available). The closing markdown summaries quote numbers from the executed outputs: after a
change that moves the numbers, execute, read the outputs, and update the summary text here.

Usage::

    python scripts/build_notebooks.py                  # write all notebooks (no outputs)
    python scripts/build_notebooks.py --execute        # write and execute in place
    python scripts/build_notebooks.py --execute 04 05  # only notebooks starting with 04, 05

Execution uses the small settings (``DIFFVEH_NB_SMALL=1``, the default of every notebook;
``--full`` for the full ones, which notebook 05 is committed with) and the ``python3`` kernel of
the running interpreter; it prints each notebook's wall time and size.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

ROOT = Path(__file__).resolve().parent.parent
NB_DIR = ROOT / "notebooks"

# --------------------------------------------------------------------------------------------
# Cells shared by every notebook
# --------------------------------------------------------------------------------------------

SETUP = """\
# A notebook is an entry point, so it may set XLA flags (the library itself never does; SPEC
# sec. 10): XLA on CPU runs small while/scan bodies, such as one time step of a lap, through a
# slow path, and raising this threshold makes the lap's lax.scan several times faster. It only
# takes effect if set before JAX starts, hence this first cell.
import os

os.environ.setdefault(
    "XLA_FLAGS", "--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=1000000000"
)
# DIFFVEH_NB_SMALL=1 (the default, and what CI runs): short settings, a few minutes on 2 cores.
SMALL = os.environ.get("DIFFVEH_NB_SMALL", "1") == "1"
print("small settings" if SMALL else "full settings")"""

JAX_X64 = """\
%matplotlib inline
import jax

jax.config.update("jax_enable_x64", True)  # float64 throughout (the library never sets it)"""

SHOW_HELPER = '''
plt.rcParams["figure.dpi"] = 80


def show(fig):
    """Display a figure inline and close it (diffveh's plot modules select the Agg backend)."""
    display(fig)
    plt.close(fig)'''


def md(text: str):
    return ("md", text.strip("\n"))


def code(text: str):
    return ("code", text.strip("\n"))


# --------------------------------------------------------------------------------------------
# 01 quick start
# --------------------------------------------------------------------------------------------

NB01 = [
    md(r"""
# Quick start: one closed-loop lap

This notebook runs the whole diffveh pipeline once: it loads a circuit, computes the reference
speed profile the driver follows, drives one lap with the 10-DOF car and the preview driver,
plots the signals the thesis compares, and prints the lap summary. The circuit is
`windsor_f463`, the 2.5 km course of the Windsor lap simulator used in S. Zhang's 2020 thesis.

The chain of models (every equation, with its source and sign convention, is in
[docs/physics.md](../docs/physics.md)):

* **Track** (thesis sec. 4.2): the measured centreline is smoothed with a spectral low-pass
  filter `H(lambda) = exp(-(lambda_c / lambda)^4)`, `lambda_c = 15 m`, and resampled uniformly
  in arc length `s`; heading `psi_t(s)` and signed curvature `kappa(s)` (positive turning
  left) come from the filtered spectrum.
* **Reference speed**: `v = sqrt(a_lat_max / |kappa|)` capped at `v_max`, then a backward
  braking pass and a forward drive pass `v_next^2 = v^2 + 2 ds a` (thesis eq. 4.1), with the
  longitudinal limit shared with the lateral one on a friction ellipse.
* **Driver** (thesis ch. 3, after Heilmeier et al.): preview `5 + 0.5 u` m ahead; steer
  `delta = L kappa_ref + K_us,int u^2 kappa_ref + K_p (kappa_ref - r / u)` with
  `kappa_ref = kappa_t - (2 xi omega u sin(dpsi) + omega^2 d) / u^2`; pedal
  `t = tanh(0.2 e_u^3)` (throttle > 0 > brake).
* **Vehicle** (thesis ch. 2): six body degrees of freedom and four wheel spins, lumped
  suspension with roll centres and jacking forces, roll steer and lateral-force compliance
  steer, Pacejka '89 tyres with combined slip and first-order slip relaxation.
* **Lap**: the pose is integrated in track (Frenet) coordinates,
  `ds/dt = (u cos(dpsi) - v sin(dpsi)) / (1 - n kappa)`, `dn/dt = u sin(dpsi) + v cos(dpsi)`,
  in a fixed-length `lax.scan`; the lap time is the finish-line crossing interpolated within
  its step.

Conventions: SI units, ISO 8855 axes (x forward, y left, z up), positive steer turns left,
positive lateral offset is left of the reference line, wheel order FL, FR, RL, RR.
"""),
    code(SETUP),
    code(JAX_X64),
    code(
        """
import time

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from diffveh.model import bicycle
from diffveh.driving import driver
from diffveh.plot import lap as plot_lap, track as plot_track
from diffveh.io import presets, report, track_io
from diffveh.sim import simulate
from diffveh.driving import speed_profile as sp
from diffveh.model import vehicle as veh
from studies.thesis import markdown_table
"""
        + SHOW_HELPER
    ),
    md(r"""
## The circuit and its reference speed

`load_track` reads the CSV (racetrack-database or thesis layout), closes the loop, smooths and
resamples it. The figure shows the circuit coloured by the reference speed, the raw
three-point curvature of the file's points beside the processed curvature (the smoothing's
justification, see [docs/smoothing.md](../docs/smoothing.md)), the reference speed with its
lateral limit, and the track half widths (3.5 m each side for this file, which has no widths).
"""),
    code("""
TRACK = "windsor_f463"
trk, raw = track_io.load_track(TRACK)
limits = sp.SpeedProfileParams()  # a_lat 7, brake 7, drive 3 m/s^2, v_max 50 m/s
v_ref = sp.speed_profile(trk, limits)
print(
    f"{TRACK}: {len(raw.xy)} points in the file, {float(trk.length):.1f} m closed length, "
    f"{trk.n_points} samples every {float(trk.ds):.3f} m"
)
print(f"max |curvature| {float(np.max(np.abs(trk.curvature))):.4f} 1/m")
print(f"reference-profile lap time {float(sp.profile_lap_time(trk, v_ref)):.2f} s")
show(plot_track.track_figure(trk, raw, limits, v_ref))
"""),
    md(r"""
## Car and driver

The `default` preset is a BMW 320i chassis (CommonRoad vehicle 2) with the Chrono sedan
powertrain and Pacejka '89 tyre set S1 on all four wheels (10 % more cornering stiffness at
the rear); with its roll steer and compliance steer it understeers at about 1.65 deg/g in the
linear range (table below). The `understeer` and `oversteer` presets differ from it only in
the front share of the total roll stiffness (0.75 and 0.28 instead of 0.55); a fourth,
`oversteer-linear` (mass centre moved back, softer rear tyres), oversteers already in the
linear range. The driver's skill multiplier scales the mass of its internal yaw-plane model
(1.0 = perfect knowledge).
"""),
    code("""
car = presets.get_preset("default")
drv = driver.make_driver(car, skill=1.0)
rows = [
    {"quantity": "mass [kg]", "value": round(float(car.mass), 1)},
    {"quantity": "a, b [m]", "value": f"{float(car.a):.3f}, {float(car.b):.3f}"},
    {
        "quantity": "front roll-stiffness share [-]",
        "value": round(float(veh.roll_front_share(car)), 3),
    },
    {
        "quantity": "linear understeer gradient [deg/g]",
        "value": round(float(bicycle.understeer_gradient_deg_per_g(car)), 3),
    },
    {"quantity": "driver xi, omega [rad/s], K_p", "value": f"{drv.xi}, {drv.omega}, {drv.kp}"},
    {
        "quantity": "driver's believed mass [kg]",
        "value": round(float(driver.internal_model(car, drv.multipliers).mass), 1),
    },
]
display(Markdown(markdown_table(rows)))
"""),
    md(r"""
## One lap

`simulate_lap` compiles the lap once per (track length, settings) and then runs it; the second
call below only runs. The small settings use the command line's default scheme (explicit
Euler at 2 ms); the full settings use RK4 at 1 ms.
"""),
    code("""
config = (
    simulate.SimConfig(dt=2e-3, method="euler")
    if SMALL
    else simulate.SimConfig(dt=1e-3, method="rk4")
)
t0 = time.perf_counter()
res = jax.block_until_ready(simulate.simulate_lap(car, drv, trk, limits, config))
t_first = time.perf_counter() - t0
t0 = time.perf_counter()
res = jax.block_until_ready(simulate.simulate_lap(car, drv, trk, limits, config))
t_second = time.perf_counter() - t0
n_steps = simulate.n_steps_for(trk, config, limits)
print(f"{n_steps} steps of {config.dt * 1e3:g} ms ({config.method})")
print(f"first call (compile + run) {t_first:.1f} s, second call (run) {t_second:.2f} s")
"""),
    code("""
summary = report.lap_summary(res)
summary["reference_profile_lap_time_s"] = round(float(sp.profile_lap_time(trk, v_ref)), 4)
display(Markdown(markdown_table([{"quantity": k, "value": v} for k, v in summary.items()])))
"""),
    md(r"""
## The thesis's signals over the lap

Left: the path coloured by speed (red dot: start). Right, against distance: lateral offset
from the reference line, road-wheel steer angle, lateral velocity, lateral acceleration, yaw
rate and the largest of the four tyre utilisations (used over available grip).
"""),
    code("""
show(plot_lap.lap_figure(res, trk, f"{TRACK}, default car, driver skill 1.0"))
"""),
    md(r"""
## Speed against the reference, and the pedal

The driver's target is the smooth minimum of the reference speed over its preview points, so
it brakes before the reference profile does; the pedal is `tanh(0.2 e_u^3)` of the speed
error (throttle > 0, brake < 0).
"""),
    code("""
act = np.asarray(res.active)
s = np.asarray(res.s)[act]
fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(11, 5.5), sharex=True, constrained_layout=True)
ax1.plot(np.asarray(trk.s), np.asarray(v_ref) * 3.6, lw=0.8, color="0.6", label="reference")
ax1.plot(s, np.asarray(res.v_target)[act] * 3.6, lw=0.8, label="driver's target (preview)")
ax1.plot(s, np.asarray(res.speed)[act] * 3.6, lw=1.0, label="car, u")
ax1.set_ylabel("speed [km/h]")
ax1.legend(fontsize=8)
ax1.grid(alpha=0.3)
ax2.plot(s, np.asarray(res.pedal)[act], lw=0.8)
ax2.set_ylabel("pedal t [-]")
ax2.set_xlabel("distance s [m]")
ax2.grid(alpha=0.3)
show(fig)
speed_err = np.asarray(res.v_target)[act] - np.asarray(res.speed)[act]
rms_err = np.sqrt(np.mean(speed_err**2))
print(f"speed error v_target - u: mean {speed_err.mean():.3f} m/s, RMS {rms_err:.3f} m/s")
pedal = np.asarray(res.pedal)[act]
print(f"records with throttle > 5 %: {100 * np.mean(pedal > 0.05):.1f} %")
print(f"records with brake > 5 %: {100 * np.mean(pedal < -0.05):.1f} %")
"""),
    md(r"""
## What the numbers say

SUMMARY01
"""),
]

# --------------------------------------------------------------------------------------------
# 02 tyre and vehicle
# --------------------------------------------------------------------------------------------

NB02 = [
    md(r"""
# The tyre and the car: Magic Formula curves and the steady-state circle test

This notebook looks at the two pieces of physics that decide the handling balance: the tyre
(how its force grows and saturates with slip and with load) and the whole car in a steady turn
(how the front/rear roll-stiffness distribution moves lateral load transfer between the axles,
and with it the understeer).

**Pacejka '89 Magic Formula** (Bakker, Nyborg & Pacejka 1987; coefficient set S1 from Genta,
*Motor Vehicle Dynamics*, p. 63; SPEC sec. 4). In the formula's own units (Fz in kN, slip angle
in deg, slip ratio in %, force in N):

* `F = D sin(C atan(B x - E (B x - atan(B x)))) + S_v`, `x = slip + S_h`, `B = BCD / (C D)`;
* lateral: `C = a0`, `D = (a1 Fz + a2) Fz`, `BCD = a3 sin(2 atan(Fz / a4)) (1 - a5 |gamma|)`,
  `E = a6 Fz + a7`, `S_h = a8 gamma + a9 Fz + a10`, `S_v = a11 Fz gamma + a12 Fz + a13`;
* longitudinal: `C = b0`, `D = (b1 Fz + b2) Fz`, `BCD = (b3 Fz^2 + b4 Fz) exp(-b5 Fz)`,
  `E = b6 Fz^2 + b7 Fz + b8`, `S_h = b9 Fz + b10`, `S_v = 0`.

ISO signs: a positive slip angle (contact point sliding left) gives a negative lateral force,
`Fy_iso = -F`; a positive (driving) slip ratio gives a forward force.

**Combined slip** (`diffveh.model.tire.combined`): the normalised slip-vector ("similarity") method.
Each shifted slip is divided by the slip at its own pure-slip peak, `rho_x = x_x / x_peak,x`,
`rho_y = x_y / x_peak,y`, `rho = |(rho_x, rho_y)|`; each pure-slip curve is evaluated at the
fraction `rho` of its peak slip and the force is shared along the normalised slip direction,
`Fx = Fx_pure(rho) rho_x / rho`, `Fy = Fy_pure(rho) rho_y / rho`. So
`(Fx / D_x)^2 + (Fy / D_y)^2 <= 1`: a friction ellipse with the pure-slip peaks as semi-axes.
The **utilisation** is `sqrt((Fx / Fx_peak)^2 + (Fy / Fy_peak)^2)`: 0 unloaded, 1 at the peak.

**Steady-state circle** (ISO 4138 constant radius): steer against lateral acceleration; the
linear yaw-plane model gives `delta = L / R + K_us a_y` (thesis eq. 3.5) with
`K_us = (m / L)(b / C_f - a / C_r) + (eps_f + eps_r) dphi/da_y` (thesis eq. 3.3 plus roll
steer, `diffveh.model.bicycle`): the axle cornering stiffnesses are taken at static load, with the
axle's cornering-stiffness scale and softened (front) or stiffened (rear) by the
lateral-force compliance steer; `eps` are the roll-steer coefficients. The lateral load
transfer per axle is
`dFz_f = m a_y / t_f [ (h_cg - h_r) K_phi,f / (K_phi,f + K_phi,r) + (b / L) h_rf ]` (rear
likewise): raising the front share of the roll stiffness moves load transfer to the front
axle, and because the tyre's grip grows less than linearly with load, that axle loses grip:
more understeer.
"""),
    code(SETUP),
    code(JAX_X64),
    code(
        """
import time

import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from diffveh.io import presets
from diffveh.model import tire
from diffveh.sim import steady_state as ss
from diffveh.model import vehicle as veh
from diffveh.plot.steady import handling_figure
from studies.thesis import markdown_table
"""
        + SHOW_HELPER
    ),
    md(r"""
## Spot values of set S1

The values the SPEC pins (Fz = 4 kN, zero camber) beside the implementation's.
"""),
    code("""
p = tire.load_tire_set("S1")
FZ = 4000.0
spots = [
    ("Fy(alpha = 1 deg)", -float(tire.pure_lateral(p, jnp.deg2rad(1.0), FZ)), 1022.9),
    ("Fy(alpha = 5 deg)", -float(tire.pure_lateral(p, jnp.deg2rad(5.0), FZ)), 3607.4),
    ("Fy(alpha = 10 deg)", -float(tire.pure_lateral(p, jnp.deg2rad(10.0), FZ)), 4078.2),
    ("Fx(kappa = 2 %)", float(tire.pure_longitudinal(p, 0.02, FZ)), 3030.9),
    ("Fx(kappa = 10 %)", float(tire.pure_longitudinal(p, 0.10, FZ)), 4580.0),
]
rows = [{"force [N], 4 kN": n, "diffveh": round(v, 1), "SPEC": ref} for n, v, ref in spots]
display(Markdown(markdown_table(rows)))
"""),
    md(r"""
## Pure slip at four loads

Lateral force against slip angle and longitudinal force against slip ratio (ISO signs). The
table gives, per load, the peak forces, the slips at the peaks, the friction coefficients
`D / Fz` and the cornering stiffness `BCD`.
"""),
    code("""
loads = np.array([2000.0, 4000.0, 6000.0, 8000.0])
alpha = jnp.deg2rad(jnp.linspace(-15.0, 15.0, 301))
kappa = jnp.linspace(-0.3, 0.3, 301)
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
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
show(fig)

fxp, fyp = tire.peak_forces(p, loads)
kp_, ap_ = tire.peak_slips(p, loads)
c_alpha = tire.cornering_stiffness(p, loads)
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
"""),
    md(r"""
## Load sensitivity: why load transfer costs grip

The friction coefficient `D / Fz = a1 Fz + a2` falls with load (`a1 < 0`) and the cornering
stiffness `a3 sin(2 atan(Fz / a4))` saturates. An axle whose two wheels share a fixed total
load therefore produces less peak lateral force, and less cornering stiffness, the more
unevenly the load is shared: lateral load transfer costs that axle grip.
"""),
    code("""
fz_grid = np.linspace(200.0, 10000.0, 200)
fxp_g, fyp_g = tire.peak_forces(p, fz_grid)
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 3.6), constrained_layout=True)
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
show(fig)

rows = []
for dfz in (0.0, 1000.0, 2000.0, 3000.0):
    pair = np.array([4000.0 - dfz, 4000.0 + dfz])
    rows.append(
        {
            "wheel loads [kN]": f"{pair[0] / 1e3:g} + {pair[1] / 1e3:g}",
            "axle peak Fy [N]": round(float(jnp.sum(tire.peak_forces(p, pair)[1])), 0),
            "axle C_alpha [kN/rad]": round(
                float(jnp.sum(tire.cornering_stiffness(p, pair))) / 1e3, 1
            ),
        }
    )
display(Markdown(markdown_table(rows)))
"""),
    md(r"""
## Combined slip: the friction ellipse

Left: the force vector (Fx, Fy) of one tyre at 4 kN as the slip ratio sweeps -50 % .. 50 % at
fixed slip angles, inside the ellipse spanned by the pure-slip peaks. Right: the utilisation
over (slip ratio, slip angle). The two dashed contours (utilisation 0.999) bound the narrow
ring in which the tyre works at its peak: inside it the tyre has grip in reserve, outside it
slides, and the utilisation falls slowly with the sliding force.
"""),
    code("""
k_sweep = jnp.linspace(-0.5, 0.5, 401)
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.6), constrained_layout=True)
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
show(fig)
fx, fy, _ = tire.combined(p, jnp.deg2rad(4.0), k_sweep, FZ)
ellipse = float(jnp.max((fx / fxp4) ** 2 + (fy / fyp4) ** 2))
print(f"largest (Fx/Dx)^2 + (Fy/Dy)^2 on the alpha = 4 deg sweep: {ellipse:.4f}")
"""),
    md(r"""
## The steady-state circle test

`steady_state.constant_radius_test` drives each preset on a 100 m circle (left turn) while a
slow speed ramp (0.12 m/s^2) raises the lateral acceleration quasi-statically, with a
closed-loop steer that holds the radius, until the car can no longer hold it. RK4 at 1 ms.
"""),
    code("""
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
"""),
    md(r"""
The handling diagrams of the understeer and the oversteer presets (`cli_steady.handling_figure`,
the figure of `diffveh steady-state --plot`), then all three presets on one diagram.
"""),
    code("""
show(handling_figure(summaries["understeer"], "understeer"))
show(handling_figure(summaries["oversteer"], "oversteer"))

fig, ax = plt.subplots(figsize=(8, 4.5), constrained_layout=True)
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
show(fig)
"""),
    md(r"""
## Lateral load transfer per axle: model against the textbook split

At the sample nearest `a_y = 4 m/s^2` of each run: the per-wheel load transfer
`(Fz_outer - Fz_inner) / 2` of each axle in the 10-DOF model (left turn, so the right wheels are
outside) beside the formula of the introduction. The roll-stiffness share moves load transfer
between the axles while the total, `m a_y h_cg`, stays the same.
"""),
    code("""
rows = []
for name, run in runs.items():
    car = presets.get_preset(name)
    ok = np.asarray(run.valid) & (np.asarray(run.t) > cfg.settle_s)
    i = np.flatnonzero(ok)[np.argmin(np.abs(np.asarray(run.ay)[ok] - 4.0))]
    ay, fz = float(run.ay[i]), np.asarray(run.fz[i])
    kf, kr = (float(k) for k in veh.roll_stiffness(car))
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
display(Markdown(markdown_table(rows)))
"""),
    md(r"""
## What the numbers say

SUMMARY02
"""),
]

# --------------------------------------------------------------------------------------------
# 03 thesis cases
# --------------------------------------------------------------------------------------------

NB03 = [
    md(r"""
# The thesis's four cases: setup against driver skill

S. Zhang's thesis (2020, ch. 5) drives an understeer and an oversteer setup of the same car
around the Windsor course with drivers whose *internal model* of the car is more or less
accurate, and compares six signals over the lap (SPEC sec. 8):

| case | setups | internal-model multipliers |
|---|---|---|
| 1 | understeer | 1.0, 1.25, 1.5 |
| 2 | oversteer | 1.0, 1.25, 1.5 |
| 3 | understeer vs oversteer | 1.0 |
| 4 | understeer vs oversteer | 1.5 |

The setups differ only in the front share of the total roll stiffness (0.75 and 0.28). The
drivers are the profiles `thesis-1.0`, `thesis-1.25`, `thesis-1.5`: the thesis's own lateral
law (eq. 3.10, in ISO signs),
`delta = L kappa_t - K_us,int (2 xi omega u tan(dpsi) + omega^2 d) + K_p (kappa_t - r / u)`,
with `K_us,int = (m_int / L)(b / C_f - a / C_r) + roll steer` (thesis eq. 3.3) and the
believed mass `m_int = multiplier * m`. The path correction passes through the internal
understeer gradient alone, so a driver with multiplier 1.5 corrects an offset 1.5 times
harder: this is how skill acts in the thesis. The gains are the law's, tuned the thesis's way
(`scripts/tune_driver.py`, docs/driver.md: xi 1.5, omega 5 rad/s, K_p 0); within the thesis's
own gain range (xi 0.3-0.5, omega 1.6-2.0) the car leaves the 7 m wide course, see
docs/driver.md for why. The last section repeats the cases with Heilmeier's form of the law
(the form used before), whose correction barely sees the multiplier.

The signals are those of the thesis's figures 5.1-5.22: lateral offset, steer angle, lateral
velocity, lateral acceleration, yaw rate and tyre utilisation. `studies.thesis` runs the
six laps (one compilation; only parameter values differ) and draws one figure per signal and
case (24 figures); a representative subset is shown here.
"""),
    code(SETUP),
    code(JAX_X64),
    code(
        """
import time

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from diffveh.model import bicycle
from diffveh.driving import driver
from studies import thesis as experiments
from diffveh.plot import lap as plot_lap
from diffveh.io import presets
from diffveh.sim import simulate
from studies.thesis import markdown_table
"""
        + SHOW_HELPER
    ),
    md(r"""
## The six laps

Explicit Euler at 2 ms (the command line's default) with the small settings, RK4 at 1 ms
with the full ones; default speed-profile limits (a_lat 7, brake 7, drive 3 m/s^2).
"""),
    code("""
config = (
    simulate.SimConfig(dt=2e-3, method="euler")
    if SMALL
    else simulate.SimConfig(dt=1e-3, method="rk4")
)
t0 = time.perf_counter()
results, trk = experiments.run_cases(track_name="windsor_f463", config=config)
jax.block_until_ready(results)
wall = time.perf_counter() - t0
print(f"{len(results)} laps of {float(trk.length):.0f} m in {wall:.1f} s (with compilation)")
display(Markdown(markdown_table(experiments.case_table(results))))
"""),
    md(r"""
## What the drivers believe

The understeer gradient of the linear model at static load, and the one each driver's internal
model uses. The linear model takes the axle cornering stiffnesses at static load, which do not
depend on the roll-stiffness distribution, so both setups have the same true `K_us` and the
same internal models: the feedforward cannot tell the setups apart, only the feedback can.
"""),
    code("""
rows = []
for setup in experiments.SETUPS:
    car = presets.get_preset(setup)
    for m in experiments.MULTIPLIERS:
        im = driver.internal_model(car, m)
        rows.append(
            {
                "setup": setup,
                "multiplier": m,
                "believed mass [kg]": round(float(im.mass), 1),
                "K_us true [deg/g]": round(float(bicycle.understeer_gradient_deg_per_g(car)), 4),
                "K_us,int [deg/g]": round(
                    float(im.understeer_gradient()) * bicycle.RAD_PER_MPS2_TO_DEG_PER_G, 4
                ),
            }
        )
display(Markdown(markdown_table(rows)))
"""),
    md(r"""
## Comparison figures

Lateral offset and steer angle for every case (the thesis's main comparison), then the yaw
rate of case 3 and the tyre utilisation of case 4. `case_figures` yields all 24; the others are
closed unseen (`python scripts/thesis_cases.py` writes them all to files).
"""),
    code("""
SHOWN = {f"case{c}_{sig}" for c in (1, 2, 3, 4) for sig in ("offset", "steer")}
SHOWN |= {"case3_yaw_rate", "case4_utilisation"}
stems = []
for stem, fig in experiments.case_figures(results):  # one figure at a time
    stems.append(stem)
    if stem in SHOWN:
        show(fig)
    else:
        plt.close(fig)
print(f"{len(stems)} figures drawn, {len(SHOWN)} shown")
"""),
    md(r"""
## Where the tyres reach their limit

The oversteer setup reaches a tyre utilisation of 1.0 (case table). Per lap: the share of the
records in which the most loaded tyre is above 0.95, which wheel that is most often, and how
often the driver is on the throttle there.
"""),
    code("""
WHEELS = ["FL", "FR", "RL", "RR"]
rows = []
for (setup, mult), r in results.items():
    act = np.asarray(r.active)
    util = np.asarray(r.utilisation)[act]
    pedal = np.asarray(r.pedal)[act]
    hot = util.max(axis=1) > 0.95
    counts = np.bincount(util.argmax(axis=1)[hot], minlength=4)
    rows.append(
        {
            "setup": setup,
            "multiplier": mult,
            "records above 0.95 [%]": round(100 * float(hot.mean()), 2),
            "wheel most often": WHEELS[int(counts.argmax())] if hot.any() else "-",
            "on throttle there [%]": round(100 * float(np.mean(pedal[hot] > 0)), 1)
            if hot.any()
            else "-",
        }
    )
display(Markdown(markdown_table(rows)))
"""),
    md(r"""
## How large are the differences?

For each pair of laps in a case: the largest and the RMS difference of the lateral offset and
of the steer angle, interpolated onto a common distance grid, and the lap-time difference.
"""),
    code("""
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
                "d lap time [s]": round(float(b.lap_time - a.lap_time), 4),
            }
        )
display(Markdown(markdown_table(rows)))
"""),
    md(r"""
## The same cases with Heilmeier's form of the law

Heilmeier et al.'s law passes the correction through `L + K_us u^2 + K_p` rather than
`K_us` alone (docs/driver.md); with its gains (xi 0.8, omega 4, K_p 4), the believed mass
barely matters. The spread of each figure over the three multipliers, per setup and law:
"""),
    code("""
heil, _ = experiments.run_cases(track_name="windsor_f463", config=config, law="heilmeier")
rows = []
for law, res_law in (("thesis", results), ("heilmeier", heil)):
    for setup in experiments.SETUPS:
        laps = [res_law[(setup, m)] for m in experiments.MULTIPLIERS]
        lt = [float(r.lap_time) for r in laps]
        rms = [float(r.rms_offset) for r in laps]
        peak = [float(r.max_abs_offset) for r in laps]
        rows.append(
            {
                "law": law,
                "setup": setup,
                "lap time 1.0 / 1.5 [s]": f"{lt[0]:.3f} / {lt[2]:.3f}",
                "RMS offset 1.0 / 1.25 / 1.5 [m]": " / ".join(f"{v:.3f}" for v in rms),
                "peak offset 1.0 / 1.5 [m]": f"{peak[0]:.3f} / {peak[2]:.3f}",
                "RMS change 1.0 -> 1.5 [%]": round(100 * (rms[2] / rms[0] - 1), 1),
                "all on track": all(
                    bool(r.completed) and not bool(r.off_track) and not bool(r.spun) for r in laps
                ),
            }
        )
display(Markdown(markdown_table(rows)))
"""),
    md(r"""
## What the numbers say

SUMMARY03
"""),
]

# --------------------------------------------------------------------------------------------
# 04 gradients
# --------------------------------------------------------------------------------------------

NB04 = [
    md(r"""
# Gradients of a whole lap

Because every step of the lap is a smooth `jax.numpy` function and the lap is a fixed-length
`lax.scan`, a lap's cost is differentiable in every parameter of the car, the driver and the
speed profile. This notebook computes the gradient of two costs of one lap by reverse-mode
automatic differentiation and checks it against central finite differences:

* the lap time `T` (the finish-line crossing interpolated within its step), and
* the optimiser's default objective (`diffveh.sim.costs.objective` with `CostWeights()`):
  `J = T + 10 s/m * RMS(n) + 1000 1/m^2 * P`, with `RMS(n)` the root mean square of the lateral
  offset over the lap and `P = integral (tau softplus(excess / tau))^2 dt` (`tau` = 0.05 m) the
  smooth track-limit penalty (~0 on track).

The five parameters the optimiser may move (SPEC sec. 7): the front share of the total roll
stiffness (`vehicle.with_roll_front_share`: the anti-roll bars change, the total stays
fixed), the driver gains `xi` (damping of the desired offset decay), `omega` (its natural
frequency) and `K_p` (curvature feedback), and the lateral limit `a_lat_max` of the reference
speed profile.

**Reverse mode**: `jax.jacrev` of `p -> (J, T)` runs the lap forward once and then backward;
`jax.checkpoint` on each step (on by default in `SimConfig`) stores one carry per step and
recomputes the step in the backward pass, which keeps memory below 1 GB at a few times the
forward time (measured below).
**Central differences**: `dJ/dp_i ~ (J(p + h e_i) - J(p - h e_i)) / (2 h)` with
`h = 1e-4 |p_i|`; the truncation error is `O(h^2)`, the rounding error about
`eps |J| / h` (`eps` = 2.2e-16 in float64), both far below the gradients here. Two laps per
parameter.

Why the lap is smooth enough for either: fixed time steps, the pose integrated in track
coordinates (no nearest-point search), the smooth (softmax) gear choice (`smooth_gear=True`),
smooth limits in the tyre, driver and speed profile, and a C1 engine map, clutch and rev
limiter (`diffveh.model.powertrain`), and offset statistics weighted by the time each step spends
before the finish line (the finish-crossing step counts with its fraction), so that the RMS
offset is continuous in the lap time too (see the section on `a_lat_max` below).
"""),
    code(SETUP),
    code(JAX_X64),
    code(
        """
import time

import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import Markdown, display

from diffveh.sim import costs, simulate
from diffveh.driving import driver
from diffveh.io import presets, track_io
from diffveh.driving import speed_profile as sp
from diffveh.model import vehicle as veh
from studies.thesis import markdown_table
"""
        + SHOW_HELPER
    ),
    md(r"""
## The lap as a function of five parameters

Norisring (2.3 km, the shortest shipped circuit) with the small settings, the thesis course
with the full ones; the default car and driver; the settings of the gradient runs:
explicit Euler at 2 ms, smooth gear choice, one record every 50 steps.
"""),
    code("""
TRACK = "Norisring" if SMALL else "windsor_f463"
trk, _ = track_io.load_track(TRACK)
car = presets.get_preset("default")
limits = sp.SpeedProfileParams()
config = simulate.SimConfig(dt=2e-3, method="euler", smooth_gear=True, record_every=50)
n_steps = simulate.n_steps_for(trk, config, limits)
lap = simulate.lap_function(trk, config, n_steps)
print(f"{TRACK}: {float(trk.length):.0f} m, {n_steps} steps of {config.dt * 1e3:g} ms")

NAMES = ["roll_front_share", "xi", "omega", "kp", "a_lat_max"]
UNITS = ["-", "-", "rad/s", "rad m", "m/s^2"]
p0 = jnp.array([float(veh.roll_front_share(car)), 0.8, 4.0, 4.0, float(limits.a_lat_max)])


def lap_costs(p):
    \"\"\"(J, T) of the lap at parameters p = (share, xi, omega, kp, a_lat_max).\"\"\"
    c = veh.with_roll_front_share(car, p[0])
    d = driver.make_driver(c, xi=p[1], omega=p[2], kp=p[3])
    lim = sp.SpeedProfileParams(a_lat_max=p[4])
    res = lap(c, d, lim)
    return jnp.stack([costs.objective(res, costs.CostWeights()), res.lap_time])


forward = jax.jit(lap_costs)
t0 = time.perf_counter()
jt0 = np.asarray(jax.block_until_ready(forward(p0)))
t_compile = time.perf_counter() - t0
t0 = time.perf_counter()
jax.block_until_ready(forward(p0))
t_forward = time.perf_counter() - t0
print(f"J = {jt0[0]:.4f} s, T = {jt0[1]:.4f} s")
print(f"forward lap: first call {t_compile:.1f} s (with compilation), then {t_forward:.2f} s")
"""),
    md(r"""
## Reverse mode
"""),
    code("""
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
"""),
    md(r"""
## Central finite differences
"""),
    code("""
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


rows = []
for i, (n, u) in enumerate(zip(NAMES, UNITS, strict=True)):
    rows.append(
        {
            "parameter": f"{n} [{u}]",
            "value": round(float(p0[i]), 4),
            "dJ/dp AD": f"{jac[0, i]:.6g}",
            "dJ/dp FD": f"{fd[0, i]:.6g}",
            "rel. diff J": f"{rel(jac[0, i], fd[0, i]):.1e}",
            "dT/dp AD": f"{jac[1, i]:.6g}",
            "dT/dp FD": f"{fd[1, i]:.6g}",
            "rel. diff T": f"{rel(jac[1, i], fd[1, i]):.1e}",
        }
    )
display(Markdown(markdown_table(rows)))
"""),
    md(r"""
## `a_lat_max` at four step sizes

The lateral limit of the speed profile moves the whole speed history of the lap, and with it
the lap time, by seconds per m/s^2, far more than any other parameter, so a central
difference's `+-h` can move the finish across several 2 ms steps. The objective stays
continuous there: the RMS offset weights each step by its time before the finish line, the
finish-crossing step with its fraction. Below: the central differences of both costs at four
step sizes beside the reverse-mode values, and how far each step moves the lap time.
"""),
    code("""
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
"""),
    md(r"""
## What a 1 % change is worth

The gradient times 1 % of each parameter's value: the change of the objective and of the lap
time for a 1 % increase (a first-order estimate). Parameters of different units become
comparable this way.
"""),
    code("""
per_pct = jac * np.asarray(p0)[None, :] / 100.0
fig, ax = plt.subplots(figsize=(9, 3.6), constrained_layout=True)
x = np.arange(len(NAMES))
ax.bar(x - 0.2, 1e3 * per_pct[0], width=0.4, label="objective J")
ax.bar(x + 0.2, 1e3 * per_pct[1], width=0.4, label="lap time T")
ax.set_xticks(x, NAMES)
ax.set_ylabel("change per +1 % of the parameter [ms]")
ax.axhline(0, color="0.4", lw=0.6)
ax.grid(alpha=0.3, axis="y")
ax.legend(fontsize=8)
show(fig)
rows = [
    {
        "parameter": n,
        "dJ per +1 % [ms]": round(1e3 * per_pct[0, i], 3),
        "dT per +1 % [ms]": round(1e3 * per_pct[1, i], 3),
    }
    for i, n in enumerate(NAMES)
]
display(Markdown(markdown_table(rows)))
"""),
    md(r"""
## The gradient is the tangent: a scan of the roll-stiffness share

The objective and the lap time at a few front shares around the default, with the tangent
lines that the reverse-mode gradient at the default share predicts.
"""),
    code("""
n_scan = 5 if SMALL else 9
shares = float(p0[0]) + np.linspace(-0.04, 0.04, n_scan)
scan = np.array([np.asarray(forward(p0.at[0].set(s))) for s in shares])
fig, axes = plt.subplots(1, 2, figsize=(11, 3.6), constrained_layout=True)
for k, (ax, label) in enumerate(zip(axes, ["objective J [s]", "lap time T [s]"], strict=True)):
    ax.plot(shares, scan[:, k], "o-", label="laps")
    ax.plot(shares, jt0[k] + jac[k, 0] * (shares - float(p0[0])), "--", label="tangent from AD")
    ax.set_xlabel("front roll-stiffness share [-]")
    ax.set_ylabel(label)
    ax.ticklabel_format(useOffset=False)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
show(fig)
for s_, (j_, t_) in zip(shares, scan, strict=True):
    print(f"share {s_:.3f}: J = {j_:.4f} s, T = {t_:.4f} s")
"""),
    md(r"""
## What the gradients say

SUMMARY04
"""),
]

# --------------------------------------------------------------------------------------------
# 05 setup vs skill
# --------------------------------------------------------------------------------------------

NB05 = [
    md(r"""
# The best setup for each driver, and one for all of them

The thesis's question (SPEC sec. 1), answered beyond the thesis: which setup suits which
driver, found by gradient descent through whole laps. The drivers are the human profiles of
`diffveh.driving.driver.PROFILES` (docs/driver.md gives their sources): a reaction delay, a
neuromuscular steering lag, an internal model that may misjudge the car's mass, and gains
adapted to the delay (a human with a delay keeps its loop gain below what the delay allows,
as the crossover model says).

The setup is the car's six balance levers (docs/physics.md sec. 3b): the front share of the
roll stiffness, the front share of the weight, roll steer front and rear, and lateral-force
compliance steer front and rear. Each driver also tunes its own gains (xi, omega, K_p); its
delay, lag and belief are what it *is*, not what it chooses.

`optimise.population.run_study` does, on the thesis course and from the `understeer` preset
(every profile completes a lap on it; the novice spins the `default` and `oversteer` presets):

1. **one optimisation per profile**, all profiles in one batched computation (`jax.vmap`;
   optax Adam is element-wise, so the rows stay independent), forward-mode gradients through
   the whole lap, the objective `J = T + 10 s/m RMS(n) + 1000 1/m^2 P` of `diffveh optimise`;
2. **a brute-force check** over the roll share, every other parameter at each profile's
   optimum, one batch;
3. **one robust setup**: the levers minimising the *mean* cost over the profiles, each driving
   with its own optimal gains (one batched lap of the whole population per step);
4. **cross costs**: every driver on every driver's optimal setup.

The small settings (`DIFFVEH_NB_SMALL=1`, what CI runs) use two profiles and one step; the
committed outputs are the full settings (`DIFFVEH_NB_SMALL=0`: four profiles, 15 + 12 steps,
a 9-point grid), the same as `python scripts/profile_setup_study.py --out DIR`.
"""),
    code(SETUP),
    code(JAX_X64),
    code(
        """
import time

import matplotlib.pyplot as plt
from IPython.display import Markdown, display

from diffveh.driving import driver as drv
from diffveh.io import presets
from studies.thesis import markdown_table
from optimise import population
from optimise.plots import study_figures
"""
        + SHOW_HELPER
    ),
    md(r"""
## The drivers
"""),
    code("""
rows = []
for p in drv.HUMAN_PROFILES:
    d = drv.make_driver(presets.get_preset("understeer"), profile=p)
    rows.append(
        {
            "profile": p,
            "law": d.law,
            "reaction delay [s]": float(d.reaction_delay_s),
            "steering lag [s]": float(d.steer_lag_s),
            "believed mass [-]": float(d.multipliers.mass),
            "xi / omega / K_p": f"{float(d.xi):g} / {float(d.omega):g} / {float(d.kp):g}",
        }
    )
display(Markdown(markdown_table(rows)))
"""),
    md(r"""
## The study
"""),
    code("""
if SMALL:
    settings = dict(profiles=("machine", "novice"), steps=1, robust_steps=1, grid=3)
else:
    settings = dict(profiles=drv.HUMAN_PROFILES, steps=15, robust_steps=12, grid=9)
t0 = time.perf_counter()
result = population.run_study("windsor_f463", "understeer", progress=False, **settings)
print(f"{result['wall_s']:.0f} s for {settings}")
display(Markdown(population.summary_tables(result)))
"""),
    code("""
conv, bf = study_figures(result)
show(conv)
show(bf)
for p, b in result["brute_force"].items():
    print(
        f"{p}: optimiser's roll share {b['optimiser_share']:.3f}, best of the grid "
        f"{b['best_share']}, within one grid step: {b['within_one_step']}"
    )
"""),
    md(r"""
## What a setup made for one driver costs another

`cross[setup][driver]`: each driver with its own optimal gains on each setup. The regret of a
driver on a setup is its cost there minus its cost on its own optimum.
"""),
    code("""
profiles = result["profiles"]
rows = []
for d in profiles:
    own = result["cross"][d][d]["cost"]
    row = {"driver": d, "own optimum J [s]": round(own, 3)}
    for s_name in [*profiles, "base", "robust"]:
        if s_name not in result["cross"]:
            continue
        lap = result["cross"][s_name][d]
        row[f"on {s_name} setup [s]"] = (
            "own"
            if s_name == d
            else f"{lap['cost'] - own:+.3f}" + ("" if lap["valid"] else " (not valid)")
        )
    rows.append(row)
display(Markdown(markdown_table(rows)))
"""),
    md(r"""
## What the numbers say

SUMMARY05
"""),
]

NOTEBOOKS = {
    "01_quick_start": NB01,
    "02_tyre_and_vehicle": NB02,
    "03_thesis_cases": NB03,
    "04_gradients": NB04,
    "05_setup_vs_skill": NB05,
}

# Closing summaries, written from the executed outputs (see the module docstring).
SUMMARIES = {
    "SUMMARY01": r"""
* The thesis course processes to a 2499.9 m closed lap (501 points in the file, resampled every
  1 m); its tightest corner has `|kappa| = 0.080 1/m`, a radius of about 12.5 m.
* With the default limits (a_lat 7, brake 7, drive 3 m/s^2, v_max 50 m/s) the reference profile
  laps in 118.12 s. The closed-loop lap of the default car with a perfect-knowledge driver
  takes 124.54 s, 5.4 % slower, and is clean: completed, never off track, no spin.
* Why slower than its own reference: the driver's target is the minimum of the reference over
  its preview, so it brakes before the profile does (the target curve lies below the reference
  ahead of every corner), and the cubic pedal law only acts on a speed error: the car runs on
  average 0.36 m/s below its target (RMS error 1.12 m/s). The pedal is above 5 % throttle in
  53 % of the records and above 5 % brake in 26.5 %.
* The path is tight: RMS offset 0.132 m, peak 0.483 m against 3.5 m of half width. The peak
  lateral acceleration, 7.51 m/s^2, slightly exceeds the profile's 7 m/s^2 (transients), and
  the largest tyre utilisation is 0.856: at these limits the tyres keep some grip in reserve.
* Cost on this shared 2-core CPU: 3.8 s for the first call (compilation included), 1.6 s per
  lap of 90 000 Euler steps afterwards.
""",
    "SUMMARY02": r"""
* The implementation reproduces the five spot values of set S1 to 0.1 N.
* Load sensitivity: the lateral friction coefficient falls from 1.118 at 2 kN to 0.824 at 8 kN
  (longitudinal 1.242 to 0.954), and the cornering stiffness grows only from 32.9 to
  89.0 kN/rad while the load quadruples. So an axle loaded 4 + 4 kN gives 8160 N of peak
  lateral force, 2 + 6 kN only 7768 N (-4.8 %) and 1 + 7 kN 7278 N (-10.8 %); its cornering
  stiffness falls from 120.1 to 111.5 and 101.6 kN/rad. Lateral load transfer costs grip.
* Combined slip stays inside the friction ellipse of the pure-slip peaks: the largest
  `(Fx/D_x)^2 + (Fy/D_y)^2` on the 4 deg sweep is 1.0000.
* Circle test: the linear bicycle model gives the same 1.65 deg/g of understeer for all three
  presets (0.41 deg/g of it roll steer, 0.12 rad/rad x 3.45 deg/g of roll; the rest from the
  tyres and the compliance steer), because it takes the cornering stiffnesses at static load
  and cannot see the roll-stiffness distribution. The 10-DOF model, with load transfer,
  understeers slightly more at low lateral acceleration (0.5-2 m/s^2) and in the order of the
  front share: 1.785 deg/g (understeer, share 0.75), 1.75 (default, 0.55), 1.705 (oversteer,
  0.28). Near the limit they part: +9.06, +7.05 and -6.15 deg/g; the oversteer preset's steer
  falls from about 6.5 m/s^2 on and then collapses, the understeer preset's rises steeply.
  The default balance holds the most lateral acceleration, 9.30 m/s^2, against 8.57
  (understeer) and 8.89 (oversteer): each extreme saturates one axle first.
* The roll gradient is 3.45 deg/g for every preset (total roll stiffness fixed at
  85 000 N m/rad), matching the model formula (3.448 deg/g).
* At 4.0 m/s^2 the model's per-wheel load transfer matches the textbook split within 0.7 N on
  every axle (front 1267.9 / 967.0 / 560.8 N against 1267.4 / 966.5 / 560.4 N, rear 554.2 /
  860.2 / 1273.1 N against 554.9 / 860.8 / 1273.7 N): the roll-stiffness share moves load
  transfer between the axles, the jacking fixed point supplies the geometric part.
""",
    "SUMMARY03": r"""
* With the thesis's law (eq. 3.10) and its tuned gains (xi 1.5, omega 5 rad/s, K_p 0), all
  six laps complete on track. The understeer setup laps in 124.758-124.830 s, the oversteer
  setup in 124.763-124.822 s: at each multiplier the two setups differ by 4-8 ms.
* The driver's skill now matters more than the setup. From multiplier 1.0 to 1.5 the RMS
  offset falls by 25 % (understeer, 0.356 to 0.266 m) and 19 % (oversteer, 0.325 to
  0.263 m), the path moves by up to 0.48 m (RMS 9.8 cm), the steer by up to 2.0 deg, and the
  lap time falls by 72 and 59 ms. Understeer against oversteer at the same multiplier moves
  the path by at most 0.16 m (RMS 4.4 cm at 1.0, 2.6 cm at 1.5).
* Why: in the thesis's law the path correction passes through the internal understeer
  gradient alone, `K_us,int omega^2` per metre of offset, and the multiplier scales it
  (1.6496, 2.0621, 2.4745 deg/g): the driver who believes the car heavier corrects harder.
  With Heilmeier's form (last table) the correction passes through `L + K_us,int u^2 + K_p`
  and the same change of multiplier gives only 10.6 % and 9.1 % of RMS offset and 26 and
  33 ms of lap time.
* The understeer car's tyres barely reach 0.95 utilisation (0.08 % of the records at
  multiplier 1.0, none at 1.5). The oversteer car's most loaded tyre is above 0.95 in
  5.8-6.3 % of the records, almost always the rear-left, driven wheel, with the driver on the
  throttle in 81-84 % of those records: with more of the load transfer at the rear, the rear
  tyres run out of grip first when they also drive.
* Within the thesis's own gain range (xi 0.3-0.5, omega 1.6-2.0) the cars leave the 3.5 m
  half-width course: the standing offset of the thesis's law in a steady turn is
  `a_y / omega^2`, 2.2 m at 7 m/s^2 (docs/driver.md).
""",
    "SUMMARY04": r"""
* Reverse-mode AD and central differences (h = 1e-4 of the value) agree for all five
  parameters and both costs, through 75 000 steps of the car, the jacking fixed point, the
  tyres, the driver and the speed profile: to 5e-7 relative or better for four of them
  (worst: the roll-stiffness share's lap-time derivative, 4.6e-7), to 9.0e-5 (objective) and
  8.8e-5 (lap time) for `a_lat_max`. The Jacobian of both costs (two backward passes) cost
  11.0 forward laps in this run, about 5.5 per cost, on a machine shared with other jobs
  (the timings vary from run to run); its first call, compilation included, 25 s.
* `a_lat_max` moves the finish by whole steps, and the objective's differences follow its
  gradient all the same: -3.27877 and -3.27883 at h = 1e-3 and 1e-4 of the value (the lap
  time moves by 23.8 and 2.38 ms, one or more 2 ms steps), -3.27913, the AD value, at 1e-5
  and 1e-6. No jump of the RMS offset where the finish crosses a step boundary: the crossing
  step counts with its fraction. The lap time's own differences lie as close to its gradient
  (-3.39594 and -3.396 against -3.39629), so the remaining ~1e-4 at the larger steps belongs to
  the lap time, not to the offset term.
* What the gradients say about each parameter, at the default setup on Norisring:
  * `a_lat_max` sets the pace: +1 % (0.07 m/s^2) saves 238 ms of lap time (230 ms of
    objective), about 3.3-3.4 s per m/s^2. How hard the reference profile asks is by far the
    strongest lever.
  * `omega` and `xi` trade precision against time: a stiffer offset loop (+1 % `omega`) lowers
    the objective by 8.8 ms (less offset) but costs 2.1 ms of lap time; more damping (+1 %
    `xi`) raises the objective by 2.7 ms but saves 1.7 ms of lap time. A likely reason: a
    looser loop lets the car drift towards the inside of corners, where
    `ds/dt = (...) / (1 - n kappa)` advances faster; the lap time rewards that, the RMS-offset
    term penalises it.
  * `K_p` barely matters here: +1 % changes the objective by 0.28 ms and the lap time by
    -0.10 ms (as the driver tuning found, docs/driver.md).
  * The roll-stiffness share matters little at this lateral limit: +1 % changes the objective
    by +0.13 ms and the lap time by -0.025 ms. The two costs pull in opposite directions: in
    the scan the objective falls towards the lower shares (97.0656 s at 0.51) while the lap
    time stays within 0.4 ms of 95.8805 s from 0.51 to 0.59. Notebook 05 shows that the
    balance matters much more when the driver drives closer to the tyres' limit.
""",
    "SUMMARY05": r"""
* Full settings (four profiles, 15 Adam steps each in one batch, a 9-point grid, 12 robust
  steps; 526 s on the 2-core machine). Every profile found a valid optimum, and each lowered
  its objective from the understeer preset's: machine 125.871 -> 125.224 s, expert 126.206 ->
  125.403, average 129.546 -> 126.243, novice 128.423 -> 126.354.
* A machine can drive any roll split: every share of the range completes, and its objective
  varies by only 14 ms over shares 0.40-0.79. That is why its optimiser's share (0.705) is not
  within a grid step of the grid's best (0.531): the point it stopped at costs 6 ms more on a
  flat surface. Humans cannot: the expert completes the lap from a front share of 0.40 up,
  the average driver from 0.66 (with a window at 0.47), the novice from 0.59. The more limited
  the driver, the more understeer the setup needs just to be drivable, and the novice's
  optimum is the most understeering (share 0.753, weight further back, the least rear roll
  and compliance steer).
* The machine-optimal setup makes the novice spin (so do the expert's and the average
  driver's optima); the novice-optimal setup costs the machine 65 ms (0.05 %) and the expert
  100 ms. The robust setup (share 0.748, close to the novice's) costs the machine 24 ms, the
  expert 44 ms and the novice 105 ms over their own optima, and beats the average driver's own
  optimum by 67 ms (the machine's setup beats the expert's own by 13 ms): the 15-step
  optimisations are not fully converged (every best point is the last step), so their
  objectives would fall by a few more ms; the feasibility boundaries do not depend on that.
* This is the thesis's question answered beyond the thesis: with drivers that have a human's
  delay, lag and belief, the best setup does move with the driver, from "anything" for the
  machine to "clearly understeering" for the novice, and a setup for everyone is set by its
  weakest driver's stability.
""",
}


# --------------------------------------------------------------------------------------------
# Building and executing
# --------------------------------------------------------------------------------------------


def build(stem: str, cells) -> nbformat.NotebookNode:
    nb = new_notebook()
    nb.metadata = {
        "kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
        "language_info": {"name": "python"},
    }
    out = []
    for i, (kind, text) in enumerate(cells):
        for key, value in SUMMARIES.items():
            text = text.replace(key, value.strip())
        cell = new_markdown_cell(text) if kind == "md" else new_code_cell(text)
        cell["id"] = f"{stem[:2]}-{i:02d}"  # stable ids: rebuilding does not churn the diff
        out.append(cell)
    nb.cells = out
    return nb


def ruff_format(paths) -> None:
    ruff = shutil.which("ruff") or str(Path(sys.executable).with_name("ruff"))
    if not Path(ruff).exists() and shutil.which("ruff") is None:
        print("ruff not found: notebooks left as written", file=sys.stderr)
        return
    subprocess.run([ruff, "format", "--quiet", *map(str, paths)], check=True, cwd=ROOT)


def execute(path: Path, full: bool = False) -> float:
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    os.environ["DIFFVEH_NB_SMALL"] = "0" if full else "1"
    client = NotebookClient(
        nb,
        kernel_name="python3",
        timeout=3600 if full else 600,
        record_timing=False,
        resources={"metadata": {"path": str(NB_DIR)}},
    )
    t0 = time.perf_counter()
    client.execute()
    wall = time.perf_counter() - t0
    nbformat.write(nb, path)
    return wall


def keep_outputs(nb, path: Path) -> int:
    """Copy outputs from the existing ``path`` into code cells of ``nb`` with the same id and
    source (markdown edits need no re-execution). Returns the number of cells carried over."""
    if not path.exists():
        return 0
    old = nbformat.read(path, as_version=4)
    by_id = {c.get("id"): c for c in old.cells if c.cell_type == "code"}
    kept = 0
    for cell in nb.cells:
        prev = by_id.get(cell.get("id"))
        if cell.cell_type == "code" and prev is not None and prev.source == cell.source:
            cell.outputs = prev.outputs
            cell.execution_count = prev.execution_count
            kept += 1
    nb.metadata["language_info"] = old.metadata.get("language_info", nb.metadata["language_info"])
    return kept


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("only", nargs="*", help="prefixes of the notebooks to build (default all)")
    parser.add_argument("--execute", action="store_true", help="execute in place (keep outputs)")
    parser.add_argument(
        "--full", action="store_true", help="execute with the full settings (DIFFVEH_NB_SMALL=0)"
    )
    parser.add_argument(
        "--keep-outputs",
        action="store_true",
        help="carry the outputs of unchanged code cells over from the existing files",
    )
    args = parser.parse_args(argv)
    if args.execute and args.keep_outputs:
        parser.error("--execute and --keep-outputs exclude each other")
    NB_DIR.mkdir(exist_ok=True)
    chosen = [s for s in NOTEBOOKS if not args.only or any(s.startswith(p) for p in args.only)]
    for stem in chosen:
        path = NB_DIR / f"{stem}.ipynb"
        # write to a scratch file and format it, so that sources compare equal to the old ones
        scratch = path.with_name(f"{stem}.tmp.ipynb")
        nbformat.write(build(stem, NOTEBOOKS[stem]), scratch)
        ruff_format([scratch])
        nb = nbformat.read(scratch, as_version=4)
        scratch.unlink()
        note = ""
        if args.keep_outputs:
            n_code = sum(c.cell_type == "code" for c in nb.cells)
            note = f", outputs kept for {keep_outputs(nb, path)} of {n_code} code cells"
        nbformat.write(nb, path)
        if args.execute:
            wall = execute(path, full=args.full)
            note = f", executed in {wall:.0f} s, {path.stat().st_size / 1e3:.0f} kB"
        print(f"wrote {path.relative_to(ROOT)}{note}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
