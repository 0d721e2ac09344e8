"""Standard open-loop vehicle-engineering manoeuvres: step steer, sine steer, brake stop.

The public face of the manoeuvres (the command line and the figures use it); each lives in its
own module:

* :mod:`diffveh.sim.manoeuvre_rig`: the shared open-loop rig (straight running at the test
  speed, prescribed steer, the PI speed loop on the pedal, the jit-compiled scan of the
  10-DOF model) and the argument checks;
* :mod:`diffveh.sim.manoeuvre_history`: the sampled :class:`History` and the figures'
  strict-JSON form;
* :mod:`diffveh.sim.step_steer`: ISO 7401 step steer (:func:`step_steer`,
  :func:`default_steer` for the 4 m/s^2 level);
* :mod:`diffveh.sim.sine_steer`: ISO 7401 continuous sinusoidal steer, the frequency response
  at one frequency (:func:`sine_steer`);
* :mod:`diffveh.sim.brake_stop`: straight-line braking to rest (:func:`brake_stop`).

Example:
    >>> from diffveh.io.presets import default_car
    >>> check_speed(20.0)
    20.0
    >>> res = brake_stop(default_car(), 10.0)
    >>> res.summary()["manoeuvre"], isinstance(res.history, History)
    ('brake', True)
"""

from __future__ import annotations

from diffveh.sim.brake_stop import BrakeStopResult, brake_stop
from diffveh.sim.manoeuvre_history import History
from diffveh.sim.manoeuvre_rig import (
    MAX_DT_S,
    MAX_FREQUENCY_HZ,
    MAX_SPEED_MPS,
    SPEED_KI,
    SPEED_KP,
    check_dt,
    check_frequency,
    check_method,
    check_speed,
    check_steer,
)
from diffveh.sim.sine_steer import SineSteerResult, sine_steer
from diffveh.sim.step_steer import StepSteerResult, default_steer, step_steer

__all__ = [
    "MAX_DT_S",
    "MAX_FREQUENCY_HZ",
    "MAX_SPEED_MPS",
    "SPEED_KI",
    "SPEED_KP",
    "BrakeStopResult",
    "History",
    "SineSteerResult",
    "StepSteerResult",
    "brake_stop",
    "check_dt",
    "check_frequency",
    "check_method",
    "check_speed",
    "check_steer",
    "default_steer",
    "sine_steer",
    "step_steer",
]
