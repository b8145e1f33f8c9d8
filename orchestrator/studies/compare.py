"""Controllers x plants through the co-simulation: ``znn-cosim compare``.

Every run is the paper's circle or clover scenario with plant and/or controller swapped by
changing their ``fmu = ...`` lines (issue [F]: fixed ports make plant and controller
exchangeable), plus ``--set`` overrides for the plant model, the controller variant and the
disturbance. The grid:

- controllers: ZNN PSAF, ZNN LAF (ZnnController), Broyden (BroydenController defaults,
  ``dq_source = command``), Broyden with ``dq_source = measured``, model-based
  (ModelBasedController);
- plants: ideal (CabinRobot), a 20 ms bellow lag (PneumaticCabinRobot ``tau = 0.02``),
  Pa sensor noise (PneumaticCabinRobot ``sigma_Pa = 1e-4`` m / rad, no lag);
- paths: circle, clover; gamma = 5 (the scenarios' value); disturbance: none or sinusoidal
  (Disturbance ``kind = sinusoidal`` with its defaults, the paper's 0.005 sin(5 pi t / Td)).

Output (``--out DIR``): ``compare.md`` / ``compare.csv`` / ``compare.json`` (one row per
run, failures and divergences included), ``compare.png`` (position RMSE, grouped bars,
log scale), ``README.md`` (a discussion generated from the numbers) and ``scenarios/`` (the
swapped scenario files that ran). The runs go through :func:`orchestrator.studies.sweep.run_cases`
on any ``concurrent.futures.Executor`` (default: a pool of ``--workers`` processes).

Errors are measured against the **true** pose FK(q) of the plant's bellow lengths: with
sensor noise the plant's ``Pa`` output is the noisy measurement (the RMSE against it is in
``position_rmse_measured_mm``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import time
from collections.abc import Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

import numpy as np

from components import REGISTRY
from orchestrator.cosim.scenario import FMU_DIR, SCENARIO_DIR
from orchestrator.studies.sweep import DEFAULT_WORKERS, Case, CaseResult, run_cases, write_table

LOST_MM = 10.0            # a run whose true position error ever exceeds this has diverged
QUICK_STOP_S = 0.5        # s, stop time of every run with --quick
SIGMA_PA = [1e-4] * 5     # m, m, m, rad, rad: the sensor-noise plant
TAU_S = 0.02              # s, the lagged plant
METRICS = "orchestrator.studies.compare:metrics"
TIE = 1.01                # RMSEs within 1 % count as a tie in the discussion

PATHS = {"circle": "paper_circle", "clover": "paper_clover"}
DISTURBANCES = {"none": {"noise.kind": "none"}, "sinusoidal": {"noise.kind": "sinusoidal"}}
# key: (label, FMU model name, overrides)
CONTROLLERS = {
    "znn_psaf": ("ZNN PSAF", "ZnnController", {"controller.activation": "psaf"}),
    "znn_laf": ("ZNN LAF", "ZnnController", {"controller.activation": "laf"}),
    "broyden": ("Broyden", "BroydenController", {}),
    "broyden_measured": ("Broyden (dq measured)", "BroydenController",
                         {"controller.dq_source": "measured"}),
    "model_based": ("model-based", "ModelBasedController", {}),
}
PLANTS = {
    "ideal": ("ideal", "CabinRobot", {}),
    "lag": ("lag 20 ms", "PneumaticCabinRobot", {"plant.tau": TAU_S}),
    "noisy": ("Pa noise", "PneumaticCabinRobot", {"plant.sigma_Pa": SIGMA_PA}),
}
# what the scenario files name the components
ROLE_FMU = {"plant": "CabinRobot", "controller": "ZnnController"}
COLUMNS = ("case", "path", "disturbance", "plant", "controller", "status",
           "position_rmse_mm", "orientation_rmse_rad", "position_max_mm",
           "orientation_max_rad", "position_final_mm", "position_rmse_measured_mm",
           "bellow_min_mm", "bellow_max_mm", "saturated_steps", "base_displacement_max_mm",
           "lost_at_s", "position_e0_mm", "J0_rel_error", "J_end_rel_error", "samples", "t_end_s",
           "wall_time_s", "scenario", "set", "message")


# --- the swapped scenarios ------------------------------------------------------------------
def swap_scenario(text: str, fmus: dict[str, str], fmu_prefix: str = "../fmus/") -> str:
    """The scenario ``text`` with component ``role``'s ``fmu = ...`` line pointing at
    ``fmus[role]`` (an FMU model name of ours), and every FMU path under ``fmu_prefix``.

    Parameters in the file that the new component does not declare (the ZNN-only
    ``activation``, ``p``, ``xi`` for another controller) are dropped, with a comment
    saying so; nothing else changes.
    """
    out, table = [], None
    for line in text.splitlines():
        header = re.match(r"\s*\[([^\]]+)\]", line)
        if header:
            table = header.group(1).strip()
        m = re.match(r'(\s*fmu\s*=\s*)"\.\./fmus/([^"]+)\.fmu"(.*)$', line)
        role = table.removeprefix("components.") if table else None
        if m:
            name = fmus.get(role, m.group(2)) if role else m.group(2)
            out.append(f'{m.group(1)}"{fmu_prefix}{name}.fmu"{m.group(3)}')
            continue
        if role and role.endswith(".parameters") and role.split(".")[0] in fmus:
            key = re.match(r"\s*([A-Za-z_][A-Za-z0-9_]*)\s*=", line)
            cls = REGISTRY[fmus[role.split(".")[0]]]
            if key and key.group(1) not in {p.name for p in cls.ports}:
                out.append(f"# dropped: {line.strip()}  (not a parameter of {cls.fmu_name})")
                continue
        out.append(line)
    return "\n".join(out) + "\n"


def write_scenarios(folder: Path) -> dict[tuple[str, str, str], Path]:
    """One scenario file per (path, plant FMU, controller FMU) under ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    prefix = os.path.relpath(FMU_DIR, folder).replace(os.sep, "/") + "/"
    written = {}
    for path, stem in PATHS.items():
        text = (SCENARIO_DIR / f"{stem}.toml").read_text()
        for plant_fmu in sorted({p[1] for p in PLANTS.values()}):
            for ctrl_fmu in sorted({c[1] for c in CONTROLLERS.values()}):
                swapped = swap_scenario(text, {"plant": plant_fmu, "controller": ctrl_fmu},
                                        prefix)
                target = folder / f"{path}-{plant_fmu}-{ctrl_fmu}.toml"
                target.write_text(f"# generated by znn-cosim compare from {stem}.toml: plant "
                                  f"{plant_fmu}, controller {ctrl_fmu}\n" + swapped)
                written[(path, plant_fmu, ctrl_fmu)] = target
    return written


