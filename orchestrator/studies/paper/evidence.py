"""Why our numbers differ from the published ones: checks computed from the runs.

- ``first_order``: with an exact Jacobian, Eq. 28 makes the error obey
  ``e_dot = -gamma F(e) - zeta``; near e = 0 that is linear with rate ``k = gamma F'(0)``.
  From |e(0)| and the noise parameters alone it predicts the RMSE (initial decay, plus the
  noise response); ours matching it says the RMSE is set by e(0) and the noise.
- ``step_change``: how much the h = 0.5 ms runs differ from the h = 1 ms runs.
- ``gamma_slope``: the log-log slope of RMSE against gamma (e(0)-dominated: -1/2).
- ``ablation``: Table 2 with J fixed at J(0) against the Eq. 26 update.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from components import REGISTRY
from components.znn.activation import activation
from orchestrator.studies.paper.cases import (
    ACTIVATIONS,
    GAMMAS,
    NOISE_OVERRIDES,
    PAPER_TABLE2,
    case_name,
    circle_runs,
)
from orchestrator.studies.paper.tables import ours
from orchestrator.studies.sweep import CaseResult


def noise_parameters(noise: str) -> dict[str, Any]:
    """The Disturbance parameters of a noise case: its defaults with our overrides."""
    disturbance = REGISTRY["Disturbance"]
    params = {p.name: p.start for p in disturbance.ports if p.kind.name == "PARAMETER"}
    params.update({k.partition(".")[2]: v for k, v in NOISE_OVERRIDES[noise].items()})
    return params


def controller_default(name: str):
    return REGISTRY["ZnnController"].port(name).start


def linear_rate(act: str, gamma: float) -> float:
    """k = gamma F'(0) (1/s), F'(0) from the activation code itself (1 for LAF)."""
    x = 1e-9
    slope = float(activation(act, np.array([x]), controller_default("p"),
                             controller_default("xi"))[0]) / x
    return gamma * slope


def predicted_rmse(act: str, gamma: float, noise: str, e0_mm: float, t_end: float) -> float:
    """First-order prediction of the position RMSE (mm) over [0, t_end] s."""
    k = linear_rate(act, gamma)
    ms = e0_mm**2 * (1 - math.exp(-2 * k * t_end)) / (2 * k * t_end)  # initial decay
    p = noise_parameters(noise)
    gain = float(np.linalg.norm(np.asarray(p["mask"][:3]))) * p["amplitude"] * 1e3  # mm/s
    if p["kind"] == "sinusoidal":
        omega = 2 * math.pi * p["frequency"]
        ms += gain**2 / (2 * (k**2 + omega**2))
    elif p["kind"] == "abrupt":
        on = max(0.0, min(p["onset"] + p["duration"], t_end) - p["onset"])
        # a step held for `on` seconds then released: integral of e^2 is about (on - 1/k) e_ss^2
        ms += (gain / k) ** 2 * max(0.0, on - 1 / k) / t_end
    return math.sqrt(ms)


def first_order(runs: Mapping[str, CaseResult]) -> list[dict[str, Any]]:
    rows = []
    for act, gamma, noise in circle_runs():
        run = runs.get(case_name("main", "circle", act, gamma, noise))
        if run is None or not run.ok:
            continue
        s = run.summary
        pred = predicted_rmse(act, gamma, noise, s["position_e0_mm"], s["t_end_s"])
        rows.append({"activation": act, "gamma": gamma, "noise": noise,
                     "ours": s["position_rmse_mm"], "predicted": pred,
                     "ratio": s["position_rmse_mm"] / pred,
                     "share_transient": s["position_ms_share_transient"],
                     "after_transient": s.get("position_rmse_after_transient_mm")})
    return rows


def step_change(runs: Mapping[str, CaseResult]) -> float | None:
    """Largest |RMSE(h = 0.5 ms) / RMSE(h = 1 ms) - 1| over the Table 2-3 runs."""
    changes = []
    for act, gamma, noise in circle_runs():
        for metric in ("position_rmse_mm", "orientation_rmse_rad"):
            coarse = ours(runs, case_name("main", "circle", act, gamma, noise), metric)
            fine = ours(runs, case_name("h0.5ms", "circle", act, gamma, noise), metric)
            if coarse and fine:
                changes.append(abs(fine / coarse - 1))
    return max(changes) if changes else None


def gamma_slope(values) -> float | None:
    """Least-squares slope of log(RMSE) against log(gamma)."""
    if any(v is None or v <= 0 for v in values):
        return None
    return float(np.polyfit(np.log(GAMMAS), np.log(values), 1)[0])


def gamma_slopes(runs: Mapping[str, CaseResult]) -> list[dict[str, Any]]:
    def over_gamma(variant, act):
        return [ours(runs, case_name(variant, "circle", act, g, "none"), "position_rmse_mm")
                for g in GAMMAS]

    rows = []
    for act in ACTIVATIONS:
        paper = PAPER_TABLE2[("position_rmse_mm", act)]
        rows.append({"activation": act, "ours": gamma_slope(over_gamma("main", act)),
                     "fixedJ": gamma_slope(over_gamma("fixedJ", act)), "paper": gamma_slope(paper),
                     "paper_gamma_3_to_10": gamma_slope_sub(paper[1:], GAMMAS[1:])})
    return rows


def distance_to_paper(runs: Mapping[str, CaseResult], variant: str) -> float | None:
    """Geometric mean of max(ours/paper, paper/ours) over the Table 2 cells (1 = equal)."""
    from orchestrator.studies.paper.tables import TABLE2, table_rows

    ratios = [r["ratio"] for r in table_rows(TABLE2, runs, variant)]
    if not ratios or any(r is None or r <= 0 for r in ratios):
        return None
    return float(np.exp(np.mean(np.abs(np.log(ratios)))))


def gamma_slope_sub(values, gammas) -> float:
    return float(np.polyfit(np.log(gammas), np.log(values), 1)[0])


def ablation(runs: Mapping[str, CaseResult]) -> list[dict[str, Any]]:
    rows = []
    for act in ACTIVATIONS:
        for gamma in GAMMAS:
            row = {"activation": act, "gamma": gamma}
            for variant in ("main", "fixedJ"):
                name = case_name(variant, "circle", act, gamma, "none")
                row[f"{variant}_rmse_mm"] = ours(runs, name, "position_rmse_mm")
                row[f"{variant}_after_transient_mm"] = ours(
                    runs, name, "position_rmse_after_transient_mm")
            rows.append(row)
    return rows


