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
# # The best setup for each driver, and one for all of them
#
# The thesis's question, answered beyond the thesis: which setup suits which driver, found by
# gradient descent through whole laps. The drivers are the human profiles of
# `diffveh.driving.driver.PROFILES` (docs/driver.md gives their sources): a reaction delay, a
# neuromuscular steering lag, an internal model that may misjudge the car's mass, and gains
# adapted to the delay (a human with a delay keeps its loop gain below what the delay allows,
# as the crossover model says).
#
# The setup is the car's six balance levers (docs/physics.md sec. 3a): the front share of the
# roll stiffness, the front share of the weight, roll steer front and rear, and lateral-force
# compliance steer front and rear. Each driver also tunes its own gains (xi, omega, K_p); its
# delay, lag and belief are what it *is*, not what it chooses.
#
# `optimise.population.run_study` does, on the thesis course and from the `understeer` preset
# (every profile completes a lap on it; the novice spins the `default` and `oversteer` presets):
#
# 1. **one optimisation per profile**, all profiles in one batched computation (`jax.vmap`;
#    optax Adam is element-wise, so the rows stay independent), forward-mode gradients through
#    the whole lap, the objective `J = T + 10 s/m RMS(n) + 1000 1/m^2 P` of `diffveh optimise`;
# 2. **a brute-force check** over the roll share, every other parameter at each profile's
#    optimum, one batch;
# 3. **one robust setup**: the levers minimising the *mean* cost over the profiles, each driving
#    with its own optimal gains (one batched lap of the whole population per step);
# 4. **cross costs**: every driver on every driver's optimal setup.
#
# The quick settings (`DIFFVEH_NB_QUICK=1`, the default, what CI runs) use two profiles, one
# Adam step and a 3-point grid: they show the study running, not its answer. The full settings
# (`DIFFVEH_NB_QUICK=0`: four profiles, 15 + 12 steps, a 9-point grid) are the same as
# `python studies/profile_setup_study.py --out DIR`, whose results docs/driver.md discusses
# ([README](README.md)). Every number quoted in the text comes from a code cell's output.

# %%
# %matplotlib inline
import itertools

from IPython.display import Markdown, display

from diffveh.driving import driver as drv
from diffveh.io import presets
from optimise import population
from optimise.plots import study_figures
from studies import notebook_setup
from studies.thesis import markdown_table

# the XLA flag, float64, 72 dpi figures; DIFFVEH_NB_QUICK: "1" (default, CI) quick, "0" full
QUICK = notebook_setup.configure()
print("quick settings" if QUICK else "full settings")

# %% [markdown]
# ## The drivers

# %%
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

# %% [markdown]
# ## The study

# %%
if QUICK:
    settings = dict(profiles=("machine", "novice"), steps=1, robust_steps=1, grid=3)
else:
    settings = dict(profiles=drv.HUMAN_PROFILES, steps=15, robust_steps=12, grid=9)
result = population.run_study("windsor_f463", "understeer", progress=False, **settings)
print(f"{result['wall_s']:.0f} s for {settings}")
display(Markdown(population.summary_tables(result)))

# %%
conv, bf = study_figures(result)
display(conv)
display(bf)
for p, b in result["brute_force"].items():
    best_share = "none valid" if b["best_share"] is None else f"{b['best_share']:.3f}"
    print(
        f"{p}: optimiser's roll share {b['optimiser_share']:.3f}, best of the grid "
        f"{best_share}, within one grid step: {b['within_one_step']}"
    )

# %% [markdown]
# ## What a setup made for one driver costs another
#
# `cross[setup][driver]`: each driver with its own optimal gains on each setup. The regret of a
# driver on a setup is its cost there minus its cost on its own optimum.

# %%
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

# %% [markdown]
# ## What the numbers say
#
# Rendered from the results above.

# %%
st = result["settings"]
cross = result["cross"]
grid_n = st["grid"]


def steps(n):
    return f"{n} Adam step{'' if n == 1 else 's'}"


def regret_ms(setup, d):
    """Driver d's cost on ``setup`` over its cost on its own optimum [ms], or None (not valid)."""
    lap = cross[setup][d]
    return 1e3 * (lap["cost"] - cross[d][d]["cost"]) if lap["valid"] else None


TOL_MS = 0.05  # regrets below this are reported as none


