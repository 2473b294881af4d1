"""Packaging: a light ``import elbowsat``, the public API, docstrings, the README and the bundled files."""

from __future__ import annotations

import ast
import inspect
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import elbowsat
import elbowsat.controllers as controllers_package
from elbowsat.controllers import CONTROLLERS

PACKAGE = Path(elbowsat.__file__).resolve().parent
ROOT = Path(__file__).resolve().parent.parent
MODULES = sorted(PACKAGE.rglob("*.py"))
CONTROLLER_MODULES = sorted((PACKAGE / "controllers").rglob("*.py"))
#: An equation number of the paper, e.g. "(15)" or "eqs (4)–(28)".
EQUATION = re.compile(r"\((\d{1,2})\)")


def _python(code: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = os.environ.copy()
    env["PYTHONPATH"] = os.pathsep.join([str(PACKAGE.parent), *filter(None, [env.get("PYTHONPATH")])])
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=env, capture_output=True, text=True, timeout=120)


def test_import_is_light(tmp_path):
    """``import elbowsat`` imports neither matplotlib, meshcat nor rich (STYLE: data and drawing apart)."""
    code = (
        "import json, sys, elbowsat\n"
        "heavy = ('matplotlib', 'meshcat', 'rich')\n"
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules if m.split('.')[0] in heavy})))\n"
    )
    proc = _python(code, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == []


def test_importing_the_cli_is_light(tmp_path):
    """The command line imports rich and matplotlib only when it draws or prints."""
    code = (
        "import json, sys, elbowsat.cli\n"
        "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules} & {'matplotlib', 'meshcat', 'rich'})))\n"
    )
    proc = _python(code, tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == []


def test_all_names_exist():
    assert len(elbowsat.__all__) == len(set(elbowsat.__all__))
    missing = [name for name in elbowsat.__all__ if not hasattr(elbowsat, name)]
    assert missing == []


def test_all_of_every_module_names_what_it_defines():
    for path in MODULES:
        module_name = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts).removesuffix(".__init__")
        if module_name.endswith("__main__"):
            continue
        module = __import__(module_name, fromlist=["_"])
        for name in getattr(module, "__all__", ()):
            assert hasattr(module, name), f"{module_name}.__all__ names {name!r}, which does not exist"


#: Modules that moved into a subpackage (issue 23 removed their re-export shims).
REMOVED = (
    "elbowsat.base_parameters",
    "elbowsat.bench_scaling",
    "elbowsat.bench_sim",
    "elbowsat.bench_timing",
    "elbowsat.configurations",
    "elbowsat.dynamics",
    "elbowsat.feasibility",
    "elbowsat.inertial",
    "elbowsat.io",
    "elbowsat.model_reference",
    "elbowsat.plant",
    "elbowsat.plotting",
    "elbowsat.regressor",
    "elbowsat.replay",
    "elbowsat.result",
    "elbowsat.robots",
    "elbowsat.saturation",
    "elbowsat.scenario",
    "elbowsat.simulation",
    "elbowsat.controllers.adaptive_saturated",
    "elbowsat.controllers.compiled_sample",
    "elbowsat.controllers.literal",
    "elbowsat.controllers.sample_kernel",
    "elbowsat.controllers.sliding",
    "elbowsat.controllers.kernels",
    "elbowsat.controllers.adaptive.saturation",
    "elbowsat.viz.meshes",
    "elbowsat.benchmark.gains_file",
)


@pytest.mark.parametrize("old", REMOVED)
def test_a_moved_module_has_no_shim_at_its_old_path(old):
    with pytest.raises(ModuleNotFoundError):
        __import__(old, fromlist=["_"])


def test_the_backends_live_in_their_own_modules_without_a_shim_in_backends():
    from elbowsat.sweep import backends

    assert not hasattr(backends, "ProcessPoolBackend") and not hasattr(backends, "DaskBackend")


def test_the_top_level_exports_the_pinocchio_engine_under_its_own_name():
    from elbowsat.plants import PinocchioPlant
    from elbowsat.viz.replay import replay

    assert elbowsat.PinocchioPlant is PinocchioPlant and not hasattr(elbowsat, "Plant")
    assert elbowsat.replay is replay


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_every_module_has_a_docstring(path):
    docstring = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")))
    assert docstring and docstring.strip(), f"{path} has no module docstring"


def test_version_matches_pyproject():
    text = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    match = re.search(r'^version\s*=\s*"([^"]+)"', text, re.MULTILINE)
    assert match and match.group(1) == elbowsat.__version__


def test_console_script_points_at_main():
    text = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert re.search(r'^elbowsat\s*=\s*"elbowsat\.cli:main"', text, re.MULTILINE)
    from elbowsat.cli import main

    assert callable(main)


# --- README and CI -----------------------------------------------------------------------------


def _section(markdown: str, title: str) -> str:
    match = re.search(rf"^## {re.escape(title)}\s*$(.*?)(?=^## |\Z)", markdown, re.MULTILINE | re.DOTALL)
    assert match, f"no '## {title}' section"
    return match.group(1)


def _fenced(text: str) -> list[tuple[str, str]]:
    """The fenced code blocks of ``text`` as (language, body)."""
    return [
        (m.group(1), m.group(2).strip()) for m in re.finditer(r"^```(\w*)\n(.*?)^```", text, re.MULTILINE | re.DOTALL)
    ]


def test_quick_start_has_two_bash_commands():
    blocks = _fenced(_section((ROOT / "README.md").read_text(encoding="utf-8"), "Quick start"))
    assert [language for language, _ in blocks] == ["bash", "bash"]
    for _, body in blocks:
        assert len(body.splitlines()) == 1, body
    assert "elbowsat simulate" in blocks[0][1]
    assert "pytest" in blocks[1][1]


def test_ci_runs_the_quick_start_test_command_verbatim():
    _, test_command = _fenced(_section((ROOT / "README.md").read_text(encoding="utf-8"), "Quick start"))[1]
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert test_command in [line.strip() for line in ci.splitlines()]


def test_changelog_exists_in_keep_a_changelog_form():
    text = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    assert "Keep a Changelog" in text and "## [Unreleased]" in text
    assert f"## [{elbowsat.__version__}]" in text


def test_bundled_robot_is_found():
    from elbowsat.models.robots import robots_dir

    assert (robots_dir() / "planar_elbow.urdf").is_file()


def test_py_typed_marker():
    assert (PACKAGE / "py.typed").is_file()


# --- controller docstrings -----------------------------------------------------------------------


def _public_objects():
    """Every public class and function of the controllers package, with its module."""
    for path in CONTROLLER_MODULES:
        name = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts).removesuffix(".__init__")
        module = __import__(name, fromlist=["_"])
        for attribute in getattr(module, "__all__", ()):
            obj = getattr(module, attribute)
            if (inspect.isclass(obj) or inspect.isfunction(obj)) and obj.__module__ == module.__name__:
                yield module, obj


