"""KalmanZnnController on the lightly damped MuJoCo arm (the default MujocoCabinRobot,
least-damped mode near 4.8 Hz, zeta 0.15), through the native FMUs: the 20 s circle and
the paper's clover within 1 mm of true-pose position RMSE, where the causal ZNN loses the
path. The clover runs through the CLI, with the overrides as a user types them."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from orchestrator.run.session import Simulation

pytest.importorskip("mujoco", reason="MuJoCo is an optional extra: pip install '.[mujoco]'")


def test_circle_on_the_lightly_damped_arm_within_1_mm():
    with Simulation.load("mujoco_circle") as sim:
        sim.run()
        s = sim.summary()
        models = {u.model_name for u in sim.master.units}
        kinds = {type(u).__name__ for u in sim.master.units}
    assert {"MujocoCabinRobot", "KalmanZnnController"} <= models and kinds == {"FmuUnit"}
    assert s["samples"] == 20001
    assert s["position_rmse_mm"] <= 1.0


def test_clover_through_the_cli_within_1_mm(tmp_path):
    out = tmp_path / "clover"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", "mujoco_circle",
                           "--set", "path.shape=clover", "--set", "path.size=0.02",
                           "--no-rerun", "--no-mcap", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok" and s["parameters"]["path"]["shape"] == "clover"
    assert s["position_rmse_mm"] <= 1.0


def test_the_causal_znn_loses_the_same_arm():
    """mujoco_circle_causal differs only in the controller: the bound above is not easy."""
    with Simulation.load("mujoco_circle_causal") as sim:
        sim.run()
        assert sim.summary()["position_rmse_mm"] > 1.0
