"""The command line: ``simulate``, ``compare``, ``robots`` and ``--version``, in-process and as a process.

Contract (``elbowsat/cli.py``): a run writes metrics.json, run.npz, scenario.json and Figs 2–6
into one folder and exits 0; a user error prints exactly one line ``elbowsat: error: ...`` on
stderr, writes nothing and exits 2; a diverged run is saved, reported in one line and exits 1.
"""

from __future__ import annotations

import json
import os
import re
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from conftest import CONTINUOUS_ELBOW_URDF, child_env

import elbowsat
from elbowsat.cli import main
from elbowsat.controllers import CONTROLLERS

METRIC_KEYS = {
    "robot": str,
    "controller": str,
    "steps": int,
    "duration": float,
    "rms_tracking_error": float,
    "max_tracking_error": float,
    "final_tracking_error": float,
    "max_abs_torque": list,
    "torque_limit": list,
    "limit_violations": int,
    "saturated_fraction": list,
    "diverged": bool,
    "wall_time_s": float,
}
RUN_ARRAYS = ("t", "q", "v", "q_d", "v_d", "u", "v_cmd", "delta", "eta", "theta_hat", "zeta_hat")
FIGURES = ("fig2_positions.png", "fig3_velocities.png", "fig4_controls.png", "fig5_estimates.png", "fig6_r_eta.png")
OVERLAYS = ("compare_tracking_error.png", "compare_torques.png", "compare_positions.png")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: The elbow's Section 4 bounds ū in N·m.
ELBOW_LIMIT = [13.0, 4.0]

#: A scenario that saturates on the elbow: the literal law diverges within ms (ERRATA 9).
DIVERGING_TOML = 'controller = "literal"\nduration = 2.0\n[trajectory]\ntd = 0.4\n'


# --- helpers ---------------------------------------------------------------------------------


def _run_process(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "elbowsat", *args],
        cwd=cwd,
        env=child_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def _assert_one_line_error(code: int, err: str, *fragments: str) -> str:
    """Exit 2 and exactly one stderr line ``elbowsat: error: ...`` holding every fragment."""
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, f"exit {code}, stderr: {err!r}"
    assert len(lines) == 1, f"expected one stderr line, got {lines!r}"
    assert lines[0].startswith("elbowsat: error: "), lines[0]
    for fragment in fragments:
        assert fragment in lines[0], f"{fragment!r} not in {lines[0]!r}"
    return lines[0]


def _assert_png(path: Path) -> None:
    """A real PNG: the signature, an IHDR chunk with a plausible size, and more than a blank image."""
    content = path.read_bytes()
    assert content[:8] == PNG_SIGNATURE, path
    assert content[12:16] == b"IHDR", path
    width, height = struct.unpack(">II", content[16:24])
    assert width >= 200 and height >= 150, (path, width, height)
    assert len(content) > 5_000, (path, len(content))


def _assert_run_folder(folder: Path, *, figures: bool, nq: int, nv: int) -> dict:
    """The run-folder contract; returns metrics.json."""
    names = {p.name for p in folder.iterdir() if not p.name.startswith(".")}
    assert {"metrics.json", "run.npz", "scenario.json"} <= names
    assert (set(FIGURES) <= names) if figures else not [n for n in names if n.endswith(".png")]
    assert not [p for p in folder.iterdir() if p.name.startswith(".")], "temporary files left behind"

    metrics = json.loads((folder / "metrics.json").read_text())
    for key, kind in METRIC_KEYS.items():
        assert key in metrics, key
        assert isinstance(metrics[key], kind), (key, metrics[key])
    assert len(metrics["torque_limit"]) == nv
    assert len(metrics["max_abs_torque"]) == nv and len(metrics["saturated_fraction"]) == nv

    with np.load(folder / "run.npz", allow_pickle=False) as run:
        for name in RUN_ARRAYS:
            assert name in run.files, name
            assert run[name].shape[0] == metrics["steps"], name
        assert run["q"].shape[1] == nq and run["q_d"].shape[1] == nq
        for name in ("v", "v_d", "u", "v_cmd", "delta", "eta"):
            assert run[name].shape[1] == nv, name
        u, limit = run["u"], np.array(metrics["torque_limit"])
        if u.size:
            assert np.all(np.abs(u) <= limit), "the applied torque left its bounds"
            np.testing.assert_allclose(metrics["max_abs_torque"], np.abs(u).max(axis=0))
        np.testing.assert_allclose(metrics["duration"], metrics["steps"] * float(np.diff(run["t"][:2])[0]))
    json.loads((folder / "scenario.json").read_text())
    if figures:
        for name in FIGURES:
            _assert_png(folder / name)
    return metrics


