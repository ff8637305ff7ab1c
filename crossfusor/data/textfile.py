"""Fast numeric text parsing with errors that name the file, the line and the value.

`numpy.loadtxt` does the work; only when it fails is the file scanned line by
line (slowly, once) to say exactly which line and value are wrong.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from crossfusor.errors import DataError


def load_numeric(
    path: Path,
    *,
    delimiter: str | None,
    skiprows: int,
    ncols: int,
    usecols: list[int] | None = None,
    colnames: list[str] | None = None,
    allow_text: set[int] | None = None,
) -> np.ndarray:
    """Read a numeric table, every line of which must have `ncols` fields.

    Args:
        path: the file.
        delimiter: None for runs of whitespace, else the separator.
        skiprows: header lines to skip.
        ncols: the number of fields every data line must have.
        usecols: the columns to return (all if None); the others are not parsed.
        colnames: names of all `ncols` columns, for messages.
        allow_text: columns (of `usecols`) where any text is fine (never parsed).

    Returns:
        [rows, len(usecols)] float64.

    Raises:
        DataError: naming the file, the line number (1-based, as an editor
            shows it), the column and the offending value.
    """
    cols = list(range(ncols)) if usecols is None else list(usecols)
    try:
        table = np.loadtxt(
            path, delimiter=delimiter, skiprows=skiprows, usecols=cols, ndmin=2,
            dtype=np.float64, comments=None,
        )
    except (ValueError, IndexError) as exc:
        _raise_first_bad_line(path, delimiter, skiprows, ncols, cols, colnames, exc)
        raise  # pragma: no cover - the scan always finds the bad line
    if table.shape[0] == 0:
        raise DataError(f"{path}: no data rows")
    # loadtxt only checks the columns it parses; the count must hold on every line.
    if usecols is not None:
        _check_field_counts(path, delimiter, skiprows, ncols)
    bad = ~np.isfinite(table)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        name = colnames[cols[c]] if colnames else f"column {cols[c] + 1}"
        raise DataError(
            f"{path}:{skiprows + r + 1}: {name} is {float(table[r, c])}; "
            f"every value must be a finite number ({int(bad.any(axis=1).sum())} such rows)"
        )
    return table


def _check_field_counts(path: Path, delimiter: str | None, skiprows: int, ncols: int) -> None:
    """Every data line has `ncols` fields (vectorised: delimiters counted per line)."""
    if delimiter is None or len(delimiter) != 1:
        raise ValueError("usecols needs a one-character delimiter")
    raw = np.frombuffer(Path(path).read_bytes(), dtype=np.uint8)
    newlines = np.flatnonzero(raw == ord("\n"))
    if raw.size and raw[-1] != ord("\n"):
        newlines = np.append(newlines, raw.size)
    line_of = np.searchsorted(newlines, np.flatnonzero(raw == ord(delimiter)))
    fields = np.bincount(line_of, minlength=newlines.size) + 1
    starts = np.concatenate([[0], newlines[:-1] + 1])
    blank = (newlines - starts) <= 1  # empty line or a lone "\r"
    bad = np.flatnonzero((fields != ncols) & ~blank)
    bad = bad[bad >= skiprows]
    if bad.size:
        lineno = int(bad[0])
        raise DataError(
            f"{path}:{lineno + 1}: expected {ncols} columns, found {int(fields[lineno])}"
        )


def _raise_first_bad_line(path, delimiter, skiprows, ncols, cols, colnames, exc) -> None:
    with open(path, encoding="utf-8", errors="replace") as fh:
        for lineno, line in enumerate(fh, start=1):
            if lineno <= skiprows or not line.strip():
                continue
            fields = line.rstrip("\r\n").split(delimiter)
            if len(fields) != ncols:
                raise DataError(f"{path}:{lineno}: expected {ncols} columns, found {len(fields)}")
            for c in cols:
                try:
                    float(fields[c])
                except ValueError:
                    name = colnames[c] if colnames else f"column {c + 1}"
                    raise DataError(
                        f"{path}:{lineno}: {name} is {fields[c].strip()!r}, not a number"
                    ) from None
    raise DataError(f"{path}: could not be read as a numeric table ({exc})") from exc
