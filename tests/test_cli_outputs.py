"""Output paths and numeric flags of steady-state, envelope, qss, manoeuvre, the distributed
sweep's own options and the benchmark scripts: refused at once (exit status 2, one error line
naming the flag), before any computation; strict JSON; nothing computed lost when a write fails.

The computations are replaced by functions that fail the test if called (or by synthetic
results), so these tests run in seconds.
"""

from __future__ import annotations

import importlib.util
import json
import math
import types
from pathlib import Path

import numpy as np
import pytest

from diffveh.cli import app as cli
from diffveh.cli import distributed
from diffveh.io import output
from diffveh.sim import manoeuvres, steady_state
from optimise import results as rio

ROOT = Path(__file__).resolve().parents[1]


def _strict(name):
    raise ValueError(f"non-strict JSON constant {name}")


def _must_not_run(*args, **kwargs):
    raise AssertionError("the computation ran although the command line was refused")


@pytest.fixture
def no_compute(monkeypatch):
    """Every heavy computation of these commands fails the test if it is reached."""
    from diffveh.io import track_io
    from diffveh.model import envelope

    monkeypatch.setattr(steady_state, "constant_radius_test", _must_not_run)
    monkeypatch.setattr(envelope, "cached_envelope", _must_not_run)
    monkeypatch.setattr(track_io, "load_track", _must_not_run)
    for name in ("step_steer", "sine_steer", "brake_stop"):
        monkeypatch.setattr(manoeuvres, name, _must_not_run)


def _one_error_line(err: str, prefix: str = "diffveh: error: ") -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith(prefix) and "Traceback" not in err
    return lines[0]


def _refused(capsys, argv, flag):
    code = cli.main(argv)
    out = capsys.readouterr()
    assert code == 2
    line = _one_error_line(out.err)
    assert flag in line
    assert out.out == ""
    return line


def _path_cases(tmp_path):
    """(path, what the message says) for output files that cannot be written."""
    folder = tmp_path / "figure.png"
    folder.mkdir()
    return [
        ("/proc/diffveh-x.png", "/proc"),  # exists, but no file can be created there
        (str(tmp_path / "no_such_folder" / "x.png"), "does not exist"),
        (str(folder), "is a folder"),  # an existing folder where a file is meant
    ]


# ----------------------------------------------------------------------- output paths: fast
@pytest.mark.parametrize("case", range(3))
@pytest.mark.parametrize(
    "command",
    [
        ["steady-state"],
        ["envelope"],
        ["qss", "--track", "windsor_f463"],
        ["manoeuvre", "step-steer"],
        ["manoeuvre", "sine-steer"],
        ["manoeuvre", "brake"],
    ],
)
def test_unwritable_plot_is_refused_before_any_computation(
    capsys, tmp_path, no_compute, command, case
):
    path, what = _path_cases(tmp_path)[case]
    line = _refused(capsys, [*command, "--json", "--plot", path], "--plot")
    assert path in line and what in line


# ------------------------------------------------------------------------- steady-state flags
@pytest.mark.parametrize(
    "argv, flag, shown",
    [
        (["--radius", "1e9"], "--radius", "[10, 1000] m"),  # the case: was run, NaN
        (["--radius", "5000"], "--radius", "[10, 1000] m"),
        (["--radius", "inf"], "--radius", "[10, 1000] m"),
        (["--speed-rate", "0.001"], "--speed-rate", "[0.01, 2] m/s^2"),
        # 4600 s of simulated ramp (hours of computing)
        (["--radius", "1000", "--speed-rate", "0.02"], "--speed-rate", "at most 3600 s"),
    ],
)
def test_steady_state_numbers_out_of_range_are_refused(capsys, no_compute, argv, flag, shown):
    line = _refused(capsys, ["steady-state", *argv, "--json"], flag)
    assert shown in line
    assert argv[1] in line or str(float(argv[1])) in line  # the value given


