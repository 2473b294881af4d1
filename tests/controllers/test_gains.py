"""Gains: frozen, validated when built, sampling-aware defaults on every model, the paper's in Section 4's file."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

import elbowsat
from elbowsat import AdaptiveSaturatedGains
from elbowsat.exceptions import InvalidGainError, ShapeError


def test_gains_are_frozen():
    gains = AdaptiveSaturatedGains()
    with pytest.raises(dataclasses.FrozenInstanceError):
        gains.K = (20.0, 4.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        gains.b = 3.0


def test_vector_gains_are_read_only():
    gains = AdaptiveSaturatedGains(K=(15.0, 3.0))
    with pytest.raises(ValueError, match="read-only"):
        gains.K[0] = 100.0


def test_paper_gains_are_section4_and_the_shipped_scenario_spells_out_the_same():
    g = AdaptiveSaturatedGains.paper()
    np.testing.assert_array_equal(g.K, [15.0, 3.0])
    assert float(g.Lambda) == 1.0 and float(g.Gamma) == 0.2 and float(g.Psi0) == 1.0
    assert (g.k1, g.k2, g.k3, g.k4, g.k5, g.b) == (1.0, 0.03, 5.0, 2.0, 0.1, 2.0)
    assert g.theta_hat0_scale == 0.5
    assert g.nominal_scale == 0.75
    assert g.zeta_hat0 == 0.0
    # the shipped Section 4 scenario builds exactly these gains; no other elbow file holds them
    controller = elbowsat.load_scenario().build().controller
    assert controller.gains.to_dict() == g.to_dict()


def test_the_elbow_gets_the_generic_sampling_aware_defaults(elbow, analytic_elbow):
    """On the elbow K ∝ m_min, the coupled bound at its margin, Λ = 5 (no motion known), θ̂(0) = θ: as on any URDF."""
    from elbowsat.controllers.sampling import COUPLED_MARGIN, gain_scales

    controller = elbowsat.AdaptiveSaturatedController(elbow, dt=0.001)
    t1, t2, t3 = analytic_elbow.theta[:3]
    det_min = t1 * t3 - t3**2 - t2**2
    m_min = np.array([det_min / t3, det_min / (t1 + 2 * t2)])  # from eq. (53), at cos q2 = ±1
    per_inertia = controller.K / m_min
    assert per_inertia[0] == pytest.approx(per_inertia[1], rel=1e-2)  # one bandwidth K_i / m_i,min on both joints
    assert 0.001 * per_inertia[0] <= 0.5 * (1 + 1e-2)  # within the per-joint margin
    # the coupled loop binds on the elbow: Δt λmax(D⁻¹K) sits on its margin
    assert 0.001 * gain_scales(elbow.model).loop_rate(controller.K) == pytest.approx(COUPLED_MARGIN)
    np.testing.assert_array_equal(controller.Lambda, [5.0, 5.0])
    assert controller.gains.theta_hat0_scale == 1.0
    assert 0 < controller.Gamma.max() <= 3.0
    # the leakages of (27) and (28) are the paper's: Γ k2 = 0.2 × 0.03 at the rule's Γ = 3, k2 k3 = 0.03 × 5
    assert controller.gains.k2 == pytest.approx(0.006 / 3)
    assert controller.gains.k2 * controller.gains.k3 == pytest.approx(0.15)


@pytest.mark.parametrize(
    ("demand", "dt", "expected"),
    [
        (None, 0.001, 5.0),  # the motion is not known: the binding value
        (0.3, 0.001, 30.0),  # the bounds allow the motion
        (1.0, 0.001, 30.0),
        (2.0, 0.001, 5.0),  # 30 / 8 < 5
        (1.5, 0.001, 30.0 / 1.5**3),
        (0.5, 0.01, 5.0),  # the margin 0.05 / Δt
        (0.5, 0.002, 25.0),
    ],
)
def test_lambda_follows_the_motions_demand(demand, dt, expected):
    from elbowsat.controllers.sampling import motion_lambda

    assert motion_lambda(demand, dt) == pytest.approx(expected)


def test_lambda_falls_with_the_demand_and_stays_within_its_margin():
    from elbowsat.controllers.sampling import motion_lambda

    demands = np.linspace(0.0, 5.0, 101)
    values = np.array([motion_lambda(float(d), 0.001) for d in demands])
    assert np.all(np.diff(values) <= 0)
    assert np.all((values >= 5.0) & (0.001 * values <= 0.05))


def test_a_scenario_gives_the_controller_the_lambda_of_its_move():
    """A scenario knows its desired motion: the binding elbow move gets Λ = 5, a slow one Λ = 30, a given Λ stays."""
    from elbowsat.sim import load_scenario

    binding = load_scenario("planar_elbow_binding").to_dict()
    binding["controller_options"] = {}
    assert float(elbowsat.Scenario.from_dict(binding).build().controller.Lambda[0]) == pytest.approx(5.0)
    slow = {"duration": 6.0, "trajectory": {"kind": "cubic", "q0": [0.0, 0.0], "qf": [0.2, 0.2], "td": 5.0}}
    assert float(elbowsat.Scenario.from_dict(slow).build().controller.Lambda[0]) == pytest.approx(30.0)
    given = {**slow, "controller": {"Lambda": 2.0}}
    assert float(elbowsat.Scenario.from_dict(given).build().controller.Lambda[0]) == pytest.approx(2.0)
    for name in ("slotine-li", "sadegh-horowitz", "pd-gravity"):  # every user of the rule
        built = elbowsat.Scenario.from_dict(binding, controller=name).build().controller
        assert float(np.asarray(built.describe().get("Lambda", built.Lambda)).ravel()[0]) == pytest.approx(5.0)


def test_for_model_overrides(elbow):
    g = AdaptiveSaturatedGains.for_model(elbow.model, K=(20.0, 4.0), b=3.0)
    np.testing.assert_array_equal(g.K, [20.0, 4.0])
    assert g.b == 3.0
    assert g.complete


@pytest.mark.parametrize("dt", [0.0005, 0.001, 0.002, 0.01])
@pytest.mark.parametrize("name", ["planar_elbow", "ur5", "panda"])
def test_defaults_keep_the_sampling_margins(robots, name, dt, rng, random_configuration):
    """Δt K_i / m_i ≤ 0.5 and Δt λmax(D⁻¹K) ≤ 0.8 at the rule's sampled configurations, within 25 % at fresh
    random ones; Δt Λ ≤ 0.05."""
    model = robots[name].model
    controller = elbowsat.AdaptiveSaturatedController(robots[name], dt=dt)
    data = model.createData()
    root = np.sqrt(controller.K)
    for _ in range(30):
        q = random_configuration(model, rng)
        upper = np.array(pin.computeMinverse(model, data, q))
        minv = np.triu(upper) + np.triu(upper, 1).T
        assert np.all(dt * controller.K / (1.0 / np.diag(minv)) <= 0.625)
        assert dt * np.linalg.eigvalsh(root[:, None] * minv * root[None, :]).max() <= 1.0  # λ(D⁻¹K), symmetrised
    assert np.all(dt * controller.Lambda <= 0.05 + 1e-12)


def test_no_sampling_aware_gain_is_a_clear_error(robots):
    """At dt = 1 s no K is both stable in the lightest pose and useful in the heaviest: the error names the joint."""
    with pytest.raises(InvalidGainError, match=r"no sampling-aware K exists at dt = 1 s for joint '.+'.*use dt ≤"):
        elbowsat.AdaptiveSaturatedController(robots["panda"], dt=1.0)


def test_a_user_gain_that_breaks_the_margin_is_kept_with_a_warning(elbow):
    from elbowsat.exceptions import SamplingMarginWarning

    with pytest.warns(SamplingMarginWarning, match=r"joint 'elbow' gives Δt·K/m = .* over the margin 0.5"):
        controller = elbowsat.AdaptiveSaturatedController(elbow, dt=0.01, gains=AdaptiveSaturatedGains(K=10.0))
    np.testing.assert_array_equal(controller.K, [10.0, 10.0])


def test_a_user_gain_within_each_joints_margin_that_breaks_the_coupled_one_warns(robots):
    """K = 500 m_min on UR5 keeps Δt K_i/m_i,min = 0.5 on every joint, but the coupled loop's Δt λmax(D⁻¹K) is 1.35."""
    from elbowsat.controllers.sampling import gain_scales
    from elbowsat.exceptions import SamplingMarginWarning

    K = 500.0 * gain_scales(robots["ur5"].model).m_min
    margin = r"Δt·λmax\(D⁻¹K\) = 1\.3\d over the coupled r-loop's margin 0\.8"
    with pytest.warns(SamplingMarginWarning, match=margin):
        controller = elbowsat.AdaptiveSaturatedController(robots["ur5"], gains=AdaptiveSaturatedGains(K=K))
    np.testing.assert_array_equal(controller.K, K)


