"""Command line: listings, plots, never overwriting, and one-line errors."""

import json
import subprocess
import sys

import pytest

from diffveh import cli
from diffveh.io import output


def run(capsys, *argv):
    code = cli.main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_tracks_json_lists_every_shipped_track(capsys):
    code, out, _ = run(capsys, "tracks", "--json")
    assert code == 0
    rows = json.loads(out)
    names = {r["name"] for r in rows}
    assert {"Monza", "Spa", "windsor_f463"} <= names
    for r in rows:
        assert {"name", "length_m", "n_points", "width_min_m", "width_max_m"} <= set(r)
        assert r["width_min_m"] <= r["width_max_m"]
    monza = next(r for r in rows if r["name"] == "Monza")
    assert monza["length_m"] == pytest.approx(5790.2, abs=0.1)
    assert monza["n_points"] == 1159


def test_tracks_table(capsys):
    code, out, _ = run(capsys, "tracks")
    assert code == 0 and "Monza" in out and "default width" in out


def test_track_plot_writes_new_files_and_never_overwrites(capsys, tmp_path):
    target = tmp_path / "monza.png"
    code, out, _ = run(capsys, "track-plot", "Monza", "--out", str(target))
    assert code == 0 and target.stat().st_size > 10_000
    first = target.read_bytes()
    code, out, _ = run(capsys, "track-plot", "Monza", "--out", str(target))
    assert code == 0
    assert target.read_bytes() == first  # untouched
    assert (tmp_path / "monza-1.png").is_file()
    assert "monza-1.png" in out


@pytest.mark.parametrize(
    "argv, match",
    [
        (["track-plot", "Nowhere", "--out", "x.png"], "not a shipped track"),
        (["track-plot", "missing.csv", "--out", "x.png"], "not found"),
        (["track-plot", "Monza", "--out", "x.txt"], "ending in .png"),
        (["track-plot", "Monza", "--out", "x.png", "--a-lat-max", "-3"], "--a-lat-max -3"),
    ],
)
def test_bad_input_gives_one_line_and_status_2(capsys, tmp_path, monkeypatch, argv, match):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert match in err and err.count("\n") == 1 and "Traceback" not in err


def test_bad_track_file_from_console_script_has_no_traceback(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2\n3,x\n")
    proc = subprocess.run(
        [sys.executable, "-m", "diffveh.cli", "track-plot", str(bad), "--out", "o.png"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and str(bad) in proc.stderr


def test_write_new_refuses_exact_overwrite(tmp_path):
    p = tmp_path / "a.json"
    output.write_new_json(p, {"a": 1}, exact=True)
    with pytest.raises(FileExistsError):
        output.write_new_json(p, {"a": 2}, exact=True)
    assert json.loads(p.read_text()) == {"a": 1}
    assert output.write_new_json(p, {"a": 3}) == tmp_path / "a-1.json"
    assert not [q for q in tmp_path.iterdir() if q.name.startswith(".")]  # no temp files left


def test_outputs_get_ordinary_permissions(tmp_path):
    import os
    import stat

    p = output.write_new_text(tmp_path / "a.txt", "x")
    mode = stat.S_IMODE(p.stat().st_mode)
    mask = os.umask(0)
    os.umask(mask)
    assert mode == 0o666 & ~mask
