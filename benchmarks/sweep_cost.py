"""The CPU cost of a sweep's jobs, run one after the other in this process.

    PYTHONPATH=. python benchmarks/sweep_cost.py [SWEEP.toml]      # default: examples/sweep_small.toml
    PYTHONPATH=. python benchmarks/sweep_cost.py --driver [SWEEP.toml]  # default: examples/sweep.toml

For each job it measures the CPU time (``time.process_time``, which does not count the time the
process waits for a core on a loaded machine) of ``elbowsat.sweep.run_job``, which covers the
build, the run and the metrics. It prints the mean per controller, and the same mean as a number
of ``pinocchio.rnea`` calls on the base robot, timed in this process. Then it prints what 10⁶
such jobs need in core-hours. The sweep engine's own overhead per job (the pool, the table's
fsync) is measured by ``elbowsat sweep`` itself, in ``summary.json``: ``this_run.jobs_per_s``.

With ``--driver`` it measures instead the CPU time the driver spends per job on the first 2000
jobs: generating the job (the scenario validated, the job id hashed), pickling it, and appending a
row to a table.
"""

from __future__ import annotations

import pickle
import statistics
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import pinocchio as pin

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from elbowsat.sim import Scenario  # noqa: E402
from elbowsat.sweep import load_sweep, run_job  # noqa: E402
from elbowsat.sweep.table import ResultTable, table_columns  # noqa: E402


def rnea_seconds(robot: str, calls: int = 20000) -> float:
    model = Scenario.from_dict({"robot": robot}).build().robot.model
    data = model.createData()
    q, v, a = pin.neutral(model), np.zeros(model.nv), np.zeros(model.nv)
    tic = time.process_time()
    for _ in range(calls):
        pin.rnea(model, data, q, v, a)
    return (time.process_time() - tic) / calls


def driver(path: Path, count: int = 2000) -> None:
    spec = load_sweep(path)
    tic = time.process_time()
    jobs = [job for _, job in zip(range(count), spec.jobs(), strict=False)]
    generate = (time.process_time() - tic) / len(jobs)
    tic = time.process_time()
    for job in jobs:
        pickle.loads(pickle.dumps(job))
    dumps = (time.process_time() - tic) / len(jobs)
    row = run_job(jobs[0]).row
    with tempfile.TemporaryDirectory() as folder, ResultTable(folder, table_columns(spec.swept_keys)) as table:
        tic = time.process_time()
        for i, job in enumerate(jobs):
            table.append({**row, "job_id": f"{i:016x}", **job.swept})
        append = (time.process_time() - tic) / len(jobs)
    print(
        f"{path.name}, {len(jobs)} jobs: generate {generate * 1e3:.3f} ms/job, pickle {dumps * 1e3:.3f} ms/job,"
        f" append {append * 1e3:.3f} ms/row: {(generate + dumps + append) * 1e3:.2f} ms/job in the driver"
    )


def main() -> None:
    if "--driver" in sys.argv:
        args = [a for a in sys.argv[1:] if a != "--driver"]
        driver(Path(args[0]) if args else ROOT / "examples" / "sweep.toml")
        return
    path = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "examples" / "sweep_small.toml"
    spec = load_sweep(path)
    costs: dict[str, list[float]] = defaultdict(list)
    steps = set()
    for job in spec.jobs():
        tic = time.process_time()
        outcome = run_job(job)
        costs[job.controller].append(time.process_time() - tic)
        steps.add(outcome.row.get("steps"))
    rnea = rnea_seconds(spec.base.get("robot", "planar_elbow"))
    every = [c for values in costs.values() for c in values]
    print(f"{path.name}: {len(every)} jobs, {sorted(s for s in steps if s)} samples each; rnea {rnea * 1e6:.2f} µs")
    for name, values in costs.items():
        mean = statistics.mean(values)
        print(f"  {name:16s} {mean:7.3f} CPU-s/job  = {mean / rnea:10.3g} rnea calls")
    mean = statistics.mean(every)
    print(f"  {'all':16s} {mean:7.3f} CPU-s/job  = {mean / rnea:10.3g} rnea calls")
    hours = 1e6 * mean / 3600
    print(f"10^6 such jobs: {hours:.0f} core-hours: {hours / 64:.1f} h on 64 cores, {hours / 512:.1f} h on 512 cores")


if __name__ == "__main__":
    main()
