"""Reliability II of the command line (issue 27): signals, pipes, flags, and the output
discipline of ``optimise``.

Each test names the case of the issue it covers and failed on the code before the fix:
SIGTERM ended a lap with status 143 and nothing kept; a broken pipe was reported as
``diffveh: error: [Errno 32] Broken pipe`` with the bad-input status; garbage in
``XLA_FLAGS`` ended the process with XLA's fatal log line; ``--track A --track B`` ran B;
two optimisations could share one folder, a dangling ``results.json`` link and a folder
where no file can be created were accepted at the start; ``[Errno 28]`` named no file;
optimise's progress into a log was ``\\r`` frames. None of these tests compiles a lap;
the two that start Python processes of several seconds are in the ci tier.
"""

from __future__ import annotations

import errno
import io
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading

import pytest

from diffveh.cli import interrupt
from diffveh.cli.app import main
from diffveh.io import output
from optimise import results as rio


def _error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.startswith("diffveh: error:")]
    assert len(lines) == 1, err
    return lines[0]


def _cli(*argv, env=None, **kw):
    env = {**os.environ, **(env or {})}
    return subprocess.run(
        [sys.executable, "-m", "diffveh.cli", *argv],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        check=False,
        **kw,
    )


# ----------------------------------------------------------------------- signals (case 4)


def test_sigterm_and_sighup_are_handled_like_ctrl_c():
    """Inside the watchdog, SIGTERM and SIGHUP raise the interrupt a command keeps its partial
    result on (``KeyboardInterrupt``), and the exit status is the signal's."""
    if threading.current_thread() is not threading.main_thread():
        pytest.skip("signals are delivered to the main thread only")
    for sig, status in ((signal.SIGTERM, 143), (signal.SIGHUP, 129), (signal.SIGINT, 130)):
        with pytest.raises(KeyboardInterrupt) as caught, interrupt.watchdog():
            signal.raise_signal(sig)
        assert caught.value.signum == sig
        assert interrupt.exit_status(caught.value) == status
        assert interrupt.exit_status() == status  # what a command that returned 130 gets
    # the handlers are restored after the block
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


@pytest.mark.slow
def test_sigterm_while_stuck_in_a_computation_ends_with_143(tmp_path):
    """A SIGTERM the main thread cannot answer (stuck inside a computation) ends the process
    within the watchdog's grace time, with the signal's status."""
    script = tmp_path / "stuck.py"
    script.write_text(
        "import os, signal, threading, time\n"
        "from diffveh.cli.interrupt import watchdog\n"
        "with watchdog():\n"
        "    threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGTERM)).start()\n"
        "    os.system('exec sleep 6 > /dev/null 2>&1')  # the main thread waits outside Python\n"
        "    print('finished')\n"
    )
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=60)
    assert p.returncode == 143, p.stderr
    assert "finished" not in p.stdout and "SIGTERM" in p.stderr


# ----------------------------------------------------------------------- pipes (case 11)


def test_broken_pipe_is_quiet_and_not_a_bad_input_status():
    # the reader is gone before the first line: every write meets a closed pipe
    r, w = os.pipe()
    os.close(r)
    p = subprocess.run(
        [sys.executable, "-m", "diffveh.cli", "tracks", "--json"],
        stdout=w,
        stderr=subprocess.PIPE,
        text=True,
        timeout=120,
        check=False,
    )
    os.close(w)
    assert p.returncode == 141, p.stderr  # 128 + SIGPIPE, as a shell reports it
    assert "Broken pipe" not in p.stderr and "error" not in p.stderr, p.stderr


# ----------------------------------------------------------------------- XLA_FLAGS (case 12)


@pytest.mark.slow
def test_garbage_in_xla_flags_is_one_error_line():
    p = _cli("tracks", env={"XLA_FLAGS": "--no_such_xla_flag=1"})
    assert p.returncode == 2, p.stderr
    line = _error_line(p.stderr)
    assert "XLA_FLAGS" in line and "no_such_xla_flag" in line
    p = _cli("tracks", env={"XLA_FLAGS": "devices=2"})
    assert p.returncode == 2 and "'devices=2' is not an XLA flag" in _error_line(p.stderr)
    # the documented flags pass without a probe
    p = _cli("tracks", env={"XLA_FLAGS": "--xla_force_host_platform_device_count=2"})
    assert p.returncode == 0, p.stderr


# ----------------------------------------------------------------------- flags (case 13)


