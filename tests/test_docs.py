"""The docs stay true: their code blocks run, and their claims are checked against what runs.

- every ``python`` block of README.md and docs/*.md runs (in a folder holding ``examples/`` and the
  appendix's ``arm3.urdf``), except the ones listed in :data:`NOT_RUN` with the reason, and every
  ``print(...)  # output`` line prints what its comment shows (``doc_outputs.same_output``: numbers as
  rounded in the comment, ``...`` for anything, prose after `` — ``);
- every ``toml`` block is a valid scenario that builds, or is marked invalid and fails as shown;
- every ``elbowsat ...`` line of a ``bash`` block parses with the CLI's own parser;
- every ``elbowsat: error: ...`` example is the message the code prints for that input;
- the tables of docs/scenarios.md list exactly the scenario keys, the metrics and the series that
  the code has, and the exit codes; api.md lists exactly ``CONTROLLERS``; the divergence times of
  ``literal`` are the ones a run gives.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import sys
import warnings
from pathlib import Path

import pytest
from doc_outputs import same_output, shown_outputs

import elbowsat
from elbowsat.cli import _parser, main
from elbowsat.sim import schema
from elbowsat.sim.loading import shipped_scenarios
from elbowsat.sim.result import SERIES

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
#: Python blocks not run here, by (file name, first line), with the reason.
NOT_RUN = {
    ("replay.md", "import elbowsat"): "needs a run folder and starts a meshcat server (tests/viz/test_replay_*.py)",
    (
        "sweep.md",
        "from elbowsat.sweep import load_sweep, load_table, run_sweep",
    ): "runs a whole sweep (tests/sweep/test_sweep.py)",
    (
        "sweep.md",
        "from elbowsat.sweep import ProcessPoolBackend, load_analysis, run_sweep",
    ): "runs several sweeps on one pool (tests/sweep/test_sweep_studies.py)",
}


def _blocks(lang: str) -> list[tuple[Path, int, str]]:
    found = []
    for path in DOCS:
        text = path.read_text(encoding="utf-8")
        for match in re.finditer(r"^```(\w*)\n(.*?)^```", text, re.S | re.M):
            if match.group(1) == lang:
                found.append((path, text[: match.start()].count("\n") + 1, match.group(2)))
    return found


def _id(block: tuple[Path, int, str]) -> str:
    return f"{block[0].name}:{block[1]}"


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    """A folder with ``examples/`` (a link to the repository's) and the appendix's ``arm3.urdf``."""
    folder = tmp_path_factory.mktemp("docs")
    (folder / "examples").symlink_to(ROOT / "examples")
    urdf = (ROOT / "docs" / "bring-your-own-urdf.md").read_text(encoding="utf-8")
    xml = re.search(r"## Appendix: `arm3.urdf`.*?```xml\n(.*?)```", urdf, re.S)
    assert xml, "the appendix's arm3.urdf is gone"
    (folder / "arm3.urdf").write_text(xml.group(1), encoding="utf-8")
    return folder


def _first_line(block: tuple[Path, int, str]) -> tuple[str, str]:
    return block[0].name, block[2].strip().splitlines()[0]


def test_blocks_not_run_still_exist():
    assert set(NOT_RUN) <= {_first_line(block) for block in _blocks("python")}


def test_blocks_not_run_show_no_unchecked_output():
    """A block that is not run here shows no output it could get wrong: its comments are ``... — prose``."""
    for block in _blocks("python"):
        if _first_line(block) in NOT_RUN:
            for number, shown in shown_outputs(block[2]).items():
                assert shown == "...", f"{_id(block)}+{number}: {shown!r} is not checked; write '... — {shown}'"


def test_documented_extras_exist():
    """Every ``.[extra]`` or ``elbowsat[extra]`` the docs name is an extra of pyproject.toml."""
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover
        import tomli as tomllib

    extras = set(
        tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["optional-dependencies"]
    )
    for path in DOCS:
        for name in re.findall(r"(?:\.|elbowsat)\[([\w,-]+)\]", path.read_text(encoding="utf-8")):
            assert set(name.split(",")) <= extras, (
                f"{path.name} names the extra [{name}]; pyproject has {sorted(extras)}"
            )


@pytest.mark.parametrize(
    ("shown", "printed", "same"),
    [
        ("6 [14.80 3.06] [5. 5.]", "6 [14.79823 3.05914] [5. 5.]", True),
        ("6 [15. 3.] [1. 1.]", "6 [14.79823 3.05914] [5. 5.]", False),
        ("(4000, 4) (4000, 3) ...", "(4000, 4) (4000, 3) 0.00012", True),
        ("[0.595 7.328 0.568]", "[0.5951 7.3279 0.5684]", True),
        ("[1. 7.33 1.]", "[0.5951 7.3279 0.5684]", False),
        ("True 0.007", "True 0.0070000001", True),
        ("2 2 ('shoulder', 'elbow') [13. 4.]", "2 2 ('shoulder', 'elbow') [13.  4.]", True),
        ("False", "True", False),
    ],
)
def test_same_output_reads_a_comment_as_rounded(shown, printed, same):
    assert same_output(shown, printed) is same


@pytest.mark.parametrize("block", [b for b in _blocks("python") if _first_line(b) not in NOT_RUN], ids=_id)
def test_python_blocks_run(block, workdir, monkeypatch):
    """Each block runs, and each ``print(...)  # output`` prints what its comment shows (its first call)."""
    path, line, code = block
    monkeypatch.chdir(workdir)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    filename = f"{path.name}:{line}"
    printed: dict[int, str] = {}

    def record(*args, **kwargs) -> None:
        caller = sys._getframe(1)
        text = io.StringIO()
        print(*args, **{**kwargs, "file": text})
        if caller.f_code.co_filename == filename:
            printed.setdefault(caller.f_lineno, text.getvalue())

    namespace = {"elbowsat": elbowsat, "__name__": "__docs__", "print": record}
    with contextlib.redirect_stdout(io.StringIO()), warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        exec(compile(code, filename, "exec"), namespace)  # the docs' own code
    unstable = [str(w.message) for w in caught if issubclass(w.category, elbowsat.SamplingMarginWarning)]
    assert not unstable, f"{filename}: the docs' own gains break a sampling margin: {unstable[0]}"
    for number, shown in shown_outputs(code).items():
        where = f"{path.name}:{line + number}"
        assert number in printed, f"{where}: the print with a shown output did not run"
        assert same_output(shown, printed[number]), f"{where}: shows {shown!r}, prints {printed[number].strip()!r}"


@pytest.mark.parametrize("block", _blocks("toml"), ids=_id)
def test_toml_blocks_are_scenarios(block, workdir, monkeypatch):
    path, _, text = block
    monkeypatch.chdir(workdir)
    if path.name == "benchmark-spec.md":  # a benchmark spec: it loads and validates
        from elbowsat._toml import parse_toml_text
        from elbowsat.benchmark import load_benchmark
        from elbowsat.exceptions import BenchmarkError

        load_benchmark(parse_toml_text(text, path.name, BenchmarkError))
        return
    if "invalid TOML" in text:
        with pytest.raises(elbowsat.ScenarioError, match="Cannot overwrite a value"):
            schema.parse_toml(text, "both.toml")
        return
    data = schema.parse_toml(text, path.name)
    if "base" in data:  # a sweep file (docs/sweep.md): tests/sweep/test_sweep.py checks those
        from elbowsat.sweep import load_sweep

        load_sweep(data)
        return
    if data.get("robot") == "path/to/arm.urdf":  # the placeholder: the three-link example has 3 joints
        data["robot"] = "examples/three_link.urdf"
    elbowsat.Scenario.from_dict(data).build()


def _cli_lines() -> list[str]:
    lines = []
    for _, _, text in _blocks("bash"):
        for line in text.splitlines():
            if line.startswith("elbowsat "):
                lines.append(line)
    return lines


@pytest.mark.parametrize("line", _cli_lines())
def test_bash_lines_parse(line):
    args = shlex.split(line, comments=True)[1:]
    namespace = _parser().parse_args(args)
    assert namespace.command == args[0]


def _doc(name: str) -> str:
    return (ROOT / "docs" / name).read_text(encoding="utf-8")


def _documented_warning(fragment: str) -> str:
    """The documented ``elbowsat: warning: ...`` line that contains ``fragment``, without its prefix."""
    for _, _, text in _blocks("text"):
        for line in text.splitlines():
            if line.startswith("elbowsat: warning: ") and fragment in line:
                return line.removeprefix("elbowsat: warning: ")
    raise AssertionError(f"no documented warning with {fragment!r}")


def _documented_error(fragment: str) -> str:
    """The documented ``elbowsat: error: ...`` line that contains ``fragment``, without its prefix."""
    for _, _, text in _blocks("text"):
        for line in text.splitlines():
            if line.startswith("elbowsat: error: ") and fragment in line:
                return line.removeprefix("elbowsat: error: ")
    raise AssertionError(f"no documented error with {fragment!r}")


def test_documented_error_messages_are_the_real_ones():
    with pytest.raises(elbowsat.ScenarioError) as caught:
        elbowsat.Scenario.from_dict({"trajectory": {"tdd": 1.0}})
    assert str(caught.value) == _documented_error("trajectory.'tdd'")
    with pytest.warns(elbowsat.SamplingMarginWarning) as warned:
        elbowsat.Scenario.from_dict({"dt": 0.01, "duration": 1.0, "controller_options": {"K": 10.0}}).build()
    assert str(warned[0].message) == _documented_warning("K = 10 N·m·s/rad on joint 'elbow'")
    with pytest.raises(elbowsat.ElbowsatError) as caught:
        elbowsat.Scenario.from_dict({"duration": 1e12}).run()
    pattern = re.escape(_documented_error("would log"))
    for shown, general in (("280\\ PB", r"[\d.]+\ [kMGTP]?B"), ("24\\ GB", r"[\d.]+\ [kMGTP]?B"), ("23299939", r"\d+")):
        pattern = pattern.replace(shown, general)
    assert re.fullmatch(pattern, str(caught.value)), str(caught.value)


def test_documented_diverged_line(tmp_path, capsys):
    out = tmp_path / "runs" / "literal"
    os.chdir(tmp_path)
    try:
        code = main(
            ["simulate", "planar_elbow_binding", "--controller", "literal", "--no-figures", "--out", "runs/literal"]
        )
    finally:
        os.chdir(ROOT)
    assert code == 1 and out.is_dir()
    documented = re.search(r"^elbowsat: the run diverged at .*$", _doc("scenarios.md"), re.M)
    assert documented and documented.group(0) in capsys.readouterr().out


def _table_keys(markdown: str, heading: str) -> set[str]:
    """The backticked names in the first column of the table under ``heading``."""
    section = markdown.split(heading, 1)[1]
    table = re.search(r"\n(\|.*?\n)(?!\|)", section, re.S)
    assert table, heading
    keys: set[str] = set()
    for row in table.group(1).splitlines()[2:]:
        keys.update(re.findall(r"`([^`]+)`", row.split("|")[1]))
    return keys


def test_scenarios_md_lists_every_key_and_no_other():
    text = _doc("scenarios.md")
    top = {key for key, kind in schema.TOP.items() if kind != "table"}
    assert _table_keys(text, "### Top level") == top
    assert _table_keys(text, "### `[trajectory]`") == set(schema.TRAJECTORY)
    assert _table_keys(text, "### `[plant]`") == set(schema.PLANT)
    assert _table_keys(text, "### `[output]`") == set(schema.OUTPUT)


def test_scenarios_md_lists_every_metric_series_and_exit_code(section4_result):
    text = _doc("scenarios.md")
    assert _table_keys(text, "### `metrics.json`") == set(section4_result.metrics())
    assert _table_keys(text, "### `run.npz`") == set(SERIES)
    codes = re.findall(r"^\| (\d+) \|", text.split("### Exit codes", 1)[1], re.M)
    assert codes == ["0", "1", "2", "130", "143"]


def test_benchmark_spec_md_documents_every_key():
    """Every key of a spec, of its ``[moves]`` and ``[robot.<name>]`` tables, is on docs/benchmark-spec.md."""
    from elbowsat.benchmark.spec import BENCHMARK_KEYS, MOVE_KEYS, ROBOT_KEYS

    text = _doc("benchmark-spec.md")
    rows = set(re.findall(r"^\| `(\w+)` \|", text, re.M))
    assert set(BENCHMARK_KEYS) | set(MOVE_KEYS) <= rows, sorted(set(BENCHMARK_KEYS) | set(MOVE_KEYS) - rows)
    assert all(f"`{key}`" in text for key in ROBOT_KEYS)
    for page in ("benchmark.md", "index.md"):
        assert "benchmark-spec.md" in _doc(page), page
    assert "docs/benchmark-spec.md" in (ROOT / "README.md").read_text(encoding="utf-8")


def test_api_md_lists_every_controller():
    listed = re.search(
        r"`CONTROLLERS`: `dict\[str, type\[Controller\]\]` by scenario name: (.*?) \(see", _doc("api.md"), re.S
    )
    assert listed
    assert set(re.findall(r"`([\w-]+)`", listed.group(1))) == set(elbowsat.CONTROLLERS)


def test_literal_divergence_times_are_current():
    text = " ".join(_doc("scenarios.md").split())
    claim = re.search(
        r"at t = ([\d.]+) s \(elbow, `(\w+)`\), ([\d.]+) s \(UR5, `(\w+)`\) and ([\d.]+) s \(Panda, `(\w+)`\)", text
    )
    assert claim, "the sentence on literal's divergence times moved"
    for time, name in zip(claim.groups()[::2], claim.groups()[1::2], strict=True):
        run = elbowsat.load_scenario(name, controller="literal").run()
        assert run.diverged and f"{run.info.diverged_at_s:.3f}" == time, (name, run.info.diverged_at_s)
    assert not elbowsat.load_scenario("planar_elbow", controller="literal").run().diverged  # "does not diverge"


def test_help_lists_controllers_and_shipped_scenarios(capsys):
    for command in ("simulate", "compare"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        out = capsys.readouterr().out
        for name in [*elbowsat.CONTROLLERS, *shipped_scenarios()]:
            assert name in out, (command, name)


def test_replay_md_states_the_default_panda_comparison():
    from elbowsat.controllers.base import Controller
    from elbowsat.sim.loading import COMPARISON_DEFAULTS, load_comparison_scenario

    text = " ".join(_doc("replay.md").split())
    claim = re.search(
        r"the `(\w+)` scenario, ([\d.]+) s, every controller that runs without the `mpc` extra: (\d+); with it, (\d+)",
        text,
    )
    assert claim, "the sentence on the default Panda comparison moved"
    needs_mpc = [
        cls
        for cls in elbowsat.CONTROLLERS.values()
        if cls.missing_extra.__func__ is not Controller.missing_extra.__func__
    ]
    scenario = load_comparison_scenario(robot="panda")
    assert claim.group(1) == COMPARISON_DEFAULTS["panda"]
    assert float(claim.group(2)) == scenario.duration
    assert int(claim.group(3)) == len(elbowsat.CONTROLLERS) - len(needs_mpc)
    assert int(claim.group(4)) == len(elbowsat.CONTROLLERS)


def test_package_lookup_is_described_alike():
    """bring-your-own-urdf.md and replay.md give the one rule of elbowsat.models.meshes, in its order."""
    for name in ("bring-your-own-urdf.md", "replay.md"):
        text = " ".join(_doc(name).split())
        places = [
            text.find(p)
            for p in ("ROS_PACKAGE_PATH", "example-robot-data's share folder", "every ancestor of the URDF's folder")
        ]
        assert -1 not in places and places == sorted(places), name


def test_api_md_reference_names_each_entry_once():
    """No entry of api.md's reference is repeated or cut into another (issue 22, item 5)."""
    reference = _doc("api.md").split("## Reference", 1)[1]
    entries = re.findall(r"^- `([\w.]+)\(", reference, re.M)
    assert len(entries) == len(set(entries)), sorted(e for e in entries if entries.count(e) > 1)
    lines = [line.strip() for line in reference.splitlines() if len(line.strip()) > 40]
    assert len(lines) == len(set(lines)), sorted({line for line in lines if lines.count(line) > 1})
    for signature in re.findall(r"`(\w+\([^`]*\)) ->", reference):  # and no signature is said twice
        assert reference.count(f"`{signature} ->") == 1, signature


def test_the_generic_default_disturbance_is_stated_as_computed():
    from elbowsat.models.effective_inertia import smallest_effective_inertia
    from elbowsat.sim.scenario import DEFAULT_DISTURBANCE_ACCELERATION, default_disturbance

    for name in ("scenarios.md", "bring-your-own-urdf.md"):
        text = " ".join(_doc(name).split())
        claim = re.search(r"w̄ = min\(([\d.]+) N·m, ([\d.]+) rad/s² × the smallest effective inertia", text)
        assert claim, name
        assert (float(claim.group(1)), float(claim.group(2))) == (0.01, DEFAULT_DISTURBANCE_ACCELERATION), name
    model = elbowsat.load_robot(ROOT / "examples" / "three_link.urdf").model
    expected = min(0.01, DEFAULT_DISTURBANCE_ACCELERATION * float(min(smallest_effective_inertia(model))))
    assert default_disturbance(model) == expected
    assert (
        elbowsat.Scenario.from_dict({"robot": str(ROOT / "examples" / "three_link.urdf")}).build().plant.disturbance
        == expected
    )


def test_documented_spline_error_is_the_real_one(elbow):
    from elbowsat.trajectories import Waypoints

    with pytest.raises(elbowsat.TrajectoryError) as caught:
        Waypoints(elbow.model, [0.0, 0.1, 2.0], [[0.0, 0.0], [0.0, 3.0], [0.0, 3.1]])
    assert str(caught.value) == _documented_error("the spline takes joint")


def test_documented_range_warning_is_the_real_one(tmp_path):
    """scenarios.md's example: the elbow with its forearm's range narrowed to [−1, 1] rad, too weak to hold it."""
    text = (ROOT / "robots" / "planar_elbow.urdf").read_text(encoding="utf-8")
    urdf = tmp_path / "tight.urdf"
    urdf.write_text(
        text.replace(
            '<limit effort="4.0" lower="-3.14159265359" upper="3.14159265359"',
            '<limit effort="4.0" lower="-1.0" upper="1.0"',
        ),
        encoding="utf-8",
    )
    falling = {
        "duration": 2.0,
        "plant": {"torque_limit": [13.0, 0.2]},
        "trajectory": {"q0": [0.0, 0.5], "qf": [0.0, 0.9]},
    }
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        elbowsat.Scenario.from_dict({"robot": str(urdf), **falling}).run()
    said = [str(w.message) for w in caught if "URDF range" in str(w.message)]
    assert said == [_documented_warning("left their URDF range")]
