"""Vehicle parameters in TOML: round trip, overrides, and clear errors for bad input."""

import dataclasses
import math
import re
import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffveh
from diffveh.io import params_io, presets, tire_sets
from diffveh.model import balance, equilibrium
from diffveh.model import vehicle as V


def _assert_same(p, q, rtol=1e-12):
    for a, b in zip(jax.tree_util.tree_leaves(p), jax.tree_util.tree_leaves(q), strict=True):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=rtol, atol=1e-12)


@pytest.mark.parametrize("name", ["default", "understeer", "oversteer"])
def test_round_trip(tmp_path, name):
    p = diffveh.get_preset(name)
    written = params_io.save_vehicle_toml(p, tmp_path / "car.toml")
    assert written == tmp_path / "car.toml"
    q = params_io.load_vehicle_toml(written)
    _assert_same(p, q)
    assert float(balance.roll_front_share(q)) == pytest.approx(float(balance.roll_front_share(p)))


def test_save_never_overwrites(tmp_path):
    p = presets.default_car()
    first = params_io.save_vehicle_toml(p, tmp_path / "car.toml")
    (tmp_path / "car.toml").write_text("# mine\n")
    second = params_io.save_vehicle_toml(p, tmp_path / "car.toml")
    assert second != first and second.name == "car-1.toml"
    assert (tmp_path / "car.toml").read_text() == "# mine\n"


def test_saved_file_is_plain_toml_with_units_in_keys(tmp_path):
    path = params_io.save_vehicle_toml(presets.default_car(), tmp_path / "car.toml")
    table = tomllib.loads(path.read_text())
    assert table["mass_kg"] == pytest.approx(1093.2952334674046)
    assert table["cg_height_m"] == pytest.approx(0.5748689544)
    assert table["tire_set"] == "S1"
    assert table["engine_speed_rpm"][0] == pytest.approx(1000.0)
    assert len(table["gear_ratios"]) == 6
    for key in table:
        assert key in {"preset", "tire_set"} or key in {f.key for f in params_io.FIELDS}


def test_partial_file_overrides_a_preset(tmp_path):
    path = tmp_path / "heavy.toml"
    path.write_text(
        'preset = "understeer"\nmass_kg = 1400\ncg_height_m = 0.5\n'
        "roll_front_share = 0.6\ntire_a3 = 1700.0\nengine_min_rpm = 1200\n"
    )
    p = params_io.load_vehicle_toml(path)
    base = presets.understeer_car()
    assert float(p.mass) == 1400.0 and float(p.h_cg) == 0.5
    assert float(balance.roll_front_share(p)) == pytest.approx(0.6)
    tp, base_tp = p.wheels.tire, base.wheels.tire
    assert float(tp.a3) == 1700.0 and float(tp.a4) == float(base_tp.a4)
    assert float(p.powertrain.engine_min_speed) == pytest.approx(1200 * 2 * math.pi / 60)
    assert float(p.suspension.track_front) == float(base.suspension.track_front)
    # Modified tyre: saved as set S1 plus the override, and read back identically.
    q = params_io.load_vehicle_toml(params_io.save_vehicle_toml(p, tmp_path / "again.toml"))
    _assert_same(p, q)
    assert "tire_a3 = 1700.0" in (tmp_path / "again.toml").read_text()


def test_other_tire_set_by_name(tmp_path):
    path = tmp_path / "s2.toml"
    path.write_text('tire_set = "S2"\n')
    p = params_io.load_vehicle_toml(path)
    assert float(p.wheels.tire.a3) == float(tire_sets.load_tire_set("S2").a3)
    saved = params_io.save_vehicle_toml(p, tmp_path / "s2_out.toml").read_text()
    assert 'tire_set = "S2"' in saved


