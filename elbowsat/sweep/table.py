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
import warnings
from collections.abc import Container, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from elbowsat._io import atomic_write, output_file
from elbowsat.exceptions import ElbowsatWarning, SweepError
from elbowsat.sweep.analysis import ANALYSIS_FILE

__all__ = [
    "ERRORS_FILE",
    "REJECTED_FILE",
    "RESULTS_FILE",
    "ResultTable",
    "load_table",
    "metric_keys",
    "parse_cell",
    "parse_line",
    "read_rows",
    "table_columns",
]

RESULTS_FILE = "results.csv"
#: Seconds between two fsyncs of the table.
FSYNC_INTERVAL = 0.25
ERRORS_FILE = "errors.jsonl"
#: Where the lines of results.csv that do not parse are moved on resume.
REJECTED_FILE = "results.rejected.csv"
#: Columns that hold text, never parsed as numbers.
_TEXT = ("job_id", "controller", "status", "robot")


def metric_keys() -> list[str]:
    """The keys of ``metrics.json``, read from :meth:`SimulationResult.metrics` itself."""
    from elbowsat.sim.result import SimulationResult

    empty = SimulationResult.from_arrays({"t": np.zeros(0)})
    return list(empty.metrics())


def table_columns(swept: Sequence[str], timing: bool = False) -> list[str]:
    """``job_id``, ``controller``, ``seed``, the swept keys, the metrics, ``status``, ``wall_time_s``.

    A ``timing`` sweep's two :data:`~elbowsat.sweep.timing.TIMING_COLUMNS` come before ``status``.
    """
    from elbowsat.sweep.timing import TIMING_COLUMNS

    head = ["job_id", "controller", "seed", *swept]
    tail = [*(TIMING_COLUMNS if timing else ()), "status", "wall_time_s"]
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
        jobs: The sweep's job ids; on resume, a row of another id (a damaged one) is set aside.
        repair_header: Take a header other than ``columns`` for damage, set it aside and rewrite it
            (the caller knows the folder is this sweep's, by the same versions), instead of refusing.

    Attributes:
        done: The job ids of the rows already in the table.

    Raises:
        SweepError: If an existing table has another header (another sweep or version), without
            ``repair_header``.
    """

    def __init__(
        self,
        directory: str | os.PathLike[str],
        columns: Sequence[str],
        *,
        analysis: bool = False,
        jobs: Container[str] | None = None,
        repair_header: bool = False,
    ) -> None:
        self.path = Path(directory) / RESULTS_FILE
        self.columns = list(columns)
        self.jobs = jobs
        self.repair_header = repair_header
        self.done: set[str] = set()
        if self.path.exists() or self.path.is_symlink():
            output_file(self.path)  # a regular file (a link's target), never a device
            self.done = self._resume()
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        self._errors = _open_journal(self.path.with_name(ERRORS_FILE))
        self._analysis = _open_journal(self.path.with_name(ANALYSIS_FILE)) if analysis else None
        self._synced = time.monotonic()
        if os.fstat(self._fd).st_size == 0:
            self._write(_line(self.columns))
            self.sync()

    def _resume(self) -> set[str]:
        """The job ids of the rows that parse; the table is rewritten without the others, kept aside.

        A row cut short by a killed process is dropped. Any other line that is not one well-formed row
        (damaged bytes: a NUL, an unterminated quote, a wrong number of cells, a cell that does not
        parse), repeats a job id or names a job not in :attr:`jobs` is moved to :data:`REJECTED_FILE`,
        named in one warning; its job is rerun.
        """
        size = _whole_lines(self.path)
        if size != self.path.stat().st_size:  # a row cut short by a killed process
            os.truncate(self.path, size)
        with self.path.open("rb") as source:
            lines = source.readlines()
        if not lines:
            return set()
        header = parse_line(lines[0], None)
        if header is not None and header != self.columns and self.repair_header:
            header = None  # this sweep's folder, by these versions: the header was damaged
        if header is not None and header != self.columns:
            raise SweepError(
                f"{self.path} has other columns than this sweep (another version of elbowsat?):"
                " pass --overwrite or choose another --out"
            )
        done: dict[str, bytes] = {}
        rejected = [] if header is not None else [lines[0]]
        for line in lines[1:]:
            row = parse_line(line, self.columns)
            if row is None or row[0] in done or (self.jobs is not None and row[0] not in self.jobs):
                rejected.append(line)
            else:
                done[row[0]] = line
        if rejected:
            aside = self.path.with_name(REJECTED_FILE)
            with open(output_file(aside), "ab") as handle:
                handle.writelines(line if line.endswith(b"\n") else line + b"\n" for line in rejected)
            kept = [_line(self.columns).encode("utf-8"), *done.values()]
            atomic_write(self.path, lambda handle: handle.writelines(kept))
            warnings.warn(
                f"{self.path}: {len(rejected)} line{'s' if len(rejected) != 1 else ''} did not parse as rows of this"
                f" sweep (damaged bytes, a job twice or an unknown job); moved to {aside}, their jobs are rerun",
                ElbowsatWarning,
                stacklevel=3,
            )
        return set(done)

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


def parse_line(line: bytes, columns: Sequence[str] | None) -> list[str] | None:
    r"""The cells of one line of the table, or None if it is not one well-formed row.

    Strict: UTF-8 with no NUL byte and no carriage return (the table ends its rows with ``\n`` and no
    cell holds a line break, so a ``\r`` is damage, and one that other readers would take as a line
    end), one CSV record with no stray quote, and with ``columns``, one cell per column, a job id, a
    controller and a status, and every cell parsing as its column's value.
    """
    if b"\0" in line or b"\r" in line or not line.endswith(b"\n"):
        return None
    try:
        records = list(csv.reader([line.decode("utf-8")], strict=True))
    except (UnicodeDecodeError, csv.Error):
        return None
    if len(records) != 1:
        return None
    cells = records[0]
    if columns is None:
        return cells
    if len(cells) != len(columns):
        return None
    try:
        values = {column: parse_cell(column, text) for column, text in zip(columns, cells, strict=True)}
    except (ValueError, RecursionError):  # a JSON cell that does not parse
        return None
    if not all(isinstance(values.get(key), str) for key in ("job_id", "controller", "status")):
        return None
    return cells


def read_rows(directory: str | os.PathLike[str]) -> Iterator[dict[str, str]]:
    """The table's rows as text, one at a time; a line that is not a well-formed row is skipped."""
    path = Path(directory) / RESULTS_FILE
    if not path.exists():
        return
    with path.open("rb") as raw:
        header = parse_line(raw.readline(), None)
        if header is None:
            return
        for line in raw:
            cells = parse_line(line, header)
            if cells is not None:
                yield dict(zip(header, cells, strict=True))


def load_table(directory: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """The table's rows with their values parsed (numbers, lists, booleans, None)."""
    return [{key: parse_cell(key, text) for key, text in row.items()} for row in read_rows(directory)]


def finite_or_none(value: float) -> float | None:
    """``value``, or None when it is not finite (for strict JSON)."""
    return value if math.isfinite(value) else None