def make_cases(out: Path, quick: bool = False, inprocess: bool = False) -> list[Case]:
    scenarios = write_scenarios(out / "scenarios")
    cases = []
    for path in PATHS:
        for dist, dist_set in DISTURBANCES.items():
            for plant, (_, plant_fmu, plant_set) in PLANTS.items():
                for ctrl, (_, ctrl_fmu, ctrl_set) in CONTROLLERS.items():
                    labels = {"path": path, "disturbance": dist, "plant": plant,
                              "controller": ctrl}
                    cases.append(Case(
                        name=f"{path}-{dist}-{plant}-{ctrl}",
                        scenario=str(scenarios[(path, plant_fmu, ctrl_fmu)]),
                        overrides={**dist_set, **plant_set, **ctrl_set}, swept=labels,
                        stop_time=QUICK_STOP_S if quick else None, inprocess=inprocess,
                        metrics=METRICS))
    return cases


# --- per-run figures (in the worker) --------------------------------------------------------
def metrics(results: dict[str, np.ndarray]) -> dict[str, Any]:
    """Errors against the true pose FK(q), divergence time and Jacobian-estimate error.

    The plant geometry is the components' default (the compare never changes it) with the
    base attitude 0 (unconnected, as in the scenarios).
    """
    from components.cabin_robot.kinematics import ArmGeometry, forward
    from orchestrator.run.metrics import error_figures, find_port, pose_error_norms, rmse

    t, q, pd = results["time"], find_port(results, "q"), find_port(results, "Pd")
    pa, jrec = find_port(results, "Pa"), find_port(results, "J")
    ok = np.isfinite(q).all(axis=1) & np.isfinite(pd).all(axis=1)
    t, q, pd, pa = t[ok], q[ok], pd[ok], pa[ok]
    if len(t) == 0:
        return {}
    geo, att = ArmGeometry(), np.zeros(3)
    true = np.array([forward(qk, att, geo).Pa for qk in q])
    ep, eo = pose_error_norms(pd - true)
    em, _ = pose_error_norms(pd - pa)
    lost = np.flatnonzero(~(ep <= LOST_MM))
    out = {"position_e0_mm": float(ep[0]), **error_figures(ep, eo),
           "position_rmse_measured_mm": rmse(em),
           "lost_at_s": float(t[lost[0]]) if len(lost) else None}
    if jrec is not None:
        jrec = jrec[ok]
        for key, k in (("J0_rel_error", 0), ("J_end_rel_error", len(t) - 1)):
            jt = forward(q[k], att, geo, jacobian=True).J
            out[key] = float(np.linalg.norm(jrec[k].reshape(5, 6) - jt) / np.linalg.norm(jt))
    return out


