"""A CLI run's memory does not grow with its length: the master hands blocks to the sinks
and keeps a window, not the history (peak RSS of two runs, 10x apart in length)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from orchestrator.cosim.scenario import FMU_DIR, load_scenario

ROOT = Path(__file__).resolve().parents[2]

# Path and Disturbance: native FMUs with 15 outputs, so 120k ticks take seconds
SCENARIO = f"""
[simulation]
start = 0.0
stop = 60.0
step = 0.005

[components.path]
fmu = "{FMU_DIR}/Path.fmu"
[components.path.parameters]
shape = "circle"
size = 0.05
duration = 20.0

[components.noise]
fmu = "{FMU_DIR}/Disturbance.fmu"
[components.noise.parameters]
kind = "gaussian"

[logging]
every = 1000
"""


def peak_rss_kb(scenario: Path, stop: float, out: Path) -> int:
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", str(scenario),
                             "--stop-time", str(stop), "-q", "--out", str(out)], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(proc.pid, 0)
    assert status == 0, proc.stderr.read().decode()
    return usage.ru_maxrss  # KB on Linux


def test_peak_memory_does_not_grow_with_the_run_length(tmp_path):
    scenario = tmp_path / "long.toml"
    scenario.write_text(SCENARIO)
    load_scenario(scenario)  # builds the FMUs if needed, outside the measured runs
    short = peak_rss_kb(scenario, 60.0, tmp_path / "short")     # 12 001 ticks
    long = peak_rss_kb(scenario, 600.0, tmp_path / "long")      # 120 001 ticks
    signals = 15
    history_kb = 8 * signals * (120_001 - 12_001) / 1024        # what keeping would add
    assert history_kb > 12_000
    assert long - short < 0.2 * history_kb, (short, long, history_kb)
    for run in ("short", "long"):
        assert (tmp_path / run / "run.mcap").stat().st_size > 0
        assert (tmp_path / run / "summary.json").exists()
