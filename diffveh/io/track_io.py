"""Reading and validating track files (I/O only; the geometry: :mod:`diffveh.driving.centreline`).

Two layouts are accepted (docs/physics.md sec. 6), comma- or semicolon-separated, ``#`` comments:

* racetrack-database: ``x_m, y_m, w_tr_right_m, w_tr_left_m`` (4 columns; widths from the
  centreline to the right and left track edges);
* thesis / Windsor F463 course: ``x_m, y_m, z_m`` (3 columns; elevation is ignored because the
  road is modelled flat, as in the thesis sec. 4.2), or plain ``x_m, y_m`` (2 columns).
  Files without widths get :data:`DEFAULT_HALF_WIDTH_M` on each side.

The points are an open list around a closed circuit (the last point is not the first); a file
that repeats the first point at the end, or whose last points run past the start again (the
Windsor course does), is closed by :func:`diffveh.driving.centreline.close_loop`.

Every malformed file is rejected with one :class:`TrackFileError` naming the file, the row or
field, and what was expected.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import math
from pathlib import Path

import numpy as np

from diffveh.driving.centreline import check_encloses_area, check_geometry, close_loop
from diffveh.io.files import read_text

#: [m] Accepted distance from the centreline to each edge: a lane's worth at least (a car is
#: about 2 m wide), a wide run-off at most.
HALF_WIDTH_RANGE_M = (0.5, 100.0)

#: Half width [m] used on each side for files without widths: 3.5 m, i.e. a 7 m two-lane road,
#: slightly narrower than the narrowest racetrack-database circuit (7.4 m, Hockenheim).
DEFAULT_HALF_WIDTH_M = 3.5

#: Fewest distinct points accepted in a track file.
MIN_POINTS = 20


class TrackFileError(ValueError):
    """A track file that cannot be used, with a message naming the file and the problem."""


@dataclasses.dataclass(frozen=True)
class RawTrack:
    """A track file's contents, validated but not processed.

    Attributes:
        name: track name (the file stem).
        path: the file it came from.
        xy: (N, 2) [m] centreline points, open list.
        w_right: (N,) [m] distance from the centreline to the right edge.
        w_left: (N,) [m] distance from the centreline to the left edge.
        has_widths: whether the widths came from the file (False: the default was used).
    """

    name: str
    path: Path
    xy: np.ndarray
    w_right: np.ndarray
    w_left: np.ndarray
    has_widths: bool


def _shipped_dir() -> Path:
    """The folder of the shipped circuits: inside an installed wheel, or the source checkout."""
    package = Path(__file__).resolve().parents[1]  # diffveh/
    for cand in (package / "_tracks", package.parent / "tracks"):
        if cand.is_dir() and any(cand.glob("*.csv")):
            return cand
    try:  # an unusual installation layout
        cand = Path(str(importlib.resources.files("diffveh") / "_tracks"))
        if cand.is_dir():
            return cand
    except (ModuleNotFoundError, TypeError):
        pass
    raise FileNotFoundError("diffveh: the shipped track folder was not found (broken install?)")


def shipped_tracks() -> dict[str, Path]:
    """Names and paths of the circuits shipped with diffveh, sorted by name."""
    return {p.stem: p for p in sorted(_shipped_dir().glob("*.csv"), key=lambda p: p.stem.lower())}


def resolve_track(name_or_path: str | Path) -> Path:
    """Path of a shipped track by name (case-insensitive) or of any CSV file.

    Raises:
        TrackFileError: neither a shipped track nor an existing file.
    """
    text = str(name_or_path)
    shipped = shipped_tracks()
    by_lower = {k.lower(): v for k, v in shipped.items()}
    if text.lower() in by_lower:
        return by_lower[text.lower()]
    path = Path(text)
    if path.is_file():
        return path
    if path.is_dir():
        raise TrackFileError(f"{path}: is a folder; expected a track CSV file")
    if path.suffix.lower() == ".csv" or "/" in text or path.exists():
        raise TrackFileError(f"{path}: track file not found")
    raise TrackFileError(
        f"{text!r}: not a shipped track nor a file; shipped tracks: {', '.join(shipped)}"
    )


def _parse_rows(path: Path, text: str) -> list[tuple[int, list[str]]]:
    rows = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        sep = ";" if ";" in stripped else ","
        rows.append((lineno, [c.strip() for c in stripped.split(sep)]))
    return rows


def _segments_intersect(xy: np.ndarray) -> tuple[int, int] | None:
    """First pair of non-adjacent closed-polygon segments that cross, or None (O(N^2))."""
    p = xy
    q = np.roll(xy, -1, axis=0)
    n = len(p)
    d = q - p
    for i in range(n):
        # Segments j > i + 1, excluding the closing neighbour of segment 0.
        j = np.arange(i + 2, n if i > 0 else n - 1)
        if j.size == 0:
            continue
        r, s = d[i], d[j]
        denom = r[0] * s[:, 1] - r[1] * s[:, 0]
        qp = p[j] - p[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (qp[:, 0] * s[:, 1] - qp[:, 1] * s[:, 0]) / denom
            u = (qp[:, 0] * r[1] - qp[:, 1] * r[0]) / denom
        hit = (denom != 0) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)  # touching counts
        if np.any(hit):
            return i, int(j[np.argmax(hit)])
    return None


def read_track_csv(path: str | Path) -> RawTrack:
    """Read and validate a track CSV (either layout, see the module docstring).

    Args:
        path: the CSV file.

    Returns:
        The validated :class:`RawTrack`.

    Raises:
        TrackFileError: missing, binary or empty file, wrong column count, non-numeric or
            non-finite values, negative widths, fewer than :data:`MIN_POINTS` points, a size
            that is not a road circuit in metres (degrees, kilometres, millimetres:
            :func:`diffveh.driving.centreline.check_geometry`), duplicate consecutive points,
            or a self-intersecting centreline.

    Example:
        >>> raw = read_track_csv(resolve_track("Monza"))
        >>> raw.xy.shape, raw.has_widths  # (x, y) of 1159 points, with track widths
        ((1159, 2), True)
    """
    path = Path(path)
    text = read_text(
        path,
        "track file",
        "a CSV text file of x_m,y_m[,...] rows",
        error=TrackFileError,
        missing=TrackFileError,
    )
    rows = _parse_rows(path, text)
    if not rows:
        raise TrackFileError(f"{path}: empty track file (expected rows of x_m,y_m[,...])")
    # A non-numeric first row is taken as a header line without '#'.
    if rows and not _is_number(rows[0][1][0]):
        rows = rows[1:]
        if not rows:
            raise TrackFileError(f"{path}: only a header line, no points")
    ncol = len(rows[0][1])
    if ncol not in (2, 3, 4):
        raise TrackFileError(
            f"{path}, line {rows[0][0]}: {ncol} columns; expected 4 (x_m,y_m,w_tr_right_m,"
            "w_tr_left_m), 3 (x_m,y_m,z_m) or 2 (x_m,y_m)"
        )
    values = np.empty((len(rows), ncol))
    for k, (lineno, cells) in enumerate(rows):
        if len(cells) != ncol:
            raise TrackFileError(
                f"{path}, line {lineno}: {len(cells)} columns; expected {ncol} like line "
                f"{rows[0][0]}"
            )
        for c, cell in enumerate(cells):
            try:
                val = float(cell)
            except ValueError:
                raise TrackFileError(
                    f"{path}, line {lineno}, column {c + 1}: {cell!r} is not a number"
                ) from None
            if not math.isfinite(val):
                raise TrackFileError(
                    f"{path}, line {lineno}, column {c + 1}: {cell!r} is not a finite number"
                )
            values[k, c] = val
    linenos = np.array([r[0] for r in rows])
    xy = values[:, :2]
    if ncol == 4:
        w_right, w_left, has_widths = values[:, 2], values[:, 3], True
        lo, hi = HALF_WIDTH_RANGE_M
        bad = np.flatnonzero((w_right < lo) | (w_left < lo) | (w_right > hi) | (w_left > hi))
        if bad.size:
            raise TrackFileError(
                f"{path}, line {linenos[bad[0]]}: track widths (w_tr_right_m, w_tr_left_m) must "
                f"lie in [{lo:g}, {hi:g}] m from the centreline, got {w_right[bad[0]]}, "
                f"{w_left[bad[0]]}"
            )
    else:
        w_right = np.full(len(xy), DEFAULT_HALF_WIDTH_M)
        w_left = np.full(len(xy), DEFAULT_HALF_WIDTH_M)
        has_widths = False
    # An explicitly closed file repeats its first point at the end: drop the repeat.
    if len(xy) > 1 and np.array_equal(xy[0], xy[-1]):
        xy, w_right, w_left, linenos = xy[:-1], w_right[:-1], w_left[:-1], linenos[:-1]
    if len(xy) < MIN_POINTS:
        raise TrackFileError(
            f"{path}: {len(xy)} points; a closed track needs at least {MIN_POINTS}"
        )
    try:
        check_geometry(xy, f"{path}, columns 1-2 (x_m, y_m)")
    except ValueError as err:
        raise TrackFileError(str(err)) from None
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    dup = np.flatnonzero(step <= 1e-9 * max(1.0, float(np.abs(xy).max())))
    if dup.size:
        raise TrackFileError(
            f"{path}, lines {linenos[dup[0]]} and {linenos[dup[0] + 1]}: duplicate consecutive "
            "points (expected distinct points along the centreline)"
        )
    keep = close_loop(xy)
    xy, w_right, w_left, linenos = xy[:keep], w_right[:keep], w_left[:keep], linenos[:keep]
    hit = _segments_intersect(xy)
    if hit is not None:
        i, j = hit
        jn = (j + 1) % len(xy)
        raise TrackFileError(
            f"{path}: the centreline intersects itself (segment lines {linenos[i]}-"
            f"{linenos[(i + 1) % len(xy)]} crosses lines {linenos[j]}-{linenos[jn]}); "
            "expected a simple closed loop"
        )
    try:
        check_encloses_area(xy, f"{path}, columns 1-2 (x_m, y_m)")
    except ValueError as err:
        raise TrackFileError(str(err)) from None
    return RawTrack(
        name=path.stem,
        path=path,
        xy=xy,
        w_right=np.asarray(w_right, dtype=float),
        w_left=np.asarray(w_left, dtype=float),
        has_widths=has_widths,
    )


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def load_track(name_or_path, config=None):
    """Read, validate and process a shipped track (by name) or any track CSV.

    Args:
        name_or_path: a shipped track name (see :func:`shipped_tracks`) or a CSV path.
        config: a :class:`diffveh.driving.track.TrackConfig` (default settings if None).

    Returns:
        (track, raw): the processed :class:`diffveh.driving.track.Track` and the :class:`RawTrack`.

    Example:
        >>> track, raw = load_track("Monza")
        >>> round(float(track.length) / 1000.0, 1)  # [km] of the smoothed centreline
        5.8
    """
    from diffveh.driving.centreline import process
    from diffveh.driving.track import TrackConfig

    raw = read_track_csv(resolve_track(name_or_path))
    cfg = TrackConfig() if config is None else config
    try:
        track = process(raw.xy, raw.w_right, raw.w_left, cfg, correct_widths=raw.has_widths)
    except ValueError as err:  # a setting that does not suit this track
        raise TrackFileError(f"{raw.path}: {err}") from None
    return track, raw