# --- simulate with no arguments ----------------------------------------------------------------


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    """``python -m elbowsat simulate`` in an empty folder, as a real process."""
    cwd = tmp_path_factory.mktemp("default_run")
    proc = _run_process(["simulate"], cwd)
    return proc, cwd


def test_simulate_without_arguments_exits_0(default_run):
    proc, _ = default_run
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.strip() == ""


def test_simulate_without_arguments_writes_one_run_folder(default_run):
    _, cwd = default_run
    assert [p.name for p in cwd.iterdir()] == ["runs"]
    folders = list((cwd / "runs").iterdir())
    assert len(folders) == 1 and folders[0].is_dir()
    _assert_run_folder(folders[0], figures=True, nq=2, nv=2)


def test_simulate_without_arguments_is_section4_and_converges(default_run):
    _, cwd = default_run
    (folder,) = (cwd / "runs").iterdir()
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["robot"] == "planar_elbow" and metrics["controller"] == "proposed"
    assert metrics["steps"] == 10_000 and metrics["duration"] == pytest.approx(10.0)
    assert metrics["torque_limit"] == ELBOW_LIMIT
    assert metrics["final_tracking_error"] <= 0.02
    assert metrics["limit_violations"] == 0 and metrics["diverged"] is False
    with np.load(folder / "run.npz", allow_pickle=False) as run:  # p recomputed from q and q_d (nq = nv)
        assert np.linalg.norm(run["q"][-1] - run["q_d"][-1]) == pytest.approx(metrics["final_tracking_error"])
        np.testing.assert_allclose(run["q_d"][-1], [1.0, 2.0], atol=1e-12)
    scenario = json.loads((folder / "scenario.json").read_text())
    assert scenario["robot"] == "planar_elbow" and scenario["duration"] == 10.0
    assert scenario["trajectory"]["td"] == 1.0 and scenario["plant"]["input_scaling"] == [1.3, 1.3]


def test_simulate_says_where_it_wrote(default_run):
    proc, cwd = default_run
    (folder,) = (cwd / "runs").iterdir()
    assert f"wrote {Path('runs') / folder.name}" in proc.stdout
    assert "metrics.json" in proc.stdout and "5 figures" in proc.stdout


def test_written_files_respect_the_umask(default_run):
    """Outputs are shared results: their mode follows the umask like any file the user writes."""
    _, cwd = default_run
    (folder,) = (cwd / "runs").iterdir()
    mask = os.umask(0)
    os.umask(mask)
    wanted = 0o666 & ~mask
    modes = {p.name: oct(p.stat().st_mode & 0o777) for p in folder.iterdir()}
    assert modes == {name: oct(wanted) for name in modes}


@pytest.mark.slow
def test_simulate_without_arguments_in_process(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["simulate"]) == 0
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    (folder,) = (tmp_path / "runs").iterdir()
    metrics = _assert_run_folder(folder, figures=True, nq=2, nv=2)
    assert metrics["final_tracking_error"] <= 0.02 and metrics["limit_violations"] == 0
    assert f"wrote {Path('runs') / folder.name}" in out


