"""Bad track and TOML input: each is one clear error naming the file and the field.

Tracks in the wrong unit (degrees, kilometres, millimetres, absurd sizes), bad pre-processing
settings, byte-order marks, non-UTF-8 and binary files, folders given as files.
"""

import math

import numpy as np
import pytest

import diffveh
from diffveh import cli
from diffveh.driving import centreline
from diffveh.driving import track as T
from diffveh.io import driver_io, params_io, track_io

# ------------------------------------------------------------------ helpers


def _write_xy(path, xy, header="# x_m,y_m"):
    rows = [header] if header else []
    rows += [f"{x:.9g},{y:.9g}" for x, y in np.asarray(xy)]
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.fixture(scope="module")
def silverstone_xy():
    return track_io.read_track_csv(track_io.resolve_track("Silverstone")).xy


def _rejected(path, *patterns):
    """The error of loading ``path``: one line, naming the file, its columns and ``patterns``."""
    with pytest.raises(track_io.TrackFileError) as err:
        track_io.load_track(str(path))
    message = str(err.value)
    assert len(message.splitlines()) == 1
    assert str(path) in message and "x_m, y_m" in message, message
    for pattern in patterns:
        assert pattern in message, message
    return message


# ------------------------------------------------------------------ units


def test_track_in_degrees_is_rejected_as_degrees(tmp_path, silverstone_xy):
    """Silverstone as longitude/latitude near 52 N: 0.07 'long', suggest degrees."""
    xy = silverstone_xy
    lonlat = np.stack([xy[:, 0] / (111_320.0 * 0.616) - 1.02, xy[:, 1] / 111_320.0 + 52.07], 1)
    msg = _rejected(_write_xy(tmp_path / "deg.csv", lonlat), "looks like degrees (lat/lon)")
    assert "kilometres" not in msg and "expected metres" in msg
    assert "centreline is 0.06" in msg  # the length found is reported


def test_track_in_kilometres_is_rejected_as_kilometres(tmp_path, silverstone_xy):
    msg = _rejected(
        _write_xy(tmp_path / "km.csv", silverstone_xy / 1000.0), "looks like kilometres"
    )
    assert "degrees" not in msg
    assert "centreline is 5.887 long" in msg and "100 m to 100000 m" in msg


def test_track_in_millimetres_is_rejected_as_millimetres(tmp_path, silverstone_xy):
    msg = _rejected(
        _write_xy(tmp_path / "mm.csv", silverstone_xy * 1000.0), "looks like millimetres"
    )
    assert "5.887e+06 long" in msg


def test_degrees_that_also_fit_kilometres_say_both(tmp_path):
    """A 14 km ring in degrees (radius 0.02 deg, 14 m points) is also a 126 m ring in km."""
    lonlat = centreline.circle_points(0.02, 1000) + np.array([-1.0, 52.0])
    _rejected(
        _write_xy(tmp_path / "ring.csv", lonlat), "looks like degrees (lat/lon) or kilometres"
    )


def test_huge_circle_is_rejected_before_processing(tmp_path):
    """A 1e7 m radius ring (6.3e7 m) used to run out of memory in the resampling."""
    path = _write_xy(tmp_path / "huge.csv", centreline.circle_points(1e7, 400))
    msg = _rejected(path, "6.283e+07 long")
    assert "looks like" not in msg  # no unit makes it a road circuit


def test_process_rejects_a_track_in_kilometres():
    """Direct processing used to return a zero-length track: the 15 m filter erased it."""
    xy = centreline.circle_points(0.8, 1000)  # a 5 km ring in km
    with pytest.raises(ValueError, match=r"track centreline: .*looks like kilometres"):
        centreline.process(xy, np.full(1000, 4.0), np.full(1000, 4.0), correct_widths=False)


def test_every_shipped_track_and_small_test_tracks_pass_the_checks(tmp_path):
    for name, path in track_io.shipped_tracks().items():
        raw = track_io.read_track_csv(path)
        centreline.check_geometry(raw.xy, name)  # no error
    # the small rings and stadiums of the tests, as files, load and keep their length
    for label, xy in [
        ("ring20", centreline.circle_points(20.0, 42)),
        ("ring50", centreline.circle_points(50.0, 100)),
        ("ring30", centreline.circle_points(30.0, 38)),
        ("stadium", centreline.stadium_points(60.0, 30.0)),
    ]:
        trk, _ = track_io.load_track(str(_write_xy(tmp_path / f"{label}.csv", xy)))
        assert float(trk.length) == pytest.approx(centreline.polygon_length(xy), rel=0.01)


