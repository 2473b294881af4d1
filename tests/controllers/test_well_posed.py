"""``proposed`` when the bounds bind: the loop is solved exactly and stays well-posed; ``literal`` diverges.

The acceptance of the issue "well-posed under binding saturation", checked on binding scenarios of
its family (elbow moves of 1–2 rad, t_d 0.35–0.7 s, ū 75–100 % of Table 1, Ψ = ψ I with ψ 0.8–1.3,
w̄ = 0.01, 8 s runs; UR5 and Panda moves whose bounds bind but hold the final pose), in a bounded
number of steps.
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pinocchio as pin
import pytest

import elbowsat
from elbowsat.controllers.adaptive.literal import LiteralAdaptiveSaturatedController

#: (t_d [s], ū as a fraction of Table 1, ψ, q_f [rad]) on the elbow, from (0, 0).
ELBOW_GRID = [
    (0.4, 1.0, 1.2, (1.0, 2.0)),
    (0.6, 0.8, 0.9, (1.5, 1.5)),
    (0.5, 0.9, 1.0, (2.0, 1.0)),
    (0.7, 0.75, 1.3, (1.2, 1.8)),
]
ADAPTIVE_BASELINES = ("slotine-li", "sadegh-horowitz")


def _elbow(td: float, scale: float, psi: float, qf: tuple[float, float], controller: str) -> dict:
    return {
        "controller": controller,
        "duration": 8.0,
        "trajectory": {"td": td, "qf": list(qf)},
        "plant": {"torque_limit": [13.0 * scale, 4.0 * scale], "input_scaling": [psi, psi], "disturbance": 0.01},
    }


def _run(data: dict) -> dict:
    result = elbowsat.Scenario.from_dict(data).run()
    metrics = result.metrics()
    metrics["finite"] = bool(all(np.isfinite(getattr(result, k)).all() for k in ("q", "v", "u", "eta", "theta_hat")))
    metrics["max_u_ratio"] = float(np.max(np.abs(result.u) / result.torque_limit))
    return metrics


@pytest.fixture(scope="module")
def elbow_runs():
    """Every (grid point, controller) of the elbow family, run in two worker processes."""
    jobs = [(point, c) for point in ELBOW_GRID for c in ("proposed", *ADAPTIVE_BASELINES)]
    with ProcessPoolExecutor(2) as pool:
        metrics = list(pool.map(_run, [_elbow(*point, c) for point, c in jobs]))
    return {job: m for job, m in zip(jobs, metrics, strict=True)}


@pytest.mark.parametrize("point", ELBOW_GRID)
def test_proposed_stays_finite_bounded_and_settles_on_the_elbow(elbow_runs, point):
    m = elbow_runs[(point, "proposed")]
    assert m["saturated_time_s"] > 0.05  # the bounds do bind
    assert not m["diverged"] and m["finite"]
    assert m["limit_violations"] == 0 and m["max_u_ratio"] <= 1.0
    assert m["final_tracking_error"] <= 0.05


def test_proposed_beats_the_adaptive_baselines_on_the_elbow(elbow_runs):
    ratios = []
    for point in ELBOW_GRID:
        best = min(elbow_runs[(point, c)]["rms_tracking_error"] for c in ADAPTIVE_BASELINES)
        ratios.append(elbow_runs[(point, "proposed")]["rms_tracking_error"] / best)
    assert math.exp(np.mean(np.log(ratios))) <= 0.5  # the defaults, the same for every controller
    assert max(ratios) <= 0.8


@pytest.mark.parametrize("name", ["ur5_binding", "panda_binding"])
def test_proposed_stays_finite_bounded_and_settles_on_the_arms(name):
    data = elbowsat.load_scenario(name).to_dict()
    data["duration"] = 4.0
    m = _run(data)
    assert m["saturated_time_s"] > 0.05
    assert not m["diverged"] and m["finite"]
    assert m["limit_violations"] == 0 and m["max_u_ratio"] <= 1.0
    assert m["final_tracking_error"] <= 0.05


@pytest.mark.slow
def test_a_slow_move_with_weak_actuators_needs_a_faster_lambda():
    """t_d = 0.7 s, ψ = 0.8: with Λ = I every law that drives r to 0 recovers at ~1 s⁻¹ and
    ``proposed`` only ties ``sadegh-horowitz``; with Λ = 5 I for all three it is well ahead."""
    point = (0.7, 1.0, 0.8, (2.0, 1.0))
    rms = {}
    for Lambda in (1.0, 5.0):
        for c in ("proposed", *ADAPTIVE_BASELINES):
            data = _elbow(*point, c)
            data["controller"] = {"name": c, "Lambda": Lambda}
            rms[(c, Lambda)] = _run(data)["rms_tracking_error"]
    ratio = {lam: rms[("proposed", lam)] / min(rms[(c, lam)] for c in ADAPTIVE_BASELINES) for lam in (1.0, 5.0)}
    assert ratio[1.0] <= 1.1  # about even with Λ = I: the limit documented in docs/saturation-study.md
    assert ratio[5.0] <= 0.5
    assert rms[("proposed", 5.0)] < rms[("proposed", 1.0)]


def _arm(name: str, controller: str, td: float | None = None, bound: float = 1.0, payload: float | None = None):
    """A shipped UR5/Panda binding scenario, 4 s, with t_d, the bounds (× ``bound``) or the payload replaced."""
    data = elbowsat.load_scenario(name).to_dict()
    data["controller"], data["duration"] = controller, 4.0
    if td is not None:
        data["trajectory"]["td"] = td
    data["plant"]["torque_limit"] = [bound * x for x in data["plant"]["torque_limit"]]
    if payload is not None:
        data["plant"]["payload"] = payload
    return data


#: (scenario, t_d [s], bound scale): the shipped binding moves, and faster ones (whose final pose the
#: bounds can still hold with the shipped 2 kg payload).
ARM_GRID = [
    ("ur5_binding", None, 1.0),
    ("panda_binding", None, 1.0),
    ("ur5_binding", 0.4, 0.8),
    ("panda_binding", 0.4, 1.0),
]


@pytest.fixture(scope="module")
def arm_runs():
    jobs = [(point, c) for point in ARM_GRID for c in ("proposed", *ADAPTIVE_BASELINES)]
    with ProcessPoolExecutor(2) as pool:
        metrics = list(pool.map(_run, [_arm(point[0], c, point[1], point[2]) for point, c in jobs]))
    return {job: m for job, m in zip(jobs, metrics, strict=True)}


@pytest.mark.slow
def test_proposed_beats_the_adaptive_baselines_on_the_arms(arm_runs):
    ratios = []
    for point in ARM_GRID:
        m = arm_runs[(point, "proposed")]
        assert m["saturated_time_s"] > 0.05 and not m["diverged"] and m["finite"]
        assert m["max_u_ratio"] <= 1.0 and m["final_tracking_error"] <= 0.05
        best = min(arm_runs[(point, c)]["rms_tracking_error"] for c in ADAPTIVE_BASELINES)
        ratios.append(m["rms_tracking_error"] / best)
    # with the sampling-aware K (no floor of 1 on Panda's light joints 5 and 7), the shipped
    # panda_binding move is about even (0.98, docs/results.md); the faster moves stay far ahead
    assert max(ratios) <= 1.0
    assert math.exp(np.mean(np.log(ratios))) <= 0.5


def test_proposed_stays_finite_where_the_bounds_cannot_hold_the_final_pose():
    """Panda, 3 kg, bounds × 0.8: the adaptation–reference loop under persistent saturation stays resolved."""
    data = _arm("panda_binding", "proposed", td=0.4, bound=0.8, payload=3.0)
    scenario = elbowsat.Scenario.from_dict(data)
    plant = scenario.build().plant
    gravity = pin.computeGeneralizedGravity(plant.model, plant.model.createData(), np.array(data["trajectory"]["qf"]))
    assert np.max(np.abs(gravity) / (plant.input_scaling * plant.torque_limit)) > 1.0  # no controller can hold it
    m = _run(data)
    assert not m["diverged"] and m["finite"]
    assert m["limit_violations"] == 0 and m["max_u_ratio"] <= 1.0


@pytest.mark.parametrize("dt", [0.0005, 0.002])
def test_proposed_is_well_posed_at_other_control_periods(dt):
    m = _run(_elbow(0.4, 0.8, 0.9, (1.0, 2.0), "proposed") | {"dt": dt, "duration": 3.0})
    assert not m["diverged"] and m["finite"] and m["max_u_ratio"] <= 1.0


def test_literal_diverges_where_proposed_does_not():
    literal = _run(_elbow(0.6, 1.0, 1.3, (1.0, 2.0), "literal") | {"duration": 1.0})
    proposed = _run(_elbow(0.6, 1.0, 1.3, (1.0, 2.0), "proposed") | {"duration": 1.0})
    assert literal["diverged"] and literal["diverged_at_s"] < 0.2  # ERRATA 9: within tens of ms
    assert literal["limit_violations"] == 0
    assert not proposed["diverged"]


# --- the solve of one sample ----------------------------------------------------------------


def _binding_controller():
    """The elbow's proposed controller after a few samples with the bounds binding."""
    robot = elbowsat.load_robot("planar_elbow")
    controller = elbowsat.AdaptiveSaturatedController(robot, gains=elbowsat.AdaptiveSaturatedGains.paper(zeta_hat0=1.0))
    rng = np.random.default_rng(3)
    q, v = np.array([0.2, 0.4]), np.zeros(2)
    for k in range(6):
        q_d, v_d, a_d = np.array([1.0, 2.0]) * (1 + 0.1 * k), np.array([3.0, 4.0]), np.array([30.0, 40.0])
        eta = controller.eta.copy()
        controller.update(q, v, q_d, v_d, a_d)
        yield controller, q, v, eta
        q, v = q + 0.001 * v + rng.uniform(-1e-3, 1e-3, 2), v + rng.uniform(-0.05, 0.05, 2)


