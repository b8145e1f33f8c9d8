"""The findings of the compare README: each one a sentence computed from the rows,
with the first-order predictions it is checked against."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from orchestrator.cosim.scenario import SCENARIO_DIR
from orchestrator.studies.compare.grid import CONTROLLERS, LOST_MM, PATHS, PLANTS, SIGMA_PA, TAU_S
from orchestrator.studies.compare.table import label, names, num, where

TIE = 1.01                # RMSEs within 1 % count as a tie in the discussion
PSAF = ("znn_psaf", "causal_psaf", "kalman_psaf")  # the controllers with the PSAF activation


def one_step_move_ratio(tau: float = TAU_S, h: float = 1e-3, delta: float = 1e-4) -> float:
    """Measured / commanded bellow change over one step of ``h`` on the lagged plant: what
    a J(0) calibration that divides by the commanded change underestimates J by."""
    from components import PneumaticCabinRobot
    from orchestrator.cosim.units import InProcessUnit

    unit = InProcessUnit("plant", PneumaticCabinRobot)
    unit.setup(0.0, {"tau": tau})
    q_vr, qdot_vr = unit.vrs(unit.port_names("q")), unit.vrs(unit.port_names("qdot"))
    q0 = unit.get_real(q_vr)[0]
    rate = np.zeros(6)
    rate[0] = delta / h
    unit.set_real(qdot_vr, rate)
    unit.do_step(0.0, h)
    return float((unit.get_real(q_vr)[0] - q0) / delta)


def findings(rows) -> list[str]:
    F: list[str] = []
    nodist = where(rows, disturbance="none")

    def position_rmse(r):
        return r["position_rmse_mm"]

    # ideal plant
    for path in PATHS:
        ideal = where(nodist, plant="ideal", path=path)
        tracks = sorted(where(ideal, status="tracks"), key=position_rmse)
        if not tracks:
            F.append(f"- **Ideal plant, {path}:** no controller tracks.")
            continue
        spread = ", ".join(f"{label(r)} {num(position_rmse(r))}" for r in tracks)
        F.append(f"- **Ideal plant, {path}, no disturbance:** "
                 f"{len(tracks)}/{len(ideal)} controllers track; position RMSE (mm): {spread}. "
                 f"Best: {label(tracks[0])}.")
    F += _initial_offset_finding(nodist)
    # lag
    for path in PATHS:
        lag = where(nodist, plant="lag", path=path)
        div = where(lag, status="diverged") + where(lag, status="failed")
        ok = sorted(where(lag, status="tracks"), key=position_rmse)
        onset = ", ".join(f"{label(r)} at {num(r['lost_at_s'])} s" for r in div
                          if r["lost_at_s"] is not None)
        F.append(f"- **{TAU_S * 1e3:g} ms bellow lag, {path}:** diverged or failed: "
                 f"{names(div)}" + (f" (error > {LOST_MM:g} mm first {onset})" if onset
                                     else "")
                 + f"; tracks: {names(ok)}"
                 + (" (" + ", ".join(f"{label(r)} {num(position_rmse(r))} mm" for r in ok) + ")"
                    if ok else "") + ".")
    lag_all = where(rows, plant="lag")
    measured = [r for r in lag_all if r["controller"] == "broyden_measured"]
    command = [r for r in lag_all if r["controller"] == "broyden"]
    if measured and command:
        F.append(f"- **Broyden on the lag, command vs measured dq:** `dq_source = command` "
                 f"tracks in {len(where(command, status='tracks'))}/{len(command)} lag runs, "
                 f"`dq_source = measured` in {len(where(measured, status='tracks'))}/"
                 f"{len(measured)}. The secant pairs dPa with dq; on a lagged plant the "
                 "commanded change is not the change the bellows made.")
    # J(0)
    ratio = one_step_move_ratio()
    j0 = {}
    for plant in PLANTS:
        vals = [r["J0_rel_error"] for r in where(rows, plant=plant)
                if r["controller"] in ("znn_psaf", "znn_laf", "causal_psaf", "causal_laf",
                                       "broyden", "broyden_measured")
                and r["J0_rel_error"] is not None]
        if vals:
            j0[plant] = max(vals)
    if j0:
        F.append("- **J(0) calibration:** largest relative error of the calibrated J(0) "
                 "against the model Jacobian at q(0): "
                 + ", ".join(f"{PLANTS[p][0]} {num(v, '.2g')}" for p, v in j0.items())
                 + f". On the {TAU_S * 1e3:g} ms lag a one-step command of delta moves the "
                 f"bellow by {ratio:.3g} delta (measured on the plant component), so a "
                 "calibration that divides by the commanded delta (the one before commit "
                 f"4856e3d) would underestimate J by a factor of about {1 / ratio:.0f}; the "
                 "current calibration divides by the measured q change.")
        znn_lag = [r for r in lag_all if r["controller"].startswith("znn")]
        if znn_lag and all(r["status"] != "tracks" for r in znn_lag) and \
                j0.get("lag", 1.0) < 0.05:
            ends = [r["J_end_rel_error"] for r in znn_lag if r["J_end_rel_error"] is not None]
            F.append("- **The ZNN diverges on the lag with an accurate J(0)** (error above): "
                     "the divergence is not the calibration. Its Jacobian estimate ends "
                     f"{num(min(ends), '.2g')}..{num(max(ends), '.2g')} (relative) away "
                     "from the model Jacobian. Eq. 26 pairs the measured Pa_dot (the actual "
                     "bellow rate) with the commanded qdot, which a lag makes unequal, the "
                     "same mismatch as Broyden's `dq_source = command`. The causal ZNN "
                     "(below) pairs the measured pose change with the measured bellow change."
                     if ends else "")
    # noise
    for path in PATHS:
        noisy = where(nodist, plant="noisy", path=path)
        parts = []
        for r in noisy:
            ideal = where(nodist, plant="ideal", path=path, controller=r["controller"])
            if ideal and ideal[0]["position_rmse_mm"] and r["position_rmse_mm"] is not None:
                parts.append(f"{label(r)} {r['status']}, "
                             f"{r['position_rmse_mm'] / ideal[0]['position_rmse_mm']:.3g}x")
        if parts:
            F.append(f"- **Pa sensor noise, {path}:** true-pose RMSE relative to the ideal "
                     "plant: " + "; ".join(parts) + ".")
    F += _noise_finding(rows)
    # disturbance
    for path in PATHS:
        parts = []
        for ctrl in CONTROLLERS:
            a = where(rows, path=path, plant="ideal", controller=ctrl, disturbance="none")
            b = where(rows, path=path, plant="ideal", controller=ctrl,
                       disturbance="sinusoidal")
            if a and b and a[0]["position_rmse_mm"] and b[0]["position_rmse_mm"] is not None:
                parts.append(f"{CONTROLLERS[ctrl][0]} {num(a[0]['position_rmse_mm'])} -> "
                             f"{num(b[0]['position_rmse_mm'])} mm")
        if parts:
            F.append(f"- **Sinusoidal disturbance, ideal plant, {path}:** " + "; ".join(parts)
                     + ".")
    F += _disturbance_prediction(rows)
    for name, psaf_key, laf_key in (("ZNN", "znn_psaf", "znn_laf"),
                                    ("causal ZNN", "causal_psaf", "causal_laf")):
        psaf = where(rows, controller=psaf_key, status="tracks")
        pairs = [(p, where(rows, controller=laf_key, path=p["path"], plant=p["plant"],
                            disturbance=p["disturbance"])) for p in psaf]
        pairs = [(p, q[0]) for p, q in pairs if q and q[0]["status"] == "tracks"]
        if pairs:
            wins = sum(p["position_rmse_mm"] < q["position_rmse_mm"] for p, q in pairs)
            F.append(f"- **PSAF vs LAF, {name}:** PSAF has the lower position RMSE in {wins} "
                     f"of {len(pairs)} settings where both track.")
    mb = where(rows, controller="model_based")
    free = [r for r in rows if r["controller"] != "model_based"]
    better = 0
    total = 0
    for r in mb:
        others = where(free, path=r["path"], plant=r["plant"], disturbance=r["disturbance"],
                        status="tracks")
        if r["status"] == "tracks" and others:
            total += 1
            better += all(r["position_rmse_mm"] <= TIE * o["position_rmse_mm"] for o in others)
    if total:
        F.append(f"- **Known model vs model-free:** the model-based controller tracks in "
                 f"{len(where(mb, status='tracks'))}/{len(mb)} settings and has the lowest "
                 f"RMSE of all tracking controllers (ties within {100 * (TIE - 1):g} % "
                 f"counted) in {better} of {total} settings where it and at least one "
                 "model-free controller track.")
    return [f for f in F if f]


def _scenario_controller_params() -> dict[str, Any]:
    import tomllib

    doc = tomllib.loads((SCENARIO_DIR / f"{PATHS['circle']}.toml").read_text())
    return doc["components"]["controller"]["parameters"]


def _initial_offset_finding(nodist) -> list[str]:
    """On the ideal plant with an exact Jacobian the error obeys e_dot = -gamma F(e): from
    the offset |e(0)| between FK(q(0)) and Pd(0) the RMSE follows with no path dependence."""
    ideal = [r for r in nodist if r["plant"] == "ideal" and r["status"] == "tracks"
             and r["position_e0_mm"] and r["samples"]]
    if not ideal:
        return []
    params = _scenario_controller_params()
    gamma, xi = float(params["gamma"]), float(params["xi"])
    slope = {"psaf": xi / 2 / math.tanh(xi / 2), "linear": 1.0}

    def predicted(r, k):
        t = np.linspace(0.0, r["t_end_s"], r["samples"])
        # the closed-form decay |e(0)| exp(-gamma F'(0) t) sampled at the run's ticks
        mean_square = np.mean(np.exp(-2 * gamma * slope[k] * t))
        return r["position_e0_mm"] * math.sqrt(mean_square)

    parts: dict[str, tuple[float, list[float]]] = {}
    worst = 0.0
    for r in ideal:
        k = "psaf" if r["controller"] in PSAF else "linear"
        pred = predicted(r, k)
        worst = max(worst, abs(r["position_rmse_mm"] / pred - 1))
        parts.setdefault(label(r), (pred, []))[1].append(r["position_rmse_mm"])
    e0 = sorted({round(r["position_e0_mm"], 2) for r in ideal})
    text = ("- **Ideal plant, no disturbance: the RMSE is the decay of the initial offset.** "
            f"FK(q(0)) starts |e(0)| = {', '.join(f'{v:g}' for v in e0)} mm from Pd(0). With "
            "an exact Jacobian the error obeys e_dot = -gamma F(e), so the RMSE over the run "
            "is |e(0)| sqrt(mean exp(-2 gamma F'(0) t)), whatever the path: "
            f"F'(0) = 1 for LAF and the linear laws, (xi/2) coth(xi/2) = {slope['psaf']:.3g} "
            f"for PSAF at xi = {xi:g} (gamma = {gamma:g}). Predicted vs measured on "
            f"{' and '.join(sorted({r['path'] for r in ideal}))} (mm): "
            + "; ".join(f"{lab} {pred:.3g} vs " + ", ".join(f"{g:.3g}" for g in got)
                        for lab, (pred, got) in parts.items())
            + f" (largest deviation {100 * worst:.1f} %).")
    if worst < 0.05:
        text += (" So on the ideal plant the ranking measures the slope of the activation "
                 "at 0 (PSAF's higher effective gain), not the Jacobian estimate: every "
                 "controller's J is good enough to behave like the exact one.")
    return [text]


def _disturbance_prediction(rows) -> list[str]:
    """Steady state of e_dot = -gamma F'(0) e - zeta for zeta = A sin(w t) mask."""
    from components import Disturbance

    dist = {p.name: p.start for p in Disturbance.ports}
    amp, w = float(dist["amplitude"]), 2 * math.pi * float(dist["frequency"])
    n = float(np.sum(np.asarray(dist["mask"], float)[:3] ** 2))
    params = _scenario_controller_params()
    gamma, xi = float(params["gamma"]), float(params["xi"])
    runs = [r for r in rows if r["plant"] == "ideal" and r["disturbance"] == "sinusoidal"
            and r["status"] == "tracks" and r["t_end_s"] and r["t_end_s"] >= 10.0]
    if not runs:
        return []
    out, worst = [], 0.0
    for name, k in (("LAF and the linear laws", 1.0), ("PSAF", xi / 2 / math.tanh(xi / 2))):
        pred = 1e3 * amp * math.sqrt(n / 2) / math.hypot(gamma * k, w)
        got = [r["position_rmse_mm"] for r in runs
               if (r["controller"] in PSAF) == (name == "PSAF")]
        if got:
            worst = max(worst, *(abs(g / pred - 1) for g in got))
            out.append(f"{name} {pred:.3g} mm (measured {min(got):.3g}..{max(got):.3g})")
    head = ("The disturbance error matches the same first-order error dynamics"
            if worst < 0.05 else "The disturbance error does NOT match first-order error "
            f"dynamics (largest deviation {100 * worst:.0f} %)")
    return [f"- **{head}:** zeta = A sin(w t) on "
            f"the {n:g} position rows (A = {amp:g} m/s, w = {w:.3g} rad/s) leaves a steady "
            "error of amplitude A / sqrt((gamma F'(0))^2 + w^2) per row, an RMSE of "
            + "; ".join(out) + ". The orientation rows get no disturbance (mask)."]


