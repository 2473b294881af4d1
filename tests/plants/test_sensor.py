"""The sensor and the delay line: quantisation, seeded noise, differenced velocity, its filter, the delay."""

from __future__ import annotations

import numpy as np
import pytest

from elbowsat.exceptions import InvalidGainError, ScenarioError
from elbowsat.plants import DelayLine, Sensor
from elbowsat.sim import Scenario, load_scenario

DT = 0.001


def test_the_ideal_sensor_returns_the_state_itself(elbow):
    sensor = Sensor(elbow.model)
    sensor.reset(DT)
    q, v = np.array([0.3, -0.2]), np.array([1.0, 2.0])
    q_m, v_m = sensor.measure(q, v)
    assert q_m is q and v_m is v


def test_quantisation_rounds_to_the_resolution(elbow, rng):
    rho = 2 * np.pi / 2**12
    sensor = Sensor(elbow.model, position_resolution=rho)
    sensor.reset(DT)
    for _ in range(50):
        q = rng.uniform(-3, 3, 2)
        q_m, _ = sensor.measure(q, np.zeros(2))
        np.testing.assert_allclose(q_m, rho * np.round(q / rho), atol=1e-15)
        assert np.all(np.abs(q_m - q) <= rho / 2 + 1e-15)


def test_noise_has_the_stated_statistics_and_is_seeded(elbow):
    sigma_q, sigma_v, n = 1e-4, 2e-3, 10000
    q, v = np.array([0.5, 1.0]), np.array([0.1, -0.1])

    def draws(seed: int) -> tuple[np.ndarray, np.ndarray]:
        sensor = Sensor(elbow.model, position_noise=sigma_q, velocity_noise=sigma_v, rng=np.random.default_rng(seed))
        sensor.reset(DT)
        samples = [sensor.measure(q, v) for _ in range(n)]
        return np.array([s[0] for s in samples]) - q, np.array([s[1] for s in samples]) - v

    eq, ev = draws(7)
    for err, sigma in ((eq, sigma_q), (ev, sigma_v)):
        assert np.all(np.abs(err.mean(axis=0)) < 4 * sigma / np.sqrt(n))
        np.testing.assert_allclose(err.std(axis=0), sigma, rtol=0.03)
    again = draws(7)
    np.testing.assert_array_equal(eq, again[0])
    assert not np.array_equal(eq, draws(8)[0])


def test_difference_velocity_is_the_backward_difference(elbow):
    sensor = Sensor(elbow.model, velocity="difference")
    sensor.reset(DT)
    t = np.arange(200) * DT
    q = np.stack([np.sin(3 * t), 0.5 * t**2], axis=1)
    v = np.array([sensor.measure(qk, np.zeros(2))[1] for qk in q])
    np.testing.assert_array_equal(v[0], 0.0)
    np.testing.assert_allclose(v[1:], np.diff(q, axis=0) / DT, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("frequency", [5.0, 50.0, 150.0])
def test_the_filter_has_the_gain_of_a_first_order_lag(elbow, frequency):
    """On a sinusoid, the filtered difference has the gain |α / (1 − (1 − α) e^{−jωdt})| of the raw one."""
    cutoff = 50.0
    alpha = 1 - np.exp(-2 * np.pi * cutoff * DT)
    sensor = Sensor(elbow.model, velocity="difference", velocity_cutoff=cutoff)
    sensor.reset(DT)
    t = np.arange(4000) * DT
    omega = 2 * np.pi * frequency
    q = np.stack([np.sin(omega * t), np.zeros_like(t)], axis=1)
    v = np.array([sensor.measure(qk, np.zeros(2))[1][0] for qk in q])
    raw = np.diff(q[:, 0]) / DT
    steady = slice(2000, None)  # the transient (time constant 3 ms) is long gone
    basis = np.stack([np.sin(omega * t[1:]), np.cos(omega * t[1:])], axis=1)[steady]
    amp = np.linalg.norm(np.linalg.lstsq(basis, v[1:][steady], rcond=None)[0])
    amp_raw = np.linalg.norm(np.linalg.lstsq(basis, raw[steady], rcond=None)[0])
    gain = abs(alpha / (1 - (1 - alpha) * np.exp(-1j * omega * DT)))
    assert amp / amp_raw == pytest.approx(gain, rel=1e-3)
    if frequency == cutoff:
        assert gain == pytest.approx(1 / np.sqrt(2), rel=0.05)


def test_cutoff_at_nyquist_is_an_error_that_gives_the_limit(elbow):
    sensor = Sensor(elbow.model, velocity="difference", velocity_cutoff=500.0)
    with pytest.raises(InvalidGainError, match=r"Nyquist frequency 1/\(2 dt\) = 500 Hz"):
        sensor.reset(DT)
    with pytest.raises(ScenarioError, match=r"below 500 Hz"):
        Scenario.from_dict({"sensor": {"velocity": "difference", "velocity_cutoff": 600.0}})


@pytest.mark.parametrize(
    ("sensor", "message"),
    [
        ({"position_noise": -1e-3}, "sensor.position_noise must be ≥ 0"),
        ({"velocity_noise": -1.0}, "sensor.velocity_noise must be ≥ 0"),
        ({"position_resolution": -1e-3}, "sensor.position_resolution must be ≥ 0"),
        ({"velocity": "kalman"}, "unknown sensor.velocity 'kalman': choose one of 'exact', 'difference'"),
        ({"noise": 1.0}, "unknown scenario key sensor.'noise'"),
    ],
)
def test_bad_sensor_keys_are_one_line_errors(sensor, message):
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict({"sensor": sensor})
    assert message in str(info.value) and "\n" not in str(info.value)


def test_delay_line_shifts_by_exactly_k_samples():
    line = DelayLine(3, 2)
    sent = [np.array([k, -k], dtype=float) for k in range(1, 10)]
    got = [line.push(u) for u in sent]
    np.testing.assert_array_equal(got[:3], np.zeros((3, 2)))
    np.testing.assert_array_equal(got[3:], sent[:-3])
    assert DelayLine(0, 2).push(sent[0]) is sent[0]


@pytest.mark.parametrize("delay", [1, 3])
def test_the_closed_loop_applies_the_torque_k_samples_late(delay):
    """The applied u at sample k + d is the controller's output at k (u = v + δ of its state)."""
    data = load_scenario("planar_elbow").to_dict()
    data["duration"], data["plant"]["delay"] = 0.3, delay
    result = Scenario.from_dict(data).run()
    commanded = result.v_cmd + result.delta  # (17): δ = u − v
    np.testing.assert_array_equal(result.u[:delay], 0.0)
    np.testing.assert_allclose(result.u[delay:], commanded[:-delay], rtol=0, atol=1e-12)


def test_noise_does_not_change_the_disturbance_draws():
    """The sensor draws from a generator of its own: w is the same with noise on and off."""
    data = load_scenario("planar_elbow").to_dict()
    data["duration"] = 0.2
    plain = Scenario.from_dict(data).run()
    data["sensor"] = {"position_noise": 1e-4, "velocity_noise": 1e-3}
    noisy = Scenario.from_dict(data).run()
    again = Scenario.from_dict(data).run()
    np.testing.assert_array_equal(plain.w, noisy.w)
    np.testing.assert_array_equal(noisy.q_meas, again.q_meas)
    assert not np.array_equal(noisy.q_meas, noisy.q)
