"""Steering: the road-wheel angles from the steer command, roll steer and compliance steer.

The driver (or a test rig) commands the front road-wheel angle ``delta``. Suspension
kinematics and compliance add to it (Gillespie, "Fundamentals of Vehicle Dynamics", 1992,
ch. 6; Milliken & Milliken, "Race Car Vehicle Dynamics", 1995, ch. 5 and 17: roll steer and
lateral-force compliance steer as understeer contributions)::

    delta_front = delta - eps_f phi - c_f Y_f
    delta_rear  =       + eps_r phi + c_r Y_r

with ``phi`` the body roll (ISO: positive right side down, which is the roll of a left
turn), ``Y_f``, ``Y_r`` the axle lateral tyre forces in the wheel frames (left positive) and
the coefficients defined *understeer-positive on both axles*: a positive ``eps_f`` or ``c_f``
steers the front wheels out of the turn, a positive ``eps_r`` or ``c_r`` steers the rear
wheels into the turn (the same direction as the front), and both reduce the yaw response.
Their steady-state contributions to the understeer gradient are (:mod:`diffveh.model.bicycle`)::

    roll steer:        (eps_f + eps_r) * dphi/da_y              [rad per m/s^2]
    compliance steer:  through the effective axle cornering stiffness
                       C_f,eff = C_f / (1 + C_f c_f),  C_r,eff = C_r / (1 - C_r c_r)

(the latter is the same as adding ``c_f W_f + c_r W_r`` per g, W the static axle loads).
Both wheels of an axle get the same angle (parallel steer, no Ackermann).
"""

from __future__ import annotations

import dataclasses
import math

import jax

from diffveh.numerics.fields import param

__all__ = ["SteeringParams", "road_wheel_angles"]


_DEG_PER_KN = math.pi / 180.0 / 1000.0  # deg/kN -> rad/N


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class SteeringParams:
    """Steering range, roll steer and lateral-force compliance steer (float leaves, SI).

    Attributes:
        max_steer: () [rad] road-wheel steering range (for drivers' smooth limiting).
        roll_steer_front: () [rad/rad] front road-wheel steer out of the turn per unit of
            body roll (positive = roll understeer).
        roll_steer_rear: () [rad/rad] rear road-wheel steer into the turn per unit of body
            roll (positive = roll understeer).
        compliance_steer_front: () [rad/N] front road-wheel steer out of the turn per newton
            of front axle lateral force (positive = compliance understeer).
        compliance_steer_rear: () [rad/N] rear road-wheel steer into the turn per newton of
            rear axle lateral force (positive = compliance understeer).
    """

    max_steer: float = param(
        "rad", 0.0, math.pi / 2, "road-wheel steering range", lo_open=True, hi_open=True
    )
    roll_steer_front: float = param("-", -0.3, 0.3, "front roll steer, + = understeer")
    roll_steer_rear: float = param("-", -0.3, 0.3, "rear roll steer, + = understeer")
    compliance_steer_front: float = param(
        "rad/N",
        -0.5 * _DEG_PER_KN,
        0.5 * _DEG_PER_KN,
        "front lateral-force compliance steer, + = understeer",
    )
    compliance_steer_rear: float = param(
        "rad/N",
        -0.5 * _DEG_PER_KN,
        0.5 * _DEG_PER_KN,
        "rear lateral-force compliance steer, + = understeer",
    )


def road_wheel_angles(params: SteeringParams, steer, phi, fy_front_axle, fy_rear_axle):
    """Front and rear road-wheel angles [rad] (module docstring).

    Args:
        params: steering parameters.
        steer: [rad] commanded front road-wheel angle (positive turns left).
        phi: [rad] body roll angle (ISO, positive right side down).
        fy_front_axle: [N] sum of the front tyres' lateral forces in their wheel frames.
        fy_rear_axle: [N] the same at the rear.

    Returns:
        ``(delta_front, delta_rear)`` [rad].

    Example:
        >>> p = SteeringParams(0.44, 0.08, 0.04, 1.7e-6, 0.9e-6)
        >>> df, dr = road_wheel_angles(p, 0.05, 0.03, 5000.0, 4000.0)  # left turn
        >>> bool(df < 0.05) and bool(dr > 0.0)  # front steers out, rear into the turn
        True
    """
    front = steer - params.roll_steer_front * phi - params.compliance_steer_front * fy_front_axle
    rear = params.roll_steer_rear * phi + params.compliance_steer_rear * fy_rear_axle
    return front, rear
