"""The saturation study's constants: the grids of its parts, the fit windows, the paper's gains."""

from __future__ import annotations

from pathlib import Path

from elbowsat.sim import load_scenario

DOCS = Path(__file__).resolve().parents[2]
BEGIN, END = "<!-- study:begin -->", "<!-- study:end -->"
PAGE = DOCS / "saturation-study.md"
FIGURES = DOCS / "figures" / "study"
DPI = 90
WORKERS = 2

#: Bounds ū of Table 1, N·m; the grid scales them.
U_BAR = (13.0, 4.0)
#: Part 1: the t_d at which ``literal`` is run, and the one drawn.
LITERAL_TDS = (0.4, 0.5, 0.6, 0.8)
LITERAL_SHOWN = 0.6
LITERAL_DURATION = 1.0  # s; it diverges within tens of ms
#: Part 2: the grid.
GRID_TDS = (0.35, 0.5, 0.7)
GRID_SCALES = (0.75, 1.0)
GRID_PSIS = (0.8, 1.3)
GRID_DTS = (0.0005, 0.001, 0.002)
GRID_DURATION = 8.0
BASE_DT = 0.001  # the baselines run at this period only
BASELINES = ("slotine-li", "sadegh-horowitz")
#: Parts 3–5: the binding scenario drawn (t_d, ū scale, ψ).
SHOWN = (0.5, 1.0, 1.3)
#: Part 5: the faster error dynamics given to every controller but the oracle.
FAST_LAMBDA = 5.0
#: Windows after the bounds release over which decay rates are fitted, in s after the release.
ETA_WINDOW = (0.05, 0.5)
P_EARLY = (0.05, 0.5)
P_LATE = (2.0, 4.0)
#: ‖p‖ below this [rad] is left out of the fits (the disturbance floor of the oracle is ~1e-5 rad).
P_FLOOR = 2e-4
#: Part 6: UR5 and Panda, the shipped binding scenarios with t_d, the bounds and the payload varied.
ARM_SCENARIOS = ("ur5_binding", "panda_binding")
ARM_TDS = (0.4, 0.6)
ARM_BOUNDS = (0.8, 1.0)
ARM_PAYLOADS = (1.0, 3.0)
ARM_DURATION = 5.0
ARM_CONTROLLERS = ("proposed", *BASELINES, "oracle")
#: Part 7: a wider elbow set (final configurations too) and the Λ given to every controller that has one.
WIDE_QFS = ((1.0, 2.0), (2.0, 1.0), (1.5, 1.5))
WIDE_LAMBDAS = (1.0, 5.0)
SWEEP_LAMBDAS = (1.0, 2.0, 3.0, 5.0, 8.0)  # ``proposed`` only, for its RMS against Λ
#: The per-scenario target of the issue on the ratio to the better baseline.
TARGET_EACH = 0.85
#: The paper's gains, from the Section 4 scenario's [controller] table (the elbow's defaults are the generic ones).
PAPER_GAINS = load_scenario("planar_elbow").data["controller_options"]