# --- the table ------------------------------------------------------------------------------
def status_of(result: CaseResult, s: dict[str, Any]) -> str:
    """``failed`` (the run raised or an FMU failed), ``diverged`` (the true position error
    exceeded LOST_MM at some point), else ``tracks``."""
    if not result.ok:
        return "failed"
    worst = s.get("position_max_mm")
    return "tracks" if worst is not None and worst <= LOST_MM else "diverged"


def rows_of(results: Sequence[CaseResult], out: Path) -> list[dict[str, Any]]:
    rows = []
    for r in results:
        s = r.summary
        row = {"case": r.case.name, **r.case.swept, "status": status_of(r, s)}
        for key in COLUMNS:
            if key not in row:
                row[key] = s.get(key)
        row["samples"] = s.get("samples")
        row["wall_time_s"] = round(r.wall_time_s, 3)
        row["scenario"] = os.path.relpath(r.case.scenario, out).replace(os.sep, "/")
        row["set"] = " ".join(f"{k}={_toml(v)}" for k, v in r.case.overrides.items())
        row["message"] = (r.message or "").splitlines()[0] if r.message else None
        rows.append({k: row.get(k) for k in COLUMNS})
    return rows


def _toml(v) -> str:
    if isinstance(v, list):
        return "[" + ",".join(_toml(x) for x in v) + "]"
    return f'"{v}"' if isinstance(v, str) else f"{v:g}" if isinstance(v, float) else str(v)


def _num(v, fmt=".3g") -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return format(v, fmt)


def markdown_table(rows: Sequence[dict[str, Any]]) -> str:
    head = ("| path | disturbance | plant | controller | status | pos RMSE (mm) | "
            "ori RMSE (rad) | pos max (mm) | ori max (rad) | bellows (mm) | lost at (s) | "
            "J(0) rel. err |")
    lines = [head, "|" + "---|" * 12]
    for r in rows:
        lines.append(
            f"| {r['path']} | {r['disturbance']} | {PLANTS[r['plant']][0]} | "
            f"{CONTROLLERS[r['controller']][0]} | {r['status']} | "
            f"{_num(r['position_rmse_mm'])} | {_num(r['orientation_rmse_rad'])} | "
            f"{_num(r['position_max_mm'])} | {_num(r['orientation_max_rad'])} | "
            f"{_num(r['bellow_min_mm'], '.1f')}..{_num(r['bellow_max_mm'], '.1f')} | "
            f"{_num(r['lost_at_s'])} | {_num(r['J0_rel_error'], '.2g')} |")
    return "\n".join(lines) + "\n"


