"""Property-based tests of the command line (hypothesis): whatever the input, ``diffveh`` either
succeeds or says what is wrong in one line, and never touches a file that already exists.

Generated track CSV files, vehicle and driver TOML files and command lines go through the entry
point in-process (``diffveh.cli.app.main(argv)``), in a fresh temporary folder that is also the
working directory. The property checked for every call (:func:`check_cli`):

* no exception escapes ``main`` (an argparse ``SystemExit`` counts as exit status 2 only if its
  code is 2; its stderr is then checked like any other error);
* the exit status is 0 or 2;
* status 0 with ``--json``: stdout is one strict JSON document (no ``NaN`` / ``Infinity``);
* status 2: stderr is exactly one non-empty line starting with ``diffveh: error:``;
* every file that existed in the folder before the call is still there, unchanged (same
  modification time and content); new files are allowed.

A warning raised during a call is a stderr line too: the command line prints those that Python
shows by default (not the deprecation, import and resource warnings) to stderr, so an error
with a warning is more than one line.

Only cheap commands are generated (a second at most once compiled; a figure takes most of
it): ``tracks --json``, ``track-plot`` with the spacing chosen for about 100 samples, ``lap`` /
``sweep`` with ``--dry-run`` (validation and the plan only) or with a track file that does not
exist (every other input is validated first and the command must stop at the track, before any
simulation), and ``steady-state`` with an invalid radius and a missing vehicle file (a valid
run costs 15-30 s). No generated command runs a lap simulation or an optimisation.

The track reader's own rules (docs/physics.md sec. 6) are checked on generated files too,
through :func:`diffveh.io.track_io.read_track_csv` where a file is accepted (no processing) and
through ``lap --dry-run`` where it is refused: a header names the columns in any order and
under any alias (the same track as the canonical order), an unknown name is refused, an open
curve is refused unless ``close=True``, and more than ``MAX_POINTS`` points are refused at the
first point too many.

Profiles (environment variable ``HYPOTHESIS_PROFILE``): ``ci`` (the default; derandomized, so
reproducible, 100 examples per test, no example database) and ``dev`` (1000 examples per test,
random, with the local example database).
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import io
import json
import math
import os
import re
import shlex
import tempfile
import warnings
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context
from hypothesis.control import note as _hypothesis_note

from diffveh.cli.app import main
from diffveh.io import params_io, track_io

_HEALTH = [HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.large_base_example]
settings.register_profile(
    "ci",
    max_examples=100,
    deadline=None,
    derandomize=True,
    database=None,
    print_blob=False,
    suppress_health_check=_HEALTH,
    # no "explain" phase: it reruns every failing example many times to list the lines only
    # failing runs reach, minutes here where a call takes 0.2-1 s
    phases=[Phase.explicit, Phase.reuse, Phase.generate, Phase.shrink],
)
settings.register_profile(
    "dev", max_examples=1000, deadline=None, derandomize=False, suppress_health_check=_HEALTH
)
settings.register_profile("fast", parent=settings.get_profile("ci"), max_examples=25)


def _default_profile() -> str:
    """The test tier's profile (``DIFFVEH_TEST_TIER``, set by conftest.py): ``fast`` (25
    examples per test) for a plain ``pytest``, ``ci`` (100, derandomized) in CI, ``dev``
    (1000, random) in the release tier."""
    return {"ci": "ci", "all": "dev"}.get(os.environ.get("DIFFVEH_TEST_TIER", ""), "fast")


#: The profile of these tests (applied per test, so other test files keep their own settings).
PROFILE = settings.get_profile(os.environ.get("HYPOTHESIS_PROFILE") or _default_profile())

ERROR_PREFIX = "diffveh: error: "
#: Warnings that Python's default filters do not print.
HIDDEN_WARNINGS = (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)
#: Placeholder for the example's temporary folder in generated command lines.
DIR = "{dir}"


# --------------------------------------------------------------------------------------------
# The property


class PropertyViolation(AssertionError):
    """A command-line call that broke the property (the message says which part and how)."""


def _snapshot(folder: Path) -> dict[str, tuple[int, bytes]]:
    """(modification time, content) of every file under ``folder``."""
    return {
        str(p.relative_to(folder)): (p.stat().st_mtime_ns, p.read_bytes())
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def note(text: str) -> None:
    """Shown with a falsifying example (a no-op outside a hypothesis test)."""
    if currently_in_test_context():
        _hypothesis_note(text)


def _reject_constant(token: str):
    raise ValueError(f"non-standard JSON constant {token}")


def check_cli(argv: list[str], folder: Path, entry=main) -> tuple[int, str, str]:
    """Run ``entry(argv)`` in ``folder`` (the working directory) and check the property.

    Args:
        argv: the command line (without the program name).
        folder: a temporary folder holding the example's input files.
        entry: the entry point (``diffveh.cli.app.main``; a stand-in for the self-test).

    Returns:
        (exit status, stdout, stderr).

    Raises:
        PropertyViolation: a broken part of the property (module docstring).
        Exception: whatever escaped ``entry``, unchanged (so that hypothesis tells distinct
            origins apart), with the command line added as a note.
    """
    note(f"argv: diffveh {shlex.join(argv)}")
    before = _snapshot(folder)
    out, err = io.StringIO(), io.StringIO()
    escaped = None
    with (
        contextlib.chdir(folder),
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
        warnings.catch_warnings(record=True) as caught,
    ):
        warnings.simplefilter("always")
        try:
            rc = entry(list(argv))
        except SystemExit as exc:  # argparse: only status 2 with a proper message is fine
            rc = exc.code
            escaped = exc
        except Exception as exc:
            escaped = exc
            rc = None
    stdout, stderr = out.getvalue(), err.getvalue()
    note(f"exit status {rc!r}; stdout: {stdout[-2000:]!r}; stderr: {stderr[-2000:]!r}")
    for w in caught:
        note(f"warning: {w.category.__name__}: {w.message} ({w.filename}:{w.lineno})")

    after = _snapshot(folder)
    for name, (mtime, content) in before.items():
        if name not in after:
            raise PropertyViolation(f"{shlex.join(argv)}: deleted the existing file {name}")
        if after[name] != (mtime, content):
            raise PropertyViolation(f"{shlex.join(argv)}: modified the existing file {name}")

    if isinstance(escaped, Exception):
        escaped.add_note(f"escaped from: diffveh {shlex.join(argv)}")
        raise escaped
    if isinstance(escaped, SystemExit) and rc != 2:
        raise PropertyViolation(f"{shlex.join(argv)}: SystemExit({rc!r}) escaped main")
    if rc not in (0, 2):
        raise PropertyViolation(f"{shlex.join(argv)}: exit status {rc!r}, expected 0 or 2")
    if rc == 0 and "--json" in argv:
        try:
            json.loads(stdout, parse_constant=_reject_constant)
        except ValueError as exc:
            raise PropertyViolation(
                f"{shlex.join(argv)}: exit 0 but stdout is not strict JSON ({exc}): "
                f"{stdout[:300]!r}"
            ) from None
    if rc == 2:
        shown = [w for w in caught if not issubclass(w.category, HIDDEN_WARNINGS)]
        if shown:
            w = shown[0]
            raise PropertyViolation(
                f"{shlex.join(argv)}: exit 2 and {len(shown)} warning(s) printed on stderr "
                f"besides the error, first {w.category.__name__}: {w.message} "
                f"({w.filename}:{w.lineno})"
            )
        text = stderr.rstrip("\n")
        if "\n" in text or "\r" in text:
            raise PropertyViolation(
                f"{shlex.join(argv)}: exit 2 with {text.count(chr(10)) + 1} stderr lines "
                f"(expected one): {stderr[-600:]!r}"
            )
        if not text.startswith(ERROR_PREFIX) or not text[len(ERROR_PREFIX) :].strip():
            raise PropertyViolation(
                f"{shlex.join(argv)}: exit 2 without a '{ERROR_PREFIX.strip()} ...' line on "
                f"stderr: {stderr[:600]!r}"
            )
    return rc, stdout, stderr


@dataclasses.dataclass(frozen=True)
class Case:
    """One generated call: files to write into the folder and the command line (``{dir}`` in
    an argument stands for the folder)."""

    argv: tuple[str, ...]
    #: (name, content): bytes, or a spec with ``render() -> bytes`` (a short repr in reports)
    files: tuple[tuple[str, object], ...] = ()

    def run(self) -> tuple[int, str, str]:
        with tempfile.TemporaryDirectory(prefix="diffveh-prop-") as tmp:
            folder = Path(tmp)
            for name, content in self.files:
                data = content if isinstance(content, bytes) else content.render()
                path = folder / name
                path.parent.mkdir(parents=True, exist_ok=True)
                path.write_bytes(data)
                if not isinstance(content, bytes | Ring):
                    head = data[:800].decode("utf-8", "replace")
                    note(f"file {name} ({len(data)} bytes), first lines:\n{head}")
            argv = [a.replace(DIR, str(folder)) for a in self.argv]
            return check_cli(argv, folder)


@dataclasses.dataclass(frozen=True)
class Ring:
    """A small clean track file (an ellipse about 430 m round, 4 m half widths, 90 points):
    the dry runs and option tests use it, so its processing is compiled once."""

    def render(self) -> bytes:
        th = np.linspace(0, 2 * np.pi, 90, endpoint=False)
        rows = [f"{80 * np.cos(t):.6f},{55 * np.sin(t):.6f},4.0,4.0" for t in th]
        return ("# x_m,y_m,w_tr_right_m,w_tr_left_m\n" + "\n".join(rows) + "\n").encode()


# --------------------------------------------------------------------------------------------
# Values of command-line flags

#: Text that is no usable number, or a number no flag accepts.
BAD_NUMBERS = (
    "0",
    "-0",
    "-1",
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e308",
    "1e309",
    "-1e300",
    "1e-300",
    "abc",
    "",
    "0x10",
    "1_000",
    " 5",
)


def _num(x: float) -> str:
    return repr(float(x))


def weighted(*choices: tuple[int, st.SearchStrategy]) -> st.SearchStrategy:
    """One of the strategies, each drawn about as often as its weight says.

    The first is the one examples shrink to; it also takes both ends of the list that is
    sampled, since hypothesis favours the ends of a list.
    """
    (w0, first), *rest = choices
    items = [s for w, s in rest for _ in range(w)]
    return st.sampled_from([first] * (w0 - w0 // 2) + items + [first] * (w0 // 2)).flatmap(
        lambda s: s
    )


def numbers(lo: float, hi: float) -> st.SearchStrategy[str]:
    """A flag value: mostly a number in [lo, hi], else at or beyond its ends or not a number."""
    return weighted(
        (5, st.floats(lo, hi).map(_num)),
        (1, st.sampled_from(BAD_NUMBERS)),
        (1, st.floats(allow_nan=False, allow_infinity=False).map(_num)),
        (1, st.sampled_from([_num(lo), _num(hi), _num(lo * 0.999), _num(hi * 1.001)])),
    )


def flag(name: str, values: st.SearchStrategy[str], odds: int = 3) -> st.SearchStrategy[tuple]:
    """``--name=value`` (one time in ``odds``) or nothing. The ``=`` form, so that a value like
    ``-inf`` reaches the command rather than argparse's option matching."""
    return weighted((odds - 1, st.just(())), (1, values.map(lambda v: (f"{name}={v}",))))


