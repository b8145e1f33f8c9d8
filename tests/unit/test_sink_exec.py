"""The writer child started by exec (``orchestrator.run.sink_process``), as from a process
with other threads: a fresh interpreter given a socket and a memory file, and the run and
its sinks as JSON. It writes what a forked child writes, bit for bit; a stuck one is killed
after STUCK_S; it imports no FMU machinery; nothing of it is left on any file system, even
when both processes are SIGKILLed."""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from orchestrator.run.recording import RunInfo, SignalGroup, make_run_info
from orchestrator.run.sink_process import SinkError, SinkProcess, writer_launch
from orchestrator.run.sinks import SinkSpec

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(writer_launch() is None and not hasattr(os, "memfd_create"),
                                reason="exec'd writer child: Linux only")


def small_info(width: int = 3) -> RunInfo:
    """A run of one unit with one port of ``width`` columns."""
    names = [f"y[{i + 1}]" for i in range(width)]
    return RunInfo(signals=[("u", n) for n in names], start=0.0, step=1e-3, n_ticks=10**6,
                   groups=[SignalGroup("u", "y", list(range(width)), names, ["m"] * width)],
                   models={"u": "U"}, package_version="test")


@pytest.fixture
def another_thread():
    """This process with a thread more, as a Dask worker or a Jupyter kernel has."""
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    yield
    stop.set()
    t.join()


def test_a_threaded_host_writes_through_an_exec_child_bit_for_bit(tmp_path, another_thread):
    """`execute` from a process with another thread execs the writer child (no fork), says
    so in summary.json, and both files hold the results bit for bit."""
    from orchestrator.run.info import describe_run
    from orchestrator.run.runner import execute
    from orchestrator.run.session import Simulation
    from orchestrator.run.sinks.rerun_read import rrd_signals
    from tests.integration.test_logging import assert_matches_master, mcap_signals

    assert writer_launch() == "exec"
    with Simulation.load("paper_circle", stop_time=0.5, inprocess=True,
                         keep_results=True) as sim:
        result = execute(sim, tmp_path)
        m = sim.master
        info = make_run_info(m)
    assert result.ok, result.error
    assert result.summary["writer"] == "exec"
    assert "sinks: in a writer process (exec)" in describe_run(tmp_path)
    assert m.ticks_done == 501
    assert_matches_master(rrd_signals(tmp_path / "run.rrd"), m, info)
    assert_matches_master(mcap_signals(tmp_path / "run.mcap"), m, info)


@pytest.mark.parametrize("where", ["write", "close"])
def test_a_stuck_exec_child_is_killed_after_stuck_s(tmp_path, monkeypatch, where):
    """A child that takes no rows (the ring full) or does not answer the close for STUCK_S
    is killed and a SinkError says so. The bound is the parent's: the child is stopped
    (SIGSTOP) as a sink blocked in its library would stop it."""
    import orchestrator.run.sink_process as sink_process

    monkeypatch.setattr(sink_process, "STUCK_S", 1.0)
    sp = SinkProcess(SinkSpec(tmp_path), folder=tmp_path, launch="exec")
    sp.open(small_info())
    pid = sp.pid
    os.kill(pid, signal.SIGSTOP)
    t0 = time.monotonic()
    doing = "taking rows" if where == "write" else "answering close"
    with pytest.raises(SinkError, match=f"stopped {doing} for 1 s and was killed.*recover"):
        if where == "write":
            for k in range(0, 10**5, 2000):  # far more than the ring holds
                sp.write(k, np.zeros((2000, 3)))
        sp.close(None)
    assert time.monotonic() - t0 < 4
    sp.close("SinkError")  # the run's error; the child is reaped
    assert sp.pid is None
    assert not Path(f"/proc/{pid}").exists()


def test_ctrl_c_and_sigterm_at_an_exec_child_are_ignored_from_its_start(tmp_path):
    """The terminal sends Ctrl-C to the whole process group: the parent acts on it. The
    child starts with SIGINT and SIGTERM blocked (the mask it inherits), ignores them once
    it runs, and writes and closes its files as if nothing came."""
    from orchestrator.run.sinks.mcap_read import read_metadata

    sp = SinkProcess(SinkSpec(tmp_path), launch="exec")
    sp.open(small_info())
    for _ in range(25):  # over its start (imports) and after
        os.kill(sp.pid, signal.SIGINT)
        os.kill(sp.pid, signal.SIGTERM)
        time.sleep(0.04)
    sp.write(0, np.ones((5, 3)))
    sp.close(None)  # a child killed by either would be a SinkError here
    assert read_metadata(tmp_path / "run.mcap")["status"]["status"] == "ok"


def test_the_exec_child_imports_the_sinks_and_no_fmu_machinery(tmp_path, monkeypatch,
                                                                capfd):
    """The child only makes and runs the sinks: its imports (Python's own import log, on
    the stderr it shares with this process) hold them, and no FMU loader."""
    monkeypatch.setenv("PYTHONPROFILEIMPORTTIME", "1")
    sp = SinkProcess(SinkSpec(tmp_path), launch="exec")
    sp.open(small_info())
    sp.write(0, np.ones((5, 3)))
    sp.close(None)
    imported = set(re.findall(r"^import time:.*\| +([\w.]+)$", capfd.readouterr().err, re.M))
    assert {"orchestrator.run.sink_wire", "orchestrator.run.sinks.rerun_sink",
            "orchestrator.run.sinks.mcap_sink"} <= imported
    fmu = {m for m in imported if m.startswith(("orchestrator.cosim", "components.fmu",
                                                 "fmpy", "pythonfmu", "orchestrator.run.session"))}
    assert fmu == set()