@pytest.mark.parametrize(("K", "Psi0"), [(0.2, 1.0), (0.4, 1.0), ((15.0, 0.5), 1.0), (3.0, (1.0, 6.0))])
def test_lemma1_holds_for_every_positive_K(elbow, K, Psi0):
    """ERRATA 14: the printed 2 λmin(K) > λmax(Ψ0) is not needed; K ≻ 0 is the only condition."""
    gains = AdaptiveSaturatedGains(K=K, Psi0=Psi0)
    controller = elbowsat.AdaptiveSaturatedController(elbow, gains=gains)
    assert np.all(controller.K > 0)


def test_a_scenario_with_K_0_2_on_the_elbow_is_accepted():
    setup = elbowsat.Scenario.from_dict({"controller": {"K": 0.2}, "duration": 0.01}).build()
    np.testing.assert_array_equal(setup.controller.K, [0.2, 0.2])


@pytest.mark.parametrize("name", ["Lambda", "K", "Gamma", "Psi0", "k1", "k2", "k3", "k4", "k5", "nominal_scale"])
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf")])
def test_non_positive_or_non_finite_gains_are_rejected(name, value):
    with pytest.raises(InvalidGainError, match=f"{name} must be positive"):
        AdaptiveSaturatedGains(**{name: value})


