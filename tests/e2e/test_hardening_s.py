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

from tests.input_errors import assert_input_error

ROOT = Path(__file__).resolve().parents[2]


def cli(*args: str, timeout: float = 300, env: dict | None = None,
        **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "orchestrator.cli", *args],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT,
                          env={**os.environ, **(env or {})}, **kw)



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


# --- 2. workers and sweep size are bounded ------------------------------------------------
def small_spec(tmp_path: Path, axes: str = '"controller.gamma" = [1.0]') -> Path:
    spec = tmp_path / "spec.toml"
    spec.write_text('scenario = "paper_circle"\nstop_time = 0.01\ninprocess = true\n'
                    f"[axes]\n{axes}\n")
    return spec


@pytest.mark.parametrize("workers", ["0", "-3"])
def test_sweep_workers_below_one_is_an_input_error(workers, tmp_path):
    out = tmp_path / "out"
    proc = cli("sweep", str(small_spec(tmp_path)), "--out", str(out), "-q",
               "--workers", workers)
    assert_input_error(proc, f"--workers {workers}: must be an integer >= 1")
    assert len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("command", ["paper", "compare"])
def test_study_workers_zero_is_an_input_error(command, tmp_path):
    out = tmp_path / "out"
    proc = cli(command, "--quick", "--inprocess", "--out", str(out), "--workers", "0")
    assert_input_error(proc, "--workers 0: must be an integer >= 1")
    assert not out.exists()


def test_workers_are_capped_at_the_number_of_cases(monkeypatch):
    from orchestrator.studies.sweep import SweepSpec, cases

    made = []

    class Recording(cases.ProcessPoolExecutor):
        def __init__(self, max_workers=None, **kw):
            made.append(max_workers)
            super().__init__(max_workers=max_workers, **kw)

    monkeypatch.setattr(cases, "ProcessPoolExecutor", Recording)
    spec = SweepSpec(scenario="paper_circle", stop_time=0.01, inprocess=True,
                     axes={"controller.gamma": [1.0, 5.0]})
    results = cases.run_cases(spec.expand(), workers=48, progress=False)
    assert all(r.ok for r in results), [r.message for r in results]
    assert made == [2]
    with pytest.raises(ValueError, match="workers 0: must be an integer >= 1"):
        cases.run_cases(spec.expand(), workers=0, progress=False)


def test_a_huge_sweep_is_refused_with_its_count_before_anything(tmp_path):
    # 101 x 100 = 10 100 runs; the misspelled name is reached only past the size check
    values = ", ".join(str(float(i)) for i in range(100))
    spec = small_spec(tmp_path, f'"controller.gamma" = [{values}, 100.0]\n'
                                f'"controller.gamam" = [{values}]')
    out = tmp_path / "out"
    proc = cli("sweep", str(spec), "--out", str(out), "-q", timeout=60)
    assert_input_error(proc, "10100 runs is more than the 10000 a sweep may have",
                       "--max-cases")
    assert not out.exists()
    proc = cli("sweep", str(spec), "--out", str(out), "-q", "--max-cases", "20000",
               timeout=120)
    assert_input_error(proc, "controller.gamam: unknown parameter")  # past the size check
    assert not out.exists()


def test_a_million_case_axis_is_refused_quickly(tmp_path):
    import time

    values = ", ".join(str(i) for i in range(1000))
    spec = small_spec(tmp_path, f'"controller.gamma" = [{values}]\n"controller.p" = [{values}]')
    t0 = time.perf_counter()
    proc = cli("sweep", str(spec), "--out", str(tmp_path / "out"), "-q", timeout=60)
    assert_input_error(proc, "1000000 runs is more than the 10000")
    assert time.perf_counter() - t0 < 30  # s: nothing expanded
    assert_input_error(cli("sweep", str(spec), "--max-cases", "0"), "--max-cases 0")

