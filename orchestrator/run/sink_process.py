"""Sinks in a writer process: the master copies each block into shared memory and goes on,
while a forked child encodes, compresses and writes it (on another core where there is
one). A child that blocks for good inside a sink's library can be killed; an in-process
sink could hang the run.

In one process the sinks' Python work takes turns with the master loop on the GIL (a
writer thread was never faster); a child has its own interpreter. It is forked, so it
starts in milliseconds with every module already imported. It only ever touches the sinks
(never an FMU) and leaves with ``os._exit``, so none of the parent's finalizers run twice.

- Data: a ring of rows in an anonymous shared mapping, with the count of rows the child
  is done with at its head. The parent waits only when the ring is full.
- Control, parent -> child, over a socket pair: ``(kind, first_tick, rows)`` headers; a
  String change and the close carry JSON.
- Replies, child -> parent, JSON: ``[what, null]`` or ``[what, exception]`` for ``open``,
  ``write`` and ``close``. The parent raises a sink's exception at its next call, as an
  in-process sink would: an OSError with its errno and file, a built-in exception as its
  own type, any other as a :class:`SinkError` with its type's name. Nothing on the pipe is
  unpickled: no message can make either process run code.
- The child joins the blocks into batches of :data:`BATCH_ROWS` ticks: Rerun costs 0.58x
  per tick at 2000 ticks per ``send_columns`` against 500.
- If the parent dies (SIGKILL), the child reads end-of-file, writes what it has, and closes
  the sinks with the error :data:`KILLED`: the files are complete anyway. Ctrl-C and
  SIGTERM are the parent's to act on; the child ignores them.
"""

from __future__ import annotations

import builtins
import errno
import json
import mmap
import os
import signal
import struct
import time
from multiprocessing import Pipe
from pathlib import Path

import numpy as np

from orchestrator.run.memory import keep_freed_memory
from orchestrator.run.recording import RunInfo

_HEAD = struct.Struct("<Bqq")  # kind, first tick, rows
_BLOCK, _STRINGS, _CLOSE = 1, 2, 3
KILLED = "killed"   # the close error when the master vanished
BATCH_ROWS = 2000   # ticks per write in the child (fewer for wide rows, see _batch_rows)
BATCH_BYTES = 4 << 20
# s the child may go without taking a row (ring full) or answering the close before the
# parent kills it: a batch takes milliseconds, the sinks' last flush is bounded at 30 s
STUCK_S = 60.0
_SIGNALS = {signal.SIGINT, signal.SIGTERM}


class SinkError(RuntimeError):
    """A sink failed in the writer process, or the process itself ended."""


def _exception_to_json(exc: BaseException | None):
    """What the parent needs to raise ``exc`` again: its type's name and text, and for an
    OSError its errno, message and file."""
    if exc is None:
        return None
    if isinstance(exc, OSError):
        return {"type": "OSError", "errno": exc.errno, "strerror": exc.strerror,
                "filename": None if exc.filename is None else str(exc.filename),
                "text": str(exc)}
    return {"type": type(exc).__name__, "builtin": type(exc).__module__ == "builtins",
            "text": str(exc)}


def _exception_from_json(d) -> BaseException | None:
    """The exception of :func:`_exception_to_json`: OSError (its subclass by errno), a
    built-in exception type by name, else a SinkError naming the type."""
    if d is None:
        return None
    if d["type"] == "OSError":
        if d["errno"] is None:
            return OSError(d["text"])
        return OSError(d["errno"], d["strerror"], d["filename"])
    cls = getattr(builtins, d["type"], None) if d.get("builtin") else None
    if isinstance(cls, type) and issubclass(cls, Exception) and cls is not SinkError:
        try:
            return cls(d["text"])
        except Exception:  # noqa: BLE001 - a type that takes other arguments
            pass
    return SinkError(f"{d['type']}: {d['text']}" if d["type"] != "SinkError" else d["text"])


def _named(exc: BaseException, sink) -> BaseException:
    """An OSError without a file name (a full disk, an I/O error) named after the sink's
    file, so the message says which file failed."""
    if isinstance(exc, OSError) and exc.filename is None and getattr(sink, "path", None):
        exc.filename = str(sink.path)
    return exc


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
            raise _named(exc, self.sink) from None


