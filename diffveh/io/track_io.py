"""Reading and validating track files (I/O only; the geometry: :mod:`diffveh.driving.centreline`).

Comma- or semicolon-separated text, ``#`` comments, one centreline point per row, in metres
(docs/physics.md sec. 6). The columns are named by a header line, or else by their count.

* A header line names the columns, in any order: the first row that is not a comment when its
  first cell is not a number (``x_m,y_m,w_tr_right_m,w_tr_left_m``), or else a ``#`` comment
  before the first point that names columns (the racetrack database writes
  ``# x_m,y_m,w_tr_right_m,w_tr_left_m``): its cells are single words, at least one of them a
  known name. The names (:data:`COLUMN_NAMES`; case and surrounding blanks ignored) are
  ``x_m`` and ``y_m`` (both required), ``w_tr_right_m`` and ``w_tr_left_m`` (both or neither:
  the distances from the centreline to the right and left track edges) and ``z_m`` (the
  elevation, ignored because the road is modelled flat, as in the thesis sec. 4.2), or their
  aliases ``x``, ``y``, ``z``, ``w_tr_right`` / ``w_right``, ``w_tr_left`` / ``w_left``. Any
  other name (``width`` too: a track width is the two distances), a name given twice, or a
  row whose cell count differs from the header's is refused.
* Without a header, by the count: 4 columns are the racetrack-database layout ``x_m, y_m,
  w_tr_right_m, w_tr_left_m``; 3 the thesis / Windsor F463 course ``x_m, y_m, z_m``; 2 plain
  ``x_m, y_m``.

Files without widths get :data:`DEFAULT_HALF_WIDTH_M` on each side. At most
:data:`MAX_POINTS` points.

The points are an open list around a closed circuit (the last point is not the first); a file
that repeats the first point at the end, or whose last points run past the start again (the
Windsor course does), is closed by :func:`diffveh.driving.centreline.close_loop`. An open
curve, whose last point is far from its first (:data:`OPEN_GAP_FACTOR`), is refused unless
``close=True``, which closes it with a straight.

Every malformed file is rejected with one :class:`TrackFileError` naming the file, the row or
field, and what was expected.

Why this module is longer than 400 lines: a track file is read in one pass whose every error
names its line (the scan, the header, the parsing, the point limit, the open-curve and
self-intersection checks all report line numbers of the file); the line bookkeeping would have
to cross module boundaries if the checks were split off.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import math
import re
from pathlib import Path
from typing import NoReturn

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

#: Most points accepted in a track file: a 100 km course (the longest accepted,
#: :data:`diffveh.driving.centreline.TRACK_LENGTH_RANGE_M`) with a point every 0.5 m, or a
#: 20 km one every 0.1 m (the shipped files have 460 to 1401 points, every 5 m). Counted while
#: the rows are read, before any work that grows faster than the number of points.
MAX_POINTS = 200_000

#: The column names of a header line and their aliases (case and surrounding blanks ignored).
#: ``x_m`` and ``y_m`` are required; the widths come both or neither; ``z_m`` is ignored.
COLUMN_NAMES = {
    "x_m": ("x",),
    "y_m": ("y",),
    "z_m": ("z",),
    "w_tr_right_m": ("w_tr_right", "w_right"),
    "w_tr_left_m": ("w_tr_left", "w_left"),
}

#: An open curve: the closing gap (from the last point kept by
#: :func:`diffveh.driving.centreline.close_loop` back to the first) is refused when it is over
#: this many median point spacings, over :data:`OPEN_GAP_MIN_M` and longer than every step
#: between consecutive points. Every shipped circuit closes within one spacing (the Windsor
#: course within 0.1 of one, once its overlap is dropped); a curve that lacks a tenth of its
#: lap is open by about a tenth of its point count in spacings.
OPEN_GAP_FACTOR = 10.0

#: [m] Shortest closing gap refused as open: in a finely sampled file (a point every 0.1 m) a
#: closing straight of a few metres is a gap in the survey rather than a missing part of the lap.
OPEN_GAP_MIN_M = 20.0

#: Grid cells covered and candidate segment pairs examined by the self-intersection test, per
#: segment (counted as at least 65,536 segments, so 10^6 in all for a small file): the
#: shipped circuits need about 2.6 cells and 1 pair per segment; a file whose segments crowd
#: together closer than any grid separates is refused rather than checked for minutes.
PAIR_BUDGET_PER_SEGMENT = 16

_NAME_OF = {alias: name for name, aliases in COLUMN_NAMES.items() for alias in (name, *aliases)}
_KNOWN_NAMES = ", ".join(
    f"{name} (or {', '.join(aliases)})" for name, aliases in COLUMN_NAMES.items()
)
#: A cell of a header-like comment: one word.
_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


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


def _cells(line: str) -> list[str]:
    """The cells of a row: split at ``;`` if it has one, else at ``,``; blanks stripped."""
    return [c.strip() for c in line.split(";" if ";" in line else ",")]


def _scan(path: Path, text: str) -> tuple[list[tuple[int, str]], list[int], list[str]]:
    """The comment lines before the first row (line number, text after ``#``) and the rows
    (line numbers, stripped text) of a track file; a row beyond :data:`MAX_POINTS` points (and
    a header line) is refused as soon as it is reached."""
    comments: list[tuple[int, str]] = []
    linenos: list[int] = []
    rows: list[str] = []
    limit = MAX_POINTS
    for lineno, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped.startswith("#"):
            if not rows:
                comments.append((lineno, stripped[1:]))
            continue
        if not rows and not _is_number(_cells(stripped)[0]):
            limit = MAX_POINTS + 1  # a header line besides the points
        elif len(rows) == limit:
            _too_many_points(path, lineno)
        linenos.append(lineno)
        rows.append(stripped)
    return comments, linenos, rows


def _too_many_points(path: Path, lineno: int) -> NoReturn:
    raise TrackFileError(
        f"{path}, line {lineno}: more than {MAX_POINTS} points; expected at most {MAX_POINTS} "
        "(diffveh.io.track_io.MAX_POINTS): resample the centreline more coarsely"
    )


def _header_comment(comments: list[tuple[int, str]]) -> tuple[int, list[str]] | None:
    """The first comment that names columns (single-word cells, one a known name), if any."""
    for lineno, text in comments:
        cells = _cells(text)
        if (
            len(cells) >= 2
            and all(_WORD.fullmatch(c) for c in cells)
            and any(c.lower() in _NAME_OF for c in cells)
        ):
            return lineno, cells
    return None


def _columns(path: Path, lineno: int, cells: list[str]) -> dict[str, int]:
    """The column index of each name of a header line (canonical names), validated."""
    index: dict[str, int] = {}
    for c, cell in enumerate(cells):
        name = _NAME_OF.get(cell.strip().lower())
        if name is None:
            hint = (
                " (a track width is given as two columns, the distances w_tr_right_m and "
                "w_tr_left_m from the centreline to each edge)"
                if "width" in cell.lower()
                else ""
            )
            raise TrackFileError(
                f"{path}, line {lineno}, column {c + 1}: unknown column name {cell!r}{hint}; "
                f"expected names among {_KNOWN_NAMES}"
            )
        if name in index:
            raise TrackFileError(
                f"{path}, line {lineno}: columns {index[name] + 1} and {c + 1} both name "
                f"{name} ({cells[index[name]]!r}, {cell!r}); expected each column once"
            )
        index[name] = c
    missing = [name for name in ("x_m", "y_m") if name not in index]
    if missing:
        raise TrackFileError(
            f"{path}, line {lineno}: the header {','.join(cells)!r} does not name "
            f"{' or '.join(missing)}; expected both x_m and y_m"
        )
    if ("w_tr_right_m" in index) != ("w_tr_left_m" in index):
        have, need = ("w_tr_right_m", "w_tr_left_m")[:: 1 if "w_tr_right_m" in index else -1]
        raise TrackFileError(
            f"{path}, line {lineno}: the header {','.join(cells)!r} names {have} but not "
            f"{need}; expected both widths or neither"
        )
    return index


def _values(path: Path, linenos: list[int], rows: list[str], ncol: int, like: str) -> np.ndarray:
    """(N, ncol) finite floats of the rows; the first bad row or cell (row by row) is named.

    numpy parses the rows at once; where it refuses one (it takes a subset of what Python's
    ``float`` takes), the rows are read cell by cell with Python's ``float``, which decides
    and names the first bad cell.
    """
    semicolons = sum(";" in row for row in rows)
    if semicolons in (0, len(rows)):  # one separator throughout: numpy can split the rows
        try:
            values = np.loadtxt(
                rows, delimiter=";" if semicolons else ",", dtype=float, ndmin=2, comments=None
            )
        except ValueError:
            values = None
        if values is not None and values.shape == (len(rows), ncol):
            bad = np.argwhere(~np.isfinite(values))
            if bad.size:
                k, c = (int(v) for v in bad[0])
                _not_finite(path, linenos[k], c, _cells(rows[k])[c])
            return values
    values = np.empty((len(rows), ncol))
    for k, (lineno, row) in enumerate(zip(linenos, rows, strict=True)):
        cells = _cells(row)
        if len(cells) != ncol:
            raise TrackFileError(
                f"{path}, line {lineno}: {len(cells)} columns; expected {ncol} like {like}"
            )
        for c, cell in enumerate(cells):
            try:
                val = float(cell)
            except ValueError:
                raise TrackFileError(
                    f"{path}, line {lineno}, column {c + 1}: {cell!r} is not a number"
                ) from None
            if not math.isfinite(val):
                _not_finite(path, lineno, c, cell)
            values[k, c] = val
    return values


def _not_finite(path: Path, lineno: int, c: int, cell: str) -> NoReturn:
    raise TrackFileError(f"{path}, line {lineno}, column {c + 1}: {cell!r} is not a finite number")


def _segments_intersect(xy: np.ndarray) -> tuple[int, int] | None:
    """First pair (i, j), i < j in lexicographic order, of non-adjacent closed-polygon segments
    that cross or touch, or None. Segment k runs from point k to the next (the last to the
    first).

    Only pairs whose bounding boxes (widened by 1e-9 of the coordinates' size, more than
    rounding) overlap are tested, found through a uniform grid of cells about a segment long:
    O(N log N) for a centreline. Each such pair gets the exact test of the full O(N^2)
    comparison (the segments' parameters at the crossing both in [0, 1]; parallel segments
    never cross), so both report the same pair.

    Raises:
        ValueError: segments crowded so closely that more than :data:`PAIR_BUDGET_PER_SEGMENT`
            candidate pairs per segment remain on every grid.
    """
    p = np.asarray(xy, dtype=float)
    n = len(p)
    d = np.roll(p, -1, axis=0) - p
    pad = 1e-9 * max(float(np.abs(p).max()), 1.0)
    lo = np.minimum(p, p + d) - pad
    hi = np.maximum(p, p + d) + pad
    seg_len = np.hypot(d[:, 0], d[:, 1])
    # cells at least a median segment, the mean segment and the mean box's side: the boxes
    # cover O(N) cells in all
    cell = max(
        float(np.median(seg_len)),
        float(np.mean(seg_len)),
        math.sqrt(float(np.mean(np.prod(hi - lo, axis=1)))),
        pad,
    )
    budget = PAIR_BUDGET_PER_SEGMENT * max(n, 65_536)
    extent = float(np.max(hi.max(axis=0) - lo.min(axis=0)))
    pairs = None
    for _ in range(16):  # a finer grid where too many segments share cells
        if extent > cell * 2**30:  # cell numbers stay well within 64 bits
            break
        pairs = _grid_pairs(lo, hi, cell, budget)
        if pairs is not None:
            break
        cell /= 2.0
    if pairs is None:
        raise ValueError(
            "the centreline's segments crowd too closely together to be checked for "
            f"crossings (more than {PAIR_BUDGET_PER_SEGMENT:g} candidate pairs per segment); "
            "expected a centreline whose points do not pile up"
        )
    i, j = pairs
    keep = (j - i >= 2) & ~((i == 0) & (j == n - 1))  # not neighbours
    keep &= np.all((lo[i] <= hi[j]) & (lo[j] <= hi[i]), axis=1)  # the boxes overlap
    i, j = i[keep], j[keep]
    r, s = d[i], d[j]
    denom = r[:, 0] * s[:, 1] - r[:, 1] * s[:, 0]
    qp = p[j] - p[i]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (qp[:, 0] * s[:, 1] - qp[:, 1] * s[:, 0]) / denom
        u = (qp[:, 0] * r[:, 1] - qp[:, 1] * r[:, 0]) / denom
    hit = (denom != 0) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)  # touching counts
    if not np.any(hit):
        return None
    k = int(np.argmax(hit))  # the pairs are sorted by (i, j)
    return int(i[k]), int(j[k])


def _grid_pairs(lo, hi, cell, budget):
    """The distinct pairs (i, j), i < j, sorted, of boxes that share a grid cell of side
    ``cell``, or None when the boxes cover more than ``budget`` cells or share more than
    ``budget`` pairs (then a finer grid may do)."""
    n = len(lo)
    origin = lo.min(axis=0)
    first = np.floor((lo - origin) / cell).astype(np.int64)
    last = np.floor((hi - origin) / cell).astype(np.int64)
    span = last - first + 1
    if float(np.sum(span[:, 0] * span[:, 1].astype(float))) > budget:
        return None
    count = span[:, 0] * span[:, 1]
    total = int(count.sum())
    seg = np.repeat(np.arange(n), count)
    offset = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
    cx = first[seg, 0] + offset % span[seg, 0]
    cy = first[seg, 1] + offset // span[seg, 0]
    key = cx * (int(last[:, 1].max()) + 1) + cy
    order = np.argsort(key, kind="stable")
    key, seg = key[order], seg[order]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    ends = np.r_[starts[1:], total]
    later = np.repeat(ends, np.diff(np.r_[starts, total])) - np.arange(total) - 1
    n_pairs = int(later.sum())
    if n_pairs > budget:
        return None
    a = np.repeat(np.arange(total), later)
    b = a + 1 + np.arange(n_pairs) - np.repeat(np.cumsum(later) - later, later)
    code = np.unique(np.minimum(seg[a], seg[b]) * n + np.maximum(seg[a], seg[b]))
    return code // n, code % n


def read_track_csv(path: str | Path, *, close: bool = False) -> RawTrack:
    """Read and validate a track CSV (columns named by a header or by their count, see the
    module docstring).

    Args:
        path: the CSV file.
        close: accept an open curve, closing it with a straight from its last point to its
            first (``--close`` on the command line); by default an open curve is refused.

    Returns:
        The validated :class:`RawTrack`.

    Raises:
        TrackFileError: missing, binary or empty file, an unknown, repeated or missing column
            name in the header, wrong column count, non-numeric or non-finite values,
            implausible widths, fewer than :data:`MIN_POINTS` or more than :data:`MAX_POINTS`
            points, a size that is not a road circuit in metres (degrees, kilometres,
            millimetres: :func:`diffveh.driving.centreline.check_geometry`), duplicate
            consecutive points, an open curve (:data:`OPEN_GAP_FACTOR`; unless ``close``), or
            a self-intersecting centreline.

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
    comments, linenos, rows = _scan(path, text)
    if not rows:
        raise TrackFileError(f"{path}: empty track file (expected rows of x_m,y_m[,...])")
    # A non-numeric first row is a header line without '#'; else a '#' comment may name them.
    first = _cells(rows[0])
    header = (linenos[0], first) if not _is_number(first[0]) else _header_comment(comments)
    if header is not None and header[0] == linenos[0]:
        linenos, rows = linenos[1:], rows[1:]
        if not rows:
            raise TrackFileError(f"{path}: only a header line, no points")
    if header is not None:
        columns = _columns(path, *header)
        ncol, like = len(header[1]), f"the header (line {header[0]})"
    else:
        ncol, like = len(_cells(rows[0])), f"line {linenos[0]}"
        if ncol not in (2, 3, 4):
            raise TrackFileError(
                f"{path}, line {linenos[0]}: {ncol} columns; expected 4 (x_m,y_m,w_tr_right_m,"
                "w_tr_left_m), 3 (x_m,y_m,z_m) or 2 (x_m,y_m), or a header line naming them"
            )
        names = ("x_m", "y_m", "w_tr_right_m", "w_tr_left_m") if ncol == 4 else ("x_m", "y_m")
        columns = {name: c for c, name in enumerate(names)}
    values = _values(path, linenos, rows, ncol, like)
    linenos = np.array(linenos)
    ix, iy = columns["x_m"], columns["y_m"]
    xy = values[:, [ix, iy]]
    where = (
        f"{path}, columns {ix + 1}-{iy + 1} (x_m, y_m)"
        if iy == ix + 1
        else f"{path}, columns {ix + 1} and {iy + 1} (x_m, y_m)"
    )
    has_widths = "w_tr_right_m" in columns
    if has_widths:
        w_right, w_left = values[:, columns["w_tr_right_m"]], values[:, columns["w_tr_left_m"]]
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
    # An explicitly closed file repeats its first point at the end: drop the repeat.
    if len(xy) > 1 and np.array_equal(xy[0], xy[-1]):
        xy, w_right, w_left, linenos = xy[:-1], w_right[:-1], w_left[:-1], linenos[:-1]
    if len(xy) < MIN_POINTS:
        raise TrackFileError(
            f"{path}: {len(xy)} points; a closed track needs at least {MIN_POINTS}"
        )
    try:
        check_geometry(xy, where)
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
    if not close:
        _check_closed(path, xy, linenos)
    try:
        hit = _segments_intersect(xy)
    except ValueError as err:
        raise TrackFileError(f"{where}: {err}") from None
    if hit is not None:
        i, j = hit
        jn = (j + 1) % len(xy)
        raise TrackFileError(
            f"{path}: the centreline intersects itself (segment lines {linenos[i]}-"
            f"{linenos[(i + 1) % len(xy)]} crosses lines {linenos[j]}-{linenos[jn]}); "
            "expected a simple closed loop"
        )
    try:
        check_encloses_area(xy, where)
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


def _check_closed(path: Path, xy: np.ndarray, linenos: np.ndarray) -> None:
    """Refuse an open curve: a closing gap over :data:`OPEN_GAP_FACTOR` median spacings, over
    :data:`OPEN_GAP_MIN_M` and longer than every step between consecutive points."""
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    gap = float(np.linalg.norm(xy[-1] - xy[0]))
    spacing = float(np.median(step))
    if gap > OPEN_GAP_FACTOR * spacing and gap > OPEN_GAP_MIN_M and gap > float(step.max()):
        raise TrackFileError(
            f"{path}: an open curve: its last point (line {linenos[-1]}) is {gap:.4g} m from "
            f"its first (line {linenos[0]}), {gap / spacing:.0f} times the median point "
            f"spacing of {spacing:.3g} m (at most {OPEN_GAP_FACTOR:g} times, or "
            f"{OPEN_GAP_MIN_M:g} m, close a circuit); expected a closed circuit, or pass "
            "close=True (--close on the command line) to close it with a straight"
        )


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def load_track(name_or_path, config=None, *, close: bool = False):
    """Read, validate and process a shipped track (by name) or any track CSV.

    Args:
        name_or_path: a shipped track name (see :func:`shipped_tracks`) or a CSV path.
        config: a :class:`diffveh.driving.track.TrackConfig` (default settings if None).
        close: accept an open curve, closed with a straight (see :func:`read_track_csv`).

    Returns:
        (track, raw): the processed :class:`diffveh.driving.track.Track` and the :class:`RawTrack`.

    Example:
        >>> track, raw = load_track("Monza")
        >>> round(float(track.length) / 1000.0, 1)  # [km] of the smoothed centreline
        5.8
    """
    from diffveh.driving.centreline import process
    from diffveh.driving.track import TrackConfig

    raw = read_track_csv(resolve_track(name_or_path), close=close)
    cfg = TrackConfig() if config is None else config
    try:
        track = process(raw.xy, raw.w_right, raw.w_left, cfg, correct_widths=raw.has_widths)
    except ValueError as err:  # a setting that does not suit this track
        raise TrackFileError(f"{raw.path}: {err}") from None
    return track, raw
