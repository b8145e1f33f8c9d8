"""Logging sinks (DESIGN.md §6): Rerun (.rrd) and MCAP, plus clean shutdown on signals.

Both sinks follow :class:`orchestrator.recording.Sink`: ``open(info)``, ``write(first_tick,
block)`` for each block the master flushes, ``close(error)``. Each ``write`` leaves a file
that the readers accept up to that block, so a killed run keeps all but the last block.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable

from . import _guard

_LAZY = {"McapSink": "mcap_sink", "read_mcap": "mcap_sink", "RerunSink": "rerun_sink"}


def __getattr__(name: str):
    """Import a sink on first use (the MCAP writer process must not load rerun)."""
    if name in _LAZY:
        import importlib
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(name)


__all__ = ["McapSink", "RerunSink", "install_signal_handlers", "read_mcap",
           "EXIT_SIGTERM", "EXIT_INTERRUPT"]

EXIT_SIGTERM = 128 + signal.SIGTERM     # 143, the shell's convention
EXIT_INTERRUPT = 128 + signal.SIGINT    # 130


def install_signal_handlers(close_fn: Callable[[str], None],
                            exit_fn: Callable[[int], None] = sys.exit) -> Callable[[], None]:
    """Turn SIGTERM and Ctrl-C (SIGINT) into ``close_fn(reason)`` and a non-zero exit.

    ``close_fn`` gets a reason such as ``"interrupted by SIGTERM"`` and should close the sinks
    (``sink.close(reason)``). A signal that arrives inside a sink's ``write`` is handled
    right after that write. ``close_fn`` is called at most once; a second signal while closing is
    ignored so the files still get their footers. The exit codes are 143 (SIGTERM) and 130
    (SIGINT). Returns a function that restores the previous handlers. Main thread only.
    """
    done = False
    previous = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}

    def handler(signum, _frame):
        nonlocal done
        if done:
            return
        if _guard.in_critical():  # inside a sink write: finish it first
            _guard.defer(signum, handler)
            return
        done = True
        for s in previous:  # ignore repeats while the files are being finished
            signal.signal(s, signal.SIG_IGN)
        name = signal.Signals(signum).name
        try:
            close_fn(f"interrupted by {name}")
        finally:
            exit_fn(EXIT_SIGTERM if signum == signal.SIGTERM else EXIT_INTERRUPT)

    for s in previous:
        signal.signal(s, handler)

    def restore() -> None:
        for s, h in previous.items():
            signal.signal(s, h)

    return restore
