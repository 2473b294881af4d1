"""What each run of the saturation study measures beyond its metrics; runs in the sweep's workers.

The sweeps name :func:`measure_elbow` (parts 1–5), :func:`measure_wide` (part 7) and
:func:`measure_arm` (part 6) as their ``analysis``; each gets the job's scenario and its run,
builds a fresh controller for the replays and returns plain values (:mod:`elbowsat.sweep.analysis`).
"""

from __future__ import annotations

import inspect
import math
from typing import Any

import numpy as np
import pinocchio as pin

from elbowsat.controllers.adaptive.model_reference import lemma1_gain
from elbowsat.controllers.adaptive.sliding import sliding_errors
from elbowsat.models.actuators import saturate
from elbowsat.sim import Scenario, Setup
from elbowsat.sim.result import SimulationResult
from studies.saturation.config import ETA_WINDOW, P_EARLY, P_FLOOR, P_LATE


def _hold_ratio(scenario: Scenario, setup: Setup) -> float:
    """max_i |G_i(q_f)| / (ψ_i ū_i) on the true plant (payload included): below 1 the final pose can be held."""
    model = setup.plant.model
    q_f = np.asarray(scenario.data["trajectory"]["qf"], dtype=float)
    gravity = pin.computeGeneralizedGravity(model, model.createData(), q_f)
    return float(np.max(np.abs(gravity) / (setup.plant.input_scaling * setup.plant.torque_limit)))


# --------------------------------------------------------------------------------------------
# Measurements on one run (in the worker)


def norms(x: np.ndarray) -> np.ndarray:
    """Row-wise Euclidean norms."""
    return np.linalg.norm(x, axis=1) if x.size else np.zeros(0)


def at_bound(series: dict[str, np.ndarray], limit: np.ndarray) -> np.ndarray:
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
    Phi, delta = series["Phi"], norms(series["delta"])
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
    sat = at_bound(series, limit)
    gains: list[float] = []
    gain_times: list[float] = []
    fixed, clipped, at_bar = 0.0, 0, 0
    for k in np.flatnonzero(sat | norms(eta).astype(bool)):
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
    sup_before = np.concatenate([[0.0], np.maximum.accumulate(norms(delta))[:-1]])
    eta_norm = norms(eta)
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
        r_norm = norms(series["r"])
        during = sat
        out["max_r_sat"] = float(r_norm[during].max())
        out["max_eta_sat"] = float(eta_norm[during].max())
        out["max_z_sat"] = float(norms(series["r"] - eta)[during].max())
        out["max_z_after"] = float(norms(series["r"] - eta)[window].max())
    return out


def _summary(series: dict[str, np.ndarray], limit: np.ndarray, Lambda: np.ndarray | None) -> dict[str, Any]:
    """Timing of the saturation, the recovery of p after the release, and its share of the RMS."""
    t = series["t"]
    sat = at_bound(series, limit)
    p = norms(series["p"])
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
                ratio = norms(series["r"])[window] / (float(np.min(Lambda)) * p[window])
                out[f"r_over_Lambda_p_{name}"] = float(np.median(ratio))
    if Lambda is not None:
        out["Lambda"] = float(np.min(Lambda))
    return out


def _common(scenario: Scenario, result: SimulationResult) -> tuple[dict[str, Any], Setup]:
    """The measurements of every run, and a fresh setup (controller and plant) for the replays."""
    setup = scenario.build()
    series = result.arrays()
    limit = result.torque_limit
    u_max = np.abs(result.u).max(axis=0) / limit if result.steps else np.zeros_like(limit)
    out: dict[str, Any] = {
        "u_ratio_max": float(u_max.max()),
        "theta_true": None if result.info.theta_true is None else result.info.theta_true.tolist(),
        "names": (result.info.controller_settings or {}).get("parameter_names"),
        "summary": _summary(series, limit, getattr(setup.controller, "Lambda", None)),
    }
    theta = result.theta_hat
    if out["theta_true"] is not None and theta.size and not result.diverged:
        truth = np.asarray(out["theta_true"])
        err = norms(theta - truth) / np.linalg.norm(truth)
        out["theta_error_max"], out["theta_error_final"] = float(err.max()), float(err[-1])
        out["theta_drift_max"] = float(norms(theta - theta[0]).max())
    return out, setup


def measure_wide(scenario: Scenario, result: SimulationResult) -> dict[str, Any]:
    """Part 7: the measurements of every run."""
    return _common(scenario, result)[0]


def measure_elbow(scenario: Scenario, result: SimulationResult) -> dict[str, Any]:
    """Parts 1–5: every run's, plus ``literal``'s loop gain and ``proposed``'s loop, ζ̂ and Lemma 1."""
    out, setup = _common(scenario, result)
    if scenario.controller == "literal":
        with np.errstate(over="ignore", invalid="ignore"):  # the diverging tail overflows
            out["literal"] = _literal_gains(setup.controller, result.arrays())
    if scenario.controller == "proposed" and not result.diverged:
        out["proposed"] = _proposed_analysis(setup.controller, result.arrays(), result.torque_limit)
    return out


def measure_arm(scenario: Scenario, result: SimulationResult) -> dict[str, Any]:
    """Part 6: every run's, plus whether the final pose can be held and whether the run stayed finite."""
    out, setup = _common(scenario, result)
    if scenario.controller == "proposed" and not result.diverged:
        out["proposed"] = _proposed_analysis(setup.controller, result.arrays(), result.torque_limit)
    out["hold_ratio"] = _hold_ratio(scenario, setup)
    out["finite"] = bool(all(np.isfinite(getattr(result, k)).all() for k in ("q", "v", "u", "eta", "theta_hat")))
    return out
