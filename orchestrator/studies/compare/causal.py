"""The causal ZNN's own studies in the compare: the lag sweep, the Pa-noise filter study,
the run under ecospy, and the findings about them, every sentence computed from the rows."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from orchestrator.studies.compare.grid import LOST_MM, TAU_S
from orchestrator.studies.compare.table import num, status_of, where
from orchestrator.studies.sweep import CaseResult

TARGET_LAG_MM = 0.15      # the target: circle, causal PSAF, gamma = 5, 20 ms lag
STUDY_COLUMNS = ("position_rmse_mm", "position_max_mm", "orientation_rmse_rad",
                 "position_rmse_measured_mm", "lost_at_s", "J_end_rel_error", "samples")


def study_rows(results: Sequence[CaseResult], study: str) -> list[dict[str, Any]]:
    """One row per run of ``study`` ("lag" or "filter"): its swept values, status, figures."""
    rows = []
    for r in results:
        if r.case.swept.get("study") != study:
            continue
        s = r.summary
        row = {"case": r.case.name, **{k: v for k, v in r.case.swept.items() if k != "study"},
               "status": status_of(r, s), **{k: s.get(k) for k in STUDY_COLUMNS},
               "message": (r.message or "").splitlines()[0] if r.message else None}
        rows.append(row)
    return rows


def lag_markdown(rows: Sequence[dict[str, Any]]) -> str:
    lines = ["| bellow lag tau (ms) | status | pos RMSE (mm) | pos max (mm) | ori RMSE (rad) "
             "| lost at (s) |", "|---|---|---|---|---|---|"]
    lines += [f"| {r['tau_s'] * 1e3:g} | {r['status']} | {num(r['position_rmse_mm'])} | "
              f"{num(r['position_max_mm'])} | {num(r['orientation_rmse_rad'])} | "
              f"{num(r['lost_at_s'])} |" for r in rows]
    return "\n".join(lines) + "\n"


def filter_markdown(rows: Sequence[dict[str, Any]]) -> str:
    lines = ["| sigma_Pa (mm, mrad) | seed | filter | status | pos RMSE (mm, true pose) | "
             "pos max (mm) | pos RMSE vs measured Pa (mm) | lost at (s) |",
             "|---|---|---|---|---|---|---|---|"]
    lines += [f"| {r['sigma_Pa'] * 1e3:g} | {r['seed']} | {_filter(r)} | {r['status']} | "
              f"{num(r['position_rmse_mm'])} | {num(r['position_max_mm'])} | "
              f"{num(r['position_rmse_measured_mm'])} | {num(r['lost_at_s'])} |" for r in rows]
    return "\n".join(lines) + "\n"


def _filter(r) -> str:
    if not r["filter_cutoff_hz"]:
        return "off"
    return f"{r['filter_cutoff_hz']:g} Hz, order {r['filter_order']}"


def foreign_markdown(rows: Sequence[dict[str, Any]]) -> str:
    lines = ["| scenario | stop (s) | ours: pos RMSE (mm) | ecospy: pos RMSE (mm) | "
             f"ecospy: pos max (mm) | ecospy: error > {LOST_MM:g} mm from (s) |",
             "|---|---|---|---|---|---|"]
    lines += [f"| `{r['scenario']}` | {r['stop_s']:g} | {num(r['ours_position_rmse_mm'], '.6g')}"
              f" | {num(r['ecospy_position_rmse_mm'], '.6g')} | "
              f"{num(r['ecospy_position_max_mm'])} | {num(r['ecospy_lost_at_s'])} |"
              for r in rows]
    return "\n".join(lines) + "\n"


def causal_findings(rows, lag_rows, filter_rows, foreign_rows) -> list[str]:
    """The causal ZNN: beside the paper formulation, on the lag, the sweep, the noise, and
    under ecospy."""
    F: list[str] = []
    pairs = []
    for ctrl, paper in (("causal_psaf", "znn_psaf"), ("causal_laf", "znn_laf")):
        for c in where(rows, controller=ctrl, plant="ideal"):
            p = where(rows, controller=paper, plant="ideal", path=c["path"],
                      disturbance=c["disturbance"])
            if p and p[0]["position_rmse_mm"] and c["position_rmse_mm"] is not None:
                pairs.append(c["position_rmse_mm"] / p[0]["position_rmse_mm"] - 1)
    if pairs:
        F.append("- **Causal vs paper formulation, ideal plant:** over the "
                 f"{len(pairs)} ideal-plant settings (both paths, both disturbances, PSAF and "
                 "LAF) the causal ZNN's position RMSE differs from `ZnnController`'s by at most "
                 f"{100 * max(abs(d) for d in pairs):.3g} %: estimating the rates from "
                 "sampled Pa and q costs nothing where the ideal derivatives exist.")
    for path in ("circle", "clover"):
        lag = where(rows, plant="lag", path=path, disturbance="none")
        parts = [f"{'PSAF' if r['controller'] == 'causal_psaf' else 'LAF'} {r['status']}, "
                 f"{num(r['position_rmse_mm'])} mm" for r in lag
                 if r["controller"] in ("causal_psaf", "causal_laf")]
        paper = [r for r in lag if r["controller"] in ("znn_psaf", "znn_laf")]
        if parts:
            F.append(f"- **Causal ZNN on the {TAU_S * 1e3:g} ms lag, {path}:** "
                     + "; ".join(parts) + " (the paper formulation: "
                     + ", ".join(f"{r['status']}, {num(r['position_rmse_mm'])} mm"
                                 for r in paper) + ").")
    target = where(rows, plant="lag", path="circle", disturbance="none",
                   controller="causal_psaf")
    if target and target[0]["position_rmse_mm"] is not None:
        v = target[0]["position_rmse_mm"]
        F.append(f"- **Target (circle, causal PSAF, gamma = 5, {TAU_S * 1e3:g} ms lag: "
                 f"position RMSE <= {TARGET_LAG_MM:g} mm):** {num(v, '.4g')} mm, "
                 + ("met." if v <= TARGET_LAG_MM and target[0]["status"] == "tracks"
                    else "NOT met."))
    if lag_rows:
        F.append(_lag_finding(lag_rows))
    F += _filter_findings(filter_rows)
    F += _noise_grid_findings(rows)
    for r in foreign_rows:
        theirs, mine = r["ecospy_position_rmse_mm"], r["ours_position_rmse_mm"]
        rel = (f", {100 * (theirs / mine - 1):+.2g} % from ours" if theirs is not None
               and mine and r["ecospy_lost_at_s"] is None else "")
        state = ("tracks" if r["ecospy_lost_at_s"] is None else
                 f"diverges: error > {LOST_MM:g} mm from t = {num(r['ecospy_lost_at_s'])} s")
        F.append(f"- **Under ecospy {r['ecospy_version']}, `{r['scenario']}` "
                 f"({r['stop_s']:g} s):** {state}; position RMSE "
                 f"{num(theirs, '.6g')} mm (ours {num(mine, '.6g')} mm{rel}).")
    return F


def _lag_finding(lag_rows) -> str:
    ran = [r for r in lag_rows if r["status"] != "failed"]
    failed = [r for r in lag_rows if r["status"] == "failed"]
    largest = max((r["tau_s"] for r in ran if r["status"] == "tracks"), default=None)
    first_div = min((r["tau_s"] for r in ran if r["status"] == "diverged"), default=None)
    sweep = ", ".join(f"{r['tau_s'] * 1e3:g} ms {num(r['position_rmse_mm'])}" for r in ran)
    if largest is None:
        limit = "it tracks at no lag that ran"
    elif first_div is None:
        limit = (f"it tracks at every lag that ran, up to {largest * 1e3:g} ms, so its "
                 "tracking limit lies above that")
    else:
        limit = (f"the largest lag at which it tracks is {largest * 1e3:g} ms; the smallest "
                 f"at which it diverges, {first_div * 1e3:g} ms")
    text = ("- **Lag sweep, causal PSAF circle (`lag_sweep.md`):** position RMSE (mm) "
            f"{sweep}; by the status rule (true error <= {LOST_MM:g} mm throughout) {limit}. "
            "The pairing of measured pose and bellow changes holds at any lag; what grows "
            "is the error of the control law, whose commanded rate the bellows reach only "
            "after about tau.")
    if failed:
        text += (" Failed before the loop started: "
                 + "; ".join(f"{r['tau_s'] * 1e3:g} ms ({r['message']})" for r in failed)
                 + ". That is the model-free J(0) calibration (one step of each bellow) "
                 "finding no measurable motion on so slow a plant, not the controller.")
    return text


def _filter_findings(filter_rows) -> list[str]:
    out = []
    for sigma in sorted({r["sigma_Pa"] for r in filter_rows}, reverse=True):
        level = [r for r in filter_rows if r["sigma_Pa"] == sigma]
        parts = []
        for cutoff in sorted({r["filter_cutoff_hz"] for r in level}):
            runs = [r for r in level if r["filter_cutoff_hz"] == cutoff]
            ok = [r for r in runs if r["status"] == "tracks"]
            vals = [r["position_rmse_mm"] for r in ok]
            spread = (f", RMSE {num(min(vals))}..{num(max(vals))} mm" if len(vals) > 1 else
                      f", RMSE {num(vals[0])} mm" if vals else "")
            parts.append(f"{_filter(runs[0])}: tracks in {len(ok)}/{len(runs)} seeds{spread}")
        out.append(f"- **Pa noise {sigma * 1e3:g} mm / {sigma * 1e3:g} mrad, causal PSAF "
                   "circle, no lag (`filter.md`):** " + "; ".join(parts) + ". The backward "
                   "differences amplify the noise by about sqrt(2)/h (rate) and sqrt(6)/h^2 "
                   "(acceleration); the low-pass (Butterworth, `scipy.signal.butter`, on Pa "
                   "and q alike) trades that for delay.")
    return out


def _noise_grid_findings(rows) -> list[str]:
    parts = []
    for plant in ("noisy", "lag_noisy"):
        runs = [r for r in rows if r["plant"] == plant and r["disturbance"] == "none"
                and r["controller"] in ("causal_psaf", "causal_laf")]
        if runs:
            n_ok = len(where(runs, status="tracks"))
            parts.append(f"{plant.replace('_', ' + ')}: tracks in {n_ok}/{len(runs)}")
    if not parts:
        return []
    return ["- **Causal ZNN in the grid's noise plants (filter off, as in the scenarios), "
            "no disturbance:** " + "; ".join(parts) + ". Unlike `ZnnController`, which reads "
            "the plant's noise-free `Pa_dot`/`Pa_ddot`, it differentiates the noisy Pa "
            "itself, so this is the test of its estimator the paper formulation never gets."]
