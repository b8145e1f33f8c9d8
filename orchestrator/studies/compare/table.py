"""The compare table: one row per run (failures and divergences included), as
compare.json / .csv / .md, and the row selections the discussion is built from."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from orchestrator.studies.compare.grid import CONTROLLERS, LOST_MM, PLANTS
from orchestrator.studies.sweep import CaseResult

COLUMNS = ("case", "path", "disturbance", "plant", "controller", "status",
           "position_rmse_mm", "orientation_rmse_rad", "position_max_mm",
           "orientation_max_rad", "position_final_mm", "position_rmse_measured_mm",
           "bellow_min_mm", "bellow_max_mm", "saturated_steps", "base_displacement_max_mm",
           "lost_at_s", "position_e0_mm", "J0_rel_error", "J_end_rel_error", "samples", "t_end_s",
           "wall_time_s", "scenario", "set", "message")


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


def num(v, fmt=".3g") -> str:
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
            f"{num(r['position_rmse_mm'])} | {num(r['orientation_rmse_rad'])} | "
            f"{num(r['position_max_mm'])} | {num(r['orientation_max_rad'])} | "
            f"{num(r['bellow_min_mm'], '.1f')}..{num(r['bellow_max_mm'], '.1f')} | "
            f"{num(r['lost_at_s'])} | {num(r['J0_rel_error'], '.2g')} |")
    return "\n".join(lines) + "\n"


def label(r) -> str:
    return CONTROLLERS[r["controller"]][0]


def where(rows, **kw):
    return [r for r in rows if all(r[k] == v for k, v in kw.items())]


def names(rows) -> str:
    return ", ".join(sorted({label(r) for r in rows})) or "none"
