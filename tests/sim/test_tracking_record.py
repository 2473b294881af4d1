"""The tracking regression record: every default's effect on RMS ‖p‖, held to its recorded value.

Binding and free scenarios of the elbow, UR5 and Panda run ``proposed`` at its defaults (the
``[controller]`` table emptied: the sampling-aware rule, Λ from the move's demand), and Section 4
runs at the paper's gains, as shipped. Each RMS ‖p‖ must lie within :data:`TOLERANCE` of the value
in ``tests/data/tracking_record.json``. A change of a default that moves one updates the record in
the same commit (``PYTHONPATH=. python tests/data/record_tracking.py``), and says why in
CHANGELOG.md.

The tolerance, 1 %, catches a 5 % change. It is far above the numerics' spread: the numba kernel
and the numpy path agree to 1e-10 of each quantity's scale, and the same runs on Pinocchio 3.9 and
4.1 agree to the last printed digit; a saturated transient amplifies rounding, but not to 1 %.
"""

from __future__ import annotations

import json
import warnings
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest

import elbowsat
from elbowsat.sim import load_scenario

RECORD = Path(__file__).resolve().parents[1] / "data" / "tracking_record.json"
#: Largest relative change of a recorded RMS.
TOLERANCE = 0.01
#: Case → (shipped scenario, at the defaults: its [controller] table emptied).
CASES = {
    "section4_paper_gains": ("planar_elbow", False),
    "planar_elbow_free": ("planar_elbow", True),
    "planar_elbow_binding": ("planar_elbow_binding", True),
    "ur5_free": ("ur5", True),
    "ur5_binding": ("ur5_binding", True),
    "panda_free": ("panda", True),
    "panda_binding": ("panda_binding", True),
}


def run_case(name: str) -> dict:
    """The case's RMS ‖p‖ in rad, its status and the Λ it ran with (in a worker)."""
    scenario, defaults = CASES[name]
    data = load_scenario(scenario).to_dict()
    data["controller"] = "proposed"
    if defaults:
        data["controller_options"] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the binding scenarios warn that the path is infeasible, as they should
        result = elbowsat.Scenario.from_dict(data).run()
    metrics = result.metrics()
    return {
        "rms": metrics["rms_tracking_error"],
        "status": metrics["status"],
        "Lambda": result.info.controller_settings["gains"]["Lambda"],
    }


@pytest.fixture(scope="module")
def runs() -> dict[str, dict]:
    """Every case, run in two worker processes."""
    with ProcessPoolExecutor(2) as pool:
        return dict(zip(CASES, pool.map(run_case, CASES), strict=True))


def test_the_record_covers_every_case():
    assert set(json.loads(RECORD.read_text(encoding="utf-8"))["cases"]) == set(CASES)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CASES))
def test_the_rms_holds_its_recorded_value(runs, name):
    recorded = json.loads(RECORD.read_text(encoding="utf-8"))["cases"][name]
    got = runs[name]
    assert got["status"] == recorded["status"]
    assert got["rms"] == pytest.approx(recorded["rms"], rel=TOLERANCE), (
        f"{name}: RMS ‖p‖ {got['rms']:.6g} rad against the recorded {recorded['rms']:.6g} rad: a default moved it;"
        " record it again (tests/data/record_tracking.py) and say why in CHANGELOG.md"
    )


@pytest.mark.slow
def test_the_binding_elbow_runs_on_the_binding_lambda(runs):
    """planar_elbow_binding asks for several times ū: the rule's Λ is the binding value there, steeper on the others."""
    assert runs["planar_elbow_binding"]["Lambda"] == pytest.approx(5.0)
    for name in ("planar_elbow_free", "ur5_free", "panda_free"):
        assert runs[name]["Lambda"] > 5.0
    assert runs["section4_paper_gains"]["Lambda"] == pytest.approx(1.0)  # the paper's, given
