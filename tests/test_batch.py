"""Batched sweeps: grid parsing and validation, batch order, batched lap == single lap."""

import dataclasses

import numpy as np
import pytest

import diffveh
from diffveh.driving import speed_profile as sp
from diffveh.model import balance
from diffveh.plot import sweep as plot_sweep
from diffveh.sim import batch


@pytest.fixture(scope="module")
def car():
    return diffveh.get_preset("default")


# ------------------------------------------------------------------------------ parsing
def test_parse_param_spec_linspace_list_and_single():
    name, v = batch.parse_param_spec("roll_front_share=0.3:0.7:5")
    assert name == "roll_front_share"
    np.testing.assert_allclose(v, [0.3, 0.4, 0.5, 0.6, 0.7])
    assert batch.parse_param_spec("xi=0.5,0.9")[1].tolist() == [0.5, 0.9]
    assert batch.parse_param_spec("kp=4")[1].tolist() == [4.0]
    assert batch.parse_param_spec("kp=4:4:1")[1].tolist() == [4.0]


@pytest.mark.parametrize(
    "spec",
    [
        "roll_front_share",
        "roll_front_share=",
        "=0.3:0.7:3",
        "xi=0.3:0.7",
        "xi=0.3:0.7:2.5",
        "xi=0.3:0.7:0",
        "xi=0.3:0.7:-2",
        "xi=a:b:3",
        "xi=0.3:0.7:1",
        "xi=0.3:0.7:3:4",
        "xi=nan",
    ],
)
def test_parse_param_spec_malformed_names_the_flag(spec):
    with pytest.raises(ValueError, match="--param"):
        batch.parse_param_spec(spec)


def test_parse_skills():
    assert batch.parse_skills("1.0,1.25,1.5").tolist() == [1.0, 1.25, 1.5]
    for bad in ("0", "1.0,-1", "x", "", "1.0,nan"):
        with pytest.raises(ValueError, match="--driver-skill"):
            batch.parse_skills(bad)


def test_check_grid_rejects_unknown_names_and_out_of_bounds(car):
    with pytest.raises(ValueError, match="unknown parameter 'roll_share'"):
        batch.check_grid({"roll_share": [0.5]}, car)
    with pytest.raises(ValueError, match=r"roll_front_share = 0.9 is outside its bounds"):
        batch.check_grid({"roll_front_share": [0.5, 0.9]}, car)
    with pytest.raises(ValueError, match="a_lat_max = 12 is outside"):
        batch.check_grid({"a_lat_max": [12.0]}, car)
    with pytest.raises(ValueError, match="mass = -5 is outside"):
        batch.check_grid({"mass": [-5.0]}, car)
    ok = batch.check_grid({"xi": [0.5], "mass": [1200.0], "v_max": [30.0]}, car)
    assert list(ok) == ["xi", "mass", "v_max"]


def test_grid_points_shape_and_order():
    names, vals, skills = batch.grid_points({"a": [1.0, 2.0], "b": [10.0, 20.0, 30.0]}, [1.0, 1.5])
    assert names == ("a", "b")
    assert vals.shape == (12, 2) and skills.shape == (12,)
    # product order: a slowest, then b, then the skills fastest
    assert vals[:, 0].tolist() == [1.0] * 6 + [2.0] * 6
    assert vals[:6, 1].tolist() == [10.0, 10.0, 20.0, 20.0, 30.0, 30.0]
    assert skills.tolist() == [1.0, 1.5] * 6
    i = 7  # (a[1], b[0], s[1])
    assert (vals[i].tolist(), skills[i]) == ([2.0, 10.0], 1.5)
    names, vals, skills = batch.grid_points({}, [1.0, 1.25, 1.5])
    assert vals.shape == (3, 0) and skills.tolist() == [1.0, 1.25, 1.5]


# ------------------------------------------------------------------------------ laps
# The batch is tests/conftest.py's ``stadium_sweep`` (8 laps at the command line's settings),
# the same compiled batch program as tests/test_engine.py's batch member.


