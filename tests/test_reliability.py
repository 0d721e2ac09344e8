"""Reliability of the lap and sweep commands (issue 14): chunked runs and Ctrl-C, flags that
mean one thing each, output paths checked before the run, size checks, strict JSON.

Each test names the case of the issue it covers; each failed on the code before the fix (the
lap ran as one program that Ctrl-C could not stop, ``completed`` was the only flag, a lap
that did not finish had the budget as its lap time, output paths were checked only when
written, nothing estimated a run's size).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import jax
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from diffveh.cli.app import main
from diffveh.driving import centreline, driver
from diffveh.driving.speed_profile import SpeedProfileParams
from diffveh.io import output, presets
from diffveh.sim import chunked, engine, metrics, simulate


def _strict(text: str):
    def bad(token):
        raise ValueError(f"non-strict JSON token {token}")

    return json.loads(text, parse_constant=bad)


def _one_error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("diffveh: error:")]
    assert len(errors) == 1, err
    return errors[0]


def _write_track(path, xy, width=4.0):
    with open(path, "w") as fh:
        fh.write("x_m,y_m,w_tr_right_m,w_tr_left_m\n")
        for x, y in xy:
            fh.write(f"{x:.6f},{y:.6f},{width},{width}\n")
    return str(path)


def _hairpin_xy(radius=3.0, straight=150.0):
    """Two straights joined by hairpins of ``radius`` (too tight for the car at speed)."""
    pts = [(x, -radius) for x in np.arange(0.0, straight, 2.0)]
    a = np.linspace(-np.pi / 2, np.pi / 2, 12, endpoint=False)
    pts += list(zip(straight + radius * np.cos(a), radius * np.sin(a), strict=True))
    pts += [(x, radius) for x in np.arange(straight, 0.0, -2.0)]
    a = np.linspace(np.pi / 2, 3 * np.pi / 2, 12, endpoint=False)
    pts += list(zip(radius * np.cos(a), radius * np.sin(a), strict=True))
    return pts


@pytest.fixture(scope="module")
def ring_csv(tmp_path_factory):
    xy = centreline.circle_points(50.0, 100)
    return _write_track(tmp_path_factory.mktemp("ring") / "ring.csv", xy)


@pytest.fixture(scope="module")
def ring():
    xy = centreline.circle_points(50.0, 100)
    return centreline.process(xy, np.full(100, 4.0), np.full(100, 4.0), correct_widths=False)


# ----------------------------------------------------------------------- chunked runs


def test_run_chunks_stops_on_interrupt_with_consistent_records():
    calls = []

    def advance(c):
        calls.append(c)
        if c == 3:
            raise KeyboardInterrupt
        return c + 1, np.full(2, c)

    carry, recs, interrupted = chunked.run_chunks(advance, 0, 10, done=lambda c: False)
    assert interrupted
    assert carry == 3  # the last complete carry
    assert [int(r[0]) for r in recs] == [0, 1, 2]  # one record set per completed chunk
    carry, recs, interrupted = chunked.run_chunks(advance, 0, 10, done=lambda c: c >= 2)
    assert not interrupted and carry == 2 and len(recs) == 2  # stops once done


def test_assemble_fills_the_unreached_records_with_the_frozen_one():
    recs = [{"a": np.array([1.0, 2.0])}, {"a": np.array([3.0, 4.0])}]
    out = chunked.assemble(recs, {"a": np.array(9.0)}, 7)
    np.testing.assert_array_equal(out["a"], [1, 2, 3, 4, 9, 9, 9])
    out = chunked.assemble(recs, {"a": np.array(9.0)}, 3)  # cut at n_records
    np.testing.assert_array_equal(out["a"], [1, 2, 3])
    batch = [{"a": np.ones((2, 3))}]
    out = chunked.assemble(batch, {"a": np.array([5.0, 6.0])}, 5, axis=1)
    np.testing.assert_array_equal(out["a"][:, 3:], [[5, 5], [6, 6]])


@pytest.mark.slow
def test_chunked_lap_is_the_lap_of_simulate_lap_and_stops_when_interrupted(ring):
    car = presets.default_car()
    d = driver.make_driver(car)
    limits, cfg = SpeedProfileParams(), simulate.SimConfig()
    n = simulate.n_steps_for(ring, cfg, limits)
    full = engine.simulate_lap(car, d, ring, limits, cfg)
    lap = engine.ChunkedLap(car, d, ring, limits, cfg, n, records_per_chunk=37)
    run = lap.run(car, d, ring, limits)
    assert not run.interrupted and run.n_chunks < lap.n_chunks  # stopped at the finish
    np.testing.assert_allclose(
        float(run.result.summary.lap_time), float(full.summary.lap_time), atol=1e-9
    )
    for name in ("s", "offset", "speed", "yaw_rate", "fz", "active"):
        np.testing.assert_allclose(
            np.asarray(getattr(run.result.history, name), float),
            np.asarray(getattr(full.history, name), float),
            atol=1e-8,
            err_msg=name,
        )
    for f in ("completed", "valid", "rms_offset", "max_abs_offset", "track_limit_penalty"):
        np.testing.assert_allclose(
            float(getattr(run.result.summary, f)), float(getattr(full.summary, f)), atol=1e-9
        )

    def stop_after_two(k, carry):
        if k == 2:
            raise KeyboardInterrupt

    part = lap.run(car, d, ring, limits, on_chunk=stop_after_two)
    assert part.interrupted and part.n_chunks == 2
    assert part.steps_run == 2 * 37 * cfg.record_every
    active = np.asarray(part.result.history.active)
    assert active[: 2 * 37].all() and not active[2 * 37 :].any()
    assert not bool(part.result.summary.completed) and not bool(part.result.summary.valid)
    # the partial summary covers the distance driven so far
    np.testing.assert_allclose(
        float(part.result.summary.distance), float(np.asarray(full.history.s)[2 * 37]), rtol=0.02
    )


def _interrupt_after(monkeypatch, n_chunks: int, sig: int | None = None):
    """Make the n-th chunk of any chunked run end with a KeyboardInterrupt (as Ctrl-C), or
    with the signal ``sig`` raised, with chunks short enough that a lap of the test ring
    takes several."""
    real = chunked.run_chunks
    monkeypatch.setattr(chunked, "CHUNK_STEPS", 1000)

    def run_chunks(advance, carry, total, *, done, on_chunk=None, **kw):
        def on(k, c):
            if on_chunk is not None:
                on_chunk(k, c)
            if k == n_chunks:
                if sig is not None:
                    signal.raise_signal(sig)  # the command line's handler raises
                raise KeyboardInterrupt

        return real(advance, carry, total, done=done, on_chunk=on, **kw)

    monkeypatch.setattr(chunked, "run_chunks", run_chunks)


def test_lap_interrupted_writes_a_partial_result_marked_interrupted(
    ring_csv, tmp_path, monkeypatch, capsys
):
    _interrupt_after(monkeypatch, 2)
    out = tmp_path / "res"
    rc = main(["lap", "--track", ring_csv, "--json", "--out", str(out)])
    printed = _strict(capsys.readouterr().out)
    assert rc == 130
    assert printed["status"] == "interrupted"
    assert printed["lap_time_s"] is None and not printed["completed"] and not printed["valid"]
    assert printed["verdict"].startswith("invalid: interrupted at s = ")
    saved = _strict((out / "lap.json").read_text())
    assert saved["status"] == "interrupted" and saved["steps_run"] == printed["steps_run"]
    assert (out / "lap.csv").stat().st_size > 0


def test_lap_stopped_by_sigterm_keeps_its_partial_result_and_exits_143(
    ring_csv, tmp_path, monkeypatch, capsys
):
    """Issue 27, case 4: SIGTERM (``timeout``, a container stop, a batch scheduler) ended a lap
    at once with status 143, nothing kept; now it is handled like Ctrl-C."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals are delivered to the main thread only")
    _interrupt_after(monkeypatch, 2, signal.SIGTERM)
    out = tmp_path / "term"
    rc = main(["lap", "--track", ring_csv, "--json", "--out", str(out)])
    printed = _strict(capsys.readouterr().out)
    assert rc == 143
    assert printed["status"] == "interrupted" and printed["lap_time_s"] is None
    assert _strict((out / "lap.json").read_text())["status"] == "interrupted"


