"""The generated circuits of the across-track study (studies/generated_tracks.py): what its
docstring promises, read back through the track reader (no compilation)."""

from __future__ import annotations

import numpy as np
import pytest

from diffveh.io import track_io
from studies.generated_tracks import write_circuit


def _radii(xy):
    """[m] the radius of the circle through each point and its two neighbours (closed)."""
    a, b, c = np.roll(xy, 1, 0), xy, np.roll(xy, -1, 0)
    ab, bc, ca = (np.linalg.norm(p - q, axis=1) for p, q in ((a, b), (b, c), (c, a)))
    cross = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    return ab * bc * ca / np.maximum(2.0 * cross, 1e-12)


@pytest.mark.parametrize("seed", [1, 2, 7])
def test_generated_circuit_is_a_valid_track_of_the_promised_shape(tmp_path, seed):
    raw = track_io.read_track_csv(write_circuit(tmp_path / f"gen{seed}.csv", seed))
    xy = raw.xy
    assert raw.has_widths and np.allclose(raw.w_left, 5.0) and np.allclose(raw.w_right, 5.0)
    seg = np.linalg.norm(np.roll(xy, -1, 0) - xy, axis=1)
    assert seg.sum() == pytest.approx(3000.0, rel=0.01)  # closed: the last point to the first
    assert seg.max() < 5.5  # points every ~5 m
    assert _radii(xy).min() > 0.95 * 25.0  # corner radii >= 25 m (discrete estimate)
    area = 0.5 * np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1])
    assert (area > 0) == (seed % 2 == 0)  # even seeds counter-clockwise, odd clockwise
    # star-shaped about its centre (the origin): the polar angle only ever grows (or falls)
    turn = np.diff(np.unwrap(np.arctan2(xy[:, 1], xy[:, 0])))
    assert np.all(turn > 0) or np.all(turn < 0)
