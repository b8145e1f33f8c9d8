"""End-to-end: ``znn-cosim run circle_noisy`` as a user runs it, seeds 0..4 (the rule: the
first five), each scored against the true pose in summary.json."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


@pytest.mark.parametrize("seed", range(5))
def test_cli_noisy_circle_tracks_the_true_pose(tmp_path, seed):
    out = tmp_path / "run"
    proc = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", "circle_noisy",
                           "--set", f"plant.seed={seed}", "--no-rerun", "--no-mcap",
                           "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok"
    assert summary["parameters"]["plant"]["seed"] == seed
    assert summary["position_rmse_mm"] <= 0.5
    # the figure is the true pose's: the run's scenario names plant.Pa_true as actual
    assert 'actual = "plant.Pa_true"' in (out / "scenario.toml").read_text()