def test_one_entry_list_is_not_broadcast(elbow):
    """A scalar is the same on every joint; a list must have one entry per joint (K = [15.0] is refused)."""
    with pytest.raises(ShapeError, match="K must be a scalar or have 2 entries"):
        elbowsat.AdaptiveSaturatedController(elbow, gains=AdaptiveSaturatedGains(K=[15.0]))


def test_one_negative_entry_is_rejected():
    with pytest.raises(InvalidGainError, match="K must be positive"):
        AdaptiveSaturatedGains(K=(15.0, -3.0))


@pytest.mark.parametrize("b", [0.99, 0.0, -2.0, float("nan")])
def test_b_below_one_is_rejected(b):
    with pytest.raises(InvalidGainError, match="b must be at least 1"):
        AdaptiveSaturatedGains(b=b)


def test_b_equal_to_one_is_accepted():
    assert AdaptiveSaturatedGains(b=1.0).b == 1.0


@pytest.mark.parametrize(("name", "value"), [("zeta_hat0", -0.1), ("theta_hat0_scale", -0.5)])
def test_negative_initial_estimates_are_rejected(name, value):
    with pytest.raises(InvalidGainError, match=name):
        AdaptiveSaturatedGains(**{name: value})


def test_theta_hat0_must_be_finite():
    with pytest.raises(InvalidGainError, match="theta_hat0"):
        AdaptiveSaturatedGains(theta_hat0=[0.1, np.nan])


def test_matrix_gain_is_rejected():
    with pytest.raises(ShapeError, match="K must be a scalar or a vector"):
        AdaptiveSaturatedGains(K=np.eye(2) * 15.0)


@pytest.mark.parametrize(
    ("gains", "pattern"),
    [
        ({"K": (15.0, 3.0, 3.0)}, "K must be a scalar or have 2 entries"),
        ({"Lambda": (1.0, 1.0, 1.0)}, "Lambda must be a scalar or have 2 entries"),
        ({"Psi0": (1.0, 1.0, 1.0)}, "Psi0 must be a scalar or have 2 entries"),
        ({"Gamma": (0.2, 0.2)}, "Gamma must be a scalar or have 5 entries"),
    ],
)
def test_wrong_length_for_the_model_fails_at_construction(elbow, gains, pattern):
    with pytest.raises(ShapeError, match=pattern):
        elbowsat.AdaptiveSaturatedController(elbow, regressor="paper", gains=AdaptiveSaturatedGains(**gains))


