"""The compiled kernel of ``proposed`` against its numpy path and against torques recorded before it existed.

``tests/data/kernel_reference.npz`` holds the inputs and torques of the first samples of
``panda_binding`` and ``planar_elbow_binding`` recorded on commit 60459e4, before the kernel
(``tests/data/record_kernel_fixture.py`` says how). The bounds bind in both.
Every comparison of the two kernels, and of either with the recording, holds each quantity within
:data:`~elbowsat.controllers.adaptive.kernel.AGREEMENT` (1e-10) of its scale, 1 + its largest
magnitude at that sample, as the kernel's docstring states.
The first test that builds a numba controller compiles the kernel (or loads numba's cache).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import recorded_gains

import elbowsat
from elbowsat.controllers import AdaptiveSaturatedController, AdaptiveSaturatedGains
from elbowsat.controllers.adaptive import law
from elbowsat.controllers.adaptive.constants import REST_TOLERANCE, LawConstants
from elbowsat.controllers.adaptive.loop import back_at_rest
from elbowsat.exceptions import KernelError, MissingExtraError, NonFiniteError
from elbowsat.kernels import KERNEL_VARIABLE, resolve_kernel
from elbowsat.sim import Scenario, load_scenario
from elbowsat.sim.simulation import simulate

pytest.importorskip("numba")

from elbowsat.controllers.adaptive.compiled import pack  # imports numba
from elbowsat.controllers.adaptive.kernel import AGREEMENT, unpack

FIXTURE = Path(__file__).parents[1] / "data" / "kernel_reference.npz"
KEYS = ("q", "v", "q_d", "v_d", "a_d")
# AGREEMENT (1e-10): the two kernels, and each with the recording (made by another NumPy and
# Pinocchio build, whose roundings θ̂ and η integrate over the replay), agree within this fraction of
# each quantity's scale. Measured at most 6e-13 on the replays and 2e-12 on the random states (numpy
# 2.3 and 2.4, pin 3.9 and 4.1); the bound is the loop solve's own relative tolerance.
#: The shortcut after the return to rest changes the torque by less than this fraction of the run's largest.
REST_RTOL = 1e-12


def assert_agree(got, expected, err_msg: str = "") -> None:
    """|got − expected| ≤ AGREEMENT (1 + max |expected|), entry by entry (one sample's vector or scalar)."""
    expected = np.atleast_1d(np.asarray(expected, dtype=float))
    scale = 1.0 + (np.abs(expected).max() if expected.size else 0.0)
    np.testing.assert_allclose(np.atleast_1d(got), expected, rtol=0.0, atol=AGREEMENT * scale, err_msg=err_msg)


def _controller(name: str, kernel: str) -> AdaptiveSaturatedController:
    data = load_scenario(name).to_dict()
    data["duration"] = 0.01
    model = Scenario.from_dict(data).build().robot.model
    data["controller_options"] = {**data.get("controller_options", {}), **recorded_gains(model)}  # the recorded code's
    setup = Scenario.from_dict(data).build()
    c = setup.controller
    assert isinstance(c, AdaptiveSaturatedController)
    return AdaptiveSaturatedController(setup.robot, dt=c.dt, torque_limit=c.torque_limit, gains=c.gains, kernel=kernel)


def _replay(controller: AdaptiveSaturatedController, inputs: dict[str, np.ndarray]) -> tuple[np.ndarray, list]:
    controller.reset()
    torques, states = [], []
    for k in range(len(inputs["q"])):
        torques.append(controller.update(*(inputs[key][k] for key in KEYS)))
        states.append(controller.state)
    return np.array(torques), states


@pytest.fixture(scope="module")
def reference() -> dict[str, dict[str, np.ndarray]]:
    with np.load(FIXTURE) as data:
        out: dict[str, dict[str, np.ndarray]] = {}
        for key in data.files:
            if "/" in key:
                name, field = key.split("/")
                out.setdefault(name, {})[field] = data[key]
    return out


@pytest.fixture(scope="module")
def replays(reference):
    """Both kernels replayed on both recorded runs: {(name, kernel): (u, states)}."""
    return {
        (name, kernel): _replay(_controller(name, kernel), inputs)
        for name, inputs in reference.items()
        for kernel in ("numpy", "numba")
    }


@pytest.mark.parametrize("kernel", ["numpy", "numba"])
@pytest.mark.parametrize("name", ["panda_binding", "planar_elbow_binding"])
def test_torques_match_the_recorded_run(reference, replays, name, kernel):
    expected = reference[name]["u"]
    u, states = replays[(name, kernel)]
    assert any(np.any(s.delta != 0) for s in states), "the bounds must bind in the fixture"
    for k, (got, want) in enumerate(zip(u, expected, strict=True)):
        assert_agree(got, want, err_msg=f"sample {k}")


@pytest.mark.parametrize("name", ["panda_binding", "planar_elbow_binding"])
def test_kernels_agree_on_the_whole_state(replays, name):
    (_, numpy_states), (_, numba_states) = replays[(name, "numpy")], replays[(name, "numba")]
    for k, (a, b) in enumerate(zip(numpy_states, numba_states, strict=True)):
        for field in ("u", "v", "delta", "eta", "theta_hat", "Phi", "zeta_hat"):
            assert_agree(getattr(b, field), getattr(a, field), err_msg=f"{field} at sample {k}")


def _random_inputs(rng: np.random.Generator, nq: int, nv: int, scale: float) -> tuple[np.ndarray, ...]:
    return tuple(scale * rng.uniform(-1.0, 1.0, size) for size in (nq, nv, nq, nv, nv))


@pytest.mark.parametrize("robot", ["planar_elbow", "panda"])
def test_kernels_agree_on_random_states_and_keep_the_state_on_failure(robot):
    """Seeded states up to |x| ≤ 1e6, from rest and after a binding: same torque, or the same error and no change."""
    rng = np.random.default_rng(14)
    model = elbowsat.load_robot(robot)
    pair = [AdaptiveSaturatedController(model, kernel=k) for k in ("numpy", "numba")]
    outcomes = {"finite": 0, "raised": 0}
    for trial in range(120):
        scale = 10.0 ** rng.uniform(-2, 6)
        warm_up = _random_inputs(rng, model.nq, model.nv, 1.0) if trial % 2 else None
        args = _random_inputs(rng, model.nq, model.nv, scale)
        results = []
        for c in pair:
            c.reset()
            if warm_up is not None:  # leave the shortcut: a sample where the bounds bind
                c.update(*warm_up[:4], 1e3 * np.ones(model.nv))
            before = (c.eta.copy(), c.theta_hat.copy(), c.zeta_hat, c.state, c.reference_at_rest)
            try:
                u = c.update(*args)
            except NonFiniteError:
                after = (c.eta, c.theta_hat, c.zeta_hat, c.state, c.reference_at_rest)
                np.testing.assert_array_equal(after[0], before[0])
                np.testing.assert_array_equal(after[1], before[1])
                assert after[2] == before[2] and after[4] == before[4]
                np.testing.assert_array_equal(after[3].u, before[3].u)
                results.append(None)
                continue
            assert np.all(np.abs(u) <= c.torque_limit)
            assert np.isfinite(c.eta).all() and np.isfinite(c.theta_hat).all() and np.isfinite(c.zeta_hat)
            results.append(u)
        a, b = results
        if a is None or b is None:  # on the edge of overflow the two roundings may fall either way
            outcomes["raised"] += 1
            continue
        outcomes["finite"] += 1
        assert_agree(b, a, err_msg=f"trial {trial}")
    assert outcomes["finite"] > 20


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # numpy reports the overflow it hits on the way
def test_issue_reproducers_raise_and_leave_the_state(elbow):
    for kernel in ("numpy", "numba"):
        # the issue's reproducers were found with the elbow's gains of the time, Section 4's
        c = AdaptiveSaturatedController(elbow, kernel=kernel, gains=AdaptiveSaturatedGains.paper())
        for args in (
            ([1e6, -1e6], [1e6, 1e6], [0, 0], [0, 0], [1e6, 1e6]),
            ([0, 0], [1e150, 1e150], [0, 0], [0, 0], [0, 0]),
            ([0, 0], [0, 0], [0, 0], [0, 0], [1e300, 1e300]),
        ):
            c.reset()
            c.update([0.1, 0.1], [0, 0], [0, 0], [0, 0], [0, 0])
            eta, theta_hat, zeta_hat, u = c.eta.copy(), c.theta_hat.copy(), c.zeta_hat, c.state.u
            with pytest.raises(NonFiniteError, match="nothing is advanced"):
                c.update(*args)
            np.testing.assert_array_equal(c.eta, eta)
            np.testing.assert_array_equal(c.theta_hat, theta_hat)
            np.testing.assert_array_equal(c.state.u, u)
            assert c.zeta_hat == zeta_hat
            c.update([0.1, 0.1], [0, 0], [0, 0], [0, 0], [0, 0])  # and it keeps working
            assert np.isfinite(c.theta_hat).all()


def test_the_reference_returns_to_rest_and_the_torque_does_not_change(monkeypatch):
    """planar_elbow_binding: after the bounds stop binding, η decays and the shortcut is taken again."""
    data = load_scenario("planar_elbow_binding").to_dict()
    data["duration"] = 2.2
    scenario = Scenario.from_dict(data)
    setup = scenario.build()
    controller = _controller("planar_elbow_binding", "numpy")  # the replays' gains
    result = simulate(controller, setup.plant, setup.trajectory, scenario.duration)
    inputs = {key: np.asarray(getattr(result, key)) for key in KEYS}
    runs = {}
    for kernel in ("numpy", "numba"):
        c = _controller("planar_elbow_binding", kernel)
        c.reset()
        u, at_rest = [], []
        for k in range(len(inputs["q"])):
            u.append(c.update(*(inputs[key][k] for key in KEYS)))
            at_rest.append(c.reference_at_rest)
        runs[kernel] = (np.array(u), np.array(at_rest))
    for _, at_rest in runs.values():
        first_free = int(np.argmin(at_rest))  # the first binding leaves the rest
        assert not at_rest[first_free] and at_rest[-1], "the reference must come back to rest"
        back = first_free + int(np.argmax(at_rest[first_free:]))
        assert at_rest[back:].all()
    np.testing.assert_array_equal(runs["numpy"][1], runs["numba"][1])
    monkeypatch.setattr(law, "back_at_rest", lambda *args: False)  # never back: the law without the shortcut
    never = _controller("planar_elbow_binding", "numpy")
    u_never = np.array([never.update(*(inputs[key][k] for key in KEYS)) for k in range(len(inputs["q"]))])
    assert not never.reference_at_rest
    u_rest = runs["numpy"][0]
    np.testing.assert_allclose(u_rest, u_never, rtol=0.0, atol=REST_RTOL * np.abs(u_never).max())
    for k in range(len(u_never)):  # and the compiled shortcut is the numpy one
        assert_agree(runs["numba"][0][k], u_rest[k], err_msg=f"sample {k}")


def test_back_at_rest_is_the_stated_rule():
    assert back_at_rest(True, 0.0, 0.0)
    assert back_at_rest(True, REST_TOLERANCE, REST_TOLERANCE)
    assert not back_at_rest(False, 0.0, 0.0)
    assert not back_at_rest(True, 2 * REST_TOLERANCE, 0.0)
    assert not back_at_rest(True, 0.0, 2 * REST_TOLERANCE)


def test_continuous_joints_through_the_kernel(continuous_elbow_urdf):
    """nq ≠ nv: p = q ⊖ q_d by pin.difference on both paths."""
    robot = elbowsat.load_robot(continuous_elbow_urdf, torque_limit=[13.0, 4.0])
    rng = np.random.default_rng(3)
    pair = [AdaptiveSaturatedController(robot, kernel=k) for k in ("numpy", "numba")]
    import pinocchio as pin

    for _ in range(50):
        q, q_d = pin.randomConfiguration(robot.model), pin.randomConfiguration(robot.model)
        v, v_d, a_d = (rng.uniform(-3, 3, 2) for _ in range(3))
        u_a, u_b = (c.update(q, v, q_d, v_d, a_d) for c in pair)
        assert_agree(u_b, u_a)


def test_kernel_selection(monkeypatch, elbow):
    monkeypatch.setenv(KERNEL_VARIABLE, "numpy")
    assert AdaptiveSaturatedController(elbow).kernel == "numpy"
    monkeypatch.setenv(KERNEL_VARIABLE, "numba")
    assert AdaptiveSaturatedController(elbow).kernel == "numba"
    assert AdaptiveSaturatedController(elbow, kernel="numpy").kernel == "numpy"  # the argument wins
    assert elbowsat.CONTROLLERS["literal"](elbow).kernel == "numpy"  # its own loop: always numpy
    monkeypatch.setenv(KERNEL_VARIABLE, "fortran")
    with pytest.raises(KernelError, match="ELBOWSAT_KERNEL 'fortran'"):
        AdaptiveSaturatedController(elbow)
    monkeypatch.delenv(KERNEL_VARIABLE)
    assert resolve_kernel() == "numba"
    from elbowsat import kernels

    monkeypatch.setattr(kernels, "numba_available", lambda: False)  # as on a machine without the extra
    assert resolve_kernel() == "numpy"
    with pytest.raises(MissingExtraError, match=r"pip install 'elbowsat\[fast\]'"):
        resolve_kernel("numba")


def test_import_elbowsat_does_not_import_numba():
    code = "import sys, elbowsat; sys.exit('numba' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_the_paper_regressor_through_the_kernel(reference):
    """A regressor other than Slotine–Li's two calls: the kernel takes its Y as it is."""
    inputs = reference["planar_elbow_binding"]
    data = load_scenario("planar_elbow_binding").to_dict()
    data["duration"] = 0.01
    setup = Scenario.from_dict(data).build()
    c0 = setup.controller
    pair = [
        AdaptiveSaturatedController(setup.robot, dt=c0.dt, torque_limit=c0.torque_limit, regressor="paper", kernel=k)
        for k in ("numpy", "numba")
    ]
    (u_a, states), (u_b, _) = (_replay(c, inputs) for c in pair)
    assert any(np.any(s.delta != 0) for s in states)
    for k in range(len(u_a)):
        assert_agree(u_b[k], u_a[k], err_msg=f"sample {k}")


def test_inputs_of_any_form_reach_the_kernel(elbow):
    """Lists, ints, read-only and strided arrays: checked, converted, and the same torque as numpy's."""
    pair = [AdaptiveSaturatedController(elbow, kernel=k) for k in ("numpy", "numba")]
    grid = np.arange(20.0).reshape(10, 2) / 10.0
    readonly = np.array([0.3, -0.2])
    readonly.setflags(write=False)
    for args in (
        ([0.1, 0.2], [0, 1], [0, 0], [0, 0], [0, 0]),
        (grid[:, 0][:2], grid[:, 1][:2], readonly, np.zeros(2, dtype=np.float32), np.array([1, 2])),
    ):
        u = [c.update(*args) for c in pair]
        assert_agree(u[1], u[0])
    with pytest.raises(elbowsat.ShapeError, match="q_d must have length 2"):
        pair[1].update([0.1, 0.2], [0, 0], [0, 0, 0], [0, 0], [0, 0])


def test_the_constants_reach_the_kernel_by_name(elbow):
    """compiled.pack then kernel.unpack give back every field of LawConstants, and the columns of Y."""
    c = AdaptiveSaturatedController(elbow, kernel="numpy").constants
    columns = np.arange(c.leak.size)[::-1].copy()
    unpacked, got_columns = unpack(pack(c, columns), c.K.size, c.leak.size)
    assert type(unpacked) is LawConstants and unpacked._fields == c._fields
    for name in c._fields:
        np.testing.assert_array_equal(getattr(unpacked, name), getattr(c, name), err_msg=name)
    assert isinstance(unpacked.max_iterations, int)
    np.testing.assert_array_equal(got_columns, columns)


def test_a_reset_restarts_the_compiled_loop_solve(elbow):
    """After reset(), the compiled path starts from the state reset() makes, as the numpy one does."""
    pair = [AdaptiveSaturatedController(elbow, kernel=k) for k in ("numpy", "numba")]
    args = ([0.3, -0.2], [2.0, 1.0], [0.0, 0.0], [0.0, 0.0], [40.0, 40.0])  # the bounds bind
    for c in pair:
        c.update(*args)
        c.reset()
        assert c.state.Phi == 0.0 and c.reference_at_rest
    first = [c.update(*args) for c in pair]
    assert_agree(first[1], first[0])
    assert_agree(pair[1].state.Phi, pair[0].state.Phi)


def test_the_docstrings_state_the_agreement_the_tests_check():
    import elbowsat.controllers.adaptive.kernel as kernel_module

    assert AGREEMENT == 1e-10
    assert "1e-10" in (kernel_module.__doc__ or "")
    assert "1e-10" in (__doc__ or "")
