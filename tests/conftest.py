"""Shared fixtures: the robots, a seeded generator, the paper's analytic elbow and one Section 4 run.

The analytic elbow is typed from the paper, eq. (53) with Table 1, with the corrected C of
ERRATA 1 and the corrected regressor of ERRATA 2. It is the independent truth that the
Pinocchio-based code is checked against.

The replay tests (``tests/viz/test_replay_*.py``) share the runs and pages at the end of this file, each
made once per session; their helpers are in ``tests/replay_helpers.py``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import pytest
from replay_helpers import SHORT, _arm_without_meshes

import elbowsat
from elbowsat.sweep.timing import TIMING_COLUMNS as SWEEP_TIMING_COLUMNS

#: Table 1: θ = (θ1, θ2, θ3, θ4, θ5); θ1–θ3 in kg·m², θ4 and θ5 in kg·m (ERRATA 4).
THETA_TABLE1 = np.array([0.42, 0.08, 0.12, 0.70, 0.20])
#: Gravity of Section 4 in m/s².
TESTS = Path(__file__).resolve().parent


def child_env(**extra: str) -> dict[str, str]:
    """The environment of a process a test starts: this checkout and ``tests/`` first on the path, Agg plots."""
    env = os.environ.copy()
    root = str(Path(elbowsat.__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join([root, str(TESTS), *filter(None, [env.get("PYTHONPATH")])])
    env["MPLBACKEND"] = "Agg"
    env.update(extra)
    return env


#: The columns of a sweep's row that depend on the machine's load (and on a worker's first job, which compiles).
TIMING_COLUMNS = ("wall_time_s", "compile_time_s", *SWEEP_TIMING_COLUMNS)


def recorded_gains(model: pin.Model) -> dict[str, Any]:
    """The default Λ and K of the code that recorded the fixtures in tests/data: Λ = 5 s⁻¹, K_i = 60 s⁻¹ · m_i,min.

    The fixtures check the simulator and the kernel, not the default rule, whose aims moved since
    (issues 20 and 28, :mod:`elbowsat.controllers.sampling`): the replays give these gains explicitly,
    with m_i,min over the recorded rule's 64 configurations. On the recorded models the recorded
    rule's clip did not bind, so this is the same K to the last bit.
    """
    from elbowsat.controllers.sampling import gain_scales

    return {"Lambda": 5.0, "K": (60.0 * gain_scales(model, samples=64).m_min).tolist()}


def without_timing(row: dict[str, Any]) -> dict[str, Any]:
    """A sweep's row without :data:`TIMING_COLUMNS`: what two runs of the same job must agree on."""
    return {key: value for key, value in row.items() if key not in TIMING_COLUMNS}


#: The distributions whose versions decide a run's numbers, named in pytest's header.
NUMERIC_STACK = ("pin", "crocoddyl", "numpy", "scipy", "numba", "llvmlite", "mujoco", "example-robot-data", "eigenpy")


