"""Hostile input to the ``znn-cosim`` command: one message and exit 2 for any input problem,
exit 1 for a failed run, never a traceback (unless --debug), never a user's file touched."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from orchestrator.run.runner import LOCK_NAME
from tests.input_errors import assert_input_error

ROOT = Path(__file__).resolve().parents[2]


def cli(*args: str, timeout: float = 300, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT, **kw)



# --- the scenario file itself -------------------------------------------------------------
@pytest.mark.parametrize("command", ["run", "validate", "info"])
def test_a_folder_as_scenario_is_an_input_error(command, tmp_path):
    proc = cli(command, str(tmp_path))
    assert_input_error(proc, "is a folder, not a scenario file")


@pytest.mark.parametrize("command", ["run", "validate", "info"])
def test_a_binary_file_as_scenario_is_an_input_error(command, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"\xff\xfe[simulation]\x00")
    proc = cli(command, str(bad))
    assert_input_error(proc, "not a UTF-8 text file")


def test_a_binary_sweep_spec_is_an_input_error(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"\xff\xfe")
    assert_input_error(cli("sweep", str(bad), "--out", str(tmp_path / "o")),
                       "not a UTF-8 text file")
    assert_input_error(cli("sweep", str(tmp_path), "--out", str(tmp_path / "o")), "folder")
    assert not (tmp_path / "o").exists()


# --- the time grid ------------------------------------------------------------------------
@pytest.mark.parametrize("value, words", [
    ("nan", "--stop-time nan: must be a finite number"),
    ("inf", "--stop-time inf: must be a finite number"),
    ("-1", "stop = -1.0 must be > start = 0.0"),
    ("0", "stop = 0.0 must be > start = 0.0"),
    ("1e10", "steps is more than the 1e+12 a run may have"),
])
def test_bad_stop_time_is_an_input_error(value, words, tmp_path):
    out = tmp_path / "never"
    proc = cli("run", "--stop-time", value, "--out", str(out), "-q")
    assert_input_error(proc, words)
    assert not out.exists()


def test_a_tiny_step_is_refused_with_the_step_count(tmp_path):
    text = (ROOT / "scenarios" / "paper_circle.toml").read_text()
    sc = tmp_path / "tiny.toml"
    sc.write_text(text.replace("step = 0.001", "step = 1e-300")
                  .replace('"../fmus/', f'"{ROOT}/fmus/'))
    proc = cli("validate", str(sc))
    assert_input_error(proc, "2e+301 steps is more than the 1e+12")


# --- the run folder -----------------------------------------------------------------------
def test_out_that_is_a_file_or_under_one_is_an_input_error(tmp_path):
    f = tmp_path / "afile"
    f.write_text("mine")
    assert_input_error(cli("run", "--stop-time", "0.01", "--out", str(f), "-q"),
                       "is a file, not a folder")
    assert_input_error(cli("run", "--stop-time", "0.01", "--out", str(f / "x"), "-q"),
                       f"cannot be created: {f} is a file")
    assert f.read_text() == "mine"


def test_a_non_empty_out_is_refused_and_overwrite_spares_other_files(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "summary.json").write_text("{}")
    proc = cli("run", "--stop-time", "0.01", "--out", str(out), "-q", "--no-rerun",
               "--no-mcap")
    assert_input_error(proc, "is not empty (notes.txt, summary.json)", "--overwrite")
    assert (out / "summary.json").read_text() == "{}"
    proc = cli("run", "--stop-time", "0.01", "--out", str(out), "-q", "--no-rerun",
               "--no-mcap", "--overwrite")
    assert proc.returncode == 0, proc.stderr
    assert json.loads((out / "summary.json").read_text())["steps"] == 10
    assert (out / "notes.txt").read_text() == "mine"
    assert not (out / LOCK_NAME).exists()


def test_a_folder_in_use_is_refused_even_with_overwrite(tmp_path):
    out = tmp_path / "busy"
    out.mkdir()
    (out / LOCK_NAME).write_text(f"{os.getpid()}\n")  # a live process holds it
    for extra in ((), ("--overwrite",)):
        proc = cli("run", "--stop-time", "0.01", "--out", str(out), "-q", *extra)
        assert_input_error(proc, f"is in use by another run (process {os.getpid()})")
    assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]


def test_a_stale_lock_needs_overwrite(tmp_path):
    out = tmp_path / "stale"
    out.mkdir()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    (out / LOCK_NAME).write_text(dead + "\n")
    proc = cli("run", "--stop-time", "0.01", "--out", str(out), "-q", "--no-rerun",
               "--no-mcap")
    assert_input_error(proc, f"lock of a run that did not finish (process {dead})")
    proc = cli("run", "--stop-time", "0.01", "--out", str(out), "-q", "--no-rerun",
               "--no-mcap", "--overwrite")
    assert proc.returncode == 0, proc.stderr
    assert not (out / LOCK_NAME).exists()


def test_two_runs_into_one_folder_at_once_one_is_refused(tmp_path):
    out = tmp_path / "race"
    args = [sys.executable, "-m", "orchestrator.cli", "run", "--stop-time", "0.5", "--out",
            str(out), "-q"]
    procs = [subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    codes = sorted(code for code, _ in results)
    assert codes == [0, 2], results
    refused = next(err for code, err in results if code == 2)
    assert "in use by another run" in refused or "is not empty" in refused, refused
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["steps"] == 500
    assert not (out / LOCK_NAME).exists()


# --- broken FMUs given to info ------------------------------------------------------------
def test_info_on_broken_fmus_is_an_input_error(tmp_path):
    not_zip = tmp_path / "NotZip.fmu"
    not_zip.write_text("hello")
    assert_input_error(cli("info", str(not_zip)), "not an FMU (not a zip archive)")
    no_md = tmp_path / "NoMd.fmu"
    with zipfile.ZipFile(no_md, "w") as z:
        z.writestr("binaries/readme.txt", "x")
    assert_input_error(cli("info", str(no_md)), "modelDescription.xml")
    assert_input_error(cli("info", str(tmp_path / "Missing.fmu")), "FMU not found")


def test_debug_shows_the_traceback(tmp_path):
    not_zip = tmp_path / "NotZip.fmu"
    not_zip.write_text("hello")
    proc = cli("--debug", "info", str(not_zip))
    assert proc.returncode != 0 and "Traceback" in proc.stderr


# --- a foreign FMU missing its binaries or resources --------------------------------------
def strip_fmu(src: Path, dst: Path, drop: str) -> Path:
    """A copy of FMU ``src`` without the entries under ``drop``."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            if not item.filename.startswith(drop):
                zout.writestr(item, zin.read(item))
    return dst


