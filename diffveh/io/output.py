"""Writing outputs safely: new files only, written atomically.

Nothing a user wrote is ever overwritten: if the requested path exists, the output goes to the
first free ``stem-N.suffix`` beside it, and the caller is told the path actually written. Files
are written to a temporary name in the same folder and then hard-linked into place, which fails
(instead of overwriting) if another process created the name meanwhile.
"""

from __future__ import annotations

import io
import json
import math
import os
import tempfile
from pathlib import Path

#: File suffixes of figures (matplotlib formats that open everywhere).
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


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


def check_output_file(
    path: str | os.PathLike, flag: str, suffixes: tuple[str, ...] | None = None
) -> Path:
    """Check, before any computation, that a new file can be written at ``path``.

    The folder must exist already (it is not created for a single file) and be writable;
    ``path`` must not be a folder; its suffix must be one of ``suffixes`` (lower case, with
    the dot) if given. An existing file is fine: the output goes to a free name beside it.

    Raises:
        ValueError: naming ``flag``, the path, and what is expected.

    Example:
        >>> try:
        ...     check_output_file("/nonexistent-folder/x.png", "--plot")
        ... except ValueError as err:
        ...     print(str(err)[:60])
        --plot /nonexistent-folder/x.png: folder /nonexistent-folder
    """
    target = Path(path)
    if suffixes is not None and target.suffix.lower() not in suffixes:
        raise ValueError(f"{flag} {target}: expected a file name ending in {', '.join(suffixes)}")
    if target.is_dir():
        raise ValueError(f"{flag} {target}: is a folder; expected a file name")
    _check_writable_folder(target.parent, flag, target, create=False)
    return target


def check_output_folder(path: str | os.PathLike, flag: str) -> Path:
    """Check, before any computation, that results can go into the folder ``path``.

    The folder may exist (it must then be a writable folder) or not (its parent must then
    exist and be writable; the folder is created when the results are written).

    Raises:
        ValueError: naming ``flag``, the path, and what is expected.
    """
    target = Path(path)
    if target.exists() and not target.is_dir():
        raise ValueError(f"{flag} {target}: is an existing file; expected a folder for the results")
    if target.is_dir():
        _check_writable_folder(target, flag, target, create=False)
    else:
        _check_writable_folder(target.parent, flag, target, create=True)
    return target


def _check_writable_folder(folder: Path, flag: str, target: Path, *, create: bool) -> None:
    folder = folder if str(folder) else Path(".")
    if not folder.exists():
        what = "its parent folder" if create else "folder"
        raise ValueError(
            f"{flag} {target}: {what} {folder} does not exist; create it first or pick an "
            "existing folder"
        )
    if not folder.is_dir():
        raise ValueError(f"{flag} {target}: {folder} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ValueError(f"{flag} {target}: folder {folder} is not writable")
    try:  # os.access can say yes where writing fails (read-only or virtual file systems)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".diffveh-probe.", suffix=".tmp")
    except OSError as err:
        raise ValueError(
            f"{flag} {target}: cannot create files in {folder} ({err.strerror})"
        ) from None
    os.close(fd)
    os.unlink(probe)


def named_os_error(err: OSError, target: Path) -> OSError:
    """``err`` as an ``OSError`` whose message names ``target`` (the file asked for, not a
    temporary one), keeping its ``errno``: ``[Errno 28] No space left on device`` names no
    file.

    Example:
        >>> import errno
        >>> e = named_os_error(OSError(errno.ENOSPC, "No space left on device"), Path("a.png"))
        >>> str(e), e.errno == errno.ENOSPC
        ('a.png: cannot write it (No space left on device)', True)
    """
    named = OSError(f"{target}: cannot write it ({err.strerror or err})")
    named.errno = err.errno
    return named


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
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        if exact and target.exists():
            raise FileExistsError(f"{target}: already exists; refusing to overwrite it")
        fd, tmp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    except FileExistsError:
        raise
    except OSError as err:  # name the file asked for, not the temporary one
        raise named_os_error(err, target) from None
    tmp = Path(tmp_name)
    try:
        try:
            os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as err:  # a full disk, a quota: name the file asked for
            raise named_os_error(err, target) from None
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
    """Write ``obj`` as indented strict JSON (:func:`dumps`) to a new file; see
    :func:`write_new_bytes`."""
    return write_new_text(path, dumps(obj) + "\n", exact=exact)


def strict(obj, where: str = ""):
    """``obj`` with every non-finite float replaced by None: ``(clean, nulls)`` where
    ``nulls`` maps each replaced value's path (``a.b[2]``) to what it was ("nan", "inf",
    "-inf"). Numpy scalars and arrays become Python floats and lists.

    Example:
        >>> strict({"a": 1.0, "b": [2.0, float("nan")], "c": float("inf")})
        ({'a': 1.0, 'b': [2.0, None], 'c': None}, {'b[1]': 'nan', 'c': 'inf'})
    """
    nulls: dict[str, str] = {}

    def walk(x, path):
        if isinstance(x, dict):
            return {k: walk(v, f"{path}.{k}" if path else str(k)) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [walk(v, f"{path}[{i}]") for i, v in enumerate(x)]
        if hasattr(x, "tolist") and not isinstance(x, (bool, int, str)):  # numpy
            return walk(x.tolist(), path)
        if isinstance(x, float) and not math.isfinite(x):
            nulls[path] = "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")
            return None
        return x

    return walk(obj, where), nulls


def dumps(obj, indent: int | None = 2) -> str:
    """Strict JSON text of ``obj`` (no NaN or Infinity tokens, which strict parsers reject).

    Non-finite floats become ``null``; if ``obj`` is a dict and any were replaced, its
    ``"null_values"`` entry says which and what they were (``{"path": "nan"}``).

    Example:
        >>> print(dumps({"k_us": float("nan")}, indent=None))
        {"k_us": null, "null_values": {"k_us": "nan"}}
    """
    clean, nulls = strict(obj)
    if nulls and isinstance(clean, dict):
        clean["null_values"] = {**clean.get("null_values", {}), **nulls}
    return json.dumps(clean, indent=indent, allow_nan=False)


def save_figure(fig, path: str | os.PathLike, *, dpi: int = 120) -> Path:
    """Render a matplotlib figure to a new file (format from the suffix); return the path."""
    target = Path(path)
    fmt = target.suffix.lstrip(".").lower() or "png"
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, dpi=dpi, bbox_inches="tight")
    return write_new_bytes(target, buf.getvalue())


