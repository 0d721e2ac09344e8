"""The shipped Pacejka '89 coefficient sets (``pacejka89_sets.csv`` beside this module).

The tyre model (:mod:`diffveh.model.tire`) does no file I/O; this module reads the sets.
Their sources and licences: README "Data and licences".
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import importlib.resources
import io

import jax.numpy as jnp

from diffveh.model.tire import TireParams

__all__ = ["load_tire_set", "tire_set_names"]

_CSV_NAME = "pacejka89_sets.csv"
_FIELDS = tuple(f.name for f in dataclasses.fields(TireParams))


@functools.lru_cache(maxsize=1)
def _read_sets() -> dict[str, dict[str, float]]:
    """Parse the shipped csv once: ``{set_id: {field: value}}``; blank cells are 0.0."""
    text = importlib.resources.files("diffveh.io").joinpath(_CSV_NAME).read_text(encoding="utf-8")
    rows = [line for line in text.splitlines() if line.strip() and not line.startswith("#")]
    sets: dict[str, dict[str, float]] = {}
    for row in csv.DictReader(io.StringIO("\n".join(rows))):
        values = {}
        for field in _FIELDS:
            cell = (row.get(field) or "").strip()
            values[field] = float(cell) if cell else 0.0
        sets[row["set_id"].strip()] = values
    return sets


def tire_set_names() -> list[str]:
    """Full ids of the shipped coefficient sets, in file order.

    Returns:
        The ``set_id`` column of ``diffveh/io/pacejka89_sets.csv``.

    Example:
        >>> tire_set_names()[0]
        'S1_Racer_default_GentaP63'
    """
    return list(_read_sets())


def load_tire_set(name: str = "S1") -> TireParams:
    """Load a shipped Pacejka '89 coefficient set.

    Args:
        name: the full ``set_id`` (``"S1_Racer_default_GentaP63"``) or its short prefix before
            the first underscore (``"S1"``, ``"S2"``, ``"S3"``, ``"S3b"``); case-insensitive.

    Returns:
        The coefficients as :class:`TireParams` (float arrays of JAX's default float dtype).

    Raises:
        ValueError: the name matches no shipped set; the message lists the available ones.

    Example:
        >>> p = load_tire_set("s1")
        >>> round(float(p.a0), 3)
        1.3
    """
    sets = _read_sets()
    key = str(name).strip().lower()
    for set_id, values in sets.items():
        if key in (set_id.lower(), set_id.split("_", 1)[0].lower()):
            return TireParams(**{k: jnp.asarray(v, dtype=float) for k, v in values.items()})
    available = ", ".join(f"{s.split('_', 1)[0]} ({s})" for s in sets)
    raise ValueError(f"unknown tyre set {name!r}; available sets: {available}")
