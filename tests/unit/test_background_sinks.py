"""The writer thread hands every block to its sinks in order, as its own copy, keeps at
most ``depth`` blocks queued, and reports a sink's failure on the simulation thread."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from orchestrator.run.sinks.background import BackgroundSinks


class Collect:
    def __init__(self, fail_at: int | None = None, gate: threading.Event | None = None):
        self.blocks, self.closed_with, self.opened = [], "not closed", False
        self.fail_at, self.gate = fail_at, gate

    def open(self, info):
        self.opened = True

    def write(self, first, block):
        if self.gate is not None:
            self.gate.wait(5.0)
        if first == self.fail_at:
            raise OSError("disk full")
        self.blocks.append((first, block))

    def close(self, error):
        self.closed_with = error


def test_blocks_arrive_in_order_as_copies():
    a, b = Collect(), Collect()
    bg = BackgroundSinks([a, b])
    bg.open(None)
    buf = np.zeros((5, 3))
    for k in range(4):
        buf[:] = k  # the master reuses its buffer
        bg.write(5 * k, buf)
    bg.close(None)
    for s in (a, b):
        assert s.opened and s.closed_with is None
        assert [f for f, _ in s.blocks] == [0, 5, 10, 15]
        assert [float(blk[0, 0]) for _, blk in s.blocks] == [0.0, 1.0, 2.0, 3.0]


def test_a_failing_sink_is_reraised_and_every_sink_closed_with_its_error():
    bad, good = Collect(fail_at=5), Collect()
    bg = BackgroundSinks([good, bad])
    bg.open(None)
    bg.write(0, np.zeros((5, 1)))
    bg.write(5, np.zeros((5, 1)))
    with pytest.raises(OSError, match="disk full"):  # at a later write
        for k in range(2, 500):
            bg.write(5 * k, np.zeros((5, 1)))
            bg._thread.join(0.01)
    with pytest.raises(OSError, match="disk full"):  # and at close
        bg.close(None)
    for s in (good, bad):
        assert "OSError: disk full" in s.closed_with
    assert [f for f, _ in bad.blocks] == [0]


def test_the_queue_is_bounded():
    gate = threading.Event()
    slow = Collect(gate=gate)
    bg = BackgroundSinks([slow], depth=2)
    bg.open(None)
    done = []

    def feed():
        for k in range(6):
            bg.write(k, np.zeros((1, 1)))
            done.append(k)

    t = threading.Thread(target=feed)
    t.start()
    t.join(0.5)
    # one block held by the blocked writer, two queued, the fourth write waits
    assert t.is_alive() and len(done) == 3
    gate.set()
    t.join(5.0)
    bg.close("interrupted")
    assert len(slow.blocks) == 6 and slow.closed_with == "interrupted"
