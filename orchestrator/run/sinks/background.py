"""Sinks on a writer thread: the simulation thread only copies each block and queues it.

zstd, Arrow and Rerun's encoder release the GIL, so on a second core the sinks' work
overlaps with the master loop. The queue is bounded (``depth`` blocks), so memory stays
bounded and a killed run loses at most ``depth`` + 1 blocks beyond what the sinks
themselves lose. A sink that fails stops the writer: the next ``write`` or the ``close``
re-raises its exception on the simulation thread (the run stops as if the sink had failed
there); ``close`` first waits for the queued blocks and closes every sink with the error.
"""

from __future__ import annotations

import queue
import threading

import numpy as np

from orchestrator.run.recording import RunInfo


class BackgroundSinks:
    """One writer thread feeding ``sinks`` in order (a :class:`~orchestrator.run.recording.
    Sink` itself); ``depth``: blocks queued at most before ``write`` waits."""

    def __init__(self, sinks: list, depth: int = 2):
        self.sinks = list(sinks)
        self.depth = int(depth)
        self._queue: queue.Queue | None = None
        self._thread: threading.Thread | None = None
        self._failure: BaseException | None = None

    def open(self, info: RunInfo) -> None:
        opened = []
        try:
            for sink in self.sinks:
                sink.open(info)
                opened.append(sink)
        except BaseException as exc:
            for sink in opened:
                sink.close(f"{type(exc).__name__}: {exc}")
            raise
        self._queue = queue.Queue(maxsize=self.depth)
        self._thread = threading.Thread(target=self._run, name="sink-writer", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            if self._failure is not None:
                continue  # drain, so a waiting write() is never stuck
            try:
                for sink in self.sinks:
                    sink.write(*item)
            except BaseException as exc:  # re-raised on the simulation thread
                self._failure = exc

    def write(self, first_tick: int, block) -> None:
        if self._failure is not None:
            raise self._failure
        # the master reuses its buffer: the writer gets its own copy
        self._queue.put((first_tick, np.array(block, dtype=float, copy=True)))

    def close(self, error: str | None) -> None:
        """Write what is queued, close every sink (with the writer's failure as the error
        if there was none), then re-raise that failure."""
        if self._thread is None:
            return
        self._queue.put(None)
        self._thread.join()
        self._thread = None
        failure = self._failure
        if error is None and failure is not None:
            error = f"{type(failure).__name__}: {failure}"
        first: BaseException | None = None
        for sink in self.sinks:
            try:
                sink.close(error)
            except BaseException as exc:
                first = first or exc
        if failure is not None:
            raise failure
        if first is not None:
            raise first