# --- the plot -------------------------------------------------------------------------------
def plot(rows: Sequence[dict[str, Any]], target: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharey=True)
    ctrls, plants = list(CONTROLLERS), list(PLANTS)
    width = 0.8 / len(plants)
    colors = ("tab:blue", "tab:orange", "tab:green")
    values = [r["position_rmse_mm"] for r in rows if r["position_rmse_mm"]]
    lo = min(values) / 2 if values else 1e-3
    hi = max(values) * 4 if values else 1.0
    for ax, (path, dist) in zip(axes.flat, [(p, d) for p in PATHS for d in DISTURBANCES],
                                strict=True):
        for j, plant in enumerate(plants):
            for i, ctrl in enumerate(ctrls):
                r = next((r for r in rows if (r["path"], r["disturbance"], r["plant"],
                                              r["controller"]) == (path, dist, plant, ctrl)),
                         None)
                if r is None:
                    continue
                x = i + (j - (len(plants) - 1) / 2) * width
                v = r["position_rmse_mm"]
                ax.bar(x, v if v else lo, width, color=colors[j],
                       hatch="" if r["status"] == "tracks" else "//",
                       edgecolor="black" if r["status"] != "tracks" else colors[j],
                       label=PLANTS[plant][0] if i == 0 else None)
                if r["status"] != "tracks":
                    ax.text(x, (v if v else lo) * 1.15, "fail" if r["status"] == "failed"
                            else "div", ha="center", fontsize=6, rotation=90)
        ax.set_yscale("log")
        ax.set_ylim(lo, hi)
        ax.set_xticks(range(len(ctrls)))
        ax.set_xticklabels([CONTROLLERS[c][0].replace(" (", "\n(") for c in ctrls],
                           fontsize=7)
        ax.set_title(f"{path}, disturbance: {dist}", fontsize=9)
        ax.grid(axis="y", which="major", alpha=0.3)
    for ax in axes[:, 0]:
        ax.set_ylabel("position RMSE (mm, true pose)")
    axes[0, 0].legend(fontsize=7, title="plant", title_fontsize=7)
    fig.suptitle("Controllers x plants, gamma = 5 (hatched: diverged/failed, "
                 f"max error > {LOST_MM:g} mm)", fontsize=10)
    fig.tight_layout()
    fig.savefig(target, dpi=80)
    plt.close(fig)
    return target


# --- the discussion -------------------------------------------------------------------------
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


def _label(r) -> str:
    return CONTROLLERS[r["controller"]][0]


def _where(rows, **kw):
    return [r for r in rows if all(r[k] == v for k, v in kw.items())]


def _names(rows) -> str:
    return ", ".join(sorted({_label(r) for r in rows})) or "none"


def verdict_line(rows: Sequence[dict[str, Any]], path: str, dist: str, plant: str) -> str:
    """``- circle, disturbance none, plant ideal: best: ZNN PSAF, 0.0849 mm; diverged: ...``
    (best = the lowest true-pose position RMSE among the runs that track)."""
    group = _where(rows, path=path, disturbance=dist, plant=plant)
    tracks = sorted(_where(group, status="tracks"), key=lambda r: r["position_rmse_mm"])
    best = (f"best: {_label(tracks[0])}, {_num(tracks[0]['position_rmse_mm'])} mm" if tracks
            else "best: none tracks")
    return (f"- {path}, disturbance {dist}, plant {PLANTS[plant][0]}: {best}; "
            f"diverged: {_names(_where(group, status='diverged'))}; "
            f"failed: {_names(_where(group, status='failed'))}")


