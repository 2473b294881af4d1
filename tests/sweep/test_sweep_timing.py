"""The controller's compute per sample against ``pinocchio.rnea``, timed in the same job (elbowsat.sweep.timing).

No figure of time is asserted (the machine's load sets it): the tests check that the timer counts
every sample, leaves the run unchanged to the last bit, and reaches the sweep's rows and the
benchmark's scores.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from elbowsat.sim import Scenario
from elbowsat.sweep import load_sweep, load_table, run_sweep
from elbowsat.sweep.jobs import run_job
from elbowsat.sweep.table import table_columns
from elbowsat.sweep.timing import TIMING_COLUMNS, ControllerTimer


@pytest.mark.parametrize("controller", ["proposed", "pid-antiwindup", "oracle"])
def test_the_timer_counts_every_sample_and_leaves_the_run_unchanged(controller: str) -> None:
    scenario = Scenario.from_dict({"duration": 0.05}, controller=controller)
    plain = scenario.run()
    setup = scenario.build()
    timer = ControllerTimer(setup.controller, setup.robot.model)
    timed = scenario.run(setup=setup)
    assert timer.calls == timed.info.simulated_steps == 50  # warm_up's compiling sample is not counted
    for name, series in plain.arrays().items():
        np.testing.assert_array_equal(getattr(timed, name), series, err_msg=name)
    assert timer.per_sample_s is not None and timer.per_sample_s > 0
    assert timer.rnea_ratio is not None and math.isfinite(timer.rnea_ratio) and timer.rnea_ratio > 0
    assert timer.row() == dict(zip(TIMING_COLUMNS, (timer.per_sample_s, timer.rnea_ratio), strict=True))


@pytest.mark.slow
def test_a_timed_sweep_has_the_timing_columns_and_an_untimed_one_does_not(tmp_path: Path) -> None:
    sweep = {"base": {"duration": 0.05}, "controllers": ["proposed", "oracle"]}
    timed = load_sweep({**sweep, "timing": True})
    assert all(job.timed for job in timed.jobs()) and not any(job.timed for job in load_sweep(sweep).jobs())
    assert timed.fingerprint() != load_sweep(sweep).fingerprint()  # a timed sweep's folder is its own
    assert table_columns([], timing=True)[-4:] == [*TIMING_COLUMNS, "status", "wall_time_s"]
    assert not set(TIMING_COLUMNS) & set(table_columns([]))

    result = run_sweep(timed, tmp_path / "timed", workers=1, figures=False)
    rows = load_table(result.directory)
    assert len(rows) == 2
    for row in rows:
        assert row["controller_s_per_sample"] > 0 and row["controller_rnea_ratio"] > 0
    untimed = run_job(next(load_sweep(sweep).jobs()))
    assert not set(TIMING_COLUMNS) & set(untimed.row)
