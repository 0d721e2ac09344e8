"""Reading a user's text file (a track CSV, a vehicle or driver TOML) with errors that name it.

Example:
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "car.toml"
    >>> _ = p.write_bytes(b"\\xef\\xbb\\xbfmass_kg = 1200\\n")  # a byte-order mark
    >>> read_text(p, "vehicle file", "a TOML file")
    'mass_kg = 1200\\n'
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["read_text"]


def read_text(
    path: Path,
    what: str,
    expected: str,
    error: type[Exception] = ValueError,
    missing: type[Exception] = FileNotFoundError,
) -> str:
    """The UTF-8 text of ``path``, a byte-order mark dropped (some editors and spreadsheet
    exports write one; it is neither TOML syntax nor part of a CSV's first cell).

    Args:
        path: the file.
        what: what it is, for the messages (``"vehicle file"``).
        expected: what it should be (``"a CSV text file of x_m,y_m[,...] rows"``).
        error: the exception raised for a folder, an unreadable, non-UTF-8 or binary file.
        missing: the exception raised for a path that does not exist.
    """
    path = Path(path)
    if path.is_dir():
        raise error(f"{path}: is a folder; expected {expected}")
    if not path.is_file():
        raise missing(f"{path}: {what} not found")
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except OSError as err:
        raise error(f"{path}: cannot read the {what} ({err.strerror or err})") from None
    except UnicodeDecodeError as err:
        raise error(
            f"{path}: not UTF-8 text (byte {err.start}: {err.reason}); expected {expected} "
            "(save it as UTF-8)"
        ) from None
    if "\x00" in text:
        raise error(f"{path}: a binary file (NUL bytes); expected {expected}")
    return text
