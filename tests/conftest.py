"""Session-wide fixtures the test files share: the small test tracks and the default car.

Tracks are traced arguments of the compiled lap (diffveh.sim.engine), and the stadiums below
all fall into the same size bucket (336 samples), so every file that laps one of them reuses
the lap programs another file compiled (in the same worker, or through the persistent cache).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

import diffveh
from diffveh.driving import centreline


@functools.cache
def _stadium(straight: float, radius: float, width: float):
    xy = centreline.stadium_points(straight, radius)
    n = len(xy)
    return centreline.process(xy, np.full(n, width), np.full(n, width), correct_widths=False)


@pytest.fixture(scope="session")
def make_stadium():
    """``make_stadium(straight=60, radius=30, width=4)``: two straights joined by half
    circles, ~2 m point spacing, counter-clockwise, equal widths (processed once each)."""

    def make(straight: float = 60.0, radius: float = 30.0, width: float = 4.0):
        return _stadium(float(straight), float(radius), float(width))

    return make


@pytest.fixture(scope="session")
def stadium(make_stadium):
    """The 309 m stadium (60 m straights, 30 m radius, 4 m to each edge)."""
    return make_stadium()


@pytest.fixture(scope="session")
def stadium_csv(stadium, tmp_path_factory):
    """The stadium as a track file (its processed points, 4 m to each edge): what the command
    line's tests give ``--track``."""
    path = tmp_path_factory.mktemp("tracks") / "stadium.csv"
    w = np.full(stadium.n_points, 4.0)
    rows = np.stack([np.asarray(stadium.x), np.asarray(stadium.y), w, w], axis=1)
    np.savetxt(path, rows, delimiter=",", header="x_m,y_m,w_tr_right_m,w_tr_left_m", fmt="%.6f")
    return path


@pytest.fixture(scope="session")
def default_car():
    """The default preset."""
    return diffveh.get_preset("default")


@pytest.fixture(scope="session")
def stadium_sweep(default_car, stadium):
    """``(grid, skills, rows, result)``: a batch of 8 laps on the stadium at the command
    line's settings (``SimConfig()``: Euler at 2 ms) and the default limits, in the grid order
    roll_front_share x mass x skill; point 0 is the default car at skill 1 (its single lap),
    point 7 share 0.7, mass 1250 kg, skill 1.5. The fast tier's laps on the stadium use the
    same settings, so the library's, the chunked, the command line's and the batch's laps
    there are one compiled program of each kind."""
    from diffveh.model import balance
    from diffveh.sim import batch

    car = default_car
    grid = {
        "roll_front_share": [float(balance.roll_front_share(car)), 0.7],
        "mass": [float(car.mass), 1250.0],
    }
    skills = [1.0, 1.5]
    rows, res = batch.sweep(
        stadium,
        car,
        grid,
        skills,
        diffveh.SpeedProfileParams(),
        diffveh.SimConfig(),
        track_name="stadium",
        return_result=True,
    )
    return grid, skills, rows, res
