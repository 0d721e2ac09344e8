"""Track files (issue 27): columns named by a header line, open curves, the point limit, and the
self-intersection test that large files need.

Only the reader (:func:`diffveh.io.track_io.read_track_csv`) runs here, no processing and no
compilation; the generated cases of the same rules are in tests/test_properties.py.
"""

import math

import numpy as np
import pytest

from diffveh.driving import centreline
from diffveh.io import track_io

# ------------------------------------------------------------------ helpers

#: The canonical columns of a 4-column file.
CANONICAL = ("x_m", "y_m", "w_tr_right_m", "w_tr_left_m")


def _ellipse(n=60, a=90.0, b=60.0):
    """(n, 4) x, y, w_right, w_left of an ellipse, the widths all different (3 to 6 m)."""
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    w_right = 3.0 + 3.0 * np.arange(n) / n
    w_left = 6.0 - 2.0 * np.arange(n) / n
    return np.stack([a * np.cos(t), b * np.sin(t), w_right, w_left], axis=1)


def _write(path, table, names=CANONICAL, header=None, sep=","):
    """Write ``table`` (columns named ``names``, in the canonical set) under ``header`` (the
    header line's text, or None for none) as columns in the order of ``names``."""
    rows = [] if header is None else [header]
    rows += [sep.join(repr(float(v)) for v in row) for row in table]
    path.write_text("\n".join(rows) + "\n")
    return path


def _columns(table, order):
    """The columns of a 4-column ``table`` (x, y, w_right, w_left) in ``order`` of names; ``z_m``
    is a column of elevations."""
    pick = {"x_m": 0, "y_m": 1, "w_tr_right_m": 2, "w_tr_left_m": 3}
    z = np.linspace(0.0, 3.0, len(table))
    return np.stack([z if name == "z_m" else table[:, pick[name]] for name in order], axis=1)


def _same(a, b):
    np.testing.assert_array_equal(a.xy, b.xy)
    np.testing.assert_array_equal(a.w_right, b.w_right)
    np.testing.assert_array_equal(a.w_left, b.w_left)
    assert a.has_widths == b.has_widths


def _refused(path, *patterns, **kwargs):
    """The one-line error of reading ``path``, which names the file and ``patterns``."""
    with pytest.raises(track_io.TrackFileError) as err:
        track_io.read_track_csv(path, **kwargs)
    message = str(err.value)
    assert len(message.splitlines()) == 1, message
    assert str(path) in message, message
    for pattern in patterns:
        assert pattern in message, message
    return message


# ------------------------------------------------------------------ headers


@pytest.mark.parametrize(
    "header, order",
    [
        ("x_m,y_m,w_tr_left_m,w_tr_right_m", ("x_m", "y_m", "w_tr_left_m", "w_tr_right_m")),
        ("# x_m,y_m,w_tr_left_m,w_tr_right_m", ("x_m", "y_m", "w_tr_left_m", "w_tr_right_m")),
        ("y_m,x_m,w_tr_right_m,w_tr_left_m", ("y_m", "x_m", "w_tr_right_m", "w_tr_left_m")),
        ("w_tr_left_m,x_m,w_tr_right_m,y_m", ("w_tr_left_m", "x_m", "w_tr_right_m", "y_m")),
        (" Y , X ,W_Left, w_right ", ("y_m", "x_m", "w_tr_left_m", "w_tr_right_m")),
        ("#y;x;w_tr_left;w_tr_right", ("y_m", "x_m", "w_tr_left_m", "w_tr_right_m")),
        (
            "x_m,y_m,z_m,w_tr_right_m,w_tr_left_m",
            ("x_m", "y_m", "z_m", "w_tr_right_m", "w_tr_left_m"),
        ),
        ("z_m,y_m,x_m,w_left,w_right", ("z_m", "y_m", "x_m", "w_tr_left_m", "w_tr_right_m")),
    ],
)
def test_header_names_the_columns_in_any_order(tmp_path, header, order):
    """The swapped sides, the mirrored track and the 5-column file of issue 27 read as the
    canonical file does."""
    table = _ellipse()
    canonical = track_io.read_track_csv(_write(tmp_path / "canonical.csv", table))
    sep = ";" if ";" in header else ","
    path = _write(tmp_path / "named.csv", _columns(table, order), header=header, sep=sep)
    _same(track_io.read_track_csv(path), canonical)


