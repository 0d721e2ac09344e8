"""Generated circuits for checks on tracks nobody tuned anything on.

A circuit is a closed star-shaped curve ``r(theta) = R0 (1 + sum_k a_k cos(k theta + phi_k))``
(k = 2..6, random amplitudes falling as 1/k and random phases, drawn from the seed), scaled
to the requested length, with every corner's radius at least ``min_radius_m`` (the wobble is
shrunk until it is) and a constant width. Star-shaped curves never cross themselves; odd
seeds are mirrored so that half of the circuits run clockwise. Written in the project's track
format (``x_m,y_m,w_tr_right_m,w_tr_left_m``, points every ~5 m).

    python studies/generated_tracks.py --seed 1 --out /tmp/gen1.csv
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def circuit_points(
    seed: int, length_m: float = 3000.0, min_radius_m: float = 25.0, spacing_m: float = 5.0
):
    """(N, 2) [m] the centreline points of generated circuit ``seed`` (counter-clockwise for
    even seeds, clockwise for odd ones)."""
    rng = np.random.default_rng(seed)
    k = np.arange(2, 7)
    amp = rng.uniform(0.3, 1.0, size=k.size) / k
    phase = rng.uniform(0.0, 2 * np.pi, size=k.size)
    theta = np.linspace(0.0, 2 * np.pi, 4096, endpoint=False)

    def curve(scale):
        r = 1.0 + scale * np.sum(amp[:, None] * np.cos(k[:, None] * theta + phase[:, None]), 0)
        xy = np.stack([r * np.cos(theta), r * np.sin(theta)], axis=1)
        seg = np.linalg.norm(np.roll(xy, -1, axis=0) - xy, axis=1)
        return xy * (length_m / seg.sum())

    def min_radius(xy):
        d1 = (np.roll(xy, -1, 0) - np.roll(xy, 1, 0)) / 2
        d2 = np.roll(xy, -1, 0) - 2 * xy + np.roll(xy, 1, 0)
        cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        return np.min(np.linalg.norm(d1, axis=1) ** 3 / np.maximum(np.abs(cross), 1e-12))

    scale = 0.6 / max(np.sum(amp), 1e-9)  # r stays positive: star-shaped, no crossing
    while min_radius(curve(scale)) < min_radius_m:
        scale *= 0.9
    xy = curve(scale)
    seg = np.linalg.norm(np.roll(xy, -1, axis=0) - xy, axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)[:-1]])
    n = round(float(s[-1]) / spacing_m)
    q = np.linspace(0.0, seg.sum(), n, endpoint=False)
    xy = np.stack([np.interp(q, s, xy[:, 0]), np.interp(q, s, xy[:, 1])], axis=1)
    if seed % 2:
        xy = xy * np.array([1.0, -1.0])  # mirrored: clockwise
    return xy


def write_circuit(path, seed: int, width_m: float = 5.0, **kw) -> Path:
    """Write generated circuit ``seed`` to ``path`` (``width_m`` to each edge)."""
    xy = circuit_points(seed, **kw)
    w = np.full(len(xy), width_m)
    rows = np.column_stack([xy, w, w])
    path = Path(path)
    np.savetxt(path, rows, delimiter=",", header="x_m,y_m,w_tr_right_m,w_tr_left_m", fmt="%.4f")
    return path


def track_spec(spec: str, folder) -> tuple[str, str]:
    """(path, name) of a study's ``--track``: ``gen:SEED`` writes generated circuit SEED into
    ``folder``; a shipped name or a CSV path is kept (its name: the file stem).
    ``ValueError`` for a ``gen:`` without a whole number."""
    if not spec.startswith("gen:"):
        return spec, Path(spec).stem
    if not spec[4:].isdigit():
        raise ValueError(f"--track {spec}: expected gen:SEED with SEED a whole number >= 0")
    return str(write_circuit(Path(folder) / f"gen{spec[4:]}.csv", int(spec[4:]))), spec


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--length", type=float, default=3000.0, help="[m]")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    out = Path(args.out)
    if out.exists():
        raise SystemExit(f"{out}: exists; give a new file name")
    print(write_circuit(out, args.seed, length_m=args.length))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