def _flat(parts) -> tuple[str, ...]:
    return tuple(a for part in parts for a in part)


LIMIT_FLAGS = {
    "--a-lat-max": (1.0, 30.0),
    "--a-brake-max": (0.5, 30.0),
    "--a-drive-max": (0.2, 20.0),
    "--v-max": (2.0, 120.0),
}


def limit_flags() -> st.SearchStrategy[tuple[str, ...]]:
    return st.tuples(*(flag(f, numbers(lo, hi)) for f, (lo, hi) in LIMIT_FLAGS.items())).map(_flat)


# --------------------------------------------------------------------------------------------
# Track files

#: What a track CSV can have wrong (each applied at a drawn row).
CORRUPTIONS = (
    "duplicate_row",
    "bad_coordinate",
    "bad_width",
    "extra_cell",
    "missing_cell",
    "text_row",
    "blank_and_comment",
    "swap_rows",
    "latin1_comment",
    "repeat_first_point",
    "run_past_start",
    "truncate",
)
BAD_COORDINATES = ("nan", "NaN", "inf", "-inf", "", "abc", "1e309", "--1", "1e300", "-1e300")
BAD_WIDTHS = ("-1.5", "0", "-0", "0.0", "nan", "inf", "1e300", "1e-300", "abc", "-inf")
HEADER_4 = "x_m,y_m,w_tr_right_m,w_tr_left_m"
HEADERS = {2: "x_m,y_m", 3: "x_m,y_m,z_m", 4: HEADER_4}


