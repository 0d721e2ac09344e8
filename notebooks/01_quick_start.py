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
# # Quick start: one closed-loop lap
#
# This notebook runs the whole diffveh pipeline once: it loads a circuit, computes the reference
# speed profile the driver follows, drives one lap with the 10-DOF car and the preview driver,
# plots the signals the thesis compares, and prints the lap summary. The circuit is
# `windsor_f463`, the course of the Windsor lap simulator used in S. Zhang's 2020 thesis.
#
# The chain of models (every equation, with its source and sign convention, is in
# [docs/physics.md](../docs/physics.md)):
#
# * **Track** (thesis sec. 4.2): the measured centreline is smoothed with a spectral low-pass
#   filter `H(lambda) = exp(-(lambda_c / lambda)^4)`, `lambda_c = 15 m`, and resampled uniformly
#   in arc length `s`; heading `psi_t(s)` and signed curvature `kappa(s)` (positive turning
#   left) come from the filtered spectrum.
# * **Reference speed**: `v = sqrt(a_lat_max / |kappa|)` capped at `v_max`, then a backward
#   braking pass and a forward drive pass `v_next^2 = v^2 + 2 ds a` (thesis eq. 4.1), with the
#   longitudinal limit shared with the lateral one on a friction ellipse.
# * **Driver** (thesis ch. 3, after Heilmeier et al.): preview `5 + 0.5 u` m ahead; steer
#   `delta = L kappa_ref + K_us,int u^2 kappa_ref + K_p (kappa_ref - r / u)` with
#   `kappa_ref = kappa_t - (2 xi omega u sin(dpsi) + omega^2 d) / u^2`; pedal
#   `t = tanh(0.2 e_u^3)` (throttle > 0 > brake).
# * **Vehicle** (thesis ch. 2): six body degrees of freedom and four wheel spins, lumped
#   suspension with roll centres and jacking forces, roll steer and lateral-force compliance
#   steer, Pacejka '89 tyres with combined slip and first-order slip relaxation.
# * **Lap**: the pose is integrated in track (Frenet) coordinates,
#   `ds/dt = (u cos(dpsi) - v sin(dpsi)) / (1 - n kappa)`, `dn/dt = u sin(dpsi) + v cos(dpsi)`,
#   in a fixed-length `lax.scan`; the lap time is the finish-line crossing interpolated within
#   its step.
#
# Conventions: SI units, ISO 8855 axes (x forward, y left, z up), positive steer turns left,
# positive lateral offset is left of the reference line, wheel order FL, FR, RL, RR.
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
from diffveh.driving import speed_profile as sp
from diffveh.io import presets, track_io
from diffveh.model import balance, bicycle
from diffveh.plot import lap as plot_lap
from diffveh.plot import subplots
from diffveh.plot import track as plot_track
from diffveh.sim import engine, metrics, simulate
from studies import notebook_setup
from studies.thesis import markdown_table

# the XLA flag, float64, 72 dpi figures; DIFFVEH_NB_QUICK: "1" (default, CI) quick, "0" full
QUICK = notebook_setup.configure()
print("quick settings" if QUICK else "full settings")

# %% [markdown]
# ## The circuit and its reference speed
#
# `load_track` reads the CSV (racetrack-database or thesis layout), closes the loop, smooths and
# resamples it. The figure shows the circuit coloured by the reference speed, the raw
# three-point curvature of the file's points beside the processed curvature (the smoothing's
# justification, see [docs/smoothing.md](../docs/smoothing.md)), the reference speed with its
# lateral limit, and the track half widths (the file has no widths, so the default half width
# applies on each side).

# %%
TRACK = "windsor_f463"
trk, raw = track_io.load_track(TRACK)
limits = sp.SpeedProfileParams()  # a_lat 7, brake 7, drive 3 m/s^2, v_max 50 m/s
v_ref = sp.speed_profile(trk, limits)
t_ref = float(sp.profile_lap_time(trk, v_ref))
k_max = float(np.max(np.abs(trk.curvature)))
half_width = float(min(np.min(trk.w_left), np.min(trk.w_right)))
print(
    f"{TRACK}: {len(raw.xy)} points in the file, {float(trk.length):.1f} m closed length, "
    f"{trk.n_points} samples every {float(trk.ds):.3f} m"
)
print(f"max |curvature| {k_max:.4f} 1/m, smallest half width {half_width:.2f} m")
print(f"reference-profile lap time {t_ref:.2f} s")
display(plot_track.track_figure(trk, raw, limits, v_ref))

