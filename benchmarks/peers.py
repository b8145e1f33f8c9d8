"""Other masters' loops on our scenarios, for the benchmarks that time them beside ours."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from orchestrator.cosim.scenario import Scenario


def ecospy_loop(ecospy, sc: Scenario, j0: np.ndarray | None) -> float:
    """Wall time (s) of ecospy (a C++ master) stepping ``sc``'s FMUs to its stop time, set
    up outside the timer. ``j0``: the J(0) our run calibrates, given as a parameter
    (ecospy has no calibration step)."""
    params: dict[str, object] = {}
    for name, spec in sc.components.items():
        params.update({f"{name}::{k}": v for k, v in spec.parameters.items()})
    if j0 is not None and sc.calibration:
        ctrl = sc.calibration["controller"]
        params.update({f"{ctrl}::J0[{i}]": float(v) for i, v in enumerate(j0.reshape(-1), 1)})
    with ecospy.EcosSimulationStructure() as ss:
        for name, spec in sc.components.items():
            ss.add_model(name, str(spec.fmu))
        for c in sc.connections:
            ss.make_real_connection(f"{c.source}::{c.output}", f"{c.target}::{c.input}")
        ss.add_parameter_set("scenario", params)
        with ecospy.EcosSimulation(structure=ss, step_size=sc.step) as sim:
            sim.init(sc.start, "scenario")
            t0 = time.perf_counter()
            sim.step(sc.n_steps)
            wall = time.perf_counter() - t0
            sim.terminate()
    return wall


def ecospy_null_us(ecospy, fmu: Path, ticks: int = 20000) -> float:
    """Per-tick cost (us) of ecospy stepping 4 do-nothing FMUs ``fmu`` (``null_fmu``) in a
    ring, 6 values a link: the ring ``null_fmu.master_alone_us`` times for ours."""
    with ecospy.EcosSimulationStructure() as ss:
        for i in range(4):
            ss.add_model(f"u{i}", str(fmu))
        for i in range(4):
            for k in range(1, 7):
                ss.make_real_connection(f"u{i}::y[{k}]", f"u{(i + 1) % 4}::u[{k}]")
        with ecospy.EcosSimulation(structure=ss, step_size=1e-3) as sim:
            sim.init(0.0)
            t0 = time.perf_counter()
            sim.step(ticks)
            wall = time.perf_counter() - t0
            sim.terminate()
    return wall / ticks * 1e6