def test_every_public_controller_object_has_a_docstring():
    seen = list(_public_objects())
    assert len(seen) >= len(CONTROLLERS)
    for _, obj in seen:
        assert inspect.getdoc(obj), f"{obj.__qualname__} has no docstring"
        if inspect.isclass(obj):
            for name, member in vars(obj).items():
                if name.startswith("_"):
                    continue
                function = member.__func__ if isinstance(member, (classmethod, staticmethod)) else member
                if inspect.isfunction(function) or isinstance(member, property):
                    assert inspect.getdoc(member if isinstance(member, property) else function), (
                        f"{obj.__qualname__}.{name} has no docstring"
                    )


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_controller_docs_name_the_equations(name):
    """Each controller's module or class docstring cites an equation; all apply the saturation (15)."""
    cls = CONTROLLERS[name]
    module = sys.modules[cls.__module__]
    text = f"{module.__doc__}\n{cls.__doc__}"
    assert EQUATION.search(text), f"{name}: no equation number in its docstrings"
    assert "(15)" in f"{module.__doc__}\n{inspect.getdoc(cls)}\n{inspect.getdoc(controllers_package.Controller)}"
    assert ".. math::" in (module.__doc__ or "") + (cls.__doc__ or ""), f"{name}: no math block"


@pytest.mark.parametrize(
    ("name", "citation"),
    [
        ("proposed", "Tran, Ge and He"),
        ("slotine-li", "Slotine and Li"),
        ("sadegh-horowitz", "Sadegh and Horowitz"),
        ("sadegh-horowitz", "[28]"),
    ],
)
def test_controllers_from_the_literature_cite_it(name, citation):
    cls = CONTROLLERS[name]
    text = f"{sys.modules[cls.__module__].__doc__}\n{cls.__doc__}"
    assert citation in text


def test_the_proposed_law_cites_its_equations():
    doc = sys.modules[CONTROLLERS["proposed"].__module__].__doc__ or ""
    cited = {int(n) for n in EQUATION.findall(doc)}
    assert {15, 16, 17, 24, 26, 27, 28} <= cited


def test_gains_cite_their_equations():
    doc = inspect.getdoc(elbowsat.AdaptiveSaturatedGains) or ""
    assert EQUATION.search(doc) and "Lemma 1" in doc
