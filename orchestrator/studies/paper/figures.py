"""Figures in the spirit of the paper's Figs. 8-13, from the decimated series of the runs.

Position in mm, orientation in rad, time in s. Matplotlib with the Agg backend (no display),
imported on the first figure drawn: ``znn-cosim paper`` draws them in one of its worker
processes, and its own process never needs it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from orchestrator.studies.paper.cases import ACTIVATIONS, GAMMAS, TABLE3_GAMMA, case_name
from orchestrator.studies.sweep import CaseResult

DPI = 100
COLORS = {"laf": "tab:blue", "psaf": "tab:red"}
# Fixed margins, what ``tight_layout`` gives for these figures (the widest of them): it
# draws every figure once more to measure it, a third of the figures' time.
MARGINS_3D = {"left": 0.013, "right": 0.987, "bottom": 0.098, "top": 0.886, "wspace": 0.384,
              "hspace": 0.406}
MARGINS_2X2 = {"left": 0.071, "right": 0.986, "bottom": 0.09, "top": 0.895, "wspace": 0.167,
               "hspace": 0.171}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # before pyplot
    import matplotlib.pyplot as plt

    return plt


def errors(run: CaseResult) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t in s, e_pos (n, 3) in mm, |e_pos| in mm, |e_ori| in rad)."""
    s = run.series
    e = s["path.Pd"] - s["plant.Pa"]
    return (s["time"], e[:, :3] * 1e3, np.linalg.norm(e[:, :3], axis=1) * 1e3,
            np.linalg.norm(e[:, 3:5], axis=1))


def _layout(title: str):
    """A 3D axis spanning the left column and a 2 x 2 block of plots on the right."""
    fig = _pyplot().figure(figsize=(12, 6))
    fig.subplots_adjust(**MARGINS_3D)
    grid = fig.add_gridspec(2, 3, width_ratios=(1.2, 1, 1))
    ax3d = fig.add_subplot(grid[:, 0], projection="3d")
    panels = [fig.add_subplot(grid[r, c]) for r in (0, 1) for c in (1, 2)]
    fig.suptitle(title)
    return fig, ax3d, panels


def _path3d(ax, runs: Sequence[tuple[str, CaseResult]]) -> None:
    desired = runs[0][1].series["path.Pd"] * 1e3
    ax.plot(*desired[:, :3].T, "k--", lw=1.2, label="desired")
    for label, run in runs:
        actual = run.series["plant.Pa"] * 1e3
        ax.plot(*actual[:, :3].T, lw=1, color=COLORS.get(label.lower()), label=f"actual {label}")
    ax.set(xlabel="x (mm)", ylabel="y (mm)", zlabel="z (mm)", title="(a) path in space")
    ax.legend(loc="upper left", fontsize=8)


