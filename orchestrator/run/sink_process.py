"""Sinks in a writer process: the master copies each block into shared memory and goes on,
while a child encodes, compresses and writes it (on another core where there is one). A
child that blocks for good inside a sink's library can be killed; an in-process sink could
hang the run.

In one process the sinks' Python work takes turns with the master loop on the GIL (a
writer thread was never faster); a child has its own interpreter. What the two exchange is
in ``sink_wire``, the child's side in ``sink_child``.

- How the child starts (:func:`writer_launch`). Forked where that is safe (Linux, one
  thread): it starts in milliseconds with every module already imported. From a process
  with other threads (a fork copies none of them, nor the locks they hold) it is exec'd:
  a fresh interpreter that imports the sinks itself (about 1 s, on its own core), maps the
  ring from a Linux memory file (no name on any file system, freed with the last process
  that maps it) and gets the run and the sinks' spec as JSON. The CLI forks its child
  before it loads the scenario (:func:`prestart`): the child imports the sinks while the
  master sets up, with memory reserved for the ring, and gets the run as JSON too. All
  ignore Ctrl-C and SIGTERM, which are blocked from before the child starts until it
  ignores them.
- The parent raises a sink's exception at its next call, as an in-process sink would: an
  OSError with its errno and file, a built-in exception as its own type, any other as a
  :class:`SinkError` with its type's name.
- A child that takes no rows (the ring full) or does not answer the close for
  :data:`STUCK_S` is killed, and a SinkError says so.
"""

from __future__ import annotations

import errno
import json
import mmap
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np

from orchestrator.run import signals
from orchestrator.run.recording import RunInfo
from orchestrator.run.sink_child import send_run, serve
from orchestrator.run.sink_launch import (
    SIGNALS,
    Forked,
    Prestarted,
    fork_is_safe,
    prestart,
    start_child,
    writer_launch,
)
from orchestrator.run.sink_wire import (
    BLOCK,
    CLOSE,
    HEAD,
    KILLED,
    STRINGS,
    Ring,
    SinkError,
    exception_from_json,
    named,
    ring_rows,
)
from orchestrator.run.sinks import SinkSpec

# s the child may go without taking a row (ring full) or answering the close before the
# parent kills it: a batch takes milliseconds, the sinks' last flush is bounded at 30 s
STUCK_S = 60.0
# s it is given instead once a Ctrl-C or SIGTERM waits (signals.waiting): a healthy close
# takes milliseconds
SIGNALLED_S = 2.0


class NamedErrors:
    """An in-process sink whose OSErrors name its file when they name none (a full disk),
    as the writer child names them: the message says which file failed."""

    def __init__(self, sink):
        self.sink = sink

    def open(self, info: RunInfo) -> None:
        self._call(self.sink.open, info)

    def write(self, first_tick: int, block) -> None:
        self._call(self.sink.write, first_tick, block)

    def close(self, error: str | None) -> None:
        self._call(self.sink.close, error)

    def __getattr__(self, name: str):  # write_strings where the sink has it, and the rest
        attr = getattr(self.sink, name)
        if name != "write_strings":
            return attr
        return lambda *args: self._call(attr, *args)

    def _call(self, fn, *args) -> None:
        try:
            fn(*args)
        except OSError as exc:
            raise named(exc, self.sink) from None


def _full_disk(folder: Path | None) -> str:
    """`` (FOLDER: No space left on device)`` when the disk under ``folder`` is full: the
    likely cause of a stuck sink, which no file reported (else nothing)."""
    if folder is None:
        return ""
    try:
        st = os.statvfs(folder)
    except OSError:
        return ""
    if st.f_bavail * st.f_frsize >= 64 << 10:
        return ""
    return f" ({folder}: {os.strerror(errno.ENOSPC)})"


def _patience() -> float:
    """s a writer child may take no rows or not answer before it is killed."""
    return SIGNALLED_S if signals.waiting() else STUCK_S


