r"""Independent-joint PID with gravity feedforward and anti-windup, saturated by (15).

The industry default under torque bounds (Åström and Hägglund [AH06], ros2_control's PID): a
PID per joint on the tracking error p = q ⊖ q_d of (4), the nominal model's gravity as a
feedforward, and an integrator that does not wind up while the bound binds.

.. math::
    v &= G_0(q) - K_p\,p - K_d\,\dot p + I, \qquad u = \mathrm{sat}(v) \quad (15) \\
    \dot I &= -K_i\,p + \frac{1}{T_t}\,(u - v) = -K_i\,p + \frac{\delta}{T_t}
    \qquad \text{(back-calculation; } \delta \text{ is the deficit of (17))}

I is the integral term in N·m (one entry per joint), advanced by forward Euler at the control
period. While the bound binds, δ ≠ 0 bleeds I back at the rate 1/T_t. Conditional integration
(``anti_windup = "conditional"``) instead freezes İ_i on a saturated joint whose error would drive
it further into the bound; ``"none"`` integrates always (for study: it winds up).

Gains from the model, sampling-aware (:class:`PIDGains`): with m_i the smallest effective inertia
of joint i (:func:`~elbowsat.models.effective_inertia.smallest_effective_inertia`, the URDF's model) and
dt the control period,

.. math::
    \omega &= \min(\omega_0,\ c / (2\zeta\,\Delta t)), \qquad
    K_{d,i} = 2\zeta\omega\, m_i, \quad K_{p,i} = \omega^2 m_i, \quad
    K_{i,i} = K_{p,i}/T_i, \\
    T_d &= K_d/K_p = 2\zeta/\omega, \quad T_i = a\,T_d, \quad T_t = \sqrt{T_i T_d}

so that Δt·K_{d,i}/m_i ≤ c (the sampled velocity loop m v̇ = −K_d v stays well inside its
stability limit 2 at every configuration), and T_t is Åström and Hägglund's rule of thumb. The
defaults ω_0 = 500 rad/s, ζ = 1, c = 0.5, a = 30 give ω = 250 rad/s at 1 kHz (T_d = 8 ms,
T_i = 0.24 s, T_t ≈ 0.044 s). They come from ``elbowsat benchmark`` (docs/benchmark.md): tuned on
training moves, PID chose c = 0.88–0.96 and ω_0 = 510–940 rad/s on the elbow, UR5 and Panda alike
(the earlier defaults were ω_0 = 100 rad/s and c = 0.2); c = 0.5 keeps Δt·λmax(D⁻¹K_d) ≤ 0.5 × 3.4
< 2 over every arm of example-robot-data (:mod:`~elbowsat.controllers.sampling`).
The ratio a = T_i/T_d is large because m_i is the *smallest* effective inertia: at a
configuration where joint i's inertia is ρ m_i, the loop m s³ + K_d s² + K_p s + K_i stays stable
for ρ < 2ζa = 60 (Routh). Over the joint ranges ρ = max D_ii / m_i reaches 2.4 on the elbow, 11 on
UR5 and 95 on Panda (joint 1, at poses the shipped moves do not visit); a = 20 left Panda's shipped
move at 0.018 rad after 8 s with ω = 50 rad/s, a = 10 did not settle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from elbowsat.controllers.base import Controller
from elbowsat.controllers.gains import gain_values
from elbowsat.controllers.tunable import Tunable
from elbowsat.exceptions import InvalidGainError
from elbowsat.models.actuators import Actuators
from elbowsat.models.effective_inertia import smallest_effective_inertia
from elbowsat.models.inertial import scaled_model
from elbowsat.models.robots import Robot

if TYPE_CHECKING:
    from elbowsat.plants.base import Plant

__all__ = ["ANTI_WINDUP", "PIDAntiWindupController", "PIDGains"]

#: Anti-windup schemes: name → what the integrator does while the bound binds.
ANTI_WINDUP = {
    "back-calculation": "İ = −K_i p + δ/T_t (Åström–Hägglund)",
    "conditional": "İ_i = 0 on a saturated joint whose error drives it further into the bound",
    "none": "İ = −K_i p always (winds up; for study)",
}


@dataclass(frozen=True)
class PIDGains:
    r"""Tuning constants of :class:`PIDAntiWindupController`; the gains follow from the model.

    Attributes:
        omega0: Upper bound ω_0 on the bandwidth, in rad/s.
        zeta: Damping ratio ζ of the PD part on the smallest effective inertia.
        sampling: c, the bound on Δt·K_d,i/m_i (dimensionless, < 2 for stability).
        ti_ratio: a = T_i / T_d.
        tracking_time: T_t in s; ``None`` takes √(T_i T_d).
        anti_windup: One of :data:`ANTI_WINDUP`.
        nominal_scale: Inertial parameters of the nominal model (the gravity feedforward G_0) as a
            fraction of the URDF's.

    Raises:
        InvalidGainError: If a constant is not positive, c ≥ 2, or the scheme is unknown.
    """

    omega0: float = 500.0
    zeta: float = 1.0
    sampling: float = 0.5
    ti_ratio: float = 30.0
    tracking_time: float | None = None
    anti_windup: str = "back-calculation"
    nominal_scale: float = 0.75

    def __post_init__(self) -> None:
        for name in ("omega0", "zeta", "sampling", "ti_ratio", "nominal_scale", "tracking_time"):
            value = getattr(self, name)
            if value is None:
                continue
            value = float(gain_values(value, name, scalar=True))
            if not (np.isfinite(value) and value > 0):
                raise InvalidGainError(f"{name} must be positive, got {value}")
            object.__setattr__(self, name, value)
        if self.sampling >= 2.0:
            raise InvalidGainError(
                f"sampling (Δt·K_d/m) must be below 2 for a stable sampled loop, got {self.sampling}"
            )
        if self.anti_windup not in ANTI_WINDUP:
            choices = ", ".join(repr(k) for k in ANTI_WINDUP)
            raise InvalidGainError(f"unknown anti_windup {self.anti_windup!r}: choose one of {choices}")

    def bandwidth(self, dt: float) -> float:
        """ω = min(ω_0, c / (2ζ Δt)) in rad/s."""
        return min(self.omega0, self.sampling / (2.0 * self.zeta * dt))

    def resolve(self, model: pin.Model, dt: float) -> dict[str, Any]:
        """K_p, K_d, K_i of shape (nv,) and T_i, T_d, T_t in s, for ``model`` at period ``dt``."""
        m = smallest_effective_inertia(model)
        omega = self.bandwidth(dt)
        Kp, Kd = omega**2 * m, 2.0 * self.zeta * omega * m
        Td = 2.0 * self.zeta / omega
        Ti = self.ti_ratio * Td
        Tt = float(np.sqrt(Ti * Td)) if self.tracking_time is None else float(self.tracking_time)
        return {"omega": omega, "Kp": Kp, "Kd": Kd, "Ki": Kp / Ti, "Ti": Ti, "Td": Td, "Tt": Tt}


#: The gains ``elbowsat benchmark`` may tune, with their ranges (docs/benchmark.md).
TUNABLES = (
    Tunable("omega0", 25.0, 2500.0, source="rad/s; default 500: ×1/20 to ×5 (log)", default=PIDGains.omega0),
    Tunable("zeta", 0.4, 2.5, log=False, source="default 1: under- to over-damped (uniform)", default=PIDGains.zeta),
    Tunable("sampling", 0.05, 1.5, source="default 0.5, below the stability bound 2 (log)", default=PIDGains.sampling),
    Tunable("ti_ratio", 3.0, 300.0, source="default 30: ×1/10 to ×10 (log)", default=PIDGains.ti_ratio),
)


class PIDAntiWindupController(Controller):
    """PID per joint, gravity feedforward from the nominal model, anti-windup.

    Args:
        model: A :class:`~elbowsat.models.robots.Robot` or a ``pinocchio.Model``.
        dt: Control period in s.
        torque_limit: Bound ū in N·m; default: the robot's.
        gains: Tuning constants; default :class:`PIDGains`.
    """

    name = "pid-antiwindup"
    tunables: tuple[Tunable, ...] = TUNABLES
    options = ("omega0", "zeta", "sampling", "ti_ratio", "tracking_time", "anti_windup", "nominal_scale")

    def __init__(
        self,
        model: Robot | pin.Model,
        *,
        dt: float = 0.001,
        torque_limit: ArrayLike | Actuators | None = None,
        gains: PIDGains | None = None,
    ) -> None:
        super().__init__(model, dt=dt, torque_limit=torque_limit)
        self.gains = gains if gains is not None else PIDGains()
        resolved = self.gains.resolve(self.model, self.dt)
        self.omega: float = resolved["omega"]
        self.Kp: NDArray[np.float64] = resolved["Kp"]
        self.Kd: NDArray[np.float64] = resolved["Kd"]
        self.Ki: NDArray[np.float64] = resolved["Ki"]
        self.Ti: float = resolved["Ti"]
        self.Td: float = resolved["Td"]
        self.Tt: float = resolved["Tt"]
        if self.dt / self.Tt > 1.0:
            raise InvalidGainError(f"tracking_time must be at least dt ({self.dt} s), got T_t = {self.Tt:g} s")
        self.nominal = scaled_model(self.model, self.gains.nominal_scale)
        self._data = self.nominal.createData()
        self.integral = np.zeros(self.nv)

    @classmethod
    def _settings(cls, robot: Robot, options: dict[str, Any], plant: Plant | None) -> dict[str, Any]:
        """The ``[controller]`` keys as :class:`PIDGains`."""
        return {"gains": PIDGains(**options)}

    def reset(self) -> None:
        """Zero the integrator and the snapshot."""
        super().reset()
        self.integral = np.zeros(self.nv)

    def update(
        self,
        q: NDArray[np.float64],
        v: NDArray[np.float64],
        q_d: NDArray[np.float64],
        v_d: NDArray[np.float64],
        a_d: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Torque sat(G0(q) − K_p p − K_d ṗ + I), then I advanced by dt; see :meth:`Controller.update`."""
        inputs = self._inputs(q, v, q_d, v_d, a_d)
        q, v, q_d, v_d, a_d = inputs
        p = self.tracking_error(q, q_d)  # (4)
        gravity = np.asarray(pin.computeGeneralizedGravity(self.nominal, self._data, q))
        v_req = gravity - self.Kp * p - self.Kd * (v - v_d) + self.integral
        u = self._saturated(v_req, inputs)  # (15)
        self.integral = self.integral + self.dt * self.integral_rate(p, v_req, u)
        return u

    def integral_rate(
        self, p: NDArray[np.float64], v_req: NDArray[np.float64], u: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        r"""İ in N·m/s for error ``p`` [rad], required ``v_req`` and applied ``u`` [N·m], shape (nv,).

        Back-calculation: İ = −K_i p + (u − v)/T_t. Conditional: İ_i = −K_i p_i unless joint i is
        saturated (u_i ≠ v_i) and −K_i p_i has the sign of v_i (it would push further into the bound).
        """
        rate = -self.Ki * p
        scheme = self.gains.anti_windup
        if scheme == "back-calculation":
            return rate + (u - v_req) / self.Tt
        if scheme == "conditional":
            winding = (u != v_req) & (np.sign(rate) == np.sign(v_req))
            return np.where(winding, 0.0, rate)
        return rate

    def describe(self) -> dict[str, Any]:
        """Bandwidth, gains, times, scheme and nominal scale."""
        return {
            "omega": self.omega,
            "Kp": self.Kp.tolist(),
            "Kd": self.Kd.tolist(),
            "Ki": self.Ki.tolist(),
            "Ti": self.Ti,
            "Td": self.Td,
            "Tt": self.Tt,
            "anti_windup": self.gains.anti_windup,
            "nominal_scale": self.gains.nominal_scale,
        }
