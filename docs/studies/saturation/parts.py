"""The saturation study's sweeps, one per part where the controllers differ, and their records.

Every elbow part is the paper's Section 4 (ū of Table 1, w̄ = 0.01 N·m, seed 0) with its
``[controller]`` table (the paper's gains, which each controller takes as far as it knows them),
swept over t_d, ū (``plant.torque_limit``, the scale × Table 1), Ψ (``plant.input_scaling``), the
period Δt, q_f and Λ (``controller.Lambda``). The arms part is each shipped binding scenario with
t_d, the bounds and the payload swept. :func:`records` turns a sweep's rows, their analysis and
the kept runs into the study's records: one dict per run, keyed as the report reads them.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from elbowsat.sim import load_scenario
from elbowsat.sim.result import load_result
from elbowsat.sweep import Job, load_analysis, load_table
from elbowsat.sweep.table import metric_keys
from studies.saturation.config import (
    ARM_BOUNDS,
    ARM_CONTROLLERS,
    ARM_DURATION,
    ARM_PAYLOADS,
    ARM_SCENARIOS,
    ARM_TDS,
    BASE_DT,
    BASELINES,
    FAST_LAMBDA,
    GRID_DTS,
    GRID_DURATION,
    GRID_PSIS,
    GRID_SCALES,
    GRID_TDS,
    LITERAL_DURATION,
    LITERAL_SHOWN,
    LITERAL_TDS,
    PAPER_GAINS,
    SHOWN,
    SWEEP_LAMBDAS,
    U_BAR,
    WIDE_LAMBDAS,
    WIDE_QFS,
)

#: The per-job analysis of each kind of part (functions of :mod:`studies.saturation.measure`).
_MEASURE = "studies.saturation.measure:measure_"


class Part(NamedTuple):
    """One sweep of the study: its name (its folder), the part it belongs to, the sweep, what it keeps.

    Attributes:
        name: The sweep's folder name.
        part: ``grid``, ``literal``, ``wide`` or ``arms`` (how its records are keyed).
        sweep: The sweep, as :func:`elbowsat.sweep.load_sweep` reads it.
        keep: Which jobs' runs are kept for the figures (a predicate of the job), or None.
        fields: Record fields given by the part rather than by a swept key.
    """

    name: str
    part: str
    sweep: dict[str, Any]
    keep: Any = None
    fields: dict[str, Any] | None = None


def _limits(scales: tuple[float, ...]) -> list[list[float]]:
    return [[U_BAR[0] * scale, U_BAR[1] * scale] for scale in scales]


def _elbow(duration: float, dt: float = BASE_DT) -> dict[str, Any]:
    """The base of the elbow parts: Section 4 with the bounds of Table 1, Ψ = 1.3 I, t_d = 0.5 s."""
    return {
        "duration": duration,
        "dt": dt,
        "trajectory": {"td": 0.5, "qf": [1.0, 2.0]},
        "plant": {"torque_limit": list(U_BAR), "input_scaling": [1.3, 1.3], "disturbance": 0.01},
        "controller_options": dict(PAPER_GAINS),
    }


def _cell_grid(**extra: list[Any]) -> dict[str, list[Any]]:
    """The grid's (t_d, ū, Ψ) axes, then ``extra``."""
    return {
        "trajectory.td": list(GRID_TDS),
        "plant.torque_limit": _limits(GRID_SCALES),
        "plant.input_scaling": [[psi, psi] for psi in GRID_PSIS],
        **extra,
    }


def _shown(job: Job) -> bool:
    """The grid's drawn cell (t_d, ū scale, ψ) = :data:`SHOWN` at Δt = 1 ms."""
    values = job.swept
    return (
        values["trajectory.td"] == SHOWN[0]
        and values["plant.torque_limit"] == _limits((SHOWN[1],))[0]
        and values["plant.input_scaling"] == [SHOWN[2], SHOWN[2]]
        and values.get("dt", BASE_DT) == BASE_DT
    )


def _literal_shown(job: Job) -> bool:
    return bool(job.swept["trajectory.td"] == LITERAL_SHOWN)


def _arm_base(name: str) -> dict[str, Any]:
    values = copy.deepcopy(load_scenario(name).to_dict())
    values["controller_options"] = {}
    values["duration"] = ARM_DURATION
    return values