def readme(rows: Sequence[dict[str, Any]], *, wall_s: float, workers: int, quick: bool,
           inprocess: bool, command: str) -> str:
    """The discussion, every statement computed from ``rows`` (compare.json)."""
    n = len(rows)
    counts = {s: len(_where(rows, status=s)) for s in ("tracks", "diverged", "failed")}
    L = ["# Controllers x plants: what swapping components through fixed ports shows", ""]
    if quick:
        L += [f"**Quick run ({QUICK_STOP_S:g} s per run): a smoke test, not results.** "
              "Run `znn-cosim compare --out docs/compare` for the 20 s runs.", ""]
    L += [f"Generated by `{command}` ({n} runs, {workers} worker processes, "
          f"{'in-process models' if inprocess else 'FMU co-simulation'}, "
          f"{wall_s:.0f} s wall on this machine). Every number below is computed from "
          "`compare.json`; nothing was tuned per case.", "",
          "## Setup", "",
          "- Paths: the paper's circle and clover (20 s, h = 1 ms), gamma = 5, J(0) from the "
          "scenarios' model-free calibration (`orchestrator/cosim/calibration.py`: each bellow "
          "driven one step, divided by the *measured* bellow change).",
          "- Disturbance: none, or `Disturbance kind = sinusoidal` (defaults: the paper's "
          "0.005 sin(5 pi t / Td) in the control law).",
          f"- Plants: ideal `CabinRobot`; `PneumaticCabinRobot` with `tau = {TAU_S:g}` s (bellow "
          f"lag); `PneumaticCabinRobot` with `sigma_Pa = {SIGMA_PA[0]:g}` (m, m, m, rad, rad) "
          "Gaussian noise on the measured pose only (no lag).",
          "- Controllers: `ZnnController` PSAF and LAF; `BroydenController` (defaults, "
          "`dq_source = command`) and with `dq_source = measured`; `ModelBasedController` "
          "(the exact model Jacobian at the measured q).",
          "- Each run is a scenario in `scenarios/` here: `paper_circle.toml` / "
          "`paper_clover.toml` with only the plant's and controller's `fmu = ...` lines "
          "changed (the ZNN-only parameters dropped for the other controllers), plus the "
          "`--set` overrides in the table's `set` column.",
          "- Errors are against the **true** pose FK(q); with sensor noise the RMSE against "
          "the noisy measured `Pa` is `position_rmse_measured_mm`. RMSE = sqrt(mean |e|^2) "
          "over all samples, position in mm, orientation over the norm of the two angle "
          "errors in rad.",
          f"- Status: `failed` = the run stopped (FMU error or non-finite output); "
          f"`diverged` = the true position error exceeded {LOST_MM:g} mm at some time "
          f"(`lost at`); `tracks` otherwise. Counts: {counts['tracks']} tracks, "
          f"{counts['diverged']} diverged, {counts['failed']} failed.", "",
          "Files: `compare.md` (the table), `compare.csv`, `compare.json`, `compare.png`.", "",
          "![position RMSE](compare.png)", "",
          "## Verdicts", ""]
    for path in PATHS:
        for dist in DISTURBANCES:
            for plant in PLANTS:
                L.append(verdict_line(rows, path, dist, plant))
    L += ["", "## What the numbers show", ""]
    L += _findings(rows)
    L += ["", "## Limits", "",
          "- One seed, one lag (20 ms), one noise level, one gain (gamma = 5), one step size "
          "(1 ms); no parameter of any controller was adjusted for a plant. A different lag "
          "or a Broyden `dq_min` (its README suggests one for noisy poses) may change a "
          "verdict.",
          f"- The `diverged` threshold ({LOST_MM:g} mm on the true position error) is a fixed "
          "rule, not fitted; the maximum errors are in the table for any other cut.",
          "- `J(0) rel. err` and `J end rel. err` compare the controller's `J` output with the "
          "model Jacobian at the plant's q (Frobenius norm, relative). A model-free estimate "
          "can track well with a large error in directions the motion never excites, so "
          "the end value is a diagnostic, not a score."]
    return "\n".join(L) + "\n"