@dataclasses.dataclass(frozen=True)
class TrackSpec:
    """Parameters of one generated track file (its text: :meth:`render`)."""

    n: int  # points on the curve
    log10_extent: float  # [log10 m] size of the curve (-3 .. 7)
    shape: str  # ellipse | star | figure_eight | line | double_loop
    amplitudes: tuple[float, ...]  # radial harmonics of a star-shaped curve
    aspect: float
    noise: float  # [-] of the point spacing, Gaussian
    offset_log10: float | None  # [log10 m] origin far from the curve (survey coordinates)
    seed: int
    columns: int  # 2, 3 (x, y, z) or 4 (x, y, w_right, w_left)
    widths: str  # typical | scaled | huge | tiny | asymmetric
    header: str  # none | comment | plain
    sep: str
    fmt: str  # repr | %.3f | %.6g | %.17g | %.2e
    clockwise: bool
    corruptions: tuple[tuple[str, float, int], ...]  # (kind, where in [0, 1), variant)
    bom: bool
    crlf: bool
    empty: bool
    length_m: float | None  # rescale to this closed length (fixed sample count for lap)

    def points(self) -> np.ndarray:
        rng = np.random.default_rng(self.seed)
        th = np.linspace(0.0, 2.0 * np.pi, self.n, endpoint=False)
        if self.shape == "figure_eight":
            xy = np.c_[np.sin(th), np.sin(th) * np.cos(th)]
        elif self.shape == "line":
            xy = np.c_[np.cos(th), np.zeros_like(th)]
        elif self.shape == "double_loop":
            xy = np.c_[np.cos(2 * th), np.sin(2 * th)] * (1.0 + 0.2 * (th > np.pi))[:, None]
        else:
            r = np.ones_like(th)
            if self.shape == "star":
                phases = rng.uniform(0, 2 * np.pi, len(self.amplitudes))
                for k, (a, ph) in enumerate(zip(self.amplitudes, phases, strict=True), start=2):
                    r = r + a * np.cos(k * th + ph)
            xy = np.c_[self.aspect * r * np.cos(th), r * np.sin(th)]
        xy = xy * (0.5 * 10.0**self.log10_extent)
        spacing = float(np.mean(np.linalg.norm(np.diff(xy, axis=0), axis=1))) if self.n > 1 else 1
        xy = xy + rng.normal(size=xy.shape) * self.noise * spacing
        if self.clockwise:
            xy = xy[::-1]
        if self.length_m is not None:
            length = _closed_length(xy)
            if length > 0 and math.isfinite(length):
                xy = xy * (self.length_m / length)
        if self.offset_log10 is not None:
            xy = xy + 10.0**self.offset_log10
        return xy

    def rows(self) -> list[list[str]]:
        rng = np.random.default_rng(self.seed + 1)
        xy = self.points()
        n = len(xy)
        cells = [[self._fmt(x), self._fmt(y)] for x, y in xy]
        if self.columns == 3:
            for row in cells:
                row.append(self._fmt(rng.normal()))
        elif self.columns == 4:
            extent = 10.0**self.log10_extent
            w = {
                "typical": lambda: rng.uniform(2.0, 8.0, (n, 2)),
                "scaled": lambda: rng.uniform(0.01, 0.2, (n, 2)) * extent,
                "huge": lambda: np.full((n, 2), 1e300),
                "tiny": lambda: np.full((n, 2), 1e-300),
                "asymmetric": lambda: np.c_[rng.uniform(0.1, 1, n), rng.uniform(5, 50, n)],
            }[self.widths]()
            for row, (wr, wl) in zip(cells, w, strict=True):
                row += [self._fmt(wr), self._fmt(wl)]
        return cells

    def _fmt(self, v: float) -> str:
        return repr(float(v)) if self.fmt == "repr" else self.fmt % v

    def render(self) -> bytes:
        if self.empty:
            return b"\xef\xbb\xbf" if self.bom else b""
        rows = self.rows()
        lines: list[str] = [self.sep.join(r) for r in rows]
        for kind, where, variant in self.corruptions:
            if not lines and kind != "text_row":
                continue
            i = min(int(where * len(lines)), max(len(lines) - 1, 0))
            cells = lines[i].split(self.sep) if lines else []
            if kind == "duplicate_row":
                lines.insert(i, lines[i])
            elif kind == "bad_coordinate":  # x (even variant) or y, if the row has a y
                cells[variant % 2 if len(cells) > 1 else 0] = BAD_COORDINATES[
                    variant % len(BAD_COORDINATES)
                ]
                lines[i] = self.sep.join(cells)
            elif kind == "bad_width":
                col = 2 + variant % 2 if len(cells) == 4 else len(cells) - 1
                cells[col] = BAD_WIDTHS[variant % len(BAD_WIDTHS)]
                lines[i] = self.sep.join(cells)
            elif kind == "extra_cell":
                lines[i] = self.sep.join([*cells, "0.5"])
            elif kind == "missing_cell":
                lines[i] = self.sep.join(cells[:-1])
            elif kind == "text_row":
                lines.insert(i, self.sep.join(["foo", "bar"][: 1 + variant % 2]))
            elif kind == "blank_and_comment":
                lines[i:i] = ["", "   ", "# a comment, with, commas"]
            elif kind == "swap_rows":
                j = (i + 1 + variant % 7) % len(lines)
                lines[i], lines[j] = lines[j], lines[i]
            elif kind == "latin1_comment":
                lines.insert(i, "# caf\x00LATIN1")
            elif kind == "repeat_first_point":
                lines.append(lines[0])
            elif kind == "run_past_start":
                lines += lines[: 1 + variant % 4]
            elif kind == "truncate":
                lines = lines[: variant % 25]
        header = HEADERS[self.columns]  # a header names the columns the rows have
        if self.header == "comment":
            lines.insert(0, "# " + header)
        elif self.header == "plain":
            lines.insert(0, header)
        text = ("\r\n" if self.crlf else "\n").join(lines) + "\n"
        data = text.encode("utf-8").replace(b"caf\x00LATIN1", b"caf\xe9")
        return (b"\xef\xbb\xbf" if self.bom else b"") + data

    def closed_length(self) -> float:
        """Closed length [m] of the file's points as written (before any corruption)."""
        pts = [[float(c) for c in row[:2]] for row in self.rows()]
        return _closed_length(np.asarray(pts, dtype=float).reshape(-1, 2))


def _closed_length(xy: np.ndarray) -> float:
    if len(xy) < 2:
        return 0.0
    with np.errstate(all="ignore"):
        return float(np.sum(np.linalg.norm(np.roll(xy, -1, axis=0) - xy, axis=1)))


def _rarely(odds: int) -> st.SearchStrategy[bool]:
    """True one time in ``odds`` (False is the simpler example)."""
    return weighted((odds - 1, st.just(False)), (1, st.just(True)))


@st.composite
def track_specs(draw, length_m: float | None = None, fmt: str | None = None) -> TrackSpec:
    shape = draw(
        weighted(
            (3, st.just("ellipse")),
            (4, st.just("star")),
            (1, st.sampled_from(["figure_eight", "line", "double_loop"])),
        )
    )
    n_amp = draw(st.integers(0, 4)) if shape == "star" else 0
    corruption = st.tuples(
        st.sampled_from(CORRUPTIONS), st.floats(0, 1, exclude_max=True), st.integers(0, 99)
    )
    if length_m is None:  # a few fixed lengths (one compilation each), else the drawn size
        length_m = draw(weighted((2, st.none()), (3, st.sampled_from([150.0, 400.0, 1000.0]))))
    return TrackSpec(
        # a few point counts (each input shape is a compilation of the processing), or any
        n=draw(
            weighted(
                (6, st.sampled_from([64, 24, 150])),
                (1, st.integers(0, 25)),
                (1, st.integers(20, 1200)),
            )
        ),
        log10_extent=draw(st.floats(-3.0, 7.0)),
        shape=shape,
        amplitudes=tuple(draw(st.lists(st.floats(-0.4, 0.4), min_size=n_amp, max_size=n_amp))),
        aspect=draw(st.sampled_from([1.0, 0.5, 3.0, 1e-3])),
        noise=draw(st.sampled_from([0.0, 0.0, 0.0, 0.01, 0.1, 0.5, 3.0])),
        offset_log10=draw(weighted((3, st.none()), (1, st.sampled_from([3.0, 5.7, 9.0])))),
        seed=draw(st.integers(0, 2**16)),
        columns=draw(st.sampled_from([4, 2, 3, 4])),
        widths=draw(
            st.sampled_from(["typical", "typical", "scaled", "huge", "tiny", "asymmetric"])
        ),
        header=draw(st.sampled_from(["comment", "none", "plain"])),
        sep=draw(st.sampled_from([",", ",", ";", ", "])),
        fmt=fmt or draw(st.sampled_from(["repr", "%.3f", "%.6g", "%.17g", "%.2e"])),
        clockwise=draw(st.booleans()),
        corruptions=tuple(
            draw(weighted((1, st.just([])), (1, st.lists(corruption, min_size=1, max_size=3))))
        ),
        bom=draw(_rarely(5)),
        crlf=draw(_rarely(5)),
        empty=draw(_rarely(40)),
        length_m=length_m,
    )