def test_steady_state_config_refuses_non_finite_settings():
    for kwargs in (
        {"ay_end_mps2": math.inf},
        {"speed_rate_mps2": math.inf},
        {"dt_s": math.nan},
        {"settle_s": -1.0},
        {"method": "midpoint"},
        {"record_every": 0},
        {"fit_range_mps2": (2.0, 0.5)},
        {"fail_offset_m": math.inf},
    ):
        name = next(iter(kwargs))
        with pytest.raises(ValueError, match=name):
            steady_state.SteadyStateConfig(**kwargs)


def _short_circle_run(n: int = 20) -> steady_state.CircleRun:
    """A run held on the circle whose samples are all above the 0.5..2 m/s^2 fit range: the
    low-a_y figures (fits of fewer than 3 points) are NaN, as in a run that left the circle
    early."""
    t = np.linspace(5.0, 6.0, n)
    ay = np.linspace(2.5, 3.0, n)
    return steady_state.CircleRun(
        t=t,
        speed=np.sqrt(ay * 100.0),
        ay=ay,
        steer=0.026 + 0.002 * ay,
        offset=np.zeros(n),
        beta=np.zeros(n),
        roll=0.01 * ay,
        yaw_rate=np.sqrt(ay / 100.0),
        fz=np.full((n, 4), 3500.0),
        utilisation=np.full((n, 4), 0.3),
        heave=np.zeros(n),
        valid=np.ones(n, bool),
    )


def test_steady_state_json_is_strict_with_undetermined_figures(capsys, monkeypatch):
    monkeypatch.setattr(steady_state, "constant_radius_test", lambda p, cfg: _short_circle_run())
    code = cli.main(["steady-state", "--json"])
    out = capsys.readouterr().out
    assert code == 0
    data = json.loads(out, parse_constant=_strict)  # no bare NaN / Infinity tokens
    # the fit over 0.5..2 m/s^2 had no samples: null, and listed as such
    assert data["understeer_gradient_deg_per_g"] is None
    assert data["null_values"]["understeer_gradient_deg_per_g"] == "nan"
    assert data["null_values"]["roll_gradient_deg_per_g"] == "nan"
    # the figures that exist are numbers: the largest a_y of the samples
    assert data["max_lateral_acceleration_mps2"] == pytest.approx(3.0)


def _failing_save(fig, path, **kwargs):
    raise OSError(f"{path}: cannot write it (No space left on device)")


def _results_then_error(capsys, code):
    out = capsys.readouterr()
    assert code == 2
    lines = [line for line in out.err.splitlines() if line.startswith("diffveh: error:")]
    assert len(lines) == 1 and "--plot" in lines[0] and "No space left" in lines[0]
    assert out.err.rstrip().splitlines()[-1] == lines[0] and "Traceback" not in out.err
    return json.loads(out.out, parse_constant=_strict)


def test_steady_state_prints_its_results_when_the_figure_cannot_be_written(
    capsys, monkeypatch, tmp_path
):
    from diffveh.plot import steady as plot_steady

    monkeypatch.setattr(steady_state, "constant_radius_test", lambda p, cfg: _short_circle_run())
    monkeypatch.setattr(plot_steady, "handling_figure", lambda summary, name: object())
    monkeypatch.setattr(output, "save_figure", _failing_save)
    code = cli.main(["steady-state", "--json", "--plot", str(tmp_path / "h.png")])
    data = _results_then_error(capsys, code)
    assert data["max_lateral_acceleration_mps2"] == pytest.approx(3.0)
    assert "No space left" in data["plot_error"] and "plot" not in data


# --------------------------------------------------------------------------- envelope / qss
def _fake_envelope(args):
    speeds = np.array([5.0, 20.0, 40.0])
    return None, types.SimpleNamespace(
        speeds=speeds,
        max_lateral=np.array([9.0, 9.5, np.nan]),  # a grid speed the car cannot hold
        max_drive=np.array([[4.0, 2.0], [3.0, 1.5], [1.0, 0.5]]),
        max_brake=np.array([[10.0, 5.0], [10.5, 5.0], [11.0, 5.5]]),
        fractions=np.array([0.0, 0.9]),
    )


def test_envelope_json_lists_its_non_finite_values(capsys, monkeypatch):
    from diffveh.cli import envelope as cli_envelope

    monkeypatch.setattr(cli_envelope, "_envelope", _fake_envelope)
    code = cli.main(["envelope", "--json"])
    assert code == 0
    data = json.loads(capsys.readouterr().out, parse_constant=_strict)
    assert data["max_lateral_mps2"] == [9.0, 9.5, None]
    assert data["null_values"] == {"max_lateral_mps2[2]": "nan"}


