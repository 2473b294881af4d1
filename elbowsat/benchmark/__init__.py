"""``elbowsat benchmark``: every controller tuned with the same budget on training moves, scored on held-out ones.

From the command line, ``elbowsat benchmark SPEC.toml --out DIR``; from Python::

    from elbowsat.benchmark import load_benchmark, run_benchmark

    result = run_benchmark("examples/benchmark.toml", "runs/benchmark", workers=2)
    print(result.report.read_text())

The modules, one concept each: :mod:`~elbowsat.benchmark.spec` (the file, docs/benchmark-spec.md),
:mod:`~elbowsat.benchmark.tasks` (the random moves and plants of the three sets, their regimes),
:mod:`~elbowsat.benchmark.objective` (a run's cost), :mod:`~elbowsat.benchmark.tuning` (optuna, the same
budget for all, pruned over tasks), :mod:`~elbowsat.benchmark.adoption` (validation: the defaults or a
tuned trial), :mod:`~elbowsat.benchmark.convergence` (best-so-far curves, the spread across tuning
seeds), :mod:`~elbowsat.benchmark.sweeps` (the jobs' identity, stale rows reused), :mod:`~elbowsat.benchmark.scoring`
(ratios to the optimum), :mod:`~elbowsat.benchmark.stats` (bootstrap intervals, paired comparisons),
:mod:`~elbowsat.benchmark.decision` (a cell's winner, or the controllers that are level),
:mod:`~elbowsat.benchmark.report` (``report.md``), :mod:`~elbowsat.benchmark.run` (the whole benchmark)
and :mod:`~elbowsat.benchmark.command` (the CLI). The tuned gains it writes,
``tuned/<robot>/<controller>.toml``, are the files that ``--gains`` reads (:mod:`elbowsat.sim.gains_file`).
optuna is imported only when tuning runs; the figures are in :mod:`elbowsat.viz.benchmark`.
"""

from elbowsat.benchmark.run import BenchmarkResult, run_benchmark
from elbowsat.benchmark.spec import BenchmarkSpec, load_benchmark
from elbowsat.benchmark.tasks import Task

__all__ = [
    "BenchmarkResult",
    "BenchmarkSpec",
    "Task",
    "load_benchmark",
    "run_benchmark",
]
