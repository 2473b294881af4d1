"""Time one MPC solve and one control sample on a shipped scenario, as the fastest of repeated calls.

Run from the repository root: ``python docs/time_peers.py panda_binding``. It builds the scenario's
``mpc``, ``proposed`` and ``pid-antiwindup``, advances each 0.2 s along the desired motion, then
times a warm-started MPC solve from the desired state at 0.2 s, a sample between solves, and one
``update`` of the others, each as the minimum over batches (robust to a loaded machine), and as a
multiple of one ``pinocchio.rnea`` call on the same robot. Used by docs/peers-study.md.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from elbowsat.sim import load_scenario

T0 = 0.2  # s into the move


def best(call: Callable[[], object], reps: int, batches: int) -> float:
    """The fastest mean time of ``call`` over ``batches`` batches of ``reps`` calls, in s."""
    times = []
    for _ in range(batches):
        tic = time.perf_counter()
        for _ in range(reps):
            call()
        times.append((time.perf_counter() - tic) / reps)
    return min(times)


def measure(name: str, controller_name: str) -> str:
    """One line of timings for ``controller_name`` on scenario ``name``."""
    scenario = load_scenario(name, controller=controller_name)
    setup = scenario.build()
    controller, model = setup.controller, setup.robot.model
    data, q0, zero = model.createData(), pin.neutral(model), np.zeros(model.nv)
    rnea = best(lambda: pin.rnea(model, data, q0, zero, zero), 2000, 15)
    controller.reset()
    controller.prepare(setup.trajectory, scenario.duration)
    for k in range(round(T0 / controller.dt)):
        ref = setup.trajectory(k * controller.dt)
        controller.update(ref.q, ref.v, ref.q, ref.v, ref.a)
    ref = setup.trajectory(T0)
    if controller_name != "mpc":
        sample = best(lambda: controller.update(ref.q, ref.v, ref.q, ref.v, ref.a), 100, 10)
        return f"{name} {controller_name}: sample {1e6 * sample:.1f} µs ({sample / rnea:.0f}× rnea)"
    x = np.concatenate([ref.q, ref.v])
    solve = best(lambda: controller._replan(T0, x, ref.q, ref.v, ref.a), 1, 20)
    between = best(lambda: controller.ocp.control(controller.plan, 0.005, x), 200, 10)
    amortised = solve / controller.solve_every + between
    return (
        f"{name} mpc: solve {1e3 * solve:.2f} ms ({solve / rnea:.0f}× rnea, {controller.ocp.knots} knots,"
        f" {controller.ocp.solver.iter} iterations), between solves {1e6 * between:.1f} µs, per sample"
        f" {1e3 * amortised:.3f} ms ({amortised / rnea:.0f}× rnea); rnea {1e6 * rnea:.2f} µs"
    )


if __name__ == "__main__":
    target = sys.argv[1] if len(sys.argv) > 1 else "panda_binding"
    for controller_name in ("mpc", "proposed", "pid-antiwindup"):
        print(measure(target, controller_name))
