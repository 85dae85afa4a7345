"""Reading field histories and writing traced results as CSV, with one-line errors."""

from __future__ import annotations

import csv
import io
import math
import os

import numpy as np

from .textfiles import InputFileError, read_text_file, write_text_atomic


class FieldFileError(InputFileError):
    """A field CSV that cannot be used; the message is one line naming the file, row and value."""


def read_field_csv(path: str | os.PathLike, column: str = "H", *, min_rows: int = 2) -> np.ndarray:
    """Read one numeric column of a CSV file with a header row.

    Blank lines and lines starting with ``#`` are skipped. Surrounding spaces in names and
    values are ignored.

    Args:
        path: the CSV file.
        column: name of the column to read (the field, in the unit the caller expects).
        min_rows: the fewest data rows accepted.

    Returns:
        float64 array of the column's values, in file order.

    Raises:
        FieldFileError: missing file or column, non-numeric or non-finite value, empty file,
            too few rows. The message names the file and the row (1-based line number).
    """
    name = str(path)
    text = read_text_file(path, FieldFileError)
    lines = [
        (number, line)
        for number, line in enumerate(text.splitlines(), start=1)
        if line.strip() and not line.lstrip().startswith("#")
    ]
    if not lines:
        raise FieldFileError(f"{name}: the file is empty (expected a header row with a column {column!r})")
    header_number, header_line = lines[0]
    header = [h.strip() for h in next(csv.reader([header_line]))]
    if column not in header:
        raise FieldFileError(
            f"{name}: line {header_number}: no column {column!r} in the header (columns: "
            + ", ".join(repr(h) for h in header)
            + ")"
        )
    index = header.index(column)
    values = []
    for number, line in lines[1:]:
        row = next(csv.reader([line]))
        if index >= len(row):
            raise FieldFileError(f"{name}: line {number}: no value in column {column!r}")
        cell = row[index].strip()
        try:
            value = float(cell)
        except ValueError:
            raise FieldFileError(
                f"{name}: line {number}: {column} value {cell!r} is not a number"
            ) from None
        if not math.isfinite(value):
            raise FieldFileError(f"{name}: line {number}: {column} value {cell!r} is not finite")
        values.append(value)
    if len(values) < min_rows:
        raise FieldFileError(
            f"{name}: needs at least {min_rows} rows of {column}, found {len(values)}"
        )
    return np.asarray(values, dtype=np.float64)


def comment_lines(items: dict[str, object]) -> str:
    """``# key: value`` lines (one per item, newlines in a value folded to spaces) for the top of
    a CSV file: where its numbers came from. The project's readers skip them, and so does
    ``pandas.read_csv(path, comment="#")``."""
    return "".join(f"# {k}: {' '.join(str(v).split())}\n" for k, v in items.items())


def columns_csv_text(columns: dict[str, np.ndarray], comments: dict[str, object] | None = None) -> str:
    """Equal-length columns as CSV text with a header row, full float precision, after the
    :func:`comment_lines` of ``comments``."""
    names = list(columns)
    arrays = [np.asarray(columns[n]) for n in names]
    out = io.StringIO()
    out.write(comment_lines(comments or {}))
    out.write(",".join(names) + "\n")
    for row in zip(*arrays):
        out.write(",".join(_fmt(v) for v in row) + "\n")
    return out.getvalue()


def write_columns_csv(path: str | os.PathLike, columns: dict[str, np.ndarray],
                      comments: dict[str, object] | None = None) -> None:
    """Write equal-length columns as a CSV file (see :func:`columns_csv_text`), atomically, with
    full float precision."""
    write_text_atomic(path, columns_csv_text(columns, comments))


def _fmt(value) -> str:
    if isinstance(value, (np.integer, int)):
        return str(int(value))
    return repr(float(value))
