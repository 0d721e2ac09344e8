"""The optimiser: bounds, convergence, best result, results file round trip, resume, CLI input."""

import argparse
import itertools
import json
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffveh
from diffveh.driving import speed_profile as sp
from diffveh.model import balance
from diffveh.sim import parameters as P
from optimise import results as rio
from optimise import space as S
from optimise.adam import Adam, best_entry, lr_schedule, zero_non_finite
from optimise.problem import GRAD_CONFIG
from optimise.run import SetupOptimiser

LIMITS = sp.SpeedProfileParams(a_lat_max=7.0, v_max=30.0)


@pytest.fixture(scope="module")
def car():
    return diffveh.get_preset("default")


# ------------------------------------------------------------------------------ space
def test_bounds_are_the_documented_ones(car):
    b = P.bounds(car)
    lo, hi = b["roll_front_share"]
    a_lo, a_hi = balance.achievable_roll_share_range(car)
    assert lo == max(0.25, a_lo) and hi == min(0.85, a_hi)
    assert b["xi"] == (0.2, 3.0) and b["omega"] == (0.1, 5.0) and b["kp"] == (0.0, 20.0)
    assert b["a_lat_max"] == (4.0, 10.0)
    for n in ("a_lat_max", "a_brake_max", "a_drive_max"):  # inside the profile's own bounds
        assert sp.BOUNDS[n][0] <= b[n][0] < b[n][1] <= sp.BOUNDS[n][1]


def test_sigmoid_map_round_trip_and_stays_in_the_box(car):
    space = S.Space.create(P.NAMES, car)
    x = np.array([0.6, 0.8, 4.0, 4.0, 7.0, 7.0, 3.0])
    np.testing.assert_allclose(space.from_unconstrained(space.to_unconstrained(x)), x, rtol=1e-12)
    for z in (-1e3, -40.0, 0.0, 40.0, 1e3):
        xx = np.asarray(space.from_unconstrained(jnp.full(7, z)))
        assert space.contains(xx)
    with pytest.raises(ValueError, match="kp = 25 is outside its bounds"):
        space.check([0.6, 0.8, 4.0, 25.0, 7.0, 7.0, 3.0])


def test_apply_sets_every_parameter(car):
    from diffveh.driving import driver as drv

    d = diffveh.make_driver(car, skill=1.25)
    vals = {
        "roll_front_share": 0.4,
        "xi": 1.1,
        "omega": 2.5,
        "kp": 6.0,
        "a_lat_max": 8.0,
        "a_brake_max": 6.0,
        "a_drive_max": 2.0,
    }
    c2, d2, l2 = P.apply(vals, car, d, LIMITS)
    assert float(balance.roll_front_share(c2)) == pytest.approx(0.4)
    assert (d2.xi, d2.omega, d2.kp) == (1.1, 2.5, 6.0)
    assert (l2.a_lat_max, l2.a_brake_max, l2.a_drive_max, l2.v_max) == (8.0, 6.0, 2.0, 30.0)
    assert P.current_values(c2, d2, l2) == pytest.approx(vals)
    # the internal model is built from the car driven: a heavier car, the same relative
    # belief (believed / true mass)
    c3, d3, _ = P.apply({"mass": 1500.0}, car, d, LIMITS)
    assert float(drv.internal_model(c3, d3.multipliers).mass) == pytest.approx(1.25 * 1500.0)
    # the delay, the lag and the multipliers are sweep/optimiser leaves too
    _, d4, _ = P.apply(
        {"reaction_delay_s": 0.2, "steer_lag_s": 0.1, "multiplier_c_rear": 0.9}, car, d, LIMITS
    )
    assert (d4.reaction_delay_s, d4.steer_lag_s) == (0.2, 0.1)
    assert (d4.multipliers.c_rear, d4.multipliers.mass) == (0.9, 1.25)
    with pytest.raises(ValueError, match="unknown parameter"):
        P.apply({"nope": 1.0}, car, d, LIMITS)


# ------------------------------------------------------------------------------ Adam (cheap)
def _quadratic(target):
    target = jnp.asarray(target)

    def loss(x):
        c = 1.0 + jnp.sum((x - target) ** 2)
        return c, {"completed": jnp.asarray(True), "off_track": jnp.asarray(False)}

    return loss


