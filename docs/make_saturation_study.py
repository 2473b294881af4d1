"""Regenerate the numerical saturation study: docs/saturation-study.md and docs/figures/study/.

Run from the repository root (no install needed; the repository is put on ``sys.path``):

    python docs/make_saturation_study.py

It simulates, with two worker processes, the planar elbow of the paper's Section 4 under bounds that
bind, and measures:

1. where ``literal`` (the printed law, Φ from the previous sample, η̈ by backward difference)
   diverges, with the loop gain of its sampled map Φ_k → Φ_{k+1} measured along the run and
   compared with the prediction b ζ̂ ‖D0⁻¹Ψ0‖ (1 + ‖η‖/Δt); and that ``proposed`` does not;
2. ``proposed`` over a grid of t_d, ū, Ψ and the control period, against ``slotine-li``,
   ``sadegh-horowitz`` and the ``oracle`` (a reference);
3. r, η and z = r − η while the bounds bind and after, and θ̂ of ``proposed`` against ``slotine-li``;
4. Lemma 1's bound as it holds for every K ≻ 0 (ERRATA 14), ‖η(t)‖ ≤ α sup‖δ‖, along every binding
   run of ``proposed``;
5. the recovery after the bounds release (ṗ = −Λp + r) and the comparison again with Λ = 5 I;
6. UR5 and Panda: the shipped binding scenarios with t_d, the bounds and the payload varied;
7. a wider elbow set (three final configurations) at Λ = I and 5 I, and the RMS of ``proposed``
   against Λ.

The figures go into ``docs/figures/study/`` and the generated part of ``docs/saturation-study.md``
(between the ``study:begin`` and ``study:end`` markers) is rewritten; the hand-written text outside
the markers is kept. Every run uses a fixed seed, so the output is reproducible.
"""

from __future__ import annotations

import inspect
import math
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
if str(ROOT) not in sys.path:  # run from a checkout without installing the package
    sys.path.insert(0, str(ROOT))

from elbowsat.controllers import CONTROLLERS  # noqa: E402
from elbowsat.controllers.sliding import sliding_errors  # noqa: E402
from elbowsat.model_reference import lemma1_gain  # noqa: E402
from elbowsat.saturation import saturate  # noqa: E402
from elbowsat.scenario import Scenario, Setup, load_scenario, versions  # noqa: E402

BEGIN, END = "<!-- study:begin -->", "<!-- study:end -->"
PAGE = DOCS / "saturation-study.md"
FIGURES = DOCS / "figures" / "study"
DPI = 90
WORKERS = 2

#: Bounds ū of Table 1, N·m; the grid scales them.
U_BAR = (13.0, 4.0)
#: Part 1: the t_d at which ``literal`` is run, and the one drawn.
LITERAL_TDS = (0.4, 0.5, 0.6, 0.8)
LITERAL_SHOWN = 0.6
LITERAL_DURATION = 1.0  # s; it diverges within tens of ms
#: Part 2: the grid.
GRID_TDS = (0.35, 0.5, 0.7)
GRID_SCALES = (0.75, 1.0)
GRID_PSIS = (0.8, 1.3)
GRID_DTS = (0.0005, 0.001, 0.002)
GRID_DURATION = 8.0
BASE_DT = 0.001  # the baselines run at this period only
BASELINES = ("slotine-li", "sadegh-horowitz")
#: Parts 3–5: the binding scenario drawn (t_d, ū scale, ψ).
SHOWN = (0.5, 1.0, 1.3)
#: Part 5: the faster error dynamics given to every controller but the oracle.
FAST_LAMBDA = 5.0
#: Windows after the bounds release over which decay rates are fitted, in s after the release.
ETA_WINDOW = (0.05, 0.5)
P_EARLY = (0.05, 0.5)
P_LATE = (2.0, 4.0)
#: ‖p‖ below this [rad] is left out of the fits (the disturbance floor of the oracle is ~1e-5 rad).
P_FLOOR = 2e-4
#: Part 6: UR5 and Panda, the shipped binding scenarios with t_d, the bounds and the payload varied.
ARM_SCENARIOS = ("ur5_binding", "panda_binding")
ARM_TDS = (0.4, 0.6)
ARM_BOUNDS = (0.8, 1.0)
ARM_PAYLOADS = (1.0, 3.0)
ARM_DURATION = 5.0
ARM_CONTROLLERS = ("proposed", *BASELINES, "oracle")
#: Part 7: a wider elbow set (final configurations too) and the Λ given to every controller that has one.
WIDE_QFS = ((1.0, 2.0), (2.0, 1.0), (1.5, 1.5))
WIDE_LAMBDAS = (1.0, 5.0)
SWEEP_LAMBDAS = (1.0, 2.0, 3.0, 5.0, 8.0)  # ``proposed`` only, for its RMS against Λ
#: The per-scenario target of the issue on the ratio to the better baseline.
TARGET_EACH = 0.85
#: The paper's gains, from the Section 4 scenario's [controller] table (the elbow's defaults are the generic ones).
PAPER_GAINS = load_scenario("planar_elbow").data["controller_options"]


# --------------------------------------------------------------------------------------------
# Scenarios


def _values(
    controller: str,
    td: float,
    scale: float = 1.0,
    psi: float = 1.3,
    dt: float = 0.001,
    duration: float = GRID_DURATION,
    Lambda: float | None = None,
    qf: tuple[float, float] = (1.0, 2.0),
) -> dict[str, Any]:
    """Scenario keys over the paper's Section 4 (elbow, w̄ = 0.01, seed 0)."""
    values: dict[str, Any] = {
        "controller": controller,
        "duration": duration,
        "dt": dt,
        "trajectory": {"td": td, "qf": list(qf)},
        "plant": {
            "torque_limit": [U_BAR[0] * scale, U_BAR[1] * scale],
            "input_scaling": [psi, psi],
            "disturbance": 0.01,
        },
    }
    # the paper's gains (Section 4's [controller] table), as every elbow part of the study was designed;
    # each controller keeps the keys it takes
    options = {**PAPER_GAINS, **({"Lambda": Lambda} if Lambda is not None else {})}
    accepted = CONTROLLERS[controller].options
    values["controller_options"] = {k: v for k, v in options.items() if k in accepted}
    return values


def _jobs() -> list[dict[str, Any]]:
    """Every run of the study, longest first (for the load balance of the pool)."""
    jobs: list[dict[str, Any]] = []
    shown = {"td": SHOWN[0], "scale": SHOWN[1], "psi": SHOWN[2], "dt": BASE_DT}
    for dt in GRID_DTS:
        for td in GRID_TDS:
            for scale in GRID_SCALES:
                for psi in GRID_PSIS:
                    cell = {"td": td, "scale": scale, "psi": psi, "dt": dt}
                    controllers = ["proposed"]
                    if dt == BASE_DT:
                        controllers += [*BASELINES, "oracle"]
                    for name in controllers:
                        jobs.append(
                            {
                                "part": "grid",
                                **cell,
                                "controller": name,
                                "Lambda": None,
                                "keep": cell == shown,
                                "values": _values(name, td, scale, psi, dt),
                            }
                        )
                    if dt == BASE_DT:
                        for name in ("proposed", *BASELINES):
                            jobs.append(
                                {
                                    "part": "grid",
                                    **cell,
                                    "controller": name,
                                    "Lambda": FAST_LAMBDA,
                                    "keep": cell == shown,
                                    "values": _values(name, td, scale, psi, dt, Lambda=FAST_LAMBDA),
                                }
                            )
    for td in LITERAL_TDS:
        jobs.append(
            {
                "part": "literal",
                "td": td,
                "controller": "literal",
                "keep": td == LITERAL_SHOWN,
                "values": _values("literal", td, duration=LITERAL_DURATION),
            }
        )
        jobs.append(
            {
                "part": "literal",
                "td": td,
                "controller": "proposed",
                "keep": td == LITERAL_SHOWN,
                "values": _values("proposed", td, duration=10.0),
            }
        )
    for td in GRID_TDS:
        for scale in GRID_SCALES:
            for psi in GRID_PSIS:
                for qf in WIDE_QFS:
                    runs = [("oracle", None)]
                    runs += [(c, lam) for lam in WIDE_LAMBDAS for c in ("proposed", *BASELINES)]
                    runs += [("proposed", lam) for lam in SWEEP_LAMBDAS if lam not in WIDE_LAMBDAS]
                    for controller, lam in runs:
                        jobs.append(
                            {
                                "part": "wide",
                                "td": td,
                                "scale": scale,
                                "psi": psi,
                                "qf": qf,
                                "controller": controller,
                                "Lambda": lam,
                                "values": _values(controller, td, scale, psi, Lambda=lam, qf=qf),
                            }
                        )
    for name in ARM_SCENARIOS:
        for td in ARM_TDS:
            for bound in ARM_BOUNDS:
                for payload in ARM_PAYLOADS:
                    for controller in ARM_CONTROLLERS:
                        jobs.append(
                            {
                                "part": "arms",
                                "scenario": name,
                                "td": td,
                                "bound": bound,
                                "payload": payload,
                                "controller": controller,
                                "values": _arm_values(name, controller, td, bound, payload),
                            }
                        )
    jobs.sort(
        key=lambda job: -job["values"]["duration"] / job["values"]["dt"] * (2 if job["controller"] == "proposed" else 1)
    )
    return jobs


def _arm_values(name: str, controller: str, td: float, bound: float, payload: float) -> dict[str, Any]:
    """A shipped UR5 or Panda binding scenario with t_d, the bounds (× ``bound``) and the payload replaced."""
    values = load_scenario(name).to_dict()
    values["controller"] = controller
    values["controller_options"] = {}
    values["duration"] = ARM_DURATION
    values["trajectory"]["td"] = td
    values["plant"]["torque_limit"] = [bound * x for x in values["plant"]["torque_limit"]]
    values["plant"]["payload"] = payload
    return values