def _findings(rows) -> list[str]:
    F: list[str] = []
    nodist = _where(rows, disturbance="none")

    def position_rmse(r):
        return r["position_rmse_mm"]

    # ideal plant
    for path in PATHS:
        ideal = _where(nodist, plant="ideal", path=path)
        tracks = sorted(_where(ideal, status="tracks"), key=position_rmse)
        if not tracks:
            F.append(f"- **Ideal plant, {path}:** no controller tracks.")
            continue
        spread = ", ".join(f"{_label(r)} {_num(position_rmse(r))}" for r in tracks)
        F.append(f"- **Ideal plant, {path}, no disturbance:** "
                 f"{len(tracks)}/{len(ideal)} controllers track; position RMSE (mm): {spread}. "
                 f"Best: {_label(tracks[0])}.")
    F += _initial_offset_finding(nodist)
    # lag
    for path in PATHS:
        lag = _where(nodist, plant="lag", path=path)
        div = _where(lag, status="diverged") + _where(lag, status="failed")
        ok = sorted(_where(lag, status="tracks"), key=position_rmse)
        onset = ", ".join(f"{_label(r)} at {_num(r['lost_at_s'])} s" for r in div
                          if r["lost_at_s"] is not None)
        F.append(f"- **{TAU_S * 1e3:g} ms bellow lag, {path}:** diverged or failed: "
                 f"{_names(div)}" + (f" (error > {LOST_MM:g} mm first {onset})" if onset
                                     else "")
                 + f"; tracks: {_names(ok)}"
                 + (" (" + ", ".join(f"{_label(r)} {_num(position_rmse(r))} mm" for r in ok) + ")"
                    if ok else "") + ".")
    lag_all = _where(rows, plant="lag")
    measured = [r for r in lag_all if r["controller"] == "broyden_measured"]
    command = [r for r in lag_all if r["controller"] == "broyden"]
    if measured and command:
        F.append(f"- **Broyden on the lag, command vs measured dq:** `dq_source = command` "
                 f"tracks in {len(_where(command, status='tracks'))}/{len(command)} lag runs, "
                 f"`dq_source = measured` in {len(_where(measured, status='tracks'))}/"
                 f"{len(measured)}. The secant pairs dPa with dq; on a lagged plant the "
                 "commanded change is not the change the bellows made.")
    # J(0)
    ratio = one_step_move_ratio()
    j0 = {}
    for plant in PLANTS:
        vals = [r["J0_rel_error"] for r in _where(rows, plant=plant)
                if r["controller"] in ("znn_psaf", "znn_laf", "broyden", "broyden_measured")
                and r["J0_rel_error"] is not None]
        if vals:
            j0[plant] = max(vals)
    if j0:
        F.append("- **J(0) calibration:** largest relative error of the calibrated J(0) "
                 "against the model Jacobian at q(0): "
                 + ", ".join(f"{PLANTS[p][0]} {_num(v, '.2g')}" for p, v in j0.items())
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
                     f"{_num(min(ends), '.2g')}..{_num(max(ends), '.2g')} (relative) away "
                     "from the model Jacobian. Eq. 26 pairs the measured Pa_dot (the actual "
                     "bellow rate) with the commanded qdot, which a lag makes unequal, the "
                     "same mismatch as Broyden's `dq_source = command`; the ZNN has no "
                     "measured-q option." if ends else "")
    # noise
    for path in PATHS:
        noisy = _where(nodist, plant="noisy", path=path)
        parts = []
        for r in noisy:
            ideal = _where(nodist, plant="ideal", path=path, controller=r["controller"])
            if ideal and ideal[0]["position_rmse_mm"] and r["position_rmse_mm"] is not None:
                parts.append(f"{_label(r)} {r['status']}, "
                             f"{r['position_rmse_mm'] / ideal[0]['position_rmse_mm']:.3g}x")
        if parts:
            F.append(f"- **Pa sensor noise, {path}:** true-pose RMSE relative to the ideal "
                     "plant: " + "; ".join(parts) + ".")
    F += _noise_finding(rows)
    # disturbance
    for path in PATHS:
        parts = []
        for ctrl in CONTROLLERS:
            a = _where(rows, path=path, plant="ideal", controller=ctrl, disturbance="none")
            b = _where(rows, path=path, plant="ideal", controller=ctrl,
                       disturbance="sinusoidal")
            if a and b and a[0]["position_rmse_mm"] and b[0]["position_rmse_mm"] is not None:
                parts.append(f"{CONTROLLERS[ctrl][0]} {_num(a[0]['position_rmse_mm'])} -> "
                             f"{_num(b[0]['position_rmse_mm'])} mm")
        if parts:
            F.append(f"- **Sinusoidal disturbance, ideal plant, {path}:** " + "; ".join(parts)
                     + ".")
    F += _disturbance_prediction(rows)
    psaf = _where(rows, controller="znn_psaf", status="tracks")
    pairs = [(p, _where(rows, controller="znn_laf", path=p["path"], plant=p["plant"],
                        disturbance=p["disturbance"])) for p in psaf]
    pairs = [(p, q[0]) for p, q in pairs if q and q[0]["status"] == "tracks"]
    if pairs:
        wins = sum(p["position_rmse_mm"] < q["position_rmse_mm"] for p, q in pairs)
        F.append(f"- **PSAF vs LAF:** PSAF has the lower position RMSE in {wins} of "
                 f"{len(pairs)} settings where both track.")
    mb = _where(rows, controller="model_based")
    free = [r for r in rows if r["controller"] != "model_based"]
    better = 0
    total = 0
    for r in mb:
        others = _where(free, path=r["path"], plant=r["plant"], disturbance=r["disturbance"],
                        status="tracks")
        if r["status"] == "tracks" and others:
            total += 1
            better += all(r["position_rmse_mm"] <= TIE * o["position_rmse_mm"] for o in others)
    if total:
        F.append(f"- **Known model vs model-free:** the model-based controller tracks in "
                 f"{len(_where(mb, status='tracks'))}/{len(mb)} settings and has the lowest "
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
        k = "psaf" if r["controller"] == "znn_psaf" else "linear"
        pred = predicted(r, k)
        worst = max(worst, abs(r["position_rmse_mm"] / pred - 1))
        parts.setdefault(_label(r), (pred, []))[1].append(r["position_rmse_mm"])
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
               if (r["controller"] == "znn_psaf") == (name == "PSAF")]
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
    noisy = [r for r in rows if r["plant"] == "noisy"]
    secant = [r for r in noisy if r["controller"].startswith("broyden")]
    others = [r for r in noisy if not r["controller"].startswith("broyden")]
    if not secant or not others:
        return []
    if all(r["status"] != "tracks" for r in secant) and \
            all(r["status"] == "tracks" for r in others):
        return ["- **Why sensor noise breaks only Broyden here:** its secant is built from "
                "differences of the measured (noisy) Pa over one 1 ms step, where the bellows "
                "move about 1 um (its README) against sigma = "
                f"{SIGMA_PA[0] * 1e3:g} mm; the ZNN's Jacobian update uses the plant's Pa_dot "
                "and Pa_ddot outputs, which PneumaticCabinRobot leaves noise-free (its "
                "README), and the model-based law uses q. So this noise model tests Broyden's "
                "secant, not the ZNN's estimator (a noisy Pa_dot would be another "
                "experiment). BroydenController's README suggests `dq_min` (e.g. 1e-4 m) for "
                "noisy poses; it was left at its default 0 here."]
    return []


