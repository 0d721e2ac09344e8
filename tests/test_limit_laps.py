"""Closed-loop laps at the car's limit (slow): the limit driver on the car's own QSS profile,
the ``lap --aggression`` command, and sweeps whose target speed follows the setup."""

import json

import numpy as np
import pytest

import diffveh
from diffveh import cli
from diffveh.driving import speed_profile as sp
from diffveh.io import presets
from diffveh.model import balance, envelope
from diffveh.sim import batch

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def car():
    return presets.default_car()


@pytest.fixture(scope="module")
def env(car):
    return envelope.cached_envelope(car)


def _envelope_sweep(car, shares, aggression):
    """The limit driver on the thesis course at ``aggression`` over the roll ``shares``, each
    point on its own car's QSS profile (one batch): the sweep's rows."""
    track, _ = diffveh.load_track("windsor_f463")
    return batch.sweep(
        track,
        car,
        {"roll_front_share": shares},
        driver=diffveh.make_driver(car, profile="limit", aggression=aggression),
        envelope_config=envelope.EnvelopeConfig(),
    )


def test_limit_driver_at_aggression_1_copes_with_every_setup_within_3_percent_of_its_qss(car):
    """The thesis course at aggression 1.0 with the oversteer preset's share 0.28, the
    default's 0.55 and the stiffest front 0.78, each on its own car's QSS profile (one batch):
    all valid, never faster than their QSS (the closed loop cannot beat the envelope) and
    within 3 % of it (docs/envelope.md sections 3 and 4: 1.6-2.2 %). With one ABS channel for
    the whole brake pedal 0.28 and 0.78 left the track (a stiff axle unloads its inner wheel,
    which locked first and released every brake)."""
    for row in _envelope_sweep(car, [0.28, 0.55, 0.78], 1.0):
        assert row["valid"], row["verdict"]
        assert row["profile_lap_time_s"] < row["lap_time_s"] < 1.03 * row["profile_lap_time_s"]


def test_lap_command_drives_on_the_envelope(capsys, car, env):
    code = cli.main(["lap", "--track", "windsor_f463", "--aggression", "0.95", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert out["speed_profile"] == "envelope" and out["aggression"] == 0.95
    assert out["speed_law"] == "feedforward"
    track, _ = diffveh.load_track("windsor_f463")
    qss = float(sp.profile_lap_time(track, sp.envelope_profile(track, env, 0.95)))
    assert out["profile_lap_time_s"] == pytest.approx(qss, abs=1e-3)
    assert qss < out["lap_time_s"] < 1.03 * qss and not out["off_track"]


@pytest.mark.release
def test_sweep_on_the_envelope_gives_each_setup_its_own_target(car):
    track, _ = diffveh.load_track("windsor_f463")
    rows = _envelope_sweep(car, [0.4, 0.6], 0.9)
    for row in rows:
        one = envelope.cached_envelope(balance.with_roll_front_share(car, row["roll_front_share"]))
        qss = float(sp.profile_lap_time(track, sp.envelope_profile(track, one, 0.9)))
        assert row["profile_lap_time_s"] == pytest.approx(qss, abs=1e-3)
        assert row["completed"] and not row["off_track"]
    times = np.array([r["profile_lap_time_s"] for r in rows])
    assert abs(times[0] - times[1]) > 1.0  # the split moves the car's own target by seconds
    with pytest.raises(ValueError, match="fixed-limit"):
        batch.sweep(
            track, car, {"a_lat_max": [6.0, 7.0]}, envelope_config=envelope.EnvelopeConfig()
        )


@pytest.mark.release
def test_optimise_on_the_envelope_moves_the_target_with_the_setup(tmp_path, capsys, car):
    out = tmp_path / "opt"
    code = cli.main(
        [
            "optimise",
            "--track",
            "windsor_f463",
            "--aggression",
            "0.9",
            "--params",
            "roll_front_share",
            "--steps",
            "2",
            "--out",
            str(out),
            "--json",
            "--no-plots",
        ]
    )
    summary = json.loads(capsys.readouterr().out)
    assert code == 0
    data = json.loads((out / "results.json").read_text())
    assert data["base"]["gains"] == {"aggression": 0.9, "speed_law": "feedforward"}
    # the step follows the gradient of the car's own QSS target: more front roll
    # stiffness is faster on this circuit (docs/envelope.md section 4)
    assert summary["final"]["params"]["roll_front_share"] > 0.55
