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

from diffveh.io.output import dumps, write_new_json

FORMAT = "diffveh-optimise/1"
RESULTS = "results.json"
CHECKPOINT = "checkpoint.json"


def check_new_out(out_dir: str | os.PathLike, flag: str = "--out") -> Path:
    """Refuse an output folder that already holds results (``FileExistsError``)."""
    out = Path(out_dir)
    for name in (RESULTS, CHECKPOINT):
        if (out / name).exists():
            raise FileExistsError(
                f"{flag} {out}: {out / name} already exists; results are never overwritten, "
                "choose a new folder (or continue it with --resume)"
            )
    if out.exists() and not out.is_dir():
        raise FileExistsError(f"{flag} {out}: exists and is not a folder")
    return out


def write_results(out_dir: str | os.PathLike, results: dict) -> Path:
    """Write ``DIR/results.json`` (refuses an existing file)."""
    return write_new_json(Path(out_dir) / RESULTS, results, exact=True)


def write_checkpoint(out_dir: str | os.PathLike, results: dict) -> Path:
    """Atomically (re)write ``DIR/checkpoint.json``: a temporary file renamed over it.

    Strict JSON (:func:`diffveh.io.output.dumps`): a non-finite number (a NaN cost of a failed
    lap) is written as ``null`` and listed under ``"null_values"``.

    This is the one file the optimiser replaces, and only its own: the folder was checked to
    be free of results when the run started.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    target = out / CHECKPOINT
    fd, tmp = tempfile.mkstemp(dir=out, prefix=".checkpoint.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(dumps(results, indent=1) + "\n")  # strict JSON, as results.json
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, target)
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
