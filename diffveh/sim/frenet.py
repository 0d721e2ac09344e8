"""The car's pose relative to the track (Frenet coordinates), integrated with the vehicle
(docs/physics.md section 9):

    ds/dt    = (u cos(dpsi) - v sin(dpsi)) / (1 - n kappa(s))
    dn/dt    =  u sin(dpsi) + v cos(dpsi)
    ddpsi/dt =  dpsi_vehicle/dt - kappa(s) ds/dt

with ``s`` the distance along the reference line, ``n`` the lateral offset (left positive)
and ``dpsi`` the heading error. They give offset and heading error directly and smoothly (no
nearest-point search in the loop, so costs are smooth functions of the parameters); world x,
y, psi are integrated too, for plots. ``1 - n kappa`` stays positive on the track and is
bounded smoothly away from zero far off it (``smooth_max(., 0.1, 0.05)``).

Example:
    >>> import jax.numpy as jnp
    >>> from diffveh.driving import centreline
    >>> from diffveh.io.presets import default_car
    >>> ring = centreline.process(centreline.circle_points(50.0, 100), jnp.full(100, 4.0),
    ...                           jnp.full(100, 4.0), correct_widths=False)
    >>> st = initial_state(default_car(), ring, 15.0)
    >>> round(float(st.car.r * 50.0), 1)  # the steady turn of the 50 m circle: r = u / R
    15.0
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from diffveh.driving.track import Track, interpolate
from diffveh.model import equilibrium
from diffveh.model.vehicle import VehicleParams, VehicleState
from diffveh.numerics import fastmath
from diffveh.numerics.safe import smooth_max

__all__ = ["LapState", "initial_state", "pose_rates"]


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class LapState:
    """What a lap integrates: the vehicle state and the track-relative pose.

    Attributes:
        car: the :class:`~diffveh.model.vehicle.VehicleState`.
        s: () [m] distance travelled along the track since the start (not wrapped).
        n: () [m] lateral offset from the reference line, left positive.
        dpsi: () [rad] heading error psi - psi_track.
    """

    car: VehicleState
    s: jax.Array
    n: jax.Array
    dpsi: jax.Array


def initial_state(vehicle_params: VehicleParams, track: Track, v0, curvature=None) -> LapState:
    """On the reference line at s = 0, heading along it at speed ``v0``, wheels rolling.

    The car starts in the linear model's steady turn of ``curvature`` (default: the track's
    at s = 0; a lap passes the driver's previewed target curvature)
    (:func:`diffveh.model.equilibrium.steady_cornering_state`: yaw rate, lateral velocity,
    roll and tyre slips), so that a lap starting on a curve does not begin with a yaw and
    tyre-slip transient (the module docstring builds one).
    """
    tp = interpolate(track, jnp.zeros(()))
    kappa = tp.curvature if curvature is None else curvature
    car = equilibrium.steady_cornering_state(vehicle_params, v0, kappa)
    car = dataclasses.replace(car, x=tp.x, y=tp.y, psi=tp.heading)
    zero = jnp.zeros_like(car.u)
    return LapState(car=car, s=zero, n=zero, dpsi=zero)


def pose_rates(state: LapState, d_car: VehicleState, kappa):
    """ds/dt, dn/dt, d(dpsi)/dt of the track-relative pose (module docstring) from the
    vehicle's state derivative ``d_car`` and the track curvature ``kappa`` at ``state.s``.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> from diffveh.model.equilibrium import static_state
        >>> car = static_state(default_car(), 20.0)
        >>> zero = jnp.zeros(())
        >>> st = LapState(car=car, s=zero, n=zero, dpsi=jnp.asarray(0.1))  # 0.1 rad to the left
        >>> d_car = dataclasses.replace(car, psi=jnp.asarray(0.2))  # yaw rate of R = 100 m
        >>> s_dot, n_dot, dpsi_dot = pose_rates(st, d_car, 0.01)  # on a curve of R = 100 m
        >>> round(float(n_dot), 4), round(float(s_dot), 1)  # u sin(dpsi), ~u cos(dpsi)
        (1.9967, 19.9)
        >>> bool(dpsi_dot > 0)  # the car yaws a little faster than the road turns
        True
    """
    c, s_ = fastmath.cos(state.dpsi), fastmath.sin(state.dpsi)
    u, v = state.car.u, state.car.v
    # 1 - n kappa stays positive on track; bounded smoothly away from 0 far off it
    scale = smooth_max(1.0 - state.n * kappa, 0.1, 0.05)
    s_dot = (u * c - v * s_) / scale
    n_dot = u * s_ + v * c
    return s_dot, n_dot, d_car.psi - kappa * s_dot
