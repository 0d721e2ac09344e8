"""What a simulated lap returns: its recorded time histories (:class:`History`) and its
figures (:class:`~diffveh.sim.metrics.Summary`), together a :class:`LapResult`.

The histories hold one record every ``SimConfig.record_every`` steps, frozen at the last live
record after the finish (``active`` is then False); the figures are those of docs/physics.md
section 9 (lap time, failure flags, offset statistics, the smooth cost terms).

Example:
    >>> import jax.numpy as jnp
    >>> h = History(**{f.name: jnp.zeros(3) for f in dataclasses.fields(History)})
    >>> s = Summary(**{f.name: jnp.asarray(1.5) for f in dataclasses.fields(Summary)})
    >>> res = LapResult(history=h, summary=s)
    >>> float(res.summary.lap_time), res.history.speed.shape
    (1.5, (3,))
"""

from __future__ import annotations

import dataclasses

import jax

from diffveh.sim.metrics import Summary

__all__ = ["History", "LapResult"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class History:
    """A lap's time histories: one record every ``record_every`` steps (leading axis K; a
    leading batch axis before it in a batch), frozen after the finish.

    Attributes:
        t: (K,) [s] time.
        s: (K,) [m] distance along the track.
        x: (K,) [m] world x of the mass centre.
        y: (K,) [m] world y.
        offset: (K,) [m] lateral offset, left positive.
        heading_error: (K,) [rad] psi - psi_track.
        steer: (K,) [rad] steering command (road-wheel angle before roll / compliance steer).
        pedal: (K,) [-] throttle > 0 > brake.
        speed: (K,) [m/s] forward speed u.
        v_target: (K,) [m/s] the driver's target speed.
        lateral_velocity: (K,) [m/s] v.
        lateral_acceleration: (K,) [m/s^2].
        yaw_rate: (K,) [rad/s] r.
        roll: (K,) [rad] phi.
        pitch: (K,) [rad] theta.
        fz: (K, 4) [N] tyre normal loads.
        utilisation: (K, 4) [-] tyre utilisation.
        gear: (K,) [-] engaged gear (1-based).
        off_track: (K,) [bool] the mass centre is beyond a track edge.
        active: (K,) [bool] the record is before the finish (and the state finite and within
            the physical bounds, :func:`diffveh.sim.metrics.bound_checks`).
    """

    t: jax.Array
    s: jax.Array
    x: jax.Array
    y: jax.Array
    offset: jax.Array
    heading_error: jax.Array
    steer: jax.Array
    pedal: jax.Array
    speed: jax.Array
    v_target: jax.Array
    lateral_velocity: jax.Array
    lateral_acceleration: jax.Array
    yaw_rate: jax.Array
    roll: jax.Array
    pitch: jax.Array
    fz: jax.Array
    utilisation: jax.Array
    gear: jax.Array
    off_track: jax.Array
    active: jax.Array


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class LapResult:
    """A simulated lap: its :class:`History` and its :class:`~diffveh.sim.metrics.Summary`.

    Its figures are read from the two parts: ``res.summary.lap_time``, ``res.history.speed``
    (``res.summary.off_track`` is the lap's flag, ``res.history.off_track`` the per-record one).

    Attributes:
        history: the time histories.
        summary: the lap's figures (lap time, flags, offsets, smooth cost terms).
    """

    history: History
    summary: Summary

    def __getattr__(self, name):
        # only called for names that are not fields: the figures are read from the two parts
        # (the flat names of before the lap engine, ``res.lap_time``, are gone); a name of a
        # part says where it is. Guard the fields themselves so that a half-built object
        # (unpickling, tree unflattening) cannot recurse.
        if name.startswith("__") or name in ("history", "summary"):
            raise AttributeError(name)
        where = [
            part
            for part, cls in (("summary", Summary), ("history", History))
            if name in _FIELDS[cls]
        ]
        hint = f": read {' or '.join(f'.{w}.{name}' for w in where)}" if where else ""
        raise AttributeError(f"LapResult has no field {name!r}{hint}")


_FIELDS = {cls: {f.name for f in dataclasses.fields(cls)} for cls in (History, Summary)}
