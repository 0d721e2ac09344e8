"""Starting states of the 10-DOF model: the static equilibrium and the linear steady turn.

* :func:`static_state`: the static ride height, heading along +x, wheels rolling at the road
  speed. At zero speed it is the model's exact equilibrium: the suspension preload makes the
  smoothed loads equal the static corner loads (docs/physics.md section 4) and the tyres'
  horizontal shifts fade out at standstill (docs/physics.md section 3), so every derivative
  is ~0.
* :func:`steady_cornering_state` and :func:`steady_load_guess`: the small-angle linear
  model's steady turn (docs/physics.md section 3a, the linear model): yaw rate ``u kappa``,
  each axle carrying its static share of ``m a_y`` (front ``b / L``, rear ``a / L``) at the
  tyres' cornering stiffness, roll from the roll gradient. A lap starts from it
  (docs/physics.md section 9) so that a start on a curve has no yaw and tyre-slip transient.

Example:
    >>> from diffveh.io.presets import default_car
    >>> s = steady_cornering_state(default_car(), 20.0, 0.01)  # R = 100 m, 4 m/s^2
    >>> round(float(s.r), 6)  # yaw rate u kappa [rad/s]
    0.2
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from diffveh.model import bicycle, suspension
from diffveh.model.balance import roll_gradient, wheelbase
from diffveh.model.vehicle import LoadGuess, VehicleParams, VehicleState

__all__ = ["static_state", "steady_cornering_state", "steady_load_guess"]


def static_state(params: VehicleParams, speed_mps=0.0) -> VehicleState:
    """State at the static ride height, heading along +x at ``speed_mps``, wheels rolling.

    At zero speed this is the exact static equilibrium (every derivative ~0).

    Example:
        >>> from diffveh.io.presets import default_car
        >>> car = default_car()
        >>> s = static_state(car, 20.0)
        >>> round(float(s.omega[0] * car.wheels.wheel_radius), 9)  # rolling at 20 m/s
        20.0
    """
    zero = jnp.zeros_like(jnp.asarray(params.mass))
    speed = zero + speed_mps
    zeros4 = jnp.zeros(4, dtype=zero.dtype)
    return VehicleState(
        x=zero,
        y=zero,
        psi=zero,
        z=zero,
        phi=zero,
        theta=zero,
        u=speed,
        v=zero,
        w=zero,
        p=zero,
        q=zero,
        r=zero,
        omega=jnp.ones(4, dtype=zero.dtype) * speed / params.wheels.wheel_radius,
        slip_lat=zeros4,
        slip_long=zeros4,
    )


def steady_cornering_state(params: VehicleParams, speed_mps, curvature) -> VehicleState:
    """:func:`static_state` turned into the linear model's steady turn of ``curvature``.

    Yaw rate ``u kappa``; roll ``dphi/da_y a_y``
    (:func:`diffveh.model.balance.roll_gradient`); tyre slips at which each axle carries its
    steady share of ``m a_y`` (front ``b / L``, rear ``a / L``) with the tyres' own cornering
    stiffness (:func:`diffveh.model.bicycle.tyre_cornering_stiffness`); lateral velocity from
    the rear axle's kinematics including its roll and compliance steer. Small-angle, linear: a
    start close to, not exactly at, the 10-DOF car's steady state, so that a lap on a curve
    does not begin with a step of the tyres' relaxed slips.

    Example:
        >>> from diffveh.io.presets import default_car
        >>> s = steady_cornering_state(default_car(), 20.0, 0.01)
        >>> bool(s.phi > 0)  # a left turn rolls the body to the right (ISO: positive)
        True
    """
    car = static_state(params, speed_mps)
    u = car.u
    r = u * curvature
    ay = u * r
    y_front, y_rear = _steady_axle_forces(params, ay)
    c_front, c_rear = bicycle.tyre_cornering_stiffness(params)
    phi = roll_gradient(params) * ay
    st = params.steering
    delta_rear = st.roll_steer_rear * phi + st.compliance_steer_rear * y_rear
    slip_front = -y_front / c_front  # ISO: the lateral force is -C tan(alpha)
    slip_rear = -y_rear / c_rear
    v = u * (slip_rear + delta_rear) + params.b * r
    return dataclasses.replace(
        car,
        r=r,
        v=v,
        phi=phi,
        slip_lat=suspension.per_wheel(slip_front, slip_rear),
    )


def _steady_axle_forces(params: VehicleParams, ay):
    """() [N] front and rear axle side forces of a steady turn at ``ay`` [m/s^2]: each axle's
    static share of ``m a_y`` (front ``b / L``, rear ``a / L``)."""
    length = wheelbase(params)
    return params.mass * ay * params.b / length, params.mass * ay * params.a / length


def steady_load_guess(params: VehicleParams, speed_mps, curvature) -> LoadGuess:
    """The :class:`~diffveh.model.vehicle.LoadGuess` of the linear steady turn of
    :func:`steady_cornering_state`: axle side forces ``m a_y b / L`` and ``m a_y a / L``,
    split equally between the wheels, and the jacking forces they give. A first warm start
    without a tyre evaluation (a time loop then refines it step by step).

    Example:
        >>> from diffveh.io.presets import default_car
        >>> car = default_car()
        >>> g = steady_load_guess(car, 20.0, 0.01)
        >>> round(float(g.fy_axles.sum() / (car.mass * 4.0)), 9)  # the axles carry m a_y
        1.0
    """
    y_front, y_rear = _steady_axle_forces(params, speed_mps * speed_mps * curvature)
    geom = suspension.corner_geometry(params.suspension, params.mass, params.a, params.b)
    f_jack = suspension.jacking_forces(geom, suspension.per_wheel(0.5 * y_front, 0.5 * y_rear))
    return LoadGuess(f_jack=f_jack, fy_axles=jnp.stack([y_front, y_rear]))
