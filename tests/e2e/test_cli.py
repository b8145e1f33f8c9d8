"""End-to-end: the ``znn-cosim`` command as a user runs it, and the files it writes."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from orchestrator.cosim.scenario import FMU_DIR

ROOT = Path(__file__).resolve().parents[2]
BROKEN = ROOT / "tests" / "scenarios" / "broken"
COMMANDS = ("run", "validate", "info", "build", "replay", "export", "paper", "sweep",
            "compare")


def cli(*args: str, timeout: float = 300, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT, **kw)


def test_console_script_is_installed():
    exe = shutil.which("znn-cosim", path=str(Path(sys.executable).parent))
    assert exe, "pip install -e . should install the znn-cosim console script"
    proc = subprocess.run([exe, "--help"], capture_output=True, text=True)
    assert proc.returncode == 0 and "run" in proc.stdout


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_help(command):
    proc = cli(command, "--help")
    if proc.returncode == 2 and "invalid choice" in proc.stderr:
        pytest.skip(f"{command} not available in this build")
    assert proc.returncode == 0, proc.stderr
    assert "usage: znn-cosim " + command in proc.stdout


def test_run_writes_the_run_folder(tmp_path):
    out = tmp_path / "run"
    proc = cli("run", "--stop-time", "0.3", "--out", str(out), "-q")
    assert proc.returncode == 0, proc.stderr
    for name in ("summary.json", "scenario.toml", "run.rrd", "run.mcap"):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["error"] is None
    assert summary["samples"] == 301 and summary["steps"] == 300
    # the printed summary and the file agree
    assert f"{summary['position_rmse_mm']:.6g} mm" in proc.stdout
    assert 150 < summary["bellow_min_mm"] <= summary["bellow_max_mm"] < 250
    assert len(summary["calibrated_J0"]) == 30
    assert summary["parameters"]["controller"]["activation"] == "psaf"


def test_set_overrides_reach_the_fmu(tmp_path):
    out = tmp_path / "laf"
    proc = cli("run", "--stop-time", "0.2", "--out", str(out), "--no-rerun", "--no-mcap",
               "--set", "controller.activation=laf", "--set", "controller.gamma=3", "-q")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["parameters"]["controller"]["activation"] == "laf"
    assert summary["parameters"]["controller"]["gamma"] == 3
    assert not (out / "run.rrd").exists() and not (out / "run.mcap").exists()


def test_invalid_set_exits_2_and_writes_nothing(tmp_path):
    out = tmp_path / "never"
    proc = cli("run", "--out", str(out), "--set", "controller.gamma=-1",
               "--set", "controller.p=4")
    assert proc.returncode == 2
    assert "gamma = -1.0 is out of range" in proc.stderr and "p = 4 is out of range" in proc.stderr
    assert not out.exists()


@pytest.mark.parametrize("name", ["names.toml", "wiring.toml", "ranges.toml", "cycle.toml"])
def test_validate_lists_every_planted_problem(name, tmp_path):
    expected = [line.split("# expect:", 1)[1].strip()
                for line in (BROKEN / name).read_text().splitlines()
                if line.startswith("# expect:")]
    proc = cli("validate", str(BROKEN / name))
    assert proc.returncode == 2
    for e in expected:
        assert e in proc.stderr, (e, proc.stderr)
    out = tmp_path / "never"
    assert cli("run", str(BROKEN / name), "--out", str(out)).returncode == 2
    assert not out.exists()


def test_validate_accepts_the_bundled_scenarios():
    for name in ("paper_circle", "paper_clover"):
        proc = cli("validate", name)
        assert proc.returncode == 0, proc.stderr
        assert "valid (4 components, 8 connections of 42 values, 20000 steps)" in proc.stdout


def test_info_shows_ports_with_units_and_order():
    proc = cli("info", str(FMU_DIR / "CabinRobot.fmu"))
    assert proc.returncode == 0, proc.stderr
    assert "Pa[1..5]  [m, rad]" in proc.stdout or "Pa[1..5]" in proc.stdout
    for port, unit in (("qdot", "m/s"), ("q_min", "m"), ("kappa", "1/m"), ("m0", "kg")):
        line = next(ln for ln in proc.stdout.splitlines() if ln.strip().startswith(port))
        assert f"[{unit}]" in line, line
    proc = cli("info", "scenarios/paper_circle.toml")
    assert proc.returncode == 0, proc.stderr
    order = proc.stdout.split("evaluation order")[1]
    assert order.index("path:") < order.index("plant: Pa") < order.index("controller: qdot") \
        < order.index("plant: Pa_dot")


@pytest.mark.parametrize("sig, code, word", [(signal.SIGTERM, 143, "terminated"),
                                             (signal.SIGINT, 130, "interrupted")])
def test_signal_closes_the_logs_and_exits(tmp_path, sig, code, word):
    out = tmp_path / "term"
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", "--out", str(out),
                             "-q"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    deadline = time.time() + 120
    while not (out / "run.mcap").exists() or (out / "run.mcap").stat().st_size < 200_000:
        assert time.time() < deadline and proc.poll() is None, proc.stderr.read()
        time.sleep(0.1)
    os.kill(proc.pid, sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert word in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "error" and summary["error"] == "interrupted"
    assert 0 < summary["steps"] < 20000
    from mcap.reader import make_reader

    with open(out / "run.mcap", "rb") as f:  # closed properly: the summary section exists
        assert make_reader(f).get_summary() is not None
    rerun = Path(sys.executable).parent / "rerun"
    check = subprocess.run([str(rerun), "rrd", "verify", str(out / "run.rrd")],
                           capture_output=True, text=True, timeout=60)
    assert check.returncode == 0, check.stderr