# --- the command ----------------------------------------------------------------------------
def compare(out: Path, quick: bool = False, workers: int = DEFAULT_WORKERS,
            inprocess: bool = False, executor: Executor | None = None,
            progress: bool = False, command: str = "znn-cosim compare") -> list[dict]:
    """Run the grid into ``out``; returns the table rows (as in compare.json)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    wall = time.perf_counter()
    cases = make_cases(out, quick, inprocess)
    results = run_cases(cases, executor=executor, workers=workers, progress=progress)
    rows = rows_of(results, out)
    write_table(rows, out, "compare")
    (out / "compare.md").write_text(
        f"# Controllers x plants ({'quick, ' if quick else ''}gamma = 5)\n\n"
        "Errors against the true pose FK(q). See README.md for the setup and the status "
        "rule.\n\n" + markdown_table(rows))
    plot(rows, out / "compare.png")
    wall = time.perf_counter() - wall
    (out / "README.md").write_text(readme(rows, wall_s=wall, workers=workers, quick=quick,
                                          inprocess=inprocess, command=command))
    meta = {"wall_time_s": wall, "workers": workers, "quick": quick, "inprocess": inprocess,
            "runs": len(rows), "command": command}
    (out / "compare_meta.json").write_text(json.dumps(meta, indent=1) + "\n")
    return rows


def cmd_compare(args) -> int:
    from orchestrator.run.runner import LOG_DIR

    out = Path(args.out) if args.out else LOG_DIR / "compare"
    command = "znn-cosim compare" + (f" --out {args.out}" if args.out else "") \
        + (" --quick" if args.quick else "") + (" --inprocess" if args.inprocess else "") \
        + (f" --workers {args.workers}" if args.workers != DEFAULT_WORKERS else "")
    rows = compare(out, args.quick, args.workers, args.inprocess, progress=not args.quiet,
                   command=command)
    counts = {s: sum(r["status"] == s for r in rows) for s in ("tracks", "diverged", "failed")}
    print(f"{len(rows)} runs: {counts['tracks']} track, {counts['diverged']} diverged, "
          f"{counts['failed']} failed; wrote {out}/README.md, compare.md, compare.csv, "
          "compare.json, compare.png")
    return 0


def add_command(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", help="controllers x plants on the circle and clover",
                       description="Run ZNN PSAF/LAF, Broyden (dq from the command and "
                                   "measured) and the model-based controller on the ideal, "
                                   "lagged and noisy plants, circle and clover, with and "
                                   "without the sinusoidal disturbance; write a table "
                                   "(Markdown, CSV, JSON), a plot and README.md.")
    p.add_argument("--out", metavar="DIR", help="output folder (default: logs/compare)")
    p.add_argument("--quick", action="store_true",
                   help=f"{QUICK_STOP_S:g} s per run instead of 20 s (a smoke test)")
    p.add_argument("--workers", type=int, default=DEFAULT_WORKERS, metavar="N",
                   help=f"worker processes (default: {DEFAULT_WORKERS})")
    p.add_argument("--inprocess", action="store_true",
                   help="step our models in-process instead of through their FMUs")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_compare)
