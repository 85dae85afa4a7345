"""Text files for every reader and writer of the project: read with one-line errors, written by
atomic replacement."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["InputFileError", "read_text_file", "write_text_atomic"]


class InputFileError(ValueError):
    """The base of the errors for an input file that cannot be used (a curve table, a field
    history, a measured loop); the message is one line naming the file and the line, field or
    value at fault, and the ``hystjax`` command prints it as it is."""


def read_text_file(path: str | os.PathLike, error: type[Exception], *, bom: bool = True) -> str:
    """The text of a UTF-8 file (a byte-order mark dropped when ``bom``), or ``error`` raised with
    a one-line message naming the file (cannot read, not UTF-8)."""
    try:
        return Path(path).read_text(encoding="utf-8-sig" if bom else "utf-8")
    except OSError as exc:
        raise error(f"{path}: cannot read: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not a UTF-8 text file") from None


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder and an atomic
    rename, so a failure never leaves a half-written file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
