"""Racing lines (diffveh.driving.racing_line) and ``diffveh line``.

Fast tier: geometry (the path of a constant offset from a circle is a circle), the smooth
bounds never wider than the track, the minimum-curvature line of a ring on its outer edge,
the cost's gradient against central differences, and a minimum-time line on the stadium with
a friction-circle envelope (constant grip, so the QSS profile is known) that is faster than
the centreline and inside the track; the command line's refusals before any computation.
CI tier: ``diffveh line`` end to end on the stadium with the default car's envelope, its
track file read back and driven by ``diffveh qss``.
"""

from __future__ import annotations

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from diffveh.cli import app as cli
from diffveh.driving import centreline
from diffveh.driving import racing_line as rl
from diffveh.driving import speed_profile as sp
from diffveh.model.envelope import Envelope


def _friction_circle(mu_g: float = 8.0, drive: float = 4.0):
    """An envelope of constant grip: a_y,max = mu_g at every speed, drive and braking on an
    ellipse of it (a car without drag or power limit)."""
    speeds = jnp.linspace(1.0, 90.0, 12)
    f = jnp.linspace(0.0, 1.0, 6)
    ell = jnp.sqrt(jnp.clip(1.0 - f * f, 1e-3, 1.0))
    return Envelope(
        speeds=speeds,
        fractions=f,
        max_lateral=jnp.full(12, mu_g),
        max_drive=jnp.broadcast_to(drive * ell, (12, 6)),
        max_brake=jnp.broadcast_to(mu_g * ell, (12, 6)),
    )


@pytest.fixture(scope="module")
def ring():
    return centreline.process(
        centreline.circle_points(50.0, 160),
        np.full(160, 5.0),
        np.full(160, 5.0),
        correct_widths=False,
    )


def test_constant_offset_of_a_circle_is_a_circle(ring):
    """n = -2 m (right, outwards on a left turn): radius 52 m, length 2 pi 52 m."""
    x, y, kappa, ds = jax.jit(rl.path_geometry)(ring, jnp.full(ring.n_points, -2.0))
    cx, cy = float(jnp.mean(ring.x)), float(jnp.mean(ring.y))  # the circle's centre
    np.testing.assert_allclose(np.hypot(x - cx, y - cy), 52.0, rtol=2e-4)
    np.testing.assert_allclose(kappa, 1.0 / 52.0, rtol=2e-4)
    np.testing.assert_allclose(float(jnp.sum(ds)), 2 * np.pi * 52.0, rtol=2e-4)


def test_bounds_are_smooth_and_inside_the_track(stadium):
    wiggle = 0.8 * jnp.sin(jnp.arange(stadium.n_points) * 1.7)
    rough = dataclasses.replace(stadium, w_left=stadium.w_left + wiggle)
    cfg = rl.LineConfig(margin_m=0.2, car_width_m=1.8)
    lo, hi = rl.bounds(rough, cfg)
    assert np.all(np.asarray(hi) <= np.asarray(rough.w_left) - 1.1 + 1e-12)
    assert np.all(np.asarray(lo) >= -(np.asarray(rough.w_right) - 1.1) - 1e-12)
    # the sample-to-sample roughness (0.8 m) is gone from the bound
    assert float(jnp.max(jnp.abs(jnp.diff(hi)))) < 0.1


def test_a_track_too_narrow_for_the_car_is_refused(stadium):
    with pytest.raises(ValueError, match="expected more than the car's width"):
        rl.bounds(stadium, rl.LineConfig(car_width_m=3.0, margin_m=2.6))
    with pytest.raises(ValueError, match="margin_m"):
        rl.LineConfig(margin_m=-1.0)
    with pytest.raises(ValueError, match="method"):
        rl.LineConfig(method="fastest")


def test_minimum_curvature_line_of_a_ring_is_its_outer_edge(ring):
    line = rl.optimise_line(ring, None, rl.LineConfig(method="mincurv", iterations=30))
    np.testing.assert_allclose(line.offset, -4.0, atol=1e-6)  # 5 m less half the 2 m car
    assert abs(float(line.min_margin)) < 1e-6
    assert float(line.cost[-1]) < float(line.cost[0])


