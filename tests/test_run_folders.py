"""Run folders never lose or mix results (``elbowsat/_io.py: RunFolder``, ``elbowsat simulate/compare --out``).

A run is built under a temporary name beside its target and renamed into place at the end. A
non-empty ``--out`` is refused (exit 2, nothing touched) unless ``--overwrite``, which replaces
the folder as a whole. Two writers on one folder are real ``python -m elbowsat`` processes
started by the test; so are the read-only folders (a child that drops root to ``nobody``) and the
full disk (a child under ``RLIMIT_FSIZE``, where a write fails with EFBIG as it would with ENOSPC).
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import child_env

import elbowsat
from elbowsat._io import RunFolder
from elbowsat.cli import main
from elbowsat.exceptions import OutputError

#: A short elbow run (0.3 s, 300 samples): enough to write every file of a run folder.
SHORT = "duration = 0.3\n"
DATA_FILES = {"metrics.json", "run.npz", "scenario.json"}
FIGURES = {"fig2_positions.png", "fig3_velocities.png", "fig4_controls.png", "fig5_estimates.png", "fig6_r_eta.png"}


def _popen(args: list[str], cwd: Path, **kwargs: object) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "elbowsat", *args],
        cwd=cwd,
        env=child_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,  # type: ignore[call-overload]
    )


def _digest(folder: Path) -> dict[str, str]:
    """File name → SHA-256 of every file in ``folder`` (recursively)."""
    return {
        str(path.relative_to(folder)): hashlib.sha256(path.read_bytes()).hexdigest()
        for path in sorted(folder.rglob("*"))
        if path.is_file()
    }


def _leftovers(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith(".") and p.name.endswith((".partial", ".old")))


def _one_error_line(err: str, *fragments: str) -> str:
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("elbowsat: error: "), lines
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


def _consistent_run(folder: Path, scenario: bool = True) -> dict[str, object]:
    """The folder holds one run: metrics.json, run.npz (and scenario.json) agree with each other."""
    run = elbowsat.load_result(folder)
    metrics = json.loads((folder / "metrics.json").read_text())
    assert metrics == json.loads(json.dumps(run.metrics() | {"wall_time_s": metrics["wall_time_s"]}))
    assert metrics["controller"] == run.info.controller
    if scenario:
        written = json.loads((folder / "scenario.json").read_text())
        assert written == run.info.scenario and written["controller"] == metrics["controller"]
    return metrics


@pytest.fixture
def scenario_file(tmp_path: Path) -> Path:
    path = tmp_path / "short.toml"
    path.write_text(SHORT, encoding="utf-8")
    return path


def test_a_second_run_into_a_full_folder_is_refused_and_touches_nothing(tmp_path, scenario_file, capsys):
    out = tmp_path / "R"
    assert main(["simulate", str(scenario_file), "--no-figures", "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == DATA_FILES
    before = _digest(out)
    capsys.readouterr()
    code = main(["simulate", str(scenario_file), "--controller", "pd-gravity", "--no-figures", "--out", str(out)])
    _one_error_line(capsys.readouterr().err, str(out), "not empty", "--overwrite")
    assert code == 2
    assert _digest(out) == before
    assert _leftovers(tmp_path) == []


def test_overwrite_replaces_the_folder_as_a_whole(tmp_path, scenario_file, capsys):
    out = tmp_path / "R"
    assert main(["simulate", str(scenario_file), "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == DATA_FILES | FIGURES
    (out / "notes.txt").write_text("mine")
    code = main(
        ["simulate", str(scenario_file), "--controller", "pd-gravity", "--no-figures", "--out", str(out), "--overwrite"]
    )
    assert code == 0
    assert {p.name for p in out.iterdir()} == DATA_FILES  # no figure, no file of the old run
    assert _consistent_run(out)["controller"] == "pd-gravity"
    assert _leftovers(tmp_path) == []


def test_overwrite_never_replaces_a_folder_that_is_not_an_output(tmp_path, scenario_file, capsys, monkeypatch):
    documents = tmp_path / "documents"
    documents.mkdir()
    (documents / "thesis.tex").write_text("years of work")
    code = main(["simulate", str(scenario_file), "--no-figures", "--out", str(documents), "--overwrite"])
    _one_error_line(capsys.readouterr().err, str(documents), "not an elbowsat run")
    assert code == 2 and (documents / "thesis.tex").read_text() == "years of work"
    (tmp_path / "metrics.json").write_text("{}")  # even if it looks like one: never the current folder
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", str(scenario_file), "--no-figures", "--out", ".", "--overwrite"]) == 2
    _one_error_line(capsys.readouterr().err, "holds the current folder")
    assert (documents / "thesis.tex").exists() and _leftovers(tmp_path) == []


def test_an_empty_existing_folder_is_used(tmp_path, scenario_file):
    out = tmp_path / "R"
    out.mkdir()
    assert main(["simulate", str(scenario_file), "--no-figures", "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} == DATA_FILES


@pytest.mark.slow
def test_compare_into_a_full_folder_is_refused_and_overwrite_replaces_it(tmp_path, scenario_file, capsys):
    out = tmp_path / "C"
    (out / "pd-gravity").mkdir(parents=True)  # an earlier comparison's files
    (out / "pd-gravity" / "metrics.json").write_text("{}")
    (out / "comparison.json").write_text("{}")
    before = _digest(out)
    args = ["compare", str(scenario_file), "--no-figures", "--workers", "1", "--controllers", "slotine-li"]
    assert main([*args, "--out", str(out)]) == 2
    _one_error_line(capsys.readouterr().err, str(out), "not empty")
    assert _digest(out) == before
    assert main([*args, "--out", str(out), "--overwrite"]) == 0
    assert {p.name for p in out.iterdir()} == {"comparison.json", "slotine-li"}  # the old controller is gone
    comparison = json.loads((out / "comparison.json").read_text())
    assert [row["controller"] for row in comparison["controllers"]] == ["slotine-li"]
    assert comparison["scenario_name"] == "short"
    assert _consistent_run(out / "slotine-li", scenario=False)["controller"] == "slotine-li"
    assert _leftovers(tmp_path) == []


def test_a_path_through_a_file_is_refused_before_the_run(tmp_path, scenario_file, capsys):
    (tmp_path / "a_file").write_text("x")
    code = main(["simulate", str(scenario_file), "--out", str(tmp_path / "a_file" / "R")])
    _one_error_line(capsys.readouterr().err, "a_file", "is a file")
    assert code == 2
    code = main(["simulate", str(scenario_file), "--out", str(tmp_path / "a_file")])
    _one_error_line(capsys.readouterr().err, "a_file", "is a file, not a folder")


def test_run_folder_commit_is_decided_by_the_rename(tmp_path):
    """Two writers that both passed the up-front check: the first rename wins, the second fails cleanly."""
    target = tmp_path / "R"
    first, second = RunFolder(target), RunFolder(target)
    (first.path / "metrics.json").write_text("first")
    (second.path / "metrics.json").write_text("second")
    first.commit()
    with pytest.raises(OutputError, match="taken by another run"):
        second.commit()
    assert (target / "metrics.json").read_text() == "first"
    assert not second.path.exists()
    with RunFolder(target, overwrite=True) as third:
        (third.path / "b").write_text("third")
        third.commit()
    assert sorted(p.name for p in target.iterdir()) == ["b"]
    with pytest.raises(RuntimeError), RunFolder(tmp_path / "S") as fourth:
        raise RuntimeError("the run failed")
    assert not fourth.path.exists() and not (tmp_path / "S").exists()
    assert _leftovers(tmp_path) == []


@pytest.mark.slow
def test_two_writers_on_one_folder_as_real_processes(tmp_path):
    """Two ``elbowsat simulate`` processes, started together by the test, on the same ``--out``.

    Whichever order they finish in, exactly one exits 0 and its run is in the folder, whole
    (metrics, scenario and run agree); the other exits 2 with one line and leaves nothing.
    """
    scenario = tmp_path / "s.toml"
    scenario.write_text("duration = 1.5\n", encoding="utf-8")
    out = tmp_path / "R"
    procs = {
        name: _popen(["simulate", str(scenario), "--controller", name, "--no-figures", "--out", str(out)], tmp_path)
        for name in ("proposed", "pd-gravity")
    }
    results = {name: (proc.wait(timeout=240), proc.communicate()) for name, proc in procs.items()}
    codes = sorted(code for code, _ in results.values())
    assert codes == [0, 2], {name: (code, io[1]) for name, (code, io) in results.items()}
    winner = next(name for name, (code, _) in results.items() if code == 0)
    loser = next(name for name in results if name != winner)
    _one_error_line(results[loser][1][1], str(out))
    assert {p.name for p in out.iterdir()} == DATA_FILES
    assert _consistent_run(out)["controller"] == winner
    assert _leftovers(tmp_path) == []


def _without_dac_override() -> None:  # pragma: no cover - runs in the child
    """Drop CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH and CAP_FOWNER: root then obeys file modes."""
    libc = ctypes.CDLL(None, use_errno=True)
    for cap in (1, 2, 3):
        if libc.prctl(24, cap, 0, 0, 0) != 0:  # PR_CAPBSET_DROP; exec then leaves them out
            raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


def _child_obeys_modes(tmp_path: Path) -> bool:
    probe = tmp_path / "probe"
    probe.mkdir(mode=0o555)
    kwargs = {"preexec_fn": _without_dac_override} if os.geteuid() == 0 else {}
    try:
        code = subprocess.run([sys.executable, "-c", f"open({str(probe / 'x')!r}, 'w')"], capture_output=True, **kwargs)
    except OSError:
        return False
    finally:
        probe.chmod(0o755)
        probe.rmdir() if not any(probe.iterdir()) else None
    return code.returncode != 0


@pytest.mark.slow
def test_read_only_folders_are_found_before_the_run(tmp_path):
    """A child that obeys file modes (root without CAP_DAC_OVERRIDE) meets a read-only ``--out`` and parent."""
    if not _child_obeys_modes(tmp_path):
        pytest.fail("cannot start a child process that obeys file modes (prctl PR_CAPBSET_DROP refused)")
    kwargs = {"preexec_fn": _without_dac_override} if os.geteuid() == 0 else {}
    scenario = tmp_path / "s.toml"
    scenario.write_text(SHORT, encoding="utf-8")
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o555)
    try:
        for out, fragment in ((locked, "is not writable"), (locked / "R", "Permission denied")):
            proc = _popen(["simulate", str(scenario), "--no-figures", "--out", str(out)], tmp_path, **kwargs)
            stdout, err = proc.communicate(timeout=120)
            assert proc.returncode == 2
            _one_error_line(err, str(out), fragment)
            assert "steps" not in stdout  # refused before the run: no summary
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(0o755)


def _small_files() -> None:  # pragma: no cover - runs in the child
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead
    resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))


@pytest.mark.slow
def test_a_write_error_names_the_file_and_leaves_nothing(tmp_path):
    """A child whose files may not exceed 20 kB: run.npz cannot be written (as on a full disk)."""
    scenario = tmp_path / "s.toml"
    scenario.write_text(SHORT, encoding="utf-8")
    out = tmp_path / "R"
    proc = _popen(["simulate", str(scenario), "--no-figures", "--out", str(out)], tmp_path, preexec_fn=_small_files)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2
    line = _one_error_line(err, f"cannot write {out / 'run.npz'}", "File too large", f"nothing was written to {out}")
    assert ".partial" not in line and ".tmp" not in line
    assert not out.exists()
    assert _leftovers(tmp_path) == []