def test_scalar_gains_broadcast(elbow):
    gains = AdaptiveSaturatedGains(K=4.0, Lambda=2.0, Gamma=0.5, Psi0=1.5)
    controller = elbowsat.AdaptiveSaturatedController(elbow, regressor="paper", gains=gains)
    np.testing.assert_array_equal(controller.K, [4.0, 4.0])
    np.testing.assert_array_equal(controller.Lambda, [2.0, 2.0])
    np.testing.assert_array_equal(controller.Psi0, [1.5, 1.5])
    np.testing.assert_array_equal(controller.Gamma, np.full(5, 0.5))


def test_to_dict_is_plain_values():
    d = AdaptiveSaturatedGains(K=(20.0, 4.0)).to_dict()
    assert d["K"] == [20.0, 4.0]
    assert d["b"] == 2.0
    assert d["theta_hat0"] is None
    assert set(d) == {f.name for f in dataclasses.fields(AdaptiveSaturatedGains)}


def test_unknown_gain_keyword_is_rejected():
    with pytest.raises(TypeError, match="kk"):
        AdaptiveSaturatedGains(kk=1.0)


def test_smallest_effective_inertia_of_the_elbow(elbow, analytic_elbow):
    """1/(D⁻¹)_ii from eq. (53) is smallest at cos q2 = ±1; 60 × it is the paper's K ≈ (15, 3)."""
    from elbowsat.models.effective_inertia import smallest_effective_inertia

    t1, t2, t3 = analytic_elbow.theta[:3]
    det_min = t1 * t3 - t3**2 - t2**2  # det D at cos² q2 = 1
    exact = np.array([det_min / t3, det_min / (t1 + 2 * t2)])  # joint 2's minimum is at cos q2 = +1
    sampled = smallest_effective_inertia(elbow.model)
    assert np.all(sampled >= exact - 1e-12)  # a minimum over samples cannot beat the true minimum
    np.testing.assert_allclose(sampled, exact, rtol=1e-2)
    np.testing.assert_allclose(60 * exact, [14.8, 3.06], atol=0.01)


def test_complete_gains_that_break_the_margin_warn_too(elbow):
    """The paper's gains are complete; at dt = 10 ms their K = 15 breaks the r-loop's margin and says so."""
    from elbowsat.exceptions import SamplingMarginWarning

    with pytest.warns(SamplingMarginWarning, match="joint 'shoulder'"):
        controller = elbowsat.AdaptiveSaturatedController(elbow, dt=0.01, gains=AdaptiveSaturatedGains.paper())
    np.testing.assert_array_equal(controller.K, [15.0, 3.0])


def test_a_gamma_for_another_regressor_is_refused_only_where_it_is_used(elbow):
    """pd-gravity has no Γ: five entries (the paper's regressor) do not stop it; proposed (base) refuses them."""
    gains = AdaptiveSaturatedGains.paper(Gamma=(0.2, 0.2, 0.2, 0.2, 0.2))
    controller = elbowsat.controllers.PDGravityController(elbow, gains=gains)
    np.testing.assert_array_equal(controller.K, [15.0, 3.0])
    with pytest.raises(ShapeError, match="Gamma must be a scalar or have 6 entries"):
        elbowsat.AdaptiveSaturatedController(elbow, gains=gains)


def test_singular_inertia_names_the_massless_joint_only(tmp_path):
    """Only the last link massless: the refusal names that joint ('elbow'), not the first one (issue 22)."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[2] / "examples" / "three_link.urdf").read_text(encoding="utf-8")
    text = text.replace('<mass value="1.0"/>', '<mass value="0.0"/>').replace(
        'ixx="0.0078" ixy="0" ixz="0" iyy="0.0078" iyz="0" izz="0.0005"',
        'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"',
    )
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text, encoding="utf-8")
    robot = elbowsat.load_robot(str(urdf))
    with pytest.raises(InvalidGainError) as caught:
        AdaptiveSaturatedGains.for_model(robot.model)
    message = str(caught.value)
    assert "joint 'elbow'" in message and "'yaw'" not in message and "'shoulder'" not in message, message