def test_sweep_rows_follow_the_grid_order(stadium_sweep):
    grid, skills, rows, res = stadium_sweep
    _, vals, skills = batch.grid_points(grid, skills)
    assert len(rows) == 8 and res.summary.lap_time.shape == (8,)
    for i, r in enumerate(rows):
        assert r["index"] == i
        assert r["roll_front_share"] == pytest.approx(vals[i, 0])
        assert r["mass"] == pytest.approx(vals[i, 1])
        assert r["driver_skill"] == skills[i]
        assert r["completed"] and not r["off_track"]
        for key in (
            "lap_time_s",
            "rms_offset_m",
            "max_abs_offset_m",
            "profile_lap_time_s",
            "track",
            "length_m",
            "vehicle",
            "dt_s",
            "method",
        ):
            assert key in r
    # a heavier car is slower on the same setup
    assert rows[2]["lap_time_s"] > rows[0]["lap_time_s"]


def test_batched_lap_equals_single_lap(stadium_sweep, car, stadium):
    _, _, _, res = stadium_sweep
    i = 7  # share 0.7, mass 1250, skill 1.5
    c = balance.with_roll_front_share(dataclasses.replace(car, mass=1250.0), 0.7)
    single = diffveh.simulate_lap(
        c, diffveh.make_driver(c, skill=1.5), stadium, sp.SpeedProfileParams(), diffveh.SimConfig()
    )
    for f in (
        "lap_time",
        "rms_offset",
        "max_abs_offset",
        "max_lateral_acceleration",
        "smooth_max_offset",
    ):
        np.testing.assert_allclose(
            float(getattr(res.summary, f)[i]),
            float(getattr(single.summary, f)),
            rtol=1e-9,
            err_msg=f,
        )
    assert bool(res.summary.completed[i]) == bool(single.summary.completed)
    # and a different point really is different (the batch is not one lap repeated)
    assert abs(float(res.summary.lap_time[i]) - float(res.summary.lap_time[0])) > 1e-3


def test_sweep_figures(tmp_path):
    from diffveh.io.output import save_figure

    rows = []
    for i, (a, b, s) in enumerate(
        [(x, y, s) for x in (0.3, 0.5) for y in (1.0, 2.0) for s in (1.0, 1.5)]
    ):
        rows.append(
            {
                "index": i,
                "p": a,
                "q": b,
                "driver_skill": s,
                "lap_time_s": 20 + a + b,
                "max_abs_offset_m": 0.1 * b,
                "completed": True,
                "off_track": i == 3,
            }
        )
    for names in (["p"], ["p", "q"], ["p", "q", "driver_skill"]):
        sel = rows if len(names) != 1 else [r for r in rows if r["q"] == 1.0]
        fig = plot_sweep.sweep_figure(sel, names[:2] if len(names) < 3 else names, "t")
        path = save_figure(fig, tmp_path / "s.png")
        assert path.stat().st_size > 1000


@pytest.mark.slow
def test_sweep_on_the_thesis_course_one_batch(car):
    """Thesis course: a batch of two setups completes, and one point equals its single lap."""

    trk, _ = diffveh.load_track("windsor_f463")
    cfg = diffveh.SimConfig(dt=2e-3, method="euler", record_every=50)
    rows, res = batch.sweep(
        trk,
        car,
        {"roll_front_share": [0.35, 0.75]},
        [1.5],
        sp.SpeedProfileParams(),
        cfg,
        return_result=True,
    )
    assert all(r["completed"] and not r["off_track"] for r in rows)
    c = balance.with_roll_front_share(car, 0.75)
    single = diffveh.simulate_lap(
        c, diffveh.make_driver(c, skill=1.5), trk, sp.SpeedProfileParams(), cfg
    )
    np.testing.assert_allclose(
        float(res.summary.lap_time[1]), float(single.summary.lap_time), rtol=1e-9
    )
    np.testing.assert_allclose(
        float(res.summary.rms_offset[1]), float(single.summary.rms_offset), rtol=1e-9
    )