def _batch_rows(width: int) -> int:
    return max(1, min(BATCH_ROWS, BATCH_BYTES // (8 * max(width, 1))))


class _Ring:
    """``rows`` x ``width`` float64 in memory shared with the child, after the int64 count
    of rows the child has written (it only grows)."""

    def __init__(self, rows: int, width: int):
        self.rows, self.width = rows, width
        self._map = mmap.mmap(-1, 8 * (1 + rows * width))  # MAP_SHARED: kept across fork
        self.done = np.frombuffer(self._map, dtype=np.int64, count=1)
        self.data = np.frombuffer(self._map, dtype=np.float64, count=rows * width,
                                  offset=8).reshape(rows, width)

    def put(self, at: int, block: np.ndarray) -> None:
        """Copy ``block`` in from row ``at`` (counted from the start of the run), wrapping."""
        i = at % self.rows
        head = min(len(block), self.rows - i)
        self.data[i:i + head] = block[:head]
        self.data[:len(block) - head] = block[head:]

    def get(self, at: int, n: int) -> np.ndarray:
        """Rows ``at`` .. ``at + n``: a view, or a copy where they wrap."""
        i = at % self.rows
        if i + n <= self.rows:
            return self.data[i:i + n]
        return np.concatenate([self.data[i:], self.data[:i + n - self.rows]])

    def close(self) -> None:
        del self.done, self.data
        self._map.close()


def _serve(conn, ring: _Ring, sinks: list, info: RunInfo) -> None:
    """The child: open the sinks, then write what arrives until close or end-of-file."""
    keep_freed_memory()

    def tell(what: str, exc: BaseException | None) -> None:
        try:
            conn.send_bytes(json.dumps([what, _exception_to_json(exc)]).encode())
        except OSError:  # the parent is gone: go on, and finish the files
            pass

    opened: list = []
    failed: BaseException | None = None
    try:
        if callable(sinks):  # made here: their libraries load on this core, not the master's
            sinks = sinks()
        for s in sinks:
            s.open(info)
            opened.append(s)
    except BaseException as exc:  # noqa: BLE001 - reported to the parent
        failed = exc
    tell("open", failed)
    batch = _batch_rows(ring.width)
    first_pending, n_pending, read = 0, 0, 0  # ticks; rows taken from the ring so far

    def write_pending() -> None:
        nonlocal failed, n_pending, read
        if n_pending and failed is None:
            try:
                block = ring.get(read, n_pending)
                for s in opened:
                    s.write(first_pending, block)
            except BaseException as exc:  # noqa: BLE001 - reported to the parent
                failed = _named(exc, s)
                tell("write", failed)
        read += n_pending
        n_pending = 0
        ring.done[0] = read

    error: str | None = KILLED
    try:
        while True:
            kind, first, rows = _HEAD.unpack(conn.recv_bytes())
            if kind == _BLOCK:
                if not n_pending:
                    first_pending = first
                n_pending += rows
                # in the last batch of the run, each block as it comes: less left at close
                if n_pending >= batch or first_pending + n_pending > info.n_ticks - batch:
                    write_pending()
            elif kind == _STRINGS:
                write_pending()  # the strings belong after the rows before them
                changes = json.loads(conn.recv_bytes())
                if failed is None:
                    for s in opened:
                        if hasattr(s, "write_strings"):
                            s.write_strings(changes)
            else:
                write_pending()
                error = json.loads(conn.recv_bytes())
                break
    except Exception:  # noqa: BLE001 - the parent is gone (or its messages broke off):
        write_pending()  # finish the files with what arrived
    if error is None and failed is not None:  # the parent did not know yet
        error = f"{type(failed).__name__}: {failed}"
    closing = None
    for s in opened:
        try:
            s.close(error)
        except BaseException as exc:  # noqa: BLE001 - reported to the parent
            closing = closing or _named(exc, s)
    tell("close", closing)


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


class SinkProcess:
    """The Sink protocol (``orchestrator.run.recording``) for ``sinks`` run in a forked
    child: a list, or a function that makes it in the child (so the master's process never
    imports the sinks' libraries). ``open`` returns at once; an error opening (or making)
    a sink is raised at the next call."""

    def __init__(self, sinks, folder: Path | None = None):
        self.sinks = sinks
        self.folder = folder  # the sinks' folder: named when a stuck child is killed
        self._pid: int | None = None

    def open(self, info: RunInfo) -> None:
        width = len(info.signals)
        self._ring = _Ring(4 * _batch_rows(width), width)
        self._put = 0          # rows handed over
        self._failed: BaseException | None = None
        self._conn, child = Pipe()
        # no signal lands between fork and the child's SIG_IGN; the parent gets any after
        old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
        try:
            pid = os.fork()
            if pid == 0:  # the child
                code = 1
                try:
                    for s in _SIGNALS:
                        signal.signal(s, signal.SIG_IGN)
                    signal.pthread_sigmask(signal.SIG_SETMASK, old)
                    self._conn.close()
                    _serve(child, self._ring, self.sinks, info)
                    code = 0
                finally:
                    os._exit(code)
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
        self._pid = pid
        child.close()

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
                elif time.monotonic() - since > STUCK_S:
                    raise self._stuck("taking rows")
            self._check()
            self._ring.put(self._put, part)
            self._send(_HEAD.pack(_BLOCK, first_tick + k, len(part)), rows=len(part))

    def write_strings(self, changes) -> None:
        self._check()
        self._send(_HEAD.pack(_STRINGS, 0, 0), json.dumps(changes, default=int).encode())

    def close(self, error: str | None) -> None:
        if self._pid is None:
            return
        closing: BaseException | None = None
        try:
            try:
                self._send(_HEAD.pack(_CLOSE, 0, 0), json.dumps(error).encode())
            except SinkError:
                pass  # the child is gone; _reply says so
            closing = self._reply("close")
        finally:
            self._conn.close()
            try:
                os.waitpid(self._pid, 0)
            except ChildProcessError:  # already reaped by _gone
                pass
            self._pid = None
            self._ring.close()
        if error is None:  # a failed run's error is already on its way up
            self._raise(self._failed or closing)

    def _send(self, *messages: bytes, rows: int = 0) -> None:
        """Send ``messages`` (and count ``rows`` handed over) with Ctrl-C and SIGTERM held
        back, so they are never cut in two: a signal is acted on right after."""
        old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
        try:
            for m in messages:
                self._conn.send_bytes(m)
            self._put += rows
        except OSError:
            raise self._gone("the run ended") from None
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)

    def _reply(self, what: str) -> BaseException | None:
        """Wait for the child's answer to ``what`` (at most STUCK_S s, then it is killed);
        an error reported on the way is kept."""
        deadline = time.monotonic() + STUCK_S
        while True:
            if not self._conn.poll(max(0.0, deadline - time.monotonic())):
                return self._stuck(f"answering {what}")
            try:
                kind, exc = self._receive()
            except (EOFError, OSError):
                return self._gone(what)
            if kind == what:
                return exc
            self._failed = self._failed or exc

    def _receive(self) -> tuple[str, BaseException | None]:
        what, exc = json.loads(self._conn.recv_bytes())
        return what, _exception_from_json(exc)

    def _stuck(self, doing: str) -> SinkError:
        """Kill a child that has stopped making progress (a sink blocked in its library,
        e.g. on a dead file writer) and say so; the files are completed by recover."""
        try:
            os.kill(self._pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        return SinkError(f"the writer process stopped {doing} for {STUCK_S:g} s and was "
                         f"killed{_full_disk(self.folder)}; its files may be unfinished: "
                         "znn-cosim recover RUN_DIR completes them")

    def _gone(self, what: str) -> SinkError:
        code = None
        # its socket closes a moment before it can be reaped; wait for that (up to 2 s)
        for _ in range(200):
            try:
                pid, status = os.waitpid(self._pid, os.WNOHANG)
            except ChildProcessError:
                break
            if pid:
                code = os.waitstatus_to_exitcode(status)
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


__all__ = ["KILLED", "NamedErrors", "SinkError", "SinkProcess"]