# --- 3. names that reach file paths; export's target --------------------------------------
def scenario_with_extra(tmp_path: Path, name_key: str) -> Path:
    """The causal circle with one more Disturbance FMU, named by the TOML key ``name_key``
    (quoted, with escapes), wired to nothing; FMU paths absolute."""
    text = (ROOT / "scenarios" / "paper_circle_causal.toml").read_text()
    text = text.replace('"../fmus/', f'"{ROOT}/fmus/').replace("stop = 20.0", "stop = 0.02")
    text = text.replace("[connections]",
                        f'[components.{name_key}]\nfmu = "{ROOT}/fmus/Disturbance.fmu"\n\n'
                        "[connections]", 1)
    path = tmp_path / "extra.toml"
    path.write_text(text)
    return path


BAD_NAMES = [  # (TOML key, the name as the message shows it)
    ('"../evil"', "'../evil'"),
    ('"a/b"', "'a/b'"),
    ('"a\\\\b"', "'a\\\\b'"),
    ('"n\\u0000ul"', "'n\\x00ul'"),
    ('"plänt"', "'plänt'"),
    ('"tab\\tname"', "'tab\\tname'"),
]


@pytest.mark.parametrize("key, shown", BAD_NAMES)
def test_a_component_name_that_reaches_a_path_is_refused(key, shown, tmp_path, project_fmus):
    scenario = scenario_with_extra(tmp_path, key)
    out = tmp_path / "out.ssp"
    for command in (["validate"], ["info"], ["run", "-q", "--out", str(tmp_path / "run")],
                    ["export", "-o", str(out)]):
        proc = cli(*command[:1], str(scenario), *command[1:])
        assert_input_error(proc, f"component {shown}", "the name")
    assert not out.exists() and not (tmp_path / "run").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["extra.toml"]  # nothing outside


def test_a_plain_extra_component_still_validates(tmp_path, project_fmus):
    # the fixture itself is sound: only the name makes the scenarios above invalid
    proc = cli("validate", str(scenario_with_extra(tmp_path, '"noise_2"')))
    assert proc.returncode == 0, proc.stderr


def test_export_onto_a_folder_is_refused_and_the_folder_kept(tmp_path, project_fmus):
    target = tmp_path / "folder.ssp"
    target.mkdir()
    (target / "keep.txt").write_text("mine")
    proc = cli("export", "paper_circle_causal", "-o", str(target))
    assert_input_error(proc, str(target), "is a folder")
    assert (target / "keep.txt").read_text() == "mine"


