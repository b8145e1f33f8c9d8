"""The writer child's side (``sink_process`` starts it): open the sinks, write the rows
the master hands over, close them. Forked at the run's start, it starts at :func:`serve`;
forked before the run (the CLI: its imports overlap the master's set-up), at
:func:`warm_then_serve`; started anew from a process with threads, it is
``python -m orchestrator.run.sink_child CONN_FD`` and starts at :func:`main`. The last two
get the run over the socket (:func:`send_run`, :func:`accept_run`).

It only ever touches the sinks (it imports no FMU machinery and runs no FMU), and leaves
with ``os._exit``, so none of a forked parent's finalizers run twice. If the parent dies
(SIGKILL), it reads end-of-file, writes what it has, and closes the sinks with the error
:data:`KILLED`: the files are complete anyway. Ctrl-C and SIGTERM are the parent's to act
on; the child ignores them.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import sys
from multiprocessing.connection import Connection

from orchestrator.run.memory import keep_freed_memory
from orchestrator.run.recording import RunInfo
from orchestrator.run.sink_launch import SIGNALS, ignore_signals
from orchestrator.run.sink_wire import (
    BLOCK,
    HEAD,
    KILLED,
    STRINGS,
    Ring,
    batch_rows,
    exception_to_json,
    named,
)
from orchestrator.run.sinks import SinkSpec


def serve(conn, ring: Ring, sinks: list | SinkSpec, info: RunInfo) -> None:
    """Open the sinks (made here from a spec: their libraries load on this core, not the
    master's), then write what arrives until close or end-of-file."""
    keep_freed_memory()

    def tell(what: str, exc: BaseException | None) -> None:
        try:
            conn.send_bytes(json.dumps([what, exception_to_json(exc)]).encode())
        except OSError:  # the parent is gone: go on, and finish the files
            pass

    opened: list = []
    failed: BaseException | None = None
    try:
        for s in sinks.make() if isinstance(sinks, SinkSpec) else sinks:
            s.open(info)
            opened.append(s)
    except BaseException as exc:  # noqa: BLE001 - reported to the parent
        failed = exc
    tell("open", failed)
    batch = batch_rows(ring.width)
    first_pending, n_pending, read = 0, 0, 0  # ticks; rows taken from the ring so far

    def write_pending() -> None:
        nonlocal failed, n_pending, read
        if n_pending and failed is None:
            try:
                block = ring.get(read, n_pending)
                for s in opened:
                    s.write(first_pending, block)
            except BaseException as exc:  # noqa: BLE001 - reported to the parent
                failed = named(exc, s)
                tell("write", failed)
        read += n_pending
        n_pending = 0
        ring.done[0] = read

    error: str | None = KILLED
    try:
        while True:
            kind, first, rows = HEAD.unpack(conn.recv_bytes())
            if kind == BLOCK:
                if not n_pending:
                    first_pending = first
                n_pending += rows
                # in the last batch of the run, each block as it comes: less left at close
                if n_pending >= batch or first_pending + n_pending > info.n_ticks - batch:
                    write_pending()
            elif kind == STRINGS:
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
            closing = closing or named(exc, s)
    tell("close", closing)


def send_run(conn, spec: SinkSpec, info: RunInfo, ring_fd: int | None = None) -> None:
    """The parent's side of :func:`accept_run`: the ring's memory file (passed over the
    socket) unless the child has the ring already, then the sinks' spec and the run as
    JSON."""
    if ring_fd is not None:
        with socket.socket(fileno=os.dup(conn.fileno())) as sock:
            socket.send_fds(sock, [b"R"], [ring_fd])
    conn.send_bytes(spec.to_json().encode())
    conn.send_bytes(info.to_json().encode())


def accept_run(conn, memory=None) -> tuple[Ring, SinkSpec, RunInfo] | None:
    """What a child that did not inherit the run waits for (:func:`send_run`): the ring
    (in ``memory``, which it inherited and the parent lays out, else a memory file sent
    over the socket), the spec and the run; None when the parent closed the socket first
    (it had no run to write)."""
    ring = None
    if memory is None:
        with socket.socket(fileno=os.dup(conn.fileno())) as sock:
            msg, fds, _, _ = socket.recv_fds(sock, 1, 1)
        if not msg or len(fds) != 1:
            for fd in fds:
                os.close(fd)
            return None
        ring = Ring.attach(fds[0])
        os.close(fds[0])  # the mapping keeps the memory
    try:
        spec = SinkSpec.from_json(conn.recv_bytes())
        info = RunInfo.from_json(conn.recv_bytes())
    except EOFError:
        if ring is not None:
            ring.close()
        return None
    return ring or Ring(memory), spec, info


def warm_then_serve(conn, memory, modules: tuple[str, ...]) -> None:
    """A child forked before its run (``sink_process.prestart``) with ``memory`` reserved
    for its ring: import the sinks' modules while the master sets up, then wait for the
    run and write it."""
    import importlib

    for name in modules:
        importlib.import_module(name)
    accepted = accept_run(conn, memory)
    if accepted is not None:
        serve(conn, *accepted)


def main(argv: list[str]) -> None:
    """The child started anew: ``argv`` is the socket's fd; the parent sends the ring, the
    sinks' spec and the run (:func:`send_run`), then as :func:`serve`."""
    code = 1
    try:
        # the mask it started with, less the two the parent blocked for its start
        ignore_signals(signal.pthread_sigmask(signal.SIG_BLOCK, ()) - SIGNALS)
        [conn_fd] = map(int, argv)
        conn = Connection(conn_fd)
        accepted = accept_run(conn)
        if accepted is not None:  # else the parent died before it said what to write
            serve(conn, *accepted)
        code = 0
    except Exception:  # noqa: BLE001 - said on stderr; the parent reports the exit code
        import traceback

        traceback.print_exc()
    finally:
        sys.stderr.flush()
        os._exit(code)


if __name__ == "__main__":
    main(sys.argv[1:])
