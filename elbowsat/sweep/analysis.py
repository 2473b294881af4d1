"""A sweep's per-job analysis: a function of the run, called in the worker, kept beside the table.

The metrics of ``results.csv`` are what every job reports. A study that needs more from each run
(a replay of the controller along the record, a fit over a window of the series) names a
function in the sweep file::

    analysis = "mypackage.study:measure"      # module:function, importable by every worker

The function is called in the worker, after the run, as ``measure(scenario, result)`` with the
job's :class:`~elbowsat.sim.scenario.Scenario` and its :class:`~elbowsat.sim.result.SimulationResult`,
and returns a dict of JSON values (numpy arrays and scalars are converted). Each job's dict is
one line of ``analysis.jsonl`` (``{"job_id": ..., "analysis": {...}}``), written before the
job's row, so a row in the table always has its analysis; :func:`load_analysis` reads them back.
The series themselves never travel: only what the function returns. A function that raises
makes the job's row ``error`` with its message.
"""

from __future__ import annotations

import importlib
import json
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from elbowsat.exceptions import SweepError

__all__ = ["ANALYSIS_FILE", "analysis_line", "load_analysis", "resolve_analysis"]

ANALYSIS_FILE = "analysis.jsonl"


def resolve_analysis(reference: str) -> Callable[..., Mapping[str, Any]]:
    """The function named ``module:function`` (dots allowed in both parts).

    Raises:
        SweepError: If the reference is malformed, its module cannot be imported, or it names no
            callable.
    """
    module_name, sep, attribute = reference.partition(":") if isinstance(reference, str) else ("", "", "")
    if not (sep and module_name and attribute):
        raise SweepError(
            f"sweep key 'analysis' must name a function as 'module:function' (such as 'mystudy:measure'),"
            f" got {reference!r}"
        )
    try:
        target: Any = importlib.import_module(module_name)
    except ImportError as exc:
        raise SweepError(
            f"analysis {reference!r}: cannot import {module_name!r} ({exc}): put it on the workers' PYTHONPATH"
        ) from exc
    for part in attribute.split("."):
        target = getattr(target, part, None)
    if not callable(target):
        raise SweepError(f"analysis {reference!r}: {module_name} has no function {attribute!r}")
    return target


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"an analysis must return JSON values, got {type(value).__name__}")


def analysis_line(job_id: str, values: Mapping[str, Any]) -> str:
    """One line of ``analysis.jsonl`` (NaN and ∞ written as Python's json writes them)."""
    return json.dumps({"job_id": job_id, "analysis": dict(values)}, default=_plain) + "\n"


def load_analysis(directory: str | os.PathLike[str]) -> dict[str, dict[str, Any]]:
    """Each job's analysis by ``job_id`` (the last line of a job wins: a rerun job writes again).

    A line cut short by a killed process, or damaged (bytes that are not one JSON record with a
    ``job_id`` and an ``analysis``), is not a record and is skipped.
    """
    path = Path(directory) / ANALYSIS_FILE
    found: dict[str, dict[str, Any]] = {}
    if not path.is_file():
        return found
    with path.open(encoding="utf-8", errors="replace") as handle:
        for line in handle:
            if not line.endswith("\n"):
                continue
            try:
                record = json.loads(line)
            except (ValueError, RecursionError):
                continue
            if isinstance(record, dict) and isinstance(record.get("job_id"), str) and "analysis" in record:
                found[record["job_id"]] = record["analysis"]
    return found