def _hold_ratio(scenario: Scenario, setup: Setup) -> float:
    """max_i |G_i(q_f)| / (ψ_i ū_i) on the true plant (payload included): below 1 the final pose can be held."""
    model = setup.plant.model
    q_f = np.asarray(scenario.data["trajectory"]["qf"], dtype=float)
    gravity = pin.computeGeneralizedGravity(model, model.createData(), q_f)
    return float(np.max(np.abs(gravity) / (setup.plant.input_scaling * setup.plant.torque_limit)))


# --------------------------------------------------------------------------------------------
# Measurements on one run (in the worker)


def _norms(x: np.ndarray) -> np.ndarray:
    """Row-wise Euclidean norms."""
    return np.linalg.norm(x, axis=1) if x.size else np.zeros(0)


def _at_bound(series: dict[str, np.ndarray], limit: np.ndarray) -> np.ndarray:
    """Samples with some |u_i| at its bound (the test of ``SimulationResult.metrics``)."""
    return (np.abs(series["u"]) >= limit * (1.0 - 1e-9)).any(axis=1)


def _fit_rate(t: np.ndarray, y: np.ndarray, start: float, stop: float, floor: float = 1e-250) -> float:
    """Decay rate λ of y ≈ c e^{−λt} over [start, stop], by least squares on log y.

    Points at or below ``floor`` are left out; nan if fewer than 10 remain.
    """
    mask = (t >= start) & (t <= stop) & (y > floor)
    if mask.sum() < 10:
        return float("nan")
    slope = np.polyfit(t[mask], np.log(y[mask]), 1)[0]
    return float(-slope)


def _signals(controller: Any, series: dict[str, np.ndarray], k: int) -> tuple[np.ndarray, ...]:
    """(q, q̇, r, z, Y) of sample k, recomputed from the record as the controller computes them."""
    q, v = series["q"][k], series["v"][k]
    q_d, v_d, a_d = series["q_d"][k], series["v_d"][k], series["a_d"][k]
    e = sliding_errors(controller.tracking_error(q, q_d), v - v_d, v_d, a_d, controller.Lambda)  # (4), (5), (7)
    Y = controller.regressor(q, v, e.omega, e.omega_dot)  # (8)
    return q, v, e.r, e.r - series["eta"][k], Y  # z of (20)


def _zeta_bar(controller: Any, maps: Any, eta: np.ndarray) -> float:
    """ζ̄ of ``proposed``'s projection at a sample with auxiliary state η (either signature of ``zeta_bound``)."""
    if len(inspect.signature(controller.zeta_bound).parameters) >= 2:
        return float(controller.zeta_bound(maps, eta))
    controller.eta = eta.copy()  # older signature: η is read from the controller
    return float(controller.zeta_bound(maps))


def _literal_gains(controller: Any, series: dict[str, np.ndarray]) -> dict[str, Any]:
    """The loop gain of ``literal``'s sampled map Φ_k → Φ_{k+1}, measured at each recorded sample.

    ``literal`` computes v_k from Φ_k = b(‖η̇_{k−1}‖ + ‖η̈_{k−1}‖‖η_k‖), with η̈_{k−1} the backward
    difference of η̇, then δ_k = sat(v_k) − v_k, η̇_k = D0⁻¹(Ψ0 δ_k − (C0 + K)η_k), η_{k+1} by the
    controller's own step of (16) and (27) (``implicit_step``), and so Φ_{k+1}. This replays that
    map at each recorded sample with every other state held and returns its derivative
    J_k = ∂Φ_{k+1}/∂Φ_k (central difference), the prediction
    P_k = b ζ̂_k ‖D0⁻¹Ψ0‖₂ (1 + ‖η_k‖/Δt), the bound of the full linearisation
    P⁺_k = b ζ̂_k ‖D0⁻¹Ψ0‖₂ ‖Ψ0⁻¹‖ (1 + ‖η_{k+1}‖/Δt + Δt ‖η̈_k‖) ≥ |J_k| (with the saturation pattern
    of the sample held), and the ratios of successive increments of Φ and ‖δ‖.
    The replay reproduces the recorded v_k and Φ_{k+1}; the largest mismatch is returned.
    """
    dt, b, limit = controller.dt, controller.gains.b, controller.torque_limit
    psi0_inv = float(1.0 / np.min(controller.Psi0))  # ‖Ψ0⁻¹‖₂ (diagonal)
    n = series["t"].size
    rows: list[dict[str, float]] = []
    mismatch = 0.0
    Phi, delta = series["Phi"], _norms(series["delta"])
    eta = series["eta"]
    for k in range(n - 1):
        if Phi[k] == 0.0 and delta[k] == 0.0 and not eta[k].any():
            continue  # the model reference is at rest and the bounds do not bind: there is no loop
        q, v, r, z, Y = _signals(controller, series, k)
        controller.theta_hat = series["theta_hat"][k].copy()
        controller.eta = eta[k].copy()
        zeta = float(series["zeta_hat"][k])
        maps = controller.model_reference.maps(q, v, eta[k])
        eta_dot_prev = np.zeros_like(eta[k])
        if k > 0:  # η̇_{k−1} of (16) at the previous sample, as the controller kept it
            previous = controller.model_reference.maps(series["q"][k - 1], series["v"][k - 1], eta[k - 1])
            eta_dot_prev = previous.eta_dot(series["delta"][k - 1])

        def step(phi: float, r=r, z=z, Y=Y, zeta=zeta, maps=maps, prev=eta_dot_prev) -> tuple[float, ...]:
            v_req = controller.control(r, z, Y, phi, zeta)  # (26)
            delta_k = saturate(v_req, limit) - v_req  # (15), (17)
            eta_dot = maps.eta_dot(delta_k)  # (16)
            eta_next, _ = controller.implicit_step(maps, Y, r, delta_k)
            eta_ddot = (eta_dot - prev) / dt  # backward difference
            return controller.robust_signal(eta_next, eta_dot, eta_ddot), v_req, eta_next, eta_ddot  # (24)

        with np.errstate(all="ignore"):
            Phi_next, v_req, eta_next, eta_ddot = step(float(Phi[k]))
            h = 1e-6 * (1.0 + abs(float(Phi[k])))
            J = (step(Phi[k] + h)[0] - step(Phi[k] - h)[0]) / (2.0 * h)
        if not (np.isfinite(Phi_next) and np.isfinite(J)):
            break
        mismatch = max(
            mismatch,
            abs(Phi_next - Phi[k + 1]) / (1.0 + abs(Phi[k + 1])),
            float(np.abs(v_req - series["v_cmd"][k]).max() / (1.0 + np.abs(v_req).max())),
        )
        norm_A = float(np.linalg.norm(maps.A, 2))
        g = b * zeta * norm_A * psi0_inv
        with np.errstate(all="ignore"):
            rPhi = abs(Phi[k + 1] - Phi[k]) / abs(Phi[k] - Phi[k - 1]) if k > 0 and Phi[k] != Phi[k - 1] else math.nan
            rdelta = (
                abs(delta[k + 1] - delta[k]) / abs(delta[k] - delta[k - 1])
                if k > 0 and delta[k] != delta[k - 1]
                else math.nan
            )
        rows.append(
            {
                "k": k,
                "t": float(series["t"][k]),
                "Phi": float(Phi[k]),
                "zeta": zeta,
                "eta": float(np.linalg.norm(eta[k])),
                "delta": float(delta[k]),
                "norm_A": norm_A,
                "J": float(J),
                "P": g * (1.0 + float(np.linalg.norm(eta[k])) / dt),
                "P_plus": g * (1.0 + float(np.linalg.norm(eta_next)) / dt + dt * float(np.linalg.norm(eta_ddot))),
                "ratio_Phi": float(rPhi),
                "ratio_delta": float(rdelta),
            }
        )
    return {"rows": rows, "replay_mismatch": mismatch}


