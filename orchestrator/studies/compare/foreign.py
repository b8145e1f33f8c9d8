"""Our FMUs under a foreign FMI master: ecospy (the C++ Ecos engine, on PyPI).

ecospy's fixed-step algorithm hands every unit the values of the previous communication
point (no feedthrough ordering). The causal scenario has no feedthrough through the plant,
so it runs there as under our master; the paper formulation's Eq. 26 pairs the plant's
``Pa_dot`` with the same tick's ``qdot`` and needs that ordering. Each scenario runs under
both masters, wired exactly as its file says, J(0) from our master's calibration.
"""

from __future__ import annotations

import ctypes
import sys
import time
from importlib.metadata import version
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.cosim.scenario import Scenario, load_scenario
from orchestrator.run.metrics import summarize

SCENARIOS = ("paper_circle_causal", "paper_circle")


def load_ecospy():
    """The ecospy module, or None when it (or the libtbb.so.12 it needs) is missing."""
    lib = Path(sys.prefix) / "lib" / "libtbb.so.12"
    if not lib.exists():
        return None
    ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)  # ecospy's library needs it, unlisted
    try:
        import ecospy
    except ImportError:
        return None
    return ecospy


def ours(name: str, stop: float | None = None) -> tuple[Scenario, dict, np.ndarray]:
    """The scenario (stopped at ``stop`` s), our master's summary and the calibrated J(0)."""
    from orchestrator.run.session import Simulation

    sc = load_scenario(name, stop_time=stop)
    with Simulation(sc) as sim:
        sim.run()
        return sc, sim.summary(), sim.calibrated_J0.copy()


def run_ecospy(sc: Scenario, J0: np.ndarray, ecospy=None) -> dict[str, np.ndarray]:
    """The scenario's components, parameters and connections under ecospy (J0 given to the
    calibrated controller); Pd and Pa recorded at every communication point."""
    ecospy = ecospy or load_ecospy()
    if ecospy is None:
        raise RuntimeError("ecospy is not installed: pip install ecospy tbb")
    params: dict[str, object] = {}
    for name, spec in sc.components.items():
        params.update({f"{name}::{k}": v for k, v in spec.parameters.items()})
    ctrl = sc.calibration["controller"]
    params.update({f"{ctrl}::J0[{i}]": float(v) for i, v in enumerate(J0.reshape(-1), 1)})
    pd = [f"path::Pd[{i}]" for i in range(1, 6)]
    pa = [f"plant::Pa[{i}]" for i in range(1, 6)]
    rows: list[list[float]] = []
    with ecospy.EcosSimulationStructure() as ss:
        for name, spec in sc.components.items():
            ss.add_model(name, str(spec.fmu))
        for c in sc.connections:
            if c.delayed:
                raise ValueError(f"{c.source}.{c.output}: ecospy has no delayed connections")
            ss.make_real_connection(f"{c.source}::{c.output}", f"{c.target}::{c.input}")
        ss.add_parameter_set("scenario", params)
        with ecospy.EcosSimulation(structure=ss, step_size=sc.step) as sim:
            sim.init(sc.start, "scenario")

            def record():
                rows.append([sim.get_real(v) for v in pd + pa])

            record()
            for _ in range(sc.n_steps):
                sim.step()
                record()
            sim.terminate()
    data = np.array(rows)
    return {"time": sc.start + sc.step * np.arange(len(rows)), "path.Pd": data[:, :5],
            "plant.Pa": data[:, 5:]}


def lost_at(results: dict[str, np.ndarray], limit_mm: float) -> float | None:
    """First time (s) the position error |Pd - Pa| exceeds ``limit_mm`` (or is not finite)."""
    e = np.linalg.norm(results["path.Pd"][:, :3] - results["plant.Pa"][:, :3], axis=1) * 1e3
    bad = np.flatnonzero(~(e <= limit_mm))
    return float(results["time"][bad[0]]) if len(bad) else None


def foreign_rows(limit_mm: float, stop: float | None = None) -> list[dict[str, Any]]:
    """Both scenarios under our master and under ecospy (ideal plant: Pa is the true pose);
    [] when ecospy is not installed."""
    ecospy = load_ecospy()
    if ecospy is None:
        return []
    rows = []
    for name in SCENARIOS:
        sc, mine, J0 = ours(name, stop)
        wall = time.perf_counter()
        res = run_ecospy(sc, J0, ecospy)
        theirs = summarize(res)
        rows.append({
            "scenario": name, "stop_s": sc.stop,
            "ours_position_rmse_mm": mine.get("position_rmse_mm"),
            "ecospy_position_rmse_mm": theirs.get("position_rmse_mm"),
            "ecospy_position_max_mm": theirs.get("position_max_mm"),
            "ecospy_lost_at_s": lost_at(res, limit_mm),
            "ecospy_version": version("ecospy"),
            "ecospy_wall_time_s": round(time.perf_counter() - wall, 2)})
    return rows