def test_three_metre_hairpin_is_accepted(tmp_path):
    """A 3 m radius hairpin is a legal track (the simulator reports the car off it)."""
    xy = centreline.stadium_points(100.0, 3.0, spacing_m=1.0)
    trk, raw = track_io.load_track(str(_write_xy(tmp_path / "hairpin3.csv", xy)))
    assert len(raw.xy) == len(xy)
    # the smoothed hairpin is wider than 3 m but still a hairpin (radius < 5 m)
    assert 1 / 5.0 < float(np.abs(np.asarray(trk.curvature)).max()) < 1 / 1.0


# ------------------------------------------------------------------ TrackConfig


@pytest.mark.parametrize(
    "field, value, flag",
    [
        ("ds_m", 0.0, "--ds"),
        ("ds_m", -1.0, "--ds"),
        ("ds_m", math.nan, "--ds"),
        ("ds_m", math.inf, "--ds"),
        ("ds_m", 50.0, "--ds"),
        ("ds_m", "1", "--ds"),
        ("smoothing_wavelength_m", -1.0, "--smoothing-wavelength"),
        ("smoothing_wavelength_m", math.nan, "--smoothing-wavelength"),
        ("smoothing_wavelength_m", math.inf, "--smoothing-wavelength"),
        ("oversample", 0, "oversample"),
        ("oversample", 2.5, "oversample"),
        ("projection_iterations", -1, "projection_iterations"),
    ],
)
def test_bad_track_config_names_the_field(field, value, flag):
    with pytest.raises(ValueError) as err:
        T.TrackConfig(**{field: value})
    message = str(err.value)
    assert f"TrackConfig.{field}" in message and flag in message and repr(value) in message


def test_track_config_accepts_its_range():
    for cfg in (
        T.TrackConfig(),
        T.TrackConfig(ds_m=0.05, smoothing_wavelength_m=0.0),
        T.TrackConfig(ds_m=10, smoothing_wavelength_m=40.0, oversample=1),
        T.TrackConfig(ds_m=np.float64(2.0), projection_iterations=0),
    ):
        assert cfg == T.TrackConfig(**vars(cfg))


def test_cut_off_longer_than_half_the_track_is_rejected(tmp_path):
    path = _write_xy(tmp_path / "ring.csv", centreline.circle_points(24.0, 50))  # 151 m
    with pytest.raises(track_io.TrackFileError) as err:
        track_io.load_track(str(path), T.TrackConfig(smoothing_wavelength_m=100.0))
    message = str(err.value)
    assert str(path) in message and "smoothing_wavelength_m (--smoothing-wavelength)" in message
    assert "half the track's length 150.7 m" in message
    # the default 15 m cut-off keeps the ring's radius
    trk, _ = track_io.load_track(str(path))
    assert float(np.mean(trk.curvature)) * 24.0 == pytest.approx(1.0, rel=0.01)


@pytest.mark.parametrize("ds", ["0", "-1"])
def test_cli_bad_ds_is_one_line(capsys, tmp_path, ds):
    code = cli.main(["track-plot", "Monza", "--ds", ds, "--out", str(tmp_path / "t.png")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("diffveh: error:") and "--ds" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "t.png").exists()


# ------------------------------------------------------------------ encodings and file kinds


@pytest.mark.parametrize("header", [True, False])
def test_byte_order_mark_does_not_lose_a_point(tmp_path, header):
    xy = centreline.circle_points(60.0, 40)
    text = ("x_m,y_m\n" if header else "") + "\n".join(f"{x:.4f},{y:.4f}" for x, y in xy) + "\n"
    plain = tmp_path / "plain.csv"
    plain.write_text(text, encoding="utf-8")
    bom = tmp_path / "bom.csv"
    bom.write_text(text, encoding="utf-8-sig")
    assert bom.read_bytes()[:3] == b"\xef\xbb\xbf"
    a, b = track_io.read_track_csv(plain), track_io.read_track_csv(bom)
    assert len(a.xy) == len(b.xy) == 40
    np.testing.assert_array_equal(a.xy, b.xy)
    assert centreline.polygon_length(b.xy) == pytest.approx(centreline.polygon_length(xy), rel=1e-6)


def test_binary_and_non_utf8_track_files_are_named(tmp_path):
    png = tmp_path / "plot.csv"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)))
    with pytest.raises(track_io.TrackFileError, match="not UTF-8 text") as err:
        diffveh.load_track(str(png))
    assert str(png) in str(err.value)
    nul = tmp_path / "nul.csv"
    nul.write_bytes(b"1,2\x00\x00\x00\n" * 30)
    with pytest.raises(track_io.TrackFileError, match="binary file") as err:
        track_io.read_track_csv(nul)
    assert str(nul) in str(err.value)


