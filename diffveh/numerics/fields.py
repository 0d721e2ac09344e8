"""The one description of a parameter field: its SI unit, its documented range, its meaning.

Every bounded leaf of a ``*Params`` dataclass declares itself with :func:`param`, which stores a
:class:`Spec` in the dataclass field's metadata. Everything that checks or moves a parameter
reads it from there: the validators (``driver.validate``, ``speed_profile.validate``), the TOML
readers (``diffveh.io.params_io``, ``diffveh.io.driver_io``), the sweep grid and the optimiser
(``diffveh.sim.parameters``). There is no second table of bounds or units.

Example:
    >>> import dataclasses
    >>> @dataclasses.dataclass(frozen=True)
    ... class P:
    ...     mass: float = param("kg", 0.0, 1e5, "total mass", lo_open=True)
    >>> s = spec_of(P, "mass")
    >>> s.unit, s.ok(1200.0), s.ok(0.0)
    ('kg', True, False)
    >>> s.expected()
    'a finite number in (0, 100000] kg'
"""

from __future__ import annotations

import dataclasses
import math

#: The metadata key of a field's :class:`Spec`.
KEY = "spec"


@dataclasses.dataclass(frozen=True)
class Spec:
    """A parameter field's unit and range (SI, as the field holds the value).

    Attributes:
        unit: SI unit of the value (``"-"`` for a dimensionless one).
        lo: lower bound.
        hi: upper bound.
        doc: one-line meaning.
        lo_open: the lower bound is excluded.
        hi_open: the upper bound is excluded.
        search: the narrower box a sweep or optimiser searches by default (None: ``(lo, hi)``).
        array: the field holds an array (each element checked against the range).
    """

    unit: str
    lo: float
    hi: float
    doc: str = ""
    lo_open: bool = False
    hi_open: bool = False
    search: tuple[float, float] | None = None
    array: bool = False

    def ok(self, x: float, factor: float = 1.0) -> bool:
        """``x * factor`` (e.g. a file value times its unit factor) finite and in range."""
        v = float(x) * factor
        above = v > self.lo if self.lo_open else v >= self.lo
        below = v < self.hi if self.hi_open else v <= self.hi
        return math.isfinite(v) and above and below

    def expected(self, factor: float = 1.0, unit: str | None = None) -> str:
        """What a value must be, in the units of ``value * factor = SI`` (e.g. rpm)."""
        lo = "(" if self.lo_open else "["
        hi = ")" if self.hi_open else "]"
        what = "a list of finite numbers" if self.array else "a finite number"
        u = self.unit if unit is None else unit
        suffix = f" {u}" if u and u != "-" else ""
        return f"{what} in {lo}{_fmt(self.lo / factor)}, {_fmt(self.hi / factor)}{hi}{suffix}"

    @property
    def closed(self) -> tuple[float, float]:
        """The range as a closed interval (open ends moved one float inside)."""
        lo = math.nextafter(self.lo, math.inf) if self.lo_open else self.lo
        hi = math.nextafter(self.hi, -math.inf) if self.hi_open else self.hi
        return lo, hi

    @property
    def box(self) -> tuple[float, float]:
        """The default search box: :attr:`search`, else :attr:`closed`."""
        return self.search if self.search is not None else self.closed


def _fmt(x: float) -> str:
    # values converted from SI to a file unit carry rounding noise (30000 rpm -> 30000.000004)
    return f"{float(f'{x:.12g}'):g}"


def param(
    unit: str,
    lo: float,
    hi: float,
    doc: str = "",
    *,
    default=dataclasses.MISSING,
    lo_open: bool = False,
    hi_open: bool = False,
    search: tuple[float, float] | None = None,
    array: bool = False,
):
    """A dataclass field carrying its :class:`Spec` (use as ``name: float = param(...)``)."""
    spec = Spec(unit, float(lo), float(hi), doc, lo_open, hi_open, search, array)
    return dataclasses.field(default=default, metadata={KEY: spec})


def spec_of(cls, name: str) -> Spec | None:
    """The :class:`Spec` of field ``name`` of dataclass ``cls`` (None if it has none)."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            return f.metadata.get(KEY)
    raise KeyError(f"{cls.__name__} has no field {name!r}")


def specs(cls) -> dict[str, Spec]:
    """``{field name: Spec}`` of every field of ``cls`` that declares one, in field order."""
    return {f.name: f.metadata[KEY] for f in dataclasses.fields(cls) if KEY in f.metadata}
