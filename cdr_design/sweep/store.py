"""The results folder of a study: ``points.csv``, ``study.json``, ``points.parquet``.

``points.csv`` is the record a rerun resumes from.  While a study runs, each finished
point is appended as whole lines by one ``write`` on a file opened for appending, then
``fsync``-ed: a sweep killed at any moment leaves every finished point on disk and at
most one torn last line, which the reader drops (a row is taken only when its line
ends in a newline and has every column).  When the study ends the file is rewritten
atomically (a temporary file renamed into place) with one row per point in the study's
order.  A rerun reuses every row whose outcome is in :data:`columns.REUSABLE` (not an
internal error, not a point lost with its workers).

A folder holds one study: ``study.json`` records the hash of the study's point keys
and columns (:func:`study_id`), and a rerun into a folder of another study is refused
(exit 2) rather than mixed in.  A run holds the folder's lock (:data:`LOCK`), so two
runs cannot write one folder at once.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
from pathlib import Path
from typing import Any, Iterable

from cdr_design.errors import OutputError, SpecError
from cdr_design.files import read_input_file
from cdr_design.files import (append_durably, check_output_path, cut_torn_line, exclusive_lock,
                              write_bytes_atomic)
from cdr_design.sweep.columns import FLOAT, INT, KEY, MEASURED, REUSABLE, column_type

__all__ = ["Store", "POINTS_CSV", "POINTS_PARQUET", "STUDY_JSON", "study_id", "columns_of", "read_rows",
           "STUDY_FORMAT"]

POINTS_CSV = "points.csv"
POINTS_PARQUET = "points.parquet"
STUDY_JSON = "study.json"
STUDY_FORMAT = "cdr-sweep-study/1"
#: The lock file a run holds in its results folder.
LOCK = ".cdr-sweep.lock"


def columns_of(varied: tuple[str, ...]) -> tuple[str, ...]:
    """Every column of a study's table, in order."""
    return (KEY,) + tuple(varied) + tuple(name for name, _ in MEASURED)


def study_id(keys: Iterable[str], columns: tuple[str, ...]) -> str:
    """SHA-256 of the point keys (in order) and the columns: the same study, or not."""
    h = hashlib.sha256()
    h.update(json.dumps(list(columns)).encode())
    for key in keys:
        h.update(key.encode() + b"\n")
    return h.hexdigest()


def _cell(value: Any) -> str:
    """A cell's text: floats as their shortest round-trip repr; text on one line (a row
    is one line, so that a torn row can only be the last line)."""
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return " ".join(str(value).split()) if isinstance(value, str) and not str(value).isprintable() else str(value)


def _typed(name: str, text: str) -> Any:
    if text == "":
        return None
    kind = column_type(name)
    if kind is FLOAT:
        return float(text)
    if kind is INT:
        return int(text)
    return text


def _lines(rows: Iterable[dict], columns: tuple[str, ...]) -> bytes:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    for row in rows:
        writer.writerow([_cell(row.get(c)) for c in columns])
    return buf.getvalue().encode("utf-8")


def read_rows(path: Path, columns: tuple[str, ...] | None = None) -> list[dict]:
    """The complete rows of a points.csv (a torn last line is dropped), typed by column.

    Raises
    ------
    OutputError
        The file is not a points.csv of these ``columns`` (field ``-o``).
    """
    data = _read(path)
    end = data.rfind(b"\n")
    text = data[: end + 1].decode("utf-8", errors="replace") if end >= 0 else ""
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    if header is None:
        return []
    if columns is not None and tuple(header) != columns:
        raise OutputError("-o", f"{path} has other columns than this study's ({', '.join(header[:6])}, ...): "
                                "it holds another study's results; choose another -o folder or remove it")
    out = []
    for cells in reader:
        if len(cells) != len(header):
            continue  # a line torn by a kill, or edited: not a result
        try:
            out.append({name: _typed(name, cell) for name, cell in zip(header, cells)})
        except ValueError:
            continue
    return out


#: Largest results table read: a million points of a few hundred bytes each, with room.
MAX_TABLE_BYTES = 4 * 1024 ** 3


def _read(path: Path) -> bytes:
    return read_input_file(path, "results table", MAX_TABLE_BYTES)


