r"""How update()'s cost above Pinocchio's own grows with nv, on generated serial chains of 2–30 joints.

:func:`serial_chain` builds an arm programmatically (no URDF file): revolute joints about z, y, x in
turn, 0.25 m apart, with masses that taper from 2 kg to 0.5 kg, and effort limits of 10⁴ N·m, high
enough that gravity alone never makes them bind on 30 joints. For each chain and kernel,
:func:`run_scaling` times, per call and in one process,

- one ``computeJointTorqueRegressor`` call (the unit of the ratios),
- the Pinocchio calls of one sample: the regressor's two on the shortcut, plus D0⁻¹ and C0 of (16)
  on the full path,
- update() on the shortcut (from reset, bounds never binding) and on the full path (after one
  sample where a bound just binds, then the same states, where none does: the loop that recovers),

and reports the overhead, update() less its Pinocchio calls, in µs. States are seeded random draws
within the joint ranges, with |q̇| ≤ 1 rad/s, q_d = q + 0.01 q̇, q̇_d = q̇ / 2 and |q̈_d| ≤ 0.1 rad/s².
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Sequence
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from elbowsat.bench.timing import Timing, clock_overhead_ns, per_call_ns
from elbowsat.controllers.adaptive.law import AdaptiveSaturatedController
from elbowsat.kernels import numba_available

__all__ = ["DEFAULT_SIZES", "ScalingRecord", "format_scaling", "run_scaling", "serial_chain"]

#: Joint counts of the scaling table.
DEFAULT_SIZES = (2, 4, 7, 12, 20, 30)


def serial_chain(n: int) -> pin.Model:
    """A fixed-base serial arm of ``n`` revolute joints, built in code (see the module docstring).

    Args:
        n: Number of joints, ≥ 1.
    """
    if n < 1:
        raise ValueError(f"a chain needs at least one joint, got {n}")
    model = pin.Model()
    model.name = f"chain{n}"
    axes = (pin.JointModelRZ, pin.JointModelRY, pin.JointModelRX)
    parent = 0
    for i in range(n):
        placement = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.25 if i else 0.0]))
        limits = (np.array([1e4]), np.array([3.0]), np.array([-2.9]), np.array([2.9]))
        joint = model.addJoint(parent, axes[i % 3](), placement, f"joint{i + 1}", *limits)
        mass = 2.0 - 1.5 * i / max(n - 1, 1)
        inertia = pin.Inertia(mass, np.array([0.01, 0.0, 0.125]), mass * np.diag([0.012, 0.012, 0.004]))
        model.appendBodyToJoint(joint, inertia, pin.SE3.Identity())
        parent = joint
    return model


class ScalingRecord(NamedTuple):
    """One chain, one kernel. Times in µs, medians per call.

    Attributes:
        nv: Number of joints.
        n_params: Number ℓ of base parameters.
        kernel: ``"numba"`` or ``"numpy"``.
        regressor_us: One ``computeJointTorqueRegressor`` call.
        pinocchio_shortcut_us: Pinocchio's calls in one shortcut sample (two regressor calls).
        update_shortcut_us: update() on the shortcut.
        pinocchio_full_us: Pinocchio's calls in one full-path sample (+ D0⁻¹ and C0).
        update_full_us: update() on the full path.
    """

    nv: int
    n_params: int
    kernel: str
    regressor_us: float
    pinocchio_shortcut_us: float
    update_shortcut_us: float
    pinocchio_full_us: float
    update_full_us: float

    @property
    def overhead_shortcut_us(self) -> float:
        """update() above its Pinocchio calls, on the shortcut."""
        return self.update_shortcut_us - self.pinocchio_shortcut_us

    @property
    def overhead_full_us(self) -> float:
        """update() above its Pinocchio calls, on the full path."""
        return self.update_full_us - self.pinocchio_full_us


def run_scaling(
    sizes: Iterable[int] = DEFAULT_SIZES,
    kernels: Sequence[str] | None = None,
    *,
    samples: int = 200,
    repeats: int = 15,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> list[ScalingRecord]:
    """Time update() on :func:`serial_chain` arms of each size, for each kernel.

    Args:
        sizes: Joint counts.
        kernels: Kernels to time; default ``("numba", "numpy")`` when numba is installed, else ``("numpy",)``.
        samples: Random states per regime.
        repeats: Timed passes; each figure is a median over them.
        seed: Seed of the states.
        progress: Called with a one-line message before each chain.

    Returns:
        One :class:`ScalingRecord` per size and kernel.
    """
    kernels = tuple(kernels) if kernels is not None else (("numba", "numpy") if numba_available() else ("numpy",))
    say = progress if progress is not None else (lambda message: None)
    overhead = clock_overhead_ns()
    records = []
    for n in sizes:
        say(f"chain of {n} joints: building the controller and timing {', '.join(kernels)}")
        model = serial_chain(n)
        first = AdaptiveSaturatedController(model, kernel=kernels[0])
        for kernel in kernels:
            controller = first if kernel == first.kernel else _same(first, kernel)
            records.append(_time_chain(controller, samples, repeats, seed, overhead))
    return records


def _same(controller: AdaptiveSaturatedController, kernel: str) -> AdaptiveSaturatedController:
    """The same controller (gains, regressor) on another kernel."""
    return AdaptiveSaturatedController(
        controller.model, dt=controller.dt, gains=controller.gains, regressor=controller.regressor, kernel=kernel
    )


def _time_chain(
    controller: AdaptiveSaturatedController, samples: int, repeats: int, seed: int, overhead: float
) -> ScalingRecord:
    model, n = controller.model, controller.nv
    rng = np.random.default_rng(seed)
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    states = [
        (rng.uniform(lower, upper), rng.uniform(-1, 1, n), rng.uniform(lower, upper), rng.uniform(-1, 1, n))
        for _ in range(samples)
    ]
    shortcut = [(q, v, q + 0.01 * v, 0.5 * v, 0.1 * rng.uniform(-1, 1, n)) for q, v, _, _ in states]  # none binds
    recovering = shortcut
    kick = _kick(controller, states[0][0])
    data, nominal = model.createData(), controller.model_reference.nominal
    nominal_data = nominal.createData()
    regressor = pin.computeJointTorqueRegressor
    reg_calls = [functools.partial(regressor, model, data, q, v, a) for q, v, _, _, a in recovering]

    def pinocchio_full(q: np.ndarray, v: np.ndarray, a: np.ndarray) -> None:
        regressor(model, data, q, v, a)
        regressor(model, data, q, v, a)
        pin.computeMinverse(nominal, nominal_data, q)
        pin.computeCoriolisMatrix(nominal, nominal_data, q, v)

    full_calls = [functools.partial(pinocchio_full, q, v, a) for q, v, _, _, a in recovering]
    short_calls = [functools.partial(update_pair, regressor, model, data, q, v, a) for q, v, _, _, a in shortcut]
    timing = Timing(overhead)
    update = controller.update
    for _ in range(repeats):
        timing.add("regressor", per_call_ns(reg_calls, overhead))
        timing.add("pin_short", per_call_ns(short_calls, overhead))
        timing.add("pin_full", per_call_ns(full_calls, overhead))
        controller.reset()
        timing.add("shortcut", per_call_ns([functools.partial(update, *s) for s in shortcut], overhead))
        controller.reset()
        update(*kick)
        timing.add("full", per_call_ns([functools.partial(update, *s) for s in recovering], overhead))
    return ScalingRecord(
        nv=n,
        n_params=controller.regressor.count,
        kernel=controller.kernel,
        regressor_us=timing.median_us("regressor"),
        pinocchio_shortcut_us=timing.median_us("pin_short"),
        update_shortcut_us=timing.median_us("shortcut"),
        pinocchio_full_us=timing.median_us("pin_full"),
        update_full_us=timing.median_us("full"),
    )


def _kick(controller: AdaptiveSaturatedController, q: np.ndarray) -> tuple[np.ndarray, ...]:
    """A sample at rest whose desired acceleration just makes a bound bind (doubled from 1 rad/s²)."""
    zero = np.zeros(controller.nv)
    a = 1.0
    for _ in range(40):
        controller.reset()
        controller.update(q, zero, q, zero, np.full(controller.nv, a))
        if np.any(controller.state.delta != 0.0):
            break
        a *= 2.0
    controller.reset()
    return (q, zero, q, zero, np.full(controller.nv, a))


def update_pair(
    regressor: Callable[..., object], model: pin.Model, data: pin.Data, q: np.ndarray, v: np.ndarray, a: np.ndarray
) -> None:
    """Two regressor calls, the Pinocchio cost of a shortcut sample."""
    regressor(model, data, q, v, a)
    regressor(model, data, q, v, a)


def format_scaling(records: Sequence[ScalingRecord]) -> str:
    """A plain-text table of ``records``: overhead above Pinocchio per regime and kernel, in µs and ratios."""
    header: tuple[str, ...] = ("nv", "ℓ", "kernel", "regressor µs", "shortcut µs", "overhead µs", "ratio")
    header += ("full µs", "overhead µs", "ratio")
    rows = [
        (
            str(r.nv),
            str(r.n_params),
            r.kernel,
            f"{r.regressor_us:.2f}",
            f"{r.update_shortcut_us:.2f}",
            f"{r.overhead_shortcut_us:.2f}",
            f"{r.update_shortcut_us / r.regressor_us:.1f}×",
            f"{r.update_full_us:.2f}",
            f"{r.overhead_full_us:.2f}",
            f"{r.update_full_us / r.regressor_us:.1f}×",
        )
        for r in records
    ]
    widths = [max(len(row[i]) for row in (header, *rows)) for i in range(len(header))]
    lines = ["  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True)) for row in (header, *rows)]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines.append(
        "overhead: update() less its Pinocchio calls (two regressor calls; + D0⁻¹ and C0 on the full path);"
        " ratio: update() / one regressor call."
    )
    return "\n".join(lines)