def swapped_scenario(tmp_path: Path, fmu: Path) -> Path:
    """The paper circle with its path generator replaced by ``fmu``."""
    text = (ROOT / "scenarios" / "paper_circle.toml").read_text()
    text = text.replace('"../fmus/Path.fmu"', f'"{fmu}"').replace('"../fmus/', f'"{ROOT}/fmus/')
    sc = tmp_path / "swapped.toml"
    sc.write_text(text)
    return sc


@pytest.mark.parametrize("fmu, drop, words", [
    ("python/Path.fmu", "resources/",
     "without its resources (resources/slavemodule.txt is missing)"),
    ("python/Path.fmu", "binaries/",
     "has no binary for this platform (binaries/linux64/Path.so is missing)"),
    ("python/Path.fmu", "binaries/linux64/", "binaries/linux64/Path.so is missing"),
    ("Path.fmu", "binaries/", "binaries/linux64/Path.so is missing"),   # native C
])
def test_an_fmu_without_binaries_or_resources_is_refused(fmu, drop, words, tmp_path,
                                                         project_fmus):
    if fmu.startswith("python/"):  # the pythonfmu build is made on demand, not by default
        from components.fmu.build import ensure_built

        ensure_built(["Path"], project_fmus / "python", flavour="python")
    broken = strip_fmu(project_fmus / fmu, tmp_path / "Path.fmu", drop)
    sc = swapped_scenario(tmp_path, broken)
    proc = cli("validate", str(sc))
    assert_input_error(proc, "component 'path'", words)
    # exactly one problem: no follow-on errors about the connections of "path"
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    out = tmp_path / "never"
    assert_input_error(cli("run", str(sc), "--out", str(out), "-q"), words)
    assert not out.exists()