def test_a_repeated_single_value_flag_is_refused(capsys):
    rc = main(["lap", "--track", "Monza", "--track", "windsor_f463", "--dry-run"])
    assert rc == 2
    assert "--track given more than once" in _error_line(capsys.readouterr().err)
    rc = main(["lap", "--track", "Monza", "--dt", "0.002", "--dt", "0.001", "--dry-run"])
    assert rc == 2 and "--dt given more than once" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("flag", "value"),
    [("--v-max", "500"), ("--a-lat-max", "50"), ("--roll-front-share", "2")],
)
def test_messages_name_the_flag_the_user_typed(flag, value, capsys):
    rc = main(["lap", "--track", "windsor_f463", flag, value, "--dry-run"])
    assert rc == 2
    line = _error_line(capsys.readouterr().err)
    assert f"{flag} {value}" in line, line
    assert "v_max" not in line and "a_lat_max" not in line


# -------------------------------------------------- optimise's output folder (cases 1-3)


def test_a_second_run_into_a_claimed_folder_is_refused_at_its_start(tmp_path):
    out = tmp_path / "run"
    claim = rio.claim_out(out)
    try:
        with pytest.raises(FileExistsError, match="another diffveh command"):
            rio.claim_out(out)
        with pytest.raises(FileExistsError, match="another diffveh command"):
            rio.check_new_out(out)  # the command line's check before it compiles
    finally:
        claim.release()
    assert not out.exists()  # created by the claim, left empty: removed
    rio.claim_out(out).release()  # free again


def test_a_lap_into_a_folder_another_command_writes_is_refused_before_it_computes(tmp_path, capsys):
    out = tmp_path / "laps"
    claim = output.claim_folder(out, "--out")
    try:
        rc = main(["lap", "--track", "windsor_f463", "--out", str(out), "--json"])
        assert rc == 2
        assert "another diffveh command" in _error_line(capsys.readouterr().err)
    finally:
        claim.release()
    assert not out.exists()


def test_a_claim_dies_with_its_process(tmp_path):
    """A run killed (SIGKILL) does not leave its folder locked."""
    out = tmp_path / "killed"
    code = f"from optimise import results as r; r.claim_out({str(out)!r}); import os; os._exit(9)"
    subprocess.run([sys.executable, "-c", code], timeout=60, check=False)
    assert (out / rio.LOCK).exists()
    rio.claim_out(out).release()


def test_a_dangling_results_link_is_refused_at_the_start(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / rio.RESULTS).symlink_to(tmp_path / "nowhere.json")
    with pytest.raises(FileExistsError, match="symbolic link"):
        rio.check_new_out(out)


def test_a_folder_where_no_file_can_be_created_is_refused_at_the_start(tmp_path, monkeypatch):
    # a read-only file system (as root, os.access says yes: only creating a file tells)
    def read_only(*args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(tempfile, "mkstemp", read_only)
    with pytest.raises(ValueError, match="Read-only file system"):
        rio.check_new_out(tmp_path / "run")
    rc = main(
        ["optimise", "--track", "windsor_f463", "--out", str(tmp_path / "r2"), "--steps", "1"]
    )
    assert rc == 2  # before the track is loaded or anything compiles


# ----------------------------------------------------------------------- a full disk (10)


def test_a_full_disk_names_the_file(tmp_path, monkeypatch):
    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError, match=r"lap\.json: cannot write it \(No space") as caught:
        output.write_new_json(tmp_path / "lap.json", {"a": 1})
    assert caught.value.errno == errno.ENOSPC
    assert list(tmp_path.iterdir()) == []  # no temporary file left behind
    with pytest.raises(OSError, match=r"checkpoint\.json: cannot write it \(No space"):
        rio.write_checkpoint(tmp_path / "run", {"a": 1})


def test_results_that_cannot_go_into_the_folder_go_to_a_new_name(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / rio.RESULTS).write_text("taken meanwhile")
    written = rio.write_results_elsewhere(out, {"status": "max_steps"})
    assert written == out / "results-1.json"
    assert json.loads(written.read_text()) == {"status": "max_steps"}
    assert (out / rio.RESULTS).read_text() == "taken meanwhile"


# ----------------------------------------------------------------------- progress (case 14)


def test_progress_redraws_only_on_a_terminal_wide_enough():
    from diffveh.cli import progress

    assert not progress.redraws(io.StringIO())  # a log file

    class Narrow(io.StringIO):
        def isatty(self):
            return True

        def fileno(self):
            raise OSError("no terminal size")  # as a 0-column pseudo-terminal reports

    assert not progress.redraws(Narrow())
