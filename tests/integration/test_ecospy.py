"""A standard FMI master (ecospy, the C++ Ecos engine) drives our FMUs through the causal
scenario exactly as the scenario file wires it, and tracks like our own master.

ecospy's fixed-step algorithm hands every unit the values of the previous communication
point (no feedthrough ordering), so this is the Jacobi case the causal formulation is for.
STOP: 2 s of the 20 s circle (the full circle takes about 40 s per master here) keeps each
test near 10 s and is five times the 0.4 s at which the paper formulation diverges under
ecospy.
"""

from __future__ import annotations

import numpy as np
import pytest

from orchestrator.cosim.scenario import Scenario, load_scenario
from orchestrator.run.session import Simulation, summarize
from tests.ecospy_loader import load_ecospy

STOP = 2.0  # s


_ecospy = load_ecospy


def ours(name: str) -> tuple[Scenario, dict, np.ndarray]:
    """The scenario, our master's summary and the calibrated J(0)."""
    sc = load_scenario(name, stop_time=STOP)
    with Simulation(sc) as sim:
        sim.run()
        return sc, sim.summary(), sim.calibrated_J0.copy()


def run_ecospy(sc: Scenario, J0: np.ndarray) -> dict[str, np.ndarray]:
    """The scenario's components, parameters and connections under ecospy (J0 given to the
    calibrated controller); Pd and Pa recorded at every communication point."""
    ecospy = _ecospy()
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
            assert not c.delayed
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


def test_causal_circle_under_ecospy_tracks_like_our_master():
    _ecospy()
    sc, mine, J0 = ours("paper_circle_causal")
    res = run_ecospy(sc, J0)
    theirs = summarize(res)
    assert len(res["time"]) == mine["samples"]
    assert np.all(np.isfinite(res["plant.Pa"]))
    assert theirs["position_rmse_mm"] == pytest.approx(mine["position_rmse_mm"], rel=0.10)


def test_paper_formulation_under_ecospy_does_not_track():
    """The counterpart: Eq. 26 fed with the plant's Pa_dot for the same tick's qdot needs
    feedthrough ordering, which ecospy does not do (it diverges near t = 0.4 s)."""
    _ecospy()
    sc, mine, J0 = ours("paper_circle")
    theirs = summarize(run_ecospy(sc, J0))
    assert mine["position_rmse_mm"] < 1.0
    assert not theirs["position_rmse_mm"] < 10 * mine["position_rmse_mm"]  # NaN: no tracking