HOST = """
import sys, threading, time
from pathlib import Path
import numpy as np
from orchestrator.run.recording import RunInfo
from orchestrator.run.sink_process import SinkProcess, writer_launch
from orchestrator.run.sinks import SinkSpec
threading.Thread(target=time.sleep, args=(60,), daemon=True).start()
sp = SinkProcess(SinkSpec(Path(sys.argv[1])), launch=writer_launch())
sp.open(RunInfo.from_json(sys.argv[2]))
sp.write(0, np.ones((100, 3)))
print(writer_launch(), sp.pid, flush=True)
time.sleep(60)
"""


def test_nothing_is_left_when_both_processes_are_killed(tmp_path):
    """The ring is a memory file (``/memfd:``, no name on any file system): with the master
    and its exec'd child both SIGKILLed, nothing of theirs is left in TMPDIR or /dev/shm."""
    temp = tmp_path / "tmp"
    temp.mkdir()
    shm = set(os.listdir("/dev/shm"))
    host = subprocess.Popen([sys.executable, "-c", HOST, str(tmp_path), small_info().to_json()],
                            stdout=subprocess.PIPE, text=True, cwd=ROOT,
                            env={**os.environ, "PYTHONPATH": str(ROOT), "TMPDIR": str(temp)})
    launch, pid = host.stdout.readline().split()
    assert launch == "exec"
    deadline = time.monotonic() + 20
    while not (tmp_path / "run.mcap").exists():  # the child has made and opened the sinks
        assert time.monotonic() < deadline and host.poll() is None
        time.sleep(0.02)
    fds = [os.readlink(p) for p in Path(f"/proc/{pid}/fd").iterdir()]
    assert any(f.startswith("/memfd:znn-cosim-writer-ring") for f in fds), fds
    os.kill(int(pid), signal.SIGKILL)
    host.kill()
    host.wait(timeout=10)
    host.stdout.close()
    while Path(f"/proc/{pid}").exists() and \
            Path(f"/proc/{pid}/stat").read_text().split(") ")[-1][:1] != "Z":
        assert time.monotonic() < deadline
        time.sleep(0.02)
    assert list(temp.iterdir()) == []
    assert {n for n in set(os.listdir("/dev/shm")) - shm if not n.startswith("sem.")} == set()


names = st.text(max_size=6)
json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | names,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(names, inner, max_size=3),
    max_leaves=6)
groups = st.builds(SignalGroup, source=names, port=names,
                   columns=st.lists(st.integers(0, 10**6), max_size=4),
                   names=st.lists(names, max_size=4), units=st.lists(names, max_size=4),
                   description=st.text(), type=st.sampled_from(
                       ["Real", "Integer", "Boolean", "Enumeration"]))
run_infos = st.builds(
    RunInfo, signals=st.lists(st.tuples(names, names), max_size=4),
    groups=st.lists(groups, max_size=3), start=st.floats(allow_nan=False),
    step=st.floats(allow_nan=False), n_ticks=st.integers(0, 2**62), scenario_text=st.text(),
    parameters=st.dictionaries(names, st.dictionaries(names, json_values, max_size=3),
                               max_size=3),
    fmu_sha256=st.dictionaries(names, names, max_size=2),
    models=st.dictionaries(names, names, max_size=2), package_version=names,
    log_signals=st.lists(names, max_size=3).map(tuple),
    strings=st.lists(st.tuples(names, names), max_size=3).map(tuple))


@settings(max_examples=100, deadline=None)
@given(info=run_infos)
def test_run_info_goes_through_json_unchanged(info):
    """What the exec'd child gets of the run, as JSON: equal field by field, tuples as
    tuples (a list would not compare equal), floats exactly (infinities included)."""
    back = RunInfo.from_json(info.to_json())
    assert back == info
    assert all(type(s) is tuple for s in back.signals)
    assert math.copysign(1, back.start) == math.copysign(1, info.start)  # -0.0 too


def test_a_run_info_parameter_json_cannot_hold_goes_as_its_text():
    """As the sinks write it (``json.dumps(default=str)``): the metadata are the same."""
    info = small_info()
    info.parameters["u"] = {"gains": np.array([1.0, 2.0]), "n": 3}
    back = RunInfo.from_json(info.to_json())
    assert back.parameters == {"u": {"gains": "[1. 2.]", "n": 3}}


def test_the_sink_spec_goes_through_json_unchanged(tmp_path):
    spec = SinkSpec(tmp_path / "a b", rerun=False, mcap=True, every=7)
    assert SinkSpec.from_json(spec.to_json()) == spec


def test_an_exec_child_makes_its_sinks_from_a_spec_only(tmp_path):
    with pytest.raises(TypeError, match="SinkSpec"):
        SinkProcess([object()], launch="exec")
