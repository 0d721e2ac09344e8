"""The driver in the lap's loop: from the car's state on the track to the vehicle's controls
(docs/driver.md; docs/physics.md section 8).

Each step the driver previews the track and the reference speed, its lateral law gives a
steering command that reaches the wheels through the driver's reaction delay and steering lag
(:func:`diffveh.driving.driver.human_steer`), and its speed law gives one pedal signal: either
the speed-error law or the feed-forward law on the reference speed ahead with slip control on
the driven wheels. The pedal becomes drive and brake torques per wheel
(:func:`diffveh.model.pedals.controls_from_pedals`); the controls are then held over the step.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from diffveh.driving import driver as drv
from diffveh.model import pedals, resistance, suspension, tire, wheel
from diffveh.model.suspension import GRAVITY_MPS2
from diffveh.model.vehicle import VehicleParams, VehicleState
from diffveh.numerics.safe import smooth_abs
from diffveh.sim.frenet import LapState

if TYPE_CHECKING:
    from diffveh.sim.simulate import SimConfig

__all__ = ["controls", "normalised_slip"]


def normalised_slip(vehicle_params: VehicleParams, car: VehicleState):
    """(4,) [-] each tyre's slip ratio over its peak slip ratio, ``|kappa| / kappa_p``
    (smooth), with the peak at the static loads (it changes by a few per cent over the loads
    of a lap for S1).

    The slip angle is left out on purpose: with ``sqrt((kappa / kappa_p)^2 + (alpha /
    alpha_p)^2)`` the ABS released the brakes whenever the car cornered near its limit, and
    the limit driver arrived too fast (thesis course, aggression 1.0: off track at 350 m and
    spun; docs/envelope.md section 3).

    Example:
        >>> from diffveh.io.presets import default_car
        >>> from diffveh.model.equilibrium import static_state
        >>> car = default_car()
        >>> float(normalised_slip(car, static_state(car, 20.0)).max()) < 1e-5  # free rolling
        True
    """
    tp = wheel.axle_tire(vehicle_params.wheels)
    w = suspension.static_corner_loads(vehicle_params.mass, vehicle_params.a, vehicle_params.b)
    kappa_p = tire.peak_slip_ratio(tp, w)
    return smooth_abs(car.slip_long / kappa_p, 1e-6)


def controls(
    vehicle_params,
    driver,
    model,
    track,
    v_ref,
    state: LapState,
    memory: drv.DriverState,
    config: SimConfig,
    noise=None,
):
    """The driver's commands at ``state``: (Controls, steer, pedal, preview, next memory).

    ``noise`` (2,) [-]: the driver's unit steering and pedal noise at this step
    (:func:`diffveh.driving.driver.noise_at`), scaled by ``driver.steer_noise_rad`` and
    ``driver.pedal_noise``; None: none.

    The law's steering command passes through the driver's reaction delay and steering lag
    (:func:`diffveh.driving.driver.human_steer`); ``model`` is the driver's internal model of the
    car (:func:`diffveh.driving.driver.internal_model`); ``config`` is the lap's
    :class:`~diffveh.sim.simulate.SimConfig` (its step and smooth pedal / gear choice). One
    step of :func:`diffveh.sim.simulate.step` calls it first.
    """
    pv = drv.preview(driver, track, v_ref, state.s, state.car.u)
    steer_noise = 0.0 if noise is None else driver.steer_noise_rad * noise[0]
    pedal_noise = 0.0 if noise is None else driver.pedal_noise * noise[1]
    command = drv.lateral_control(
        driver,
        model,
        state.n,
        state.dpsi,
        state.car.u,
        state.car.r,
        pv.kappa_target,
        steer_noise,
        lateral_velocity=state.car.v,
    )
    steer, memory = drv.human_steer(driver, memory, command, config.dt)
    if driver.speed_law == "feedforward":
        v_t, a_t = drv.reference_ahead(driver, track, v_ref, state.s, state.car.u)
        drive_force, brake_force = pedals.full_pedal_forces(
            vehicle_params, state.car, smooth=config.smooth_gear
        )
        wh = vehicle_params.wheels
        front = vehicle_params.powertrain.drive_front_share
        driven = suspension.per_wheel(front, 1.0 - front) > 0.0
        mass = model.mass + 4.0 * wh.wheel_inertia / wh.wheel_radius**2
        resist = resistance.level_road_resistance(
            vehicle_params.resistance, vehicle_params.mass, state.car.u, GRAVITY_MPS2
        )
        pedal = drv.feedforward_pedal(
            driver, mass, v_t, a_t, state.car.u, resist, drive_force, brake_force, pedal_noise
        )
        pedal, brake_scale = drv.slip_control(
            driver, pedal, normalised_slip(vehicle_params, state.car), driven
        )
        pv = dataclasses.replace(pv, v_target=v_t)
    else:
        pedal = drv.longitudinal_control(driver, pv.v_target, state.car.u, pedal_noise)
        brake_scale = None
    ctrl = pedals.controls_from_pedals(
        vehicle_params, state.car, steer, pedal, smooth=config.smooth_gear
    )
    if brake_scale is not None:  # the ABS acts on each wheel's brake
        ctrl = dataclasses.replace(ctrl, brake_torque=ctrl.brake_torque * brake_scale)
    return ctrl, steer, pedal, pv, memory
