"""No import arrow climbs: each room of ``elbowsat/`` imports only the rooms below it.

The layers, bottom up (docs/developer-notes.md, "The map"):

0. the shared utilities: ``exceptions``, ``_validation``, ``_io``, ``_toml``, ``_version``,
   ``_signals``, ``_terminal``, ``kernels``;
1. ``models``;
2. ``trajectories``, ``controllers``, ``plants``: peers that do not import one another at run time
   (a reference controller names ``Plant`` in its annotations only, under ``TYPE_CHECKING``);
3. ``sim``;
4. ``sweep``, ``bench``;
5. ``compare`` (a sweep along the controllers, on the sweep engine);
6. ``viz``;
7. ``benchmark``;
8. ``cli`` and the package's ``__init__``; 9. ``__main__``.

Every import counts, those inside functions included, but for the ones under ``TYPE_CHECKING``.
The command handlers of ``simulate`` and ``compare`` draw their figures with ``viz``: they are the
CLI's, and the one exception.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "elbowsat"

LAYERS = {
    **dict.fromkeys(("exceptions", "_validation", "_io", "_toml", "_version", "_signals", "_terminal", "kernels"), 0),
    "models": 1,
    "trajectories": 2,
    "controllers": 2,
    "plants": 2,
    "sim": 3,
    "sweep": 4,
    "bench": 4,
    "compare": 5,
    "viz": 6,
    "benchmark": 7,
    "cli": 8,
    "__main__": 9,
    "__init__": 8,
}
#: The command handlers that draw figures (lazily, when asked): the CLI's layer, in their rooms.
EXCEPTIONS = {("sim/commands.py", "viz"), ("compare/command.py", "viz")}


def _room(path: Path) -> str:
    parts = path.relative_to(PACKAGE).parts
    return parts[0] if len(parts) > 1 else path.stem


def _imports(path: Path) -> set[str]:
    """The rooms that ``path`` imports at run time (imports under ``if TYPE_CHECKING:`` left out)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    typing_only = {
        id(node)
        for branch in ast.walk(tree)
        if isinstance(branch, ast.If) and ast.unparse(branch.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING")
        for node in ast.walk(branch)
    }
    rooms = set()
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        elif isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        else:
            continue
        rooms.update(name.split(".")[1] for name in names if name.startswith("elbowsat."))
    return rooms


MODULES = sorted(PACKAGE.rglob("*.py"))


def test_every_room_has_a_layer():
    assert {_room(path) for path in MODULES} <= set(LAYERS)


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_import_climbs(path):
    room, where = _room(path), str(path.relative_to(PACKAGE))
    for target in _imports(path) - {room}:
        if (where, target) in EXCEPTIONS:
            continue
        assert target in LAYERS, f"{where} imports elbowsat.{target}, which has no layer"
        same = LAYERS[target] == LAYERS[room] and LAYERS[room] > 0
        assert LAYERS[target] < LAYERS[room] or (LAYERS[room] == 0 and LAYERS[target] == 0), (
            f"{where} ({room}, layer {LAYERS[room]}) imports elbowsat.{target} (layer {LAYERS[target]})"
            + (": peers do not import one another" if same else ": the arrow climbs")
        )


def test_the_rule_sees_a_climbing_import(tmp_path):
    """The check is not vacuous: an import of sim from a model, even inside a function, is found."""
    module = tmp_path / "bad.py"
    module.write_text("def f():\n    from elbowsat.sim import Scenario\n", encoding="utf-8")
    assert _imports(module) == {"sim"}
    guarded = tmp_path / "typed.py"
    guarded.write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from elbowsat.plants import Plant\n")
    assert _imports(guarded) == set()


def test_the_package_has_one_process_pool():
    """Worker processes are started in one place, the sweep engine's pool; compare and the benchmark run on it."""
    starters = ("ProcessPoolExecutor(", "multiprocessing.Pool(", "get_context(", "Process(")
    found = {
        str(path.relative_to(PACKAGE))
        for path in MODULES
        if any(starter in path.read_text(encoding="utf-8") for starter in starters)
    }
    assert found == {"sweep/pool.py"}
