"""The examples run headless, succeed, and write only into the directory given by ``--out``."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from conftest import child_env

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))


def test_examples_are_found() -> None:
    names = {path.stem for path in EXAMPLES}
    assert {"section4", "payload", "custom_urdf", "paper_regressor"} <= names


@pytest.mark.slow
@pytest.mark.parametrize("script", EXAMPLES, ids=lambda path: path.stem)
def test_example_runs(script: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    work = tmp_path / "cwd"
    work.mkdir()
    completed = subprocess.run(
        [sys.executable, str(script), "--out", str(out)],
        cwd=work,
        env=child_env(),
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert completed.returncode == 0, completed.stdout + completed.stderr
    assert completed.stdout.strip()
    assert list(work.iterdir()) == []  # nothing written outside --out
    assert out.is_dir() and any(out.rglob("*"))


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda path: path.stem)
def test_example_has_docstring_and_main(script: Path) -> None:
    text = script.read_text(encoding="utf-8")
    assert text.startswith('"""')
    assert "def main(" in text
    assert 'if __name__ == "__main__":' in text
