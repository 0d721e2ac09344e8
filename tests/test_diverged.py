"""Issue 27: a lap that blows up with a finite state, and a vehicle file no car can have.

The report: a vehicle file with ``cg_height_m = 1.9`` passed validation and its lap blew up
(3.3e13 m, 1.5e33 m/s^2) while reporting ``completed: true``, a lap time and ``non_finite:
false``. Now a finite step beyond the physical bounds of a road car
(:func:`diffveh.sim.metrics.bound_checks`) is ``diverged``: the run freezes there, the lap is
neither completed nor valid, its JSON has no lap time and its verdict says where it diverged
and which bound it left; and a vehicle file whose mass centre is too high for its track width
(static stability factor below 1) is refused when it is loaded.

Each test here failed before the fix (no ``diverged`` flag, bound or verdict; the file loaded).
The laps are the fast tier's stadium laps (``SimConfig()``, the default limits, the conftest
stadium), one compiled program shared with the other files.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffveh
from diffveh.cli.app import main
from diffveh.driving import centreline
from diffveh.io import params_io, presets
from diffveh.model.vehicle import replace_fields
from diffveh.sim import engine, metrics, simulate
from diffveh.sim.frenet import initial_state


def _lap(car, track):
    return diffveh.simulate_lap(car, diffveh.make_driver(car), track, None, diffveh.SimConfig())


def _strict_json(d: dict) -> dict:
    return json.loads(json.dumps(d, allow_nan=False))


def _tall(car, h_cg=1.9):
    """The car with its mass centre ``h_cg`` high, built in Python: the file check refuses
    it (static stability factor 0.36), the lap must still flag it."""
    return replace_fields(car, h_cg=jnp.asarray(h_cg, dtype=jnp.asarray(car.h_cg).dtype))


@pytest.fixture(scope="module")
def tall_lap(default_car, stadium):
    return _lap(_tall(default_car), stadium)


def test_a_lap_that_blows_up_is_diverged_not_completed_nor_valid(tall_lap, stadium):
    s = tall_lap.summary
    assert bool(s.diverged)
    assert not bool(s.completed) and not bool(s.valid)
    assert not bool(s.non_finite)  # one meaning each: finite, but beyond the bounds
    # frozen where it diverged (the start of the step that left the bounds), on the lap
    assert float(s.diverged_s) == float(s.distance)
    assert 0.0 < float(s.distance) < float(stadium.length)
    t_end = float(np.asarray(tall_lap.history.t)[np.asarray(tall_lap.history.active)][-1])
    assert float(s.diverged_t) == pytest.approx(t_end, abs=0.05)  # records 20 ms apart
    assert metrics.DIVERGED_BOUNDS[int(s.diverged_bound)] == "roll beyond 1 rad"
    # every recorded state is one a car can have: the run stopped before the blow-up
    act = np.asarray(tall_lap.history.active)
    for name, bound in (
        ("speed", metrics.DIVERGED_SPEED_MPS),
        ("lateral_velocity", metrics.DIVERGED_SPEED_MPS),
        ("yaw_rate", metrics.DIVERGED_YAW_RATE_RADPS),
        ("roll", metrics.DIVERGED_BODY_ANGLE_RAD),
        ("pitch", metrics.DIVERGED_BODY_ANGLE_RAD),
        ("lateral_acceleration", metrics.DIVERGED_ACCELERATION_MPS2),
    ):
        values = np.asarray(getattr(tall_lap.history, name))[act]
        assert np.all(np.isfinite(values)) and np.all(np.abs(values) <= bound), name
    assert float(s.max_lateral_acceleration) < metrics.DIVERGED_ACCELERATION_MPS2


def test_the_diverged_lap_has_no_lap_time_and_its_verdict_says_where(tall_lap):
    d = _strict_json(metrics.lap_summary(tall_lap))
    assert d["diverged"] is True and d["non_finite"] is False
    assert d["completed"] is False and d["valid"] is False
    assert d["lap_time_s"] is None  # not the time budget, not a crossing
    assert d["diverged_at_m"] == d["distance_m"] and d["diverged_at_time_s"] > 0
    assert d["diverged_bound"] == "roll beyond 1 rad"
    where = f"diverged at s = {d['diverged_at_m']} m, t = {d['diverged_at_time_s']} s"
    assert d["verdict"].startswith("invalid: not finished (")
    assert f"{where}: roll beyond 1 rad" in d["verdict"], d["verdict"]
    assert "non-finite" not in d["verdict"]


def test_a_normal_lap_is_not_diverged(default_car, stadium):
    res = _lap(default_car, stadium)
    s = res.summary
    assert not bool(s.diverged) and int(s.diverged_bound) == -1
    assert np.isnan(float(s.diverged_s)) and np.isnan(float(s.diverged_t))
    assert bool(s.completed) and bool(s.valid)
    d = _strict_json(metrics.lap_summary(res))
    assert d["diverged"] is False
    assert d["diverged_at_m"] is None and d["diverged_at_time_s"] is None
    assert d["diverged_bound"] is None
    assert d["verdict"] == "valid" and d["lap_time_s"] is not None


def test_a_vehicle_file_that_passes_every_check_can_still_diverge(tmp_path, stadium):
    """Dampers of 8e5 / 3e5 N s/m (in range: up to 1e6) make the 2 ms Euler step of the
    heave mode unstable; before, the lap reported 290 m/s^2 of lateral acceleration and was
    retired off track, with no word of the blow-up."""
    path = tmp_path / "stiff.toml"
    path.write_text("damper_front_n_s_per_m = 800000.0\ndamper_rear_n_s_per_m = 300000.0\n")
    car = params_io.load_vehicle_toml(path)  # passes validation
    d = _strict_json(metrics.lap_summary(_lap(car, stadium)))
    assert d["diverged"] and not d["completed"] and not d["valid"] and not d["non_finite"]
    assert d["lap_time_s"] is None
    assert d["diverged_bound"].startswith("longitudinal acceleration beyond")
    assert "diverged at s = " in d["verdict"]
    assert d["distance_m"] < 50.0  # within the first straight, not retired 50 m off it
    assert d["max_lateral_acceleration_mps2"] < metrics.DIVERGED_ACCELERATION_MPS2


def test_a_step_that_throws_the_car_along_the_track_is_beyond_the_bounds():
    """The reported blow-up in one step: 3.3e13 m along the track (a finish-line crossing
    that made the lap 'completed' in 8.264 s), a lateral acceleration of 1.5e33 m/s^2."""
    ring = centreline.process(
        centreline.circle_points(50.0, 100),
        np.full(100, 4.0),
        np.full(100, 4.0),
        correct_widths=False,
    )
    st = initial_state(presets.default_car(), ring, 15.0)
    radius, dt = 0.344, 2e-3
    assert bool(metrics.within_bounds(st, st, 0.0, 4.5, radius, dt))
    jump = dataclasses.replace(st, s=st.s + 3.3e13)

    def failed(end, ax=0.0, ay=4.5):
        ok = np.asarray(metrics.bound_checks(st, end, ax, ay, radius, dt))
        return [metrics.DIVERGED_BOUNDS[i] for i in np.flatnonzero(~ok)]

    assert failed(jump) == [metrics.DIVERGED_BOUNDS[8]]  # along the track
    assert failed(st, ay=1.5e33) == [metrics.DIVERGED_BOUNDS[6]]
    car = st.car
    cases = {
        "speed": dataclasses.replace(car, u=jnp.asarray(3e20)),  # squares overflow: still out
        "wheel speed": dataclasses.replace(car, omega=car.omega.at[2].set(1000.0)),
        "yaw rate": dataclasses.replace(car, r=jnp.asarray(-12.0)),
        "roll": dataclasses.replace(car, phi=jnp.asarray(1.2)),
        "pitch": dataclasses.replace(car, theta=jnp.asarray(-1.1)),
    }
    for name, bad in cases.items():
        assert any(b.startswith(name) for b in failed(dataclasses.replace(st, car=bad))), name
    step = dataclasses.replace(st, car=dataclasses.replace(car, x=car.x + 1.0), n=st.n + 1.0)
    assert failed(step) == [metrics.DIVERGED_BOUNDS[7], metrics.DIVERGED_BOUNDS[9]]


def test_a_crossing_diverged_step_is_not_completed_and_not_non_finite():
    t_budget = 100.0
    m = metrics.init(np.float64(t_budget))
    base = dict(dt=0.1, dpsi=0.0, ay=0.0, utilisation=np.zeros(4), n=0.0, excess=-1.0)
    d = metrics.update(
        m, t=8.2, s=2400.0, crossed=True, frac=0.5, finite=True, diverged=True, bound=8, **base
    )
    s = metrics.finalise(d, 3.3e13, t_budget)
    assert bool(s.diverged) and not bool(s.non_finite)
    assert not bool(s.completed) and not bool(s.valid)
    assert float(s.diverged_s) == 2400.0 and float(s.diverged_t) == pytest.approx(8.2)
    nf = metrics.update(m, t=8.2, s=2400.0, crossed=False, frac=1.0, finite=False, **base)
    s = metrics.finalise(nf, 2400.0, t_budget)
    assert bool(s.non_finite) and not bool(s.diverged) and int(s.diverged_bound) == -1
    # the first divergence is kept (where and which bound)
    again = metrics.update(
        d, t=9.0, s=2500.0, crossed=False, frac=1.0, finite=True, diverged=True, bound=3, **base
    )
    assert float(again.diverged_s) == 2400.0 and int(again.diverged_bound) == 8


@pytest.mark.slow
def test_a_batch_flags_only_its_diverged_laps(default_car, stadium):
    """Under ``vmap`` (a sweep of eight laps, the conftest sweep's program): the tall cars
    diverge, the others are the laps they are alone."""
    from diffveh.sim import batch

    grid = {"h_cg": [float(default_car.h_cg), 0.8, 1.3, 1.9]}
    rows = batch.sweep(
        stadium,
        default_car,
        grid,
        [1.0, 1.5],
        diffveh.SpeedProfileParams(),
        diffveh.SimConfig(),
        track_name="stadium",
    )
    for row in rows:
        tall = row["h_cg"] > 1.0
        assert row["diverged"] is tall, row
        assert (row["lap_time_s"] is None) is tall and row["valid"] is not tall
        assert ("diverged at s = " in row["verdict"]) is tall
    alone = metrics.lap_summary(_lap(default_car, stadium))
    first = rows[0]
    assert first["h_cg"] == pytest.approx(float(default_car.h_cg))
    assert first["driver_skill"] == 1.0
    assert first["lap_time_s"] == pytest.approx(alone["lap_time_s"], abs=2e-4)


@pytest.mark.slow
def test_the_frozen_diverged_lap_has_finite_gradients(default_car, stadium):
    """The freeze at the step that left the bounds adds no NaN to a gradient: forward mode
    through the pure lap of the tall car, w.r.t. the mass centre height and the driver's
    gain."""
    cfg = diffveh.SimConfig(t_max=8.0)
    n = simulate.n_steps_for(stadium, cfg)
    limits = diffveh.SpeedProfileParams()
    car = _tall(default_car)
    drv = diffveh.make_driver(car)

    def cost(x):
        c = replace_fields(car, h_cg=x[0])
        d = dataclasses.replace(drv, kp=x[1])
        r = simulate.lap(c, d, stadium, limits, cfg, n)
        return jnp.stack(
            [r.summary.rms_offset, r.summary.track_limit_penalty, r.summary.distance]
        ), r.summary.diverged

    x = jnp.stack([jnp.asarray(car.h_cg), jnp.asarray(drv.kp)])
    jac, diverged = jax.jit(jax.jacfwd(cost, has_aux=True))(x)
    assert bool(diverged)
    assert np.all(np.isfinite(np.asarray(jac))), jac


# ----------------------------------------------------------------------- vehicle files


def _issue_file(folder, h_cg=1.9):
    """The default preset saved whole, with its mass centre ``h_cg`` high (the report)."""
    path = params_io.save_vehicle_toml(presets.default_car(), folder / "car.toml")
    text = re.sub(r"(?m)^cg_height_m = .*$", f"cg_height_m = {h_cg}", path.read_text())
    path.write_text(text)
    return path


def test_a_mass_centre_too_high_for_the_track_is_refused_on_loading(tmp_path):
    path = _issue_file(tmp_path)
    with pytest.raises(ValueError) as err:
        params_io.load_vehicle_toml(path)
    message = str(err.value)
    assert len(message.splitlines()) == 1
    assert str(path) in message
    for key in ("'cg_height_m'", "'track_front_m'", "'track_rear_m'"):
        assert key in message, message
    assert "static stability factor" in message and "at least 1" in message
    assert "= 0.362" in message and "at most 0.688 m" in message  # what it is, what would do


def test_the_command_line_refuses_it_before_compiling(tmp_path, stadium_csv, capsys):
    path = _issue_file(tmp_path)
    n = engine.compilation_count()
    x64 = bool(jax.config.jax_enable_x64)
    try:
        rc = main(["lap", "--track", str(stadium_csv), "--vehicle", str(path), "--json"])
    finally:  # the command line turns float64 on for the process; the laps here are float32
        jax.config.update("jax_enable_x64", x64)
    out, err = capsys.readouterr()
    assert rc == 2 and out == ""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("diffveh: error:"), err
    assert "'cg_height_m'" in lines[0] and "'track_front_m'" in lines[0]
    assert engine.compilation_count() == n  # refused before any lap was compiled


@pytest.mark.parametrize("name", presets.preset_names())
def test_every_shipped_preset_loads_from_a_file(tmp_path, name):
    short = tmp_path / "short.toml"
    short.write_text(f'preset = "{name}"\n')
    params_io.load_vehicle_toml(short)
    full = params_io.save_vehicle_toml(presets.get_preset(name), tmp_path / "full.toml")
    car = params_io.load_vehicle_toml(full)
    t = 0.5 * (float(car.suspension.track_front) + float(car.suspension.track_rear))
    assert t / (2.0 * float(car.h_cg)) >= params_io.MIN_STATIC_STABILITY_FACTOR


def test_the_stability_check_weighs_the_height_against_the_track_width(tmp_path):
    ok = tmp_path / "ok.toml"
    ok.write_text("cg_height_m = 0.68\n")  # SSF 1.01 on the presets' tracks
    assert float(params_io.load_vehicle_toml(ok).h_cg) == pytest.approx(0.68)
    tall = tmp_path / "tall.toml"
    tall.write_text("cg_height_m = 0.7\n")  # SSF 0.98
    with pytest.raises(ValueError, match="static stability factor"):
        params_io.load_vehicle_toml(tall)
    wide = tmp_path / "wide.toml"  # as tall, on a wide track: SSF 1.11
    wide.write_text("cg_height_m = 0.9\ntrack_front_m = 2.0\ntrack_rear_m = 2.0\n")
    car = params_io.load_vehicle_toml(wide)
    assert 2.0 / (2.0 * float(car.h_cg)) == pytest.approx(1.0 / 0.9)
    assert math.isclose(params_io.MIN_STATIC_STABILITY_FACTOR, 1.0)