def test_adam_never_leaves_the_box_even_with_a_huge_step(car):
    space = S.Space.create(["roll_front_share", "kp", "a_lat_max"], car)
    # optimum far outside the box in every coordinate, learning rate absurdly large
    adam = Adam(_quadratic([5.0, -30.0, 50.0]), space, lr=50.0)
    run = adam.run((), 25, adam.init([0.5, 4.0, 7.0]), progress=False, tol=0.0)
    assert len(run.history) == 25
    for h in run.history:
        assert space.contains(space.vector(h["params"])), h["params"]
    last = space.vector(run.history[-1]["params"])
    np.testing.assert_allclose(last, [space.hi[0], space.lo[1], space.hi[2]], atol=1e-6)


def test_adam_converges_and_stops_early(car):
    space = S.Space.create(["xi", "omega"], car)
    adam = Adam(_quadratic([1.3, 2.2]), space, lr=0.2)
    run = adam.run((), 400, adam.init([0.5, 4.0]), progress=False, tol=1e-6, patience=3)
    assert run.status == "converged" and len(run.history) < 400
    np.testing.assert_allclose(space.vector(run.best["params"]), [1.3, 2.2], atol=2e-3)
    assert run.best["cost"] == min(h["cost"] for h in run.history)
    # forward mode takes the same path
    adam_f = Adam(_quadratic([1.3, 2.2]), space, lr=0.2, grad_mode="forward")
    run_f = adam_f.run((), 10, adam_f.init([0.5, 4.0]), progress=False, tol=0.0)
    for a, b in zip(run.history[:10], run_f.history, strict=True):
        assert a["params"] == pytest.approx(b["params"], rel=1e-12)


def test_progress_into_a_log_is_one_plain_line_per_step(car, capsys):
    """Issue 27, case 14: stderr not a terminal (a log file) gets a line per step, not the
    progress bar's carriage-return frames."""
    space = S.Space.create(["xi", "omega"], car)
    adam = Adam(_quadratic([1.3, 2.2]), space, lr=0.2)
    adam.run((), 3, adam.init([0.5, 4.0]), progress=True, tol=0.0, label="skill 1 ")
    err = capsys.readouterr().err
    assert "\r" not in err
    lines = err.strip().splitlines()
    assert [ln.split(":")[0] for ln in lines] == [f"skill 1 step {i}/3" for i in (1, 2, 3)]
    assert all(" cost " in ln for ln in lines)


def test_best_ignores_invalid_laps():
    hist = [
        {"step": 0, "cost": 3.0, "completed": True, "off_track": False},
        {"step": 1, "cost": 1.0, "completed": True, "off_track": True},
        {"step": 2, "cost": 2.0, "completed": True, "off_track": False},
        {"step": 3, "cost": 0.5, "completed": False, "off_track": False},
        {"step": 4, "cost": 0.1, "completed": True, "off_track": False, "spun": True},
    ]
    assert best_entry(hist)["step"] == 2
    assert best_entry(hist[1:2]) is None


def test_nonfinite_gradient_components_do_not_move_the_point(car):
    space = S.Space.create(["xi", "omega"], car)

    def loss(x):
        return x[0] ** 2 + jnp.sqrt(-1.0 + 0.0 * x[1]), {}

    adam = Adam(loss, space, lr=0.1)
    run = adam.run((), 3, adam.init([1.0, 2.0]), progress=False, tol=0.0)
    assert not run.history[0]["grad_finite"]
    assert run.history[0]["grad"]["omega"] is None  # strict JSON: no NaN
    assert run.history[-1]["params"]["omega"] == pytest.approx(2.0)
    assert run.history[-1]["params"]["xi"] < 1.0
    # the guard in the optimiser's chain said so, and Adam's moments stayed finite
    assert Adam.found_non_finite(run.state)
    leaves = jax.tree_util.tree_leaves(run.state.opt_state)
    assert all(np.all(np.isfinite(np.asarray(v, dtype=float))) for v in leaves)
    finite = Adam(_quadratic([1.3, 2.2]), space, lr=0.1)
    run_f = finite.run((), 2, finite.init([0.5, 4.0]), progress=False, tol=0.0)
    assert run_f.history[-1]["grad_finite"] and not Adam.found_non_finite(run_f.state)


