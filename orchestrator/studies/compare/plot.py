"""compare.png: position RMSE, grouped bars, log scale."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from orchestrator.studies.compare.grid import CONTROLLERS, DISTURBANCES, LOST_MM, PATHS, PLANTS


def plot(rows: Sequence[dict[str, Any]], target: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(14, 8), sharey=True)
    ctrls, plants = list(CONTROLLERS), list(PLANTS)
    width = 0.8 / len(plants)
    colors = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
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
