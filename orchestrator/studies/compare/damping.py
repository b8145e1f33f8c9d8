"""The damping and noise study of the compare: the circle on the MuJoCo arm with its
least-damped mode's damping ratio swept from 0.05 to 0.8 and Gaussian pose noise of 0 to
0.3 mm (and mrad), for the causal ZNN and KalmanZnnController; the paper formulation,
which needs the plant's ``Pa_dot``/``Pa_ddot`` and so cannot be wired to a dynamic plant,
runs on the kinematic plant (PneumaticCabinRobot, tau = 0) at the same noise levels,
beside the other two, as the no-dynamics column.

The damping ratio is set by scaling the arm's three damping parameters together (servo
``kv``, section ``c_bend`` and ``c_axial``) from the defaults; the scale for each target
ratio is found on the linearised arm (``components.mujoco_robot.modes``) by the secant
method, and the ratio reached is reported. One seed (0) per cell; the status rule is the
compare's (``tracks``: true position error within LOST_MM throughout).
"""

from __future__ import annotations

import functools
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from orchestrator.cosim.scenario import SCENARIO_DIR
from orchestrator.studies.compare.grid import LOST_MM, METRICS
from orchestrator.studies.compare.table import num, status_of
from orchestrator.studies.sweep import Case, CaseResult

DAMPING_RATIOS = (0.05, 0.1, 0.15, 0.3, 0.5, 0.8)
NOISE_M = (0.0, 1e-4, 2e-4, 3e-4)        # sigma_Pa on every element (m, m, m, rad, rad)
DAMPING_DEFAULTS = {"kv": 40.0, "c_bend": 0.04, "c_axial": 0.5}  # MujocoCabinRobot's
TRACK_MM = 1.0                            # the MuJoCo target: position RMSE <= 1 mm
# key: (label, scenario on the MuJoCo arm or None, scenario on the kinematic plant)
CONTROLLERS = {
    "paper": ("ZNN PSAF (paper)", None, "circle_noisy_paper"),
    "causal": ("causal ZNN PSAF", "mujoco_circle_causal", "circle_noisy_causal"),
    "kalman": ("Kalman ZNN PSAF", "mujoco_circle", "circle_noisy"),
}