def test_envelope_prints_its_results_when_the_figure_cannot_be_written(
    capsys, monkeypatch, tmp_path
):
    from diffveh.cli import envelope as cli_envelope
    from diffveh.plot import envelope as plot_envelope

    monkeypatch.setattr(cli_envelope, "_envelope", _fake_envelope)
    monkeypatch.setattr(plot_envelope, "envelope_figure", lambda env, title: object())
    monkeypatch.setattr(output, "save_figure", _failing_save)
    code = cli.main(["envelope", "--json", "--plot", str(tmp_path / "ggv.png")])
    data = _results_then_error(capsys, code)
    assert data["max_brake_mps2"] == [10.0, 10.5, 11.0]


# ------------------------------------------------------------------------------- manoeuvre
@pytest.mark.parametrize(
    "argv, flag, shown",
    [
        (["step-steer", "--speed", "0.001"], "--speed", "[1, 100] m/s"),
        (["brake", "--dt", "1e-9"], "--dt", "[1e-05, 0.01] s"),
        (["sine-steer", "--frequency-hz", "1e-6"], "--frequency-hz", "[0.05, 5] Hz"),
        (["brake", "--pedal=-0.001"], "--pedal", "[-1, -0.05]"),  # a 40-minute stop
        (["step-steer", "--duration", "1"], "--duration", "[2.6, 600] s"),
        # 6e6 steps over the 60 s of three 0.05 Hz periods
        (["sine-steer", "--frequency-hz", "0.05", "--dt", "1e-5"], "--dt", "at most 2e+06"),
    ],
)
def test_manoeuvre_numbers_out_of_range_are_refused(capsys, no_compute, argv, flag, shown):
    line = _refused(capsys, ["manoeuvre", *argv, "--json"], flag)
    assert shown in line


def _fake_manoeuvre(params, speed, *args, **kwargs):
    summary = {
        "speed_mps": speed,
        "method": kwargs.get("method"),
        "dt_s": kwargs.get("dt"),
        "stopping_distance_m": 31.5,
        "mfdd_mps2": math.nan,  # undefined: the car never reached the 80 % / 10 % speeds
        "time_to_rest_s": math.inf,
    }
    return types.SimpleNamespace(summary=lambda: dict(summary))


