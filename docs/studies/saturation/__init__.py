"""The numerical saturation study (docs/saturation-study.md), run through the sweep engine.

- :mod:`.config`: the study's constants (grids, windows, the paper's gains);
- :mod:`.parts`: the study's sweeps, one per part, and their rows turned into records;
- :mod:`.measure`: what each run measures beyond its metrics (in the sweep's workers);
- :mod:`.figures`: the figures;
- :mod:`.report`, :mod:`.report_loop`, :mod:`.report_arms`, :mod:`.report_recovery`: the markdown.

``python docs/make_saturation_study.py`` runs it.
"""
