"""The studies of docs/, run through the sweep engine (:mod:`elbowsat.sweep`).

Each study builds its sweeps here, and each sweep names a per-job analysis in this package
(``analysis = "studies.<study>:<function>"``), which the sweep's workers import: the generators
``docs/make_*.py`` put ``docs/`` on ``sys.path`` (the spawned pool workers inherit it).
"""