class SinkProcess:
    """The Sink protocol (``orchestrator.run.recording``) for ``sinks`` run in a writer
    child: a list (forked only), or a :class:`SinkSpec` the child makes them from (so the
    master's process never imports the sinks' libraries). ``launch``: ``"fork"`` or
    ``"exec"`` (see :func:`writer_launch`). ``open`` returns at once; an error opening (or
    making) a sink is raised at the next call."""

    def __init__(self, sinks: list | SinkSpec, folder: Path | None = None,
                 launch: str = "fork"):
        if launch not in ("fork", "exec"):
            raise ValueError(f"launch: 'fork' or 'exec', not {launch!r}")
        if launch == "exec" and not isinstance(sinks, SinkSpec):
            raise TypeError("an exec'd writer child makes its sinks from a SinkSpec")
        self.sinks, self.launch = sinks, launch
        self.folder = folder  # the sinks' folder: named when a stuck child is killed
        self._child: Forked | subprocess.Popen | None = None
        self._waiting = False  # a child started without its run (exec, prestart)
        self._memory: mmap.mmap | None = None  # reserved for the ring of one forked early

    @classmethod
    def adopt(cls, early: Prestarted, spec: SinkSpec, folder: Path) -> SinkProcess:
        """The child ``early`` (forked before the run: ``sink_launch.prestart``), to write
        the sinks ``spec`` in ``folder``; ``open`` hands it the run."""
        sp = cls(spec, folder, launch="fork")
        sp._child, sp._conn, sp._memory = early.child, early.conn, early.memory
        sp._waiting = early.taken = True
        return sp

    @property
    def pid(self) -> int | None:
        """The child's process id, from ``open`` to ``close``."""
        return None if self._child is None else self._child.pid

    def open(self, info: RunInfo) -> None:
        width = len(info.signals)
        self._put = 0          # rows handed over
        self._failed: BaseException | None = None
        rows = ring_rows(width)
        if self._child is None and self.launch == "exec":
            self._start(None)
        elif self._child is None:  # forked now: it inherits the ring and the run
            self._ring = Ring.new(rows, width)
            self._start(lambda conn: serve(conn, self._ring, self.sinks, info))
            return
        fd = None  # it waits for its run: the ring, the spec and the run
        try:
            if self._memory is not None:  # forked early, with memory for the ring
                if Ring.size(rows, width) > len(self._memory):
                    raise OSError(errno.ENOMEM, f"rows of {width} values are too wide")
                ring = Ring.lay_out(self._memory, rows, width)
            else:  # exec'd: a memory file, sent over the socket
                fd = os.memfd_create("znn-cosim-writer-ring", os.MFD_CLOEXEC)
                ring = Ring.new(rows, width, fd)
        except OSError as exc:
            if fd is not None:
                os.close(fd)
            self._cancel()
            raise OSError(exc.errno, f"the writer process's ring: {exc.strerror}") from None
        self._ring, self._waiting = ring, False
        try:
            send_run(self._conn, self.sinks, info, fd)
        except OSError:  # it died: said at the next call
            self._failed = self._gone("open")
        finally:
            if fd is not None:
                os.close(fd)  # the child has its own; the mappings keep the memory

    def _cancel(self) -> None:
        """Stop a child that waits for a run it will not get (it wrote nothing)."""
        self._conn.close()
        self._child.kill()
        self._child.wait()
        self._child, self._waiting = None, False

    def _start(self, work) -> None:
        """Start the child: forked, running ``work(conn)``, or (``work`` None) exec'd,
        waiting for its run."""
        self._child, self._conn = start_child(work)
        self._waiting = work is None

    def write(self, first_tick: int, block) -> None:
        block = np.asarray(block, dtype=np.float64)
        step = self._ring.rows // 2
        for k in range(0, len(block), step):  # a block larger than the ring goes in parts
            part = block[k:k + step]
            done, since = int(self._ring.done[0]), time.monotonic()
            while self._put + len(part) - int(self._ring.done[0]) > self._ring.rows:
                self._check(wait=0.001)  # the child is behind: wait (or learn it failed)
                if int(self._ring.done[0]) != done:
                    done, since = int(self._ring.done[0]), time.monotonic()
                elif time.monotonic() - since > _patience():
                    raise self._stuck("taking rows", time.monotonic() - since)
            self._check()
            self._ring.put(self._put, part)
            self._send(HEAD.pack(BLOCK, first_tick + k, len(part)), rows=len(part))

    def write_strings(self, changes) -> None:
        self._check()
        self._send(HEAD.pack(STRINGS, 0, 0), json.dumps(changes, default=int).encode())

    def close(self, error: str | None) -> None:
        if self._child is None:
            return
        closing: BaseException | None = None
        try:
            try:
                self._send(HEAD.pack(CLOSE, 0, 0), json.dumps(error).encode())
            except SinkError:
                pass  # the child is gone; _reply says so
            closing = self._reply("close")
        finally:
            self._conn.close()
            self._child.wait()
            self._child = None
            self._ring.close()
        if error is None:  # a failed run's error is already on its way up
            self._raise(self._failed or closing)

    def _send(self, *messages: bytes, rows: int = 0, what: str = "the run ended") -> None:
        """Send ``messages`` (and count ``rows`` handed over) with Ctrl-C and SIGTERM held
        back, so they are never cut in two: a signal is acted on right after."""
        old = signal.pthread_sigmask(signal.SIG_BLOCK, SIGNALS)
        try:
            for m in messages:
                self._conn.send_bytes(m)
            self._put += rows
        except OSError:
            raise self._gone(what) from None
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)

    def _reply(self, what: str) -> BaseException | None:
        """Wait for the child's answer to ``what`` (at most STUCK_S s, SIGNALLED_S once a
        signal waits; then it is killed); an error reported on the way is kept."""
        since = time.monotonic()
        while True:
            if not self._conn.poll(0.1):
                if time.monotonic() - since > _patience():
                    return self._stuck(f"answering {what}", time.monotonic() - since)
                continue
            try:
                kind, exc = self._receive()
            except (EOFError, OSError):
                return self._gone(what)
            if kind == what:
                return exc
            self._failed = self._failed or exc

    def _receive(self) -> tuple[str, BaseException | None]:
        what, exc = json.loads(self._conn.recv_bytes())
        return what, exception_from_json(exc)

    def _stuck(self, doing: str, waited: float) -> SinkError:
        """Kill a child that has stopped making progress (a sink blocked in its library,
        e.g. on a dead file writer) and say so; the files are completed by recover."""
        self._child.kill()
        return SinkError(f"the writer process stopped {doing} for {waited:.0f} s and was "
                         f"killed{_full_disk(self.folder)}; its files may be unfinished: "
                         "znn-cosim recover RUN_DIR completes them")

    def _gone(self, what: str) -> SinkError:
        # its socket closes a moment before it can be reaped; wait for that (up to 2 s)
        for _ in range(200):
            code = self._child.poll()
            if code is not None:
                break
            time.sleep(0.01)
        return SinkError(f"the writer process ended (exit code {code}) before {what}; "
                         "its files may be unfinished: znn-cosim recover RUN_DIR completes them")

    def _check(self, wait: float = 0.0) -> None:
        """Raise an error the child reported (waiting up to ``wait`` s for a message)."""
        while self._failed is None and self._conn.poll(wait):
            try:
                kind, exc = self._receive()
            except (EOFError, OSError):
                self._failed = self._gone("the run ended")
                break
            self._failed = exc
            wait = 0.0
        if self._failed is not None:
            exc, self._failed = self._failed, None
            raise exc

    @staticmethod
    def _raise(exc: BaseException | None) -> None:
        if exc is not None:
            raise exc


__all__ = ["KILLED", "NamedErrors", "SinkError", "SinkProcess", "fork_is_safe", "prestart",
           "writer_launch"]