def _proposed_analysis(controller: Any, series: dict[str, np.ndarray], limit: np.ndarray) -> dict[str, Any]:
    """What ``proposed`` does with the loop and with η, measured on the record.

    - The gain of its in-sample loop Φ ↦ v ↦ δ ↦ η̇, η̈ ↦ Φ at each saturated sample (central
      difference of the replayed map with ζ̂ projected on [0, ζ̄]), and how far the recorded Φ is
      from the map's fixed point.
    - How often the projection ζ̂ ≤ ζ̄ was active.
    - Lemma 1: α from the extreme eigenvalues of D0(q) over the visited q, and
      max_k ‖η_k‖ / (α max_{j<k} ‖δ_j‖) (η_k is built from δ_0 … δ_{k−1}).
    - The decay of ‖η‖ after the last saturated sample, fitted and predicted by (16): the slowest
      rate of η̇ = −D0⁻¹(C0 + K)η at the release state.
    """
    t, n = series["t"], series["t"].size
    eta, delta = series["eta"], series["delta"]
    sat = _at_bound(series, limit)
    gains: list[float] = []
    gain_times: list[float] = []
    fixed, clipped, at_bar = 0.0, 0, 0
    for k in np.flatnonzero(sat | _norms(eta).astype(bool)):
        q, v, r, z, Y = _signals(controller, series, k)
        controller.theta_hat = series["theta_hat"][k].copy()
        maps = controller.model_reference.maps(q, v, eta[k])
        bar = _zeta_bar(controller, maps, eta[k])
        clipped += int(series["zeta_hat"][k] > bar)
        if sat[k] and k + 1 < n and bar > 0.0:  # ζ̂ used at ζ̄, or (28) pushed past ζ̄ and projected back
            at_bar += int(series["zeta_hat"][k] >= bar * (1 - 1e-9) or series["zeta_hat"][k + 1] >= bar * (1 - 1e-9))
        if not sat[k]:
            continue  # δ = 0 whatever Φ: the loop is open at this sample
        zeta = min(float(series["zeta_hat"][k]), bar)

        def loop(phi: float, r=r, z=z, Y=Y, zeta=zeta, maps=maps, k=k) -> float:
            v_req = controller.control(r, z, Y, phi, zeta)  # (26)
            eta_dot = maps.eta_dot(saturate(v_req, limit) - v_req)  # (15), (17), (16)
            return controller.robust_signal(eta[k], eta_dot, maps.eta_ddot(eta_dot))  # (24)

        Phi = float(series["Phi"][k])
        fixed = max(fixed, abs(loop(Phi) - Phi) / (1.0 + Phi))
        h = 1e-7 * (1.0 + Phi)
        gains.append(abs(loop(Phi + h) - loop(Phi - h)) / (2.0 * h))
        gain_times.append(float(t[k]))
    eig = np.array([np.linalg.eigvalsh(controller.model_reference.mass_matrix(q)) for q in series["q"]])
    d_m, d_M = float(eig[:, 0].min()), float(eig[:, -1].max())
    alpha = lemma1_gain(d_m, d_M, controller.K, controller.Psi0)
    sup_before = np.concatenate([[0.0], np.maximum.accumulate(_norms(delta))[:-1]])
    eta_norm = _norms(eta)
    ok = sup_before > 0
    lemma = eta_norm[ok] / (alpha * sup_before[ok]) if ok.any() else np.zeros(0)
    out: dict[str, Any] = {
        "loop_gain_max": max(gains) if gains else 0.0,
        "loop_gain_median": float(np.median(gains)) if gains else 0.0,
        "fixed_point_residual": fixed,
        "zeta_clipped": clipped,
        "zeta_at_bar": at_bar,
        "saturated_samples": int(sat.sum()),
        "zeta_max": float(series["zeta_hat"].max()) if n else 0.0,
        "Phi_max": float(series["Phi"].max()) if n else 0.0,
        "d_m": d_m,
        "d_M": d_M,
        "alpha": alpha,
        "lemma_ratio": float(lemma.max()) if lemma.size else float("nan"),
        "lemma_ratio_at": float(t[ok][np.argmax(lemma)]) if lemma.size else float("nan"),
        "gain_trace": (np.array(gain_times), np.array(gains)),
    }
    if sat.any() and int(np.flatnonzero(sat)[-1]) + 1 < n:  # released before the end of the run
        k_rel = int(np.flatnonzero(sat)[-1])
        t_rel = float(t[k_rel])
        maps = controller.model_reference.maps(series["q"][k_rel + 1], series["v"][k_rel + 1], eta[k_rel + 1])
        out["eta_rate_predicted"] = float(np.min(np.real(np.linalg.eigvals(-maps.B))))
        out["eta_rate_fitted"] = _fit_rate(t, eta_norm, t_rel + ETA_WINDOW[0], t_rel + ETA_WINDOW[1])
        out["eta_rate_fast"] = float(np.max(np.real(np.linalg.eigvals(-maps.B))))
        window = t >= t_rel - 1e-12
        r_norm = _norms(series["r"])
        during = sat
        out["max_r_sat"] = float(r_norm[during].max())
        out["max_eta_sat"] = float(eta_norm[during].max())
        out["max_z_sat"] = float(_norms(series["r"] - eta)[during].max())
        out["max_z_after"] = float(_norms(series["r"] - eta)[window].max())
    return out


def _summary(series: dict[str, np.ndarray], limit: np.ndarray, Lambda: np.ndarray | None) -> dict[str, Any]:
    """Timing of the saturation, the recovery of p after the release, and its share of the RMS."""
    t = series["t"]
    sat = _at_bound(series, limit)
    p = _norms(series["p"])
    out: dict[str, Any] = {"first_saturation_s": float(t[np.argmax(sat)]) if sat.any() else None}
    if sat.any() and t.size:
        t_rel = float(t[np.flatnonzero(sat)[-1]])
        out["release_s"] = t_rel
        after = t > t_rel
        out["p_at_release"] = float(p[np.flatnonzero(sat)[-1]])
        out["p_share_after_release"] = float((p[after] ** 2).sum() / max((p**2).sum(), 1e-300))
        for name, (start, stop) in (("early", P_EARLY), ("late", P_LATE)):
            out[f"p_rate_{name}"] = _fit_rate(t, p, t_rel + start, t_rel + stop, floor=P_FLOOR)
            window = (t >= t_rel + start) & (t <= t_rel + stop) & (p > 0)
            if Lambda is not None and window.sum() >= 10:  # how much of ṗ = −Λp + r the r term holds up
                ratio = _norms(series["r"])[window] / (float(np.min(Lambda)) * p[window])
                out[f"r_over_Lambda_p_{name}"] = float(np.median(ratio))
    if Lambda is not None:
        out["Lambda"] = float(np.min(Lambda))
    return out


#: Series kept for the figures.
_KEPT = ("t", "p", "r", "u", "v_cmd", "delta", "eta", "theta_hat", "zeta_hat", "Phi")


def _run(job: dict[str, Any]) -> dict[str, Any]:
    """Simulate one job and measure it (runs in a worker process)."""
    tic = time.perf_counter()
    scenario = Scenario.from_dict(job["values"])
    result = scenario.run()
    setup = scenario.build()  # a fresh controller and the plant, for the replays below
    series = result.series
    limit = result.torque_limit
    metrics = result.metrics()
    u_max = np.abs(series["u"]).max(axis=0) / limit if result.steps else np.zeros_like(limit)
    out = {
        **{key: value for key, value in job.items() if key != "values"},
        "metrics": metrics,
        "u_ratio_max": float(u_max.max()),
        "theta_true": result.meta.get("theta_true"),
        "names": result.meta.get("controller_settings", {}).get("parameter_names"),
        "summary": _summary(series, limit, getattr(setup.controller, "Lambda", None)),
    }
    theta = series["theta_hat"]
    if out["theta_true"] is not None and theta.size and not result.diverged:
        truth = np.asarray(out["theta_true"])
        err = _norms(theta - truth) / np.linalg.norm(truth)
        out["theta_error_max"], out["theta_error_final"] = float(err.max()), float(err[-1])
        out["theta_drift_max"] = float(_norms(theta - theta[0]).max())
    if job["controller"] == "literal":
        with np.errstate(over="ignore", invalid="ignore"):  # the diverging tail overflows
            out["literal"] = _literal_gains(setup.controller, series)
    if job["controller"] == "proposed" and not result.diverged and job["part"] != "wide":
        out["proposed"] = _proposed_analysis(setup.controller, series, limit)
    if job["part"] == "arms":
        out["hold_ratio"] = _hold_ratio(scenario, setup)
        out["finite"] = bool(all(np.isfinite(series[k]).all() for k in ("q", "v", "u", "eta", "theta_hat")))
    if job.get("keep"):
        out["series"] = {name: np.array(series[name]) for name in _KEPT}
        out["series"]["limit"] = limit
    out["wall_s"] = time.perf_counter() - tic
    return out


# --------------------------------------------------------------------------------------------
# Figures


def _save(figure: Figure, name: str) -> str:
    """Write the figure as a PNG in FIGURES and return its path relative to docs/."""
    path = FIGURES / name
    figure.savefig(path, dpi=DPI)
    return f"figures/study/{name}"


