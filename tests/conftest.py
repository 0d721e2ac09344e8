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
def default_car():
    """The default preset."""
    return diffveh.get_preset("default")
