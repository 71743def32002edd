"""Reading the user's motion files: CSV tables with a header, and ``.npz`` archives.

Every problem is a :class:`~smnn_pin.exceptions.MotionFileError` with one line that
names the file and what is wrong (missing file, not a CSV table, a missing or
repeated column, a value that is not a finite number, times not increasing).
"""

from __future__ import annotations

import csv
import hashlib
from pathlib import Path
from typing import Sequence

import numpy as np

from ..exceptions import MotionFileError


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes (recorded so a rerun knows it reads the same file)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def read_csv_table(path: str | Path) -> tuple[list[str], np.ndarray]:
    """A CSV file with a header row of names and rows of finite numbers.

    Returns:
        The column names (stripped) and the values (rows, columns).

    Raises:
        MotionFileError: Missing file, not text, no header, ragged rows, a value that is
            not a number or not finite, repeated column names, no data row.
    """
    p = Path(path)
    if not p.is_file():
        raise MotionFileError(str(p), "file does not exist")
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise MotionFileError(str(p), "is not a CSV file (not UTF-8 text)") from None
    rows = [row for row in csv.reader(text.splitlines()) if row and any(c.strip() for c in row)]
    rows = [row for row in rows if not row[0].lstrip().startswith("#")]
    if not rows:
        raise MotionFileError(str(p), "is empty: a header row of column names is expected")
    header = [c.strip() for c in rows[0]]
    if any(not c for c in header) or any(_is_number(c) for c in header):
        raise MotionFileError(
            str(p), f"is not a CSV table with a header of column names (first row: {','.join(header)})"
        )
    dup = sorted({c for c in header if header.count(c) > 1})
    if dup:
        raise MotionFileError(str(p), f"repeats the column(s) {dup}")
    if len(rows) < 2:
        raise MotionFileError(str(p), "has a header but no data row")
    data = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:]):
        line = i + 2
        if len(row) != len(header):
            raise MotionFileError(
                str(p), f"line {line} has {len(row)} values, the header has {len(header)} columns"
            )
        for j, cell in enumerate(row):
            try:
                value = float(cell)
            except ValueError:
                raise MotionFileError(
                    str(p), f"line {line}, column {header[j]}: {cell.strip()!r} is not a number"
                ) from None
            if not np.isfinite(value):
                raise MotionFileError(
                    str(p), f"line {line}, column {header[j]}: {cell.strip()} is not finite"
                )
            data[i, j] = value
    return header, data


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def require_columns(path: str | Path, header: Sequence[str], required: Sequence[str]) -> None:
    """Raise if a required column is missing."""
    missing = [c for c in required if c not in header]
    if missing:
        raise MotionFileError(str(path), f"misses the column(s) {missing}; its columns are {list(header)}")


def check_times(path: str | Path, t: np.ndarray, min_rows: int = 2) -> None:
    """Times must be finite and strictly increasing, with at least ``min_rows`` rows."""
    if t.size < min_rows:
        raise MotionFileError(str(path), f"needs at least {min_rows} rows, has {t.size}")
    if not np.all(np.isfinite(t)):
        raise MotionFileError(str(path), "column t has a value that is not finite")
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise MotionFileError(
            str(path), f"column t is not strictly increasing: row {k + 2} t = {t[k + 1]:g} after {t[k]:g}"
        )


def check_joint_names(path: str | Path, names: Sequence[str], valid: Sequence[str]) -> None:
    """Raise if a column names no joint of the model."""
    unknown = [n for n in names if n not in valid]
    if unknown:
        raise MotionFileError(
            str(path), f"unknown joint name(s) {unknown}; the model's joints are {list(valid)}"
        )


def read_npz_trajectory(path: str | Path) -> tuple[np.ndarray, np.ndarray, list[str] | None]:
    """An ``.npz`` with arrays ``t`` (N,) and ``q`` (N, n), optional ``joint_names`` (n,).

    Raises:
        MotionFileError: Not an npz, a missing array, wrong shapes, non-finite values.
    """
    p = Path(path)
    if not p.is_file():
        raise MotionFileError(str(p), "file does not exist")
    try:
        with np.load(p, allow_pickle=False) as data:
            arrays = {k: np.array(data[k]) for k in data.files}
    except Exception as err:  # numpy raises ValueError/OSError/BadZipFile on non-npz files
        raise MotionFileError(str(p), f"is not a readable .npz archive ({type(err).__name__})") from None
    require_columns(p, list(arrays), ["t", "q"])
    t = np.asarray(arrays["t"], dtype=float).ravel()
    q = np.asarray(arrays["q"], dtype=float)
    if q.ndim == 1:
        q = q[:, None]
    if q.ndim != 2 or q.shape[0] != t.size:
        raise MotionFileError(str(p), f"q must be (N, n) with N = len(t) = {t.size}, got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise MotionFileError(str(p), "q has a value that is not finite")
    names = [str(n) for n in arrays["joint_names"].ravel()] if "joint_names" in arrays else None
    if names is not None and len(names) != q.shape[1]:
        raise MotionFileError(str(p), f"joint_names has {len(names)} names, q has {q.shape[1]} columns")
    return t, q, names