#: Samples of a generated track in ``track-plot`` (``--ds`` = length / this, within the
#: accepted 0.05-10 m): one compilation of the track processing serves most examples.
PLOT_SAMPLES = 100


@st.composite
def track_file_cases(draw) -> Case:
    """A generated track file through ``track-plot`` or ``lap --dry-run``."""
    command = draw(st.sampled_from(["track-plot", "lap"]))  # a figure costs about 1 s
    name = draw(st.sampled_from(["track.csv", "track.csv", "track.csv", "My Track.csv", "t.txt"]))
    files = []
    if command == "lap":
        # a fixed closed length (1000 m: 1000 samples at the default 1 m spacing), written
        # exactly, keeps the cost of the plan to one compilation
        spec = draw(track_specs(length_m=1000.0, fmt="repr"))
        argv = ["lap", "--track", f"{DIR}/{name}", "--dry-run", "--json"]
    else:
        spec = draw(track_specs())
        out = draw(st.sampled_from(["x.png", "x.png", "x.png", "x.png", "x.PNG", "no/dir/x.png"]))
        argv = ["track-plot", f"{DIR}/{name}", "--out", f"{DIR}/{out}"]
        length = spec.closed_length()
        if math.isfinite(length) and length > 0:
            argv.append(f"--ds={min(max(length / PLOT_SAMPLES, 0.05), 10.0)!r}")
        if draw(st.booleans()):  # an existing output file must be left alone
            files.append((out, b"not a figure, keep me"))
    files.append((name, spec))
    return Case(argv=tuple(argv), files=tuple(files))


#: How a header line may spell each column (track_io.COLUMN_NAMES, in any case and with blanks).
SPELLINGS = {
    name: (name, *aliases, name.upper(), f" {aliases[-1].title()} ")
    for name, aliases in track_io.COLUMN_NAMES.items()
}
#: Header names no column has (an empty cell, a unit other than metres, a full width).
UNKNOWN_NAMES = ("width", "w", "x_mm", "lat", "lon", "s_m", "foo", "xm", "w_tr_m", "", "x m")


@dataclasses.dataclass(frozen=True)
class NamedTrackSpec:
    """An ellipse (``n`` points, 3-7 m widths) with a header naming its columns: ``order`` (of
    track_io.COLUMN_NAMES) spelled as ``names``; ``bad`` (column, name) puts an unknown or a
    repeated name into the header."""

    n: int
    order: tuple[str, ...]
    names: tuple[str, ...]
    comment: bool
    sep: str
    seed: int
    bad: tuple[int, str] | None

    def table(self) -> dict[str, np.ndarray]:
        rng = np.random.default_rng(self.seed)
        th = np.linspace(0.0, 2.0 * np.pi, self.n, endpoint=False)
        return {
            "x_m": 120.0 * np.cos(th),
            "y_m": 70.0 * np.sin(th),
            "z_m": rng.normal(size=self.n),
            "w_tr_right_m": rng.uniform(3.0, 7.0, self.n),
            "w_tr_left_m": rng.uniform(3.0, 7.0, self.n),
        }

    def header(self) -> str:
        names = list(self.names)
        if self.bad is not None:
            names[self.bad[0]] = self.bad[1]
        return ("# " if self.comment else "") + self.sep.join(names)

    def render(self, order=None, header=True) -> bytes:
        """The file: columns in ``order`` (default the spec's), with the header or none."""
        table = self.table()
        cols = [table[name] for name in order or self.order]
        lines = [self.header()] if header else []
        lines += [self.sep.join(repr(float(v)) for v in row) for row in zip(*cols, strict=True)]
        return ("\n".join(lines) + "\n").encode()

    def canonical(self) -> bytes:
        """The same track without a header, in the column order the count implies."""
        widths = "w_tr_right_m" in self.order
        return self.render(
            ("x_m", "y_m", "w_tr_right_m", "w_tr_left_m") if widths else ("x_m", "y_m"), False
        )


@st.composite
def named_track_specs(draw) -> NamedTrackSpec:
    """A header of the required x and y, the widths both or neither, maybe z, in a drawn order,
    each under a drawn spelling; one time in three with a name that is unknown or repeated."""
    columns = ["x_m", "y_m"]
    if draw(st.booleans()):
        columns += ["w_tr_right_m", "w_tr_left_m"]
    if draw(_rarely(3)):
        columns.append("z_m")
    order = tuple(draw(st.permutations(columns)))
    names = tuple(draw(st.sampled_from(SPELLINGS[name])) for name in order)
    comment = draw(st.booleans())
    bad = None
    if draw(_rarely(3)):
        at = draw(st.integers(0, len(order) - 1))
        other = [SPELLINGS[name][0] for name in order if name != order[at]]
        # a comment names columns only if its cells are words: else it is a comment
        unknown = [u for u in UNKNOWN_NAMES if not comment or re.fullmatch(r"\w+", u)]
        bad = (at, draw(st.sampled_from([*unknown, *other])))
    return NamedTrackSpec(
        n=draw(st.sampled_from([24, 64, 150])),
        order=order,
        names=names,
        comment=comment,
        sep=draw(st.sampled_from([",", ";", ", "])),
        seed=draw(st.integers(0, 2**16)),
        bad=bad,
    )


@dataclasses.dataclass(frozen=True)
class ArcSpec:
    """An arc of an ellipse (``fraction`` of it, ``n`` points from angle ``start``): open below
    a fraction of 1 (its ends far apart: over 15 % of the lap missing), a closed circuit at 1."""

    n: int
    radius: float  # [m] semi-major axis
    aspect: float
    fraction: float
    start: float
    clockwise: bool
    widths: bool

    def points(self) -> np.ndarray:
        sign = -1.0 if self.clockwise else 1.0
        # an open arc ends at its end; a closed circuit's last point is not its first
        steps = np.linspace(0.0, 1.0, self.n, endpoint=self.fraction < 1.0)
        th = self.start + sign * 2.0 * np.pi * self.fraction * steps
        return np.stack([self.radius * np.cos(th), self.aspect * self.radius * np.sin(th)], 1)

    def render(self) -> bytes:
        cells = [f"{x!r},{y!r}" for x, y in self.points().tolist()]
        rows = [f"{c},4.0,5.0" for c in cells] if self.widths else cells
        return ("\n".join(rows) + "\n").encode()


