r"""What stands between the arm and the controller: the joint sensor and the loop's delay.

Sensor (per sample t_k, in the tangent space at the neutral configuration q_0 so that nq ≠ nv works):

.. math::
    \tilde q_k = q_0 \oplus \Big(\rho\,\mathrm{round}\big((q_k \ominus q_0)/\rho\big) + \sigma_q\,n_k\Big),
    \qquad n_k \sim \mathcal N(0, I)

with resolution ρ (encoder quantisation) and noise σ_q. The measured velocity is either the true one
plus noise σ_v, or a backward difference of the measured position through a first-order low-pass
of cut-off f_c (exact zero-order-hold discretisation, α = 1 − exp(−2π f_c dt)):

.. math::
    \tilde v_k = \tilde v_{k-1} + \alpha\Big(\frac{\tilde q_k \ominus \tilde q_{k-1}}{dt} - \tilde v_{k-1}\Big)
    + \sigma_v\,m_k

Delay: the torque computed from the sample at t_k reaches the actuators at t_{k+d}; before the first
command arrives the actuators apply zero torque.
"""

from __future__ import annotations

from collections import deque

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from elbowsat.exceptions import InvalidGainError

__all__ = ["VELOCITY_MODES", "DelayLine", "Sensor"]

#: How the sensor obtains q̇: "exact" (the true velocity, plus noise) or "difference".
VELOCITY_MODES = ("exact", "difference")


class Sensor:
    """Joint encoder model: quantisation, Gaussian noise and an optional differenced velocity.

    The default is the ideal sensor, whose :meth:`measure` returns the true state itself.

    Args:
        model: Pinocchio model of the arm (for ⊕ and ⊖).
        position_resolution: Quantisation step ρ ≥ 0 in rad (or m); 0 is none.
        position_noise: Standard deviation σ_q ≥ 0 of the position noise, in rad.
        velocity_noise: Standard deviation σ_v ≥ 0 of the velocity noise, in rad/s.
        velocity: ``"exact"`` or ``"difference"`` (see the module's docstring).
        velocity_cutoff: Cut-off f_c of the difference's low-pass in Hz; 0 is no filter. It must be
            below the Nyquist frequency 1/(2 dt).
        rng: Generator of the noise (a generator of its own, so that the plant's disturbance draws
            stay what they are without noise).
    """

    def __init__(
        self,
        model: pin.Model,
        *,
        position_resolution: float = 0.0,
        position_noise: float = 0.0,
        velocity_noise: float = 0.0,
        velocity: str = "exact",
        velocity_cutoff: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> None:
        for name, value, unit in (
            ("position_resolution", position_resolution, "rad"),
            ("position_noise", position_noise, "rad"),
            ("velocity_noise", velocity_noise, "rad/s"),
            ("velocity_cutoff", velocity_cutoff, "Hz"),
        ):
            if not (np.isfinite(value) and value >= 0):
                raise InvalidGainError(f"{name} must be ≥ 0 in {unit}, got {value}")
        if velocity not in VELOCITY_MODES:
            raise InvalidGainError(f"unknown sensor velocity {velocity!r}: choose one of {list(VELOCITY_MODES)}")
        self.model = model
        self.position_resolution = float(position_resolution)
        self.position_noise = float(position_noise)
        self.velocity_noise = float(velocity_noise)
        self.velocity = velocity
        self.velocity_cutoff = float(velocity_cutoff)
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self._origin = pin.neutral(model)
        self._dt = 0.0
        self._alpha = 1.0
        self._previous: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None

    @property
    def ideal(self) -> bool:
        """Whether the sensor returns the exact state."""
        return (
            self.position_resolution == 0
            and self.position_noise == 0
            and self.velocity_noise == 0
            and self.velocity == "exact"
        )

    def reset(self, dt: float) -> None:
        """Start a run sampled every ``dt`` seconds (forgets the previous sample and the filter).

        Raises:
            InvalidGainError: If ``velocity_cutoff`` is at or above the Nyquist frequency 1/(2 dt).
        """
        check_cutoff(self.velocity_cutoff, dt)
        self._dt = float(dt)
        self._alpha = 1.0 - np.exp(-2.0 * np.pi * self.velocity_cutoff * dt) if self.velocity_cutoff else 1.0
        self._previous = None

    def measure(
        self, q: NDArray[np.float64], v: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The (q̃, ṽ) the controller reads at this sample, from the true (q, v).

        Call :meth:`reset` before the first sample of a run. The ideal sensor returns (q, v) as given.
        """
        if self.ideal:
            return q, v
        model = self.model
        if self.position_resolution or self.position_noise:
            d = np.asarray(pin.difference(model, self._origin, q))
            if self.position_resolution:
                d = self.position_resolution * np.round(d / self.position_resolution)
            if self.position_noise:
                d = d + self.rng.normal(0.0, self.position_noise, d.size)
            q_m = np.asarray(pin.integrate(model, self._origin, d))
        else:
            q_m = np.array(q, dtype=float)
        if self.velocity == "difference":
            if self._previous is None:
                v_m = np.zeros(model.nv)  # the run starts at rest: no difference yet
            else:
                q_prev, v_prev = self._previous
                raw = np.asarray(pin.difference(model, q_prev, q_m)) / self._dt
                v_m = v_prev + self._alpha * (raw - v_prev)
            self._previous = (q_m, v_m)
        else:
            v_m = np.array(v, dtype=float)
        if self.velocity_noise:
            v_m = v_m + self.rng.normal(0.0, self.velocity_noise, v_m.size)
        return q_m, v_m

    def describe(self) -> dict[str, object]:
        """The sensor's settings as plain values."""
        return {
            "position_resolution": self.position_resolution,
            "position_noise": self.position_noise,
            "velocity_noise": self.velocity_noise,
            "velocity": self.velocity,
            "velocity_cutoff": self.velocity_cutoff,
        }


def check_cutoff(cutoff: float, dt: float) -> None:
    """Raise unless 0 ≤ ``cutoff`` < 1/(2 ``dt``) (Hz), the Nyquist frequency of the sampling."""
    nyquist = 0.5 / dt
    if cutoff >= nyquist:
        raise InvalidGainError(
            f"sensor.velocity_cutoff = {cutoff:g} Hz is at or above the Nyquist frequency 1/(2 dt) ="
            f" {nyquist:g} Hz: choose a cut-off below {nyquist:g} Hz (or 0 for no filter)"
        )


class DelayLine:
    """A FIFO of ``periods`` control periods between the controller and the actuators.

    Args:
        periods: Delay d ≥ 0 in whole control periods.
        nv: Number of torques.
    """

    def __init__(self, periods: int, nv: int) -> None:
        if periods < 0:
            raise InvalidGainError(f"delay must be ≥ 0 control periods, got {periods}")
        self.periods = int(periods)
        self._queue: deque[NDArray[np.float64]] = deque(np.zeros(nv) for _ in range(self.periods))

    def push(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """Send ``u`` (computed now) and return the torque that arrives now (sent d periods ago)."""
        if not self.periods:
            return u
        self._queue.append(np.array(u, dtype=float))
        return self._queue.popleft()
