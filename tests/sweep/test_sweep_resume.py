"""Resume survives byte damage to ``results.csv`` (``elbowsat/sweep/table.py``, issue 21).

On resume the table is read with a strict parser (:func:`~elbowsat.sweep.table.parse_line`): the
rows that parse are kept, every other line (an unterminated quote that used to swallow the next row,
NUL bytes that passed the resume and then broke ``load_table``, a job id twice) is moved to
``results.rejected.csv``, named in one warning, and its job is rerun; a job id never appears twice.
A hypothesis test damages the table's bytes at random.
"""

from __future__ import annotations

import csv
import json
import shutil
import warnings
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from elbowsat.cli import main
from elbowsat.exceptions import ElbowsatWarning
from elbowsat.sweep import load_sweep, load_table
from elbowsat.sweep.table import REJECTED_FILE, RESULTS_FILE, ResultTable, parse_line, table_columns

SWEEP = 'controllers = ["oracle", "pd-gravity"]\nseeds = 3\n[base]\nduration = 0.02\n'


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """A finished sweep of 6 jobs."""
    folder = tmp_path_factory.mktemp("resume")
    (folder / "sweep.toml").write_text(SWEEP)
    assert (
        main(["sweep", str(folder / "sweep.toml"), "--out", str(folder / "out"), "--no-figures", "--workers", "1"]) == 0
    )
    return folder


def _damaged(finished: Path, tmp_path: Path, damage) -> Path:
    shutil.copy(finished / "sweep.toml", tmp_path / "sweep.toml")
    shutil.copytree(finished / "out", tmp_path / "out")
    table = tmp_path / "out" / RESULTS_FILE
    lines = table.read_bytes().splitlines(keepends=True)
    table.write_bytes(b"".join(damage(lines)))
    return tmp_path / "out"


def _middle(edit):
    return lambda lines: [*lines[:2], edit(lines[2]), *lines[3:]]


DAMAGES = {
    "unterminated_quote": _middle(lambda line: b'"' + line),
    "forty_nul_bytes": _middle(lambda line: line[:10] + b"\0" * 40 + line[10:]),
    "not_utf8": _middle(lambda line: line[:5] + b"\xff\xfe" + line[5:]),
    "cells_missing": _middle(lambda line: line[: len(line) // 2] + b"\n"),
    "broken_json_cell": _middle(lambda line: line.replace(b'"[', b'"[[', 1)),
    "unknown_job_id": _middle(lambda line: b"x" + line),
    "job_twice": lambda lines: [*lines, lines[1]],
    "empty_job_id": _middle(lambda line: b"," + line.split(b",", 1)[1]),
    "damaged_header": lambda lines: [lines[0][:4] + b"\0" + lines[0][4:], *lines[1:]],
    "renamed_column": lambda lines: [lines[0].replace(b"job_id", b"job_ie", 1), *lines[1:]],
    "garbage_line": lambda lines: [*lines[:3], b"\x00\x01garbage,,\n", *lines[3:]],
    # a digit inside a quoted cell turned into a carriage return (a flip hypothesis found: "1" ^ "<" = "\r")
    "carriage_return_in_a_cell": _middle(
        lambda line: line.replace(b'"[1', b'"[\r', 1) if b'"[1' in line else b"\r" + line
    ),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(DAMAGES))
def test_a_damaged_table_resumes_to_every_job_once(name, finished, tmp_path, capsys):
    out = _damaged(finished, tmp_path, DAMAGES[name])
    assert main(["sweep", str(tmp_path / "sweep.toml"), "--out", str(out), "--no-figures", "--workers", "1"]) == 0
    err = capsys.readouterr().err
    warned = [line for line in err.splitlines() if REJECTED_FILE in line]
    assert len(warned) == 1 and "Traceback" not in err, err
    with (out / RESULTS_FILE).open(newline="") as handle:
        ids = [row[0] for row in list(csv.reader(handle))[1:]]
    jobs = {job.job_id for job in load_sweep(tmp_path / "sweep.toml").jobs()}
    assert len(ids) == len(set(ids)) and set(ids) == jobs
    assert {row["job_id"] for row in load_table(out)} == jobs
    summary = json.loads((out / "summary.json").read_text())
    assert summary["done"] == summary["jobs"] == len(jobs) and summary["missing"] == 0
    assert (out / REJECTED_FILE).stat().st_size > 0


def test_an_intact_table_resumes_without_a_warning(finished, tmp_path, capsys):
    out = _damaged(finished, tmp_path, lambda lines: lines)
    assert main(["sweep", str(tmp_path / "sweep.toml"), "--out", str(out), "--no-figures", "--workers", "1"]) == 0
    assert "warning" not in capsys.readouterr().err and not (out / REJECTED_FILE).exists()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    st.lists(
        st.tuples(
            st.integers(0, 10**6), st.sampled_from(["flip", "insert", "delete"]), st.binary(min_size=1, max_size=8)
        ),
        min_size=1,
        max_size=6,
    )
)
def test_any_byte_damage_leaves_a_table_of_distinct_well_formed_rows(finished, tmp_path_factory, edits):
    """Random bytes flipped, inserted or deleted: the table reopened holds only rows that parse, each job once."""
    folder = tmp_path_factory.mktemp("fuzz")
    shutil.copy(finished / "out" / RESULTS_FILE, folder / RESULTS_FILE)
    data = bytearray((folder / RESULTS_FILE).read_bytes())
    for position, kind, payload in edits:
        at = position % (len(data) + 1)
        if kind == "flip" and at < len(data):
            data[at] ^= payload[0] or 1
        elif kind == "insert":
            data[at:at] = payload
        else:
            del data[at : at + len(payload)]
    (folder / RESULTS_FILE).write_bytes(bytes(data))
    columns = table_columns([])
    original = {row["job_id"] for row in load_table(finished / "out")}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ElbowsatWarning)
        table = ResultTable(folder, columns, repair_header=True)  # as run_sweep opens it
    with table:
        done = set(table.done)
    lines = (folder / RESULTS_FILE).read_bytes().splitlines(keepends=True)
    assert parse_line(lines[0], None) == columns
    rows = [parse_line(line, columns) for line in lines[1:]]
    assert all(row is not None for row in rows)
    ids = [row[0] for row in rows if row is not None]
    assert len(ids) == len(set(ids)) and set(ids) == done
    assert len(done & original) >= len(original) - len(edits) * 2 - 1  # a damage costs a row or two, no more
    load_table(folder)


def test_a_damaged_analysis_journal_skips_its_bad_lines(tmp_path):
    """analysis.jsonl is read back by the studies: a damaged line was a JSONDecodeError."""
    from elbowsat.sweep.analysis import ANALYSIS_FILE, load_analysis

    good = json.dumps({"job_id": "a", "analysis": {"x": 1}})
    (tmp_path / ANALYSIS_FILE).write_bytes(
        b"\n".join(
            [good.encode(), b'{"job_id": "b", "analy\0', b"\xff\xfe", b"[1, 2]", b'{"job_id": 3}', b'{"job_id": "c"']
        )
    )
    assert load_analysis(tmp_path) == {"a": {"x": 1}}