@st.composite
def arc_specs(draw) -> ArcSpec:
    return ArcSpec(
        n=draw(st.integers(200, 400)),
        radius=draw(st.floats(100.0, 2000.0)),
        aspect=draw(st.floats(0.5, 1.0)),
        fraction=draw(weighted((3, st.floats(0.3, 0.85)), (1, st.just(1.0)))),
        start=draw(st.floats(0.0, 2.0 * np.pi)),
        clockwise=draw(st.booleans()),
        widths=draw(st.booleans()),
    )


# --------------------------------------------------------------------------------------------
# Vehicle files

#: Values of the wrong type or that no key accepts (TOML literals).
BAD_TOML_VALUES = (
    "nan",
    "+inf",
    "-inf",
    "-nan",
    '"nan"',
    '"1200"',
    "true",
    "[]",
    "[1.0, 2.0]",
    "[[1.0], [2.0]]",
    '[1.0, "a"]',
    "{ x = 1 }",
    "1979-05-27",
    "07:32:00",
    "0",
    "-0.0",
    "-1",
    "1e400",
    "123456789012345678901234567890",
    "1" + "0" * 400,  # TOML leaves integer size to the reader; Python's has none
    "0x7fffffffffffffff",
    "1e-320",
    "[" * 1200 + "]" * 1200,  # nested deeper than a recursive parser goes
)


#: TOML integers beyond 64 bits (the format leaves their size to the reader; Python's has none),
#: a few of them beyond the largest float. A few fixed ones: a drawn 400-digit integer would
#: take hundreds of shrinking steps.
HUGE_INTEGERS = (
    "1" + "0" * 309,
    "-" + "9" * 400,
    "18446744073709551616",
    "-9223372036854775809",
    "179769313486231570" + "0" * 291,
)


def _toml_float(x: float) -> str:
    return repr(float(x))  # also a TOML float literal (inf, -inf and nan included)


def _in_range(spec) -> st.SearchStrategy[float]:
    lo, hi = spec.spec.closed
    lo, hi = lo / spec.factor, hi / spec.factor
    return st.floats(min(lo, hi), max(lo, hi), allow_nan=False)


def field_values(spec) -> st.SearchStrategy[str]:
    """TOML literal for one vehicle key: in range (mostly), at or beyond its ends, or wrong."""
    lo, hi = spec.spec.lo / spec.factor, spec.spec.hi / spec.factor
    outside = st.sampled_from(
        [lo - 1.0, lo - abs(lo) * 0.5 - 1e-9, hi * 1.5 + 1.0, hi + 1e-6, lo, hi]
    )
    if spec.array:
        element = weighted((6, _in_range(spec)), (1, outside))
        lists = st.lists(element.map(_toml_float), min_size=0, max_size=9)
        return weighted(
            (4, lists.map(lambda xs: "[" + ", ".join(sorted(xs, key=float)) + "]")),
            (1, lists.map(lambda xs: "[" + ", ".join(xs) + "]")),
            (1, st.sampled_from(BAD_TOML_VALUES)),
        )
    return weighted(
        (8, _in_range(spec).map(_toml_float)),
        (1, _in_range(spec).map(lambda x: str(int(x)))),
        (1, outside.map(_toml_float)),
        (1, st.sampled_from(BAD_TOML_VALUES)),
        (1, st.sampled_from(HUGE_INTEGERS)),
    )


SHARES = weighted(
    (3, st.floats(0, 1).map(_toml_float)),
    (1, st.sampled_from(["0.0", "1.0", "-0.1", "1.5", "nan", "inf", '"0.5"', "true", "0", "1"])),
)
SPECIAL_VALUES = {
    "preset": st.sampled_from(
        [
            '"default"',
            '"understeer"',
            '"oversteer"',
            '"oversteer-linear"',
            '"DEFAULT"',
            '"nope"',
            "1",
            '""',
            '" default "',
        ]
    ),
    "tire_set": st.sampled_from(
        ['"S1"', '"S2"', '"S3"', '"S3b"', '"S1_Racer_default_GentaP63"', '"S9"', '""', "2", '"s1"']
    ),
    "roll_front_share": SHARES,
    "weight_front_share": SHARES,
}
TIRE_KEYS = ("tire_a0", "tire_a1", "tire_a2", "tire_a3", "tire_a4", "tire_b0", "tire_b1", "tire_b4")
TIRE_VALUES = weighted(
    (3, st.floats(-1e4, 1e4).map(_toml_float)),
    (1, st.sampled_from(["0", "0.0", "nan", "inf", "-inf", "1e308", "-1e308", "1e-308", '"1.0"'])),
)
UNKNOWN_KEYS = ("mass", "foo", "Mass_kg", "tire_zz", "engine.speed", '"quoted key"')
JUNK_LINES = (
    "mass_kg = ",
    "= 1",
    "mass_kg 1200",
    "[unclosed",
    "mass_kg = 1.0.0",
    'preset = "unterminated',
    "[extra]\nx = 1",
    "[[engine]]\nrpm = 1",
    "mass_kg = 1200\nmass_kg = 1300",
    "\x00",
    "gear_ratios = [3.0,",
)


@functools.cache
def exported_vehicle_toml() -> str:
    """The default vehicle as ``vehicle_to_toml`` writes it (every key)."""
    from diffveh.io.presets import default_car

    return params_io.vehicle_to_toml(default_car())


@dataclasses.dataclass(frozen=True)
class TomlSpec:
    """One generated vehicle file (its bytes: :meth:`render`)."""

    base: str  # blank | export (every key, as saved) | preset
    entries: tuple[tuple[str, str], ...]  # key = literal (replaces the key's line in the base)
    junk: tuple[str, ...]  # lines that break the syntax
    encoding: str  # utf-8 | bom | latin1

    def render(self) -> bytes:
        if self.base == "export":
            lines = exported_vehicle_toml().splitlines()
        elif self.base == "preset":
            lines = ['preset = "understeer"']
        else:
            lines = []
        for key, value in self.entries:
            line = f"{key} = {value}"
            at = [i for i, old in enumerate(lines) if old.split("=")[0].strip() == key]
            if at:
                lines[at[0]] = line
            else:
                lines.append(line)
        lines += list(self.junk)
        text = "\n".join(lines) + "\n"
        if self.encoding == "latin1":
            return ("# caf\u00e9\n" + text).encode("latin-1", "replace")
        return (b"\xef\xbb\xbf" if self.encoding == "bom" else b"") + text.encode("utf-8")