@pytest.mark.parametrize(
    "header, order",
    [
        ("y_m,x_m", ("y_m", "x_m")),
        ("# y,x,z", ("y_m", "x_m", "z_m")),
        ("z_m,x_m,y_m", ("z_m", "x_m", "y_m")),
    ],
)
def test_header_without_widths_gives_the_default_widths(tmp_path, header, order):
    table = _ellipse()
    canonical = track_io.read_track_csv(_write(tmp_path / "c.csv", table[:, :2], CANONICAL[:2]))
    raw = track_io.read_track_csv(_write(tmp_path / "n.csv", _columns(table, order), header=header))
    _same(raw, canonical)
    assert not raw.has_widths and np.all(raw.w_left == track_io.DEFAULT_HALF_WIDTH_M)


@pytest.mark.parametrize(
    "header, patterns",
    [
        ("x,y,width", ["line 1, column 3", "unknown column name 'width'", "w_tr_right_m and"]),
        ("x_m,y_m,foo,w_tr_left_m", ["line 1, column 3", "unknown column name 'foo'"]),
        ("# x_m,y_m,width", ["line 1, column 3", "'width'"]),
        ("x_m,y_m,,", ["line 1, column 3", "unknown column name ''"]),
        ("Monza,circuit", ["line 1, column 1", "'Monza'"]),
    ],
)
def test_unknown_column_names_are_refused(tmp_path, header, patterns):
    ncol = len(header.lstrip("# ").split(","))
    table = _columns(_ellipse(), ["x_m", "y_m", "w_tr_right_m", "w_tr_left_m"][:ncol])
    message = _refused(_write(tmp_path / "t.csv", table, header=header), *patterns)
    # the known names are listed
    assert "x_m (or x)" in message and "w_tr_left_m (or w_tr_left, w_left)" in message


@pytest.mark.parametrize(
    "header, patterns",
    [
        ("x_m,z_m", ["line 1", "does not name y_m", "expected both x_m and y_m"]),
        ("w_tr_right_m,w_tr_left_m", ["does not name x_m or y_m"]),
        ("x_m,y_m,X", ["columns 1 and 3 both name x_m", "expected each column once"]),
        ("x_m,y_m,w_right,w_tr_right_m", ["columns 3 and 4 both name w_tr_right_m"]),
        ("x_m,y_m,w_tr_right_m", ["names w_tr_right_m but not w_tr_left_m", "both widths or"]),
        ("# x_m,y_m,z,w_left", ["line 1", "names w_tr_left_m but not w_tr_right_m"]),
    ],
)
def test_missing_and_repeated_column_names_are_refused(tmp_path, header, patterns):
    ncol = len(header.lstrip("# ").split(","))
    table = _columns(_ellipse(), ["x_m", "y_m", "w_tr_right_m", "w_tr_left_m"][:ncol])
    _refused(_write(tmp_path / "t.csv", table, header=header), *patterns)


def test_rows_must_have_the_header_s_columns(tmp_path):
    """No column is silently ignored, nor one silently missing."""
    table = _ellipse()
    few = _write(tmp_path / "few.csv", table[:, :3], header="x_m,y_m,w_tr_right_m,w_tr_left_m")
    _refused(few, "line 2: 3 columns; expected 4 like the header (line 1)")
    more = _write(tmp_path / "more.csv", table, header="# x_m,y_m")
    _refused(more, "line 2: 4 columns; expected 2 like the header (line 1)")


