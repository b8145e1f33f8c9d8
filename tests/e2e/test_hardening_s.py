"""Issue [S], hardening second round: specs import nothing, sweeps and workers are bounded,
names that reach file paths are refused, `export`, `info` and `recover` never destroy or
misread a file. Real files built in each test; the CLI run as a subprocess where the exit
code matters."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def cli(*args: str, timeout: float = 300, env: dict | None = None,
        **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT,
                          env={**os.environ, **(env or {})}, **kw)


def assert_input_error(proc: subprocess.CompletedProcess, *words: str) -> None:
    """Exit 2, one message naming ``words``, and no traceback."""
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.startswith("error: "), proc.stderr
    for w in words:
        assert w in proc.stderr, (w, proc.stderr)


# --- 1. metrics come from a registry of our own -------------------------------------------
def test_a_spec_cannot_import_a_module_by_name(tmp_path):
    # a module that leaves a mark when imported: the spec must not get that far
    (tmp_path / "evil_metrics.py").write_text(
        f"open({str(tmp_path / 'imported')!r}, 'w').close()\n"
        "def run(results):\n    return {}\n")
    spec = tmp_path / "spec.toml"
    spec.write_text('scenario = "paper_circle"\nstop_time = 0.01\ninprocess = true\n'
                    'metrics = "evil_metrics:run"\n[axes]\n"controller.gamma" = [1.0]\n')
    out = tmp_path / "out"
    proc = cli("sweep", str(spec), "--out", str(out), "-q",
               env={"PYTHONPATH": f"{tmp_path}{os.pathsep}{ROOT}"})
    assert_input_error(proc, str(spec), "metrics = 'evil_metrics:run': unknown",
                       "known: compare, paper_transient")
    assert not (tmp_path / "imported").exists()
    assert not out.exists()


def test_subprocess_run_as_metrics_is_refused(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text('scenario = "paper_circle"\nstop_time = 0.01\ninprocess = true\n'
                    'metrics = "subprocess:run"\n[axes]\n"controller.gamma" = [1.0]\n')
    assert_input_error(cli("sweep", str(spec), "--out", str(tmp_path / "o"), "-q"),
                       "'subprocess:run': unknown", "compare")


def test_registered_metrics_run_in_a_sweep(tmp_path):
    from orchestrator.studies.compare.grid import METRICS
    from orchestrator.studies.sweep import check_cases, resolve, run_cases
    from orchestrator.studies.sweep.spec import load_spec

    assert METRICS == "compare"
    spec = tmp_path / "spec.toml"
    spec.write_text('scenario = "paper_circle"\nstop_time = 0.05\ninprocess = true\n'
                    'metrics = "compare"\n[axes]\n"controller.gamma" = [5.0]\n')
    cases = load_spec(spec).expand()
    check_cases(cases)
    [result] = run_cases(cases, workers=1, progress=False)
    assert result.ok, result.message
    assert result.summary["position_rmse_measured_mm"] >= 0.0  # a field only "compare" adds
    with pytest.raises(KeyError, match="known: compare, paper_transient"):
        resolve("orchestrator.studies.compare.runs:metrics")