@st.composite
def toml_specs(draw) -> TomlSpec:
    by_key = {f.key: f for f in params_io.FIELDS}
    keys = draw(
        st.lists(
            weighted(
                (8, st.sampled_from(list(by_key))),
                (1, st.sampled_from(list(SPECIAL_VALUES))),
                (1, st.sampled_from(TIRE_KEYS)),
                (1, st.sampled_from(UNKNOWN_KEYS)),
            ),
            max_size=6,
            unique=True,
        )
    )
    entries = []
    for key in keys:
        if key in by_key:
            value = draw(field_values(by_key[key]))
        elif key in SPECIAL_VALUES:
            value = draw(SPECIAL_VALUES[key])
        elif key in TIRE_KEYS:
            value = draw(TIRE_VALUES)
        else:
            value = draw(st.sampled_from(["1.0", '"x"', "[1, 2]"]))
        entries.append((key, value))
    return TomlSpec(
        base=draw(st.sampled_from(["export", "blank", "export", "preset"])),
        entries=tuple(entries),
        junk=tuple(
            draw(
                weighted((10, st.just([])), (1, st.lists(st.sampled_from(JUNK_LINES), max_size=2)))
            )
        ),
        encoding=draw(
            weighted((14, st.just("utf-8")), (1, st.just("bom")), (1, st.just("latin1")))
        ),
    )


DRIVER_STRINGS = {
    "profile": st.sampled_from(['"machine"', '"expert"', '"novice"', '"robot"', "1"]),
    "law": st.sampled_from(['"thesis"', '"heilmeier"', '"eom"', '"pid"', "true"]),
    "speed_law": st.sampled_from(['"preview"', '"feedforward"', '"cruise"']),
}
DRIVER_VALUES = weighted(
    (6, st.floats(0.0, 2.0).map(_toml_float)),
    (1, st.sampled_from(BAD_TOML_VALUES)),
    (1, st.sampled_from(HUGE_INTEGERS)),
)


@st.composite
def driver_specs(draw) -> TomlSpec:
    """A driver TOML file (:mod:`diffveh.io.driver_io`): some keys, maybe a multiplier table."""
    from diffveh.io import driver_io

    keys = draw(
        st.lists(
            st.sampled_from([*driver_io.KEYS, *DRIVER_STRINGS, "skill"]), max_size=4, unique=True
        )
    )
    entries = tuple((k, draw(DRIVER_STRINGS.get(k, DRIVER_VALUES))) for k in keys)
    table = draw(
        weighted(
            (3, st.just(())),
            (1, DRIVER_VALUES.map(lambda v: (f"[internal_model]\nmass = {v}",))),
            (1, st.just(("internal_model = 3",))),
        )
    )
    return TomlSpec(base="blank", entries=entries, junk=table, encoding="utf-8")


#: A track name that never exists: ``lap`` and ``sweep`` must validate everything else and stop
#: at the track, so these calls cannot start a simulation.
MISSING_TRACK = f"{DIR}/no_such_track.csv"
#: The file name and path of the :class:`Ring` track.
RING = "ring.csv"
RING_TRACK = f"{DIR}/{RING}"


#: Swept parameters of the vehicle tests (each depends on the car's own bounds).
VEHICLE_SWEEPS = (
    "roll_front_share=0.4:0.6:3",
    "weight_front_share=0.45:0.55:2",
    "mass=900:1300:3",
    "h_cg=0.3:0.6:2",
)


@st.composite
def vehicle_file_cases(draw) -> Case:
    """A generated vehicle TOML file (sometimes with a driver file) through ``lap`` / ``sweep``
    (dry run or missing track)."""
    spec = draw(toml_specs())
    driver = draw(weighted((2, st.none()), (1, driver_specs())))
    name = draw(st.sampled_from(["car.toml", "car.toml", "car.toml", "My Car.TOML", "car.txt"]))
    vehicle = f"{DIR}/{name}"
    mode = draw(
        weighted(
            (7, st.sampled_from(["lap-dry", "sweep-dry", "lap", "sweep"])), (1, st.just("no-file"))
        )
    )
    if mode == "no-file":
        vehicle = f"{DIR}/other.toml"
    track = RING_TRACK if mode.endswith("-dry") else MISSING_TRACK
    if mode.startswith("sweep"):
        argv = ["sweep", "--track", track, "--vehicle", vehicle]
        argv.append(f"--param={draw(st.sampled_from(VEHICLE_SWEEPS))}")
    else:
        argv = ["lap", "--track", track, "--vehicle", vehicle]
        argv += draw(flag("--roll-front-share", numbers(0.0, 1.0)))
    files = [(RING, Ring()), (name, spec)]
    if driver is not None:
        argv.append(f"--driver={DIR}/driver.toml")
        files.append(("driver.toml", driver))
    if mode.endswith("-dry"):
        argv.append("--dry-run")
    argv.append("--json")
    return Case(argv=tuple(argv), files=tuple(files))


# --------------------------------------------------------------------------------------------
# Command lines

PARAM_RANGES = {
    "roll_front_share": (0.3, 0.8),
    "xi": (0.3, 1.5),
    "omega": (0.5, 5.0),
    "kp": (0.5, 5.0),
    "a_lat_max": (4.0, 12.0),
    "mass": (800.0, 1500.0),
    "reaction_delay_s": (0.0, 0.3),
    "nope": (0.0, 1.0),
    "": (0.0, 1.0),
}


@st.composite
def param_specs(draw) -> str:
    """``--param`` text: NAME=LO:HI:N mostly, else NAME=V1,V2 or malformed."""
    name = draw(st.sampled_from(list(PARAM_RANGES)))
    lo, hi = draw(numbers(*PARAM_RANGES[name])), draw(numbers(*PARAM_RANGES[name]))
    count = draw(
        weighted(
            (5, st.integers(1, 6).map(str)), (1, st.sampled_from(["0", "-3", "2.5", "x", "", "+4"]))
        )
    )
    form = draw(weighted((6, st.just("range")), (1, st.sampled_from(["list", "bare", "junk"]))))
    if form == "range":
        return f"{name}={lo}:{hi}:{count}"
    if form == "list":
        return f"{name}={lo},{hi}"
    if form == "bare":
        return name
    return draw(st.sampled_from([f"{name}=", f"={lo}", f"{name}={lo}:{hi}", f"{name}=1:2:3:4"]))


def choices(good, bad) -> st.SearchStrategy[str]:
    """A valid choice four times in five, else an invalid one."""
    return weighted((4, st.sampled_from(good)), (1, st.sampled_from(bad)))


def output_flags(files: list) -> st.SearchStrategy[tuple[str, ...]]:
    """``--plot`` / ``--out`` of ``lap``: new, existing (must stay as it is) or unusable."""
    plot = choices(["p.png", "existing.png", "p.svg"], ["p.txt", "no/dir/p.png", RING])
    out = choices(["results", ".", "new/results"], ["existing.png", RING])
    files.append(("existing.png", b"existing, keep me"))
    return st.tuples(
        flag("--plot", plot.map(lambda p: f"{DIR}/{p}"), odds=4),
        flag("--out", out.map(lambda p: f"{DIR}/{p}"), odds=4),
    ).map(_flat)