def test_guard_zeroes_only_the_non_finite_components():
    guard = zero_non_finite()
    state = guard.init(None)
    g, state = guard.update(jnp.array([1.5, jnp.nan, -2.0, jnp.inf, -jnp.inf]), state)
    np.testing.assert_array_equal(np.asarray(g), [1.5, 0.0, -2.0, 0.0, 0.0])
    assert bool(state.found_non_finite)
    g, state = guard.update(jnp.array([1.5, -2.0]), state)  # a finite step clears the flag
    np.testing.assert_array_equal(np.asarray(g), [1.5, -2.0])
    assert not bool(state.found_non_finite)
    tree = {"a": jnp.array([jnp.nan, 1.0]), "b": jnp.array(3.0)}
    g, state = guard.update(tree, state)
    assert np.asarray(g["a"]).tolist() == [0.0, 1.0] and float(g["b"]) == 3.0
    assert bool(state.found_non_finite)


def _bumpy(x):
    # not separable, not quadratic: every entry of the gradient depends on both parameters
    return jnp.sin(3.0 * x[0]) * x[1] + 0.5 * x[1] ** 2 + jnp.exp(0.3 * x[0] * x[1]), {}


@pytest.mark.parametrize("mode", ["reverse", "forward"])
def test_gradient_in_z_is_the_derivative_of_the_bounded_loss(car, mode):
    """The optimiser's gradient in the unconstrained z equals central finite differences of
    loss(from_unconstrained(z)) (float64), and its dcost/dx those of loss(x): the sigmoid's
    chain rule, width of the box included, is right in both gradient modes."""
    space = S.Space.create(["xi", "omega"], car)  # boxes of width 2.8 and 4.9
    adam = Adam(_bumpy, space, lr=0.1, grad_mode=mode)

    def central(f, p, h=1e-6):
        return [(f(p + h * e) - f(p - h * e)) / (2 * h) for e in np.eye(p.size)]

    def loss_z(z):
        return float(_bumpy(space.from_unconstrained(jnp.asarray(z)))[0])

    def loss_x(x):
        return float(_bumpy(jnp.asarray(x))[0])

    for z in ([0.3, -1.2], [2.5, 1.0], [-4.0, 6.0]):
        z = np.array(z)
        cost, _, x, g_x, g_z = adam.evaluate(z)
        assert float(cost) == pytest.approx(loss_z(z), rel=1e-14)
        np.testing.assert_allclose(np.asarray(g_z), central(loss_z, z), rtol=1e-7, atol=1e-9)
        x = np.asarray(x)
        np.testing.assert_allclose(np.asarray(g_x), central(loss_x, x), rtol=1e-7, atol=1e-9)
    # and the update uses it: Adam's first step moves z by lr against the sign of dcost/dz
    state = adam.init([1.0, 2.0])
    g_z = np.asarray(adam.evaluate(state.z)[4])
    new = adam.step(state, ())[0]
    np.testing.assert_allclose(
        np.asarray(new.z) - np.asarray(state.z), -0.1 * np.sign(g_z), rtol=1e-6
    )


def test_lr_schedule_half_cosine_from_lr_to_lr_final():
    sched = lr_schedule(0.2, 0.05, steps=9)  # steps 0..8 of a 9-step run
    assert float(sched(0)) == pytest.approx(0.2, rel=1e-14)
    assert float(sched(4)) == pytest.approx(0.125, rel=1e-14)  # half way: the mean
    assert float(sched(2)) == pytest.approx(0.05 + 0.15 * 0.5 * (1 + np.cos(np.pi / 4)))
    assert float(sched(8)) == pytest.approx(0.05, rel=1e-14)  # the last step of the run
    assert float(sched(30)) == pytest.approx(0.05, rel=1e-14)  # and after it
    vals = [float(sched(i)) for i in range(9)]
    assert np.all(np.diff(vals) < 0)
    assert float(lr_schedule(0.1, 0.3, steps=3)(2)) == pytest.approx(0.3)  # may also rise
    with pytest.raises(ValueError, match="final learning rate"):
        lr_schedule(0.1, 0.0, steps=3)


