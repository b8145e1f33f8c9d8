"""What the master and its writer child (``sink_process``, ``sink_child``) agree on: the
ring of rows in memory both map, the headers on their socket pair, the batch size, and a
sink's exception as JSON. Nothing here is unpickled: no message can make either process
run code.

- Data: ``rows`` x ``width`` float64, after a head of the count of rows the child is done
  with, ``rows`` and ``width``. The parent waits only when the ring is full.
- Control, parent -> child: ``(kind, first_tick, rows)`` headers; a String change and the
  close carry JSON.
- Replies, child -> parent, JSON: ``[what, null]`` or ``[what, exception]`` for ``open``,
  ``write`` and ``close``.
"""

from __future__ import annotations

import builtins
import mmap
import os
import struct

import numpy as np

HEAD = struct.Struct("<Bqq")  # kind, first tick, rows
BLOCK, STRINGS, CLOSE = 1, 2, 3
KILLED = "killed"   # the close error when the master vanished
BATCH_ROWS = 2000   # ticks per write in the child (fewer for wide rows, see batch_rows)
BATCH_BYTES = 4 << 20


class SinkError(RuntimeError):
    """A sink failed in the writer process, or the process itself ended."""


def ring_rows(width: int) -> int:
    """Rows of the ring for rows of ``width`` values: four batches."""
    return 4 * batch_rows(width)


def batch_rows(width: int) -> int:
    """Ticks the child writes at a time: :data:`BATCH_ROWS`, fewer where that passes
    :data:`BATCH_BYTES` (Rerun costs 0.58x per tick at 2000 ticks per ``send_columns``
    against 500)."""
    return max(1, min(BATCH_ROWS, BATCH_BYTES // (8 * max(width, 1))))


class Ring:
    """``rows`` x ``width`` float64 in shared memory, after three int64: the count of rows
    the child has written (it only grows), ``rows`` and ``width``, so that a child started
    anew learns the layout from the memory itself."""

    _HEAD = 3  # int64 words

    def __init__(self, memory: mmap.mmap):
        self._map = memory
        head = np.frombuffer(memory, dtype=np.int64, count=self._HEAD)
        self.rows, self.width = int(head[1]), int(head[2])
        self.done = head[:1]
        self.data = np.frombuffer(memory, dtype=np.float64, count=self.rows * self.width,
                                  offset=8 * self._HEAD).reshape(self.rows, self.width)

    @classmethod
    def new(cls, rows: int, width: int, fd: int = -1) -> Ring:
        """A ring in fresh memory: anonymous for ``fd`` -1 (MAP_SHARED: kept across a fork),
        else the memory file ``fd`` (sized here), which a child can map too."""
        size = cls.size(rows, width)
        if fd != -1:
            os.ftruncate(fd, size)
        return cls.lay_out(mmap.mmap(fd, size), rows, width)

    @classmethod
    def size(cls, rows: int, width: int) -> int:
        """Bytes of a ring of ``rows`` x ``width``."""
        return 8 * (cls._HEAD + rows * width)

    @classmethod
    def lay_out(cls, memory: mmap.mmap, rows: int, width: int) -> Ring:
        """A ring of ``rows`` x ``width`` at the start of ``memory`` (at least its size)."""
        np.frombuffer(memory, dtype=np.int64, count=cls._HEAD)[:] = (0, rows, width)
        return cls(memory)

    @classmethod
    def attach(cls, fd: int) -> Ring:
        """The ring the parent made in the memory file ``fd`` (the fd may be closed after)."""
        return cls(mmap.mmap(fd, os.fstat(fd).st_size))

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


def exception_to_json(exc: BaseException | None):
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


def exception_from_json(d) -> BaseException | None:
    """The exception of :func:`exception_to_json`: OSError (its subclass by errno), a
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


def named(exc: BaseException, sink) -> BaseException:
    """An OSError without a file name (a full disk, an I/O error) named after the sink's
    file, so the message says which file failed."""
    if isinstance(exc, OSError) and exc.filename is None and getattr(sink, "path", None):
        exc.filename = str(sink.path)
    return exc
