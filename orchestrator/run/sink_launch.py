"""How a writer child starts (``sink_process`` drives it): forked where that is safe, or
exec'd as a fresh interpreter from a process with threads; and forked before its run
(:func:`prestart`, the CLI), which this module does without importing numpy or the sinks,
so the child starts as early as the process does. Nothing here imports numpy."""

from __future__ import annotations

import mmap
import os
import signal
import subprocess
import sys
import threading
from dataclasses import dataclass
from multiprocessing import Pipe
from multiprocessing.connection import Connection
from pathlib import Path

PACKAGE_ROOT = Path(__file__).resolve().parents[2]  # the folder holding orchestrator/
SIGNALS = {signal.SIGINT, signal.SIGTERM}  # the parent's to act on
# bytes that hold the writer's ring at any row width (four batches of at most
# sink_wire.BATCH_BYTES each, and its head): what a child forked before the width is known
# is given; untouched pages cost nothing
RING_RESERVE = 4 * (4 << 20) + (1 << 16)
SINK_MODULES = {"rerun": "orchestrator.run.sinks.rerun_sink",
                "mcap": "orchestrator.run.sinks.mcap_sink"}


def ignore_signals(held) -> None:
    """Ignore Ctrl-C and SIGTERM from here on, then restore the signal mask ``held`` (the
    parent blocked them before starting this process, so none was lost or acted on)."""
    for s in SIGNALS:
        signal.signal(s, signal.SIG_IGN)
    signal.pthread_sigmask(signal.SIG_SETMASK, held)


def fork_is_safe() -> bool:
    """Whether the writer child may be forked: only from a process with one thread (a fork
    copies no other thread, nor the locks it held), on Linux (macOS system libraries do
    not survive a fork without exec)."""
    return sys.platform.startswith("linux") and threading.active_count() == 1


def writer_launch() -> str | None:
    """How the writer child starts in this process: ``"fork"`` where :func:`fork_is_safe`,
    else ``"exec"`` on Linux with memory files (``os.memfd_create``) and a known
    interpreter (``sys.executable``), else None (the sinks run in process). On one core
    too: a sink blocked for good in its library (Rerun on a full disk) can be killed in a
    child, never in process."""
    if fork_is_safe():
        return "fork"
    if sys.platform.startswith("linux") and hasattr(os, "memfd_create") and sys.executable:
        return "exec"
    return None


class Forked:
    """A forked child, waited for and killed as a ``subprocess.Popen`` is."""

    def __init__(self, pid: int):
        self.pid, self.returncode = pid, None

    def poll(self) -> int | None:
        """Its exit code (negative: the signal that ended it), or None while it runs."""
        return self._wait(os.WNOHANG)

    def wait(self) -> int | None:
        return self._wait(0)

    def _wait(self, flags: int) -> int | None:
        if self.returncode is None:
            try:
                pid, status = os.waitpid(self.pid, flags)
            except ChildProcessError:  # reaped already (SIGCHLD ignored): no code to tell
                return None
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def kill(self) -> None:
        if self.returncode is None:
            os.kill(self.pid, signal.SIGKILL)


def fork_child(end, other, held, work) -> Forked:
    """Fork a child that runs ``work(end)`` on its end of the socket and leaves with
    ``os._exit`` (``other``: the parent's end, closed in it; ``held``: the signal mask to
    restore in it)."""
    pid = os.fork()
    if pid == 0:
        code = 1
        try:
            ignore_signals(held)
            other.close()
            work(end)
            code = 0
        finally:
            os._exit(code)
    return Forked(pid)


def exec_child(conn_fd: int) -> subprocess.Popen:
    """Start the child anew, given only its socket (the ring comes over it); its stderr
    (where Rerun logs) is this process's. In the same process group: Ctrl-C reaches it,
    and it ignores it, as a forked child does."""
    env = dict(os.environ)
    if (PACKAGE_ROOT / "pyproject.toml").is_file():  # a source tree: found as here
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(PACKAGE_ROOT),
                                                          env.get("PYTHONPATH")]))
    # -P: no module of the working folder shadows one the child imports
    return subprocess.Popen(
        [sys.executable, "-P", "-m", "orchestrator.run.sink_child", str(conn_fd)],
        pass_fds=(conn_fd,), close_fds=True, stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL, env=env)


def start_child(work) -> tuple[Forked | subprocess.Popen, Connection]:
    """(the child, the parent's end of its socket pair): forked, running ``work(conn)``
    on its end ``conn``, or (``work`` None) exec'd. Ctrl-C and SIGTERM are held back until
    it ignores them."""
    conn, child = Pipe()  # a socket pair
    held = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
    try:
        started = exec_child(child.fileno()) if work is None else \
            fork_child(child, conn, held, work)
    except BaseException:  # no child (no interpreter to exec, no memory to fork): no socket
        conn.close()
        raise
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)
        child.close()
    return started, conn


@dataclass
class Prestarted:
    """A writer child forked before its run (:func:`prestart`): importing the sinks'
    modules, then waiting on ``conn`` for its run, with ``memory`` for its ring.
    ``sink_process.SinkProcess.adopt`` takes it for a run; ``cancel`` stops one that got
    none."""

    child: Forked
    conn: Connection
    memory: mmap.mmap
    taken: bool = False

    def cancel(self) -> None:
        """Stop it if no run took it (it wrote nothing); else nothing."""
        if not self.taken:
            self.taken = True
            self.conn.close()
            self.child.kill()
            self.child.wait()
            self.memory.close()


def _warm_then_serve(conn, memory, modules) -> None:
    from orchestrator.run.sink_child import warm_then_serve  # in the child, imported there

    warm_then_serve(conn, memory, modules)


def prestart(rerun: bool = True, mcap: bool = True) -> Prestarted | None:
    """A writer child forked now, before the run is loaded and set up, that imports the
    sinks' modules (Rerun's takes about half a second) on another core meanwhile; None
    where a fork is not safe."""
    if not fork_is_safe():
        return None
    modules = tuple(SINK_MODULES[k] for k, on in (("rerun", rerun), ("mcap", mcap)) if on)
    memory = mmap.mmap(-1, RING_RESERVE)  # shared, inherited: laid out at open
    child, conn = start_child(lambda end: _warm_then_serve(end, memory, modules))
    return Prestarted(child, conn, memory)
