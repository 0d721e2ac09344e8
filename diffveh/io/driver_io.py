"""Driver settings from and to TOML files, and profile-or-path resolution (:func:`get_driver`).

File format (like the vehicle's, :mod:`diffveh.io.params_io`): flat ``key = value`` pairs, SI
units with the unit in the key name, every key optional. Missing keys come from the base
profile named by ``profile`` (default ``"machine"``) and the law's default gains::

    profile = "average"           # base driver (diffveh.driving.driver.PROFILES)
    law = "thesis"                # thesis | heilmeier | eom
    speed_law = "feedforward"     # preview | feedforward
    aggression = 0.9              # fraction of the car's envelope (envelope profile only)
    xi = 0.8                      # damping ratio of the desired offset decay [-]
    omega_rad_s = 2.0             # its natural frequency
    kp_rad_m = 1.0                # curvature feedback gain
    reaction_delay_s = 0.15
    steer_lag_s = 0.1
    preview_time_s = 0.6
    steer_noise_deg = 0.1         # road-wheel steering noise (standard deviation)
    noise_seed = 7                # which realisation of it

    [internal_model]              # multipliers on the true car's values (1.0 = exact)
    mass = 1.25
    c_rear = 0.9

Unknown keys, wrong types, non-finite and out-of-range values are rejected with a
``ValueError`` naming the file, the key and what was expected. :func:`save_driver_toml` never
overwrites a file.

Example:
    >>> import tempfile, pathlib
    >>> from diffveh.driving import driver
    >>> from diffveh.io import presets
    >>> car = presets.default_car()
    >>> path = save_driver_toml(driver.make_driver(car, profile="expert"),
    ...                         pathlib.Path(tempfile.mkdtemp()) / "expert.toml")
    >>> d = load_driver_toml(path, car)
    >>> d.law, float(d.reaction_delay_s)
    ('heilmeier', 0.1)
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path

from diffveh.driving import driver as drv
from diffveh.io.output import write_new_text
from diffveh.io.params_io import read_toml

__all__ = ["KEYS", "driver_to_toml", "get_driver", "load_driver_toml", "save_driver_toml"]

#: TOML key -> (DriverParams field, unit factor to SI, meaning). Ranges: driver.BOUNDS.
KEYS = {
    "xi": ("xi", 1.0, "damping ratio of the desired offset decay [-]"),
    "omega_rad_s": ("omega", 1.0, "natural frequency of the desired offset decay [rad/s]"),
    "kp_rad_m": ("kp", 1.0, "curvature feedback gain K_p [rad m]"),
    "speed_gain_s3_per_m3": ("speed_gain", 1.0, "k_u of the speed law tanh(k_u e^3)"),
    "preview_base_m": ("preview_base", 1.0, "constant part of the look-ahead distance [m]"),
    "preview_time_s": ("preview_time", 1.0, "speed-proportional look-ahead [s]"),
    "reaction_delay_s": ("reaction_delay_s", 1.0, "pure delay of the steering [s]"),
    "steer_lag_s": ("steer_lag_s", 1.0, "first-order steering lag time constant [s]"),
    "max_steer_deg": ("max_steer", math.pi / 180.0, "road-wheel steering limit [deg]"),
    "aggression": ("aggression", 1.0, "fraction of the car's envelope used [-]"),
    "speed_kp_per_s": ("speed_kp", 1.0, "feedforward speed law: speed-loop gain [1/s]"),
    "speed_lead_s": ("speed_lead_s", 1.0, "feedforward speed law: reference read ahead [s]"),
    "slip_limit": ("slip_limit", 1.0, "feedforward speed law: slip-control onset [-]"),
    "sideslip_gain": ("sideslip_gain", 1.0, "countersteer per rad of rear slip past peak [-]"),
    "steer_noise_deg": ("steer_noise_rad", math.pi / 180.0, "road-wheel steering noise std [deg]"),
    "pedal_noise": ("pedal_noise", 1.0, "pedal noise std, in pedal travel [-]"),
    "noise_time_s": ("noise_time_s", 1.0, "correlation time of the noise [s]"),
    "noise_seed": ("noise_seed", 1.0, "which realisation of the noise (a whole number)"),
}
_STRINGS = ("profile", "law", "speed_law")
_TABLE = "internal_model"
#: [rad] range of ``max_steer_deg`` (in rad).
_MAX_STEER_RANGE = (math.radians(5.0), math.radians(60.0))


def _bad(path, key, expected, got) -> ValueError:
    return ValueError(f"{path}: key '{key}': expected {expected}, got {got!r}")


def _number(path, key, value, lo, hi, factor=1.0) -> float:
    expected = f"a number in [{lo / factor:g}, {hi / factor:g}]"
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _bad(path, key, expected, value)
    try:
        x = float(value) * factor
    except OverflowError:  # a TOML integer beyond the largest float
        raise _bad(path, key, expected, value) from None
    if not math.isfinite(x) or not lo <= x <= hi:
        raise _bad(path, key, expected, value)
    return x


def driver_from_table(table: dict, car, path="driver settings", law: str | None = None):
    """A :class:`~diffveh.driving.driver.DriverParams` from a parsed TOML table (``ValueError``
    naming ``path`` and the key). ``law``, if given, replaces the file's."""
    unknown = [k for k in table if k not in KEYS and k not in _STRINGS and k != _TABLE]
    if unknown:
        raise ValueError(
            f"{path}: unknown key(s) {', '.join(repr(k) for k in unknown)}; expected "
            f"{', '.join((*_STRINGS, *KEYS))} and an [{_TABLE}] table"
        )
    for key in _STRINGS:
        if key in table and not isinstance(table[key], str):
            raise _bad(path, key, "a string", table[key])
    profile = table.get("profile", "machine")
    if profile not in drv.PROFILES:
        raise _bad(path, "profile", f"one of {', '.join(drv.PROFILES)}", profile)
    file_law = table.get("law")
    if file_law is not None and file_law not in drv.LAWS:
        raise _bad(path, "law", f"one of {', '.join(drv.LAWS)}", file_law)
    file_speed_law = table.get("speed_law")
    if file_speed_law is not None and file_speed_law not in drv.SPEED_LAWS:
        raise _bad(path, "speed_law", f"one of {', '.join(drv.SPEED_LAWS)}", file_speed_law)
    gains = {}
    for key, (field, factor, _doc) in KEYS.items():
        if key in table:
            lo, hi = _MAX_STEER_RANGE if field == "max_steer" else drv.BOUNDS[field]
            gains[field] = _number(path, key, table[key], lo, hi, factor)
    seed = gains.get("noise_seed", 0.0)
    if seed != math.floor(seed):
        raise _bad(path, "noise_seed", "a whole number", table["noise_seed"])
    mults = table.get(_TABLE, {})
    if not isinstance(mults, dict):
        raise _bad(path, _TABLE, "a table of multipliers", mults)
    bad = [k for k in mults if k not in drv.MULTIPLIER_KEYS]
    if bad:
        raise ValueError(
            f"{path}: [{_TABLE}]: unknown key(s) {', '.join(repr(k) for k in bad)}; expected "
            + ", ".join(drv.MULTIPLIER_KEYS)
        )
    lo, hi = drv.MULTIPLIER_BOUNDS
    mult = {k: _number(path, f"{_TABLE}.{k}", v, lo, hi) for k, v in mults.items()}
    return drv.make_driver(
        car,
        multipliers=mult,
        law=law or file_law,
        profile=profile,
        speed_law=file_speed_law,
        **gains,
    )