@pytest.mark.slow
def test_continuous_joint_urdf_runs_quietly(tmp_path):
    """Any fixed-base URDF (nq ≠ nv here) runs with the scenario's bounds and prints no warning."""
    urdf = _write(tmp_path / "continuous_elbow.urdf", CONTINUOUS_ELBOW_URDF)
    _write(tmp_path / "bounds.toml", "duration = 0.05\n[plant]\ntorque_limit = [13.0, 4.0]\n")
    proc = _run_process(["simulate", "bounds.toml", "--robot", str(urdf), "--out", "arm"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr.strip() == ""
    _assert_run_folder(tmp_path / "arm", figures=True, nq=4, nv=2)


def test_two_runs_get_two_folders(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    scenario = _write(tmp_path / "short.toml", "duration = 0.05\n")
    assert main(["simulate", str(scenario), "--no-figures"]) == 0
    assert main(["simulate", str(scenario), "--no-figures"]) == 0
    folders = sorted((tmp_path / "runs").iterdir())
    assert len(folders) == 2 and folders[0].name != folders[1].name


# --- options ---------------------------------------------------------------------------------


def test_out_writes_into_the_given_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    scenario = _write(tmp_path / "short.toml", "duration = 0.3\n")
    assert main(["simulate", str(scenario), "--out", "custom/nested"]) == 0
    out, _ = capsys.readouterr()
    metrics = _assert_run_folder(tmp_path / "custom" / "nested", figures=True, nq=2, nv=2)
    assert metrics["steps"] == 300
    assert not (tmp_path / "runs").exists()
    assert "wrote custom/nested" in out


def test_robot_ur5_without_figures(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    scenario = _write(tmp_path / "short.toml", "duration = 0.3\n")
    assert main(["simulate", str(scenario), "--robot", "ur5", "--no-figures", "--out", "ur5"]) == 0
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    metrics = _assert_run_folder(tmp_path / "ur5", figures=False, nq=6, nv=6)
    assert metrics["robot"] == "ur5" and metrics["steps"] == 300
    assert not list((tmp_path / "ur5").glob("*.png"))
    assert metrics["limit_violations"] == 0 and not metrics["diverged"]
    assert "figures" not in out


def test_controller_option_selects_the_controller(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    scenario = _write(tmp_path / "short.toml", "duration = 0.1\n")
    assert main(["simulate", str(scenario), "--controller", "pd-gravity", "--no-figures", "--out", "pd"]) == 0
    assert json.loads((tmp_path / "pd" / "metrics.json").read_text())["controller"] == "pd-gravity"


def test_robots_lists_the_three(capsys):
    assert main(["robots"]) == 0
    out, _ = capsys.readouterr()
    listed = [line.split()[0] for line in out.splitlines() if line.strip()]
    assert listed == list(elbowsat.ROBOTS)
    assert set(listed) == {"planar_elbow", "ur5", "panda"}


def test_version_as_a_process(tmp_path):
    proc = _run_process(["--version"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"elbowsat {elbowsat.__version__}"


def test_no_command_prints_help_and_exits_2(capsys):
    assert main([]) == 2
    out, _ = capsys.readouterr()
    assert "simulate" in out and "compare" in out


# --- bad inputs ------------------------------------------------------------------------------

FLOATING_URDF = CONTINUOUS_ELBOW_URDF.replace(
    '<joint name="shoulder" type="continuous">', '<joint name="shoulder" type="floating">'
)
ALL_CONTROLLERS = tuple(f"'{name}'" for name in CONTROLLERS)


def _bad_simulate(case: str, tmp_path: Path) -> tuple[list[str], tuple[str, ...]]:
    """The arguments of one bad ``simulate`` call and fragments its error line must hold."""
    if case == "unknown robot":
        return ["simulate", "--robot", "nope"], ("'nope'", "'planar_elbow'", "'ur5'", "'panda'")
    if case == "typo key":
        path = _write(tmp_path / "typo.toml", "duraton = 1.0\n")
        return ["simulate", str(path)], ("'duraton'", "did you mean 'duration'")
    if case == "wrong-length q0":
        path = _write(tmp_path / "q0.toml", "[trajectory]\nq0 = [0.0]\n")
        return ["simulate", str(path)], ("trajectory.q0", "2 entries")
    if case == "missing scenario":
        return ["simulate", str(tmp_path / "missing.toml")], ("not found", "missing.toml")
    if case == "unknown controller":
        return ["simulate", "--controller", "nope"], ("'nope'", *ALL_CONTROLLERS)
    if case == "no effort limits":
        path = _write(tmp_path / "continuous_elbow.urdf", CONTINUOUS_ELBOW_URDF)
        return ["simulate", "--robot", str(path)], ("effort limit", "'elbow'", "'shoulder'")
    if case == "floating joint":
        path = _write(tmp_path / "floating_elbow.urdf", FLOATING_URDF)
        return ["simulate", "--robot", str(path)], ("floating", "'shoulder'")
    if case == "no sampling-aware gain":
        path = _write(tmp_path / "slow.toml", "dt = 100.0\nduration = 1000.0\n")
        return ["simulate", str(path)], ("no sampling-aware K exists at dt = 100 s", "use dt ≤")
    if case == "invalid TOML":
        path = _write(tmp_path / "broken.toml", "duration = = 1\n")
        return ["simulate", str(path)], ("not valid TOML", "broken.toml")
    if case == "unwritable out":
        path = _write(tmp_path / "short.toml", "duration = 0.05\n")
        blocker = _write(tmp_path / "a_file", "")
        return ["simulate", str(path), "--out", str(blocker / "sub")], ("cannot write", str(blocker))
    if case == "non-number omega_n":
        path = _write(tmp_path / "ct.toml", '[controller]\nname = "computed-torque"\nomega_n = "fast"\n')
        return ["simulate", str(path)], ("omega_n",)
    if case == "non-number ka":
        path = _write(tmp_path / "sh.toml", '[controller]\nname = "sadegh-horowitz"\nka = "big"\n')
        return ["simulate", str(path)], ("ka",)
    raise AssertionError(case)


BAD_SIMULATE = (
    "unknown robot",
    "typo key",
    "wrong-length q0",
    "missing scenario",
    "unknown controller",
    "no effort limits",
    "floating joint",
    "no sampling-aware gain",
    "invalid TOML",
    "unwritable out",
    "non-number omega_n",
    "non-number ka",
)


@pytest.mark.parametrize("case", BAD_SIMULATE)
def test_bad_simulate_input_is_one_line_and_exit_2(case, tmp_path, monkeypatch, capfd):
    """capfd, not capsys: what C++ (urdfdom) writes to file descriptor 2 counts too."""
    monkeypatch.chdir(tmp_path)
    args, fragments = _bad_simulate(case, tmp_path)
    code = main(args)
    _, err = capfd.readouterr()
    _assert_one_line_error(code, err, *fragments)
    assert not (tmp_path / "runs").exists(), "a rejected run must not create a run folder"


@pytest.mark.slow
@pytest.mark.parametrize("case", ["unknown robot", "floating joint", "invalid TOML"])
def test_bad_simulate_input_as_a_process(case, tmp_path):
    args, fragments = _bad_simulate(case, tmp_path)
    proc = _run_process(args, tmp_path)
    _assert_one_line_error(proc.returncode, proc.stderr, *fragments)
    assert proc.stdout.strip() == ""


# --- a diverged run --------------------------------------------------------------------------


def test_diverged_run_is_saved_and_exits_1(tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    scenario = _write(tmp_path / "binding.toml", DIVERGING_TOML)
    code = main(["simulate", str(scenario), "--out", "div"])
    out, err = capfd.readouterr()
    assert code == 1
    assert "Traceback" not in err
    said = [line for line in (out + err).splitlines() if re.match(r"elbowsat: .*diverged", line)]
    assert len(said) == 1, said
    assert "saved in div" in said[0]
    folder = tmp_path / "div"
    for name in ("metrics.json", "run.npz", "scenario.json"):
        assert (folder / name).is_file(), name
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics["diverged"] is True
    assert 0 < metrics["steps"] < 2000
    assert metrics["divergence_reason"]
    result = elbowsat.load_result(folder)
    assert result.diverged and result.steps == metrics["steps"]
    assert np.isfinite(result.u).all()


# --- compare ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("value", "fragment"), [("", "--controllers is empty"), ("proposed,nope", "unknown controller 'nope'")]
)
def test_compare_bad_controller_list(value, fragment, tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    code = main(["compare", "--controllers", value])
    _, err = capfd.readouterr()
    _assert_one_line_error(code, err, fragment, *ALL_CONTROLLERS)
    assert list(tmp_path.iterdir()) == []


COMPARED = ("slotine-li", "oracle", "pd-gravity")


@pytest.fixture(scope="module")
def comparison(tmp_path_factory):
    """``python -m elbowsat compare`` on a short elbow scenario with a shared gain override."""
    cwd = tmp_path_factory.mktemp("compare")
    _write(cwd / "short.toml", "duration = 0.5\n[controller]\nK = [16.0, 3.5]\n")
    proc = _run_process(
        ["compare", "short.toml", "--controllers", ",".join(COMPARED), "--out", "cmp", "--workers", "2"], cwd
    )
    return proc, cwd / "cmp"


@pytest.mark.slow
def test_compare_exits_0_and_says_where(comparison):
    proc, _ = comparison
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "wrote cmp" in proc.stdout and "comparison.json" in proc.stdout


def test_compare_table_shows_each_runs_status(comparison):
    """The table's last column is the word of metrics.json (settled, not_settled, ...), never a bare "ok"."""
    proc, out = comparison
    rows = {row["controller"]: row for row in json.loads((out / "comparison.json").read_text())["controllers"]}
    lines = proc.stdout.splitlines()
    for name, row in rows.items():
        line = next(line for line in lines if f" {name} " in line)
        assert line.rstrip(" │|").split()[-1] == row["status"], (line, row["status"])
        assert " ok " not in line


@pytest.mark.slow
def test_compare_says_each_warning_once_on_one_line(tmp_path):
    """A warning every worker raises (an infeasible path) is one line, naming the controllers, no source line."""
    _write(tmp_path / "tight.toml", "duration = 0.3\n[trajectory]\ntd = 0.3\n")
    proc = _run_process(
        ["compare", "tight.toml", "--controllers", "pd-gravity,slotine-li", "--out", "cmp", "--no-figures"], tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    lines = [line for line in proc.stderr.splitlines() if "the bounds will bind" in line]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("elbowsat: warning: every controller: the desired path needs"), lines[0]
    assert "Warning:" not in proc.stderr and ".py:" not in proc.stderr, proc.stderr
    rows = json.loads((tmp_path / "cmp" / "comparison.json").read_text())["controllers"]
    assert all(any("the bounds will bind" in message for message in row["warnings"]) for row in rows)


def test_compare_writes_one_run_per_controller(comparison):
    _, out = comparison
    for name in COMPARED:
        assert (out / name / "metrics.json").is_file() and (out / name / "run.npz").is_file()
        result = elbowsat.load_result(out / name)
        assert result.info.controller == name and result.steps == 500
        metrics = json.loads((out / name / "metrics.json").read_text())
        assert set(METRIC_KEYS) <= set(metrics) and metrics["controller"] == name
    assert {p.name for p in out.iterdir() if p.is_dir()} == set(COMPARED)


def test_comparison_json(comparison):
    _, out = comparison
    content = json.loads((out / "comparison.json").read_text())
    rows = content["controllers"]
    assert [row["controller"] for row in rows] == list(COMPARED)
    for row in rows:
        assert "error" not in row and set(METRIC_KEYS) <= set(row)
        assert row["reference"] is (row["controller"] == "oracle")
        assert row["limit_violations"] == 0 and not row["diverged"]
    assert content["scenario"]["duration"] == 0.5 and content["scenario"]["robot"] == "planar_elbow"
    assert content["versions"]["elbowsat"] == elbowsat.__version__
    assert content["versions"]["pinocchio"] == str(pin.__version__)


def test_compare_shares_the_gain_override(comparison):
    """Fair tuning: each controller that has a K takes the scenario's K."""
    _, out = comparison
    for name in ("slotine-li", "pd-gravity"):
        settings = elbowsat.load_result(out / name).info.controller_settings
        assert settings["K"] == [16.0, 3.5], name
    assert elbowsat.load_result(out / "oracle").info.reference is True


def test_compare_overlay_figures(comparison):
    _, out = comparison
    for name in OVERLAYS:
        _assert_png(out / name)


def test_simulate_says_when_it_draws_the_figures(default_run):
    """Figures take seconds (about 15 s on UR5): the terminal says so while they draw (issue 22, item 9)."""
    proc, _ = default_run
    assert "elbowsat: drawing Figs 2–6" in proc.stdout
