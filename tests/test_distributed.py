"""Multi-process sweeps (``jax.distributed`` on CPU, gloo): two processes give the rows of one.

The slow test starts three CPU processes at once: ``diffveh sweep`` (one process, the
reference) and the two processes of ``scripts/distributed_sweep.py``, joined through a free
localhost port, each holding one CPU device of the two-device mesh. Every subprocess has a
timeout, so a hang (a process waiting for a peer) fails the test instead of blocking CI.
"""

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

from diffveh.cli import distributed
from diffveh.numerics import xla
from diffveh.sim import devices

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "distributed_sweep.py"
#: Three points on two devices: padded to four, two laps per process.
SWEEP = ["--track", "windsor_f463", "--param", "roll_front_share=0.4:0.6:3", "--json"]
TIMING = ("compile_s", "run_s")  # each process's own measurement
TIMEOUT_S = 600


def _env(**extra) -> dict:
    """This environment less any cluster / distributed settings, CPU only, plus ``extra``."""
    env = {
        k: v
        for k, v in os.environ.items()
        if not k.startswith(("JAX_", "SLURM_", "OMPI_", "PMI_")) and k != "XLA_FLAGS"
    }
    env.update(JAX_PLATFORMS="cpu", XLA_FLAGS=xla.FLAG, PYTHONPATH=str(ROOT), **extra)
    return env


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _run_all(commands: list[tuple[list[str], dict]], cwd: Path) -> list[tuple[int, str, str]]:
    """Start every command at once; (returncode, stdout, stderr) of each, or fail on timeout."""
    procs = [
        subprocess.Popen(
            cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        for cmd, env in commands
    ]
    out = []
    try:
        for p in procs:
            so, se = p.communicate(timeout=TIMEOUT_S)
            out.append((p.returncode, so, se))
    except subprocess.TimeoutExpired:
        for p in procs:
            p.kill()
        for p in procs:
            p.communicate()
        pytest.fail(f"a sweep process did not finish within {TIMEOUT_S} s (hang?)")
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    return out


@pytest.mark.slow
def test_two_processes_give_the_rows_of_one(tmp_path):
    port = _free_port()
    py = sys.executable
    plot = str(tmp_path / "sweep.png")  # both ask for it; only process 0 may write it
    # one process on one device (the sweep command would otherwise take one per core)
    one_device = {**_env(), "XLA_FLAGS": f"{xla.FLAG} --xla_force_host_platform_device_count=1"}
    reference = ([py, "-m", "diffveh.cli", "sweep", *SWEEP], one_device)
    # process 0 takes its settings from flags, process 1 from the environment
    p0 = (
        [
            py,
            str(SCRIPT),
            "--coordinator",
            f"127.0.0.1:{port}",
            "--num-processes",
            "2",
            "--process-id",
            "0",
            "--print-from",
            "all",
            *SWEEP,
            "--plot",
            plot,
        ],
        _env(),
    )
    p1 = (
        [py, str(SCRIPT), "--print-from", "all", *SWEEP, "--plot", plot],
        _env(
            JAX_COORDINATOR_ADDRESS=f"127.0.0.1:{port}",
            JAX_NUM_PROCESSES="2",
            JAX_PROCESS_ID="1",
        ),
    )
    results = _run_all([reference, p0, p1], cwd=tmp_path)
    for rc, _, err in results:
        assert rc == 0, err[-3000:]
    rows = []
    for _, so, err in results:
        try:
            rows.append(json.loads(so))
        except json.JSONDecodeError:
            pytest.fail(f"stdout is not the JSON rows:\n{so[:2000]}\nstderr:\n{err[-2000:]}")
    one, *two = rows
    for k, (_, _, err) in enumerate(results[1:]):
        assert f"process {k} of 2, 1 local device(s) of 2" in err
        assert "on 2 device(s)" in err
    assert "on 1 device(s)" in results[0][2]

    def strip(rows):
        return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]

    assert len(one) == 3 and [r["index"] for r in two[0]] == [0, 1, 2]
    # every process has every row, as one process. The rows are rounded (4-5 digits) from the
    # sweep's float32 results, which agree with one process's to float32 rounding, not bit
    # for bit (docs/distributed.md): a printed value may differ by one unit of its last digit
    # (seen: max_tyre_utilisation 0.84034 against 0.84035)
    assert strip(two[0]) == strip(two[1])  # the two processes gathered the same rows
    for got, want in zip(strip(two[0]), strip(one), strict=True):
        _same_row(got, want)
    assert all(r["completed"] for r in one)  # real laps: lap times to compare
    assert len({r["lap_time_s"] for r in one}) > 1 or len({r["rms_offset_m"] for r in one}) > 1
    assert Path(plot).is_file()  # written once (a second writer would fail: never overwritten)


# ---------------------------------------------------------------------------- fast checks
def _last_digit(x: float) -> float:
    """One unit of the last digit of ``x`` as printed (``repr``), e.g. 1e-5 for 0.84034."""
    text = repr(x)
    if "e" in text or "." not in text:
        return abs(x) * 1e-15
    return 10.0 ** -len(text.split(".")[1])


def _same_row(got: dict, want: dict):
    """Equal keys and values, floats within one unit of their last printed digit."""
    assert got.keys() == want.keys()
    for k, a in got.items():
        b = want[k]
        if isinstance(a, float) and isinstance(b, float):
            assert abs(a - b) <= 1.01 * max(_last_digit(a), _last_digit(b)), (k, a, b)
        else:
            assert a == b, (k, a, b)


def test_printed_rows_compare_to_their_last_digit():
    _same_row({"a": 0.84034, "n": 2, "s": "x"}, {"a": 0.84035, "n": 2, "s": "x"})
    with pytest.raises(AssertionError):
        _same_row({"a": 0.84034}, {"a": 0.84036})
    with pytest.raises(AssertionError):
        _same_row({"a": 124.5231}, {"a": 124.5233})
    with pytest.raises(AssertionError):
        _same_row({"s": "valid"}, {"s": "invalid"})


def test_one_process_does_not_join(monkeypatch):
    monkeypatch.delenv("JAX_COORDINATOR_ADDRESS", raising=False)
    monkeypatch.setenv("JAX_NUM_PROCESSES", "1")
    info = distributed.initialize()
    assert not jax.distributed.is_initialized()
    assert info == distributed.ProcessInfo(0, 1, jax.local_device_count(), jax.device_count())
    assert distributed.is_main_process()
    assert distributed.global_mesh().devices.size == jax.device_count()


@pytest.mark.parametrize(
    ("env", "match"),
    [
        ({"JAX_NUM_PROCESSES": "two"}, "JAX_NUM_PROCESSES='two'"),
        ({"JAX_NUM_PROCESSES": "2", "JAX_PROCESS_ID": "2"}, "process_id 2"),
        ({"JAX_NUM_PROCESSES": "0"}, "positive count"),
    ],
)
def test_bad_settings_are_refused_before_joining(monkeypatch, env, match):
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    with pytest.raises(ValueError, match=match):
        distributed.initialize()
    assert not jax.distributed.is_initialized()


def test_command_without_settings_says_what_to_set(tmp_path):
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), *SWEEP],
        cwd=tmp_path,
        env=_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert "JAX_COORDINATOR_ADDRESS" in proc.stderr and "SLURM" in proc.stderr


def test_put_and_gather_leave_single_process_arrays_alone():
    mesh = devices.batch_mesh()
    x = np.arange(4.0 * mesh.devices.size)
    (y,) = devices.put_batched(mesh, x)
    assert y is x
    tree = {"a": jax.numpy.arange(3.0)}
    assert devices.gather(tree) is tree
