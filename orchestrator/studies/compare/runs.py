"""Per-run figures of the compare, computed in the worker from the full results."""

from __future__ import annotations

from typing import Any

import numpy as np

from orchestrator.run.metrics import error_figures, find_port, pose_error_norms, rmse
from orchestrator.studies.compare.grid import LOST_MM


def metrics(results: dict[str, np.ndarray]) -> dict[str, Any]:
    """Errors against the true pose, divergence time and Jacobian-estimate error.

    The true pose is the plant's noise-free ``Pa_true`` where it has one, else FK(q) with
    the components' default geometry (the compare never changes it) and the base attitude
    0 (unconnected, as in the scenarios). The Jacobian errors compare with the CC model's
    J(q) only where that model is the plant (its FK(q) is the true pose): not on the MuJoCo
    arm, which has no Jacobian to compare with.
    """
    from components.robot.kinematics import ArmGeometry, forward

    t, q, pd = results["time"], find_port(results, "q"), find_port(results, "Pd")
    pa, jrec = find_port(results, "Pa"), find_port(results, "J")
    pa_true = find_port(results, "Pa_true")
    ok = np.isfinite(q).all(axis=1) & np.isfinite(pd).all(axis=1)
    t, q, pd, pa = t[ok], q[ok], pd[ok], pa[ok]
    if len(t) == 0:
        return {}
    geo, att = ArmGeometry(), np.zeros(3)
    fk = np.array([forward(qk, att, geo).Pa for qk in q])
    true = fk if pa_true is None else pa_true[ok]
    cc_plant = bool(np.all(np.abs(true - fk) <= 1e-9))
    ep, eo = pose_error_norms(pd - true)
    em, _ = pose_error_norms(pd - pa)
    lost = np.flatnonzero(~(ep <= LOST_MM))
    out = {"position_e0_mm": float(ep[0]), **error_figures(ep, eo),
           "position_rmse_measured_mm": rmse(em),
           "lost_at_s": float(t[lost[0]]) if len(lost) else None}
    if jrec is not None and cc_plant:
        jrec = jrec[ok]
        for key, k in (("J0_rel_error", 0), ("J_end_rel_error", len(t) - 1)):
            jt = forward(q[k], att, geo, jacobian=True).J
            out[key] = float(np.linalg.norm(jrec[k].reshape(5, 6) - jt) / np.linalg.norm(jt))
    return out