def parts() -> list[Part]:
    """Every sweep of the study (540 runs), the longest first."""
    elbow = _MEASURE + "elbow"
    wide_qfs = {"trajectory.qf": [list(qf) for qf in WIDE_QFS]}
    out = [
        Part(
            "grid-dt",
            "grid",
            {
                "base": _elbow(GRID_DURATION),
                "controllers": ["proposed"],
                "grid": {"dt": [dt for dt in GRID_DTS if dt != BASE_DT], **_cell_grid()},
                "analysis": elbow,
            },
        ),
        Part(
            "grid",
            "grid",
            {
                "base": _elbow(GRID_DURATION),
                "controllers": ["proposed", *BASELINES, "oracle"],
                "grid": _cell_grid(),
                "analysis": elbow,
            },
            _shown,
        ),
        Part(
            "grid-fast",
            "grid",
            {
                "base": _elbow(GRID_DURATION),
                "controllers": ["proposed", *BASELINES],
                "grid": _cell_grid(**{"controller.Lambda": [FAST_LAMBDA]}),
                "analysis": elbow,
            },
            _shown,
        ),
        Part(
            "literal-proposed",
            "literal",
            {
                "base": _elbow(10.0),
                "controllers": ["proposed"],
                "grid": {"trajectory.td": list(LITERAL_TDS)},
                "analysis": elbow,
            },
            _literal_shown,
        ),
        Part(
            "wide",
            "wide",
            {
                "base": _elbow(GRID_DURATION),
                "controllers": ["proposed", *BASELINES],
                "grid": _cell_grid(**wide_qfs, **{"controller.Lambda": list(WIDE_LAMBDAS)}),
                "analysis": _MEASURE + "wide",
            },
        ),
        Part(
            "wide-lambda",
            "wide",
            {
                "base": _elbow(GRID_DURATION),
                "controllers": ["proposed"],
                "grid": _cell_grid(
                    **wide_qfs, **{"controller.Lambda": [lam for lam in SWEEP_LAMBDAS if lam not in WIDE_LAMBDAS]}
                ),
                "analysis": _MEASURE + "wide",
            },
        ),
        Part(
            "wide-oracle",
            "wide",
            {
                "base": _elbow(GRID_DURATION),
                "controllers": ["oracle"],
                "grid": _cell_grid(**wide_qfs),
                "analysis": _MEASURE + "wide",
            },
        ),
        *(
            Part(
                f"arms-{name}",
                "arms",
                {
                    "base": _arm_base(name),
                    "controllers": list(ARM_CONTROLLERS),
                    "grid": {
                        "trajectory.td": list(ARM_TDS),
                        "plant.torque_limit": [
                            [bound * x for x in load_scenario(name).data["plant"]["torque_limit"]]
                            for bound in ARM_BOUNDS
                        ],
                        "plant.payload": list(ARM_PAYLOADS),
                    },
                    "analysis": _MEASURE + "arm",
                },
                fields={"scenario": name},
            )
            for name in ARM_SCENARIOS
        ),
        Part(
            "literal",
            "literal",
            {
                "base": _elbow(LITERAL_DURATION),
                "controllers": ["literal"],
                "grid": {"trajectory.td": list(LITERAL_TDS)},
                "analysis": elbow,
            },
            _literal_shown,
        ),
    ]
    return out


def _record(part: Part, row: dict[str, Any], analysis: dict[str, Any], folder: Path) -> dict[str, Any]:
    """One run as the report reads it: the part's keys, the metrics, the analysis, the kept series."""
    metrics = {key: row[key] for key in metric_keys()}
    td = row["trajectory.td"]
    record: dict[str, Any] = {"part": part.part, **(part.fields or {}), "td": td, "controller": row["controller"]}
    if part.part == "arms":
        limits = part.sweep["grid"]["plant.torque_limit"]
        record["bound"] = ARM_BOUNDS[limits.index(row["plant.torque_limit"])]
        record["payload"] = row["plant.payload"]
    elif part.part in ("grid", "wide"):
        record["scale"] = GRID_SCALES[_limits(GRID_SCALES).index(row["plant.torque_limit"])]
        record["psi"] = row["plant.input_scaling"][0]
        record["Lambda"] = row.get("controller.Lambda")
        if part.part == "grid":
            record["dt"] = row.get("dt", BASE_DT)
        else:
            record["qf"] = tuple(row["trajectory.qf"])
    record["values_dt"] = row.get("dt", part.sweep["base"].get("dt", BASE_DT))
    record["metrics"] = metrics
    record.update(analysis)
    if "proposed" in analysis:  # the in-sample loop gain against time, as arrays
        times, gains = analysis["proposed"]["gain_trace"]
        record["proposed"] = {**analysis["proposed"], "gain_trace": (np.array(times), np.array(gains))}
    run = folder / "runs" / row["job_id"]
    if run.is_dir():
        result = load_result(run)
        record["series"] = {**result.arrays(), "limit": result.torque_limit}
    return record


def records(part: Part, folder: Path) -> list[dict[str, Any]]:
    """The records of one part's sweep folder."""
    analysis = load_analysis(folder)
    return [_record(part, row, analysis.get(row["job_id"], {}), folder) for row in load_table(folder)]