def test_a_native_fmu_needs_no_resources(tmp_path, project_fmus):
    """Only a PythonFMU loads code from resources/: a C FMU without them still runs."""
    broken = strip_fmu(project_fmus / "Path.fmu", tmp_path / "Path.fmu", "resources/")
    sc = swapped_scenario(tmp_path, broken)
    proc = cli("run", str(sc), "--stop-time", "0.05", "--out", str(tmp_path / "run"), "-q",
               "--no-rerun", "--no-mcap")
    assert proc.returncode == 0, proc.stderr


# --- a failing model: the same message in-process and through FMUs ------------------------
@pytest.mark.parametrize("inprocess", [False, True])
def test_a_diverging_controller_names_unit_time_and_cause(inprocess, tmp_path):
    out = tmp_path / "diverged"
    proc = cli("run", "paper_circle", "--stop-time", "0.5", "--set", "controller.gamma=1e300",
               "--out", str(out), "-q", *(["--inprocess"] if inprocess else []))
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr and "RuntimeWarning" not in proc.stderr
    first = proc.stderr.splitlines()[0]
    # unit, FMI function, time, then the cause: the native FMU's outputs turn non-finite,
    # the Python model raises
    assert first.startswith("error: controller: fmi2GetReal returned "), first
    assert "at t = 0.001 s: " in first, first
    cause = "SVD did not converge" if inprocess else "non-finite values in qdot[1]"
    assert cause in proc.stderr, proc.stderr
    assert json.loads((out / "summary.json").read_text())["status"] == "error"


# --- Ctrl-C and SIGTERM at any moment of the setup ----------------------------------------
@pytest.mark.parametrize("delay", [0.1, 0.2, 0.3, 1.0, 2.0, 3.0])
def test_ctrl_c_during_setup_leaves_nothing_behind(delay, tmp_path):
    import signal
    import time

    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "run"
    env = {**os.environ, "TMPDIR": str(tmp)}
    # long enough that the native loop is still running at the last delay on a fast
    # machine (10 s of simulated time took under 3 s, 200 s about 4 s); --every keeps the
    # files small
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", "--out", str(out),
                             "-q", "--stop-time", "2000", "--every", "1000"], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    if proc.poll() is not None:
        pytest.skip(f"the run ended within {delay} s, before the signal")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    if ("Traceback" in err or "Fatal Python error" in err) and not re.search(
            r'orchestrator/cli\.py", line \d+, in _?main\b', err):
        # Python's own handling, no frame of the CLI's main(), which takes Ctrl-C over
        pytest.skip("the signal came before the CLI's main() started")
    assert proc.returncode == 130, err  # 0: the signal was lost (the run went on to its end)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert err.startswith("interrupted"), err
    assert list(tmp.iterdir()) == [], "temporary FMU folders left behind"
    if out.exists():  # the run had started: its files are kept, and closed
        assert json.loads((out / "summary.json").read_text())["error"] == "interrupted"
        assert not (out / LOCK_NAME).exists()


