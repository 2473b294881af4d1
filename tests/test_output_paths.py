"""Every output path is written only over a regular file or nothing (``elbowsat/_io.py``, issue 21).

:func:`~elbowsat._io.output_file` resolves a symlink to its target and refuses a target that is not a
regular file (a FIFO stands for ``/dev/full`` and other device nodes, which a test cannot make
without root); :class:`~elbowsat._io.RunFolder` decides what ``--out`` means before the run (a link
is written through, the current folder is refused) and removes the temporary folders of dead runs.
"""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import child_env
from test_run_folders import _child_obeys_modes, _without_dac_override

import elbowsat
from elbowsat._io import RunFolder, atomic_write, output_file, remove_stale, write_json
from elbowsat.cli import main
from elbowsat.exceptions import OutputError

SHORT = "duration = 0.05\n"


def _one_line(capsys: pytest.CaptureFixture[str], *fragments: str) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("elbowsat: error: ") and "Traceback" not in err, err
    for fragment in fragments:
        assert fragment in lines[0], lines[0]
    return lines[0]


@pytest.fixture
def scenario(tmp_path) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(SHORT, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("paths") / "run"
    elbowsat.Scenario.from_dict({"duration": 0.05}).run().save(folder)
    return folder


# --- files: a FIFO (a device), a link, a folder ---------------------------------------------------


def test_write_json_refuses_a_fifo_and_leaves_it(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(OutputError, match="is not a regular file"):
        write_json(fifo, {"a": 1})
    assert stat.S_ISFIFO(fifo.lstat().st_mode)


def test_a_symlink_is_written_through_and_stays_a_link(tmp_path):
    target = tmp_path / "real.json"
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    assert write_json(link, {"a": 1}) == target
    assert link.is_symlink() and '"a": 1' in target.read_text()


def test_a_link_to_a_fifo_is_refused_naming_both(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    link = tmp_path / "link"
    link.symlink_to(fifo)
    with pytest.raises(OutputError, match="the target of the link"):
        output_file(link)


def test_a_temporary_file_that_cannot_be_made_names_the_target(tmp_path, monkeypatch):
    """A read-only folder: mkstemp fails; the message names the page, not ``.page.html.XXXX.tmp``."""

    def refuse(*args: object, **kwargs: object) -> None:
        raise PermissionError(13, "Permission denied", str(tmp_path / ".page.html.abc.tmp"))

    monkeypatch.setattr("tempfile.mkstemp", refuse)
    with pytest.raises(PermissionError) as info:
        atomic_write(tmp_path / "page.html", lambda handle: handle.write(b"x"))
    assert info.value.filename == str(tmp_path / "page.html")


@pytest.mark.parametrize("kind", ["fifo", "link_to_fifo"])
def test_replay_html_onto_a_fifo_is_one_line_before_the_page(kind, run_dir, tmp_path, capsys):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    target = fifo
    if kind == "link_to_fifo":
        target = tmp_path / "link.html"
        target.symlink_to(fifo)
    assert main(["replay", str(run_dir), "--html", str(target)]) == 2
    _one_line(capsys, str(fifo), "not a regular file")
    assert stat.S_ISFIFO(fifo.lstat().st_mode)


def test_replay_html_through_a_link_writes_its_target(run_dir, tmp_path):
    page = tmp_path / "real.html"
    page.write_text("old")
    link = tmp_path / "link.html"
    link.symlink_to(page)
    assert main(["replay", str(run_dir), "--html", str(link)]) == 0
    assert link.is_symlink() and page.read_text().startswith("<!DOCTYPE html>")


def test_replay_html_into_a_read_only_folder_names_the_page(run_dir, tmp_path):
    if not _child_obeys_modes(tmp_path):
        pytest.fail("cannot start a child process that obeys file modes (prctl PR_CAPBSET_DROP refused)")
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o555)
    kwargs = {"preexec_fn": _without_dac_override} if os.geteuid() == 0 else {}
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "elbowsat", "replay", str(run_dir), "--html", str(locked / "page.html")],
            capture_output=True,
            text=True,
            env=child_env(),
            timeout=120,
            **kwargs,  # type: ignore[call-overload]
        )
    finally:
        locked.chmod(0o755)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and str(locked / "page.html") in proc.stderr and ".tmp" not in proc.stderr
    assert list(locked.iterdir()) == []


