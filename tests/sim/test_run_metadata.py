"""A run folder is input: its metadata and a comparison's ``comparison.json`` are validated (issue 21).

``RunInfo.from_dict`` (``elbowsat/sim/run_info.py``) types every key of a run's metadata and
``check_scenario`` (``elbowsat/sim/result.py``) validates the scenario it holds with the scenario's
own schema; ``replay`` keeps a comparison's runs inside its
folder. Each malformed folder is one line and exit 2 from ``elbowsat replay``, never a traceback.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import elbowsat
from elbowsat.cli import main
from elbowsat.compare import compare

SHORT = {"duration": 0.05}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("meta") / "run"
    elbowsat.Scenario.from_dict(SHORT).run().save(folder)
    return folder


@pytest.fixture(scope="module")
def comparison_dir(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("meta") / "cmp"
    compare(elbowsat.Scenario.from_dict(SHORT), ["proposed", "oracle"], folder, workers=1)
    return folder


def _with_meta(run_dir: Path, folder: Path, edit: dict[str, Any]) -> Path:
    """A copy of ``run_dir`` whose metadata has ``edit`` (a dotted key ``scenario.x`` edits the scenario)."""
    with np.load(run_dir / "run.npz", allow_pickle=False) as archive:
        meta = json.loads(str(archive["meta"]))
        series = {name: archive[name] for name in archive.files if name != "meta"}
    for key, value in edit.items():
        head, _, tail = key.partition(".")
        if tail:
            meta[head][tail] = value
        else:
            meta[key] = value
    folder.mkdir()
    np.savez(folder / "run.npz", meta=np.array(json.dumps(meta)), **series)
    return folder


def _replay_is_one_line(target: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> str:
    page = tmp_path / "page.html"
    assert main(["replay", str(target), "--html", str(page)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("elbowsat: error: ") and "Traceback" not in err, err
    assert not page.exists()
    return err


BAD_META = {
    "robot_list": ({"robot": ["x"]}, "metadata key 'robot' must be a string"),
    "scenario_list": ({"scenario": [1, 2]}, "metadata key 'scenario' must be a table"),
    "locked_joints_5": ({"scenario.locked_joints": 5}, "'locked_joints' must be a list of strings"),
    "scenario_unknown_key": ({"scenario.wobble": 1}, "unknown scenario key 'wobble'"),
    "scenario_dt_text": ({"scenario.dt": "fast"}, "'dt' must be"),
    "controller_number": ({"controller": 3}, "metadata key 'controller' must be a string"),
    "urdf_path_list": ({"urdf_path": [1]}, "metadata key 'urdf_path' must be a string"),
    "joint_names_numbers": ({"joint_names": [1, 2]}, "'joint_names' must be a list of strings"),
}


@pytest.mark.parametrize("name", sorted(BAD_META))
def test_a_run_with_malformed_metadata_is_one_line(name, run_dir, tmp_path, capsys):
    edit, expected = BAD_META[name]
    target = _with_meta(run_dir, tmp_path / "bad", edit)
    assert expected in _replay_is_one_line(target, tmp_path, capsys)
    with pytest.raises(elbowsat.ElbowsatError, match="rerun the simulation"):
        elbowsat.load_result(target)


def _with_comparison(comparison_dir: Path, folder: Path, edit: Any) -> Path:
    shutil.copytree(comparison_dir, folder)
    path = folder / "comparison.json"
    content = json.loads(path.read_text())
    edit(content)
    path.write_text(json.dumps(content))
    return folder


def _outside(content: dict[str, Any]) -> None:
    content["controllers"][0]["controller"] = "../../elsewhere/run"


BAD_COMPARISONS = {
    "scenario_list": (lambda c: c.__setitem__("scenario", [1]), "metadata key 'scenario' must be a table"),
    "scenario_bad_key": (lambda c: c["scenario"].__setitem__("locked_joints", 5), "must be a list of strings"),
    "run_outside": (_outside, "which is not a folder inside"),
    "run_dot_dot": (lambda c: c["controllers"][0].__setitem__("controller", ".."), "which is not a folder inside"),
    "run_number": (lambda c: c["controllers"][0].__setitem__("controller", 7), "which is not a folder inside"),
    "controllers_text": (lambda c: c.__setitem__("controllers", "proposed"), "cannot read"),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(BAD_COMPARISONS))
def test_a_malformed_comparison_is_one_line(name, comparison_dir, tmp_path, capsys):
    edit, expected = BAD_COMPARISONS[name]
    target = _with_comparison(comparison_dir, tmp_path / "cmp", edit)
    assert expected in _replay_is_one_line(target, tmp_path, capsys)


def test_a_comparison_s_symlinked_run_is_not_followed_out_of_its_folder(comparison_dir, tmp_path, capsys):
    target = _with_comparison(comparison_dir, tmp_path / "cmp", lambda c: None)
    elsewhere = tmp_path / "elsewhere"
    shutil.move(str(target / "oracle"), elsewhere)
    (target / "oracle").symlink_to(elsewhere, target_is_directory=True)
    page = tmp_path / "page.html"
    assert main(["replay", str(target), "--html", str(page)]) == 0
    assert "oracle" not in page.read_text().split("<title>")[1].split("</title>")[0]