def load_driver_toml(path: str | os.PathLike, car, law: str | None = None):
    """Read a driver from a TOML file (module docstring for the format).

    Args:
        path: the file.
        car: the car it drives (its steering limit is the default ``max_steer``).
        law: optional law replacing the file's.

    Raises:
        FileNotFoundError: the file does not exist.
        ValueError: invalid TOML, unknown key, wrong type or out-of-range value (the message
            names the file and the key).
    """
    p = Path(path)
    return driver_from_table(read_toml(p, "driver file"), car, p, law)


def driver_to_toml(driver: drv.DriverParams, title: str = "diffveh driver") -> str:
    """Every key of ``driver`` as TOML text (a complete, self-contained file)."""
    lines = [f"# {title}", f'law = "{driver.law}"', f'speed_law = "{driver.speed_law}"']
    for key, (field, factor, doc) in KEYS.items():
        lines.append(f"{key} = {float(getattr(driver, field)) / factor!r}  # {doc}")
    lines += ["", f"[{_TABLE}]"]
    lines += [f"{k} = {float(getattr(driver.multipliers, k))!r}" for k in drv.MULTIPLIER_KEYS]
    return "\n".join(lines) + "\n"


def save_driver_toml(driver: drv.DriverParams, path: str | os.PathLike) -> Path:
    """Write ``driver`` to a new TOML file (never overwrites; written atomically)."""
    return write_new_text(path, driver_to_toml(driver))


def get_driver(spec: str | os.PathLike, car, law: str | None = None, skill=None):
    """A driver by profile name (:data:`diffveh.driving.driver.PROFILES`) or TOML file path.

    Args:
        spec: profile name or ``.toml`` path.
        car: the car it drives.
        law: optional law (replaces the profile's or file's).
        skill: optional mass multiplier of the internal model (replaces theirs).

    Example:
        >>> from diffveh.io import presets
        >>> d = get_driver("novice", presets.default_car(), law="thesis")
        >>> d.law, float(d.multipliers.mass)
        ('thesis', 1.5)
    """
    if law is not None and law not in drv.LAWS:
        raise ValueError(f"--law {law!r}: expected one of {', '.join(drv.LAWS)}")
    text = str(spec)
    if text in drv.PROFILES:
        d = drv.make_driver(car, skill=skill, law=law, profile=text)
    else:
        path = Path(text)
        if path.suffix.lower() != ".toml" and not path.is_file():
            raise ValueError(
                f"unknown driver {text!r}: not a profile ({', '.join(drv.PROFILES)}) "
                "and not a .toml file"
            )
        d = load_driver_toml(path, car, law)
        if skill is not None:
            d = dataclasses.replace(
                d, multipliers=dataclasses.replace(d.multipliers, mass=float(skill))
            )
    return drv.validate(d, where=f"driver {text}")
