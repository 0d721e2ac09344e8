"""The bounded reparametrisation the optimiser works in.

:class:`Space` maps an unconstrained vector ``z`` to the box with a sigmoid,
``x = lo + (hi - lo) sigmoid(z)``, so an optimiser working on ``z`` can never leave the box;
:meth:`Space.to_unconstrained` is its inverse (values are first clipped a hair inside the box).

The names, bounds and units are :mod:`diffveh.sim.parameters`'.

Example:
    >>> from diffveh.driving import driver
    >>> from diffveh.io import presets
    >>> from diffveh.driving.speed_profile import SpeedProfileParams
    >>> from diffveh.sim.parameters import apply
    >>> car = presets.get_preset("default")
    >>> space = Space.create(["roll_front_share", "a_lat_max"], car)
    >>> x = space.from_unconstrained(space.to_unconstrained([0.6, 8.0]))
    >>> car2, drv2, lim2 = apply(space.as_dict(x), car, driver.make_driver(car),
    ...                          SpeedProfileParams())"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from diffveh.model import vehicle
from diffveh.sim.parameters import all_bounds, check_names, check_value

__all__ = ["Space"]


import dataclasses


@dataclasses.dataclass(frozen=True)
class Space:
    """An ordered set of bounded parameters and the sigmoid map to an unconstrained vector.

    Example (no unconstrained value leaves the box; see docs/optimisation.md):
        >>> space = Space.create(["xi", "omega"])
        >>> space.bounds_dict()
        {'xi': (0.2, 3.0), 'omega': (0.1, 5.0)}
        >>> z = space.to_unconstrained([1.0, 4.0])
        >>> [round(float(v), 9) for v in space.from_unconstrained(z)]
        [1.0, 4.0]
        >>> space.contains(space.from_unconstrained([-1e3, 1e3]))
        True

    Attributes:
        names: parameter names (a subset of :data:`~diffveh.sim.parameters.NAMES` or
            :data:`~diffveh.sim.parameters.EXTRA_NAMES`).
        lo: lower bounds, one per name.
        hi: upper bounds, one per name.
    """

    names: tuple[str, ...]
    lo: tuple[float, ...]
    hi: tuple[float, ...]

    @classmethod
    def create(
        cls, names: Sequence[str], car: vehicle.VehicleParams | None = None, *, flag: str = ""
    ) -> Space:
        """The space of ``names`` with the documented bounds for ``car``
        (:func:`~diffveh.sim.parameters.bounds`)."""
        names = check_names(names, allow_extra=True, flag=flag)
        b = all_bounds(car)
        return cls(
            names=names,
            lo=tuple(float(b[n][0]) for n in names),
            hi=tuple(float(b[n][1]) for n in names),
        )

    @property
    def size(self) -> int:
        return len(self.names)

    def bounds_dict(self) -> dict[str, tuple[float, float]]:
        return {n: (lo, hi) for n, lo, hi in zip(self.names, self.lo, self.hi, strict=True)}

    def from_unconstrained(self, z):
        """Box values ``lo + (hi - lo) sigmoid(z)`` (differentiable)."""
        lo, hi = jnp.asarray(self.lo), jnp.asarray(self.hi)
        return lo + (hi - lo) * jax.nn.sigmoid(jnp.asarray(z))

    def to_unconstrained(self, x, margin: float = 1e-6):
        """Inverse of :meth:`from_unconstrained`, after clipping ``x`` a ``margin`` (relative
        to the box width) inside the box."""
        lo, hi = np.asarray(self.lo), np.asarray(self.hi)
        u = (np.asarray(x, dtype=float) - lo) / (hi - lo)
        u = np.clip(u, margin, 1.0 - margin)
        return jnp.asarray(np.log(u) - np.log1p(-u))

    def check(self, x, flag: str = "") -> np.ndarray:
        """Concrete values as a float array, ``ValueError`` for any outside the box."""
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.shape != (self.size,):
            raise ValueError(f"expected {self.size} values ({', '.join(self.names)}), got {x}")
        for n, v, lo, hi in zip(self.names, x, self.lo, self.hi, strict=True):
            check_value(n, v, (lo, hi), flag)
        return x

    def contains(self, x) -> bool:
        """All values inside the closed box (and finite)."""
        x = np.asarray(x, dtype=float)
        return bool(
            np.all(np.isfinite(x))
            and np.all(x >= np.asarray(self.lo))
            and np.all(x <= np.asarray(self.hi))
        )

    def as_dict(self, x) -> dict:
        """``{name: x[i]}`` (keeps arrays or tracers as they are)."""
        return {n: x[i] for i, n in enumerate(self.names)}

    def floats(self, x) -> dict[str, float]:
        """``{name: float(x[i])}`` for reports."""
        x = np.asarray(x, dtype=float)
        return {n: float(x[i]) for i, n in enumerate(self.names)}

    def vector(self, values: Mapping[str, float]) -> np.ndarray:
        """The values of a ``{name: value}`` mapping in this space's order."""
        missing = [n for n in self.names if n not in values]
        if missing:
            raise ValueError(f"missing parameter value(s): {', '.join(missing)}")
        return np.array([float(values[n]) for n in self.names])

    def sample(self, n: int, seed: int = 0, edge: float = 0.02) -> np.ndarray:
        """(n, size) points: the box corners pulled ``edge`` (relative) inside, then uniform
        random points (deterministic for a seed)."""
        lo, hi = np.asarray(self.lo), np.asarray(self.hi)
        rng = np.random.default_rng(seed)
        pts = [lo + (hi - lo) * edge, hi - (hi - lo) * edge]
        while len(pts) < n:
            pts.append(lo + (hi - lo) * rng.uniform(size=self.size))
        return np.array(pts[:n])
