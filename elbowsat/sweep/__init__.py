"""Sweeps: grids and Monte-Carlo studies of scenarios, on local processes or a Dask cluster.

``elbowsat sweep SWEEP.toml`` from the command line; from Python::

    from elbowsat.sweep import load_sweep, load_table, run_sweep

    spec = load_sweep({"base": "planar_elbow_binding", "controllers": ["proposed", "slotine-li"],
                       "grid": {"trajectory.td": [0.4, 0.7]}})
    result = run_sweep(spec, "runs/my-sweep", workers=2)          # or scheduler="tcp://host:8786"
    rows = load_table(result.directory)                           # one dict per job

The modules: :mod:`~elbowsat.sweep.loading` (the file, read and checked),
:mod:`~elbowsat.sweep.spec` (the validated sweep and its jobs), :mod:`~elbowsat.sweep.draws`
(the ``[random]`` distributions), :mod:`~elbowsat.sweep.cases` (keys varied together),
:mod:`~elbowsat.sweep.analysis` (a per-job function of the run), :mod:`~elbowsat.sweep.jobs`
(one job in a worker),
:mod:`~elbowsat.sweep.backends` (the backends' base and ``Live``),
:mod:`~elbowsat.sweep.pool` (the package's one process pool, live or not),
:mod:`~elbowsat.sweep.dask_cluster` (Dask), :mod:`~elbowsat.sweep.table`
(``results.csv``), :mod:`~elbowsat.sweep.summary` (``summary.json``), :mod:`~elbowsat.sweep.run`
(the whole sweep) and :mod:`~elbowsat.sweep.figures` (matplotlib, imported when drawing).
"""

from elbowsat.sweep.analysis import load_analysis
from elbowsat.sweep.backends import Backend, Live, make_backend
from elbowsat.sweep.dask_cluster import DaskBackend
from elbowsat.sweep.draws import DISTRIBUTIONS
from elbowsat.sweep.jobs import Job, JobOutcome, run_job
from elbowsat.sweep.loading import load_sweep
from elbowsat.sweep.pool import ProcessPoolBackend
from elbowsat.sweep.run import SweepResult, run_sweep
from elbowsat.sweep.spec import SweepSpec
from elbowsat.sweep.summary import rms_ratios
from elbowsat.sweep.table import load_table, table_columns

__all__ = [
    "DISTRIBUTIONS",
    "Backend",
    "DaskBackend",
    "Job",
    "JobOutcome",
    "Live",
    "ProcessPoolBackend",
    "SweepResult",
    "SweepSpec",
    "load_analysis",
    "load_sweep",
    "load_table",
    "make_backend",
    "rms_ratios",
    "run_job",
    "run_sweep",
    "table_columns",
]