def test_the_returned_phi_is_the_fixed_point_of_the_loop():
    """Φ = b(‖η̇(δ)‖ + ‖η̈(δ)‖‖η‖) with δ = sat(v) − v and v = (26) at that same Φ."""
    for controller, q, v, eta in _binding_controller():
        state = controller.state
        maps = controller.model_reference.maps(q, v, eta)
        eta_dot = maps.A @ state.delta + maps.B @ eta  # (16), independently of ReferenceMaps.eta_dot
        expected = controller.gains.b * (
            np.linalg.norm(eta_dot) + np.linalg.norm(maps.B @ eta_dot) * np.linalg.norm(eta)
        )
        assert np.any(state.delta != 0.0)
        assert state.Phi == pytest.approx(expected, rel=1e-8)
        np.testing.assert_allclose(state.u, np.clip(state.v, -controller.torque_limit, controller.torque_limit))


def test_zeta_hat_is_projected_so_the_loop_contracts():
    """ζ̂ ≤ ζ̄, and the map Φ ↦ Φ' of the sample has gain at most loop_gain."""
    for controller, q, v, eta in _binding_controller():
        maps = controller.model_reference.maps(q, v, eta)
        bound = controller.zeta_bound(maps, eta)
        assert controller.state.zeta_hat <= bound * (1 + 1e-12)
        b, limit = controller.gains.b, controller.torque_limit
        z = controller.state.v * 0.0 + 0.3  # any z: the bound holds for all of them
        v0 = controller.state.v

        def step(phi, controller=controller, maps=maps, bound=bound, z=z, v0=v0, eta=eta, b=b, limit=limit):
            eps = controller.epsilon(phi)
            v_req = v0 - controller.constants.Psi0_inv * (bound * phi / (np.linalg.norm(z) + eps)) * z
            eta_dot = maps.A @ (np.clip(v_req, -limit, limit) - v_req) + maps.B @ eta
            return b * (np.linalg.norm(eta_dot) + np.linalg.norm(maps.B @ eta_dot) * np.linalg.norm(eta))

        phis = np.linspace(0.0, 10.0 * max(controller.state.Phi, 1.0), 25)
        values = np.array([step(phi) for phi in phis])
        slopes = np.abs(np.diff(values)) / np.diff(phis)
        assert slopes.max() <= controller.gains.loop_gain * (1 + 1e-9)


@pytest.mark.parametrize("value", [0.0, 1.0, 1.5, -0.2])
def test_a_loop_gain_that_breaks_the_contraction_is_refused(value):
    with pytest.raises(elbowsat.InvalidGainError, match="loop-gain condition"):
        elbowsat.AdaptiveSaturatedGains.paper(loop_gain=value)
    with pytest.raises(elbowsat.ElbowsatError, match="loop-gain condition"):
        elbowsat.Scenario.from_dict({"controller": {"name": "proposed", "loop_gain": value}}).build()


def test_literal_is_the_printed_law_and_is_registered():
    assert elbowsat.CONTROLLERS["literal"] is LiteralAdaptiveSaturatedController
    assert issubclass(LiteralAdaptiveSaturatedController, elbowsat.AdaptiveSaturatedController)
