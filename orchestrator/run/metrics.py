"""Tracking figures of a run, computed once for the session summary and every study.

``results`` is :meth:`orchestrator.run.session.Simulation.results`: ``{"time": (n,),
"component.port": (n,) or (n, size)}``. RMSE = sqrt(mean |e|^2) over the samples given
(all of them unless a study selects some); position errors in mm (norm of the three
position rows), orientation errors in rad (norm of the two angle rows).
"""

from __future__ import annotations

from typing import Any

import numpy as np


def find_port(results: dict[str, np.ndarray], port: str) -> np.ndarray | None:
    """The first recorded ``<component>.<port>`` (roles are recognised by port names)."""
    for key, value in results.items():
        if key.endswith(f".{port}"):
            return value
    return None


def rmse(norms: np.ndarray) -> float:
    """sqrt(mean(norms^2)) of per-sample error norms (same unit as ``norms``)."""
    return float(np.sqrt(np.mean(norms**2)))


def pose_error_norms(e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample |position error| (mm) and |orientation error| (rad) of pose errors
    ``e`` (n, 5) in m, m, m, rad, rad."""
    return np.linalg.norm(e[:, :3], axis=1) * 1e3, np.linalg.norm(e[:, 3:5], axis=1)


def error_figures(ep: np.ndarray, eo: np.ndarray) -> dict[str, float]:
    """RMSE, maximum and final value of the position (mm) and orientation (rad) errors."""
    return {"position_rmse_mm": rmse(ep), "orientation_rmse_rad": rmse(eo),
            "position_max_mm": float(ep.max()), "orientation_max_rad": float(eo.max()),
            "position_final_mm": float(ep[-1])}


def summarize(results: dict[str, np.ndarray]) -> dict[str, Any]:
    """Tracking figures of a run against the measured pose: RMSE over all samples.

    Position in mm, orientation in rad (norm of the two angle errors), bellow lengths in
    mm, base displacement = max |r0(t) - r0(0)| in mm.
    """
    s: dict[str, Any] = {"samples": int(len(results["time"])),
                         "t_end_s": float(results["time"][-1]) if len(results["time"]) else 0.0}
    pd, pa = find_port(results, "Pd"), find_port(results, "Pa")
    if pd is not None and pa is not None:
        s.update(error_figures(*pose_error_norms(pd - pa)))
    q = find_port(results, "q")
    if q is not None and q.ndim == 2:
        s.update(bellow_min_mm=float(q.min() * 1e3), bellow_max_mm=float(q.max() * 1e3))
    r0 = find_port(results, "r0")
    if r0 is not None:
        s["base_displacement_max_mm"] = float(np.linalg.norm(r0 - r0[0], axis=1).max() * 1e3)
    sat = find_port(results, "saturated")
    if sat is not None:
        s["saturated_steps"] = int(np.sum(sat > 0.5))
    return s


def transient_figures(results: dict[str, np.ndarray], transient_s: float) -> dict[str, Any]:
    """Figures that separate the initial error from the tracking that follows it.

    ``position_e0_mm`` / ``orientation_e0_rad``: |e(0)|, the gap between FK(q(0)) and
    Pd(0); ``*_after_transient``: RMSE and maximum over t >= ``transient_s`` (s after the
    start); the share of the position mean square that falls in the first ``transient_s``;
    ``position_component_max_mm``: the largest |e_x|, |e_y| or |e_z|.
    """
    t = results["time"]
    e = find_port(results, "Pd") - find_port(results, "Pa")
    ep, eo = pose_error_norms(e)
    late = t >= t[0] + transient_s
    out = {"position_e0_mm": float(ep[0]), "orientation_e0_rad": float(eo[0]),
           "position_component_max_mm": float(np.abs(e[:, :3]).max() * 1e3),
           "position_ms_share_transient": float(np.sum(ep[~late] ** 2) / np.sum(ep**2))}
    if late.any():
        out.update(position_rmse_after_transient_mm=rmse(ep[late]),
                   orientation_rmse_after_transient_rad=rmse(eo[late]),
                   position_max_after_transient_mm=float(ep[late].max()),
                   orientation_max_after_transient_rad=float(eo[late].max()))
    return out
