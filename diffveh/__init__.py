"""diffveh: a differentiable 10-DOF vehicle-handling lap simulator in JAX.

The public API (README "API"); everything else is reached through its layer's subpackage
(:mod:`diffveh.model`, :mod:`diffveh.driving`, :mod:`diffveh.sim`, :mod:`diffveh.io`, ...).

Example:
    >>> import diffveh
    >>> track, _ = diffveh.load_track("windsor_f463")
    >>> car = diffveh.get_preset("default")
    >>> driver = diffveh.make_driver(car)
    >>> config = diffveh.SimConfig(t_max=2.0)
    >>> res = diffveh.simulate_lap(car, driver, track, config=config)
    >>> float(res.summary.distance) > 10.0
    True
"""

from diffveh.driving.driver import DriverParams, make_driver
from diffveh.driving.speed_profile import SpeedProfileParams
from diffveh.driving.track import Track, TrackConfig
from diffveh.io.driver_io import get_driver
from diffveh.io.params_io import get_vehicle, load_vehicle_toml, save_vehicle_toml
from diffveh.io.presets import get_preset, preset_names
from diffveh.io.track_io import load_track, shipped_tracks
from diffveh.model.envelope import Envelope, EnvelopeConfig, envelope
from diffveh.model.vehicle import VehicleParams, VehicleState
from diffveh.sim.batch import batched_laps, sweep
from diffveh.sim.costs import CostWeights, objective
from diffveh.sim.engine import simulate_lap
from diffveh.sim.simulate import LapResult, SimConfig, lap_function, n_steps_for

__all__ = [
    "CostWeights",
    "DriverParams",
    "Envelope",
    "EnvelopeConfig",
    "LapResult",
    "SimConfig",
    "SpeedProfileParams",
    "Track",
    "TrackConfig",
    "VehicleParams",
    "VehicleState",
    "batched_laps",
    "envelope",
    "get_driver",
    "get_preset",
    "get_vehicle",
    "lap_function",
    "load_track",
    "load_vehicle_toml",
    "make_driver",
    "n_steps_for",
    "objective",
    "preset_names",
    "save_vehicle_toml",
    "shipped_tracks",
    "simulate_lap",
    "sweep",
]