@settings(
    max_examples=6,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    k=st.integers(min_value=1, max_value=5),
    sig=st.sampled_from([signal.SIGINT, signal.SIGTERM, signal.SIGHUP]),
)
def test_a_signal_at_any_chunk_keeps_a_consistent_partial_lap(ring_csv, tmp_path, capsys, k, sig):
    """Issue 27 (property suite: signals during runs): whichever chunk a handled signal lands
    in, the lap stops there with the signal's status, and the printed and the saved partial
    results agree."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals are delivered to the main thread only")
    out = tmp_path / f"sig-{k}-{int(sig)}"
    with pytest.MonkeyPatch.context() as mp:
        _interrupt_after(mp, k, sig)
        rc = main(["lap", "--track", ring_csv, "--json", "--out", str(out)])
    printed = _strict(capsys.readouterr().out)
    assert rc == 128 + sig
    assert printed["status"] == "interrupted" and not printed["valid"]
    assert 0 < printed["steps_run"] <= k * 1000
    saved = _strict((out / "lap.json").read_text())
    assert saved["steps_run"] == printed["steps_run"] and saved["status"] == "interrupted"


def test_lap_json_names_the_files_that_belong_to_it(ring_csv, tmp_path, capsys):
    """Issue 27, case 14: ``lap.json`` lists its CSV and figure (it was written first)."""
    out = tmp_path / "named"
    (out).mkdir()
    (out / "lap.csv").write_text("the user's")  # taken: the lap's CSV goes beside it
    rc = main(["lap", "--track", ring_csv, "--json", "--out", str(out), "--plot",
               str(tmp_path / "lap.png")])  # fmt: skip
    assert rc == 0
    printed = _strict(capsys.readouterr().out)
    saved = _strict((out / "lap.json").read_text())
    assert saved["csv_file"] == str(out / "lap-1.csv") == printed["csv_file"]
    assert saved["plot_file"] == str(tmp_path / "lap.png") == printed["plot_file"]
    assert printed["json_file"] == str(out / "lap.json")
    assert (out / "lap.csv").read_text() == "the user's"


@pytest.mark.slow
def test_sweep_interrupted_prints_partial_rows(ring_csv, monkeypatch, capsys):
    _interrupt_after(monkeypatch, 1)
    rc = main(["sweep", "--track", ring_csv, "--param", "roll_front_share=0.4,0.6", "--json"])
    rows = _strict(capsys.readouterr().out)
    assert rc == 130
    assert len(rows) == 2 and all(r["status"] == "interrupted" for r in rows)
    assert all(r["lap_time_s"] is None and not r["valid"] for r in rows)
    # an unfinished lap ranks at the track's crawl budget (its length at 8 m/s + 20 s, to
    # whole 30 s) + 10 s/m x its widest half-width, whatever the setup
    import math

    import diffveh

    track, _ = diffveh.load_track(ring_csv)
    crawl = 30.0 * math.ceil((float(track.length) / 8.0 + 20.0) / 30.0)
    half = max(float(np.max(track.w_left)), float(np.max(track.w_right)))
    for r in rows:  # (the budget rounds up to whole records: < 0.2 s)
        assert r["rank_cost"] == pytest.approx(crawl + 10.0 * half, abs=0.2)


def _sigint_when(cmd, marker: str, timeout=300.0):
    """Start ``cmd``, send SIGINT once ``marker`` shows on its stderr; (rc, seconds from the
    signal to the exit, stdout, stderr)."""
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    err = []
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        line = p.stderr.readline()
        if not line:
            break
        err.append(line)
        if marker in line:
            break
    else:
        p.kill()
        pytest.fail(f"{marker!r} never showed: {''.join(err)}")
    time.sleep(1.0)  # well inside the run
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    out, rest = p.communicate(timeout=60)
    return p.returncode, time.monotonic() - t0, out, "".join(err) + rest


@pytest.mark.slow
def test_ctrl_c_stops_a_long_lap_within_two_seconds_and_keeps_it(tmp_path):
    # 1.8 million steps of 0.1 ms (about 15 s of simulation): before, Ctrl-C printed
    # "interrupted" and the process ran on to the end of the lap
    cmd = [sys.executable, "-m", "diffveh.cli", "lap", "--track", "windsor_f463"]
    cmd += ["--dt", "1e-4", "--json", "--out", str(tmp_path / "r")]
    rc, seconds, out, err = _sigint_when(cmd, "simulating")
    assert rc == 130, err
    assert seconds < 2.0, (seconds, err)
    res = _strict(out)
    assert res["status"] == "interrupted" and 0 < res["steps_run"] < 1_800_000
    assert _strict((tmp_path / "r" / "lap.json").read_text())["status"] == "interrupted"


def test_ctrl_c_raised_where_python_ignores_it_still_stops(tmp_path):
    """A Ctrl-C whose KeyboardInterrupt lands in a garbage-collection callback (as JAX's
    runs in the main thread while it compiles) is ignored by Python; the watchdog ends the
    process anyway (seen in CI: the lap went on and printed its result)."""
    script = tmp_path / "swallow.py"
    script.write_text(
        "import gc, signal, time\n"
        "from diffveh.cli.interrupt import watchdog\n"
        "def cb(phase, info):\n"
        "    if phase == 'start' and not fired:\n"
        "        fired.append(1)\n"
        "        signal.raise_signal(signal.SIGINT)\n"
        "        sum(range(1000))  # the handler runs here, inside the callback\n"
        "fired = []\n"
        "with watchdog():\n"
        "    gc.callbacks.append(cb)\n"
        "    gc.collect()\n"
        "    gc.callbacks.remove(cb)\n"
        "    time.sleep(3.0)\n"
        "    print('finished')\n"
    )
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 130, p.stderr
    assert "finished" not in p.stdout and "interrupted" in p.stderr
    assert time.monotonic() - t0 < 30.0  # not the 3 s sleep after a long import: it stopped


@pytest.mark.slow
def test_ctrl_c_while_compiling_stops_within_two_seconds():
    cmd = [sys.executable, "-m", "diffveh.cli", "lap", "--track", "windsor_f463", "--json"]
    rc, seconds, out, err = _sigint_when(cmd, "compiling")
    assert rc == 130, err
    assert seconds < 2.0, (seconds, err)
    assert out == ""  # nothing was done, nothing is claimed
    assert "interrupted" in err


# ----------------------------------------------------------------------- flags


@pytest.fixture(scope="module")
def hairpin_laps(tmp_path_factory):
    """Laps on a track with 3 m hairpins (the car cannot follow them): the default car, and
    a car with its mass centre 2.5 m high (static stability factor 1.0), which diverges."""
    folder = tmp_path_factory.mktemp("hairpin")
    track = _write_track(folder / "hairpin3.csv", _hairpin_xy(), width=2.5)
    tall = folder / "tall.toml"  # the highest mass centre a file may give on a 5 m track
    tall.write_text("cg_height_m = 2.5\ntrack_front_m = 5.0\ntrack_rear_m = 5.0\n")
    return track, tall


def test_lap_off_track_is_completed_but_not_valid(hairpin_laps, tmp_path, capsys):
    track, _ = hairpin_laps
    rc = main(["lap", "--track", track, "--json"])
    res = _strict(capsys.readouterr().out)
    assert rc == 0
    assert res["completed"] and res["off_track"]  # crossed the line, but off the track
    assert not res["valid"]
    assert res["verdict"] == f"invalid: off track at s = {res['off_track_at_m']} m"
    assert res["lap_time_s"] is not None  # it finished: its time is reported, flagged
    rc = main(["lap", "--track", track])
    text = capsys.readouterr().out
    assert "invalid: off track at s = " in text and "valid (" not in text


def test_lap_that_does_not_finish_has_no_lap_time(hairpin_laps, capsys):
    track, tall = hairpin_laps
    rc = main(["lap", "--track", track, "--vehicle", str(tall), "--json"])
    res = _strict(capsys.readouterr().out)
    assert rc == 0
    assert not res["completed"] and not res["valid"]
    assert res["lap_time_s"] is None  # before: the 30 s budget as if it were a lap time
    assert res["verdict"].startswith("invalid: not finished")
    # the run stopped where the car was lost, not 1e11 m away
    assert res["distance_m"] is not None and abs(res["distance_m"]) < 2_000


def test_plot_title_says_why_a_lap_is_invalid(ring):
    from diffveh.plot import lap as plot_lap

    car = presets.default_car()
    d = driver.make_driver(car)
    res = engine.simulate_lap(car, d, ring)
    # the same lap marked off track at 123.4 m (the figure reads only the summary)
    s = jax.tree_util.tree_map(np.asarray, res.summary)
    s = type(s)(**{**vars(s), "off_track": np.bool_(True), "off_track_s": np.float64(123.4)})
    s = type(s)(**{**vars(s), "valid": np.bool_(False)})
    fig = plot_lap.lap_figure(type(res)(history=res.history, summary=s), ring, "ring")
    titles = [ax.get_title() for ax in fig.axes]
    assert any("invalid: off track at s = 123.4 m" in t for t in titles), titles
    fig = plot_lap.lap_figure(res, ring, "ring")
    assert any(t.endswith(", valid") for t in (ax.get_title() for ax in fig.axes))


def test_valid_means_completed_on_track_not_spun_finite():
    t_budget = 100.0
    m = metrics.init(np.float64(t_budget))
    base = dict(dt=0.1, dpsi=0.0, ay=0.0, utilisation=np.zeros(4), frac=1.0, finite=True)
    m1 = metrics.update(m, t=50.0, s=10.0, n=0.0, excess=-1.0, crossed=True, **base)
    assert bool(metrics.finalise(m1, 10.0, t_budget).valid)
    off = metrics.update(m, t=1.0, s=5.0, n=3.0, excess=1.0, crossed=False, **base)
    off = metrics.update(off, t=50.0, s=10.0, n=0.0, excess=-1.0, crossed=True, **base)
    s = metrics.finalise(off, 10.0, t_budget)
    assert bool(s.completed) and not bool(s.valid)
    spin = metrics.update(
        m, t=1.0, s=5.0, n=0.0, excess=-1.0, crossed=False, **{**base, "dpsi": 2.0}
    )
    spin = metrics.update(spin, t=50.0, s=10.0, n=0.0, excess=-1.0, crossed=True, **base)
    assert not bool(metrics.finalise(spin, 10.0, t_budget).valid)
    # a car that turned round while sliding along the track: small heading error, moving
    # backwards along its own axis
    back = metrics.update(m, t=1.0, s=5.0, n=0.0, excess=-1.0, crossed=False, u=-3.0, **base)
    assert bool(metrics.finalise(back, 5.0, t_budget).spun)
    slow = metrics.update(m, t=1.0, s=5.0, n=0.0, excess=-1.0, crossed=False, u=-0.5, **base)
    assert not bool(metrics.finalise(slow, 5.0, t_budget).spun)  # rolling back at rest
    unfinished = metrics.finalise(m, 3.0, t_budget)
    assert not bool(unfinished.completed) and not bool(unfinished.valid)


# ----------------------------------------------------------------------- output paths


def _no_lap(monkeypatch):
    def refuse(*a, **k):
        raise AssertionError("the lap was compiled before the inputs were checked")

    monkeypatch.setattr(engine.ChunkedLap, "__init__", refuse)
    monkeypatch.setattr(chunked, "run_chunks", refuse)


@pytest.mark.parametrize(
    "extra, expected",
    [
        (["--json", "--plot", "/proc/x.png"], "--plot /proc/x.png: cannot create files in /proc"),
        (["--plot", "{tmp}/missing/x.png"], "does not exist"),
        (["--plot", "{tmp}/x.txt"], "expected a file name ending in .png"),
        (["--out", "{tmp}/existing.txt"], "is an existing file; expected a folder"),
        (["--plot", "{tmp}/fig.png"], "is a folder"),
    ],
)
def test_lap_output_paths_are_checked_before_the_run(
    extra, expected, tmp_path, monkeypatch, capsys
):
    (tmp_path / "existing.txt").write_text("mine\n")
    (tmp_path / "fig.png").mkdir()
    _no_lap(monkeypatch)
    extra = [e.replace("{tmp}", str(tmp_path)) for e in extra]
    rc = main(["lap", "--track", "windsor_f463", *extra])
    err = capsys.readouterr().err
    assert rc == 2
    assert expected in _one_error_line(err)
    assert ".tmp" not in err  # the user's path, not a temporary file's
    assert not (tmp_path / "missing").exists()  # no folder created behind the user's back
    assert (tmp_path / "existing.txt").read_text() == "mine\n"


def test_sweep_plot_path_is_checked_before_the_run(monkeypatch, capsys):
    from diffveh.sim import batch

    monkeypatch.setattr(batch, "batched_laps", lambda *a, **k: pytest.fail("ran the sweep"))
    argv = ["sweep", "--track", "windsor_f463", "--param", "roll_front_share=0.4,0.6"]
    rc = main([*argv, "--plot", "/proc/x.png"])
    assert rc == 2
    assert "--plot /proc/x.png" in _one_error_line(capsys.readouterr().err)


def test_write_error_names_the_file_not_the_temporary_one(tmp_path):
    with pytest.raises(OSError) as err:
        output.write_new_text("/proc/diffveh-test.json", "{}")
    assert "/proc/diffveh-test.json: cannot write it" in str(err.value)
    assert ".tmp" not in str(err.value)


# ----------------------------------------------------------------------- run size


def test_a_run_too_long_is_refused_unless_forced(monkeypatch, capsys):
    _no_lap(monkeypatch)
    rc = main(["lap", "--track", "windsor_f463", "--dt", "1e-6"])
    line = _one_error_line(capsys.readouterr().err)
    assert rc == 2 and "would take about" in line and "--force" in line
    rc = main(["lap", "--track", "windsor_f463", "--dt", "1e-6", "--force", "--dry-run"])
    plan = capsys.readouterr().out
    assert rc == 0 and "dry run" in plan and "180000000 steps" in plan


def test_a_sweep_too_large_is_refused(monkeypatch, capsys):
    from diffveh.sim import batch

    monkeypatch.setattr(batch, "batched_laps", lambda *a, **k: pytest.fail("ran the sweep"))
    rc = main(["sweep", "--track", "windsor_f463", "--param", "roll_front_share=0.3:0.7:100000"])
    line = _one_error_line(capsys.readouterr().err)
    assert rc == 2 and "100000 laps" in line and "--force" in line


def test_dry_run_prints_the_plan_as_strict_json(capsys):
    rc = main(["lap", "--track", "windsor_f463", "--dry-run", "--json"])
    plan = _strict(capsys.readouterr().out)
    assert rc == 0 and plan["status"] == "dry run"
    # 2 ms steps over the budget of 2.5 km at 8 m/s + 20 s, rounded up to 30 s
    assert plan["steps"] == 90_000 and plan["estimated_memory_bytes"] > 0


def test_estimate_scales_with_steps_and_laps():
    cfg = simulate.SimConfig()
    one = chunked.estimate(cfg, 90_000)
    many = chunked.estimate(cfg, 90_000, batch=27)
    assert many["seconds"] == pytest.approx(27 * one["seconds"])
    assert many["bytes"] == 27 * one["bytes"]
    assert one["records"] == 9_000


# ----------------------------------------------------------------------- absurd values


@pytest.mark.parametrize("skill", ["1e6", "inf", "nan", "0", "-1"])
def test_absurd_driver_skill_is_refused(skill, monkeypatch, capsys):
    _no_lap(monkeypatch)
    rc = main(["lap", "--track", "windsor_f463", "--driver-skill", skill])
    assert rc == 2
    assert "--driver-skill" in _one_error_line(capsys.readouterr().err)


@pytest.mark.parametrize("steps", ["0", "-3"])
def test_optimise_without_steps_is_refused_and_leaves_nothing(steps, tmp_path, capsys):
    out = tmp_path / "opt"
    rc = main(["optimise", "--track", "windsor_f463", "--steps", steps, "--out", str(out)])
    assert rc == 2
    assert "--steps" in _one_error_line(capsys.readouterr().err)
    assert not out.exists()


@pytest.mark.parametrize("ds", ["0", "-1"])
def test_track_plot_bad_spacing_is_refused(ds, tmp_path, capsys):
    rc = main(["track-plot", "windsor_f463", "--ds", ds, "--out", str(tmp_path / "t.png")])
    assert rc == 2
    assert "ds" in _one_error_line(capsys.readouterr().err)


def test_usage_errors_are_one_line(capsys):
    rc = main(["lap", "--track", "windsor_f463", "--no-such-flag"])
    assert rc == 2
    assert "--no-such-flag" in _one_error_line(capsys.readouterr().err)
    rc = main(["lap", "--track", "windsor_f463", "--dt", "fast"])
    err = capsys.readouterr().err
    assert rc == 2 and "--dt" in _one_error_line(err) and len(err.strip().splitlines()) == 1


# ----------------------------------------------------------------------- strict JSON


def test_dumps_is_strict_and_says_which_values_were_not_finite():
    text = output.dumps({"a": float("nan"), "b": [1.0, float("-inf")], "c": np.float64(2.5)})
    data = _strict(text)
    assert data == {
        "a": None,
        "b": [1.0, None],
        "c": 2.5,
        "null_values": {"a": "nan", "b[1]": "-inf"},
    }
    assert "NaN" not in text and "Infinity" not in text