def _finish(fig, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    _pyplot().close(fig)
    return path


def single_run(run: CaseResult, title: str, path: Path) -> Path:
    """Figs. 8 and 9: path, bellow lengths, base displacement, error components."""
    fig, ax3d, (bel, base, pos, ori) = _layout(title)
    _path3d(ax3d, [(run.case.swept["activation"].upper(), run)])
    s = run.series
    t = s["time"]
    for j, q in enumerate(s["plant.q"].T * 1e3):
        bel.plot(t, q, lw=1, label=f"q{j // 3 + 1}{j % 3 + 1}")
    bel.set(ylabel="bellow length (mm)", title="(b) bellow lengths")
    r0 = (s["plant.r0"] - s["plant.r0"][0]) * 1e3
    for label, col in zip(("x_b", "y_b", "z_b"), r0.T, strict=True):
        base.plot(t, col, lw=1, label=label)
    base.set(ylabel="base displacement (mm)", title="(c) base centroid displacement")
    _, e_pos, _, _ = errors(run)
    for label, col in zip(("e_x", "e_y", "e_z"), e_pos.T, strict=True):
        pos.plot(t, col, lw=1, label=label)
    pos.set(ylabel="position error (mm)", title="(d) position error")
    e = s["path.Pd"] - s["plant.Pa"]
    for label, col in zip(("e_α1", "e_α2"), e[:, 3:5].T, strict=True):
        ori.plot(t, col, lw=1, label=label)
    ori.set(ylabel="orientation error (rad)", title="(e) orientation error")
    for ax in (bel, base, pos, ori):
        ax.set_xlabel("time (s)")
        ax.legend(fontsize=7, ncol=3)
        ax.grid(alpha=0.3)
    return _finish(fig, path)


def gamma_comparison(runs: Mapping[str, CaseResult], path: Path) -> Path:
    """Fig. 10: error norms for gamma = 1, 3, 5, 10, LAF (top) and PSAF (bottom)."""
    fig, axes = _pyplot().subplots(2, 2, figsize=(11, 6.5), sharex=True)
    fig.subplots_adjust(**MARGINS_2X2)
    for row, activation in zip(axes, ACTIVATIONS, strict=True):
        for gamma in GAMMAS:
            run = runs.get(case_name("main", "circle", activation, gamma, "none"))
            if run is None or not run.ok:
                continue
            t, _, ep, eo = errors(run)
            row[0].plot(t, ep, lw=1, label=f"γ = {gamma:g}")
            row[1].plot(t, eo, lw=1, label=f"γ = {gamma:g}")
        row[0].set(ylabel="‖e_p‖ (mm)", title=f"position error norm, {activation.upper()}")
        row[1].set(ylabel="‖e_o‖ (rad)", title=f"orientation error norm, {activation.upper()}")
        for ax in row:
            ax.set_yscale("log")
            ax.legend(fontsize=8)
            ax.grid(alpha=0.3, which="both")
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    fig.suptitle("Circle path, no noise: the effect of γ (cf. paper Fig. 10; log scale)")
    return _finish(fig, path)


def activation_comparison(runs: Mapping[str, CaseResult], noise: str, title: str,
                          path: Path) -> Path:
    """Figs. 11-13: LAF vs PSAF at gamma = 5, error norms over time and as boxplots."""
    pair = [(a.upper(), runs.get(case_name("main", "circle", a, TABLE3_GAMMA, noise)))
            for a in ACTIVATIONS]
    pair = [(label, run) for label, run in pair if run is not None and run.ok]
    fig, ax3d, (ep_t, ep_box, eo_t, eo_box) = _layout(title)
    if pair:
        _path3d(ax3d, pair)
    norms = {label: errors(run) for label, run in pair}
    for label, (t, _, ep, eo) in norms.items():
        ep_t.plot(t, ep, lw=1, color=COLORS[label.lower()], label=label)
        eo_t.plot(t, eo, lw=1, color=COLORS[label.lower()], label=label)
    labels = list(norms)
    # whiskers over the full range and a log axis: the errors span several decades
    ep_box.boxplot([norms[k][2] for k in labels], tick_labels=labels, whis=(0, 100))
    eo_box.boxplot([norms[k][3] for k in labels], tick_labels=labels, whis=(0, 100))
    for ax in (ep_box, eo_box):
        ax.set_yscale("log")
    ep_t.set(xlabel="time (s)", ylabel="‖e_p‖ (mm)", title="(b) position error norm")
    ep_box.set(ylabel="‖e_p‖ (mm)", title="(c) position error, boxplot")
    eo_t.set(xlabel="time (s)", ylabel="‖e_o‖ (rad)", title="(d) orientation error norm")
    eo_box.set(ylabel="‖e_o‖ (rad)", title="(e) orientation error, boxplot")
    for ax in (ep_t, eo_t):
        ax.legend(fontsize=8)
    for ax in (ep_t, ep_box, eo_t, eo_box):
        ax.grid(alpha=0.3)
    return _finish(fig, path)


def write_figures(runs: Mapping[str, CaseResult], out: Path) -> list[Path]:
    """fig08..fig13 PNGs; a figure whose runs failed is skipped."""
    paths = []
    for number, shape in ((8, "circle"), (9, "clover")):
        run = runs.get(case_name("main", shape, "laf", TABLE3_GAMMA, "none"))
        if run is not None and run.ok:
            paths.append(single_run(
                run, f"{shape.capitalize()} path, LAF, γ = {TABLE3_GAMMA:g}, no noise "
                f"(cf. paper Fig. {number})", out / f"fig{number:02d}_{shape}_laf.png"))
    gamma_runs = {k: r for k, r in runs.items() if k.startswith("main")}
    paths.append(gamma_comparison(gamma_runs, out / "fig10_gamma.png"))
    for number, noise, what in ((11, "none", "no noise"), (12, "sinusoidal", "sinusoidal noise"),
                                (13, "abrupt", "abrupt noise")):
        paths.append(activation_comparison(
            gamma_runs, noise, f"Circle path, γ = {TABLE3_GAMMA:g}, {what}: LAF vs PSAF "
            f"(cf. paper Fig. {number})", out / f"fig{number}_{noise}.png"))
    return paths
