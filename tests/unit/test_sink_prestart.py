"""The writer child the CLI starts before the run is set up (``sink_process.prestart``): it
imports the sinks while the master loads and sets up, then gets its run over the socket
(the ring as a memory file, the sinks' spec and the run as JSON) and writes what a child
forked at the run's start writes, bit for bit; one that gets no run is stopped and writes
nothing. Each case runs in a fresh process: a fork is only safe from one with one thread,
and the test workers have more."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="fork: Linux")


def run_script(body: str, *args: str) -> str:
    script = textwrap.dedent(body)
    proc = subprocess.run([sys.executable, "-c", script, *args], cwd=ROOT, text=True,
                          capture_output=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def test_a_prestarted_child_writes_the_run_bit_for_bit(tmp_path):
    out = run_script("""
        import sys
        from pathlib import Path
        from orchestrator.run.sink_launch import prestart
        writer = prestart()  # before anything of the run is loaded
        from orchestrator.run.recording import make_run_info
        from orchestrator.run.runner import execute
        from orchestrator.run.session import Simulation
        from orchestrator.run.sinks.rerun_read import rrd_signals
        from tests.integration.test_logging import assert_matches_master, mcap_signals
        folder = Path(sys.argv[1])
        with Simulation.load("paper_circle", stop_time=0.5, keep_results=True) as sim:
            result = execute(sim, folder, prestarted=writer)
            m = sim.master
            info = make_run_info(m)
        assert result.ok, result.error
        assert_matches_master(rrd_signals(folder / "run.rrd"), m, info)
        assert_matches_master(mcap_signals(folder / "run.mcap"), m, info)
        print(result.summary["writer"], m.ticks_done)
    """, str(tmp_path))
    assert out.split() == ["fork", "501"]


def test_a_prestarted_child_that_gets_no_run_is_stopped_and_writes_nothing(tmp_path):
    """A scenario that logs nothing (or a run that never starts): cancel kills the waiting
    child at once, whether it is still importing or already waiting."""
    out = run_script("""
        import os, sys, time
        from pathlib import Path
        from orchestrator.run.sink_launch import prestart
        from orchestrator.run.runner import execute
        from orchestrator.run.session import Simulation
        folder = Path(sys.argv[1])
        pids = []
        for wait in (0.0, 2.0):  # importing Rerun still, and waiting for its run
            writer = prestart()
            pids.append(writer.child.pid)
            time.sleep(wait)
            t0 = time.monotonic()
            writer.cancel()
            assert time.monotonic() - t0 < 1.0
            assert writer.child.returncode == -9
            writer.cancel()  # again: nothing
        with Simulation.load("paper_circle", stop_time=0.01) as sim:  # no sinks wanted
            writer = prestart()
            pids.append(writer.child.pid)
            result = execute(sim, folder, rerun=False, mcap=False, prestarted=writer)
        assert result.summary["writer"] is None and writer.child.returncode == -9
        for pid in pids:
            try:
                os.kill(pid, 0)
            except ProcessLookupError:
                continue
            raise AssertionError(f"writer child {pid} still runs")
        print(sorted(p.name for p in folder.iterdir()))
    """, str(tmp_path))
    assert "run.rrd" not in out and "run.mcap" not in out


def test_the_cli_leaves_no_writer_child_after_an_input_error(tmp_path):
    """`znn-cosim run` starts its writer child first; a scenario error (exit 2) stops it."""
    bad = tmp_path / "bad.toml"
    bad.write_text("[simulation]\nstop = -1\n")
    out = run_script("""
        import os, sys
        import orchestrator.run.sink_launch as launch
        started = []
        real = launch.prestart
        launch.prestart = lambda **kw: started.append(real(**kw)) or started[-1]
        from orchestrator.cli import main
        code = main(["run", sys.argv[1], "--out", sys.argv[2]])
        [writer] = started
        assert writer is not None and writer.child.returncode == -9
        print(code)
    """, str(bad), str(tmp_path / "run"))
    assert out.split()[-1] == "2"


def test_the_reserved_memory_holds_the_ring_of_any_row_width_a_run_has():
    """Up to 500 000 signals a tick (far beyond any scenario) the ring fits what a child
    forked before the width is known was given."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    from orchestrator.run.sink_launch import RING_RESERVE
    from orchestrator.run.sink_wire import Ring, ring_rows

    @settings(max_examples=300, deadline=None)
    @given(st.integers(1, 500_000))
    def fits(width):
        assert Ring.size(ring_rows(width), width) <= RING_RESERVE

    fits()


def test_starting_the_child_early_imports_no_numpy():
    """The CLI forks it first thing: the module that does so loads only the standard
    library, so the child starts as soon as the process does."""
    out = run_script("""
        import sys
        import orchestrator.run.sink_launch
        print(sorted(m for m in sys.modules if m.split(".")[0] in ("numpy", "fmpy", "rerun")))
    """)
    assert out.strip() == "[]"


def test_a_child_that_cannot_be_started_leaves_no_socket_open(monkeypatch):
    """Popen failing (no interpreter at that path): the error goes up, and both ends of
    the socket pair are closed at once, not at the next garbage collection."""
    import os

    import orchestrator.run.sink_launch as launch

    def no_interpreter(conn_fd):
        raise FileNotFoundError(2, "No such file or directory", "/gone/python")

    monkeypatch.setattr(launch, "exec_child", no_interpreter)
    before = set(os.listdir("/proc/self/fd"))
    with pytest.raises(FileNotFoundError) as raised:  # its traceback keeps the frame alive
        launch.start_child(None)
    assert set(os.listdir("/proc/self/fd")) <= before, raised