def test_learning_rate_in_the_state_sets_the_step_without_recompiling(car):
    space = S.Space.create(["xi", "omega"], car)
    traces = []  # one entry per trace of the loss: a new program would need a new trace

    def loss(x):
        traces.append(1)
        return _bumpy(x)

    adam = Adam(loss, space, lr=0.1)
    state = adam.init([1.0, 2.0])
    big = adam.step(adam.set_lr(state, 0.3), ())[0]
    n_traced = len(traces)
    small = adam.step(adam.set_lr(state, 0.03), ())[0]
    dz_big = np.asarray(big.z) - np.asarray(state.z)
    dz_small = np.asarray(small.z) - np.asarray(state.z)
    np.testing.assert_allclose(dz_big, 10.0 * dz_small, rtol=1e-12)
    assert Adam.current_lr(adam.set_lr(state, 0.3)) == 0.3
    # a scheduled run records each step's rate, and one compilation served every rate
    sched = lr_schedule(0.3, 0.03, steps=5)
    run = adam.run((), 5, state, tol=0.0, progress=False, lr_schedule=sched)
    assert [h["lr"] for h in run.history] == pytest.approx([float(sched(i)) for i in range(5)])
    assert len(traces) == n_traced == 1
    with pytest.raises(ValueError, match="learning rate"):
        adam.set_lr(state, -1.0)


def test_progress_bar_on_stderr_only_when_asked_and_ctrl_c_ends_cleanly(car, capsys, monkeypatch):
    space = S.Space.create(["xi", "omega"], car)
    adam = Adam(_quadratic([1.3, 2.2]), space, lr=0.2)
    adam.run((), 3, adam.init([0.5, 4.0]), tol=0.0, progress=False)
    out = capsys.readouterr()
    assert out.out == "" and out.err == ""
    adam.run((), 3, adam.init([0.5, 4.0]), tol=0.0, progress=True, label="bowl ")
    out = capsys.readouterr()
    assert out.out == "" and "bowl" in out.err and "3/3" in out.err and "best" in out.err
    real_step = adam.step
    calls = {"n": 0}

    def flaky(state, args):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real_step(state, args)

    monkeypatch.setattr(adam, "step", flaky)
    run = adam.run((), 10, adam.init([0.5, 4.0]), tol=0.0, progress=True)
    assert run.status == "interrupted" and len(run.history) == 2 and run.state.step == 2
    assert run.best is run.history[1]
    assert "2/10" in capsys.readouterr().err


def test_optimiser_state_json_round_trip(car):
    space = S.Space.create(["xi", "omega"], car)
    adam = Adam(_quadratic([1.3, 2.2]), space, lr=0.2)
    run = adam.run((), 4, adam.init([0.5, 4.0]), progress=False, tol=0.0)
    text = json.dumps(adam.state_to_json(run.state))
    back = adam.state_from_json(json.loads(text))
    assert back.step == 4
    np.testing.assert_array_equal(np.asarray(back.z), np.asarray(run.state.z))
    for a, b in zip(
        jax.tree_util.tree_leaves(back.opt_state),
        jax.tree_util.tree_leaves(run.state.opt_state),
        strict=True,
    ):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    other = S.Space.create(["xi"], car)
    with pytest.raises(ValueError, match="parameters stored"):
        Adam(_quadratic([1.0]), other).state_from_json(json.loads(text))
    # a results file written before the finite-gradient guard had a state still resumes
    old = json.loads(text)
    assert old["opt_state_leaves"][0] is False  # the guard's leaf comes first
    old["opt_state_leaves"] = old["opt_state_leaves"][1:]
    back_old = adam.state_from_json(old)
    for a, b in zip(
        jax.tree_util.tree_leaves(back_old.opt_state),
        jax.tree_util.tree_leaves(back.opt_state),
        strict=True,
    ):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    old["opt_state_leaves"] = old["opt_state_leaves"][1:]
    with pytest.raises(ValueError, match="does not match an Adam state"):
        adam.state_from_json(old)


def test_problem_steps_at_the_slowest_limits_of_the_box(car, make_stadium):
    import dataclasses

    from optimise.problem import LapProblem

    trk = make_stadium(straight=10.0, radius=100.0)  # mostly corner: its time is the grip's
    prob = LapProblem.create(trk, car, LIMITS, ["xi", "a_lat_max"])
    slow = dataclasses.replace(LIMITS, a_lat_max=prob.space.bounds_dict()["a_lat_max"][0])
    assert prob.n_steps == diffveh.n_steps_for(trk, GRAD_CONFIG, slow)
    # the lower lateral limit (4 m/s^2 against the base 7) needs a longer step budget
    assert prob.n_steps > diffveh.n_steps_for(trk, GRAD_CONFIG, LIMITS)
    fixed = LapProblem.create(trk, car, LIMITS, ["xi", "omega"])  # no limit moved: the base's
    assert fixed.n_steps == diffveh.n_steps_for(trk, GRAD_CONFIG, LIMITS)


