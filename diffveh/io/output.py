"""Writing outputs safely: new files only, written atomically.

Nothing a user wrote is ever overwritten: if the requested path exists, the output goes to the
first free ``stem-N.suffix`` beside it, and the caller is told the path actually written. Files
are written to a temporary name in the same folder and then hard-linked into place, which fails
(instead of overwriting) if another process created the name meanwhile.
"""

from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _link_new(tmp: Path, target: Path) -> Path:
    """Hard-link ``tmp`` to ``target`` or the first free ``target-N``; return the name used."""
    stem, suffix = target.stem, target.suffix
    for i in range(10_000):
        candidate = target if i == 0 else target.with_name(f"{stem}-{i}{suffix}")
        try:
            os.link(tmp, candidate)
            return candidate
        except FileExistsError:
            continue
    raise FileExistsError(f"{target}: no free file name found beside it")


def write_new_bytes(path: str | os.PathLike, data: bytes, *, exact: bool = False) -> Path:
    """Atomically write ``data`` to a new file at ``path`` (or a free name beside it).

    Args:
        path: requested output path; its folder is created if missing.
        data: file contents.
        exact: if True, refuse (``FileExistsError``) instead of choosing another name.

    Returns:
        The path actually written.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    if exact and target.exists():
        raise FileExistsError(f"{target}: already exists; refusing to overwrite it")
    fd, tmp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    tmp = Path(tmp_name)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        if exact:
            try:
                os.link(tmp, target)
            except FileExistsError as err:
                raise FileExistsError(
                    f"{target}: already exists; refusing to overwrite it"
                ) from err
            return target
        return _link_new(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


def write_new_text(path: str | os.PathLike, text: str, *, exact: bool = False) -> Path:
    """Text version of :func:`write_new_bytes` (UTF-8)."""
    return write_new_bytes(path, text.encode("utf-8"), exact=exact)


def write_new_json(path: str | os.PathLike, obj, *, exact: bool = False) -> Path:
    """Write ``obj`` as indented JSON to a new file; see :func:`write_new_bytes`."""
    return write_new_text(path, json.dumps(obj, indent=2) + "\n", exact=exact)


def save_figure(fig, path: str | os.PathLike, *, dpi: int = 120) -> Path:
    """Render a matplotlib figure to a new file (format from the suffix); return the path."""
    target = Path(path)
    fmt = target.suffix.lstrip(".").lower() or "png"
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi, bbox_inches="tight")
    return write_new_bytes(target, buf.getvalue())