def test_bench_json_onto_a_fifo_is_refused_before_the_benchmark(tmp_path, capsys):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    assert main(["bench", "--robot", "planar_elbow", "--json", str(fifo)]) == 2
    _one_line(capsys, "not a regular file")


# --- --out: decided before the run ------------------------------------------------------------------


def test_out_through_a_link_to_an_empty_folder_writes_the_run_there(scenario, tmp_path, capsys):
    """It used to compute the run, then throw it away ("was taken by another run")."""
    real = tmp_path / "real"
    real.mkdir()
    link = tmp_path / "link"
    link.symlink_to(real, target_is_directory=True)
    assert main(["simulate", str(scenario), "--no-figures", "--out", str(link)]) == 0
    assert link.is_symlink() and (real / "run.npz").is_file()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_out_through_a_link_to_an_earlier_run_with_overwrite_replaces_it(scenario, tmp_path):
    """It used to end in `Is a directory` and leave an empty `.LINK.*.old/`."""
    real = tmp_path / "real"
    assert main(["simulate", str(scenario), "--no-figures", "--out", str(real)]) == 0
    (real / "stale.txt").write_text("x")
    link = tmp_path / "link"
    link.symlink_to(real, target_is_directory=True)
    assert main(["simulate", str(scenario), "--no-figures", "--out", str(link), "--overwrite"]) == 0
    assert link.is_symlink() and (real / "run.npz").is_file() and not (real / "stale.txt").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize("out", [".", "", ".."])
@pytest.mark.parametrize("command", ["simulate", "compare"])
def test_out_that_is_the_current_folder_is_refused_before_the_run(
    command, out, scenario, tmp_path, capsys, monkeypatch
):
    """`--out .` and `--out ""` ran fully, then failed with `Device or resource busy`."""
    here = tmp_path / "here"
    here.mkdir()
    monkeypatch.chdir(here)
    extra = ["--controllers", "oracle"] if command == "compare" else []
    assert main([command, str(scenario), "--no-figures", "--out", out, "--overwrite", *extra]) == 2
    _one_line(capsys, "holds the current folder")
    assert list(here.iterdir()) == [] and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


# --- stale temporary folders --------------------------------------------------------------------------


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_the_temporary_folders_of_dead_runs_are_removed_by_the_next(scenario, tmp_path):
    """A SIGKILLed run left `.OUT.*.partial/` forever; a live run's and an unnamed one's stay."""
    dead, alive = _dead_pid(), os.getpid()
    stale = [tmp_path / f".R.{dead}.abc.partial", tmp_path / f".R.{dead}.def.old"]
    kept = [tmp_path / f".R.{alive}.ghi.partial", tmp_path / ".R.old-style.partial", tmp_path / f".Q.{dead}.x.partial"]
    for path in [*stale, *kept]:
        path.mkdir()
        (path / "metrics.json").write_text("{}")
    assert main(["simulate", str(scenario), "--no-figures", "--out", str(tmp_path / "R")]) == 0
    assert [path.exists() for path in stale] == [False, False]
    assert all(path.exists() for path in kept)


def test_remove_stale_leaves_files_and_other_names(tmp_path):
    dead = _dead_pid()
    (tmp_path / f".R.{dead}.a.partial").write_text("a file, not a folder")
    (tmp_path / f".RX.{dead}.a.partial").mkdir()
    assert remove_stale(tmp_path, "R") == []
    assert len(list(tmp_path.iterdir())) == 2


def test_a_run_folder_names_its_temporary_folder_with_its_pid(tmp_path):
    with RunFolder(tmp_path / "R") as folder:
        assert folder.path.name.startswith(f".R.{os.getpid()}.")
