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
COMMANDS = ("run", "validate", "info", "build", "replay", "export", "recover", "paper", "sweep",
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
    # the default is the causal circle: no Pa_dot/Pa_ddot wired into the controller
    text = (out / "scenario.toml").read_text()
    assert "CausalZnnController.fmu" in text and "\"plant.Pa_dot\" =" not in text
    # validate's size figures are upper bounds within 25 % of what the run wrote
    from orchestrator.cosim.scenario import load_scenario
    from orchestrator.run.recording import log_estimate

    est = log_estimate(load_scenario(None, stop_time=0.3))
    for name, key in (("run.mcap", "mcap"), ("run.rrd", "rrd")):
        size = (out / name).stat().st_size
        assert 0.75 * est[key] < size <= est[key], (name, size, est[key])


def test_validate_reports_logs_that_do_not_fit_the_disk(tmp_path):
    text = (ROOT / "scenarios" / "paper_circle.toml").read_text()
    big = tmp_path / "big.toml"
    big.write_text(text.replace("stop = 20.0", "stop = 1e9").replace('"../fmus/',
                                                                     f'"{FMU_DIR}/'))
    proc = cli("validate", str(big))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "the logs would need 3.33 PB" in proc.stderr  # 1e12 ticks of 158 signals
    assert "1.26 PB" in proc.stdout  # the whole history: 8 bytes x 158 x 1e12
    ok = tmp_path / "nolog.toml"
    ok.write_text(big.read_text().replace("rerun = true", "rerun = false").replace(
        "mcap = true", "mcap = false"))
    proc = cli("validate", str(ok))
    assert proc.returncode == 0, proc.stdout + proc.stderr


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


def info_columns(fmu: Path) -> dict[str, tuple[str, ...]]:
    """``znn-cosim info FMU``'s port lines as port -> (type, causality, variability, units)."""
    proc = cli("info", str(fmu))
    assert proc.returncode == 0, proc.stderr
    rows = {}
    for line in proc.stdout.splitlines():
        parts = line.split(None, 4)
        if line.startswith("  ") and len(parts) == 5 and parts[4].startswith("["):
            rows[parts[0]] = (*parts[1:4], parts[4][1:parts[4].index("]")])
    return rows


def test_info_shows_type_causality_and_variability_of_every_port(tmp_path):
    """Ours (native ZnnController), a foreign C FMU, and a modelDescription with the types
    and variabilities ours do not use (absent attribute: FMI 2's default by type)."""
    from tests.fake_fmus import write_fake_fmu
    from tests.foreign.build_c_fmu import build_c_path_fmu

    ours = info_columns(FMU_DIR / "ZnnController.fmu")
    assert ours["Pa[1..5]"] == ("Real", "input", "continuous", "m, rad")
    assert ours["qdot[1..6]"] == ("Real", "output", "continuous", "m/s")
    assert ours["gamma"] == ("Real", "parameter", "fixed", "1/s")
    assert ours["p"] == ("Integer", "parameter", "fixed", "-")
    assert ours["activation"] == ("String", "parameter", "fixed", "-")
    assert ours["update_jacobian"] == ("Boolean", "parameter", "fixed", "-")
    foreign = info_columns(build_c_path_fmu(tmp_path))
    assert foreign["Pd_dot[1..5]"] == ("Real", "output", "continuous", "m/s, rad/s")
    assert foreign["shape"] == ("String", "parameter", "fixed", "-")
    assert foreign["start[1..3]"] == ("Real", "parameter", "fixed", "m")
    mixed = write_fake_fmu(tmp_path / "Mixed.fmu", "Mixed", [
        dict(name="mode", causality="input", type="Enumeration", start=1),
        dict(name="on", causality="input", type="Boolean", start="true", variability=None),
        dict(name="count", causality="output", type="Integer"),
        dict(name="gain", causality="parameter", unit="1/s", start=2.0, variability="tunable"),
        dict(name="y", causality="output", unit="m", variability=None, deps=[1]),
        dict(name="k", causality="output", unit="m", start=1.0, variability="constant")])
    assert info_columns(mixed) == {
        "mode": ("Enumeration", "input", "discrete", "-"),
        "on": ("Boolean", "input", "discrete", "-"),
        "count": ("Integer", "output", "discrete", "-"),
        "y": ("Real", "output", "continuous", "m"),
        "k": ("Real", "output", "constant", "m"),
        "gain": ("Real", "parameter", "tunable", "1/s")}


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


def test_run_and_replay_say_when_a_folder_holds_an_unfinished_run(tmp_path):
    folder = tmp_path / "killed"
    folder.mkdir()
    (folder / "scenario.toml").write_text("# a killed run\n")
    (folder / "run.rrd").write_bytes(b"")
    proc = cli("run", "--stop-time", "0.01", "--out", str(folder), "-q")
    assert proc.returncode == 2 and f"znn-cosim recover {folder}" in proc.stderr
    assert not (folder / "summary.json").exists()
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    proc = cli("replay", str(folder), env=env)
    assert "did not finish" in proc.stderr and proc.returncode == 0
    (folder / "summary.json").write_text("{}")
    assert "did not finish" not in cli("replay", str(folder), env=env).stderr
