"""The writer process (``orchestrator.run.sink_process``) with a sink that records what it
gets into files: every row arrives once, in order and bit for bit, whatever the block
sizes (wrapping the ring, larger than it, rows wider than a batch); String changes arrive
after the rows before them; the child finishes the files when the parent is killed, ignores
Ctrl-C, and its own death is a clear error in the parent."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from orchestrator.run.recording import RunInfo
from orchestrator.run.sink_process import KILLED, SinkError, SinkProcess
from orchestrator.run.sink_wire import batch_rows

ROOT = Path(__file__).resolve().parents[2]


class Recorder:
    """A sink that appends the rows it gets to ``rows.bin`` and one line per call to
    ``events.txt`` (both flushed at once, so the parent can read them while it runs)."""

    def __init__(self, folder: Path):
        self.folder = folder

    def open(self, info: RunInfo) -> None:
        self.rows = open(self.folder / "rows.bin", "wb")  # noqa: SIM115 - closed in close()
        self.events = open(self.folder / "events.txt", "w")  # noqa: SIM115
        self._event(f"open {len(info.signals)}")

    def _event(self, line: str) -> None:
        self.events.write(line + "\n")
        self.events.flush()

    def write(self, first_tick: int, block) -> None:
        self.rows.write(np.ascontiguousarray(block).tobytes())
        self.rows.flush()
        self._event(f"write {first_tick} {len(block)}")

    def write_strings(self, changes) -> None:
        self._event("strings " + " ".join(str(t) for t, _ in changes))

    def close(self, error) -> None:
        self._event(f"close {error}")
        self.rows.close()
        self.events.close()


def info_of(width: int) -> RunInfo:
    return RunInfo(signals=[("u", f"y[{i}]") for i in range(width)], groups=[], start=0.0,
                   step=1e-3, n_ticks=10**6)


def events(folder: Path) -> list[str]:
    return (folder / "events.txt").read_text().splitlines()


def rows_back(folder: Path, width: int) -> np.ndarray:
    return np.fromfile(folder / "rows.bin", dtype=np.float64).reshape(-1, width)


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(width=st.sampled_from([1, 3, 158, 70_000]),
       sizes=st.lists(st.integers(1, 9000), min_size=1, max_size=6))
def test_every_row_arrives_once_in_order_bit_for_bit(tmp_path_factory, width, sizes):
    folder = tmp_path_factory.mktemp("rec")
    sizes = [max(1, s // (width // 100 + 1)) for s in sizes]  # wide rows: fewer of them
    rng = np.random.default_rng(len(sizes))
    data = rng.standard_normal((sum(sizes), width))
    data[::7, 0] = np.nan  # any bit pattern goes through
    sp = SinkProcess([Recorder(folder)])
    sp.open(info_of(width))
    at = 0
    for n in sizes:
        sp.write(at, data[at:at + n])
        at += n
    sp.close(None)
    got = rows_back(folder, width)
    assert got.tobytes() == data.tobytes()
    ev = events(folder)
    assert ev[0] == f"open {width}" and ev[-1] == "close None"
    firsts = [tuple(map(int, e.split()[1:])) for e in ev if e.startswith("write")]
    expect = 0
    batch = batch_rows(width)
    for first, n in firsts[:-1]:  # consecutive blocks, a batch or more (not much more)
        assert first == expect and batch <= n < 3 * batch
        expect += n
    assert firsts[-1][0] == expect and expect + firsts[-1][1] == at


def test_string_changes_come_after_the_rows_before_them(tmp_path):
    sp = SinkProcess([Recorder(tmp_path)])
    sp.open(info_of(2))
    sp.write(0, np.zeros((10, 2)))
    sp.write_strings([(3, ("a",)), (9, ("b",))])
    sp.write(10, np.ones((5, 2)))
    sp.close("boom")
    assert events(tmp_path) == ["open 2", "write 0 10", "strings 3 9", "write 10 5",
                                "close boom"]


def test_ctrl_c_at_the_child_is_ignored(tmp_path):
    """The terminal sends SIGINT to the whole process group: the parent acts on it, and
    closes the child, which must not die of it."""
    sp = SinkProcess([Recorder(tmp_path)])
    sp.open(info_of(1))
    sp.write(0, np.zeros((3, 1)))
    os.kill(sp.pid, signal.SIGINT)
    os.kill(sp.pid, signal.SIGTERM)
    time.sleep(0.2)
    sp.write(3, np.zeros((3, 1)))
    sp.close("interrupted")
    assert events(tmp_path)[-2:] == ["write 0 6", "close interrupted"]


def test_the_childs_death_is_a_clear_error_in_the_parent(tmp_path):
    sp = SinkProcess([Recorder(tmp_path)])
    sp.open(info_of(1))
    sp.write(0, np.zeros((3, 1)))
    os.kill(sp.pid, signal.SIGKILL)
    deadline = time.monotonic() + 20
    with pytest.raises(SinkError, match=r"writer process ended \(exit code -9\)"):
        for k in range(10**6):  # until the parent notices (at once, unless the machine is busy)
            sp.write(3 + k, np.zeros((1, 1)))
            assert time.monotonic() < deadline
            time.sleep(0.01)
    sp.close("SinkError")  # the run's error: nothing more raised
    with pytest.raises(SinkError, match="recover"):
        sp2 = SinkProcess([Recorder(tmp_path)])
        sp2.open(info_of(1))
        os.kill(sp2.pid, signal.SIGKILL)
        sp2.close(None)


CHILD = """
import os, signal, sys
import numpy as np
sys.path.insert(0, {root!r})
from tests.unit.test_sink_process import Recorder, info_of
from orchestrator.run.sink_process import SinkProcess
sp = SinkProcess([Recorder(__import__("pathlib").Path(sys.argv[1]))])
sp.open(info_of(2))
sp.write(0, np.arange(2 * 2500.0).reshape(2500, 2))
os.kill(os.getpid(), signal.SIGKILL)
"""


def test_a_killed_parent_leaves_complete_files(tmp_path):
    """SIGKILL of the master: the child reads end-of-file, writes every row it was handed
    (also those not yet in a batch) and closes the sinks with the error "killed"."""
    script = tmp_path / "parent.py"
    script.write_text(CHILD.format(root=str(ROOT)))
    proc = subprocess.run([sys.executable, str(script), str(tmp_path)], timeout=60)
    assert proc.returncode == -signal.SIGKILL
    deadline = time.monotonic() + 20
    while not (tmp_path / "events.txt").exists() or \
            events(tmp_path)[-1:] != [f"close {KILLED}"]:
        assert time.monotonic() < deadline, (tmp_path / "events.txt").read_text()
        time.sleep(0.05)
    got = rows_back(tmp_path, 2)
    assert got.tobytes() == np.arange(2 * 2500.0).reshape(2500, 2).tobytes()


PROBE = """
import sys, threading
sys.path.insert(0, {root!r})
from orchestrator.run.sink_process import fork_is_safe, writer_launch
alone = fork_is_safe(), writer_launch()
stop = threading.Event()
t = threading.Thread(target=stop.wait)
t.start()
print(*alone, fork_is_safe(), writer_launch())
stop.set()
"""


def test_no_fork_from_a_process_with_threads():
    """A fork copies only the calling thread (and whatever locks the others held), so where
    another thread runs (Dask workers, a user's) the writer child is exec'd instead. In a
    fresh process (as `znn-cosim run` is) on Linux it forks, on any number of cores: a
    child stuck in a sink's library can be killed, an in-process sink cannot."""
    out = subprocess.run([sys.executable, "-c", PROBE.format(root=str(ROOT))],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    if sys.platform.startswith("linux"):
        assert out.stdout.split() == ["True", "fork", "False", "exec"]
    else:
        assert out.stdout.split() == ["False", "None", "False", "None"]


class FailingSink(Recorder):
    """Fails at its first write with the exception it is given."""

    def __init__(self, folder: Path, exc: BaseException):
        super().__init__(folder)
        self.exc = exc

    def write(self, first_tick: int, block) -> None:
        raise self.exc


class SinkOwnError(Exception):
    pass


@pytest.mark.parametrize(("exc", "kind", "text"), [
    (OSError(28, "No space left on device"), OSError, r"\[Errno 28\] No space left on device: "),
    (FileNotFoundError(2, "No such file or directory", "/x/y"), FileNotFoundError, r"/x/y"),
    (ValueError("bad value 3"), ValueError, r"^bad value 3$"),
    (SinkOwnError("its own words"), SinkError, r"^SinkOwnError: its own words$"),
])
def test_a_sinks_exception_crosses_the_pipe_as_data(tmp_path, exc, kind, text):
    """The child reports a sink's exception as JSON (never a pickle): the parent raises an
    OSError with its errno (the sink's file named when the error had none), a built-in type
    as itself, and any other type as a SinkError that names it."""
    sink = FailingSink(tmp_path, exc)
    sink.path = tmp_path / "rows.bin"  # the file a nameless OSError is named after
    sp = SinkProcess([sink])
    sp.open(info_of(3))
    sp.write(0, np.zeros((10, 3)))
    with pytest.raises(kind, match=text) as raised:
        sp.close(None)  # the child writes what it has, fails, and says so
    if kind is OSError and raised.value.errno == 28:
        assert raised.value.filename == str(sink.path)


class BlockedSink(Recorder):
    """Blocks for good in ``where`` ("write" or "close"), as a sink whose library waits on
    a file writer that died."""

    def __init__(self, folder: Path, where: str):
        super().__init__(folder)
        self.where = where

    def write(self, first_tick: int, block) -> None:
        if self.where == "write":
            time.sleep(1e6)
        super().write(first_tick, block)

    def close(self, error) -> None:
        if self.where == "close":
            time.sleep(1e6)
        super().close(error)


def write_until_stuck(sp) -> None:
    """Hand ``sp`` far more rows than its ring holds, then close it: with a stuck child
    one of the two raises."""
    for k in range(0, 10**5, 2000):
        sp.write(k, np.zeros((2000, 3)))
    sp.close(None)


@pytest.mark.parametrize("full", [False, True], ids=["disk-free", "disk-full"])
@pytest.mark.parametrize("where", ["write", "close"])
def test_a_stuck_writer_child_is_killed_and_the_parent_goes_on(tmp_path, monkeypatch, where,
                                                              full):
    """A child that takes no rows (the ring full) or does not answer the close for
    STUCK_S is killed, and the parent gets a SinkError that says so: nothing hangs. On a
    full disk (no file said so) the message names the folder and the cause."""
    import orchestrator.run.sink_process as sink_process

    monkeypatch.setattr(sink_process, "STUCK_S", 1.0)
    real = os.statvfs
    if full:  # the folder's file system, as a full one reports it
        monkeypatch.setattr(sink_process.os, "statvfs", lambda path: os.statvfs_result(
            (4096, 4096, 100, 0, 0, 100, 0, 0, 0, 255)) if str(path) == str(tmp_path)
            else real(path))
    sp = SinkProcess([BlockedSink(tmp_path, where)], folder=tmp_path)
    sp.open(info_of(3))
    t0 = time.monotonic()
    cause = re.escape(f" ({tmp_path}: No space left on device);") if full else r";"
    with pytest.raises(SinkError, match=r"stopped .* for 1 s and was killed" + cause
                       + ".*recover"):
        write_until_stuck(sp)
    assert time.monotonic() - t0 < 30
    sp.close("SinkError")  # the run's error; the child is reaped
    assert sp.pid is None


@pytest.mark.parametrize("where", ["write", "close"])
def test_a_waiting_signal_cuts_the_wait_on_a_stuck_writer_child_short(tmp_path, monkeypatch,
                                                                      where):
    """Ctrl-C or SIGTERM while the master waits on a stuck child (the ring full, or the
    close unanswered): it is killed after SIGNALLED_S, not STUCK_S, so the signal is acted
    on within seconds."""
    import orchestrator.run.signals as signals
    import orchestrator.run.sink_process as sink_process

    monkeypatch.setattr(sink_process, "STUCK_S", 300.0)
    sp = SinkProcess([BlockedSink(tmp_path, where)], folder=tmp_path)
    sp.open(info_of(3))
    monkeypatch.setattr(signals, "DEFERRED", [[signal.SIGTERM]])  # as the run loop notes it
    t0 = time.monotonic()
    with pytest.raises(SinkError, match=r"stopped .* for [23] s and was killed"):
        write_until_stuck(sp)
    assert time.monotonic() - t0 < 30
    sp.close("SinkError")
    assert sp.pid is None


def test_an_in_process_sinks_oserror_names_its_file(tmp_path):
    """Without a writer child (one core), a sink's OSError that names no file (a full disk)
    is given the sink's file, as the child does; one that names a file keeps it."""
    from orchestrator.run.sink_process import NamedErrors

    sink = FailingSink(tmp_path, OSError(28, "No space left on device"))
    sink.path = tmp_path / "run.mcap"
    named = NamedErrors(sink)
    named.open(info_of(3))
    with pytest.raises(OSError, match=r"No space left on device: .*run\.mcap") as raised:
        named.write(0, np.zeros((2, 3)))
    assert raised.value.filename == str(sink.path)
    named.close("failed")
    other = NamedErrors(FailingSink(tmp_path, FileNotFoundError(2, "gone", "/x/y")))
    other.sink.path = sink.path
    other.open(info_of(3))
    with pytest.raises(FileNotFoundError) as raised:
        other.write(0, np.zeros((2, 3)))
    assert raised.value.filename == "/x/y"
    other.close("failed")
    assert not hasattr(NamedErrors(object()), "write_strings")  # only where the sink has it