def regret_text(setup, d):
    r = regret_ms(setup, d)
    if r is None:
        return f"is not drivable for the {d} (lap not valid)"
    if abs(r) < TOL_MS:
        return f"changes the {d}'s cost by less than {TOL_MS:g} ms"
    return f"{'costs' if r >= 0 else 'saves'} the {d} {abs(r):.3g} ms"


lines = [
    f"* Settings: {len(profiles)} profiles ({', '.join(profiles)}), {steps(st['steps'])} "
    f"each in one batch, a {grid_n}-point grid, {steps(st['robust_steps'])} of the robust setup; "
    f"{result['wall_s']:.0f} s on this machine. Every profile found a valid optimum; from the "
    "understeer preset's objective: "
    + ", ".join(
        f"{p} {result['history'][p][0]['cost']:.3f} -> {result['best'][p]['cost']:.3f} s"
        for p in profiles
    )
    + ".",
]
first_valid = {}
for p in profiles:
    b = result["brute_force"][p]
    ok = [s for s, lap in zip(b["shares"], b["laps"], strict=True) if lap["valid"]]
    costs_ok = [lap["cost"] for lap in b["laps"] if lap["valid"]]
    first_valid[p] = min(ok) if ok else None
    where = (
        "at every share of the grid"
        if len(ok) == grid_n
        else "at no share of the grid"
        if not ok
        else f"only at the share {ok[0]:.2f}"
        if len(ok) == 1
        else f"at every share from {ok[0]:.2f} up"
        if ok == b["shares"][-len(ok) :]
        else "at the shares " + ", ".join(f"{s:.2f}" for s in ok)
    )
    text = f"* The {p} completes the lap {where}"
    if len(ok) > 1:
        text += f"; its objective varies by {1e3 * (max(costs_ok) - min(costs_ok)):.0f} ms there"
    if b["best_share"] is not None:
        text += (
            f". Its optimiser's share ({b['optimiser_share']:.3f}) is "
            + ("" if b["within_one_step"] else "not ")
            + f"within a grid step of the grid's best ({b['best_share']:.3f})"
        )
    lines.append(text + ".")
order = [first_valid[p] for p in profiles]
if len(profiles) > 1 and all(v is not None for v in order):
    rising = all(a <= b for a, b in itertools.pairwise(order)) and order[-1] > order[0]
    if rising:
        lines.append(
            "* The more limited the driver, the higher the front roll share it needs just to "
            f"complete the lap ({', '.join(f'{p} from {first_valid[p]:.2f}' for p in profiles)})."
        )
lines.append("* Cross costs, each driver on another's optimal setup against its own optimum:")
for s_name in profiles:
    lines.append(
        f"  * the {s_name}-optimal setup "
        + ", ".join(regret_text(s_name, d) for d in profiles if d != s_name)
        + "."
    )
if "robust" in cross:
    rb = result["robust"]["best"]["params"]
    lines.append(
        f"* The robust setup (roll share {rb['roll_front_share']:.3f}) "
        + ", ".join(regret_text("robust", d) for d in profiles)
        + " against their own optima."
    )
negative = [(s, d) for s in [*profiles, "robust"] if s in cross for d in profiles if s != d]
negative = [(s, d) for s, d in negative if (regret_ms(s, d) or 0.0) < -TOL_MS]
last_step = all(result["best"][p]["step"] == st["steps"] for p in profiles)
if negative or last_step:
    lines.append(
        "* The optimisations are not converged: "
        + (
            "every best point is the last step"
            if last_step
            else "some best points are earlier steps"
        )
        + (
            ", and " + ", ".join(f"the {s} setup beats the {d}'s own optimum" for s, d in negative)
            if negative
            else ""
        )
        + f" ({steps(st['steps'])})."
    )
if QUICK:
    lines.append(
        "* These are the quick settings: the study runs end to end, but one step from the "
        "preset answers nothing about the best setup. `DIFFVEH_NB_QUICK=0` runs the full study; "
        "docs/driver.md discusses its results."
    )
display(Markdown("\n".join(lines)))

# %% [markdown]
# The thesis's question, which setup suits which driver, is answered here by the cross costs and
# the brute-force feasibility of each profile: with the full settings they show how far the
# best setup moves with the driver's delay, lag and belief (docs/driver.md).
