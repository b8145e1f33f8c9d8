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


def row_norms(x: np.ndarray) -> np.ndarray:
    """|x| of each row of ``x`` (n, k): what ``np.linalg.norm(x, axis=1)`` computes for a
    real array, bit for bit, without its checks (the summary calls it on every block)."""
    return np.sqrt(np.add.reduce(x * x, axis=1))


def pose_error_norms(e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample |position error| (mm) and |orientation error| (rad) of pose errors
    ``e`` (n, 5) in m, m, m, rad, rad."""
    return row_norms(e[:, :3]) * 1e3, row_norms(e[:, 3:5])


def error_figures(ep: np.ndarray, eo: np.ndarray) -> dict[str, float]:
    """RMSE, maximum and final value of the position (mm) and orientation (rad) errors."""
    return {"position_rmse_mm": rmse(ep), "orientation_rmse_rad": rmse(eo),
            "position_max_mm": float(ep.max()), "orientation_max_rad": float(eo.max()),
            "position_final_mm": float(ep[-1])}


SUMMARY_TRANSIENT_S = 2.0  # s; the summary's "after the transient" window starts here
# plausibility: a run that finishes can still be meaningless
PLAUSIBLE_ERROR_MM = 100.0      # after the transient; the paper's paths are 50 mm in size
PLAUSIBLE_SATURATED = 0.5       # fraction of the samples with a bellow on q_min or q_max


class RunningSummary:
    """The figures of :func:`summarize`, accumulated block by block, so a run that keeps
    no history still gets them (memory does not grow with the run length).

    ``add(results)`` takes the next consecutive ticks in the layout of ``results`` (the
    same keys every time); RMSEs come from running sums of squares, so they can differ from
    a one-block sum in the last bits. ``transient_s`` (s after the first tick) starts the
    "after the transient" window; a streaming run knows it from its planned length.
    """

    BY_NAME = {"desired": "Pd", "actual": "Pa", "bellows": "q", "base": "r0",
               "saturated": "saturated"}  # roles found by port name when none are given

    def __init__(self, transient_s: float = SUMMARY_TRANSIENT_S,
                 roles: dict[str, str] | None = None,
                 columns: dict[str, tuple[list[int], bool, Any]] | None = None):
        self.transient_s = float(transient_s)
        # role -> results key (a scenario's [tracking]); None: found by port name (Pd, Pa,
        # q, r0, saturated), for the studies of our own robot scenarios
        self.roles = roles
        # port -> (row columns, scalar?, dtype): min/max/final come from the raw signal
        # rows given to add(), three numpy calls a block; without: from ``results``
        self.columns = columns
        self._rows: list[np.ndarray] | None = None      # [min, max, final] per row column
        self._signals: dict[str, list[np.ndarray]] = {}  # key -> [min, max, final]
        self.t0: float | None = None
        self._ss_late, self._n_late, self._emax_late = 0.0, 0, -np.inf
        self.n = 0
        self.t_end = 0.0
        self._ss = np.zeros(2)        # sums of |e_pos|^2 (mm^2), |e_ori|^2 (rad^2)
        self._emax = np.full(2, -np.inf)
        self._efinal = np.nan
        self._q = [np.inf, -np.inf]
        self._r0_first: np.ndarray | None = None
        self._r0_max = 0.0
        self._sat = 0
        self._has: set[str] = set()

    def wanted(self, key: str) -> bool:
        """Whether ``add`` reads port ``key`` ("component.port") for the tracking figures."""
        if self.roles is not None:
            return key in self.roles.values()
        return key.rsplit(".", 1)[-1] in self.BY_NAME.values()

    def add(self, results: dict[str, np.ndarray], rows: np.ndarray | None = None) -> None:
        """The next ticks: ``results`` by port (at least the ports :meth:`wanted`); with
        ``rows`` (ticks, signals) the per-port figures come from those raw rows."""
        t = results["time"]
        if not len(t):
            return
        if rows is not None:
            # np.nanmin/nanmax of a float array, without their checks and warnings
            lo, hi = np.fmin.reduce(rows, axis=0), np.fmax.reduce(rows, axis=0)
            if self._rows is None:
                self._rows = [lo, hi, rows[-1].copy()]
            else:
                acc = self._rows
                acc[0], acc[1], acc[2] = np.fmin(acc[0], lo), np.fmax(acc[1], hi), rows[-1].copy()
        if self.t0 is None:
            self.t0 = float(t[0])
        self.n += len(t)
        self.t_end = float(t[-1])
        for key, v in results.items() if rows is None else ():
            v = np.asarray(v)
            if key == "time" or v.dtype.kind not in "fiub" or v.ndim == 0 or not len(v):
                continue
            lo, hi = np.nanmin(v, axis=0), np.nanmax(v, axis=0)
            acc = self._signals.get(key)
            if acc is None:
                self._signals[key] = [lo, hi, v[-1].copy()]
            else:
                acc[0], acc[1], acc[2] = np.fmin(acc[0], lo), np.fmax(acc[1], hi), v[-1].copy()
        pd, pa = self._role(results, "desired"), self._role(results, "actual")
        if pd is not None and pa is not None:
            self._has.add("e")
            ep, eo = pose_error_norms(pd - pa)
            self._ss += (np.sum(ep**2), np.sum(eo**2))
            self._emax = np.maximum(self._emax, (ep.max(), eo.max()))
            self._efinal = float(ep[-1])
            late = ep[t >= self.t0 + self.transient_s]
            if len(late):
                self._ss_late += float(np.sum(late**2))
                self._n_late += len(late)
                self._emax_late = max(self._emax_late, float(late.max()))
        q = self._role(results, "bellows")
        if q is not None and q.ndim == 2:
            self._has.add("q")
            self._q = [min(self._q[0], float(q.min())), max(self._q[1], float(q.max()))]
        r0 = self._role(results, "base")
        if r0 is not None:
            self._has.add("r0")
            if self._r0_first is None:
                self._r0_first = np.array(r0[0], dtype=float)
            d = float(row_norms(r0 - self._r0_first).max() * 1e3)
            self._r0_max = max(self._r0_max, d)
        sat = self._role(results, "saturated")
        if sat is not None:
            self._has.add("sat")
            self._sat += int(np.count_nonzero(sat > 0.5))

    def _role(self, results: dict[str, np.ndarray], role: str):
        if self.roles is None:
            return find_port(results, self.BY_NAME[role])
        key = self.roles.get(role)
        return None if key is None else results.get(key)

    def signal_figures(self) -> dict[str, dict[str, Any]]:
        """``component.port`` -> min, max and final value (per element for a vector port;
        NaN is skipped), in the port's own units."""
        if self._rows is not None and self.columns is not None:
            out = {}
            for key, (idx, scalar, dtype) in self.columns.items():
                figs = [a[idx] if dtype is None else a[idx].astype(dtype) for a in self._rows]
                out[key] = {name: (f[0] if scalar else f).tolist()
                            for name, f in zip(("min", "max", "final"), figs, strict=True)}
            return out
        return {k: {"min": lo.tolist(), "max": hi.tolist(), "final": last.tolist()}
                for k, (lo, hi, last) in self._signals.items()}

    def figures(self) -> dict[str, Any]:
        s: dict[str, Any] = {"samples": self.n, "t_end_s": self.t_end if self.n else 0.0}
        if "e" in self._has:
            rp, ro = np.sqrt(self._ss / self.n)
            s.update(position_rmse_mm=float(rp), orientation_rmse_rad=float(ro),
                     position_max_mm=float(self._emax[0]),
                     orientation_max_rad=float(self._emax[1]),
                     position_final_mm=self._efinal, transient_s=self.transient_s)
            if self._n_late:
                s.update(position_rmse_after_transient_mm=float(
                             np.sqrt(self._ss_late / self._n_late)),
                         position_max_after_transient_mm=self._emax_late)
        if "q" in self._has:
            s.update(bellow_min_mm=self._q[0] * 1e3, bellow_max_mm=self._q[1] * 1e3)
        if "r0" in self._has:
            s["base_displacement_max_mm"] = self._r0_max
        if "sat" in self._has:
            s["saturated_steps"] = self._sat
            s["saturated_fraction"] = self._sat / self.n if self.n else 0.0
        s["warnings"] = plausibility(s)
        s["signals"] = self.signal_figures()
        return s


def summarize(results: dict[str, np.ndarray],
              roles: dict[str, str] | None = None) -> dict[str, Any]:
    """Tracking figures of a run against the measured pose: RMSE over all samples.

    Position in mm, orientation in rad (norm of the two angle errors), bellow lengths in
    mm, base displacement = max |r0(t) - r0(0)| in mm. ``*_after_transient``: over
    t >= t0 + ``transient_s`` (2 s, or half the run when it is shorter): the maximum over
    the whole run is usually the offset at t = 0. ``saturated_fraction``: the share of
    samples with a bellow on its limit. ``warnings``: see :func:`plausibility`.
    ``signals``: min, max and final of every port. ``roles``: which ports the tracking
    figures compare (a scenario's [tracking]; {}: none); None finds them by port name.
    """
    t = results["time"]
    acc = RunningSummary(min(SUMMARY_TRANSIENT_S, float(t[-1] - t[0]) / 2) if len(t)
                         else SUMMARY_TRANSIENT_S, roles)
    acc.add(results)
    return acc.figures()


def plausibility(s: dict[str, Any]) -> list[str]:
    """Why a finished run's figures may not mean what they seem (empty when none)."""
    out = []
    frac = s.get("saturated_fraction")
    if frac is not None and frac > PLAUSIBLE_SATURATED:
        out.append(f"a bellow was on its limit (q_min or q_max) for {frac:.0%} of the run: "
                   "the arm could not follow the commands")
    err = s.get("position_max_after_transient_mm")
    if err is not None and not err <= PLAUSIBLE_ERROR_MM:
        out.append(f"the position error after the transient (t >= {s['transient_s']:g} s) "
                   f"reaches {err:.3g} mm (> {PLAUSIBLE_ERROR_MM:g} mm): the arm does not "
                   "track the path")
    return out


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