def _lap_flags() -> st.SearchStrategy[tuple[str, ...]]:
    return st.tuples(
        flag("--dt", numbers(1e-4, 0.01)),
        flag("--driver-skill", numbers(0.5, 2.0)),
        flag("--roll-front-share", numbers(0.3, 0.75)),
        flag("--jacking-iterations", choices(["1", "2", "10", "50"], ["0", "51", "-1", "2.5"])),
        flag("--method", choices(["euler", "heun", "rk4"], ["RK4", "verlet"])),
        flag("--law", choices(["thesis", "heilmeier", "eom"], ["pid"])),
        flag("--driver", choices(["machine", "expert", "novice", "thesis-1.25"], ["robot"])),
        flag("--speed-law", choices(["preview", "feedforward"], ["cruise"])),
        flag("--vehicle", choices(["default", "understeer", "oversteer"], ["Oversteer", "x"])),
        st.sampled_from([(), (), ("--cold-jacking",)]),
        limit_flags(),
    ).map(_flat)


@st.composite
def command_cases(draw) -> Case:
    """A cheap command with random options (never a simulation: module docstring)."""
    command = draw(
        weighted(
            (4, st.sampled_from(["lap", "sweep", "track-plot"])),
            (1, st.just("steady")),
            (1, st.just("tracks")),
        )
    )
    files = [(RING, Ring())]
    if command == "tracks":
        argv = ["tracks", "--json"]
    elif command == "track-plot":
        track = draw(st.sampled_from([RING_TRACK, RING_TRACK, RING_TRACK, "Nowhere", f"{DIR}"]))
        out = draw(weighted((8, st.just("p.png")), (1, st.sampled_from(["p.svg", "p.txt", "p"]))))
        # spacings and cut-offs with few distinct values (each valid pair is a compilation)
        ds = st.sampled_from(["2.5", "0.05", "10", "0", "-1", "nan", "inf", "-inf", "1e300", "abc"])
        wavelength = st.sampled_from(["0", "40", "1000", "1000.001", "-5", "nan", "inf", "1e-300"])
        argv = [
            "track-plot",
            track,
            "--out",
            f"{DIR}/{out}",
            *draw(flag("--ds", ds)),
            *draw(flag("--smoothing-wavelength", wavelength)),
            *draw(limit_flags()),
        ]
        if draw(st.booleans()):
            files.append((out, b"existing, keep me"))
    elif command == "lap":
        dry = draw(st.booleans())
        argv = ["lap", "--track", RING_TRACK if dry else MISSING_TRACK, *draw(_lap_flags())]
        argv += draw(flag("--aggression", numbers(0.3, 1.1), odds=4))
        argv += draw(output_flags(files))
        if draw(_rarely(3)):  # a driver file (the last --driver is the one used)
            files.append(("driver.toml", draw(driver_specs())))
            argv.append(f"--driver={DIR}/driver.toml")
        argv += ["--dry-run", "--json"] if dry else ["--json"]
    elif command == "sweep":
        dry = draw(st.booleans())
        params = draw(
            weighted((5, st.lists(param_specs(), min_size=1, max_size=2)), (1, st.just([])))
        )
        skills = draw(
            weighted(
                (2, st.just(())),
                (
                    1,
                    st.lists(numbers(0.5, 2.0), min_size=1, max_size=3).map(
                        lambda xs: (f"--driver-skill={','.join(xs)}",)
                    ),
                ),
            )
        )
        argv = ["sweep", "--track", RING_TRACK if dry else MISSING_TRACK]
        argv += [*(f"--param={p}" for p in params), *skills]
        argv += [*draw(flag("--dt", numbers(1e-4, 0.01))), *draw(limit_flags())]
        argv += draw(
            flag(
                "--plot",
                st.sampled_from(["s.png", "existing.png", "s.txt"]).map(lambda p: f"{DIR}/{p}"),
                odds=4,
            )
        )
        files.append(("existing.png", b"existing, keep me"))
        argv += ["--dry-run", "--json"] if dry else ["--json"]
    else:
        # only invalid radii (a valid run costs 15-30 s) and a vehicle file that does not
        # exist, so the command stops in its validation whatever the order of the checks
        radius = weighted((3, st.floats(-1e3, 9.99).map(_num)), (1, st.sampled_from(BAD_NUMBERS)))
        argv = [
            "steady-state",
            "--vehicle",
            f"{DIR}/missing.toml",
            *draw(radius.map(lambda v: (f"--radius={v}",))),
            *draw(flag("--speed-rate", numbers(0.01, 2.0))),
            *draw(flag("--ay-max", numbers(0.6, 30.0))),
            "--json",
        ]
    return Case(argv=tuple(argv), files=tuple(files))


# --------------------------------------------------------------------------------------------
# The tests


@settings(PROFILE)
@given(case=track_file_cases())
def test_generated_track_files(case: Case):
    case.run()


@settings(PROFILE)
@given(case=vehicle_file_cases())
def test_generated_vehicle_files(case: Case):
    case.run()


@settings(PROFILE)
@given(case=command_cases())
def test_generated_command_lines(case: Case):
    case.run()


def _raw(folder: Path, name: str, data: bytes, **kwargs) -> track_io.RawTrack:
    path = folder / name
    path.write_bytes(data)
    return track_io.read_track_csv(path, **kwargs)


