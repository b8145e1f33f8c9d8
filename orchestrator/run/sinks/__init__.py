"""Logging sinks (docs/design.md §6): Rerun (.rrd) and MCAP.

Both sinks follow :class:`orchestrator.run.recording.Sink`: ``open(info)``, ``write(first_tick,
block)`` for each block the master flushes, ``close(error)``. Each ``write`` leaves a file
that the readers accept up to that block, so a killed run keeps all but the last block.
Signals are handled by the runner between steps (``orchestrator.run.runner.deferred_signals``),
so a close never interleaves with a write.
"""

from __future__ import annotations

_LAZY = {"McapSink": "mcap_sink", "read_mcap": "mcap_read", "RerunSink": "rerun_sink"}


def __getattr__(name: str):
    """Import a sink on first use (importing rerun costs ~0.3 s)."""
    if name in _LAZY:
        import importlib
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(name)


__all__ = ["McapSink", "RerunSink", "read_mcap"]
