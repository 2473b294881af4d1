"""Fuzzing the command line: no input ends in a traceback (``elbowsat/cli.py``, ``scenario.py``).

hypothesis draws scenario texts (valid and invalid keys, values of every TOML type, inf and nan,
huge and negative numbers, empty lists, raw text and bytes) and URDF variants of the elbow (no
effort, zero or NaN masses, other joint types, broken XML). Each is run through ``main([...])`` in
the test's process with durations of at most 30 samples. Every outcome is exit 0, 1 or 2; exit 2
prints exactly one ``elbowsat: error:`` line; nothing else escapes. A handful of the worst inputs
also run as real ``python -m elbowsat`` processes, where a traceback would show on stderr.

The examples are derandomized (the same ones on every run) and bounded in number.
"""

from __future__ import annotations

import contextlib
import io
import itertools
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
from conftest import child_env
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import elbowsat
from elbowsat.cli import main
from elbowsat.models.robots import robots_dir

ELBOW_URDF = (robots_dir() / "planar_elbow.urdf").read_text(encoding="utf-8")
WORK = Path(tempfile.mkdtemp(prefix="elbowsat-fuzz-"))
_COUNTER = itertools.count()
OUTCOMES: list[int] = []

#: URDF variants: (name, text). A negative inertia entry is issue 9's and joins this list with it.
URDF_VARIANTS = {
    "elbow": ELBOW_URDF,
    "no_effort": ELBOW_URDF.replace('effort="4.0" ', ""),
    "zero_effort": ELBOW_URDF.replace('effort="4.0"', 'effort="0"'),
    "zero_mass": ELBOW_URDF.replace('<mass value="', '<mass value="0*', 1).replace("0*", "0", 1)
    if '<mass value="' in ELBOW_URDF
    else ELBOW_URDF,
    "continuous": ELBOW_URDF.replace('name="elbow" type="revolute"', 'name="elbow" type="continuous"'),
    "prismatic": ELBOW_URDF.replace('name="elbow" type="revolute"', 'name="elbow" type="prismatic"'),
    "floating": ELBOW_URDF.replace('name="shoulder" type="revolute"', 'name="shoulder" type="floating"'),
    "fixed_all": ELBOW_URDF.replace('type="revolute"', 'type="fixed"'),
    "negative_inertia": ELBOW_URDF.replace('iyy="0.05"', 'iyy="-0.05"', 1),
    "negative_mass": ELBOW_URDF.replace('<mass value="1.0"/>', '<mass value="-1.0"/>', 1),
    "crossed_limits": ELBOW_URDF.replace('lower="-3.14159265359" upper="3.14159265359"', 'lower="1" upper="-1"', 1),
    "truncated": ELBOW_URDF[: len(ELBOW_URDF) // 2],
    "not_xml": "this is not a robot\n",
    "empty": "",
    # issue 21: trees that are not trees, and numbers Pinocchio's parser replaces with a default
    "cycle": ELBOW_URDF.replace(
        "</robot>",
        '<joint name="loop" type="revolute"><parent link="link2"/><child link="base_link"/><axis xyz="0 0 1"/>'
        '<limit effort="1" lower="-1" upper="1" velocity="1"/></joint></robot>',
    ),
    "two_parents": ELBOW_URDF.replace(
        "</robot>",
        '<link name="x"/><joint name="j2" type="fixed"><parent link="x"/><child link="link2"/></joint></robot>',
    ),
    "missing_child": ELBOW_URDF.replace('<child link="link2"/>', '<child link="nowhere"/>'),
    "nan_inertial_origin": ELBOW_URDF.replace('<origin xyz="0.3 0 0"', '<origin xyz="nan 0 0"', 1),
    "huge_inertia": ELBOW_URDF.replace('iyy="0.05"', 'iyy="1e400"', 1),
    "unreadable_inertial": ELBOW_URDF.replace('<origin xyz="0.3 0 0"', '<origin xyz="0.3 0 abc"', 1),
}

NUMBERS = st.sampled_from(
    [0, -1, 1, 2, 0.5, 1e-9, 1e12, 1e308, -1e308, math.inf, -math.inf, math.nan, 2**70, 1e-300, 1e200, 10**8]
)
ANY = st.one_of(
    NUMBERS,
    st.booleans(),
    st.text(max_size=6),
    st.lists(NUMBERS, max_size=8),
    st.just([]),
    st.just([[1.0, 2.0]]),
    st.just({"a": 1}),
)
SMALL_DURATION = st.sampled_from([0.002, 0.01, 0.03])
DT = st.sampled_from([0.001, 0.002, 0.005, 0.02])


def _toml_value(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(value)  # pragma: no cover


def _toml(top: dict[str, object], tables: dict[str, dict[str, object]]) -> str:
    lines = [f"{key} = {_toml_value(value)}" for key, value in top.items()]
    for name, table in tables.items():
        lines.append(f"[{name}]")
        lines += [f"{key} = {_toml_value(value)}" for key, value in table.items()]
    return "\n".join(lines) + "\n"


@st.composite
def scenarios(draw: st.DrawFn) -> str:
    """A scenario text: mostly well-formed TOML with odd values, sometimes raw text."""
    if draw(st.integers(0, 9)) == 0:
        return draw(st.text(max_size=40))
    top: dict[str, object] = {"duration": draw(SMALL_DURATION)}  # runs stay short unless refused
    if draw(st.booleans()):
        top["duration"] = draw(st.one_of(SMALL_DURATION, st.sampled_from([0, -1, math.inf, math.nan, 1e12, "1"])))
    if draw(st.booleans()):
        top["dt"] = draw(st.one_of(DT, st.sampled_from([0, -0.001, 1.0, math.inf, "x"])))
    robot = draw(st.sampled_from(["planar_elbow", "", "nope", *[f"urdf:{name}" for name in URDF_VARIANTS], 3]))
    if robot != "planar_elbow":
        top["robot"] = robot
    for key in ("controller", "seed", "settle_tolerance", "locked_joints", "tip_frame", "unknown_key"):
        if draw(st.integers(0, 3)) == 0:
            choices = {"controller": st.sampled_from([*elbowsat.CONTROLLERS, "nope", ""]), "seed": ANY}
            top[key] = draw(choices.get(key, ANY))
    tables: dict[str, dict[str, object]] = {}
    for name, keys in {
        "trajectory": ("kind", "q0", "qf", "td", "tdd"),
        "plant": (
            "torque_limit",
            "input_scaling",
            "disturbance",
            "payload",
            "substeps",
            "delay",
            "coulomb_friction",
            "coulomb_width",
        ),
        "controller": (
            "K",
            "Lambda",
            "Gamma",
            "Psi0",
            "k1",
            "b",
            "theta_hat0",
            "regressor",
            "name",
            "nope",
            "omega_n",
        ),
        "output": ("log_every", "every"),
    }.items():
        if draw(st.booleans()):
            table = {}
            for key in keys:
                if draw(st.integers(0, 2)) == 0:
                    value = draw(ANY)
                    if key in ("substeps", "log_every", "delay") and isinstance(value, (int, float)) and abs(value) > 4:
                        value = 2 if abs(value) <= 100_000 else value  # bounded work; above the limits: refused
                    if key == "coulomb_width" and value in (1e-9, 0.5):
                        value = 1e-300  # friction this stiff is refused; a width in between would run for minutes
                    table[key] = value
            tables[name] = table
    return _toml(top, tables)


def _materialize(text: str, folder: Path) -> Path:
    for name, urdf in URDF_VARIANTS.items():
        if f'"urdf:{name}"' in text:
            path = folder / f"{name}.urdf"
            path.write_text(urdf, encoding="utf-8")
            text = text.replace(f'"urdf:{name}"', json.dumps(str(path)))
    scenario = folder / "fuzz.toml"
    scenario.write_text(text, encoding="utf-8")
    return scenario


def _check_outcome(code: int, err: str) -> None:
    assert "Traceback" not in err, err
    assert code in (0, 1, 2), (code, err)
    lines = [line for line in err.splitlines() if line.strip()]
    assert all(line.startswith("elbowsat: ") for line in lines), lines
    errors = [line for line in lines if line.startswith("elbowsat: error: ")]
    assert len(errors) == (1 if code == 2 else 0), lines


@settings(
    max_examples=30,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(text=scenarios())
def test_simulate_never_crashes(text, capsys):
    folder = WORK / f"case{next(_COUNTER)}"
    folder.mkdir()
    scenario = _materialize(text, folder)
    capsys.readouterr()
    code = main(["simulate", str(scenario), "--no-figures", "--out", str(folder / "out")])
    _check_outcome(code, capsys.readouterr().err)
    OUTCOMES.append(code)
    if code == 2:
        assert not (folder / "out").exists()  # a refused run writes nothing
    else:
        assert {p.name for p in (folder / "out").iterdir()} == {"metrics.json", "run.npz", "scenario.json"}


@settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(sorted(URDF_VARIANTS)), locked=st.booleans(), limit=st.sampled_from([None, 5.0, -1.0]))
def test_urdf_variants_never_crash(name, locked, limit):
    folder = WORK / f"urdf{next(_COUNTER)}"
    folder.mkdir()
    urdf = folder / f"{name}.urdf"
    urdf.write_text(URDF_VARIANTS[name], encoding="utf-8")
    text = f"robot = {json.dumps(str(urdf))}\nduration = 0.01\n"
    text += 'locked_joints = ["elbow"]\n' if locked else ""
    text += f"[plant]\ntorque_limit = {limit}\n" if limit is not None else ""
    scenario = folder / "s.toml"
    scenario.write_text(text, encoding="utf-8")
    buffer = io.StringIO()
    with contextlib.redirect_stderr(buffer), contextlib.redirect_stdout(io.StringIO()):
        code = main(["simulate", str(scenario), "--no-figures", "--out", str(folder / "out")])
    _check_outcome(code, buffer.getvalue())
    OUTCOMES.append(code)


WORST = {
    "binary": b"\x89PNG\r\n\x1a\n\x00\xff\xfe" + bytes(range(256)),
    "nested_arrays": b"a = " + b"[" * 100_000 + b"]" * 100_000 + b"\n",
    "nested_tables": b"a = " + b"{b = " * 100_000 + b"1" + b"}" * 100_000 + b"\n",
    "huge_duration": b"duration = 1e12\n",
    "inf_duration": b"duration = inf\n",
}


@pytest.mark.parametrize("name", sorted(WORST))
def test_the_worst_inputs(name, tmp_path, capsys):
    path = tmp_path / f"{name}.toml"
    path.write_bytes(WORST[name])
    assert main(["simulate", str(path), "--no-figures", "--out", str(tmp_path / "out")]) == 2
    _check_outcome(2, capsys.readouterr().err)
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_the_worst_inputs_as_real_processes(tmp_path):
    """Started by the test as ``python -m elbowsat simulate FILE``: one line on stderr, exit 2."""
    for name in ("binary", "nested_arrays"):
        path = tmp_path / f"{name}.toml"
        path.write_bytes(WORST[name])
        proc = subprocess.run(
            [sys.executable, "-m", "elbowsat", "simulate", str(path), "--no-figures", "--out", str(tmp_path / name)],
            capture_output=True,
            text=True,
            env=child_env(),
            timeout=120,
        )
        assert proc.returncode == 2, (name, proc.stderr)
        _check_outcome(proc.returncode, proc.stderr)
        assert not (tmp_path / name).exists()


@pytest.mark.parametrize("workers", ["0", "-2"])
def test_compare_workers_must_be_positive(workers, capsys):
    assert main(["compare", "--workers", workers, "--out", str(WORK / f"w{workers}")]) == 2
    _check_outcome(2, capsys.readouterr().err)


def test_the_fuzzing_reached_both_runs_and_refusals():
    """The draws are not all refused at the first key: some runs complete (run after the fuzz tests)."""
    if not OUTCOMES:
        pytest.skip("run with the fuzz tests above")
    assert {0, 2} <= set(OUTCOMES), OUTCOMES


# --- issue 21: sweeps' sizes and seeds, and run folders' metadata as input ------------------------------

SWEEP_SIZES = st.sampled_from([0, 1, 2, -1, 1.5, "3", 10**12, 2**64, True, [1], 1e308])


@settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(n=SWEEP_SIZES, seed=SWEEP_SIZES, seeds=st.one_of(SWEEP_SIZES, st.just([0, -1]), st.just([2**63])))
def test_sweep_sizes_and_seeds_never_crash(n, seed, seeds):
    """`[random] n = 10¹²` allocated 7.28 TiB and left files; `seed = -1` was a traceback."""
    folder = WORK / f"sweep{next(_COUNTER)}"
    folder.mkdir()
    text = _toml({"controllers": ["oracle"], "seeds": seeds}, {"base": {"duration": 0.002}})
    text += (
        f'[random]\nn = {_toml_value(n)}\nseed = {_toml_value(seed)}\n"plant.payload" = {{ uniform = [0.0, 1.0] }}\n'
    )
    (folder / "sweep.toml").write_text(text, encoding="utf-8")
    buffer = io.StringIO()
    with contextlib.redirect_stderr(buffer), contextlib.redirect_stdout(io.StringIO()):
        code = main(["sweep", str(folder / "sweep.toml"), "--no-figures", "--workers", "1", "--out", str(folder / "o")])
    _check_outcome(code, buffer.getvalue())
    if code == 2:
        assert not (folder / "o").exists()  # refused before any file


def _elbow_run() -> Path:
    folder = WORK / "meta-run"
    if not (folder / "run.npz").is_file():
        elbowsat.Scenario.from_dict({"duration": 0.01}).run().save(folder)
    return folder


META_KEYS = st.sampled_from(["robot", "controller", "urdf_path", "joint_names", "scenario", "dt", "torque_limit"])
SCENARIO_KEYS = st.sampled_from(["robot", "locked_joints", "tip_frame", "dt", "trajectory", "plant", "nope"])


@settings(max_examples=20, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(top=st.dictionaries(META_KEYS, ANY, max_size=2), inner=st.dictionaries(SCENARIO_KEYS, ANY, max_size=2))
def test_replay_of_any_metadata_never_crashes(top, inner):
    """A run.npz whose metadata has `"robot": ["x"]` or `scenario.locked_joints = 5` was a traceback."""
    import numpy as np

    with np.load(_elbow_run() / "run.npz", allow_pickle=False) as archive:
        meta = json.loads(str(archive["meta"]))
        series = {name: archive[name] for name in archive.files if name != "meta"}
    meta.update(top)
    if isinstance(meta.get("scenario"), dict):
        meta["scenario"].update(inner)
    folder = WORK / f"meta{next(_COUNTER)}"
    folder.mkdir()
    np.savez(folder / "run.npz", meta=np.array(json.dumps(meta)), **series)
    buffer = io.StringIO()
    with contextlib.redirect_stderr(buffer), contextlib.redirect_stdout(io.StringIO()):
        code = main(["replay", str(folder), "--html", str(folder / "page.html"), "--mesh", "none"])
    _check_outcome(code, buffer.getvalue())
    assert code in (0, 2)


OUT_KINDS = ("new", "dot", "empty_text", "dot_dot", "file", "fifo", "link_to_empty", "link_to_file", "dangling_link")


@settings(max_examples=15, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(OUT_KINDS), overwrite=st.booleans())
def test_any_out_path_is_a_run_or_one_line(kind, overwrite):
    """`--out` of every kind: a run written into the path (through a link), or one line before the run."""
    import os

    folder = WORK / f"out{next(_COUNTER)}"
    folder.mkdir()
    (folder / "s.toml").write_text("duration = 0.002\n", encoding="utf-8")
    target = {"dot": ".", "empty_text": "", "dot_dot": ".."}.get(kind, str(folder / "out"))
    if kind == "file":
        (folder / "out").write_text("x")
    elif kind == "fifo":
        os.mkfifo(folder / "out")
    elif kind.startswith("link") or kind == "dangling_link":
        real = folder / "real"
        if kind == "link_to_empty":
            real.mkdir()
        elif kind == "link_to_file":
            real.write_text("x")
        (folder / "out").symlink_to(real)
    args = ["simulate", "s.toml", "--no-figures", "--out", target, *(["--overwrite"] if overwrite else [])]
    buffer = io.StringIO()
    here = os.getcwd()
    os.chdir(folder)  # `.`, `""` and `..` are the test's folder and its parent
    try:
        with contextlib.redirect_stderr(buffer), contextlib.redirect_stdout(io.StringIO()):
            code = main(args)
    finally:
        os.chdir(here)
    _check_outcome(code, buffer.getvalue())
    assert code in (0, 2)
    if code == 0:
        written = Path(os.path.realpath(folder / "out"))
        assert (written / "run.npz").is_file()
    assert not [p.name for p in folder.iterdir() if p.name.endswith((".partial", ".old", ".tmp"))]
