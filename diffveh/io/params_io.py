"""Vehicle parameters from and to TOML files, and name-or-path resolution (:func:`get_vehicle`).

File format: flat ``key = value`` pairs, SI units with the unit in the key name (engine
speeds in rpm, the one non-SI unit, converted here). Every key is optional; missing keys come
from the base preset named by ``preset`` (default ``"default"``). Example::

    preset = "default"            # base vehicle (diffveh.io.presets)
    mass_kg = 1250.0
    cg_height_m = 0.52
    roll_front_share = 0.65       # sets the anti-roll bars, keeping the total roll stiffness
    weight_front_share = 0.52     # moves the mass centre at fixed wheelbase (b / L)
    tire_set = "S1"               # Pacejka '89 set by name ...
    tire_a3 = 1700.0              # ... with single coefficients overridden (formula units)

Unknown keys, wrong types, non-finite and out-of-range values are rejected with a
``ValueError`` naming the file, the key and what was expected; so are combinations that no car
has (:func:`_check_consistency`): engine maps that are not increasing or not of one length,
roll centres above the mass centre, and a mass centre too high for the track width (static
stability factor below :data:`MIN_STATIC_STABILITY_FACTOR`). :func:`save_vehicle_toml` writes
every key (a complete, self-contained file) and never overwrites an existing file.

Example:
    >>> import tempfile, pathlib
    >>> from diffveh.io.presets import default_car
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> path = save_vehicle_toml(default_car(), folder / "car.toml")
    >>> p = load_vehicle_toml(path)
    >>> round(float(p.mass), 1)
    1093.3
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from diffveh.io import presets, tire_sets
from diffveh.io.files import read_text
from diffveh.io.output import write_new_text
from diffveh.model import tire
from diffveh.model.balance import with_roll_front_share, with_weight_front_share
from diffveh.model.vehicle import VehicleParams, field_spec, get_field, replace_fields
from diffveh.numerics.fields import Spec

__all__ = [
    "FIELDS",
    "MIN_STATIC_STABILITY_FACTOR",
    "get_vehicle",
    "load_vehicle_toml",
    "save_vehicle_toml",
    "vehicle_to_toml",
]

_RPM = 2.0 * math.pi / 60.0
_DEG_PER_KN = math.pi / 180.0 / 1000.0  # deg/kN -> rad/N

#: [-] Smallest static stability factor ``SSF = t / (2 h_cg)`` a vehicle file may give (``t``
#: the mean of the front and rear track widths, NHTSA's definition): the lateral acceleration,
#: in g, at which a rigid car on a flat road tips onto its outer wheels. Road vehicles measure
#: 1.0-1.5 (NHTSA's rollover ratings: passenger cars 1.2-1.5, SUVs and pickups 1.0-1.3; the
#: lowest band of the ratings starts below 1.04); the presets 1.20. Below 1 the car would roll
#: over before its tyres reach the 1 g of road tyres on dry asphalt, which the model (tyres on
#: the road, linear suspension) does not describe: such a car rolls past 1 rad on the first
#: corner and the lap diverges (docs/physics.md section 9). A mass centre 1.9 m high on the
#: presets' 1.375 m track is SSF 0.36.
MIN_STATIC_STABILITY_FACTOR = 1.0


@dataclasses.dataclass(frozen=True)
class _Field:
    """One TOML key: the VehicleParams field it sets and the file's unit.

    The unit, range and meaning are the field's own (:func:`diffveh.model.vehicle.field_spec`);
    ``factor`` converts a file value to SI (``SI = file * factor``), ``unit`` names the file's
    unit where it is not the field's SI unit (rpm, deg/kN).
    """

    key: str
    field: str
    factor: float = 1.0
    unit: str | None = None

    @property
    def spec(self) -> Spec:
        return field_spec(self.field)

    @property
    def doc(self) -> str:
        return self.spec.doc

    @property
    def array(self) -> bool:
        return self.spec.array

    def expected(self) -> str:
        return self.spec.expected(self.factor, self.unit)

    def ok(self, x: float) -> bool:
        return self.spec.ok(x, self.factor)


def _f(key, field, **kw):
    return _Field(key=key, field=field, **kw)


#: TOML key -> VehicleParams field (SI units in the key name, engine speeds in rpm).
FIELDS: tuple[_Field, ...] = (
    _f("mass_kg", "mass"),
    _f("roll_inertia_kg_m2", "i_xx"),
    _f("pitch_inertia_kg_m2", "i_yy"),
    _f("yaw_inertia_kg_m2", "i_zz"),
    _f("cg_to_front_axle_m", "a"),
    _f("cg_to_rear_axle_m", "b"),
    _f("track_front_m", "track_front"),
    _f("track_rear_m", "track_rear"),
    _f("cg_height_m", "h_cg"),
    _f("roll_centre_height_front_m", "h_rc_front"),
    _f("roll_centre_height_rear_m", "h_rc_rear"),
    _f("spring_rate_front_n_per_m", "k_spring_front"),
    _f("spring_rate_rear_n_per_m", "k_spring_rear"),
    _f("damper_front_n_s_per_m", "c_damper_front"),
    _f("damper_rear_n_s_per_m", "c_damper_rear"),
    _f("arb_front_nm_per_rad", "k_arb_front"),
    _f("arb_rear_nm_per_rad", "k_arb_rear"),
    _f("wheel_radius_m", "wheel_radius"),
    _f("wheel_inertia_kg_m2", "wheel_inertia"),
    _f("engine_speed_rpm", "engine_speeds", factor=_RPM, unit="rpm"),
    _f("engine_full_load_torque_nm", "engine_torques"),
    _f("engine_min_rpm", "engine_min_speed", factor=_RPM, unit="rpm"),
    _f("shift_rpm", "shift_speed", factor=_RPM, unit="rpm"),
    _f("gear_ratios", "gear_ratios"),
    _f("final_drive", "final_drive"),
    _f("driveline_efficiency", "driveline_efficiency"),
    _f("drive_front_share", "drive_front_share"),
    _f("brake_torque_max_nm", "brake_torque_max"),
    _f("brake_bias_front", "brake_bias_front"),
    _f("drag_area_m2", "drag_area"),
    _f("air_density_kg_m3", "air_density"),
    _f("rolling_resistance", "rolling_resistance"),
    _f("max_steer_rad", "max_steer"),
    # Balance levers (diffveh.model.steering, diffveh.model.wheel; docs/physics.md "Balance
    # levers").
    _f("roll_steer_front", "roll_steer_front"),
    _f("roll_steer_rear", "roll_steer_rear"),
    _f(
        "compliance_steer_front_deg_per_kn",
        "compliance_steer_front",
        factor=_DEG_PER_KN,
        unit="deg/kN",
    ),
    _f(
        "compliance_steer_rear_deg_per_kn",
        "compliance_steer_rear",
        factor=_DEG_PER_KN,
        unit="deg/kN",
    ),
    _f("cornering_scale_front", "cornering_scale_front"),
    _f("cornering_scale_rear", "cornering_scale_rear"),
    _f("relaxation_length_lateral_m", "relaxation_length_lateral"),
    _f("relaxation_length_longitudinal_m", "relaxation_length_longitudinal"),
    _f("carcass_damping_s", "carcass_damping"),
)
_BY_KEY = {f.key: f for f in FIELDS}
_TIRE_FIELDS = tuple(f.name for f in dataclasses.fields(tire.TireParams))
_TIRE_KEYS = {f"tire_{name}": name for name in _TIRE_FIELDS}
_SPECIAL = ("preset", "tire_set", "roll_front_share", "weight_front_share")


def _bad(path, key, expected, got) -> ValueError:
    return ValueError(f"{path}: key '{key}': expected {expected}, got {got!r}")


def _number(path, key, value, expected) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _bad(path, key, expected, value)
    try:
        return float(value)
    except OverflowError:  # a TOML integer beyond the largest float
        raise _bad(path, key, expected, value) from None


def _checked(path, spec: _Field, value):
    """Validated internal value (scalar or array) for one key."""
    if spec.array:
        if not isinstance(value, list) or not value:
            raise _bad(path, spec.key, spec.expected(), value)
        xs = [_number(path, spec.key, v, spec.expected()) for v in value]
        for x in xs:
            if not spec.ok(x):
                raise _bad(path, spec.key, spec.expected(), value)
        return jnp.asarray(np.asarray(xs) * spec.factor, dtype=float)
    x = _number(path, spec.key, value, spec.expected())
    if not spec.ok(x):
        raise _bad(path, spec.key, spec.expected(), value)
    return jnp.asarray(x * spec.factor, dtype=float)


def _string(path, key, value) -> str:
    if not isinstance(value, str):
        raise _bad(path, key, "a string", value)
    return value


def _params_from_table(table: dict, path) -> VehicleParams:
    unknown = [k for k in table if k not in _BY_KEY and k not in _TIRE_KEYS and k not in _SPECIAL]
    if unknown:
        allowed = ", ".join([*_SPECIAL, *_BY_KEY, "tire_<coefficient>"])
        raise ValueError(
            f"{path}: unknown key '{unknown[0]}' (a value or a table); allowed keys: {allowed}"
        )
    base_name = _string(path, "preset", table.get("preset", "default"))
    try:
        params = presets.get_preset(base_name)
    except ValueError as err:
        raise ValueError(f"{path}: key 'preset': {err}") from None
    changes = {}
    for key, value in table.items():
        if key in _BY_KEY:
            changes[_BY_KEY[key].field] = _checked(path, _BY_KEY[key], value)
    params = replace_fields(params, **changes)

    tp = params.wheels.tire
    if "tire_set" in table:
        try:
            tp = tire_sets.load_tire_set(_string(path, "tire_set", table["tire_set"]))
        except ValueError as err:
            raise ValueError(f"{path}: key 'tire_set': {err}") from None
    overrides = {}
    for key, name in _TIRE_KEYS.items():
        if key in table:
            x = _number(path, key, table[key], "a finite number (formula units)")
            if not math.isfinite(x):
                raise _bad(path, key, "a finite number (formula units)", table[key])
            overrides[name] = jnp.asarray(x, dtype=float)
    params = replace_fields(params, tire=dataclasses.replace(tp, **overrides))

    _check_consistency(params, path, table)
    # Derived levers, after the plain keys (the roll split keeps the file's total roll
    # stiffness): weight split first, since it moves a and b.
    for key, setter, expected in (
        ("weight_front_share", with_weight_front_share, "a number"),
        ("roll_front_share", with_roll_front_share, "a number in (0, 1)"),
    ):
        if key in table:
            share = _number(path, key, table[key], expected)
            try:
                params = setter(params, share)
            except ValueError as err:
                raise ValueError(f"{path}: key '{key}': {err}") from None
    return params


def _check_consistency(params: VehicleParams, path, table) -> None:
    """Cross-field checks that single-key ranges cannot express (``ValueError`` naming the
    file, the keys and what was expected): the engine map, the roll centres below the mass
    centre, and the static stability factor (:data:`MIN_STATIC_STABILITY_FACTOR`)."""
    speeds = np.asarray(params.powertrain.engine_speeds)
    torques = np.asarray(params.powertrain.engine_torques)
    if speeds.size < 2 or np.any(np.diff(speeds) <= 0):
        raise _bad(
            path,
            "engine_speed_rpm",
            "at least 2 strictly increasing speeds",
            table.get("engine_speed_rpm", list(speeds / _RPM)),
        )
    if speeds.shape != torques.shape:
        raise ValueError(
            f"{path}: keys 'engine_speed_rpm' and 'engine_full_load_torque_nm': expected lists "
            f"of the same length, got {speeds.size} and {torques.size}"
        )
    for key, h in (
        ("roll_centre_height_front_m", params.suspension.h_rc_front),
        ("roll_centre_height_rear_m", params.suspension.h_rc_rear),
    ):
        if float(h) >= float(params.h_cg):
            raise _bad(
                path, key, f"a height below cg_height_m = {float(params.h_cg):g} m", float(h)
            )
    # the mass centre against the track width: the static rollover threshold
    h = float(params.h_cg)
    t_f, t_r = float(params.suspension.track_front), float(params.suspension.track_rear)
    track = 0.5 * (t_f + t_r)
    ssf = track / (2.0 * h)
    if not ssf >= MIN_STATIC_STABILITY_FACTOR:
        h_max = track / (2.0 * MIN_STATIC_STABILITY_FACTOR)
        raise ValueError(
            f"{path}: keys 'cg_height_m', 'track_front_m' and 'track_rear_m': expected a static "
            f"stability factor (track_front_m + track_rear_m) / 2 / (2 cg_height_m) of at least "
            f"{MIN_STATIC_STABILITY_FACTOR:g} (road cars 1.2-1.5, SUVs 1.0-1.3; below it the car "
            f"tips over before its tyres reach 1 g), got ({t_f:.4g} + {t_r:.4g}) / 2 / "
            f"(2 x {h:.4g}) = {ssf:.3g}: a cg_height_m of at most {h_max:.3f} m for these tracks"
        )


def read_toml(path: Path, what: str) -> dict:
    """The table of a TOML file; ``FileNotFoundError`` / ``ValueError`` naming the file."""
    text = read_text(path, what, f"a {what} (TOML, UTF-8 text)")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{path}: not valid TOML: {err}") from None
    except RecursionError:  # tomllib parses nested arrays and tables recursively
        raise ValueError(f"{path}: not valid TOML for a {what}: nested too deeply") from None


def load_vehicle_toml(path: str | os.PathLike) -> VehicleParams:
    """Read vehicle parameters from a TOML file (module docstring for the format).

    Args:
        path: the file.

    Returns:
        The :class:`~diffveh.model.vehicle.VehicleParams`.

    Raises:
        FileNotFoundError: the file does not exist (message names it).
        ValueError: invalid TOML, unknown key, wrong type, non-finite or out-of-range value
            (message names the file, the key and what was expected).

    Example:
        >>> import tempfile, pathlib
        >>> path = pathlib.Path(tempfile.mkdtemp()) / "my_car.toml"
        >>> _ = path.write_text('preset = "understeer"\\nmass_kg = 1200.0\\n')
        >>> float(load_vehicle_toml(path).mass)  # the understeer preset, 1200 kg
        1200.0
    """
    p = Path(path)
    return _params_from_table(read_toml(p, "vehicle parameter file"), p)


def _fmt(x: float) -> str:
    return repr(float(x))


def _tire_set_of(tp: tire.TireParams) -> tuple[str, dict[str, float]]:
    """Shipped set name that matches best and the coefficients that differ from it."""
    best = None
    for set_id in tire_sets.tire_set_names():
        ref = tire_sets.load_tire_set(set_id)
        diff = {
            n: float(getattr(tp, n))
            for n in _TIRE_FIELDS
            if float(getattr(tp, n)) != float(getattr(ref, n))
        }
        if best is None or len(diff) < len(best[1]):
            best = (set_id.split("_", 1)[0], diff)
    return best


def vehicle_to_toml(params: VehicleParams, title: str = "diffveh vehicle parameters") -> str:
    """TOML text of a parameter set (every key; round-trips through :func:`load_vehicle_toml`)."""
    lines = [f"# {title}", "# SI units (engine speeds in rpm); the unit is part of each key.", ""]
    lines.append('preset = "default"  # base for any key missing from this file')
    set_name, diff = _tire_set_of(params.wheels.tire)
    lines.append(f'tire_set = "{set_name}"  # Pacejka 89 coefficient set (diffveh.model.tire)')
    for name, value in diff.items():
        lines.append(f"tire_{name} = {_fmt(value)}  # override of set {set_name}")
    lines.append("")
    for spec in FIELDS:
        value = np.asarray(get_field(params, spec.field), dtype=float) / spec.factor
        lines.append(f"# {spec.doc}")
        if spec.array:
            lines.append(f"{spec.key} = [{', '.join(_fmt(v) for v in value.ravel())}]")
        else:
            lines.append(f"{spec.key} = {_fmt(value)}")
    return "\n".join(lines) + "\n"


def save_vehicle_toml(params: VehicleParams, path: str | os.PathLike) -> Path:
    """Write parameters to a new TOML file (never overwrites; atomic).

    Args:
        params: one car's parameters (concrete).
        path: requested file; if it exists, the first free ``name-N.toml`` beside it is used.

    Returns:
        The path actually written.

    Example:
        >>> import tempfile, pathlib
        >>> from diffveh.io.presets import default_car
        >>> folder = pathlib.Path(tempfile.mkdtemp())
        >>> save_vehicle_toml(default_car(), folder / "car.toml").name
        'car.toml'
        >>> save_vehicle_toml(default_car(), folder / "car.toml").name  # car.toml exists
        'car-1.toml'
    """
    return write_new_text(path, vehicle_to_toml(params))


def get_vehicle(name_or_toml_path: str | os.PathLike) -> VehicleParams:
    """A preset by name (``default``, ``understeer``, ``oversteer``) or a TOML file by path.

    Raises:
        ValueError: neither a preset name nor an existing ``.toml`` file (or an invalid file).
        FileNotFoundError: a ``.toml`` path that does not exist.

    Example:
        >>> from diffveh.model.balance import roll_front_share
        >>> round(float(roll_front_share(get_vehicle("understeer"))), 2)
        0.75
    """
    text = str(name_or_toml_path)
    if text.strip().lower() in presets.PRESETS:
        return presets.get_preset(text)
    path = Path(text)
    if path.suffix.lower() == ".toml" or path.is_file():
        return load_vehicle_toml(path)
    raise ValueError(
        f"unknown vehicle {text!r}: not a preset ({', '.join(presets.PRESETS)}) "
        "and not a .toml file"
    )