def test_minimum_time_cost_gradient_matches_central_differences(stadium):
    env = _friction_circle()
    cfg = rl.LineConfig()
    lo, hi = rl.bounds(stadium, cfg)
    k = rl._knots(stadium, cfg)
    z = 0.3 * jnp.sin(jnp.arange(k) * 0.7)

    def cost(z):
        return rl._cost(stadium, env, "mintime", 1.0, lo, hi, z)

    g = jax.jit(jax.grad(cost))(z)
    f = jax.jit(cost)
    for i in (0, k // 3, k // 2):
        e = jnp.zeros(k).at[i].set(1e-5)
        fd = (f(z + e) - f(z - e)) / 2e-5
        np.testing.assert_allclose(g[i], fd, rtol=1e-4, atol=1e-9)


def test_minimum_time_line_is_faster_than_the_centreline_and_inside(stadium):
    """Friction circle of 8 m/s^2 on the stadium (30 m half circles, 4 m to each edge)."""
    env = _friction_circle()
    line = rl.optimise_line(stadium, env, rl.LineConfig(iterations=150))
    t_line, t_centre = float(line.lap_time), float(line.centreline_lap_time)
    # the centreline through the line's geometry is the track's own QSS lap
    t_track = float(sp.profile_lap_time(stadium, sp.envelope_profile(stadium, env, 1.0)))
    assert abs(t_centre - t_track) < 1e-3 * t_track
    # the widest arcs the corners allow: radius 30 + 3 m at most would give sqrt(8 x 33)
    # m/s in the corners; the line must gain, not by leaving the track
    assert t_line < 0.97 * t_centre
    assert float(line.min_margin) >= -1e-9
    lo, hi = rl.bounds(stadium, rl.LineConfig())
    assert np.all(np.asarray(line.offset) >= np.asarray(lo) - 1e-9)
    assert np.all(np.asarray(line.offset) <= np.asarray(hi) + 1e-9)


@pytest.mark.parametrize(
    ("extra", "flag"),
    [
        (["--margin", "nan"], "margin_m"),
        (["--car-width", "9"], "car_width_m"),
        (["--iterations", "0"], "iterations"),
        (["--out", "/nonexistent-folder/line.csv"], "--out"),
        (["--out", "line.txt"], "--out"),
        (["--plot", "line.gif"], "--plot"),
    ],
)
def test_line_command_refuses_bad_input_before_computing(
    capsys, monkeypatch, tmp_path, stadium_csv, extra, flag
):
    from diffveh.model import envelope

    def must_not_run(*a, **k):
        raise AssertionError("computed although refused")

    monkeypatch.setattr(envelope, "cached_envelope", must_not_run)
    monkeypatch.chdir(tmp_path)
    argv = ["line", "--track", str(stadium_csv), "--out", "line.csv", *extra]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert flag in err and "Traceback" not in err


@pytest.mark.slow
def test_line_command_end_to_end(capsys, tmp_path, stadium_csv):
    """The default car's envelope; the written track is read back and driven by qss."""
    out = tmp_path / "line.csv"
    argv = ["line", "--track", str(stadium_csv), "--out", str(out), "--json"]
    argv += ["--iterations", "300", "--plot", str(tmp_path / "line.png")]
    assert cli.main(argv) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["lap_time_s"] < res["centreline_lap_time_s"]
    assert res["gain_pct"] > 2.0 and res["min_margin_m"] >= -1e-6
    assert (tmp_path / "line.png").exists()
    # a second run never overwrites the first file
    assert cli.main(argv) == 0
    second = json.loads(capsys.readouterr().out)
    assert second["out"] != str(out) and out.exists()
    # the line as a track: the QSS lap on it (after the loader's smoothing) is close to the
    # line's own QSS lap and faster than the centreline
    assert cli.main(["qss", "--track", str(out), "--json"]) == 0
    qss = json.loads(capsys.readouterr().out)
    assert abs(qss["lap_time_s"] - res["lap_time_s"]) < 0.03 * res["lap_time_s"]
    assert qss["lap_time_s"] < res["centreline_lap_time_s"]


def test_lap_refuses_a_line_that_leaves_the_track(capsys, monkeypatch, tmp_path, stadium):
    """A line file 6 m to the left of a track with 4 m of room: refused before the lap."""
    from diffveh.sim import engine

    def must_not_run(*a, **k):
        raise AssertionError("the lap ran although the line was refused")

    monkeypatch.setattr(engine, "ChunkedLap", must_not_run)
    th = np.asarray(stadium.heading)
    x = np.asarray(stadium.x) - 6.0 * np.sin(th)
    y = np.asarray(stadium.y) + 6.0 * np.cos(th)
    w = np.full(stadium.n_points, 4.0)
    track_csv, line_csv = tmp_path / "track.csv", tmp_path / "outside.csv"
    rows = np.stack([np.asarray(stadium.x), np.asarray(stadium.y), w, w], axis=1)
    np.savetxt(track_csv, rows, delimiter=",", header="x_m,y_m,w_tr_right_m,w_tr_left_m")
    rows = np.stack([x, y, w, w], axis=1)
    np.savetxt(line_csv, rows, delimiter=",", header="x_m,y_m,w_tr_right_m,w_tr_left_m")
    assert cli.main(["lap", "--track", str(track_csv), "--line", str(line_csv)]) == 2
    err = capsys.readouterr().err
    assert "--line" in err and "beyond an edge" in err and "Traceback" not in err


@pytest.mark.slow
def test_lap_on_the_automatic_line(capsys, stadium_csv):
    """``diffveh lap --line auto``: the car's minimum-time line computed, then driven."""
    argv = ["lap", "--track", str(stadium_csv), "--line", "auto", "--aggression", "0.9"]
    assert cli.main([*argv, "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["line"] == "auto" and res["track"].endswith("(mintime line)")
    assert res["completed"]