def _noise_finding(rows) -> list[str]:
    """Which controllers differentiate the noisy measured Pa (Broyden's secant, the causal
    ZNN's backward differences) and which do not (ZnnController reads the plant's
    noise-free Pa_dot/Pa_ddot, the model-based law uses q)."""
    noisy = [r for r in rows if r["plant"] == "noisy"]
    differencing = [r for r in noisy if r["controller"].startswith(("broyden", "causal"))]
    kalman = [r for r in noisy if r["controller"] == "kalman_psaf"]
    others = [r for r in noisy if r not in differencing and r not in kalman]
    if not differencing or not others:
        return []
    broke = sorted({label(r) for r in differencing if r["status"] != "tracks"})
    held = sorted({label(r) for r in differencing if r["status"] == "tracks"}
                  - set(broke))
    clean = all(r["status"] == "tracks" for r in others)
    text = ("- **Which controllers the Pa noise reaches:** Broyden's secant and the causal "
            "ZNN's backward differences are built from the measured (noisy) Pa over one 1 ms "
            "step, where the bellows move about 1 um (BroydenController's README) against "
            f"sigma = {SIGMA_PA[0] * 1e3:g} mm. `ZnnController` reads the plant's "
            "Pa_dot and Pa_ddot outputs, which PneumaticCabinRobot leaves noise-free (its "
            "README), and the model-based law uses q, so the noise never reaches their "
            "Jacobian. Of the differencing controllers, diverged or failed in some noisy "
            f"run: {', '.join(broke) or 'none'}; tracked in every noisy run: "
            f"{', '.join(held) or 'none'}. The others "
            + ("track in every noisy run." if clean else "do not all track either.")
            + " BroydenController's README suggests `dq_min` (e.g. 1e-4 m) for noisy poses "
            "and the causal ZNN has a low-pass (the filter study below); both were left "
            "off in the grid.")
    if kalman:
        ok = len(where(kalman, status="tracks"))
        text += (" `KalmanZnnController` reads the noisy Pa too, but regresses its excursions "
                 "from a 0.2 s low-pass on those of q, forming no rate (its README, "
                 f"`docs/noise.md`): it tracks in {ok}/{len(kalman)} noisy runs"
                 + (f", position RMSE {num(min(r['position_rmse_mm'] for r in kalman))}.."
                    f"{num(max(r['position_rmse_mm'] for r in kalman))} mm."
                    if ok == len(kalman) else "."))
    return [text]
