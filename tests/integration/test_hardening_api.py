"""Hostile use of the Python API: a clear exception, never a crash of the process."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def run_py(code: str, timeout: float = 300) -> subprocess.CompletedProcess:
    """In a child process: a regression would segfault, and must not take pytest with it."""
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


def test_every_method_of_a_closed_simulation_raises(project_fmus):
    proc = run_py("""
        from orchestrator.run.session import Simulation
        calls = {
            "time": lambda s: s.time, "step": lambda s: s.step(),
            "run_until": lambda s: s.run_until(0.05), "run": lambda s: s.run(),
            "get": lambda s: s.get("plant.Pa"), "set": lambda s: s.set("plant.qdot", 0.0),
            "results": lambda s: s.results(), "summary": lambda s: s.summary(),
            "with": lambda s: s.__enter__(),
        }
        for inprocess in (False, True):
            with Simulation.load("paper_circle", stop_time=0.1, inprocess=inprocess) as sim:
                sim.run_until(0.02)
            for name, call in calls.items():
                try:
                    call(sim)
                except RuntimeError as exc:
                    assert "the simulation is closed" in str(exc), (name, exc)
                    print("refused", name, inprocess)
                else:
                    raise AssertionError(f"{name} worked on a closed simulation")
            sim.close()  # closing twice is fine
    """)
    assert proc.returncode == 0, (proc.returncode, proc.stderr)
    assert proc.stdout.count("refused") == 18, proc.stdout