def pytest_report_header(config: pytest.Config) -> list[str]:
    """The resolved versions, before the tests: the numeric stack, and under ``CI`` every distribution."""
    from importlib import metadata

    versions = {dist.metadata["Name"].lower(): dist.version for dist in metadata.distributions()}
    stack = ", ".join(f"{name} {versions.get(name, 'absent')}" for name in NUMERIC_STACK)
    lines = [f"elbowsat numeric stack: {stack}"]
    if os.environ.get("CI"):
        lines.append("installed: " + " ".join(f"{name}=={version}" for name, version in sorted(versions.items())))
    return lines


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark ``browser`` and ``slow`` every test that renders in headless Chromium.

    Such a test asks for the ``browser`` fixture, directly or through another fixture; the screenshots
    they share take about 50 s to render.
    """
    for item in items:
        if "browser" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.browser)
            item.add_marker(pytest.mark.slow)


def pytest_runtest_setup(item: pytest.Item) -> None:
    """A test marked ``mpc`` needs Crocoddyl matching Pinocchio: a skip with the reason, or a failure in CI.

    ``import_crocoddyl`` decides (Crocoddyl's forward dynamics against ``pin.aba``). With
    ``ELBOWSAT_REQUIRE_MPC=1`` (set by ``.ci/run``'s first stage, whose ``[test]`` install brings the
    mpc stack) a missing or mismatched stack fails the test instead of skipping it.
    """
    if item.get_closest_marker("mpc") is None:
        return
    from elbowsat.controllers.ocp import crocoddyl_problem

    problem = crocoddyl_problem()
    if problem is None:
        return
    if os.environ.get("ELBOWSAT_REQUIRE_MPC") == "1":
        pytest.fail(f"{problem}, but ELBOWSAT_REQUIRE_MPC=1 requires the mpc stack")
    pytest.skip(problem)


G = 9.81

ROBOT_NAMES = ("planar_elbow", "ur5", "panda")


@dataclass(frozen=True)
class AnalyticElbow:
    """The planar elbow of Section 4, typed from the paper (eq. 53, ERRATA 1 and 2)."""

    theta: np.ndarray = field(default_factory=THETA_TABLE1.copy)
    g: float = G

    def D(self, q: np.ndarray) -> np.ndarray:
        t1, t2, t3, _, _ = self.theta
        c2 = np.cos(q[1])
        return np.array([[t1 + 2 * t2 * c2, t3 + t2 * c2], [t3 + t2 * c2, t3]])

    def C(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The Christoffel-consistent C of ERRATA 1 (θ2, not θ3, and no stray h)."""
        t2 = self.theta[1]
        s2 = np.sin(q[1])
        return np.array([[-t2 * v[1] * s2, -t2 * (v[0] + v[1]) * s2], [t2 * v[0] * s2, 0.0]])

    def C_misprinted(self, q: np.ndarray, v: np.ndarray, h: float = 1.0) -> np.ndarray:
        """C exactly as printed in Section 4 (θ3 where θ2 belongs, and the stray h)."""
        t3 = self.theta[2]
        s2 = np.sin(q[1])
        return np.array([[-t3 * v[1] * s2, -t3 * (v[0] + h * v[1]) * s2], [t3 * v[0] * s2, 0.0]])

    def G(self, q: np.ndarray) -> np.ndarray:
        t4, t5 = self.theta[3], self.theta[4]
        return np.array(
            [t4 * self.g * np.cos(q[0]) + t5 * self.g * np.cos(q[0] + q[1]), t5 * self.g * np.cos(q[0] + q[1])]
        )

    def Y(self, q: np.ndarray, v: np.ndarray, w: np.ndarray, wd: np.ndarray) -> np.ndarray:
        """The corrected regressor of ERRATA 2, typed entry by entry."""
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        g = self.g
        return np.array(
            [
                [
                    wd[0],
                    2 * c2 * wd[0] + c2 * wd[1] - s2 * v[1] * w[0] - s2 * (v[0] + v[1]) * w[1],
                    wd[1],
                    g * np.cos(q[0]),
                    g * np.cos(q[0] + q[1]),
                ],
                [0.0, c2 * wd[0] + s2 * v[0] * w[0], wd[0] + wd[1], 0.0, g * np.cos(q[0] + q[1])],
            ]
        )

    def energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """Kinetic plus potential energy in J; the potential P has ∂P/∂q = G(q)."""
        potential = self.g * (self.theta[3] * np.sin(q[0]) + self.theta[4] * np.sin(q[0] + q[1]))
        return float(0.5 * v @ self.D(q) @ v + potential)

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ = D⁻¹ (τ − C q̇ − G) of eq. (53)."""
        return np.linalg.solve(self.D(q), tau - self.C(q, v) @ v - self.G(q))


@pytest.fixture
def rng() -> np.random.Generator:
    """A generator seeded the same way in every test."""
    return np.random.default_rng(20160122)


@pytest.fixture(scope="session")
def analytic_elbow() -> AnalyticElbow:
    """The paper's elbow model with Table 1 parameters."""
    return AnalyticElbow()


@pytest.fixture(scope="session")
def robots() -> dict[str, elbowsat.Robot]:
    """The three registered robots, loaded once."""
    return {name: elbowsat.load_robot(name) for name in ROBOT_NAMES}


@pytest.fixture(scope="session")
def elbow(robots: dict[str, elbowsat.Robot]) -> elbowsat.Robot:
    """The bundled planar elbow of Section 4."""
    return robots["planar_elbow"]


def _random_configuration(model: pin.Model, rng: np.random.Generator) -> np.ndarray:
    return np.asarray(pin.integrate(model, pin.neutral(model), rng.uniform(-np.pi, np.pi, model.nv)))


@pytest.fixture(scope="session")
def random_configuration():
    """``random_configuration(model, rng)``: each velocity coordinate uniform in [−π, π] from the neutral one."""
    return _random_configuration


@pytest.fixture(scope="session")
def section4_result() -> elbowsat.SimulationResult:
    """The paper's Section 4 (10 s on the elbow), run once for the whole session."""
    return elbowsat.load_scenario().run()


#: A 2R arm with the kinematics and inertias of ERRATA 6, but with continuous joints and no <limit>.
CONTINUOUS_ELBOW_URDF = """<?xml version="1.0"?>
<robot name="continuous_elbow">
  <link name="base_link"/>
  <joint name="shoulder" type="continuous">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.3 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/>
    </inertial>
  </link>
  <joint name="elbow" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.08" iyz="0" izz="0.08"/>
    </inertial>
  </link>
  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
"""


@pytest.fixture
def continuous_elbow_urdf(tmp_path: Path) -> Path:
    """Path of a URDF whose two joints are continuous (nq = 4, nv = 2) and have no effort limit."""
    path = tmp_path / "continuous_elbow.urdf"
    path.write_text(CONTINUOUS_ELBOW_URDF)
    return path


@pytest.fixture
def tight_elbow_urdf(tmp_path: Path) -> Path:
    """Path of the bundled elbow with the forearm's range narrowed to [−1, 1] rad (the shoulder keeps [−π, π])."""
    base = Path(__file__).resolve().parents[1] / "robots" / "planar_elbow.urdf"
    text = base.read_text(encoding="utf-8").replace(
        '<limit effort="4.0" lower="-3.14159265359" upper="3.14159265359"',
        '<limit effort="4.0" lower="-1.0" upper="1.0"',
    )
    assert 'lower="-1.0" upper="1.0"' in text  # the bundled URDF still has the range this narrows
    path = tmp_path / "tight.urdf"
    path.write_text(text, encoding="utf-8")
    return path


#: Inertia about its axis of the one-joint rotor of :func:`rotor`, kg·m².
ROTOR_INERTIA = 0.05

ROTOR_URDF = f"""<?xml version="1.0"?>
<robot name="rotor">
  <link name="base">
    <inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="spin" type="revolute">
    <parent link="base"/><child link="disc"/><axis xyz="0 0 1"/>
    <limit lower="-100" upper="100" effort="10" velocity="100"/>
  </joint>
  <link name="disc">
    <inertial><origin xyz="0 0 0"/><mass value="2"/>
      <inertia ixx="0.03" iyy="0.03" izz="{ROTOR_INERTIA}" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
</robot>
"""


@pytest.fixture(scope="session")
def rotor(tmp_path_factory: pytest.TempPathFactory) -> elbowsat.Robot:
    """One revolute joint about the vertical axis (gravity does no work): (I + J_a) q̈ = τ − τ_f."""
    path = tmp_path_factory.mktemp("rotor") / "rotor.urdf"
    path.write_text(ROTOR_URDF)
    return elbowsat.load_robot(str(path))


# --- replays: the runs and pages that tests/viz/test_replay_*.py share -----------------------------


@pytest.fixture(scope="session")
def run_dir(tmp_path_factory) -> Path:
    """A 1 s Section 4 run of the elbow, saved as `elbowsat simulate` saves it."""
    folder = tmp_path_factory.mktemp("replay") / "run"
    elbowsat.Scenario.from_dict(SHORT).run().save(folder)
    return folder


@pytest.fixture(scope="session")
def comparison_dir(tmp_path_factory) -> Path:
    """A 1 s comparison of three controllers on the elbow."""
    from elbowsat.compare import compare  # on first use, as elbowsat itself imports it

    folder = tmp_path_factory.mktemp("replay") / "cmp"
    compare(elbowsat.Scenario.from_dict(SHORT), ["proposed", "slotine-li", "oracle"], folder, workers=2)
    return folder


@pytest.fixture(scope="session")
def page(run_dir, tmp_path_factory) -> Path:
    return elbowsat.replay(run_dir, html=tmp_path_factory.mktemp("page") / "replay.html")


@pytest.fixture(scope="session")
def comparison_page(comparison_dir, tmp_path_factory) -> Path:
    return elbowsat.replay(comparison_dir, html=tmp_path_factory.mktemp("page") / "comparison.html")


@pytest.fixture(scope="session")
def arms_without_meshes(tmp_path_factory) -> dict[str, Path]:
    """Pages of a 10 cm and a 10 m arm whose meshes are missing."""
    pages = {}
    for name, length in (("tiny", 0.05), ("big", 5.0)):
        run = _arm_without_meshes(tmp_path_factory.mktemp(name) / "arm", length)
        with pytest.warns(UserWarning) as caught:
            pages[name] = elbowsat.replay(run, html=run.parent / f"{name}.html")
        assert any("no meshes" in str(warning.message) for warning in caught)
    return pages


@pytest.fixture(scope="session")
def panda_pages(tmp_path_factory) -> dict[str, Path]:
    """A 0.6 s Panda run with its visual meshes: its page, and a page of it under 8 controllers' names."""
    folder = tmp_path_factory.mktemp("panda")
    run = elbowsat.Scenario.from_dict({"robot": "panda", "duration": 0.6}).run()
    names = ["proposed", "sadegh-horowitz", "slotine-li", "computed-torque", "pd-gravity", "oracle", "literal"]
    names.append("pid-antiwindup")  # the default Panda comparison without the mpc extra: 8 robots
    return {
        "single": elbowsat.replay(run, html=folder / "panda.html"),
        "comparison": elbowsat.replay(dict.fromkeys(names, run), html=folder / "cmp.html"),
    }