# a Ctrl-C that lands while numpy's C core imports datetime: raised there, numpy turned it
# into "ImportError: PyCapsule_Import could not import module ..." (exit 1)
SIGINT_INSIDE_AN_IMPORT = """
import importlib.abc, os, signal, sys
class SignalOnImport(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name == "datetime":
            os.kill(os.getpid(), signal.SIGINT)
        return None
sys.meta_path.insert(0, SignalOnImport())
from orchestrator.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_ctrl_c_inside_an_import_is_acted_on_after_it(tmp_path):
    proc = subprocess.run([sys.executable, "-c", SIGINT_INSIDE_AN_IMPORT, "run", "--out",
                           str(tmp_path / "run"), "-q", "--no-rerun", "--no-mcap"], cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 130, proc.stderr
    assert proc.stderr.strip() == "interrupted", proc.stderr
    assert not (tmp_path / "run").exists()


def test_a_run_started_with_ctrl_c_ignored_ignores_it_throughout(tmp_path):
    # as a background job of a script starts it: the run loop used to take Ctrl-C up anyway
    import signal
    import time

    launcher = ("import runpy, signal, sys; signal.signal(signal.SIGINT, signal.SIG_IGN); "
                "sys.argv[0] = 'znn-cosim'; runpy.run_module('orchestrator.cli', "
                "run_name='__main__')")
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-c", launcher, "run", "--out", str(out), "-q",
                             "--stop-time", "300", "--every", "1000", "--no-rerun"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for _ in range(300):  # wait until the run has claimed its folder (its lock file)
        if (out / LOCK_NAME).exists() or proc.poll() is not None:
            break
        time.sleep(0.01)
    time.sleep(0.3)
    if proc.poll() is not None:
        pytest.skip("the run ended before the signal")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    assert json.loads((out / "summary.json").read_text())["status"] == "ok"


def test_temporary_fmu_folders_are_removed_after_success_and_failure(tmp_path):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    ok = cli("run", "--stop-time", "0.05", "--out", str(tmp_path / "a"), "-q", env=env)
    assert ok.returncode == 0, ok.stderr
    failed = cli("run", "--stop-time", "0.5", "--set", "controller.gamma=1e300", "--out",
                 str(tmp_path / "b"), "-q", env=env)
    assert failed.returncode == 1, failed.stderr
    assert list(tmp.iterdir()) == []


def test_sigterm_during_setup_exits_143_and_leaves_nothing_behind(tmp_path):
    import signal
    import time

    tmp = tmp_path / "tmp"
    tmp.mkdir()
    out = tmp_path / "run"
    env = {**os.environ, "TMPDIR": str(tmp)}
    # a run long enough that the signal lands in it even where the default run (its
    # writer child started before the set-up) takes under a second
    proc = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run", "--out", str(out),
                             "-q", "--stop-time", "2000", "--every", "1000"], cwd=ROOT,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert err.startswith("terminated") and len(err.strip().splitlines()) == 1, err
    assert list(tmp.iterdir()) == []
    assert not out.exists() or not (out / LOCK_NAME).exists()


# --- sweeps: names are checked before anything runs ---------------------------------------
def test_a_sweep_with_a_misspelled_name_is_refused_before_it_runs(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text('scenario = "paper_circle"\nstop_time = 0.05\n'
                    'series = ["plant.Paa", "time"]\n'
                    '[set]\n"controler.p" = 3\n'
                    '[axes]\n"controller.gamam" = [1.0, 5.0]\n"controller.gamma" = [1.0, -1.0]\n')
    out = tmp_path / "out"
    proc = cli("sweep", str(spec), "--out", str(out), "-q")
    assert_input_error(proc, "3 problem(s)",
                       "controller.gamam: unknown parameter of ZnnController in paper_circle",
                       "controler.p: unknown component in paper_circle (known: controller,",
                       "series 'plant.Paa': not an output port")
    assert not out.exists()
    spec.write_text('scenario = "paper_circle"\nstop_time = nan\n'
                    '[axes]\n"controller.gamma" = [1.0]\n')
    assert_input_error(cli("sweep", str(spec), "--out", str(out), "-q"),
                       "--stop-time nan: must be a finite number")
    assert not out.exists()


# --- runs that finish but mean nothing ----------------------------------------------------
def test_bellows_on_their_limits_are_reported(tmp_path):
    out = tmp_path / "sat"
    proc = cli("run", "--stop-time", "3", "--out", str(out), "-q", "--no-rerun", "--no-mcap",
               "--set", "plant.q_min=0.1899", "--set", "plant.q_max=0.2101")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["saturated_fraction"] > 0.9
    assert any("was on its limit" in w for w in summary["warnings"])
    assert "1 plausibility warning(s)" in proc.stdout
    assert f"{summary['saturated_fraction']:.1%} of the time" in proc.stdout
    assert proc.stderr.startswith("warning: a bellow was on its limit (q_min or q_max) for")


def test_a_huge_error_after_the_transient_is_reported(tmp_path):
    out = tmp_path / "far"
    proc = cli("run", "--stop-time", "3", "--out", str(out), "-q", "--no-rerun", "--no-mcap",
               "--set", "plant.q_max=100", "--set", "controller.gamma=50",
               "--set", "controller.xi=100")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    late = summary["position_max_after_transient_mm"]
    assert late > 100 and summary["transient_s"] == 1.5
    assert f"(after t = 1.5 s: {late:.6g} mm)" in proc.stdout
    assert "the position error after the transient (t >= 1.5 s) reaches" in proc.stderr


def test_a_normal_run_has_no_warning_and_prints_the_late_error(tmp_path):
    out = tmp_path / "fine"
    proc = cli("run", "--stop-time", "0.5", "--out", str(out), "-q", "--no-rerun", "--no-mcap")
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["warnings"] == [] and summary["saturated_fraction"] == 0.0
    # the maximum over the whole run is the t = 0 offset; after 0.25 s it is smaller
    assert summary["position_max_after_transient_mm"] < summary["position_max_mm"]


@pytest.mark.parametrize("sets, words", [
    (["plant.q_min=0.19"], "q_min (0.19) < q0[i] < q_max (0.28) m"),   # q0 has a 0.19
    (["plant.q_min=0"], "q_min = 0.0 is out of range"),
    (["plant.q_min=0.3"], "q_max = 0.28 is out of range: allowed q_max > q_min (0.3)"),
])
def test_implausible_bellow_limits_are_refused(sets, words, tmp_path):
    args = [a for s in sets for a in ("--set", s)]
    proc = cli("validate", "paper_circle", *args)
    assert_input_error(proc, words)
    assert "np.float64" not in proc.stderr


@pytest.mark.parametrize("ref, words", [
    ("plant.q0[9]", "plant.q0[9]: index 9 is out of range (q0 has q0[1]..q0[6])"),
    ("plant.q[9]", "plant.q[9]: output of CabinRobot, not a parameter: index 9 is out of "
                   "range (q has q[1]..q[6])"),
    ("plant.q", "plant.q: output of CabinRobot, not a parameter (parameters: b0, d,"),
])
def test_a_wrong_element_or_port_gives_the_valid_range(ref, words):
    assert_input_error(cli("validate", "paper_circle", "--set", f"{ref}=0.2"), words)


def test_a_connection_past_a_port_end_gives_the_valid_range(tmp_path):
    text = (ROOT / "scenarios" / "paper_circle.toml").read_text()
    text = text.replace('"plant.q" = "controller.q"', '"plant.q[9]" = "controller.q[1]"')
    sc = tmp_path / "q9.toml"
    sc.write_text(text.replace('"../fmus/', f'"{ROOT}/fmus/'))
    assert_input_error(cli("validate", str(sc)),
                       "CabinRobot has no port plant.q[9]: index 9 is out of range "
                       "(q has q[1]..q[6])")


def test_build_prints_each_fmu_once(fmu_dir, python_fmu_dir, project_fmus, tmp_path):
    from components.fmu.build import ensure_built
    from tests.conftest import copy_builds

    ensure_built(out_dir=project_fmus / "fmi3", flavour="fmi3")
    out = tmp_path / "fmus"  # this session's builds copied in: the build compiles nothing
    copy_builds(fmu_dir, out, ("", "python"))
    copy_builds(project_fmus, out, ("fmi3",))
    fmu_dir = out
    proc = cli("build", "--out", str(fmu_dir))
    assert proc.returncode == 0, proc.stderr
    from components import REGISTRY

    paths = [ln.split(": ", 1)[0] for ln in proc.stdout.splitlines() if ln.strip()]
    assert len(paths) == len(set(paths)), proc.stdout   # no FMU printed twice
    for name in REGISTRY:  # the native (or pythonfmu) one and the one under python/
        assert {str(fmu_dir / f"{name}.fmu"), str(fmu_dir / "python" / f"{name}.fmu")} \
            <= set(paths), proc.stdout



@pytest.mark.parametrize("command", [["paper", "--quick"], ["compare", "--quick"],
                                     ["sweep", "scenarios/sweeps/gamma_activation.toml"]])
def test_a_study_refuses_an_out_that_is_a_file_before_it_runs(command, tmp_path):
    f = tmp_path / "afile"
    f.write_text("mine")
    proc = cli(*command, "--out", str(f), "-q", timeout=60)
    assert_input_error(proc, "is a file, not a folder")
    assert f.read_text() == "mine"