def test_files_without_a_header_keep_the_rule_by_column_count(tmp_path):
    table = _ellipse()
    four = track_io.read_track_csv(_write(tmp_path / "4.csv", table))
    np.testing.assert_array_equal(four.xy, table[:, :2])
    np.testing.assert_array_equal(four.w_right, table[:, 2])
    np.testing.assert_array_equal(four.w_left, table[:, 3])
    three = track_io.read_track_csv(_write(tmp_path / "3.csv", table[:, :3]))  # 3rd is z
    two = track_io.read_track_csv(_write(tmp_path / "2.csv", table[:, :2]))
    for raw in (three, two):
        np.testing.assert_array_equal(raw.xy, table[:, :2])
        assert not raw.has_widths
    # comments that are text, not column names, leave the rule as it is
    for i, comment in enumerate(
        ["# Monza, Italy", "# x, y in metres", "# a comment, with, commas"]
    ):
        path = _write(tmp_path / f"c{i}.csv", table, header=comment)
        _same(track_io.read_track_csv(path), four)


def test_shipped_tracks_name_their_columns_and_read_as_without_the_header(tmp_path):
    """The racetrack database's ``# x_m,y_m,w_tr_right_m,w_tr_left_m`` and the thesis course's
    ``# x_m,y_m,z_m`` headers give what the column count gave before."""
    for name, path in track_io.shipped_tracks().items():
        lines = path.read_text(encoding="utf-8").splitlines()
        assert lines[0] in ("# x_m,y_m,w_tr_right_m,w_tr_left_m", "# x_m,y_m,z_m"), name
        bare = tmp_path / f"{name}.csv"
        bare.write_text("\n".join(lines[1:]) + "\n")
        _same(track_io.read_track_csv(path), track_io.read_track_csv(bare))


# ------------------------------------------------------------------ open curves


def _arc(radius=300.0, fraction=0.75, n=301):
    t = np.linspace(0.0, 2.0 * math.pi * fraction, n)
    return np.stack([radius * np.cos(t), radius * np.sin(t)], axis=1)


def test_open_curve_is_refused_unless_closed(tmp_path, monkeypatch):
    """Issue 27: a 3/4 circle whose ends are 424 m apart, a point every 4.7 m."""
    xy = _arc()
    path = _write(tmp_path / "arc.csv", xy, header="x_m,y_m")
    message = _refused(
        path,
        "an open curve",
        "line 302",  # the last point (line 1 is the header)
        "424.3 m from its first (line 2)",
        "median point spacing of 4.71 m",
        "pass close=True (--close on the command line) to close it with a straight",
    )
    assert message.startswith(f"{path}: ")
    raw = track_io.read_track_csv(path, close=True)  # closed with a straight, as before
    np.testing.assert_array_equal(raw.xy, xy)
    # load_track passes it on (the processing itself is not needed here: stubbed)
    monkeypatch.setattr(centreline, "process", lambda xy, *args, **kwargs: len(xy))
    assert track_io.load_track(str(path), close=True)[0] == len(xy)
    with pytest.raises(track_io.TrackFileError, match="close=True"):
        track_io.load_track(str(path))


def test_the_command_line_closes_an_open_curve_only_with_close(tmp_path, capsys):
    from diffveh.cli.app import main

    path = _write(tmp_path / "arc.csv", _arc(), header="x_m,y_m")
    assert main(["lap", "--track", str(path), "--dry-run"]) == 2
    assert "an open curve" in capsys.readouterr().err
    assert main(["lap", "--track", str(path), "--dry-run", "--close"]) == 0
    assert "inputs are valid" in capsys.readouterr().out


