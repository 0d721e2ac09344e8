"""The lap engine (diffveh.sim.engine): one compiled lap program per shape, shared by the
library's lap, the chunked lap, the command line's lap and a batch member; tracks of a nearby
length do not recompile."""

import dataclasses
import json

import numpy as np
import pytest

import diffveh
from diffveh.driving import centreline
from diffveh.driving import speed_profile as sp
from diffveh.sim import engine, simulate


@pytest.fixture(scope="module")
def car(default_car):
    return default_car


def test_nearby_lengths_share_a_size_bucket_and_far_ones_do_not():
    assert centreline.sample_count(310.0, 1.0) == centreline.sample_count(330.0, 1.0)
    assert centreline.sample_count(310.0, 1.0) < centreline.sample_count(400.0, 1.0)
    for length in (100.0, 314.0, 2458.0, 5793.0, 7004.0, 99_000.0):
        m = centreline.sample_count(length, 1.0)
        assert m % 16 == 0
        assert 0.88 <= length / m <= 1.0  # never coarser than asked, at most 12 % finer


def test_library_chunked_cli_and_batch_laps_are_one_computation(
    car, tmp_path, stadium, stadium_sweep
):
    """Bit-identical lap time from simulate_lap, a ChunkedLap, the command line and a batch
    member (the same compiled pieces), and the command line compiles nothing new."""
    trk = stadium
    d = diffveh.make_driver(car)
    cfg = simulate.SimConfig()  # the command line's settings (Euler at 2 ms, 2 warm passes)
    lib = diffveh.simulate_lap(car, d, trk, None, cfg)
    t_lib = float(lib.summary.lap_time)
    assert bool(lib.summary.valid)
    n_after_lib = engine.compilation_count()

    limits = sp.SpeedProfileParams()
    n = simulate.n_steps_for(trk, cfg, limits, d.aggression)
    run = engine.ChunkedLap(car, d, trk, limits, cfg, n).run(car, d, trk, limits)
    assert float(run.result.summary.lap_time) == t_lib
    assert engine.compilation_count() == n_after_lib

    # the command line on the same track, written as a CSV: no new lap program
    rows = np.column_stack(
        [np.asarray(trk.x), np.asarray(trk.y), np.asarray(trk.w_right), np.asarray(trk.w_left)]
    )
    csv = tmp_path / "stadium.csv"
    np.savetxt(csv, rows[::2], delimiter=",", header="x_m,y_m,w_tr_right_m,w_tr_left_m")
    cli_trk, _ = diffveh.load_track(str(csv))
    assert cli_trk.n_points == trk.n_points  # the same size bucket
    from diffveh.cli import main

    out = tmp_path / "out"
    out.mkdir()
    assert main(["lap", "--track", str(csv), "--out", str(out)]) == 0
    summary = json.loads((out / "lap.json").read_text())
    assert summary["valid"]
    assert engine.compilation_count() == n_after_lib  # the library's programs, reused
    # the CLI's lap is the same computation on its own (re-processed) track: the same lap
    cli_lib = diffveh.simulate_lap(car, d, cli_trk, None, cfg)
    assert summary["lap_time_s"] == pytest.approx(float(cli_lib.summary.lap_time), abs=1e-4)

    # a batch member: the vmap of the same pieces (conftest's sweep on this track at these
    # settings; point 0 is this car at skill 1)
    _, _, _, res = stadium_sweep
    assert float(res.summary.lap_time[0]) == t_lib
    assert float(res.summary.lap_time[1]) != t_lib


def test_a_second_track_of_nearby_length_does_not_recompile(car, make_stadium):
    cfg = simulate.SimConfig()  # the stadium's lap program (tests/conftest.py)
    d = diffveh.make_driver(car)
    a, b = make_stadium(60.0), make_stadium(66.0)  # 309 m and 321 m
    assert a.n_points == b.n_points
    ra = diffveh.simulate_lap(car, d, a, None, cfg)
    count = engine.compilation_count()
    rb = diffveh.simulate_lap(car, d, b, None, cfg)
    assert engine.compilation_count() == count
    # and it is the other track's lap, not the first one's again
    assert float(rb.summary.lap_time) > float(ra.summary.lap_time)
    assert float(rb.history.s[rb.history.active].max()) > float(a.length)


def test_a_python_float_field_does_not_recompile(car, stadium):
    """``dataclasses.replace(car, mass=1250.0)`` puts a Python float where an array was: the
    engine gives it the other leaves' dtype, so the lap reuses the compiled program and
    equals the lap of the same value as an array."""
    cfg = simulate.SimConfig()  # the stadium's lap program (tests/conftest.py)
    d = diffveh.make_driver(car)
    base = diffveh.simulate_lap(car, d, stadium, None, cfg)
    count = engine.compilation_count()
    heavy = diffveh.simulate_lap(dataclasses.replace(car, mass=1250.0), d, stadium, None, cfg)
    assert engine.compilation_count() == count
    as_array = dataclasses.replace(car, mass=np.float64(1250.0))  # a strongly typed float64
    same = diffveh.simulate_lap(as_array, d, stadium, None, cfg)
    assert float(heavy.summary.lap_time) == float(same.summary.lap_time)
    assert float(heavy.summary.lap_time) > float(base.summary.lap_time)


def test_simulate_lap_inside_a_transformation_runs_the_pure_lap(car, stadium):
    """Under jit/grad simulate_lap cannot run a host loop: it runs the pure lap, whose lap
    time is the engine's to rounding."""
    import jax

    trk = stadium
    d = diffveh.make_driver(car)
    cfg = simulate.SimConfig()  # the stadium's lap program (tests/conftest.py)
    eng = float(diffveh.simulate_lap(car, d, trk, None, cfg).summary.lap_time)

    def lap_time(kp):
        return diffveh.simulate_lap(car, dataclasses.replace(d, kp=kp), trk, None, cfg)

    t = jax.jit(lambda kp: lap_time(kp).summary.lap_time)(d.kp)
    assert float(t) == pytest.approx(eng, abs=1e-9)