@pytest.mark.parametrize(
    "text, key, expected",
    [
        ("mas_kg = 1200\n", "mas_kg", "unknown key"),
        ("mass_kg = -1200\n", "mass_kg", r"expected a finite number in \(0, 100000\]"),
        ("mass_kg = nan\n", "mass_kg", "finite"),
        ("mass_kg = inf\n", "mass_kg", "finite"),
        ('mass_kg = "heavy"\n', "mass_kg", "finite number"),
        ("mass_kg = true\n", "mass_kg", "finite number"),
        ("track_front_m = [1.4]\n", "track_front_m", "finite number"),
        ("brake_bias_front = 1.2\n", "brake_bias_front", r"\[0, 1\]"),
        ("gear_ratios = [3.0, -1.0]\n", "gear_ratios", "list of finite numbers"),
        ("gear_ratios = []\n", "gear_ratios", "list"),
        ("engine_speed_rpm = [1000, 900]\n", "engine_speed_rpm", "increasing"),
        ("roll_centre_height_front_m = 0.9\n", "roll_centre_height_front_m", "below cg_height_m"),
        ("roll_front_share = 0.05\n", "roll_front_share", "achievable range"),
        ('preset = "racecar"\n', "preset", "unknown vehicle preset"),
        ('tire_set = "S9"\n', "tire_set", "unknown tyre set"),
        ('tire_a3 = "x"\n', "tire_a3", "finite number"),
        ("[chassis]\nmass_kg = 1\n", "chassis", "unknown key"),
    ],
)
def test_bad_input_is_rejected_naming_file_and_key(tmp_path, text, key, expected):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError) as err:
        params_io.load_vehicle_toml(path)
    message = str(err.value)
    assert str(path) in message and f"'{key}'" in message
    assert len(message.splitlines()) == 1

    assert re.search(expected, message), message


def test_mismatched_engine_map_lengths(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("engine_speed_rpm = [1000, 2000, 3000]\n")
    with pytest.raises(ValueError, match="same length"):
        params_io.load_vehicle_toml(path)


def test_invalid_toml_and_missing_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("mass_kg = = 3\n")
    with pytest.raises(ValueError, match="not valid TOML") as err:
        params_io.load_vehicle_toml(path)
    assert str(path) in str(err.value)
    missing = tmp_path / "nothing.toml"
    with pytest.raises(FileNotFoundError, match="not found") as err:
        params_io.load_vehicle_toml(missing)
    assert str(missing) in str(err.value)


def test_get_vehicle_by_name_or_path(tmp_path):
    _assert_same(params_io.get_vehicle("oversteer"), presets.oversteer_car())
    _assert_same(params_io.get_vehicle("Understeer"), presets.understeer_car())
    path = tmp_path / "mine.toml"
    path.write_text("mass_kg = 1500\n")
    assert float(params_io.get_vehicle(str(path)).mass) == 1500.0
    with pytest.raises(ValueError, match="unknown vehicle 'racecar'"):
        params_io.get_vehicle("racecar")
    with pytest.raises(FileNotFoundError):
        params_io.get_vehicle(tmp_path / "absent.toml")


def test_loaded_parameters_are_a_usable_pytree(tmp_path):
    path = tmp_path / "car.toml"
    path.write_text("mass_kg = 1300\n")
    p = params_io.load_vehicle_toml(path)
    q = dataclasses.replace(presets.default_car(), mass=jnp.asarray(1300.0))
    ds_p = V.derivatives(equilibrium.static_state(p, 10.0), V.Controls.straight(0.01), p)
    ds_q = V.derivatives(equilibrium.static_state(q, 10.0), V.Controls.straight(0.01), q)
    _assert_same(ds_p, ds_q)


def test_balance_levers_and_weight_share(tmp_path):
    path = tmp_path / "levers.toml"
    path.write_text(
        "weight_front_share = 0.5\ncompliance_steer_front_deg_per_kn = 0.2\n"
        "roll_steer_rear = -0.05\ncornering_scale_front = 1.2\n"
    )
    p = params_io.load_vehicle_toml(path)
    base = presets.default_car()
    # front axle weight share b / L at the preset's wheelbase
    assert float(p.b / (p.a + p.b)) == pytest.approx(0.5, rel=1e-12)
    assert float(p.a + p.b) == pytest.approx(float(base.a + base.b), rel=1e-12)
    # deg/kN in the file, rad/N inside
    assert float(p.steering.compliance_steer_front) == pytest.approx(0.2 * math.pi / 180 / 1000)
    assert float(V.get_field(p, "roll_steer_rear")) == -0.05
    assert float(p.wheels.cornering_scale_front) == 1.2
    q = params_io.load_vehicle_toml(params_io.save_vehicle_toml(p, tmp_path / "again.toml"))
    _assert_same(p, q)
    path.write_text("weight_front_share = 1.5\n")
    with pytest.raises(ValueError, match="'weight_front_share'"):
        params_io.load_vehicle_toml(path)