@pytest.mark.parametrize("kind", ["fifo", "symlink to /dev/null"])
def test_export_onto_a_non_regular_file_is_refused_and_kept(kind, tmp_path, project_fmus):
    import stat

    target = tmp_path / "special.ssp"
    if kind == "fifo":
        os.mkfifo(target)
    else:
        target.symlink_to(os.devnull)  # never /dev/null itself: an old build would delete it
    proc = cli("export", "paper_circle_causal", "-o", str(target))
    assert_input_error(proc, str(target), "not a regular file")
    mode = os.lstat(target).st_mode
    assert stat.S_ISFIFO(mode) if kind == "fifo" else stat.S_ISLNK(mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["special.ssp"]


def test_export_failing_midway_keeps_the_old_archive(tmp_path, project_fmus, monkeypatch):
    from orchestrator.cosim.scenario import load_scenario
    from orchestrator.run import export

    target = tmp_path / "old.ssp"
    target.write_bytes(b"the archive of yesterday")

    def half_written(scenario, parameters, out):
        Path(out).write_bytes(b"PK\x03\x04 half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(export, "write_ssp", half_written)
    scenario = load_scenario("paper_circle_causal", stop_time=0.02)
    with pytest.raises(OSError, match="No space left"):
        export.export_ssp(scenario, target)
    assert target.read_bytes() == b"the archive of yesterday"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.ssp"]  # no temp file left


def test_export_replaces_a_regular_file_by_a_valid_archive(tmp_path, project_fmus):
    import zipfile

    target = tmp_path / "old.ssp"
    target.write_bytes(b"the archive of yesterday")
    proc = cli("export", "paper_circle_causal", "-o", str(target), "--stop-time", "0.02")
    assert proc.returncode == 0, proc.stderr
    assert "SystemStructure.ssd" in zipfile.ZipFile(target).namelist()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["old.ssp"]
    umask = os.umask(0)
    os.umask(umask)
    assert target.stat().st_mode & 0o777 == 0o666 & ~umask  # as any new file, not private


# --- 4. malformed run folders and files nested too deeply ---------------------------------
DEEP = 50_000  # levels: far past Python's recursion limit


@pytest.mark.parametrize("text, words", [
    ("{not json", "not valid JSON"),
    ("[1, 2]", "expected a JSON object, got list"),
    ("[" * DEEP + "]" * DEEP, "nested too deeply"),
    ('{"status": "ok", "wall_time_s": "fast"}', "a field has an unexpected value"),
    ('{"status": "ok", "unit_timing": 3}', "unit_timing has an unexpected value"),
    (b"\xff\xfe{}", "not a UTF-8 text file"),
])
def test_info_on_a_malformed_summary_names_the_file(text, words, tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    path = folder / "summary.json"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    proc = cli("info", str(folder))
    assert_input_error(proc, str(path), words)
    assert len(proc.stderr.strip().splitlines()) == 1


def test_info_on_a_sound_summary_still_works(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "summary.json").write_text('{"status": "ok", "steps": 10, "step_s": 0.001, '
                                         '"wall_time_s": 0.5, "position_rmse_mm": 1.25}')
    proc = cli("info", str(folder))
    assert proc.returncode == 0, proc.stderr
    assert "position_rmse_mm: 1.25" in proc.stdout


@pytest.mark.parametrize("value", ["[" * DEEP + "]" * DEEP, "{a = " * DEEP + "1" + "}" * DEEP])
@pytest.mark.parametrize("command", ["run", "validate", "info", "export"])
def test_a_scenario_nested_too_deeply_names_the_file(value, command, tmp_path):
    scenario = tmp_path / "deep.toml"
    scenario.write_text(f"x = {value}\n")
    extra = {"run": ["-q", "--out", str(tmp_path / "o")],
             "export": ["-o", str(tmp_path / "o.ssp")]}.get(command, [])
    proc = cli(command, str(scenario), *extra)
    assert_input_error(proc, str(scenario), "nested too deeply")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["deep.toml"]


def test_a_sweep_spec_nested_too_deeply_names_the_file(tmp_path):
    spec = tmp_path / "deep.toml"
    spec.write_text("x = " + "[" * DEEP + "]" * DEEP + "\n")
    assert_input_error(cli("sweep", str(spec), "--out", str(tmp_path / "o")), str(spec),
                       "nested too deeply")
    assert not (tmp_path / "o").exists()


def test_a_set_value_nested_too_deeply_is_an_input_error(tmp_path):
    proc = cli("validate", "paper_circle_causal", "--set",
               "controller.gamma=" + "[" * DEEP + "]" * DEEP)
    assert_input_error(proc, "--set", "nested too deeply")


# --- 5. recover never makes a file worse --------------------------------------------------
@pytest.fixture(scope="module")
def finished_run(tmp_path_factory, project_fmus):
    """A real run folder of 2 s of the causal circle (run.mcap in 4 chunks of 500 ticks,
    run.rrd, summary.json)."""
    folder = tmp_path_factory.mktemp("s-run") / "run"
    proc = cli("run", "paper_circle_causal", "--stop-time", "2", "--out", str(folder), "-q")
    assert proc.returncode == 0, proc.stderr
    return folder


def killed_copy(finished: Path, dest: Path, rrd: bool = False) -> Path:
    """``finished`` as a SIGKILL leaves it: run.mcap cut at 70 % (no summary, no footer),
    no summary.json; run.rrd only with ``rrd``."""
    import shutil

    dest.mkdir()
    shutil.copy(finished / "scenario.toml", dest)
    data = (finished / "run.mcap").read_bytes()
    (dest / "run.mcap").write_bytes(data[: int(len(data) * 0.7)])
    if rrd:
        shutil.copy(finished / "run.rrd", dest)
    return dest


def mcap_messages(path: Path) -> int:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f)
        assert reader.get_summary() is not None
        return sum(1 for _ in reader.iter_messages())


def test_recover_completes_a_killed_run(finished_run, tmp_path):
    folder = killed_copy(finished_run, tmp_path / "k")
    proc = cli("recover", str(folder))
    assert proc.returncode == 0, proc.stderr
    assert 0 < mcap_messages(folder / "run.mcap") < mcap_messages(finished_run / "run.mcap")
    assert (folder / "summary.json").is_file()
    assert not list(folder.glob("*.recovering"))


def test_recover_leaves_a_complete_file_as_it_is(finished_run, tmp_path):
    folder = killed_copy(finished_run, tmp_path / "k")
    whole = (finished_run / "run.mcap").read_bytes()
    (folder / "run.mcap").write_bytes(whole)
    proc = cli("recover", str(folder))
    assert proc.returncode == 0, proc.stderr
    assert "already complete" in proc.stdout
    assert (folder / "run.mcap").read_bytes() == whole


@pytest.mark.parametrize("name", ["run.mcap", "run.rrd"])
def test_recover_refuses_garbage_and_keeps_it(name, tmp_path):
    folder = tmp_path / "g"
    folder.mkdir()
    (folder / "scenario.toml").write_text("# a scenario\n")
    garbage = os.urandom(100_000)
    (folder / name).write_bytes(garbage)
    proc = cli("recover", str(folder))
    assert_input_error(proc, str(folder / name), "left as it is")
    assert (folder / name).read_bytes() == garbage
    assert sorted(p.name for p in folder.iterdir()) == [name, "scenario.toml"]


def test_recover_refuses_an_unchunked_mcap_of_another_tool(tmp_path):
    from mcap.writer import Writer

    folder = tmp_path / "f"
    folder.mkdir()
    path = folder / "run.mcap"
    with open(path, "wb") as f:
        w = Writer(f, use_chunking=False)
        w.start(profile="", library="another-tool 1.0")
        sid = w.register_schema("s", "jsonschema", b"{}")
        cid = w.register_channel("/x", "json", sid)
        for i in range(2000):
            w.add_message(cid, log_time=i, publish_time=i, data=b'{"v": %d}' % i)
        w.finish()
    before = path.read_bytes()
    assert len(before) > 50_000
    proc = cli("recover", str(folder))
    assert_input_error(proc, str(path), "'another-tool 1.0'", "not by znn-cosim")
    assert path.read_bytes() == before
    assert not (folder / "summary.json").exists()


def test_recover_keeps_the_original_when_the_new_file_does_not_verify(finished_run, tmp_path,
                                                                      monkeypatch):
    from orchestrator.run import recover

    folder = killed_copy(finished_run, tmp_path / "k")
    before = (folder / "run.mcap").read_bytes()
    monkeypatch.setattr(recover, "mcap_complete", lambda path: None)  # nothing verifies
    with pytest.raises(RuntimeError, match="does not verify"):
        recover.recover(folder)
    assert (folder / "run.mcap").read_bytes() == before
    assert sorted(p.name for p in folder.iterdir()) == ["run.mcap", "scenario.toml"]


def test_recover_refuses_a_folder_whose_lock_names_a_live_process(finished_run, tmp_path):
    from orchestrator.run.runner import LOCK_NAME

    folder = killed_copy(finished_run, tmp_path / "k")
    before = (folder / "run.mcap").read_bytes()
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (folder / LOCK_NAME).write_text(f"{live.pid}\n")
        proc = cli("recover", str(folder))
        assert_input_error(proc, str(folder), f"a live run holds it (process {live.pid}")
        assert (folder / "run.mcap").read_bytes() == before
    finally:
        live.kill()
        live.wait()
    # the same lock, its process gone: stale, does not block
    proc = cli("recover", str(folder))
    assert proc.returncode == 0, proc.stderr
    assert mcap_messages(folder / "run.mcap") > 0


def test_recover_refuses_while_a_real_run_writes(tmp_path, project_fmus):
    import signal
    import time

    from orchestrator.run.runner import LOCK_NAME

    folder = tmp_path / "live"
    # 2000 s simulated (every 100th tick logged): it is still running long after the
    # recover below, however fast this machine is (60 s could end before recover starts)
    run = subprocess.Popen([sys.executable, "-m", "orchestrator.cli", "run",
                            "paper_circle_causal", "--stop-time", "2000", "--every", "100",
                            "--no-rerun", "--out", str(folder), "-q"], cwd=ROOT,
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.monotonic()
        mcap = folder / "run.mcap"
        while not (mcap.exists() and mcap.stat().st_size > 100_000):
            assert run.poll() is None, run.stderr.read()
            assert time.monotonic() - t0 < 120, "the run wrote nothing"
            time.sleep(0.2)
        assert (folder / LOCK_NAME).read_text().strip() == str(run.pid)
        proc = cli("recover", str(folder))
        assert_input_error(proc, "a live run holds it", str(run.pid))
        assert not (folder / "summary.json").exists()
    finally:
        run.send_signal(signal.SIGTERM)
        _, err = run.communicate(timeout=60)
    assert run.returncode == 143, err
    assert not (folder / LOCK_NAME).exists()  # removed at the end of the run


def test_two_recovers_at_once_the_second_is_refused(finished_run, tmp_path):
    import fcntl

    folder = killed_copy(finished_run, tmp_path / "k")
    before = (folder / "run.mcap").read_bytes()
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)  # what a first recover holds
        proc = cli("recover", str(folder))
        assert_input_error(proc, str(folder), "another recover is working on it")
        assert (folder / "run.mcap").read_bytes() == before
    finally:
        os.close(fd)
    assert cli("recover", str(folder)).returncode == 0


def test_recover_refuses_a_file_with_no_complete_chunk(finished_run, tmp_path):
    folder = tmp_path / "k"
    folder.mkdir()
    data = (finished_run / "run.mcap").read_bytes()
    (folder / "run.mcap").write_bytes(data[:4000])  # the header and part of the first chunk
    proc = cli("recover", str(folder))
    assert_input_error(proc, str(folder / "run.mcap"), "no complete chunk")
    assert (folder / "run.mcap").read_bytes() == data[:4000]
    assert sorted(p.name for p in folder.iterdir()) == ["run.mcap"]


# --- 6. the Python API --------------------------------------------------------------------
def run_py(code: str, timeout: float = 300) -> subprocess.CompletedProcess:
    """In a child process: a unit left broken must not take pytest with it."""
    import textwrap

    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, timeout=timeout, cwd=ROOT)


@pytest.mark.parametrize("overrides", ["'x'", "['controller.gamma', 3]", "{3: 1.0}"])
def test_load_with_overrides_not_a_mapping_names_the_argument(overrides, project_fmus):
    proc = run_py(f"""
        from orchestrator.run.session import Simulation
        try:
            Simulation.load("paper_circle_causal", overrides={overrides})
        except TypeError as exc:
            print("TypeError:", exc)
    """)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("TypeError: overrides"), proc.stdout
    assert "component.parameter" in proc.stdout


@pytest.mark.parametrize("inprocess", [False, True])
def test_set_on_an_output_raises_and_the_simulation_goes_on(inprocess, project_fmus):
    proc = run_py(f"""
        import numpy as np
        from orchestrator.run.session import Simulation

        with Simulation.load("paper_circle_causal", stop_time=0.1,
                             inprocess={inprocess}) as sim:
            sim.run_until(0.02)
            before = sim.get("plant.Pa").copy()
            for ref in ("plant.Pa", "plant.Pa[1]", "controller.gamma"):
                try:
                    sim.set(ref, 1.0)
                except ValueError as exc:
                    print("refused", ref, "|", exc)
                else:
                    raise AssertionError(ref + " was set")
            assert np.array_equal(sim.get("plant.Pa"), before)
            sim.set("plant.attitude", [0.0, 0.0, 0.01])  # an input: still settable
            sim.run()
            print("ran to", round(sim.time, 6), np.isfinite(sim.summary()["position_rmse_mm"]))
    """)
    assert proc.returncode == 0, proc.stderr
    assert "refused plant.Pa | cannot set 'plant.Pa': it is an output" in proc.stdout
    assert "refused controller.gamma | cannot set 'controller.gamma': it is a fixed " \
           "parameter" in proc.stdout
    assert "ran to 0.1 True" in proc.stdout, proc.stdout