def test_folder_given_as_track_is_named(tmp_path):
    folder = tmp_path / "tracks.csv"
    folder.mkdir()
    for call in (track_io.resolve_track, track_io.read_track_csv, track_io.load_track):
        with pytest.raises(track_io.TrackFileError, match="is a folder") as err:
            call(str(folder))
        assert str(folder) in str(err.value)


@pytest.mark.parametrize("cell", ["inf", "-inf"])
def test_infinite_coordinate_rejected(tmp_path, cell):
    rows = [f"{x:.4f},{y:.4f}" for x, y in centreline.circle_points(60.0, 40)]
    rows[4] = f"{cell},1.0"
    path = tmp_path / "t.csv"
    path.write_text("\n".join(rows))
    with pytest.raises(track_io.TrackFileError, match=r"line 5, column 1.*not a finite"):
        track_io.read_track_csv(path)


def test_header_only_track_rejected(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("x_m,y_m,w_tr_right_m,w_tr_left_m\n")
    with pytest.raises(track_io.TrackFileError, match="only a header line") as err:
        track_io.read_track_csv(path)
    assert str(path) in str(err.value)


# ------------------------------------------------------------------ TOML files


@pytest.fixture(scope="module")
def car():
    return diffveh.get_preset("default")


def _load_vehicle(path, car):
    return params_io.load_vehicle_toml(path)


def _load_driver(path, car):
    return driver_io.load_driver_toml(path, car)


LOADERS = [
    pytest.param(_load_vehicle, "mass_kg = 1200.0", id="vehicle"),
    pytest.param(_load_driver, "reaction_delay_s = 0.1", id="driver"),
]


@pytest.mark.parametrize("load, good", LOADERS)
def test_non_utf8_toml_is_named(tmp_path, car, load, good):
    path = tmp_path / "latin1.toml"
    path.write_bytes(f"# r\xe9glage\n{good}\n".encode("latin-1"))
    with pytest.raises(ValueError) as err:
        load(path, car)
    message = str(err.value)
    assert str(path) in message and "not UTF-8 text" in message, message


@pytest.mark.parametrize("load, good", LOADERS)
def test_toml_with_byte_order_mark_is_read(tmp_path, car, load, good):
    path = tmp_path / "bom.toml"
    path.write_text(good + "\n", encoding="utf-8-sig")
    load(path, car)  # no error: the mark is not TOML syntax


@pytest.mark.parametrize("load, good", LOADERS)
def test_folder_given_as_toml_is_named(tmp_path, car, load, good):
    folder = tmp_path / "settings.toml"
    folder.mkdir()
    with pytest.raises(ValueError, match="is a folder") as err:
        load(folder, car)
    assert str(folder) in str(err.value)


@pytest.mark.parametrize(
    "text, match",
    [
        ("reaction_delay_s = = 0.1\n", "not valid TOML"),
        ("reaction_delay_s = inf\n", "'reaction_delay_s'"),
        ("reaction_delay_s = -inf\n", "'reaction_delay_s'"),
        ("[internal_model]\nmass = nan\n", "'internal_model.mass'"),
    ],
)
def test_driver_toml_syntax_and_non_finite_named(tmp_path, car, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as err:
        driver_io.load_driver_toml(path, car)
    assert str(path) in str(err.value)


def test_a_line_driven_out_and_back_is_not_a_circuit(tmp_path):
    # found by the property suite: a straight out and back has no self-intersection that the
    # segment test sees, and passed as a track
    x = np.concatenate([np.linspace(0.0, 500.0, 101), np.linspace(497.5, 2.5, 100)])
    y = np.concatenate([np.zeros(101), np.full(100, 1e-9)])
    path = _write_xy(tmp_path / "line.csv", np.column_stack([x, y]))
    with pytest.raises(ValueError, match="encloses almost no area"):
        track_io.load_track(path)


@pytest.mark.parametrize("width", ["1e300", "0.01", "250"])
def test_implausible_track_widths_are_refused(tmp_path, width):
    xy = centreline.circle_points(80.0, 60)
    rows = ["x_m,y_m,w_tr_right_m,w_tr_left_m"]
    rows += [f"{x},{y},{width if i == 7 else 4.0},4.0" for i, (x, y) in enumerate(xy)]
    path = tmp_path / "wide.csv"
    path.write_text("\n".join(rows) + "\n")
    with pytest.raises(track_io.TrackFileError, match=r"line 9: track widths .* \[0.5, 100\] m"):
        track_io.read_track_csv(path)