# ------------------------------------------------------------------------------ real laps
@pytest.fixture(scope="module")
def opt(car, stadium):
    cfg = GRAD_CONFIG.__class__(**{**GRAD_CONFIG.__dict__, "t_max": 30.0})
    return SetupOptimiser.create(
        "stadium",
        track=stadium,
        car=car,
        names=["roll_front_share", "a_lat_max"],
        limits=LIMITS,
        lr=0.1,
        grad_mode="forward",
        config=cfg,
    )


@pytest.fixture(scope="module")
def straight_run(opt, tmp_path_factory):
    out = tmp_path_factory.mktemp("opt") / "run4"
    return opt.run(skill=1.0, steps=4, out_dir=out, tol=0.0, progress=False), out


def test_optimise_writes_results_and_improves(straight_run):
    res, out = straight_run
    data = json.loads((out / "results.json").read_text())
    assert data["format"] == rio.FORMAT and data["status"] == "max_steps"
    assert len(data["history"]) == 4 and data["state"]["step"] == 4
    assert data["initial"]["params"]["a_lat_max"] == pytest.approx(7.0)
    # every Adam step (lr 0.1 in the unconstrained space) goes downhill on this smooth
    # problem, so the best is a later step and clearly below the start (not merely <=,
    # which the start itself satisfies)
    costs = [h["cost"] for h in data["history"]]
    assert all(b < a for a, b in itertools.pairwise(costs)), costs
    assert data["best"]["step"] > 0 and data["best"]["cost"] == pytest.approx(min(costs))
    assert data["best"]["cost"] < (1.0 - 1e-3) * data["initial"]["cost"]
    assert data["best"]["lap"]["completed"] and not data["best"]["lap"]["off_track"]
    assert data["best"]["lap_time_s"] < data["initial"]["lap_time_s"]  # a_lat_max goes up
    for key, name in (
        ("convergence_plot", "convergence.png"),
        ("before_plot", "lap_before.png"),
        ("after_plot", "lap_after.png"),
    ):
        assert data["files"][key] == str(out / name) and (out / name).stat().st_size > 1000
    assert res["files"]["results"] == str(out / "results.json")
    assert not (out / rio.CHECKPOINT).exists()
    for h in data["history"]:
        assert set(h) >= {"step", "params", "cost", "costs", "lap_time", "completed", "off_track"}


def test_refuses_to_overwrite_results(opt, straight_run):
    _, out = straight_run
    before = (out / "results.json").read_bytes()
    with pytest.raises(FileExistsError, match="already exists"):
        opt.run(skill=1.0, steps=1, out_dir=out, progress=False)
    assert (out / "results.json").read_bytes() == before


def test_a_failed_final_write_keeps_the_checkpoint_and_saves_elsewhere(
    opt, tmp_path, monkeypatch, capsys
):
    """Issue 27, cases 1 and 10: the final ``results.json`` cannot be written (a full disk, a
    name taken meanwhile): the checkpoint stays, the results go to a new name that is
    printed, and the run returns them (before: the checkpoint was deleted first or the run
    raised after all its steps)."""

    def full(out_dir, results):
        raise OSError(f"{out_dir}/results.json: cannot write it (No space left on device)")

    monkeypatch.setattr(rio, "write_results", full)
    out = tmp_path / "full"
    res = opt.run(skill=1.0, steps=1, out_dir=out, tol=0.0, plots=False, checkpoint_every=1)
    assert "No space left" in res["write_error"]
    assert (out / rio.CHECKPOINT).exists()  # kept
    saved = out / "results-1.json"
    assert res["files"]["results"] == str(saved)
    assert json.loads(saved.read_text())["state"]["step"] == 1
    assert f"saved them to {saved}" in capsys.readouterr().err
    assert not (out / rio.LOCK).exists()  # the claim is released


def test_a_figure_that_fails_leaves_the_ones_written_listed(opt, tmp_path, monkeypatch):
    """Issue 27, case 10: a full disk while the figures are written: the results still list
    the figures that were written before it (before: none were listed)."""
    from diffveh.io import output

    real = output.save_figure

    def fail_after_the_first(fig, path, **kw):
        if not path.name.startswith("convergence"):
            raise OSError(f"{path}: cannot write it (No space left on device)")
        return real(fig, path, **kw)

    monkeypatch.setattr(output, "save_figure", fail_after_the_first)
    out = tmp_path / "figs"
    with pytest.raises(OSError, match="No space left"):
        opt.run(skill=1.0, steps=1, out_dir=out, tol=0.0, progress=False)
    data = json.loads((out / "results.json").read_text())
    assert data["files"]["convergence_plot"] == str(out / "convergence.png")
    assert "before_plot" not in data["files"] and "No space left" in data["plot_error"]