def _saturated_spans(ax: Any, t: np.ndarray, sat: np.ndarray, label: bool = True) -> None:
    """Shade the intervals where some joint is at its bound."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], sat.astype(int), [0]])))
    dt = t[1] - t[0] if t.size > 1 else 0.0
    for i, (start, stop) in enumerate(zip(edges[::2], edges[1::2], strict=True)):
        ax.axvspan(
            t[start],
            t[stop - 1] + dt,
            color="tab:red",
            alpha=0.08,
            lw=0,
            label="saturated" if label and i == 0 else None,
        )


def _figure_literal(literal: dict[str, Any], proposed: dict[str, Any]) -> str:
    """Φ, ‖δ‖ and the loop gain against time (log–log) for ``literal`` and ``proposed``."""
    figure = Figure(figsize=(7.0, 7.2), layout="constrained")
    axs = figure.subplots(3, 1, sharex=True)
    td = literal["td"]
    figure.suptitle(f"Elbow, t_d = {td:g} s: the printed law (literal) against the solved loop (proposed)")
    t_div = literal["metrics"]["diverged_at_s"]
    for run, style in (
        (proposed, {"color": "tab:blue", "label": "proposed"}),
        (literal, {"color": "tab:red", "label": "literal"}),
    ):
        s = run["series"]
        t = s["t"] + s["t"][1]  # shift by one period so that t = 0 shows on a log axis
        axs[0].plot(t, np.where(s["Phi"] > 0, s["Phi"], np.nan), **style)
        axs[1].plot(t, np.where(_norms(s["delta"]) > 0, _norms(s["delta"]), np.nan), **style)
    rows = literal["literal"]["rows"]
    dt = literal["series"]["t"][1]
    tk = np.array([row["t"] for row in rows]) + dt
    axs[2].plot(
        tk,
        [row["J"] if row["J"] > 0 else np.nan for row in rows],
        "o-",
        color="tab:red",
        ms=3,
        label="literal: measured ∂Φ_{k+1}/∂Φ_k",
    )
    axs[2].plot(
        tk,
        [row["P"] if row["P"] > 0 else np.nan for row in rows],
        "x--",
        color="tab:orange",
        ms=4,
        label="literal: predicted b ζ̂ ‖D0⁻¹Ψ0‖ (1 + ‖η‖/Δt)",
    )
    axs[2].plot(
        tk,
        [row["P_plus"] if row["P_plus"] > 0 else np.nan for row in rows],
        "+:",
        color="tab:brown",
        ms=4,
        label="literal: bound P⁺ of the full linearisation",
    )
    gains = proposed["proposed"]["gain_trace"]
    if gains is not None:
        axs[2].plot(gains[0] + dt, gains[1], ".", color="tab:blue", ms=2, label="proposed: in-sample loop gain")
    axs[2].axhline(1.0, color="k", lw=0.8, ls=":")
    axs[2].axhline(0.5, color="tab:blue", lw=0.8, ls=":", label="proposed's bound 0.5")
    cap = 1e16
    for ax, label, bottom in zip(axs, ("Φ of (24)", "‖δ‖ [N·m]", "loop gain"), (1e-2, 1e-2, 1e-4), strict=True):
        ax.set_yscale("log")
        ax.set_ylabel(label)
        ax.axvline(t_div + dt, color="tab:red", lw=0.8, ls="--")
        ax.set_ylim(bottom, cap)
        ax.grid(True, which="major", alpha=0.3)
    axs[0].text(
        t_div + dt,
        1e-1,
        " literal diverges (its values run off the axis, past 1e30)",
        color="tab:red",
        fontsize="small",
    )
    axs[2].set_xscale("log")
    axs[2].set_xlim(dt, 2.0)
    axs[2].set_xlabel("t + Δt [s] (log scale)")
    axs[0].legend(fontsize="small", loc="upper right")
    axs[2].legend(fontsize="x-small", loc="upper right")
    return _save(figure, "literal_vs_proposed.png")


def _figure_grid(grid: dict[tuple, dict[str, Any]]) -> str:
    """RMS ‖p‖ of every controller per scenario at Δt = 1 ms, and of ``proposed`` against Δt."""
    figure = Figure(figsize=(8.0, 6.4), layout="constrained")
    top, bottom = figure.subplots(2, 1)
    cells = [(td, scale, psi) for td in GRID_TDS for scale in GRID_SCALES for psi in GRID_PSIS]
    x = np.arange(len(cells))
    names = ("proposed", *BASELINES, "oracle")
    width = 0.2
    for i, name in enumerate(names):
        rms = [grid[(*cell, BASE_DT, name, None)]["metrics"]["rms_tracking_error"] for cell in cells]
        top.bar(x + (i - 1.5) * width, rms, width, label=name + (" (reference)" if name == "oracle" else ""))
    top.set_yscale("log")
    top.set_ylabel("RMS ‖p‖ [rad]")
    top.set_xticks(x, [f"{td:g}\n{scale:g}\n{psi:g}" for td, scale, psi in cells], fontsize="x-small")
    top.set_title("Δt = 1 ms, Λ = I (ticks: t_d [s] / ū scale / ψ)", fontsize="small")
    top.legend(fontsize="x-small", ncol=4)
    for cell in cells:
        rms = np.array([grid[(*cell, dt, "proposed", None)]["metrics"]["rms_tracking_error"] for dt in GRID_DTS])
        reference = grid[(*cell, BASE_DT, "proposed", None)]["metrics"]["rms_tracking_error"]
        bottom.plot(
            [dt * 1e3 for dt in GRID_DTS],
            100 * (rms / reference - 1),
            "o-",
            ms=3,
            label=f"{cell[0]:g} / {cell[1]:g} / {cell[2]:g}",
        )
    bottom.set_xscale("log")
    bottom.set_xticks([dt * 1e3 for dt in GRID_DTS], [f"{dt * 1e3:g}" for dt in GRID_DTS])
    bottom.xaxis.set_minor_formatter(NullFormatter())
    bottom.set_xlabel("control period Δt [ms]")
    bottom.set_ylabel("RMS change vs Δt = 1 ms [%]")
    bottom.set_title("proposed against the control period", fontsize="small")
    bottom.grid(True, alpha=0.3)
    bottom.legend(fontsize="xx-small", ncol=3, title="t_d / ū scale / ψ", title_fontsize="xx-small")
    return _save(figure, "grid_rms.png")


def _figure_eta(run: dict[str, Any]) -> str:
    """r, η and z = r − η per joint, and δ, for the binding scenario shown."""
    s = run["series"]
    t, sat = s["t"], _at_bound(s, s["limit"])
    figure = Figure(figsize=(7.0, 6.6), layout="constrained")
    axs = figure.subplots(3, 1, sharex=True)
    figure.suptitle(f"proposed, t_d = {run['td']:g} s, ū = {run['scale']:g}·(13, 4) N·m, ψ = {run['psi']:g}")
    z = s["r"] - s["eta"]
    for i in range(2):
        ax = axs[i]
        _saturated_spans(ax, t, sat, label=i == 0)
        ax.plot(t, s["r"][:, i], label="r", color="tab:blue")
        ax.plot(t, s["eta"][:, i], label="η", color="tab:orange", ls="--")
        ax.plot(t, z[:, i], label="z = r − η", color="tab:green")
        ax.set_ylabel(f"joint {i + 1} [rad/s]")
        ax.grid(True, alpha=0.3)
    axs[0].legend(fontsize="small", ncol=4)
    _saturated_spans(axs[2], t, sat, label=False)
    for i in range(2):
        axs[2].plot(t, s["delta"][:, i], label=f"δ{i + 1}")
    axs[2].set_ylabel("δ = u − v [N·m]")
    axs[2].legend(fontsize="small")
    axs[2].grid(True, alpha=0.3)
    axs[2].set_xlim(0, 3.0)
    axs[2].set_xlabel("t [s]")
    return _save(figure, "eta_while_saturated.png")


def _figure_theta(proposed: dict[str, Any], slotine: dict[str, Any]) -> str:
    """θ̂ of ``proposed`` and ``slotine-li`` on the same binding run, one panel per base parameter."""
    names, truth = proposed["names"], np.asarray(proposed["theta_true"])
    n = len(truth)
    cols = 3
    rows = math.ceil(n / cols)
    figure = Figure(figsize=(8.0, 2.2 * rows + 0.6), layout="constrained")
    axs = figure.subplots(rows, cols, sharex=True, squeeze=False).ravel()
    figure.suptitle(f"θ̂ on the binding run (t_d = {proposed['td']:g} s); shaded: saturated (proposed)")
    s = proposed["series"]
    sat = _at_bound(s, s["limit"])
    for j in range(n):
        ax = axs[j]
        _saturated_spans(ax, s["t"], sat, label=False)
        ax.plot(slotine["series"]["t"], slotine["series"]["theta_hat"][:, j], color="tab:red", label="slotine-li")
        ax.plot(s["t"], s["theta_hat"][:, j], color="tab:blue", label="proposed")
        ax.axhline(truth[j], color="k", ls=":", lw=1.0, label="true θ")
        ax.set_title(names[j], fontsize="small")
        ax.grid(True, alpha=0.3)
    for ax in axs[n:]:
        ax.set_visible(False)
    for ax in axs[max(n - cols, 0) : n]:
        ax.set_xlabel("t [s]")
    axs[0].legend(fontsize="x-small")
    return _save(figure, "theta_hat_windup.png")


def _figure_lemma(run: dict[str, Any]) -> str:
    """‖η(t)‖, its running max and α sup_{s<t}‖δ(s)‖ (Lemma 1's bound) for the run shown."""
    s, alpha = run["series"], run["proposed"]["alpha"]
    t = s["t"]
    eta = _norms(s["eta"])
    sup = np.concatenate([[0.0], np.maximum.accumulate(_norms(s["delta"]))[:-1]])
    figure = Figure(figsize=(7.0, 5.0), layout="constrained")
    top, bottom = figure.subplots(2, 1, sharex=True)
    figure.suptitle(f"Lemma 1 along the run (t_d = {run['td']:g} s), α = {alpha:.3g}")
    top.plot(t, np.where(sup > 0, alpha * sup, np.nan), color="tab:red", label="α sup_{s<t} ‖δ(s)‖ (bound 19)")
    top.plot(t, np.maximum.accumulate(eta), color="tab:orange", label="sup_{s≤t} ‖η(s)‖")
    top.plot(t, eta, color="tab:blue", lw=0.8, label="‖η(t)‖")
    top.set_yscale("log")
    top.set_ylim(1e-6, 1e3)
    top.set_ylabel("[rad/s]")
    top.legend(fontsize="small")
    top.grid(True, alpha=0.3)
    ok = sup > 0
    bottom.plot(t[ok], eta[ok] / (alpha * sup[ok]), color="tab:blue")
    bottom.axhline(1.0, color="tab:red", ls=":")
    bottom.set_ylabel("‖η‖ / (α sup‖δ‖)")
    bottom.set_xlabel("t [s]")
    bottom.set_xlim(0, 2.0)
    bottom.grid(True, alpha=0.3)
    return _save(figure, "lemma1_bound.png")


def _figure_recovery(grid: dict[tuple, dict[str, Any]]) -> str:
    """‖p‖ on a log scale for each controller with Λ = I and Λ = 5 I, and the e^{−Λt} slopes."""
    cell = (*SHOWN, BASE_DT)
    figure = Figure(figsize=(8.0, 3.8), layout="constrained")
    axs = figure.subplots(1, 2, sharey=True)
    colors = {"proposed": "tab:blue", "slotine-li": "tab:red", "sadegh-horowitz": "tab:green", "oracle": "0.3"}
    for ax, Lambda in zip(axs, (None, FAST_LAMBDA), strict=True):
        for name, color in colors.items():
            run = grid.get((*cell, name, Lambda if name != "oracle" else None))
            if run is None or "series" not in run:
                continue
            s = run["series"]
            ax.plot(s["t"], _norms(s["p"]), color=color, lw=1.0, label=name + (" (ref.)" if name == "oracle" else ""))
        run = grid[(*cell, "proposed", Lambda)]
        lam = 1.0 if Lambda is None else Lambda
        t_rel = run["summary"]["release_s"]
        p_rel = run["summary"]["p_at_release"]
        tt = np.linspace(t_rel, GRID_DURATION, 50)
        ax.plot(tt, p_rel * np.exp(-lam * (tt - t_rel)), "k:", lw=1.2, label=f"e^(−{lam:g}(t − t_release))")
        ax.set_yscale("log")
        ax.set_ylim(1e-5, 3.0)
        ax.set_title(f"Λ = {lam:g} I (oracle unchanged)", fontsize="small")
        ax.set_xlabel("t [s]")
        ax.grid(True, alpha=0.3)
    axs[0].set_ylabel("‖p‖ [rad]")
    axs[0].legend(fontsize="x-small")
    figure.suptitle(f"Recovery after the bounds release (t_d = {SHOWN[0]:g} s, ū = (13, 4) N·m, ψ = {SHOWN[2]:g})")
    return _save(figure, "recovery.png")


# --------------------------------------------------------------------------------------------
# Tables


def _f(x: Any, spec: str = ".3g") -> str:
    """A number for the tables ('–' for None or nan)."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–"
    return format(x, spec)


def _ms(x: float | None) -> str:
    """Seconds shown in ms."""
    return "–" if x is None else f"{x * 1e3:.0f}"


def _geomean(values: list[float]) -> float:
    """Geometric mean."""
    return float(np.exp(np.mean(np.log(values)))) if values else float("nan")


def _best_baseline(grid: dict[tuple, dict[str, Any]], cell: tuple, Lambda: float | None) -> tuple[str, float]:
    """The baseline with the lower RMS among those that did not diverge, and that RMS."""
    options = []
    for name in BASELINES:
        m = grid[(*cell, BASE_DT, name, Lambda)]["metrics"]
        if not m["diverged"]:
            options.append((m["rms_tracking_error"], name))
    if not options:
        return "none", float("nan")
    rms, name = min(options)
    return name, rms


def _cells() -> list[tuple[float, float, float]]:
    """The (t_d, ū scale, ψ) cells of the grid, in table order."""
    return [(td, scale, psi) for td in GRID_TDS for scale in GRID_SCALES for psi in GRID_PSIS]


def _rms(grid: dict[tuple, dict], cell: tuple, name: str, Lambda: float | None = None) -> float:
    """RMS ‖p‖ of a grid run at Δt = 1 ms; nan if it diverged."""
    m = grid[(*cell, BASE_DT, name, Lambda)]["metrics"]
    return float("nan") if m["diverged"] else float(m["rms_tracking_error"])


def _spread(values: list[tuple[float, tuple]]) -> tuple[float, float, tuple]:
    """Geometric mean, worst (largest) value and the cell of the worst, over the finite values."""
    finite = [(v, c) for v, c in values if math.isfinite(v)]
    worst = max(finite)
    return _geomean([v for v, _ in finite]), worst[0], worst[1]


def _where(cell: tuple) -> str:
    """A grid cell in words."""
    return f"t_d = {cell[0]:g} s, ū scale {cell[1]:g}, ψ = {cell[2]:g}"


def _section_literal(literal: dict[float, dict], proposed: dict[float, dict], figure: str) -> list[str]:
    """Part 1: where ``literal`` diverges and why, and ``proposed`` on the same scenarios."""
    lines = ["### 1. Where `literal` diverges, and the measured loop gain", ""]
    lines += [
        "Elbow, the paper's Section 4 except t_d (ū = (13, 4) N·m, Ψ = 1.3 I, w̄ = 0.01 N·m, Δt = 1 ms, seed 0).",
        "",
        "| t_d [s] | first saturation [ms] | \\|J\\| ≥ 1 from [ms] | diverged at [ms] "
        "| samples saturation → divergence | J there | P there | J/P up to there "
        "| ‖D0⁻¹Ψ0‖₂ at first saturation | largest finite J |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    mismatch, worst_bound = 0.0, 0.0
    for td in LITERAL_TDS:
        run = literal[td]
        rows = run["literal"]["rows"]
        mismatch = max(mismatch, run["literal"]["replay_mismatch"])
        index = next((i for i, row in enumerate(rows) if abs(row["J"]) >= 1.0), None)
        cross = rows[index] if index is not None else None
        upto = rows[: index + 1] if index is not None else rows
        ratios = [row["J"] / row["P"] for row in upto if row["P"] > 0 and row["J"] > 0]
        first = run["summary"]["first_saturation_s"]
        t_div = run["metrics"]["diverged_at_s"]
        norm_A = next((row["norm_A"] for row in rows if row["t"] >= (first or 0.0)), float("nan"))
        span = (f"{min(ratios):.2f}–{max(ratios):.2f}" if len(ratios) > 1 else f"{ratios[0]:.2f}") if ratios else "–"
        bounded = [abs(row["J"]) / row["P_plus"] for row in rows if row["P_plus"] > 0]
        worst_bound = max(worst_bound, max(bounded) if bounded else 0.0)
        steps = round((t_div - first) / run["values_dt"]) if t_div is not None and first is not None else None
        lines.append(
            f"| {td:g} | {_ms(first)} | {_ms(cross['t']) if cross else '–'} | {_ms(t_div)} | {_f(steps, 'd')} "
            f"| {_f(cross['J'] if cross else None)} | {_f(cross['P'] if cross else None)} | {span} "
            f"| {norm_A:.1f} | {_f(max(row['J'] for row in rows) if rows else None)} |"
        )
    lines += [
        "",
        "J = ∂Φ_(k+1)/∂Φ_k is the gain of `literal`'s sampled map Φ_k → v_k → δ_k → η̇_k, η̈_k (backward "
        "difference), η_(k+1) → Φ_(k+1), measured by replaying each recorded sample with every other state "
        "held (central difference). P = b ζ̂_k ‖D0⁻¹Ψ0‖₂ (1 + ‖η_k‖/Δt) is the predicted gain, with D0⁻¹Ψ0 = "
        "`controller.model_reference.maps(q, v, eta).A` at the recorded state. P⁺ = b ζ̂_k ‖D0⁻¹Ψ0‖₂ ‖Ψ0⁻¹‖ "
        "(1 + ‖η_(k+1)‖/Δt + Δt‖η̈_k‖) bounds |J| once the Φ-dependence of ‖η_(k+1)‖ and of ε is counted "
        f"(the saturation pattern of the sample held); max |J|/P⁺ over every recorded sample of the four runs: "
        f"{worst_bound:.6f} (1 means attained). The replay reproduces the recorded v_k and Φ_(k+1) to a "
        f"relative {mismatch:.1e}.",
        "",
    ]
    shown = literal[max(LITERAL_TDS)]
    lines += [
        f"Sample by sample for t_d = {shown['td']:g} s, from the sample before the first saturation to the "
        "last recorded one (the next sample is non-finite):",
        "",
    ]
    lines += [
        "| k | t [ms] | ‖η‖ [rad/s] | ζ̂ | Φ | ‖δ‖ [N·m] | ΔΦ_(k+1)/ΔΦ_k | Δ‖δ‖_(k+1)/Δ‖δ‖_k | J | P | P⁺ |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    first = shown["summary"]["first_saturation_s"]
    for row in shown["literal"]["rows"]:
        if row["t"] < first - 1.5e-3:
            continue
        lines.append(
            f"| {row['k']} | {row['t'] * 1e3:.0f} | {row['eta']:.3g} | {row['zeta']:.3g} | {row['Phi']:.3g} "
            f"| {row['delta']:.3g} | {_f(row['ratio_Phi'])} | {_f(row['ratio_delta'])} | {row['J']:.3g} "
            f"| {row['P']:.3g} | {row['P_plus']:.3g} |"
        )
    lines += ["", "`proposed` on the same four scenarios (10 s runs):", ""]
    lines += [
        "| t_d [s] | diverged | RMS ‖p‖ [rad] | saturated [s] | max Φ | max ζ̂ | saturated samples with ζ̂ at ζ̄ "
        "| in-sample loop gain, median / max | fixed-point residual |",
        "|---:|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for td in LITERAL_TDS:
        run = proposed[td]
        m, a = run["metrics"], run["proposed"]
        lines.append(
            f"| {td:g} | {str(m['diverged']).lower()} | {m['rms_tracking_error']:.3g} | {m['saturated_time_s']:.3f} "
            f"| {a['Phi_max']:.3g} | {a['zeta_max']:.3g} | {a['zeta_at_bar']} of {a['saturated_samples']} "
            f"| {a['loop_gain_median']:.3f} / {a['loop_gain_max']:.3f} | {a['fixed_point_residual']:.1e} |"
        )
    lines += [
        "",
        "The in-sample loop gain is ∂F/∂Φ at the recorded fixed point of `proposed`'s map F: Φ → v → δ → η̇, "
        "η̈ = Bη̇ → Φ, with ζ̂ projected onto [0, ζ̄] (central difference at each saturated sample); "
        "the fixed-point residual is max |F(Φ_k) − Φ_k| / (1 + Φ_k).",
        "",
        f"![Φ, ‖δ‖ and the loop gain, literal against proposed]({figure})",
        "",
    ]
    return lines


def _section_grid(grid: dict[tuple, dict], figure: str) -> tuple[list[str], dict[str, Any]]:
    """Part 2 (with the Lemma 1 column of part 4): ``proposed`` over the grid, and the ratios."""
    lines = ["### 2. `proposed` across t_d, ū, Ψ and the control period", ""]
    lines += [
        f"Elbow, {GRID_DURATION:g} s runs, w̄ = 0.01 N·m, seed 0, Λ = I. ū scale multiplies (13, 4) N·m; "
        "Ψ = ψ I (Ψ0 = I). The last column is part 4's max_t ‖η(t)‖ / (α sup_(s<t) ‖δ(s)‖).",
        "",
        "| t_d [s] | ū scale | ψ | Δt [ms] | RMS ‖p‖ [rad] | final ‖p‖ [rad] | max_i max_t \\|u_i\\|/ū_i "
        "| saturated [s] | diverged | max in-sample loop gain | α | Lemma 1 ratio |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|",
    ]
    stats: dict[str, Any] = {"diverged": 0, "gain": [], "dt_change": []}
    for cell in _cells():
        reference = grid[(*cell, BASE_DT, "proposed", None)]["metrics"]["rms_tracking_error"]
        for dt in GRID_DTS:
            run = grid[(*cell, dt, "proposed", None)]
            m = run["metrics"]
            a = run.get("proposed", {})
            stats["diverged"] += int(m["diverged"])
            stats["dt_change"].append(abs(m["rms_tracking_error"] / reference - 1.0))
            if m["saturated_time_s"] > 0 and a:
                stats["gain"].append(a["loop_gain_max"])
            lines.append(
                f"| {cell[0]:g} | {cell[1]:g} | {cell[2]:g} | {dt * 1e3:g} | {m['rms_tracking_error']:.3g} "
                f"| {m['final_tracking_error']:.3g} | {run['u_ratio_max']:.3f} | {m['saturated_time_s']:.3f} "
                f"| {str(m['diverged']).lower()} | {_f(a.get('loop_gain_max'))} | {_f(a.get('alpha'))} "
                f"| {_f(a.get('lemma_ratio'))} |"
            )
    lines += [
        "",
        "Against the baselines at Δt = 1 ms (same plant, seed and bounds). Ratio = RMS ‖p‖ of the "
        "controller / RMS ‖p‖ of the better of `slotine-li` and `sadegh-horowitz`; below 1 is better.",
        "",
    ]
    lines += [
        "The floor is the ratio `proposed` would have if ‖p‖ dropped to 0 at its last saturated sample: "
        "ratio × √(share of Σ‖p‖² up to the release).",
        "",
        "| t_d [s] | ū scale | ψ | proposed | slotine-li | sadegh-horowitz | oracle (reference) | better baseline "
        "| proposed ratio | floor | oracle ratio |",
        "|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---:|",
    ]
    ratios, oracle_ratios, floors = [], [], []
    for cell in _cells():
        best, best_rms = _best_baseline(grid, cell, None)
        ratio = _rms(grid, cell, "proposed") / best_rms
        oracle_ratio = _rms(grid, cell, "oracle") / best_rms
        summary = grid[(*cell, BASE_DT, "proposed", None)]["summary"]
        floor = ratio * math.sqrt(1.0 - summary.get("p_share_after_release", 0.0))
        ratios.append((ratio, cell))
        oracle_ratios.append((oracle_ratio, cell))
        floors.append((floor, cell))
        shown = [
            _f(_rms(grid, cell, name)) if math.isfinite(_rms(grid, cell, name)) else "diverged"
            for name in ("proposed", *BASELINES, "oracle")
        ]
        lines.append(
            f"| {cell[0]:g} | {cell[1]:g} | {cell[2]:g} | {' | '.join(shown)} | {best} | {ratio:.2f} "
            f"| {floor:.2f} | {oracle_ratio:.2f} |"
        )
    stats["ratio"], stats["oracle"] = _spread(ratios), _spread(oracle_ratios)
    above = [(r, c) for r, c in ratios if r > TARGET_EACH]
    stats["above"] = above
    stats["oracle_above"] = [(r, c) for r, c in oracle_ratios if r > TARGET_EACH]
    g, w, wc = stats["ratio"]
    go, wo, woc = stats["oracle"]
    baselines_diverged = sum(
        grid[(*cell, BASE_DT, name, None)]["metrics"]["diverged"]
        for cell in _cells()
        for name in (*BASELINES, "oracle")
    )
    lines += [
        "",
        f"- `proposed` diverged in {stats['diverged']} of {len(_cells()) * len(GRID_DTS)} grid runs; the "
        f"baselines and the oracle in {baselines_diverged} of {len(_cells()) * 3}.",
        f"- Changing Δt from 1 ms to 0.5 or 2 ms changes the RMS of `proposed` by at most "
        f"{100 * max(stats['dt_change']):.2f} %.",
        f"- Ratio of `proposed`: geometric mean **{g:.2f}**, worst **{w:.2f}** ({_where(wc)}).",
        f"- Ratio of the oracle (a reference that knows the plant, not a competitor): geometric mean {go:.2f}, "
        f"worst {wo:.2f} ({_where(woc)}).",
        f"- Ratio of `proposed` above {TARGET_EACH:g} in {len(above)} of {len(ratios)} scenarios"
        + (": " + "; ".join(f"{_where(c)} ({r:.2f})" for r, c in above) if above else "")
        + f". The oracle's ratio is above {TARGET_EACH:g} in {len(stats['oracle_above'])} of them. "
        f"The floor (an instant recovery at the release) is above {TARGET_EACH:g} in "
        f"{sum(f > TARGET_EACH for f, _ in floors)} scenarios and at least {min(f for f, _ in floors):.2f} everywhere.",
        f"- Largest in-sample loop gain of `proposed` over the {len(stats['gain'])} binding grid runs: "
        f"{max(stats['gain']):.3f} (`loop_gain` = 0.5 is the bound the projection of ζ̂ guarantees).",
        "",
        f"![RMS by scenario and against the control period]({figure})",
        "",
    ]
    return lines, stats


def _section_eta(grid: dict[tuple, dict], figures: tuple[str, str]) -> list[str]:
    """Part 3: r, η and z while saturated and after; θ̂ of ``proposed`` against the baselines."""
    cell = (*SHOWN, BASE_DT)
    run = grid[(*cell, "proposed", None)]
    a, s = run["proposed"], run["summary"]
    lines = ["### 3. What η does while saturated and after", ""]
    lines += [
        f"Scenario: {_where(SHOWN)}, Δt = 1 ms, 8 s. First saturation at {s['first_saturation_s']:.3f} s, last "
        f"saturated sample at {s['release_s']:.3f} s, {run['metrics']['saturated_time_s']:.3f} s saturated in all.",
        "",
        "| quantity | value |",
        "|---|---:|",
        f"| max ‖r‖ while saturated [rad/s] | {a['max_r_sat']:.3g} |",
        f"| max ‖η‖ while saturated [rad/s] | {a['max_eta_sat']:.3g} |",
        f"| max ‖z‖ = ‖r − η‖ while saturated [rad/s] | {a['max_z_sat']:.3g} |",
        f"| max ‖z‖ from the release on [rad/s] | {a['max_z_after']:.3g} |",
        f"| decay rate of ‖η‖ after the release, fitted over [{ETA_WINDOW[0]:g}, {ETA_WINDOW[1]:g}] s [1/s] "
        f"| {a['eta_rate_fitted']:.3g} |",
        f"| slowest / fastest rate of (16) with δ = 0 at the release state, eig(D0⁻¹(C0 + K)) [1/s] "
        f"| {a['eta_rate_predicted']:.3g} / {a['eta_rate_fast']:.3g} |",
        "",
        "Parameter estimates on the same run (base parameters of the true plant; θ̂(0) = 0.5 θ, so "
        "‖θ̂(0) − θ‖/‖θ‖ = 0.5):",
        "",
        "| controller | max_t ‖θ̂(t) − θ̂(0)‖ | max_t ‖θ̂ − θ‖/‖θ‖ | final ‖θ̂ − θ‖/‖θ‖ | RMS ‖p‖ [rad] |",
        "|---|---:|---:|---:|---:|",
    ]
    for name in ("proposed", *BASELINES):
        r = grid[(*cell, name, None)]
        lines.append(
            f"| {name} | {r['theta_drift_max']:.3g} | {r['theta_error_max']:.3g} | {r['theta_error_final']:.3g} "
            f"| {r['metrics']['rms_tracking_error']:.3g} |"
        )
    names = ("proposed", *BASELINES)
    drift = {n: [grid[(*c, BASE_DT, n, None)]["theta_error_max"] for c in _cells()] for n in names}
    final = {n: [grid[(*c, BASE_DT, n, None)]["theta_error_final"] for c in _cells()] for n in names}
    lines += [
        "",
        f"Over the {len(_cells())} grid scenarios at Δt = 1 ms, max_t ‖θ̂ − θ‖/‖θ‖ ranges "
        + ", ".join(f"{min(v):.2f}–{max(v):.2f} for `{k}`" for k, v in drift.items())
        + "; the final ‖θ̂ − θ‖/‖θ‖ ranges "
        + ", ".join(f"{min(v):.2f}–{max(v):.2f} for `{k}`" for k, v in final.items())
        + ".",
        "",
        f"![r, η, z and δ]({figures[0]})",
        "",
        f"![θ̂ of proposed and slotine-li]({figures[1]})",
        "",
    ]
    return lines


def _section_arms(arms: dict[tuple, dict]) -> list[str]:
    """Part 6: UR5 and Panda, the shipped binding scenarios with t_d, the bounds and the payload varied."""
    lines = ["### 6. UR5 and Panda", ""]
    lines += [
        f"The shipped `ur5_binding` and `panda_binding` scenarios (unknown payload at the tool, Ψ ≠ I, w̄ = 0.01 N·m, "
        f"seed 0, default gains: Λ = 5 I, Γ = 3 I) with t_d, the bounds (× the shipped ū) and the payload varied, "
        f"{ARM_DURATION:g} s runs. Hold = max_i |G_i(q_f)| / (ψ_i ū_i) on the true plant with the payload: "
        "above 1 no controller can hold the final pose. RMS ‖p‖ [rad]; ratio against the better of "
        "`slotine-li` and `sadegh-horowitz`.",
        "",
        "| scenario | t_d [s] | ū × | payload [kg] | hold | saturated [s] | proposed | slotine-li | sadegh-horowitz "
        "| oracle (reference) | final ‖p‖ proposed [rad] | max \\|u\\|/ū | Lemma 1 ratio | ratio | oracle ratio |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    ratios, oracle_ratios, nonfinite, unsettled, over = [], [], 0, [], []
    cells = sorted({key[:4] for key in arms})
    for cell in cells:
        runs = {name: arms[(*cell, name)] for name in ARM_CONTROLLERS}
        prop = runs["proposed"]
        rms = {n: r["metrics"]["rms_tracking_error"] for n, r in runs.items()}
        best = min(rms[n] for n in BASELINES)
        feasible = prop["hold_ratio"] < 1.0
        nonfinite += int(not prop["finite"] or prop["metrics"]["diverged"])
        over.append(prop["u_ratio_max"])
        if feasible:
            ratios.append((rms["proposed"] / best, cell))
            oracle_ratios.append((rms["oracle"] / best, cell))
            if prop["metrics"]["final_tracking_error"] > 0.05:
                unsettled.append(cell)
        lines.append(
            f"| {cell[0]} | {cell[1]:g} | {cell[2]:g} | {cell[3]:g} | {prop['hold_ratio']:.2f} "
            f"| {prop['metrics']['saturated_time_s']:.2f} | "
            + " | ".join(_f(rms[n]) for n in ARM_CONTROLLERS)
            + f" | {prop['metrics']['final_tracking_error']:.2g} | {prop['u_ratio_max']:.3f} "
            f"| {_f(prop.get('proposed', {}).get('lemma_ratio'))} "
            f"| {rms['proposed'] / best:.2f}{'' if feasible else ' (infeasible)'} | {rms['oracle'] / best:.2f} |"
        )
    g, w, wc = _spread(ratios)
    go, wo, _ = _spread(oracle_ratios)
    mild = [(r, c) for r, c in ratios if r > TARGET_EACH]
    lines += [
        "",
        f"- `proposed` produced a non-finite value or diverged in {nonfinite} of {len(cells)} runs, the infeasible "
        f"ones included; max_i max_t |u_i|/ū_i = {max(over):.3f}.",
        f"- Final ‖p‖ above 0.05 rad where the pose can be held: {len(unsettled)} of {len(ratios)} runs.",
        f"- Ratio of `proposed` where the pose can be held: geometric mean **{g:.2f}**, worst **{w:.2f}** "
        f"({wc[0]}, t_d = {wc[1]:g} s, ū × {wc[2]:g}, {wc[3]:g} kg); the oracle's: geometric mean {go:.2f}, "
        f"worst {wo:.2f}.",
        f"- Above {TARGET_EACH:g}: "
        + (
            "; ".join(
                f"{c[0]} t_d = {c[1]:g} s, ū × {c[2]:g}, {c[3]:g} kg ({r:.2f}, saturated "
                f"{arms[(*c, 'proposed')]['metrics']['saturated_time_s']:.2f} s)"
                for r, c in mild
            )
            if mild
            else "none"
        )
        + ".",
        "",
    ]
    return lines


def _section_wide(wide: dict[tuple, dict]) -> list[str]:
    """Part 7: the wider elbow set at Λ = I and Λ = 5 I, and the RMS of ``proposed`` against Λ."""
    lines = ["### 7. A wider elbow set, and Λ", ""]
    lines += [
        f"The grid of part 2 with three final configurations q_f ∈ {{{', '.join(str(q) for q in WIDE_QFS)}}} "
        f"from (0, 0), {GRID_DURATION:g} s, Δt = 1 ms. Λ is given to `proposed`, `slotine-li` and "
        "`sadegh-horowitz` alike (the oracle has none). RMS ‖p‖ [rad].",
        "",
        "| t_d [s] | ū scale | ψ | q_f [rad] | oracle | "
        + " | ".join(f"proposed, SL, SH at Λ = {lam:g} I | ratio" for lam in WIDE_LAMBDAS)
        + " |",
        "|---:|---:|---:|---|---:|" + "---|---:|" * len(WIDE_LAMBDAS),
    ]
    cells = sorted({key[:4] for key in wide})
    ratios: dict[float, list[tuple[float, tuple]]] = {lam: [] for lam in WIDE_LAMBDAS}
    oracle: dict[float, list[float]] = {lam: [] for lam in WIDE_LAMBDAS}
    for cell in cells:
        rms = {key[4:]: run["metrics"]["rms_tracking_error"] for key, run in wide.items() if key[:4] == cell}
        row = f"| {cell[0]:g} | {cell[1]:g} | {cell[2]:g} | {cell[3]} | {_f(rms[('oracle', None)])} |"
        for lam in WIDE_LAMBDAS:
            best = min(rms[(c, lam)] for c in BASELINES)
            ratio = rms[("proposed", lam)] / best
            ratios[lam].append((ratio, cell))
            oracle[lam].append(rms[("oracle", None)] / best)
            row += f" {', '.join(_f(rms[(c, lam)]) for c in ('proposed', *BASELINES))} | {ratio:.2f} |"
        lines.append(row)
    lines += [""]
    for lam in WIDE_LAMBDAS:
        g, w, wc = _spread(ratios[lam])
        above = [c for r, c in ratios[lam] if r > TARGET_EACH]
        lines.append(
            f"- Λ = {lam:g} I: ratio of `proposed` geometric mean **{g:.2f}**, worst **{w:.2f}** ({_where(wc[:3])}, "
            f"q_f = {wc[3]}), above {TARGET_EACH:g} in {len(above)} of {len(cells)}"
            + (f" (all at t_d = {above[0][0]:g} s)" if above and len({c[0] for c in above}) == 1 else "")
            + f"; the oracle's ratio: geometric mean {_geomean(oracle[lam]):.2f}, worst {max(oracle[lam]):.2f}."
        )
    sweep = {
        lam: _geomean([wide[(*c, "proposed", lam)]["metrics"]["rms_tracking_error"] for c in cells])
        for lam in SWEEP_LAMBDAS
    }
    reference = _geomean([wide[(*c, "oracle", None)]["metrics"]["rms_tracking_error"] for c in cells])
    lines += [
        "- Geometric-mean RMS of `proposed` against Λ: "
        + ", ".join(f"{sweep[lam]:.3f} rad (Λ = {lam:g})" for lam in SWEEP_LAMBDAS)
        + f"; the oracle's {reference:.3f} rad.",
        "",
    ]
    return lines


def _section_lemma(grid: dict[tuple, dict], proposed: dict[float, dict], figure: str) -> list[str]:
    """Part 4: Lemma 1's bound along the binding runs."""
    runs = [
        r
        for r in grid.values()
        if r["controller"] == "proposed" and "proposed" in r and r["metrics"]["saturated_time_s"] > 0
    ]
    runs += [r for r in proposed.values() if "proposed" in r and r["metrics"]["saturated_time_s"] > 0]
    ratios = [r["proposed"]["lemma_ratio"] for r in runs]
    every = [r for r in [*grid.values(), *proposed.values()] if r["controller"] == "proposed"]
    worst = max(runs, key=lambda r: r["proposed"]["lemma_ratio"])
    shown = grid[(*SHOWN, BASE_DT, "proposed", None)]["proposed"]
    d_m = min(r["proposed"]["d_m"] for r in runs)
    d_M = max(r["proposed"]["d_M"] for r in runs)
    lines = ["### 4. Lemma 1's bound (ERRATA 14) along the runs", ""]
    lines += [
        "α = lemma1_gain(d_m, d_M, K, Ψ0) = √(d_M/d_m) λmax(Ψ0)/λmin(K), Lemma 1 as it holds for every K ≻ 0"
        " (ERRATA 14), with d_m, d_M the extreme eigenvalues of D0(q) "
        "(`controller.model_reference.mass_matrix(q)`) over the q each run visits; the ratio is max over samples "
        "k of ‖η_k‖ / (α max_(j<k) ‖δ_j‖) (η_k is built from δ_0 … δ_(k−1)). Per-run values are in the last two "
        "columns of the grid table above.",
        "",
        "| quantity | value |",
        "|---|---:|",
        f"| runs of `proposed` in the study (grid with Λ = I and Λ = {FAST_LAMBDA:g} I, and part 1), and how many "
        f"diverged | {len(every)}, {sum(r['metrics']['diverged'] for r in every)} |",
        f"| binding runs of `proposed` checked (grid with Λ = I, Λ = {FAST_LAMBDA:g} I, and part 1) | {len(runs)} |",
        f"| runs with ratio > 1 | {sum(r > 1.0 for r in ratios)} |",
        f"| largest ratio | {max(ratios):.3f} |",
        f"| smallest ratio | {min(ratios):.3f} |",
        f"| run with the largest ratio (t_d, ū scale, ψ, Δt [ms], Λ) | {worst['td']:g}, {worst.get('scale', 1.0):g}, "
        f"{worst.get('psi', 1.3):g}, {worst['values_dt'] * 1e3:g}, {worst.get('Lambda') or 1:g} |",
        f"| d_m, d_M over all these runs [kg·m²] | {d_m:.4f}, {d_M:.4f} |",
        f"| α of the run shown (d_m = {shown['d_m']:.4f}, d_M = {shown['d_M']:.4f}) | {shown['alpha']:.3f} |",
        f"| its ratio, and when it is reached [s] | {shown['lemma_ratio']:.3f} at {shown['lemma_ratio_at']:.3f} |",
        "",
        f"![Lemma 1 along the run]({figure})",
        "",
    ]
    return lines


def _section_recovery(grid: dict[tuple, dict], stats: dict[str, Any], figure: str) -> list[str]:
    """Part 5: the recovery after the release, ṗ = −Λp + r, and the comparison again with Λ = 5 I."""
    lam = FAST_LAMBDA
    lines = ["### 5. The recovery after the bounds release, and Λ = 5 I", ""]
    lines += [
        f"Rates of ‖p‖ fitted after the last saturated sample, early [{P_EARLY[0]:g}, {P_EARLY[1]:g}] s and late "
        f"[{P_LATE[0]:g}, {P_LATE[1]:g}] s after it, with the median of ‖r‖/(Λ‖p‖) over the same windows "
        "(ṗ = −Λp + r decays like e^(−Λt) when this is small), and the share of Σ‖p‖² (the RMS²) accumulated "
        "after the release. Δt = 1 ms; the oracle has no Λ.",
        "",
        "| t_d [s] | ū scale | ψ | controller | Λ | release [s] | ‖p‖ at release [rad] | rate early [1/s] "
        "| rate late [1/s] | ‖r‖/(Λ‖p‖) early / late | share of RMS² after release | RMS ‖p‖ [rad] |",
        "|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    rates: dict[Any, list[float]] = {None: [], lam: []}
    shares: list[float] = []
    for cell in _cells():
        for name, Lambda in (("proposed", None), ("proposed", lam), ("oracle", None)):
            run = grid[(*cell, BASE_DT, name, Lambda)]
            s, m = run["summary"], run["metrics"]
            if "release_s" not in s:
                continue
            if name == "proposed":
                rates[Lambda].append(s.get("p_rate_early", float("nan")))
                if Lambda is None:
                    shares.append(s["p_share_after_release"])
            held = (
                f"{_f(s.get('r_over_Lambda_p_early'), '.2f')} / {_f(s.get('r_over_Lambda_p_late'), '.2f')}"
                if name != "oracle"
                else "–"
            )
            lines.append(
                f"| {cell[0]:g} | {cell[1]:g} | {cell[2]:g} | {name} "
                f"| {'–' if name == 'oracle' else _f(Lambda or 1.0)} "
                f"| {s['release_s']:.3f} | {s['p_at_release']:.3g} | {_f(s.get('p_rate_early'), '.2f')} "
                f"| {_f(s.get('p_rate_late'), '.2f')} | {held} | {s['p_share_after_release']:.2f} "
                f"| {m['rms_tracking_error']:.3g} |"
            )
    lines += [
        "",
        f"The comparison again with Λ = {lam:g} I given to `proposed`, `slotine-li` and `sadegh-horowitz` (not to "
        "the oracle). RMS ‖p‖ [rad] at Λ = I → Λ = 5 I; ratio (Λ = 5 I) is against the better baseline at "
        "Λ = 5 I, and the last column against the better of the four baseline runs (either baseline, either Λ):",
        "",
        "| t_d [s] | ū scale | ψ | proposed | slotine-li | sadegh-horowitz | ratio, Λ = I | ratio, Λ = 5 I "
        "| proposed (Λ = 5 I) / best baseline at any Λ |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    fast, fair, gains = [], [], []
    for cell in _cells():
        ratio = _rms(grid, cell, "proposed") / _best_baseline(grid, cell, None)[1]
        best_fast = _best_baseline(grid, cell, lam)[1]
        best_any = min(_best_baseline(grid, cell, None)[1], best_fast)
        ratio_fast = _rms(grid, cell, "proposed", lam) / best_fast
        ratio_fair = _rms(grid, cell, "proposed", lam) / best_any
        fast.append((ratio_fast, cell))
        fair.append((ratio_fair, cell))
        gains.append(_rms(grid, cell, "proposed", lam) / _rms(grid, cell, "proposed"))
        moves = [f"{_f(_rms(grid, cell, n))} → {_f(_rms(grid, cell, n, lam))}" for n in ("proposed", *BASELINES)]
        lines.append(
            f"| {cell[0]:g} | {cell[1]:g} | {cell[2]:g} | {' | '.join(moves)} | {ratio:.2f} "
            f"| {ratio_fast:.2f} | {ratio_fair:.2f} |"
        )
    g, w, _ = stats["ratio"]
    gf, wf, wfc = _spread(fast)
    ga, wa, wac = _spread(fair)
    worse = {n: sum(_rms(grid, c, n, lam) > _rms(grid, c, n) for c in _cells()) for n in BASELINES}

    def stuck(name: str, Lambda: float | None) -> int:  # runs still at a bound in their last second
        return sum(
            grid[(*c, BASE_DT, name, Lambda)]["summary"].get("release_s", 0.0) > GRID_DURATION - 1.0 for c in _cells()
        )

    lines += [
        "",
        f"- Early decay rate of ‖p‖ after the release for `proposed`: {np.nanmin(rates[None]):.2f}–"
        f"{np.nanmax(rates[None]):.2f} s⁻¹ with Λ = I, {np.nanmin(rates[lam]):.2f}–{np.nanmax(rates[lam]):.2f} s⁻¹ "
        f"with Λ = {lam:g} I. Share of RMS² after the release with Λ = I: {min(shares):.2f}–{max(shares):.2f} "
        f"(above one half in {sum(x > 0.5 for x in shares)} of {len(shares)} scenarios).",
        f"- RMS of `proposed` with Λ = {lam:g} I over Λ = I: geometric mean {_geomean(gains):.2f}, "
        f"range {min(gains):.2f}–{max(gains):.2f}.",
        f"- Λ = {lam:g} I makes the RMS worse for `slotine-li` in {worse['slotine-li']} and for `sadegh-horowitz` in "
        f"{worse['sadegh-horowitz']} of the {len(_cells())} scenarios. Runs still saturated in their last second: "
        + ", ".join(
            f"`{n}` {stuck(n, None)} (Λ = I) and {stuck(n, lam)} (Λ = {lam:g} I)" for n in ("proposed", *BASELINES)
        )
        + ".",
        f"- Ratio of `proposed`: geometric mean {g:.2f} (worst {w:.2f}) with Λ = I; **{gf:.2f}** (worst {wf:.2f}, "
        f"{_where(wfc)}) with Λ = {lam:g} I for all three; **{ga:.2f}** (worst {wa:.2f}, {_where(wac)}) against the "
        "best baseline run at either Λ.",
        "",
        f"![Recovery of ‖p‖ with Λ = I and Λ = 5 I]({figure})",
        "",
    ]
    return lines


# --------------------------------------------------------------------------------------------


def _run_all(jobs: list[dict[str, Any]], progress: Callable[[int, int], None]) -> list[dict[str, Any]]:
    """Run the jobs on the process pool, in order of submission."""
    with ProcessPoolExecutor(max_workers=WORKERS) as pool:
        futures = [pool.submit(_run, job) for job in jobs]
        results = []
        for i, future in enumerate(futures):
            results.append(future.result())
            progress(i + 1, len(futures))
    return results


def main() -> None:
    """Run the study, write the figures and rewrite the generated part of docs/saturation-study.md."""
    tic = time.perf_counter()
    jobs = _jobs()
    for job in jobs:
        job["values_dt"] = job["values"]["dt"]
    results = _run_all(jobs, lambda i, n: print(f"{i}/{n} runs", flush=True) if i % 20 == 0 or i == n else None)
    grid = {
        (r["td"], r["scale"], r["psi"], r["dt"], r["controller"], r["Lambda"]): r
        for r in results
        if r["part"] == "grid"
    }
    literal = {r["td"]: r for r in results if r["part"] == "literal" and r["controller"] == "literal"}
    proposed = {r["td"]: r for r in results if r["part"] == "literal" and r["controller"] == "proposed"}
    shown = proposed[LITERAL_SHOWN]
    FIGURES.mkdir(parents=True, exist_ok=True)
    fig_literal = _figure_literal(literal[LITERAL_SHOWN], shown)
    fig_grid = _figure_grid(grid)
    main_run = grid[(*SHOWN, BASE_DT, "proposed", None)]
    fig_eta = _figure_eta(main_run)
    fig_theta = _figure_theta(main_run, grid[(*SHOWN, BASE_DT, "slotine-li", None)])
    fig_lemma = _figure_lemma(main_run)
    fig_recovery = _figure_recovery(grid)
    wall = time.perf_counter() - tic
    lines = [
        BEGIN,
        "",
        f"Generated by `python docs/make_saturation_study.py` ({len(results)} runs, {WORKERS} workers, "
        f"{wall:.0f} s) with {versions()}.",
        "",
    ]
    lines += _section_literal(literal, proposed, fig_literal)
    grid_lines, stats = _section_grid(grid, fig_grid)
    lines += grid_lines
    lines += _section_eta(grid, (fig_eta, fig_theta))
    lines += _section_lemma(grid, proposed, fig_lemma)
    lines += _section_recovery(grid, stats, fig_recovery)
    arms = {
        (r["scenario"], r["td"], r["bound"], r["payload"], r["controller"]): r for r in results if r["part"] == "arms"
    }
    lines += _section_arms(arms)
    wide = {
        (r["td"], r["scale"], r["psi"], r["qf"], r["controller"], r["Lambda"]): r
        for r in results
        if r["part"] == "wide"
    }
    lines += _section_wide(wide)
    lines.append(END)
    text = PAGE.read_text(encoding="utf-8") if PAGE.exists() else f"# Saturation study\n\n{BEGIN}\n{END}\n"
    head, _, rest = text.partition(BEGIN)
    _, _, tail = rest.partition(END)
    PAGE.write_text(head + "\n".join(lines) + tail, encoding="utf-8")
    print(f"wrote {PAGE} and {len(list(FIGURES.glob('*.png')))} figures in {wall:.0f} s")


if __name__ == "__main__":
    main()