class Store:
    """A study's results folder, opened for one run (see the module docstring)."""

    def __init__(self, folder: Path, columns: tuple[str, ...], ident: str):
        self.folder, self.columns, self.ident = Path(folder), columns, ident

    @property
    def csv_path(self) -> Path:
        return self.folder / POINTS_CSV

    def check(self) -> None:
        """Refuse a folder that is a file or holds another study (before anything is run).

        Raises
        ------
        OutputError
            Field ``-o`` (exit 2).
        """
        f = self.folder
        if f.is_symlink():
            raise OutputError("-o", f"{str(f)!r} is a symbolic link (to {os.readlink(f)!r}): name the folder "
                                    "itself, so that the results are written where they are said to be")
        if f.exists() and not f.is_dir():
            raise OutputError("-o", f"{str(f)!r} exists and is not a folder: expected a results folder")
        parent = next((p for p in f.absolute().parents if p.exists()), None)
        if parent is not None and not parent.is_dir():
            raise OutputError("-o", f"{str(f)!r} cannot be created: {str(parent)!r} is not a folder")
        if f.is_dir():  # each file we read or write is a regular file or a new path
            for name in (POINTS_CSV, STUDY_JSON, POINTS_PARQUET):
                check_output_path(f / name, "-o")
        info = f / STUDY_JSON
        if info.exists():
            try:
                stored = json.loads(read_input_file(info, "results record").decode()).get("study_id")
            except (SpecError, OSError, ValueError, AttributeError):
                stored = None
            if stored != self.ident:
                raise OutputError("-o", f"{str(f)!r} holds the results of another study (its {STUDY_JSON} "
                                        "names other points): choose another -o folder, or remove it to "
                                        "start again")
        elif self.csv_path.exists():
            read_rows(self.csv_path, self.columns)  # refuses other columns

    def done(self) -> dict[str, dict]:
        """The reusable rows already in the folder, by key (the last row of a key wins)."""
        if not self.csv_path.exists():
            return {}
        return {r[KEY]: r for r in read_rows(self.csv_path, self.columns) if r.get("outcome") in
                {o.value for o in REUSABLE}}

    def open(self) -> None:
        """Create the folder, take its lock, and write points.csv's header when absent.

        Raises
        ------
        OutputError
            Field ``-o``: another cdr-sweep run holds the folder's lock (two runs into
            one folder would interleave their rows), or the folder cannot be written.
        """
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            self._lock()
            self.check()  # again, under the lock: a run that just finished may have written study.json
            if not self.csv_path.exists() or self.csv_path.stat().st_size == 0:
                write_bytes_atomic(self.csv_path, lambda fh: fh.write(_lines([dict(zip(self.columns, self.columns))],
                                                                             self.columns)), "-o")
            else:
                self._repair()
        except OSError as exc:
            raise OutputError("-o", f"cannot write the results folder {str(self.folder)!r}: "
                                    f"{exc.strerror or exc}") from None

    def _lock(self) -> None:
        """An exclusive lock on ``.cdr-sweep.lock`` for as long as this process runs (the
        kernel releases it when the process ends, however it ends)."""
        if getattr(self, "_lock_file", None) is not None:
            return
        try:
            self._lock_file = exclusive_lock(self.folder / LOCK)
        except BlockingIOError:
            raise OutputError("-o", f"another cdr-sweep run is writing {str(self.folder)!r} (it holds "
                                    f"{LOCK}): wait for it to finish, or choose another -o folder") from None

    def close(self) -> None:
        """Release the folder's lock."""
        fh = getattr(self, "_lock_file", None)
        if fh is not None:
            fh.close()
            self._lock_file = None

    def _repair(self) -> None:
        """Cut a torn last line (no newline), so that the next append starts a line."""
        cut_torn_line(self.csv_path, _read(self.csv_path))

    def append(self, rows: list[dict]) -> None:
        """Append whole rows: one ``write`` of complete lines, then ``fsync``."""
        if not rows:
            return
        append_durably(self.csv_path, _lines(rows, self.columns))

    def rewrite(self, rows: list[dict]) -> Path:
        """points.csv as the study's table: these rows, in order, written atomically."""
        header = dict(zip(self.columns, self.columns))
        return write_bytes_atomic(self.csv_path, lambda fh: fh.write(_lines([header] + rows, self.columns)), "-o")

    def previous_record(self) -> dict:
        """The study.json already in the folder (without its format and id), or {}."""
        try:
            info = json.loads(read_input_file(self.folder / STUDY_JSON, "results record").decode())
        except (SpecError, OSError, ValueError):
            return {}
        if not isinstance(info, dict):
            return {}
        return {k: v for k, v in info.items() if k not in ("format", "study_id")}

    def write_study(self, info: dict) -> Path:
        info = {"format": STUDY_FORMAT, "study_id": self.ident} | info
        text = json.dumps(info, indent=2, default=str) + "\n"
        return write_bytes_atomic(self.folder / STUDY_JSON, lambda fh: fh.write(text.encode()), "-o")

    def write_parquet(self, rows: list[dict]) -> Path | None:
        """points.parquet (typed columns) when pyarrow is installed; None when it is not."""
        try:
            import pyarrow as pa
            import pyarrow.parquet as pq
        except ImportError:
            return None
        kinds = {FLOAT: pa.float64(), INT: pa.int64()}
        schema = pa.schema([(c, kinds.get(column_type(c), pa.string())) for c in self.columns])
        table = pa.Table.from_pylist([{c: r.get(c) for c in self.columns} for r in rows], schema=schema)
        buf = pa.BufferOutputStream()
        pq.write_table(table, buf)
        data = buf.getvalue().to_pybytes()
        return write_bytes_atomic(self.folder / POINTS_PARQUET, lambda fh: fh.write(data), "-o")
