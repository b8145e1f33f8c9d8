"""A foreign FMU, compiled from C at test time, swapped in by changing one scenario line.

Topology (the paper circle with the path generator replaced)::

    path  [CPath.fmu, C] --Pd, Pd_dot--> controller [ZnnController.fmu] --qdot--> plant
                                          ^   ^                            [CabinRobot.fmu]
    noise [Disturbance.fmu] --zeta-------'   '---- Pa, Pa_dot, Pa_ddot, q ------'
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from orchestrator.cosim.scenario import DEFAULT_SCENARIO, FMU_DIR, check_scenario
from orchestrator.run.session import Simulation
from tests.foreign.build_c_fmu import build_c_path_fmu

pytestmark = pytest.mark.usefixtures("project_fmus")  # check_scenario builds nothing

STOP = 0.5  # s


@pytest.fixture(scope="module")
def c_path_fmu(tmp_path_factory) -> Path:
    return build_c_path_fmu(tmp_path_factory.mktemp("cfmu"))


def scenario_text(path_fmu: Path | None = None, **path_params) -> str:
    text = DEFAULT_SCENARIO.read_text().replace('"../fmus/', f'"{FMU_DIR}/')
    if path_fmu is not None:  # the one-line swap
        text = text.replace(f'fmu = "{FMU_DIR}/Path.fmu"', f'fmu = "{path_fmu}"')
        assert str(path_fmu) in text
    for key, value in path_params.items():
        text = text.replace("[components.path.parameters]",
                            f"[components.path.parameters]\n{key} = {value}")
    return text


def run(text: str, stop: float = STOP) -> tuple[Simulation, dict]:
    sim = Simulation(check_scenario(text, stop_time=stop), keep_results=True)
    try:
        sim.run()
        return sim, sim.results()
    finally:
        sim.close()


def test_c_path_fmu_swaps_in_and_matches_ours(c_path_fmu):
    _, ours = run(scenario_text())
    sim, theirs = run(scenario_text(c_path_fmu))
    assert sim.scenario.components["path"].info.model_name == "CPath"
    assert len(theirs["time"]) == int(round(STOP / 1e-3)) + 1
    # same circle in C and numpy: the closed loops agree to roundoff
    np.testing.assert_allclose(theirs["path.Pd"], ours["path.Pd"], rtol=0, atol=1e-15)
    np.testing.assert_allclose(theirs["plant.Pa"], ours["plant.Pa"], rtol=0, atol=1e-12)
    assert "path.time_out" in theirs  # the foreign FMU's extra output is recorded too


def test_port_contract_is_checked_for_the_foreign_fmu(c_path_fmu):
    text = scenario_text(c_path_fmu).replace('"path.Pd_dot" = "controller.Pd_dot"',
                                             '"path.Pd_velocity" = "controller.Pd_dot"')
    with pytest.raises(ValueError) as info:
        check_scenario(text)
    assert "CPath has no port path.Pd_velocity" in str(info.value)


def test_failing_foreign_fmu_stops_the_run_cleanly(c_path_fmu, tmp_path):
    scenario = tmp_path / "failing.toml"
    scenario.write_text(scenario_text(c_path_fmu, fail_at=0.25))
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(scenario),
                           "--stop-time", str(STOP), "--out", str(out), "-q"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stderr
    for needed in ("path", "fmi2DoStep", "fmi2Error", "t = 0.25",
                   "planted failure: fail_at = 0.25 s"):
        assert needed in proc.stderr, (needed, proc.stderr)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "error" and "fmi2DoStep" in summary["error"]
    # everything up to the failure was recorded: ticks 0..250
    assert summary["samples"] == 251
    assert summary["steps"] == 250
    log = (out / "fmu.log").read_text()
    assert "path\tError\terror\tplanted failure: fail_at = 0.25 s" in log, log


def test_foreign_fmu_failing_at_setup_exits_1_with_its_message(c_path_fmu, tmp_path):
    """CPath declares no range for duration, so only the FMU itself can reject it."""
    scenario = tmp_path / "bad_duration.toml"
    scenario.write_text(scenario_text(c_path_fmu))
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", str(scenario),
                           "--set", "path.duration=-1.0", "--out", str(out), "-q"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1, proc.stderr
    assert "path: fmi2ExitInitializationMode returned fmi2Error" in proc.stderr
    assert "duration must be > 0 s" in proc.stderr
    assert "duration must be > 0 s" in (out / "fmu.log").read_text()
