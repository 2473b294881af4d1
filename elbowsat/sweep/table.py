"""The sweep's table, ``results.csv``: one row per job, appended atomically row by row.

Each row is written with one ``write`` of the whole line to a file opened for appending (no
buffer in between), so a row is either in the file or not; the file is fsynced at most every
:data:`FSYNC_INTERVAL` seconds and when it is closed (an fsync per row would cost ~4 ms a row
and cap a large cluster at a few hundred jobs/s). A process killed in the middle of a write can
leave a partial last line; :class:`ResultTable` drops it when the table is opened again, and
that job is rerun. A machine that loses power loses at most the rows of the last interval,
which are rerun the same way.

Cells: numbers as Python writes them (``repr``, exact round trip; ``nan`` for NaN), lists and
booleans as JSON text (``[0.5, 1.0]``, ``true``), None as an empty cell.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from elbowsat.exceptions import SweepError
from elbowsat.sweep.analysis import ANALYSIS_FILE

__all__ = [
    "ERRORS_FILE",
    "RESULTS_FILE",
    "ResultTable",
    "load_table",
    "metric_keys",
    "parse_cell",
    "read_rows",
    "table_columns",
]

RESULTS_FILE = "results.csv"
#: Seconds between two fsyncs of the table.
FSYNC_INTERVAL = 0.25
ERRORS_FILE = "errors.jsonl"
#: Columns that hold text, never parsed as numbers.
_TEXT = ("job_id", "controller", "status", "robot")


def metric_keys() -> list[str]:
    """The keys of ``metrics.json``, read from :meth:`SimulationResult.metrics` itself."""
    from elbowsat.sim.result import SimulationResult

    empty = SimulationResult(
        series={"t": np.zeros(0), "p": np.zeros((0, 0)), "u": np.zeros((0, 0))}, meta={"torque_limit": []}
    )
    return list(empty.metrics())


def table_columns(swept: Sequence[str]) -> list[str]:
    """``job_id``, ``controller``, ``seed``, the swept keys, the metrics, ``status``, ``wall_time_s``."""
    head = ["job_id", "controller", "seed", *swept]
    tail = ["status", "wall_time_s"]
    return [*head, *(key for key in metric_keys() if key not in head and key not in tail), *tail]


def format_cell(value: Any) -> str:
    """A value as its cell text."""
    if value is None:
        return ""
    if isinstance(value, bool) or isinstance(value, (list, tuple, dict)):
        return json.dumps(value)
    if isinstance(value, float):
        return repr(value)
    return str(value).replace("\n", " ")


def parse_cell(column: str, text: str) -> Any:
    """A cell's text as a value: the inverse of the table's formatting."""
    if text == "":
        return None
    if column in _TEXT:
        return text
    if text[0] in "[{" or text in ("true", "false"):
        return json.loads(text)
    try:
        return int(text)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        return text


def _line(values: Sequence[str]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(values)
    return buffer.getvalue()


def _whole_lines(path: Path) -> int:
    """Size of the file up to its last newline (a trailing partial line is not counted)."""
    with path.open("rb") as handle:
        end = handle.seek(0, os.SEEK_END)
        while end > 0:
            start = max(0, end - 65536)
            handle.seek(start)
            chunk = handle.read(end - start)
            newline = chunk.rfind(b"\n")
            if newline >= 0:
                return start + newline + 1
            end = start
    return 0


def _open_journal(path: Path) -> int:
    """A ``.jsonl`` journal opened for appending, a trailing partial line (a killed writer) dropped."""
    if path.exists():
        size = _whole_lines(path)
        if size != path.stat().st_size:
            os.truncate(path, size)
    return os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)


class ResultTable:
    """``results.csv`` opened for appending; on open, the rows already there are read.

    Args:
        directory: The sweep's folder.
        columns: The header (:func:`table_columns`).
        analysis: Also keep ``analysis.jsonl`` (a sweep with an ``analysis``).

    Attributes:
        done: The job ids of the rows already in the table.

    Raises:
        SweepError: If an existing table has another header (another sweep or version).
    """

    def __init__(self, directory: str | os.PathLike[str], columns: Sequence[str], *, analysis: bool = False) -> None:
        self.path = Path(directory) / RESULTS_FILE
        self.columns = list(columns)
        self.done: set[str] = set()
        if self.path.exists():
            size = _whole_lines(self.path)
            if size != self.path.stat().st_size:  # a row cut short by a killed process
                os.truncate(self.path, size)
            with self.path.open(newline="", encoding="utf-8") as handle:
                reader = csv.reader(handle)
                header = next(reader, None)
                if header is not None and header != self.columns:
                    raise SweepError(
                        f"{self.path} has other columns than this sweep (another version of elbowsat?):"
                        " pass --overwrite or choose another --out"
                    )
                self.done = {row[0] for row in reader if row}
                if header is None:
                    os.truncate(self.path, 0)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        self._errors = _open_journal(self.path.with_name(ERRORS_FILE))
        self._analysis = _open_journal(self.path.with_name(ANALYSIS_FILE)) if analysis else None
        self._synced = time.monotonic()
        if os.fstat(self._fd).st_size == 0:
            self._write(_line(self.columns))
            self.sync()

    def _write(self, text: str, fd: int | None = None) -> None:
        data = text.encode("utf-8")
        target = self._fd if fd is None else fd
        written = os.write(target, data)
        while written < len(data):  # a short write: finish the line
            written += os.write(target, data[written:])
        if time.monotonic() - self._synced > FSYNC_INTERVAL:
            self.sync()

    def sync(self) -> None:
        """Flush the table and the error journal to the disk."""
        for fd in (self._fd, self._errors, self._analysis):
            if fd is not None:
                os.fsync(fd)
        self._synced = time.monotonic()

    def append(self, row: dict[str, Any], error: str | None = None, analysis: str | None = None) -> None:
        """Append one row; before it, a failed job's message and the line of the analysis.

        The message goes to ``errors.jsonl``, the analysis' line to ``analysis.jsonl``.
        """
        if analysis is not None and self._analysis is not None:
            self._write(analysis, self._analysis)
        if error is not None:
            self._write(json.dumps({"job_id": row["job_id"], "error": error}) + "\n", self._errors)
        self._write(_line([format_cell(row.get(column)) for column in self.columns]))
        self.done.add(str(row["job_id"]))

    def close(self) -> None:
        """Flush and close the files."""
        try:
            self.sync()
        except OSError:
            pass
        for fd in (self._fd, self._errors, self._analysis):
            try:
                if fd is not None:
                    os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> ResultTable:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_rows(directory: str | os.PathLike[str]) -> Iterator[dict[str, str]]:
    """The table's rows as text, one at a time (a trailing partial line is skipped)."""
    path = Path(directory) / RESULTS_FILE
    if not path.exists():
        return
    with path.open("rb") as raw:
        lines = (line.decode("utf-8") for line in raw if line.endswith(b"\n"))
        yield from csv.DictReader(lines)


def load_table(directory: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The table's rows with their values parsed (numbers, lists, booleans, None)."""
    return [{key: parse_cell(key, text) for key, text in row.items()} for row in read_rows(directory)]


def finite_or_none(value: float) -> float | None:
    """``value``, or None when it is not finite (for strict JSON)."""
    return value if math.isfinite(value) else None