def test_resume_continues_exactly(opt, straight_run, tmp_path):
    res4, _ = straight_run
    first = opt.run(
        skill=1.0, steps=2, out_dir=tmp_path / "a", tol=0.0, progress=False, plots=False
    )
    data, path = rio.read_results(tmp_path / "a")
    assert data["state"]["step"] == 2
    cont = opt.run(
        skill=1.0,
        steps=2,
        out_dir=tmp_path / "b",
        resume=data,
        resumed_from=str(path),
        tol=0.0,
        progress=False,
        plots=False,
    )
    assert cont["resumed_from"] == str(path) and cont["state"]["step"] == 4
    assert [h["step"] for h in cont["history"]] == [0, 1, 2, 3]
    for a, b in zip(cont["history"], res4["history"], strict=True):
        assert a["params"] == pytest.approx(b["params"], rel=1e-10)
        assert a["cost"] == pytest.approx(b["cost"], rel=1e-10)
    assert cont["initial"]["params"] == first["initial"]["params"]
    # the resumed folder is untouched
    assert json.loads((tmp_path / "a" / "results.json").read_text()) == data


def test_interrupt_keeps_the_results_so_far(opt, tmp_path, monkeypatch):
    real_step = opt.adam.step
    calls = {"n": 0}

    def flaky(state, args):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real_step(state, args)

    monkeypatch.setattr(opt.adam, "step", flaky)
    with pytest.raises(KeyboardInterrupt):
        opt.run(skill=1.0, steps=10, out_dir=tmp_path / "c", progress=False, checkpoint_every=1)
    data = json.loads((tmp_path / "c" / "results.json").read_text())
    assert data["status"] == "interrupted" and len(data["history"]) == 2
    assert data["best"] is not None and data["state"]["step"] == 2


def test_checkpoint_is_written_while_running(opt, tmp_path, monkeypatch):
    seen = []
    real = rio.write_checkpoint

    def spy(out_dir, results):
        seen.append(len(results["history"]))
        return real(out_dir, results)

    monkeypatch.setattr(rio, "write_checkpoint", spy)
    opt.run(
        skill=1.0,
        steps=2,
        out_dir=tmp_path / "d",
        progress=False,
        checkpoint_every=1,
        plots=False,
        tol=0.0,
    )
    assert seen == [1, 2]
    _, path = rio.read_results(tmp_path / "d")
    assert path.name == "results.json"


def test_read_results_rejects_other_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="--resume"):
        rio.read_results(tmp_path / "nothing")
    (tmp_path / "results.json").write_text('{"format": "other"}')
    with pytest.raises(ValueError, match="not a diffveh optimisation results file"):
        rio.read_results(tmp_path)
    (tmp_path / "results.json").write_text("{not json")
    with pytest.raises(ValueError, match="not a readable JSON"):
        rio.read_results(tmp_path)


