"""Driver files and the command line's --driver / --law: round trips, profiles, bad input."""

import json

import numpy as np
import pytest

import diffveh
from diffveh import cli
from diffveh.driving import centreline
from diffveh.driving import driver as drv
from diffveh.io import driver_io


@pytest.fixture(scope="module")
def car():
    return diffveh.get_preset("default")


@pytest.mark.parametrize("profile", list(drv.PROFILES))
def test_round_trip(tmp_path, car, profile):
    d = diffveh.make_driver(car, profile=profile)
    path = driver_io.save_driver_toml(d, tmp_path / "d.toml")
    back = driver_io.load_driver_toml(path, car)
    assert back.law == d.law
    for name in drv.BOUNDS:
        assert float(getattr(back, name)) == pytest.approx(float(getattr(d, name)), rel=1e-12)
    for name in drv.MULTIPLIER_KEYS:
        assert float(getattr(back.multipliers, name)) == float(getattr(d.multipliers, name))


def test_save_never_overwrites(tmp_path, car):
    d = diffveh.make_driver(car)
    p1 = driver_io.save_driver_toml(d, tmp_path / "d.toml")
    p2 = driver_io.save_driver_toml(d, tmp_path / "d.toml")
    assert p1 != p2 and p1.is_file() and p2.is_file()


def test_partial_file_overrides_a_profile(tmp_path, car):
    p = tmp_path / "me.toml"
    p.write_text(
        'profile = "novice"\nlaw = "thesis"\nreaction_delay_s = 0.15\n'
        "[internal_model]\nc_rear = 0.9\n"
    )
    d = driver_io.load_driver_toml(p, car)
    novice = diffveh.make_driver(car, profile="novice", law="thesis")
    assert d.law == "thesis" and float(d.reaction_delay_s) == 0.15
    assert float(d.steer_lag_s) == float(novice.steer_lag_s)  # from the profile
    assert float(d.multipliers.mass) == 1.5 and float(d.multipliers.c_rear) == 0.9
    # --law replaces the file's law
    assert driver_io.load_driver_toml(p, car, law="eom").law == "eom"


@pytest.mark.parametrize(
    "text, key",
    [
        ("reaction_delay_s = 0.9\n", "reaction_delay_s"),
        ("reaction_delay = 0.1\n", "reaction_delay"),
        ('law = "pid"\n', "law"),
        ('profile = "pro"\n', "profile"),
        ('xi = "high"\n', "xi"),
        ("omega_rad_s = nan\n", "omega_rad_s"),
        ("[internal_model]\nmass = -1.0\n", "internal_model.mass"),
        ("[internal_model]\ninertia = 1.0\n", "inertia"),
    ],
)
def test_bad_input_is_rejected_naming_file_and_key(tmp_path, car, text, key):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ValueError) as err:
        driver_io.load_driver_toml(p, car)
    assert str(p) in str(err.value) and key in str(err.value)


def test_get_driver_by_profile_or_path(tmp_path, car):
    assert driver_io.get_driver("expert", car).reaction_delay_s == 0.1
    assert driver_io.get_driver("expert", car, law="thesis").law == "thesis"
    assert float(driver_io.get_driver("novice", car, skill=1.1).multipliers.mass) == 1.1
    with pytest.raises(ValueError, match="unknown driver 'pro'"):
        driver_io.get_driver("pro", car)
    with pytest.raises(FileNotFoundError, match=r"missing\.toml"):
        driver_io.get_driver(tmp_path / "missing.toml", car)
    with pytest.raises(ValueError, match="--law"):
        driver_io.get_driver("machine", car, law="pid")


def _stadium_csv(tmp_path):
    xy = centreline.stadium_points(60.0, 30.0)
    rows = ["# x_m,y_m,w_tr_right_m,w_tr_left_m"]
    rows += [f"{x:.4f},{y:.4f},4.0,4.0" for x, y in np.asarray(xy)]
    p = tmp_path / "stadium.csv"
    p.write_text("\n".join(rows) + "\n")
    return p


def test_lap_command_takes_driver_and_law(tmp_path, capsys):
    trk = _stadium_csv(tmp_path)
    code = cli.main(
        [
            "lap",
            "--track",
            str(trk),
            "--driver",
            "expert",
            "--law",
            "thesis",
            "--json",
            "--v-max",
            "25",
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert out["driver"] == "expert" and out["law"] == "thesis"
    assert out["reaction_delay_s"] == 0.1 and out["driver_skill"] == 1.0
    assert out["completed"] and not out["off_track"]


@pytest.mark.slow
def test_sweep_command_sweeps_the_reaction_delay(tmp_path, capsys):
    trk = _stadium_csv(tmp_path)
    code = cli.main(
        [
            "sweep",
            "--track",
            str(trk),
            "--driver",
            "average",
            "--param",
            "reaction_delay_s=0,0.2",
            "--json",
            "--v-max",
            "25",
        ]
    )
    rows = json.loads(capsys.readouterr().out)
    assert code == 0 and [r["reaction_delay_s"] for r in rows] == [0.0, 0.2]
    assert all(r["driver_skill"] == 1.25 for r in rows)  # the average profile's belief
    # the delay changes the lap (on this stadium it *improves* tracking: the preview's mean
    # curvature turns the car in early, and 0.2 s of delay offsets that; the thesis course
    # is tested in test_human_driver.py)
    assert rows[1]["rms_offset_m"] != rows[0]["rms_offset_m"]
    assert all(r["completed"] and not r["off_track"] for r in rows)


def test_bad_driver_flag_is_one_line(tmp_path, capsys):
    trk = _stadium_csv(tmp_path)
    code = cli.main(["lap", "--track", str(trk), "--driver", "pro"])
    err = capsys.readouterr().err
    assert code == 2 and "unknown driver 'pro'" in err and "Traceback" not in err