#: Fewest terminal columns a redrawn bar needs; a narrower (or 0-column) terminal gets the
#: plain lines a log gets.
MIN_BAR_COLUMNS = 40


def redraws(stream) -> bool:
    """Whether progress on ``stream`` can redraw in place: a terminal at least
    :data:`MIN_BAR_COLUMNS` wide. Elsewhere (a log file, a pipe, CI, a 0-column terminal)
    progress is written as plain lines.

    Example:
        >>> import io
        >>> redraws(io.StringIO())
        False
    """
    if not bool(getattr(stream, "isatty", lambda: False)()):
        return False
    try:
        columns = os.get_terminal_size(stream.fileno()).columns
    except (OSError, ValueError, AttributeError):
        return False
    return columns >= MIN_BAR_COLUMNS


#: The lock file a command holds in its output folder while it writes there.
LOCK_NAME = ".diffveh.lock"


def _lock_holder(lock: Path) -> str:
    try:
        text = lock.read_text(encoding="utf-8").strip()
    except OSError:
        return ""
    return f" (pid {text})" if text.isdigit() else ""


def check_unclaimed(path: str | os.PathLike, flag: str) -> None:
    """Refuse (``FileExistsError``) a folder another running command has claimed
    (:func:`claim_folder`)."""
    import fcntl

    lock = Path(path) / LOCK_NAME
    try:
        fd = os.open(lock, os.O_RDONLY)
    except OSError:
        return  # no lock file: nobody holds it
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        raise FileExistsError(
            f"{flag} {path}: another diffveh command{_lock_holder(lock)} is writing into this "
            "folder; choose another folder or wait until it ends"
        ) from None
    finally:
        os.close(fd)


class FolderClaim:
    """An output folder held by this process (:func:`claim_folder`); :meth:`release` lets it
    go."""

    def __init__(self, folder: Path, fd: int, created: bool):
        self.folder, self._fd, self._created = folder, fd, created

    def __enter__(self) -> FolderClaim:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def release(self) -> None:
        """Unlock and remove the lock file (and the folder, if this claim created it and
        nothing was written into it)."""
        if self._fd is None:
            return
        (self.folder / LOCK_NAME).unlink(missing_ok=True)
        os.close(self._fd)  # closing releases the lock
        self._fd = None
        if self._created:
            try:
                self.folder.rmdir()  # only if empty
            except OSError:
                pass


def claim_folder(path: str | os.PathLike, flag: str) -> FolderClaim:
    """Claim the output folder ``path`` before a command computes: the checks of
    :func:`check_output_folder`, then an exclusive lock (``flock`` on :data:`LOCK_NAME` in it,
    created with the folder if missing), so that a second command given the same folder while
    the first runs is refused at its start instead of finding out when it writes. The system
    drops the lock when the process ends, however it ends (a killed run leaves nothing
    locked).

    Raises:
        FileExistsError: another command holds the folder.
        ValueError: the folder cannot be written.
    """
    import fcntl

    folder = check_output_folder(path, flag)
    created = not folder.exists()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as err:
        raise ValueError(f"{flag} {folder}: cannot create files in it ({err.strerror})") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise FileExistsError(
            f"{flag} {folder}: another diffveh command{_lock_holder(folder / LOCK_NAME)} is "
            "writing into this folder; choose another folder or wait until it ends"
        ) from None
    os.ftruncate(fd, 0)
    os.write(fd, str(os.getpid()).encode())
    return FolderClaim(folder, fd, created)