# ------------------------------------------------------------------------------ CLI input
def _parser():
    from diffveh.cli import opt as cli_opt

    parser = argparse.ArgumentParser(prog="diffveh")
    cli_opt.register(parser.add_subparsers(dest="command", required=True))
    return parser


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (
            ["sweep", "--track", "windsor_f463", "--param", "roll_share=0.3:0.7:3"],
            "unknown parameter 'roll_share'",
        ),
        (
            ["sweep", "--track", "windsor_f463", "--param", "roll_front_share=0.3:0.7"],
            "--param 'roll_front_share=0.3:0.7': expected NAME=LO:HI:N",
        ),
        (
            ["sweep", "--track", "windsor_f463", "--param", "roll_front_share=0.1:0.7:3"],
            "--param roll_front_share: roll_front_share = 0.1 is outside its bounds",
        ),
        (
            ["sweep", "--track", "windsor_f463", "--param", "xi=0.5:1:3", "--driver-skill", "1,0"],
            "--driver-skill: skill multiplier 0 is outside [0.25, 4]",
        ),
        (["sweep", "--track", "windsor_f463"], "--param: give at least one"),
        (
            ["sweep", "--track", "windsor_f463", "--param", "xi=1", "--plot", "x.txt"],
            "--plot x.txt: expected a file name ending in .png",
        ),
        (
            ["optimise", "--track", "windsor_f463", "--params", "xi,bogus", "--out", "X"],
            "--params: unknown parameter 'bogus'",
        ),
        (["optimise", "--track", "windsor_f463", "--params", "xi,xi", "--out", "X"], "given twice"),
        (
            ["optimise", "--track", "windsor_f463", "--driver-skill", "-1", "--out", "X"],
            "--driver-skill: skill multiplier -1 is outside [0.25, 4]",
        ),
        (["optimise", "--track", "windsor_f463", "--lr", "0", "--out", "X"], "--lr 0.0"),
        (["optimise", "--out", "X"], "--track: required"),
        (
            ["optimise", "--track", "windsor_f463", "--a-lat-max", "99", "--out", "X"],
            "--a-lat-max 99: expected a value in [1, 30] [m/s^2]",
        ),
    ],
)
def test_cli_bad_input_raises_value_error_naming_the_flag(argv, match, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = _parser().parse_args(argv)
    with pytest.raises(ValueError, match=re.escape(match)):
        args.func(args)


def test_cli_optimise_refuses_existing_results_and_missing_resume(tmp_path):
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "results.json").write_text("{}")
    args = _parser().parse_args(
        ["optimise", "--track", "windsor_f463", "--out", str(tmp_path / "old")]
    )
    with pytest.raises(FileExistsError, match="already exists"):
        args.func(args)
    args = _parser().parse_args(
        ["optimise", "--resume", str(tmp_path / "none"), "--out", str(tmp_path / "new")]
    )
    with pytest.raises(FileNotFoundError, match="--resume"):
        args.func(args)


def test_cli_resume_refuses_conflicting_flags(straight_run, tmp_path):
    _, out = straight_run
    data = json.loads((out / "results.json").read_text())
    assert data["track"] == "stadium"
    args = _parser().parse_args(
        ["optimise", "--resume", str(out), "--driver-skill", "1.5", "--out", str(tmp_path / "n")]
    )
    with pytest.raises(ValueError, match=r"--driver-skill 1\.5: the run in"):
        args.func(args)


def test_main_cli_exit_status_2_when_wired(tmp_path, capsys):
    from diffveh.cli import app as cli  # the main parser lives in diffveh.cli.app

    parser = cli.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    assert "sweep" in sub.choices and "optimise" in sub.choices
    code = cli.main(["sweep", "--track", "windsor_f463", "--param", "bogus=1:2:3"])
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("diffveh: error: --param: unknown parameter 'bogus'")


# ------------------------------------------------------------------------------ CLI end to end
@pytest.mark.slow
def test_cli_sweep_and_optimise_end_to_end(tmp_path, capsys, stadium_csv):
    csv = stadium_csv
    args = _parser().parse_args(
        [
            "sweep",
            "--track",
            str(csv),
            "--param",
            "roll_front_share=0.4:0.6:2",
            "--driver-skill",
            "1.0,1.5",
            "--v-max",
            "30",
            "--json",
            "--plot",
            str(tmp_path / "sweep.png"),
        ]
    )
    assert args.func(args) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [(r["roll_front_share"], r["driver_skill"]) for r in rows] == [
        (0.4, 1.0),
        (0.4, 1.5),
        (0.6, 1.0),
        (0.6, 1.5),
    ]
    assert all(r["completed"] for r in rows) and (tmp_path / "sweep.png").is_file()

    out1, out2 = tmp_path / "o1", tmp_path / "o2"
    args = _parser().parse_args(
        [
            "optimise",
            "--track",
            str(csv),
            "--params",
            "roll_front_share,a_lat_max",
            "--steps",
            "2",
            "--v-max",
            "30",
            "--out",
            str(out1),
            "--no-plots",
            "--json",
        ]
    )
    assert args.func(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["steps_done"] == 2 and summary["best"] is not None
    args = _parser().parse_args(
        ["optimise", "--resume", str(out1), "--steps", "1", "--out", str(out2), "--no-plots"]
    )
    assert args.func(args) == 0
    data = json.loads((out2 / "results.json").read_text())
    assert data["state"]["step"] == 3 and len(data["history"]) == 3
    assert data["resumed_from"] == str(out1 / "results.json")
    assert data["base"]["limits"]["v_max"] == 30.0