# %% [markdown]
# ## Car and driver
#
# The `default` preset is a BMW 320i chassis (CommonRoad vehicle 2) with the Chrono sedan
# powertrain and Pacejka '89 tyre set S1 on all four wheels (10 % more cornering stiffness at
# the rear); with its roll steer and compliance steer it understeers in the linear range (its
# gradient is in the table below). The `understeer` and `oversteer` presets differ from it only
# in the front share of the total roll stiffness (0.75 and 0.28 instead of 0.55); a fourth,
# `oversteer-linear` (mass centre moved back, softer rear tyres), oversteers already in the
# linear range. The driver's skill multiplier scales the mass of its internal yaw-plane model
# (1.0 = perfect knowledge).

# %%
car = presets.get_preset("default")
drv = driver.make_driver(car, skill=1.0)
rows = [
    {"quantity": "mass [kg]", "value": round(float(car.mass), 1)},
    {"quantity": "a, b [m]", "value": f"{float(car.a):.3f}, {float(car.b):.3f}"},
    {
        "quantity": "front roll-stiffness share [-]",
        "value": round(float(balance.roll_front_share(car)), 3),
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

# %% [markdown]
# ## One lap
#
# `simulate_lap` compiles the lap once per (track size bucket, settings) and then runs it; the
# second call below only runs. The quick settings use the command line's default scheme (explicit
# Euler at 2 ms); the full settings use RK4 at 1 ms.

# %%
config = (
    simulate.SimConfig(dt=2e-3, method="euler")
    if QUICK
    else simulate.SimConfig(dt=1e-3, method="rk4")
)
t0 = time.perf_counter()
res = jax.block_until_ready(engine.simulate_lap(car, drv, trk, limits, config))
t_first = time.perf_counter() - t0
t0 = time.perf_counter()
res = jax.block_until_ready(engine.simulate_lap(car, drv, trk, limits, config))
t_second = time.perf_counter() - t0
n_steps = simulate.n_steps_for(trk, config, limits)
print(f"{n_steps} steps of {config.dt * 1e3:g} ms ({config.method})")
print(f"first call (compile + run) {t_first:.1f} s, second call (run) {t_second:.2f} s")

# %%
summary = metrics.lap_summary(res)
summary["reference_profile_lap_time_s"] = round(t_ref, 4)
display(Markdown(markdown_table([{"quantity": k, "value": v} for k, v in summary.items()])))

# %% [markdown]
# ## The thesis's signals over the lap
#
# Left: the path coloured by speed (red dot: start). Right, against distance: lateral offset
# from the reference line, road-wheel steer angle, lateral velocity, lateral acceleration, yaw
# rate and the largest of the four tyre utilisations (used over available grip).

# %%
plot_lap.lap_figure(res, trk, f"{TRACK}, default car, driver skill 1.0")

# %% [markdown]
# ## Speed against the reference, and the pedal
#
# The driver's target is the smooth minimum of the reference speed over its preview points, so
# it brakes before the reference profile does; the pedal is `tanh(0.2 e_u^3)` of the speed
# error (throttle > 0, brake < 0).

# %%
act = np.asarray(res.history.active)
s = np.asarray(res.history.s)[act]
fig, (ax1, ax2) = subplots(2, 1, figsize=(11, 5.5), sharex=True, constrained_layout=True)
ax1.plot(np.asarray(trk.s), np.asarray(v_ref) * 3.6, lw=0.8, color="0.6", label="reference")
ax1.plot(s, np.asarray(res.history.v_target)[act] * 3.6, lw=0.8, label="driver's target (preview)")
ax1.plot(s, np.asarray(res.history.speed)[act] * 3.6, lw=1.0, label="car, u")
ax1.set_ylabel("speed [km/h]")
ax1.legend(fontsize=8)
ax1.grid(alpha=0.3)
ax2.plot(s, np.asarray(res.history.pedal)[act], lw=0.8)
ax2.set_ylabel("pedal t [-]")
ax2.set_xlabel("distance s [m]")
ax2.grid(alpha=0.3)
display(fig)
speed_err = np.asarray(res.history.v_target)[act] - np.asarray(res.history.speed)[act]
rms_err = float(np.sqrt(np.mean(speed_err**2)))
pedal = np.asarray(res.history.pedal)[act]
throttle_pct = 100 * float(np.mean(pedal > 0.05))
brake_pct = 100 * float(np.mean(pedal < -0.05))
print(f"speed error v_target - u: mean {speed_err.mean():.3f} m/s, RMS {rms_err:.3f} m/s")
print(f"records with throttle > 5 %: {throttle_pct:.1f} %")
print(f"records with brake > 5 %: {brake_pct:.1f} %")

# %% [markdown]
# ## What the numbers say
#
# Rendered from the results above.

# %%
t_lap = float(res.summary.lap_time)
clean = (
    bool(res.summary.completed) and not bool(res.summary.off_track) and not bool(res.summary.spun)
)
a_y_max = summary["max_lateral_acceleration_mps2"]
u_max = summary["max_tyre_utilisation"]
mean_err = float(speed_err.mean())
lines = [
    f"* The thesis course processes to a {float(trk.length):.1f} m closed lap ({len(raw.xy)} "
    f"points in the file, resampled every {float(trk.ds):.3g} m); its tightest corner has "
    f"`|kappa| = {k_max:.3f} 1/m`, a radius of about {1 / k_max:.1f} m.",
    f"* With the default limits (a_lat {float(limits.a_lat_max):g}, brake "
    f"{float(limits.a_brake_max):g}, drive {float(limits.a_drive_max):g} m/s^2, v_max "
    f"{float(limits.v_max):g} m/s) the reference profile laps in {t_ref:.2f} s. The closed-loop "
    f"lap of the default car with a perfect-knowledge driver ({config.method}, "
    f"{config.dt * 1e3:g} ms) takes {t_lap:.2f} s, {abs(100 * (t_lap / t_ref - 1)):.1f} % "
    f"{'slower' if t_lap > t_ref else 'faster'}, and is "
    + (
        "clean: completed, never off track, no spin."
        if clean
        else f"not clean (completed {bool(res.summary.completed)}, "
        f"off track {bool(res.summary.off_track)}, spun {bool(res.summary.spun)})."
    ),
    "* The driver's target is the minimum of the reference over its preview, so it brakes "
    "before the profile does (the target curve lies below the reference ahead of every corner), "
    "and the cubic pedal law only acts on a speed error: the car runs on average "
    f"{abs(mean_err):.2f} m/s {'below' if mean_err > 0 else 'above'} its target (RMS error "
    f"{rms_err:.2f} m/s). The pedal is above 5 % throttle in {throttle_pct:.1f} % of the records "
    f"and above 5 % brake in {brake_pct:.1f} %.",
    f"* The path: RMS offset {summary['rms_offset_m']:.3f} m, peak "
    f"{summary['max_abs_offset_m']:.3f} m against {half_width:.1f} m of half width. The peak "
    f"lateral acceleration, {a_y_max:.2f} m/s^2, "
    + (
        f"exceeds the profile's {float(limits.a_lat_max):g} m/s^2 (transients)"
        if a_y_max > float(limits.a_lat_max)
        else f"stays within the profile's {float(limits.a_lat_max):g} m/s^2"
    )
    + f", and the largest tyre utilisation is {u_max:.3f}"
    + (": at these limits the tyres keep some grip in reserve." if u_max < 0.95 else "."),
    f"* Cost on this machine: {t_first:.1f} s for the first call (compilation included), "
    f"{t_second:.1f} s per lap of {n_steps} {config.method} steps afterwards.",
]
display(Markdown("\n".join(lines)))

# %% [markdown]
# Next: [02_tyre_and_vehicle](02_tyre_and_vehicle.ipynb) looks at the tyre and the steady-state
# handling of the presets; [04_gradients](04_gradients.ipynb) differentiates this lap.
