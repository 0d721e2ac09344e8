"""The results file of an optimisation (``DIR/results.json``) and its progress checkpoint.

Layout (``format`` = :data:`FORMAT`)::

    {
      "format": "diffveh-optimise/1",
      "status": "converged" | "max_steps" | "interrupted",
      "track": ..., "vehicle": ..., "driver_skill": ..., "names": [...],
      "bounds": {name: [lo, hi]},
      "settings": {lr, tol, patience, grad_mode, steps_requested, n_steps, config, weights},
      "base": {"limits": {...}, "gains": {...}},
      "initial": {"params": {...}, "cost": ..., "costs": {...}, "lap": {lap summary}},
      "final":   {... the last evaluated point ...},
      "best":    {... lowest cost among valid laps, or null ...},
      "history": [{step, params, cost, costs, lap_time, completed, off_track, ..., grad}],
      "state":   {optimiser state after the last update: step, z, opt_state_leaves, ...},
      "resumed_from": null | "path of the results it continued",
      "files": {"convergence_plot": ..., "before_plot": ..., "after_plot": ...}
    }

``lap`` summaries have the keys of ``diffveh lap --json`` (:func:`diffveh.io.report.lap_summary`);
history entries use the :class:`~diffveh.sim.simulate.LapResult` names in SI units (``lap_time``
[s], ``rms_offset`` [m], ...). ``results.json`` is written once (at the end, or on Ctrl-C) and
never overwritten; ``checkpoint.json`` beside it is the same content rewritten atomically
every few steps while the run goes on (a new run refuses a folder that has either).
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

from diffveh.io import output
from diffveh.io.output import dumps, named_os_error, write_new_json

FORMAT = "diffveh-optimise/1"
RESULTS = "results.json"
CHECKPOINT = "checkpoint.json"


#: The lock file a run holds in its folder while it writes there (:func:`claim_out`).
LOCK = output.LOCK_NAME


def check_new_out(out_dir: str | os.PathLike, flag: str = "--out") -> Path:
    """Refuse, before any computation, an output folder that cannot take a new run's results:
    one that already holds results or a checkpoint (a link of that name counts, even a
    dangling one: the final write would refuse it), that another run is writing into, that is
    a file, or where files cannot be created (a read-only file system). ``FileExistsError``
    or ``ValueError``, naming ``flag`` and the folder."""
    out = Path(out_dir)
    if os.path.lexists(out) and not out.is_dir():
        raise FileExistsError(f"{flag} {out}: exists and is not a folder")
    _refuse_results(out, flag)
    output.check_unclaimed(out, flag)
    output.check_output_folder(out, flag)  # writable: probed by creating a file
    return out


def _refuse_results(out: Path, flag: str) -> None:
    """``FileExistsError`` if ``out`` has results or a checkpoint (a link of that name, even a
    dangling one, counts)."""
    for name in (RESULTS, CHECKPOINT):
        if os.path.lexists(out / name):
            link = " (a symbolic link)" if (out / name).is_symlink() else ""
            raise FileExistsError(
                f"{flag} {out}: {out / name}{link} already exists; results are never "
                "overwritten, choose a new folder (or continue it with --resume)"
            )


def claim_out(out_dir: str | os.PathLike, flag: str = "--out") -> output.FolderClaim:
    """Claim ``out_dir`` for this run before it computes: the checks of
    :func:`check_new_out`, then the folder's lock (:func:`diffveh.io.output.claim_folder`),
    so that a second run given the same folder is refused at its start instead of finding
    out when it writes (the system drops the lock when the process ends, however it ends).

    Raises:
        FileExistsError: another run holds the folder, or it has results already.
        ValueError: the folder cannot be written.
    """
    out = check_new_out(out_dir, flag)
    claim = output.claim_folder(out, flag)
    try:
        _refuse_results(out, flag)  # written by a run that finished meanwhile
    except BaseException:
        claim.release()
        raise
    return claim


def write_results(out_dir: str | os.PathLike, results: dict) -> Path:
    """Write ``DIR/results.json`` (refuses an existing file)."""
    return write_new_json(Path(out_dir) / RESULTS, results, exact=True)


def write_results_elsewhere(out_dir: str | os.PathLike, results: dict) -> Path | None:
    """Where ``DIR/results.json`` could not be written: the results under a new name beside
    it (``results-1.json``, or the first free ``results-1-N.json``), else in the temporary
    folder (``diffveh-results-PID.json``); the path written, or None if neither could be."""
    folder = Path(out_dir)
    for target in (
        folder / "results-1.json",
        Path(tempfile.gettempdir()) / f"diffveh-results-{os.getpid()}.json",
    ):
        try:
            return write_new_json(target, results)
        except OSError:
            continue
    return None


def write_checkpoint(out_dir: str | os.PathLike, results: dict) -> Path:
    """Atomically (re)write ``DIR/checkpoint.json``: a temporary file renamed over it.

    Strict JSON (:func:`diffveh.io.output.dumps`): a non-finite number (a NaN cost of a failed
    lap) is written as ``null`` and listed under ``"null_values"``.

    This is the one file the optimiser replaces, and only its own: the folder was checked to
    be free of results when the run started.
    """
    out = Path(out_dir)
    target = out / CHECKPOINT
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=out, prefix=".checkpoint.", suffix=".tmp")
    except OSError as err:
        raise named_os_error(err, target) from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(dumps(results, indent=1) + "\n")  # strict JSON, as results.json
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
    except OSError as err:  # a full disk: name the file, not the temporary one
        raise named_os_error(err, target) from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target


def read_results(path: str | os.PathLike, flag: str = "--resume") -> tuple[dict, Path]:
    """Read a results file: a folder's ``results.json`` (else its ``checkpoint.json``) or a
    file path. Returns (results, path read); ``FileNotFoundError``/``ValueError`` otherwise."""
    p = Path(path)
    if p.is_dir():
        cand = [p / RESULTS, p / CHECKPOINT]
        found = [c for c in cand if c.is_file()]
        if not found:
            raise FileNotFoundError(f"{flag} {p}: no {RESULTS} or {CHECKPOINT} in this folder")
        p = found[0]
    elif not p.is_file():
        raise FileNotFoundError(f"{flag} {p}: no such folder or file")
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{flag} {p}: not a readable JSON file ({err})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{flag} {p}: not a diffveh optimisation results file ({FORMAT})")
    for key in ("names", "state", "history", "track", "vehicle", "driver_skill"):
        if key not in data:
            raise ValueError(f"{flag} {p}: missing field {key!r}")
    return data, p