def test_closed_circuits_are_not_open(tmp_path):
    """The shipped circuits (the Windsor course, whose end runs past its start, too), the test
    tracks, a file sampled coarsely on its straights whose start is on one, and a finely
    sampled ring with a closing straight shorter than OPEN_GAP_MIN_M all read without
    ``close``, as they do with it."""
    for path in track_io.shipped_tracks().values():
        _same(track_io.read_track_csv(path), track_io.read_track_csv(path, close=True))
    # straights sampled every 50 m, the half circles every 2 m; starting mid-straight
    straight = [(x, -30.0) for x in np.arange(25.0, 200.0, 50.0)]
    a = np.arange(-math.pi / 2, math.pi / 2, 2.0 / 30.0)
    right = list(zip(200.0 + 30.0 * np.cos(a), 30.0 * np.sin(a), strict=True))
    back = [(x, 30.0) for x in np.arange(200.0, 0.0, -50.0)]
    left = list(zip(30.0 * np.cos(a + math.pi), 30.0 * np.sin(a + math.pi), strict=True))
    sparse = np.array(straight + right + back + left)
    tracks = {
        "sparse": sparse,
        "fine_ring": _arc(radius=100.0, fraction=1.0 - 15.0 / (2 * math.pi * 100.0), n=6000),
        "stadium": centreline.stadium_points(60.0, 30.0),
        "ring20": centreline.circle_points(20.0, 42),
    }
    for name, xy in tracks.items():
        raw = track_io.read_track_csv(_write(tmp_path / f"{name}.csv", xy, header="x_m,y_m"))
        assert len(raw.xy) == len(xy), name


# ------------------------------------------------------------------ size


def test_too_many_points_are_refused_before_the_rest_is_read(tmp_path, monkeypatch):
    """With a limit of 100 points: 100 points (and a header line) are read; a 101st point is
    refused at its line, before the malformed row after it is reached."""
    monkeypatch.setattr(track_io, "MAX_POINTS", 100)
    xy = centreline.circle_points(100.0, 101)
    rows = ["x_m,y_m"] + [f"{x:.9g},{y:.9g}" for x, y in xy] + ["not,a,row"]
    at_limit = tmp_path / "at_limit.csv"
    at_limit.write_text("\n".join(rows[:101]) + "\n")
    assert len(track_io.read_track_csv(at_limit).xy) == 100
    over = tmp_path / "over.csv"
    over.write_text("# a comment\n" + "\n".join(rows) + "\n")
    _refused(over, "line 103: more than 100 points; expected at most 100", "MAX_POINTS")
    bare = tmp_path / "bare.csv"  # no header: the 101st row is the 101st point
    bare.write_text("\n".join(rows[1:]) + "\n")
    _refused(bare, "line 101: more than 100 points")


def test_the_point_limit_itself(tmp_path):
    """MAX_POINTS points (a 50 km ring, a point every 0.25 m) are read; one more is refused at
    its line."""
    n = track_io.MAX_POINTS
    xy = centreline.circle_points(0.25 * n / (2 * math.pi), n + 1)
    path = tmp_path / "limit.csv"
    with path.open("w") as fh:
        fh.write("x_m,y_m\n")
        np.savetxt(fh, xy[:n], delimiter=",", fmt="%.6f")
    assert track_io.read_track_csv(path).xy.shape == (n, 2)
    with path.open("a") as fh:
        np.savetxt(fh, xy[n:], delimiter=",", fmt="%.6f")
    _refused(path, f"line {n + 2}: more than {n} points")


def test_a_hundred_thousand_point_track_is_read(tmp_path):
    """Issue 27: such a file took minutes (an O(N^2) self-intersection test); a 50 km ring of
    10^5 points, a point every 0.5 m, is read whole."""
    n = 100_000
    xy = centreline.circle_points(0.5 * n / (2 * math.pi), n)
    path = tmp_path / "big.csv"
    with path.open("w") as fh:
        fh.write("# x_m,y_m,w_tr_right_m,w_tr_left_m\n")
        np.savetxt(fh, np.c_[xy, np.full(n, 4.0), np.full(n, 4.5)], delimiter=",", fmt="%.6f")
    raw = track_io.read_track_csv(path)
    assert raw.xy.shape == (n, 2) and raw.has_widths
    assert float(raw.w_left[-1]) == 4.5
    # a figure eight of as many points is found crossing itself
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    eight = np.stack([8000.0 * np.sin(t), 4000.0 * np.sin(2 * t)], axis=1)
    np.savetxt(path, eight, delimiter=",", fmt="%.6f")
    _refused(path, "intersects itself")


