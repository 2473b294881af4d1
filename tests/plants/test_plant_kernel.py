"""The Pinocchio plant's period three ways: the general RK4, RK4 on (q, v) stacked, and its compiled arithmetic.

The general :meth:`PinocchioPlant._rk4` (⊕ by ``pin.integrate``, one array per stage) is the
reference; :meth:`~PinocchioPlant._rk4_vector` (nq = nv) and the numba kernel of
:mod:`elbowsat.plants.rk4_kernel` must give the same state to the last bit, with and without
friction and armature, and the actuators (clipping, the violation flag, Ψu + w) the same as numpy.
Also: the disturbance drawn ahead by :meth:`Plant.drawing_ahead` is the one drawn per period, and
leaves the generator where per-period draws would.
"""

from __future__ import annotations

import numpy as np
import pytest

import elbowsat
from elbowsat.plants import PinocchioPlant
from elbowsat.plants.base import DRAW_BLOCK, Plant
from elbowsat.plants.sensor import Sensor

pytest.importorskip("numba")

SETTINGS = {
    "ideal": {},
    "friction": {"viscous_friction": 0.4, "coulomb_friction": 0.3, "armature": 0.02, "substeps": 2},
}


def _plants(robot: elbowsat.Robot, settings: dict) -> tuple[PinocchioPlant, PinocchioPlant]:
    return PinocchioPlant(robot, kernel="numba", **settings), PinocchioPlant(robot, kernel="numpy", **settings)


@pytest.mark.parametrize("name", ["planar_elbow", "panda"])
@pytest.mark.parametrize("setting", sorted(SETTINGS))
def test_three_rk4_paths_agree_to_the_last_bit(robots, name, setting, rng):
    robot = robots[name]
    compiled, numpy_plant = _plants(robot, SETTINGS[setting])
    assert compiled.kernel == "numba" and numpy_plant.kernel == "numpy"
    n = robot.nv
    for _ in range(20):
        q, v, tau = rng.uniform(-1, 1, n), rng.uniform(-2, 2, n), rng.uniform(-5, 5, n)
        h = 1e-3 / compiled.substeps_for(q, 1e-3)
        general = numpy_plant._rk4(q, v, tau, h)
        for path in (numpy_plant._rk4_vector(q, v, tau, h), compiled._rk4_compiled(q, v, tau, h)):
            for got, want in zip(path, general, strict=True):
                assert np.array_equal(got, want) and got.shape == want.shape
        periods = [plant._advance(q, v, tau, 1e-3) for plant in (compiled, numpy_plant)]
        assert all(np.array_equal(a, b) for a, b in zip(*periods, strict=True))


def test_compiled_path_takes_any_input_the_numpy_one_takes(robots, rng):
    robot = robots["panda"]
    compiled, numpy_plant = _plants(robot, {})
    q, v = rng.uniform(-1, 1, 7), rng.uniform(-1, 1, 7)
    readonly = np.array(q)
    readonly.setflags(write=False)
    for q_in, v_in in ((q.tolist(), v.tolist()), (readonly, v[::-1].copy()[::-1]), (q.astype(np.float32), v)):
        got = compiled._rk4_compiled(q_in, v_in, np.ones(7), 1e-3)
        want = numpy_plant._rk4(np.asarray(q_in, dtype=float), np.asarray(v_in, dtype=float), np.ones(7), 1e-3)
        assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))


@pytest.mark.parametrize("disturbance", [0.0, 0.5])
def test_actuators_agree(robots, disturbance, rng):
    robot = robots["planar_elbow"]
    limit = robot.torque_limit
    commands = [
        np.array([0.5, -0.5]) * limit,  # inside
        np.array([1.0, -1.0]) * limit,  # at the bound: not a violation
        np.array([1.5, -0.2]) * limit,  # over on one joint
        np.array([-0.0, 0.0]),
        np.array([np.nan, 0.0]),
        [3.0, -100.0],  # a list
        np.array([20.0, 1.0], dtype=np.float32),
    ]
    compiled, numpy_plant = (
        PinocchioPlant(
            robot, kernel=kernel, disturbance=disturbance, input_scaling=[1.2, 0.8], rng=np.random.default_rng(4)
        )
        for kernel in ("numba", "numpy")
    )
    for u_cmd in commands:
        got, want = compiled._actuators(u_cmd), numpy_plant._actuators(u_cmd)
        for a, b in zip(got[:3], want[:3], strict=True):
            assert a.tobytes() == b.tobytes(), (u_cmd, a, b)  # the same bits, signed zeros and NaN included
        assert got[3] is want[3] is bool(np.any(np.abs(np.asarray(u_cmd, dtype=float)) > limit))


class _Recorder(Plant):
    """A plant that does not move and keeps each period's disturbance."""

    engine = "test"

    def _advance(self, q, v, tau, dt):
        return q, v


@pytest.mark.parametrize("periods", [1, 5, DRAW_BLOCK, DRAW_BLOCK + 3])
def test_disturbance_drawn_ahead_is_the_one_drawn_per_period(elbow, periods):
    ahead, per_period = (_Recorder(elbow, disturbance=0.3, rng=np.random.default_rng(11)) for _ in range(2))
    zero = np.zeros(2)
    with ahead.drawing_ahead():
        drawn = [ahead.step(zero, zero, zero, 1e-3).w.copy() for _ in range(periods)]
    expected = [per_period.step(zero, zero, zero, 1e-3).w for _ in range(periods)]
    assert np.array_equal(np.array(drawn), np.array(expected))
    # the generator is where per-period draws left it: the next draws agree too
    assert ahead.rng.bit_generator.state == per_period.rng.bit_generator.state
    assert np.array_equal(ahead.step(zero, zero, zero, 1e-3).w, per_period.step(zero, zero, zero, 1e-3).w)


def test_no_drawing_ahead_when_the_sensor_shares_the_generator(elbow):
    shared = np.random.default_rng(5)
    plant = _Recorder(elbow, disturbance=0.3, rng=shared, sensor=Sensor(elbow.model, position_noise=1e-3, rng=shared))
    with plant.drawing_ahead():
        assert plant._block is None
    with _Recorder(elbow, rng=np.random.default_rng(0)).drawing_ahead():  # no disturbance: nothing drawn
        pass
