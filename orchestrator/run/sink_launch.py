"""How a writer child starts (``sink_process`` drives it): forked where that is safe, or
exec'd as a fresh interpreter from a process with threads."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

from orchestrator.run.sink_child import ignore_signals

PACKAGE_ROOT = Path(__file__).resolve().parents[2]  # the folder holding orchestrator/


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


def fork_child(other, held, work) -> Forked:
    """Fork a child that runs ``work()`` and leaves with ``os._exit`` (``other``: the
    parent's end of the socket, closed in it; ``held``: the signal mask to restore in it)."""
    pid = os.fork()
    if pid == 0:
        code = 1
        try:
            ignore_signals(held)
            other.close()
            work()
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