def _same_track(a: track_io.RawTrack, b: track_io.RawTrack) -> None:
    for field in ("xy", "w_right", "w_left"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    assert a.has_widths == b.has_widths


@settings(PROFILE)
@given(spec=named_track_specs())
def test_generated_headers(spec: NamedTrackSpec):
    """Columns in any order and spelling read as the canonical order does; an unknown or a
    repeated name is refused in one line that names it."""
    note(f"header: {spec.header()!r}")
    with tempfile.TemporaryDirectory(prefix="diffveh-prop-") as tmp:
        folder = Path(tmp)
        if spec.bad is None:
            named = _raw(folder, "named.csv", spec.render())
            _same_track(named, _raw(folder, "canonical.csv", spec.canonical()))
            return
        (folder / "named.csv").write_bytes(spec.render())
        rc, _, err = check_cli(["lap", "--track", f"{folder}/named.csv", "--dry-run"], folder)
        assert rc == 2 and "line 1" in err, err
        name = spec.bad[1]
        if name.strip().lower() in track_io._NAME_OF:  # a column named twice
            assert "expected each column once" in err, err
        else:
            assert f"unknown column name {name!r}" in err and "x_m (or x)" in err, err


@settings(PROFILE)
@given(spec=arc_specs())
def test_generated_open_curves(spec: ArcSpec):
    """An open curve is refused (saying how to close it) unless close=True, which closes it with
    a straight and keeps every point; a closed circuit reads the same either way."""
    note(f"{spec}")
    with tempfile.TemporaryDirectory(prefix="diffveh-prop-") as tmp:
        folder = Path(tmp)
        closed = _raw(folder, "arc.csv", spec.render(), close=True)
        np.testing.assert_array_equal(closed.xy, spec.points())
        if spec.fraction == 1.0:
            _same_track(_raw(folder, "arc.csv", spec.render()), closed)
            return
        rc, _, err = check_cli(["lap", "--track", f"{folder}/arc.csv", "--dry-run"], folder)
        assert rc == 2 and "an open curve" in err and "--close" in err, err


@settings(PROFILE)
@given(
    n=st.integers(50, 300),
    limit=st.integers(50, 300),
    header=st.booleans(),
    comments=st.lists(st.integers(0, 300), max_size=3),
)
def test_generated_point_counts(n: int, limit: int, header: bool, comments: list[int]):
    """Against a (small) limit: up to MAX_POINTS points (and a header line) are read; the first
    point beyond is refused at its line. A point every 2.5 m on a circle."""
    xy = np.stack(
        [np.cos(np.arange(n) * 2 * np.pi / n), np.sin(np.arange(n) * 2 * np.pi / n)], axis=1
    ) * (1.25 * n / np.pi)
    lines = [f"{x!r},{y!r}" for x, y in xy.tolist()]
    for at in sorted(comments, reverse=True):  # comment lines do not count
        lines.insert(min(at, len(lines)), "# a comment")
    if header:
        lines.insert(0, "x_m,y_m")
    points = [k for k, line in enumerate(lines, start=1) if not line.startswith(("#", "x"))]
    with (
        tempfile.TemporaryDirectory(prefix="diffveh-prop-") as tmp,
        mock.patch.object(track_io, "MAX_POINTS", limit),
    ):
        path = Path(tmp) / "t.csv"
        path.write_text("\n".join(lines) + "\n")
        if n <= limit:
            assert len(track_io.read_track_csv(path).xy) == n
            return
        with pytest.raises(track_io.TrackFileError) as err:
            track_io.read_track_csv(path)
        assert f"line {points[limit]}: more than {limit} points" in str(err.value)


# --------------------------------------------------------------------------------------------
# Inputs that broke the property (regression cases; each a minimal example of its kind)


def _toml(text: str) -> TomlSpec:
    return TomlSpec(base="blank", entries=(), junk=(text,), encoding="utf-8")


def _track_with(cell: str) -> TrackSpec:
    """A valid 400 m ellipse of 64 points whose 11th x coordinate is ``cell`` (one of
    :data:`BAD_COORDINATES`; an even index puts it in the x column)."""
    variant = BAD_COORDINATES.index(cell)
    assert variant % 2 == 0
    return TrackSpec(
        n=64,
        log10_extent=2.0,
        shape="ellipse",
        amplitudes=(),
        aspect=1.0,
        noise=0.0,
        offset_log10=None,
        seed=1,
        columns=4,
        widths="typical",
        header="comment",
        sep=",",
        fmt="repr",
        clockwise=False,
        corruptions=(("bad_coordinate", 10 / 64, variant),),
        bom=False,
        crlf=False,
        empty=False,
        length_m=400.0,
    )


HUGE = "1" + "0" * 309  # an integer beyond the largest float
DEEP = "[" * 600 + "]" * 600  # nested deeper than a recursive TOML parser goes
REGRESSIONS = {
    "vehicle-toml-huge-integer": Case(
        ("lap", "--track", MISSING_TRACK, "--vehicle", f"{DIR}/car.toml", "--json"),
        (("car.toml", _toml(f"mass_kg = {HUGE}")),),
    ),
    "vehicle-toml-deep-nesting": Case(
        ("lap", "--track", MISSING_TRACK, "--vehicle", f"{DIR}/car.toml", "--json"),
        (("car.toml", _toml(f"mass_kg = {DEEP}")),),
    ),
    "driver-toml-huge-integer": Case(
        ("lap", "--track", MISSING_TRACK, f"--driver={DIR}/driver.toml", "--json"),
        (("driver.toml", _toml(f"kp_rad_m = {HUGE}")),),
    ),
    "sweep-range-overflow": Case(
        ("sweep", "--track", MISSING_TRACK, "--param=roll_front_share=1e308:-1e308:3", "--json"),
    ),
    "lap-dt-smallest-normal": Case(  # the step count overflowed (found by the fast profile)
        ("lap", "--track", f"{DIR}/ring.csv", "--dt=2.2250738585072014e-308", "--dry-run"),
        (("ring.csv", Ring()),),
    ),
    "track-coordinate-1e300": Case(
        ("lap", "--track", f"{DIR}/track.csv", "--dry-run", "--json"),
        (("track.csv", _track_with("1e300")),),
    ),
}


@pytest.mark.parametrize("case", list(REGRESSIONS.values()), ids=list(REGRESSIONS))
def test_inputs_that_broke_the_property(case: Case):
    case.run()


# --------------------------------------------------------------------------------------------
# The checker itself can fail


def _good(argv):
    print(json.dumps({"ok": 1.5}))
    return 0


def _raises(argv):
    raise RuntimeError("boom")


def _nan_json(argv):
    print(json.dumps({"lap_time_s": float("nan")}))
    return 0


def _two_error_lines(argv):
    import sys

    print("usage: diffveh lap ...\ndiffveh lap: error: bad", file=sys.stderr)
    return 2


def _argparse_exit(argv):
    import argparse

    parser = argparse.ArgumentParser(prog="diffveh")
    parser.add_argument("--dt", type=float)
    parser.parse_args(argv)
    return 0


def _warns_then_fails(argv):
    import sys

    warnings.warn("invalid value encountered in multiply", RuntimeWarning, stacklevel=1)
    print("diffveh: error: bad value", file=sys.stderr)
    return 2


def _deprecation_then_fails(argv):
    import sys

    warnings.warn("old", DeprecationWarning, stacklevel=1)  # not shown by default
    print("diffveh: error: bad value", file=sys.stderr)
    return 2


def _status_1(argv):
    return 1


def _touches_input(argv):
    Path("in.csv").write_text("changed\n")
    return 0


def _deletes_input(argv):
    Path("in.csv").unlink()
    return 2


def _writes_new_file(argv):
    Path("new.png").write_bytes(b"new")
    print("[]")
    return 0


@pytest.mark.parametrize(
    "entry, error, match",
    [
        (_raises, RuntimeError, "boom"),
        (_nan_json, PropertyViolation, "not strict JSON"),
        (_two_error_lines, PropertyViolation, "2 stderr lines"),
        (_argparse_exit, PropertyViolation, "stderr lines"),
        (_status_1, PropertyViolation, "exit status 1"),
        (_warns_then_fails, PropertyViolation, "1 warning"),
        (_touches_input, PropertyViolation, "modified the existing file in.csv"),
        (_deletes_input, PropertyViolation, "deleted the existing file in.csv"),
    ],
)
def test_checker_detects_violations(tmp_path, entry, error, match):
    (tmp_path / "in.csv").write_text("1,2\n")
    with pytest.raises(error, match=match):
        check_cli(["lap", "--json", "--dt=x"], tmp_path, entry=entry)


def test_checker_accepts_conforming_calls(tmp_path):
    (tmp_path / "in.csv").write_text("1,2\n")
    assert check_cli(["lap", "--json"], tmp_path, entry=_good)[0] == 0
    assert check_cli(["tracks", "--json"], tmp_path, entry=_writes_new_file)[0] == 0
    assert check_cli(["lap"], tmp_path, entry=_deprecation_then_fails)[0] == 2
    assert (tmp_path / "in.csv").read_text() == "1,2\n"