# ------------------------------------------------------------------ self-intersection


def _brute_force(xy):
    """The O(N^2) test that diffveh used before issue 27: the reference."""
    p = xy
    q = np.roll(xy, -1, axis=0)
    n = len(p)
    d = q - p
    for i in range(n):
        j = np.arange(i + 2, n if i > 0 else n - 1)
        if j.size == 0:
            continue
        r, s = d[i], d[j]
        denom = r[0] * s[:, 1] - r[1] * s[:, 0]
        qp = p[j] - p[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (qp[:, 0] * s[:, 1] - qp[:, 1] * s[:, 0]) / denom
            u = (qp[:, 0] * r[1] - qp[:, 1] * r[0]) / denom
        hit = (denom != 0) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1)
        if np.any(hit):
            return i, int(j[np.argmax(hit)])
    return None


def _polygons(seed):
    """Random polygons: star-shaped (simple), random walks and scattered points (crossing),
    figure eights, loops that touch themselves at a vertex, on a grid of integers (exact
    touching and collinear overlaps), far from the origin, and with a few long segments."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 400))
    t = np.sort(rng.uniform(0.0, 2.0 * math.pi, n))
    r = 100.0 * (1.0 + 0.3 * rng.uniform(-1, 1) * np.cos(int(rng.integers(2, 7)) * t))
    star = np.stack([r * np.cos(t), r * np.sin(t)], axis=1)
    walk = np.cumsum(rng.normal(size=(n, 2)), axis=0)
    scatter = rng.uniform(-50.0, 50.0, (n, 2))
    eight = np.stack([100.0 * np.sin(t), 50.0 * np.sin(2.0 * t)], axis=1)
    touch = np.concatenate([star, [[0.0, 0.0], star[n // 2] * 0.5]])  # dents
    grid = rng.integers(-6, 7, (max(n // 20, 4), 2)).astype(float)
    far = star + np.array([4.5e5, 5.4e6])  # survey coordinates
    spikes = star.copy()
    spikes[:: max(n // 5, 1)] *= rng.uniform(0.0, 3.0)
    return {
        "star": star,
        "walk": walk,
        "scatter": scatter,
        "eight": eight,
        "touch": touch,
        "grid": grid,
        "far": far,
        "spikes": spikes,
        "noisy": star + rng.normal(scale=3.0, size=star.shape),
    }


@pytest.mark.parametrize("seed", range(12))
def test_self_intersection_agrees_with_the_brute_force_test(seed):
    found = {True: 0, False: 0}
    for name, xy in _polygons(seed).items():
        expected = _brute_force(xy)
        assert track_io._segments_intersect(xy) == expected, (name, seed)
        found[expected is None] += 1
    assert found[True] and found[False]  # both kinds in every seed


def test_self_intersection_of_touching_and_crossing_segments():
    square = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])
    assert track_io._segments_intersect(square) is None
    bow = np.array([[0.0, 0.0], [10.0, 10.0], [10.0, 0.0], [0.0, 10.0]])
    assert track_io._segments_intersect(bow) == (0, 2) == _brute_force(bow)
    # a vertex exactly on another segment counts (touching)
    dent = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [5.0, 0.0], [0.0, 10.0]])
    assert track_io._segments_intersect(dent) == _brute_force(dent) == (0, 2)


def _ring_with_meander():
    """A 500 m radius ring (600 points, 5.2 m apart) whose first segment is replaced by a
    meander of 40 lanes 0.1 m apart in a 4 m square, points every 0.5 m: a simple polygon
    whose 320 meander segments share one cell of the first grid (a median segment wide)."""
    ring = centreline.circle_points(500.0, 600)
    lanes = []
    for k in range(1, 41):
        x = 500.5 + np.arange(8) * 0.5
        lanes.append(np.stack([x if k % 2 else x[::-1], np.full(8, 0.1 * k)], axis=1))
    return np.concatenate([ring[:1], *lanes, ring[1:]])


def test_crowded_segments_are_checked_on_a_finer_grid_or_refused(tmp_path, monkeypatch):
    """Where too many segments share the cells of the first grid, a finer one is tried; a file
    crowded beyond any grid within the budget is refused in one line rather than checked for
    minutes."""
    xy = _ring_with_meander()
    cells = []
    grid_pairs = track_io._grid_pairs

    def counting(lo, hi, cell, budget):
        cells.append(cell)
        return grid_pairs(lo, hi, cell, budget)

    monkeypatch.setattr(track_io, "_grid_pairs", counting)
    monkeypatch.setattr(track_io, "PAIR_BUDGET_PER_SEGMENT", 0.2)  # 13,107 pairs
    assert track_io._segments_intersect(xy) is None is _brute_force(xy)
    assert len(cells) > 1  # refined
    crossing = xy.copy()
    crossing[100] = [502.0, 5.0]  # a lane pulled across the next ones
    assert track_io._segments_intersect(crossing) == _brute_force(crossing) is not None
    path = _write(tmp_path / "meander.csv", xy, header="x_m,y_m")
    assert len(track_io.read_track_csv(path).xy) == len(xy)
    monkeypatch.setattr(track_io, "PAIR_BUDGET_PER_SEGMENT", 1e-6)
    _refused(path, "crowd too closely together", "columns 1-2 (x_m, y_m)")


# ------------------------------------------------------------------ parsing


def test_rows_read_at_once_give_what_python_s_float_gives(tmp_path):
    """numpy reads the rows at once where it can; cells it refuses but Python's ``float``
    takes (underscores, other digits) are read cell by cell, with the same values."""
    rows = ["1.5, 2", " +3 ;4", "1_000,5", "\u0661\u0662,6", "1e2,.5", "infinity,1"]
    for k in range(len(rows) - 1):  # each alone: some are read at once, some cell by cell
        values = track_io._values(tmp_path / "t.csv", [1], rows[k : k + 1], 2, "line 1")
        np.testing.assert_array_equal(values, [[float(c) for c in track_io._cells(rows[k])]])
    values = track_io._values(tmp_path / "t.csv", list(range(5)), rows[:5], 2, "line 1")
    np.testing.assert_array_equal(values, [[1.5, 2], [3, 4], [1000, 5], [12, 6], [100, 0.5]])
    with pytest.raises(track_io.TrackFileError, match=r"line 7, column 1: 'infinity' is not a"):
        track_io._values(tmp_path / "t.csv", [6, 7], rows[4:], 2, "line 6")
    with pytest.raises(track_io.TrackFileError, match=r"line 9, column 2: '1x' is not a number"):
        track_io._values(tmp_path / "t.csv", [8, 9], ["1,2", "1,1x"], 2, "line 8")


def test_bad_cells_are_named_in_large_files(tmp_path):
    xy = centreline.circle_points(1000.0, 5000)
    rows = [f"{x:.9g},{y:.9g},4.0,4.0" for x, y in xy]
    rows[4321] = rows[4321].rsplit(",", 1)[0] + ",nan"
    path = tmp_path / "t.csv"
    path.write_text("\n".join(rows) + "\n")
    _refused(path, "line 4322, column 4: 'nan' is not a finite number")
    rows[4321] = rows[4321].rsplit(",", 1)[0] + ",4,0"
    path.write_text("\n".join(rows) + "\n")
    _refused(path, "line 4322: 5 columns; expected 4 like line 1")