def test_manoeuvre_json_is_strict_with_non_finite_figures(capsys, monkeypatch):
    monkeypatch.setattr(manoeuvres, "brake_stop", _fake_manoeuvre)
    code = cli.main(["manoeuvre", "brake", "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    data = json.loads(out.out, parse_constant=_strict)
    assert data["manoeuvre"] == "brake" and data["stopping_distance_m"] == 31.5
    assert data["mfdd_mps2"] is None and data["time_to_rest_s"] is None
    assert data["null_values"] == {"mfdd_mps2": "nan", "time_to_rest_s": "inf"}


def test_manoeuvre_prints_its_results_when_the_figure_cannot_be_written(
    capsys, monkeypatch, tmp_path
):
    from diffveh.plot import manoeuvre as plot_manoeuvre

    monkeypatch.setattr(manoeuvres, "brake_stop", _fake_manoeuvre)
    monkeypatch.setattr(plot_manoeuvre, "manoeuvre_figure", lambda res, title, r: object())
    monkeypatch.setattr(output, "save_figure", _failing_save)
    code = cli.main(["manoeuvre", "brake", "--json", "--plot", str(tmp_path / "b.png")])
    data = _results_then_error(capsys, code)
    assert data["stopping_distance_m"] == 31.5


# ------------------------------------------------------------------------ distributed sweep
@pytest.mark.parametrize(
    "argv, flag",
    [
        (["--num-processes", "0"], "--num-processes 0"),
        (["--num-processes", "2", "--process-id", "-1"], "--process-id -1"),
        (["--num-processes", "2", "--process-id", "2"], "--process-id 2: expected 0..1"),
        (["--local-device-ids", "0,0"], "--local-device-ids"),
        (["--local-device-ids", "-1"], "--local-device-ids"),
    ],
)
def test_distributed_settings_are_refused_before_joining(capsys, monkeypatch, argv, flag):
    monkeypatch.setattr(distributed, "initialize", _must_not_run)
    code = distributed.main([*argv, "--track", "windsor_f463"])
    out = capsys.readouterr()
    assert code == 2 and out.out == ""
    assert flag in _one_error_line(out.err)


# -------------------------------------------------------------------- optimiser checkpoint
def test_checkpoint_is_strict_json(tmp_path):
    res = {"format": rio.FORMAT, "history": [{"step": 0, "cost": math.nan}], "best": None}
    path = rio.write_checkpoint(tmp_path, res)
    data = json.loads(path.read_text(), parse_constant=_strict)
    assert data["history"][0]["cost"] is None
    assert data["null_values"] == {"history[0].cost": "nan"}
    assert res["history"][0]["cost"] != res["history"][0]["cost"]  # the caller's dict kept


# ------------------------------------------------------------------------------ scripts
def _script(name: str):
    spec = importlib.util.spec_from_file_location(f"_script_{name}", ROOT / "scripts" / name)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def bench():
    return _script("bench.py")


@pytest.fixture(scope="module")
def fd_check():
    return _script("fd_check.py")


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["--json", "/proc/diffveh-bench.json"], "--json"),
        (["--json", "no_such_folder/b.json"], "--json"),
        (["--json", "b.txt"], "--json"),
        (["--batches", "0,8"], "--batches"),
        (["--baseline-s", "inf"], "--baseline-s"),
        (["--sections", "lap,gpu"], "--sections"),
    ],
)
def test_bench_refuses_bad_flags_before_running(capsys, monkeypatch, tmp_path, bench, argv, flag):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(bench, "_child", _must_not_run)
    assert bench.main(argv) == 2
    out = capsys.readouterr()
    assert out.out == "" and flag in _one_error_line(out.err, "bench: error: ")


def test_bench_child_rows_are_strict_and_nan_comes_back(bench):
    line = bench._child_line({"section": "lap", "flops_per_step": math.nan, "steps": 3})
    json.loads(line, parse_constant=_strict)
    (row,) = bench._rows_from_child(line)
    assert math.isnan(row["flops_per_step"]) and row["steps"] == 3


def test_bench_prints_its_rows_when_the_file_cannot_be_written(
    capsys, monkeypatch, tmp_path, bench
):
    row = {
        "section": "grad",
        "mode": "objective",
        "compile_s": 1.0,
        "run_s": 0.5,
        "objective_s": 0.5,
        "over_objective": 1.0,
        "peak_rss_mb": 300.0,
    }
    monkeypatch.setattr(bench, "_child", lambda *a, **k: [dict(row)])

    def failing(path, obj, **kwargs):
        raise OSError(f"{path}: cannot write it (Read-only file system)")

    monkeypatch.setattr(bench, "write_new_json", failing)
    code = bench.main(["--sections", "grad", "--json", str(tmp_path / "b.json")])
    out = capsys.readouterr()
    assert code == 1
    assert "Read-only" in _one_error_line(out.err, "bench: error: --json")
    rows = json.loads(out.out[out.out.index('{\n  "rows"') :], parse_constant=_strict)["rows"]
    assert [r["mode"] for r in rows] == ["objective"] * 3  # objective, forward, reverse


@pytest.mark.parametrize(
    "argv, flag",
    [
        (["--steps", "0"], "--steps"),
        (["--steps", "1e-2,nan"], "--steps"),
        (["--skill", "inf"], "--skill"),
        (["--json", "/nonexistent-diffveh-folder/fd.json"], "--json"),
        (["--vehicle", "lorry"], "lorry"),
    ],
)
def test_fd_check_refuses_bad_flags_before_the_first_lap(capsys, monkeypatch, fd_check, argv, flag):
    monkeypatch.setattr(fd_check, "fd_table", _must_not_run)
    assert fd_check.main(argv) == 2
    out = capsys.readouterr()
    assert out.out == "" and flag in _one_error_line(out.err, "fd_check: error: ")