def available() -> bool:
    """The MuJoCo plant needs the optional ``mujoco`` package."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


@functools.cache
def damping_scale(zeta: float, tol: float = 0.01) -> tuple[float, float, float]:
    """(scale of the damping parameters, damping ratio reached, its mode's frequency Hz)
    for a least-damped mode of damping ratio ``zeta``, within ``tol`` relative."""
    from components.mujoco_robot.modes import modes

    def least(scale: float) -> tuple[float, float]:
        f, z = modes({k: v * scale for k, v in DAMPING_DEFAULTS.items()})[0]
        return z, f

    z1, f1 = least(1.0)
    s0, z0 = 0.0, 0.0                    # no damping, no damping ratio
    s, z, f = 1.0, z1, f1
    for _ in range(8):
        if abs(z - zeta) <= tol * zeta:
            break
        s_new = s + (zeta - z) * (s - s0) / (z - z0)
        s0, z0 = s, z
        s = max(s_new, 1e-3)
        z, f = least(s)
    return s, z, f


QUICK_RATIOS, QUICK_NOISE = (0.15,), (0.0, 1e-4)  # --quick: a smoke test of the study


def make_cases(scenarios: dict[tuple[str, str, str], Path], quick: bool,
               inprocess: bool, stop: float | None) -> list[Case]:
    """The study's cases (``swept``: study = "damping", controller, zeta, sigma)."""
    cases = []
    ratios, noise_levels = (QUICK_RATIOS, QUICK_NOISE) if quick else (DAMPING_RATIOS, NOISE_M)
    paper_kinematic = str(scenarios[("circle", "PneumaticCabinRobot", "ZnnController")])
    for ctrl, (_, mujoco_sc, kin_sc) in CONTROLLERS.items():
        for sigma in noise_levels:
            noise = {"plant.sigma_Pa": [sigma] * 5, "plant.seed": 0}
            scenario = paper_kinematic if kin_sc == "circle_noisy_paper" \
                else str(SCENARIO_DIR / f"{kin_sc}.toml")
            cases.append(Case(name=f"damping-{ctrl}-kinematic-sigma{sigma:g}", scenario=scenario,
                              overrides=noise, stop_time=stop, inprocess=inprocess,
                              metrics=METRICS,
                              swept={"study": "damping", "controller": ctrl, "zeta": None,
                                     "sigma_Pa": sigma}))
            if mujoco_sc is None:
                continue
            for zeta in ratios:
                scale, reached, freq = damping_scale(zeta)
                over = {**noise, **{f"plant.{k}": v * scale
                                    for k, v in DAMPING_DEFAULTS.items()}}
                cases.append(Case(
                    name=f"damping-{ctrl}-zeta{zeta:g}-sigma{sigma:g}",
                    scenario=str(SCENARIO_DIR / f"{mujoco_sc}.toml"), overrides=over,
                    stop_time=stop, inprocess=inprocess, metrics=METRICS,
                    swept={"study": "damping", "controller": ctrl, "zeta": zeta,
                           "zeta_reached": reached, "mode_hz": freq, "damping_scale": scale,
                           "sigma_Pa": sigma}))
    return cases


def rows(results: Sequence[CaseResult]) -> list[dict[str, Any]]:
    out = []
    for r in results:
        if r.case.swept.get("study") != "damping":
            continue
        s = r.summary
        swept = {"zeta_reached": None, "mode_hz": None, "damping_scale": None,
                 **{k: v for k, v in r.case.swept.items() if k != "study"}}
        out.append({**swept,
                    "status": status_of(r, s),
                    **{k: s.get(k) for k in ("position_rmse_mm", "position_max_mm",
                                             "orientation_rmse_rad", "lost_at_s")},
                    "message": (r.message or "").splitlines()[0] if r.message else None})
    return out


def _cell(r: dict[str, Any] | None) -> str:
    if r is None:
        return "n/a"
    if r["status"] != "tracks":
        return f"{r['status']} ({num(r['position_rmse_mm'])})"
    return num(r["position_rmse_mm"])


def _find(rows_, ctrl, zeta, sigma):
    for r in rows_:
        if r["controller"] == ctrl and r["zeta"] == zeta and r["sigma_Pa"] == sigma:
            return r
    return None


def _axes(rows_: Sequence[dict[str, Any]]) -> tuple[list[float], list[float]]:
    """The damping ratios and noise levels that ran, ascending."""
    return (sorted({r["zeta"] for r in rows_ if r["zeta"] is not None}),
            sorted({r["sigma_Pa"] for r in rows_}))


def boundaries(rows_: Sequence[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per controller and noise level: the smallest damping ratio from which on (every
    larger one too) the controller tracks, and from which its RMSE is <= TRACK_MM."""
    out: dict[str, dict[str, Any]] = {}
    ratios, noise_levels = _axes(rows_)
    for ctrl in CONTROLLERS:
        per = {}
        for sigma in noise_levels:
            cells = [(z, _find(rows_, ctrl, z, sigma)) for z in ratios]
            cells = [(z, r) for z, r in cells if r is not None]
            if not cells:
                continue

            def lowest(ok, cells=cells):
                best = None
                for z, r in reversed(cells):
                    if not ok(r):
                        break
                    best = z
                return best

            per[f"{sigma:g}"] = {
                "tracks_from_zeta": lowest(lambda r: r["status"] == "tracks"),
                "within_1mm_from_zeta": lowest(
                    lambda r: r["status"] == "tracks" and r["position_rmse_mm"] is not None
                    and r["position_rmse_mm"] <= TRACK_MM)}
        out[ctrl] = per
    return out


def markdown(rows_: Sequence[dict[str, Any]]) -> str:
    ratios, noise_levels = _axes(rows_)
    noise_cols = " | ".join(f"sigma {s * 1e3:g} mm" for s in noise_levels)
    lines = []
    for ctrl, (label, mujoco_sc, _) in CONTROLLERS.items():
        lines += [f"### {label}", "",
                  f"Position RMSE (mm, true pose); `diverged`: error > {LOST_MM:g} mm at some "
                  "time.", "", f"| plant | zeta reached | {noise_cols} |",
                  "|---|---|" + "---|" * len(noise_levels)]
        lines.append("| kinematic (PneumaticCabinRobot, tau = 0) | n/a | "
                     + " | ".join(_cell(_find(rows_, ctrl, None, s)) for s in noise_levels)
                     + " |")
        if mujoco_sc is None:
            lines += ["", "On the MuJoCo arm: not run. The paper formulation's Eq. 26 reads "
                      "the plant's `Pa_dot` and `Pa_ddot` of the same instant as the command, "
                      "which a dynamic plant has no way to give; the scenario check refuses "
                      "the wiring.", ""]
            continue
        for zeta in ratios:
            first = next((r for r in rows_ if r["controller"] == ctrl and r["zeta"] == zeta),
                         None)
            reached = f"{first['zeta_reached']:.3f} ({first['mode_hz']:.2f} Hz)" if first \
                else "n/a"
            lines.append(f"| MuJoCo, zeta {zeta:g} | {reached} | "
                         + " | ".join(_cell(_find(rows_, ctrl, zeta, s)) for s in noise_levels)
                         + " |")
        lines.append("")
    return "\n".join(lines) + "\n"


def findings(rows_: Sequence[dict[str, Any]]) -> list[str]:
    F = []
    b = boundaries(rows_)
    ratios, noise_levels = _axes(rows_)
    for ctrl, per in b.items():
        label, mujoco_sc, _ = CONTROLLERS[ctrl]
        kin = [f"sigma {s * 1e3:g} mm: {_cell(_find(rows_, ctrl, None, s))}"
               for s in noise_levels]
        F.append(f"- **{label}, kinematic plant:** " + "; ".join(kin) + ".")
        if mujoco_sc is None:
            continue
        parts = []
        for sigma, v in per.items():
            t, w = v["tracks_from_zeta"], v["within_1mm_from_zeta"]
            parts.append(f"sigma {float(sigma) * 1e3:g} mm: " + _from(t, "tracks", ratios)
                         + ", " + _from(w, f"within {TRACK_MM:g} mm", ratios))
        F.append(f"- **{label}, MuJoCo arm (failure boundary over zeta "
                 f"{ratios[0]:g}..{ratios[-1]:g}):** " + "; ".join(parts) + ".")
        failed = [r for r in rows_ if r["controller"] == ctrl and r["status"] == "failed"]
        if failed:
            F.append(f"- **{label}, runs that failed:** " + "; ".join(
                f"zeta {r['zeta']:g}, sigma {r['sigma_Pa'] * 1e3:g} mm: "
                + (r["message"] or "no message").split(" | ")[0] for r in failed) + ".")
    return F


def _from(zeta: float | None, what: str, ratios: Sequence[float]) -> str:
    if zeta is None:
        return f"{what} at no damping ratio tried"
    if zeta == ratios[0]:
        return f"{what} at every damping ratio tried"
    below = max(z for z in ratios if z < zeta)
    return f"{what} from zeta = {zeta:g} up (not at {below:g})"


def plot(rows_: Sequence[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    ratios, noise_levels = _axes(rows_)
    colours = {s: f"C{i}" for i, s in enumerate(noise_levels)}
    for ax, ctrl in zip(axes, ("causal", "kalman"), strict=True):
        for sigma in noise_levels:
            zs, vals, lost = [], [], []
            for z in ratios:
                r = _find(rows_, ctrl, z, sigma)
                if r is None or r["position_rmse_mm"] is None:
                    continue
                zs.append(z)
                vals.append(r["position_rmse_mm"])
                lost.append(r["status"] != "tracks")
            ax.loglog(zs, vals, "-", color=colours[sigma], label=f"sigma {sigma * 1e3:g} mm")
            ax.loglog([z for z, lo in zip(zs, lost, strict=True) if lo],
                      [v for v, lo in zip(vals, lost, strict=True) if lo], "x",
                      color=colours[sigma], ms=8)
            ax.loglog([z for z, lo in zip(zs, lost, strict=True) if not lo],
                      [v for v, lo in zip(vals, lost, strict=True) if not lo], "o",
                      color=colours[sigma], ms=4)
        ax.set_xticks(ratios, [f"{z:g}" for z in ratios])
        ax.minorticks_off()
        ax.axhline(TRACK_MM, color="k", lw=0.6, ls="--")
        ax.set_title(CONTROLLERS[ctrl][0] + ", MuJoCo arm, circle")
        ax.set_xlabel("damping ratio of the least-damped mode")
    axes[0].set_ylabel("position RMSE (mm, true pose); x: diverged")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def render(out: Path) -> None:
    """damping.md, damping_boundaries.json and damping.png again from ``out/damping.json``
    (no runs): ``python -m orchestrator.studies.compare.damping DIR``."""
    rows_ = json.loads((out / "damping.json").read_text())
    write(rows_, out)


def write(rows_: Sequence[dict[str, Any]], out: Path, stop_s: float = 20.0) -> None:
    """damping.md (tables, boundaries, findings), damping.json/.csv, damping.png."""
    from orchestrator.studies.sweep import write_table

    write_table(list(rows_), out, "damping")
    (out / "damping_boundaries.json").write_text(json.dumps(boundaries(rows_), indent=1) + "\n")
    plot(rows_, out / "damping.png")
    (out / "damping.md").write_text(
        "# Damping and pose noise: the MuJoCo arm and the kinematic plant\n\n"
        + ("**Quick run (a smoke test): one damping ratio, two noise levels, 0.5 s per "
           "run; not results.**\n\n" if stop_s < 20 else "")
        + "Generated by `znn-cosim compare` (the damping study; `--only damping` runs it "
        f"alone). The circle ({stop_s:g} s, h = 1 ms, gamma = 5, PSAF); the MuJoCo arm with its "
        "damping parameters (kv, c_bend, c_axial) scaled together to put its least-damped "
        "mode at each damping ratio (the ratio reached is in the table); Gaussian noise of "
        "sigma on every element of the measured pose, seed 0; RMSE of the true pose "
        "(`Pa_true`).\n\n![RMSE over damping and noise](damping.png)\n\n"
        "## Findings\n\n" + "\n".join(findings(rows_)) + "\n\n## Tables\n\n"
        + markdown(rows_))


if __name__ == "__main__":
    import sys

    render(Path(sys.argv[1]))
