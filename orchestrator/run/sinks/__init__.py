"""Logging sinks (docs/design.md §6): Rerun (.rrd) and MCAP.

Both sinks follow :class:`orchestrator.run.recording.Sink`: ``open(info)``, ``write(first_tick,
block)`` for each block the master flushes, ``close(error)``. Each ``write`` leaves a file
that the readers accept up to that block, so a killed run keeps all but the last block.
Signals are handled by the runner between steps (``orchestrator.run.runner.deferred_signals``),
so a close never interleaves with a write.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

_LAZY = {"McapSink": "mcap_sink", "read_mcap": "mcap_read", "RerunSink": "rerun_sink"}


def __getattr__(name: str):
    """Import a sink on first use (importing rerun costs ~0.3 s)."""
    if name in _LAZY:
        import importlib
        return getattr(importlib.import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(name)


@dataclass(frozen=True)
class SinkSpec:
    """The sinks of a run: in ``folder``, ``run.rrd`` and/or ``run.mcap``, logging every
    ``every``-th tick (and the last). A writer child started anew makes them from this,
    sent as JSON."""

    folder: Path
    rerun: bool = True
    mcap: bool = True
    every: int = 1

    def make(self) -> list:
        """The sinks, unopened; each sink's library is imported here, on first use."""
        sinks = []
        if self.rerun:
            from .rerun_sink import RerunSink

            sinks.append(RerunSink(self.folder / "run.rrd", every=self.every))
        if self.mcap:
            from .mcap_sink import McapSink

            sinks.append(McapSink(self.folder / "run.mcap", every=self.every))
        return sinks

    def to_json(self) -> str:
        return json.dumps({"folder": str(self.folder), "rerun": self.rerun,
                           "mcap": self.mcap, "every": self.every})

    @classmethod
    def from_json(cls, text: str | bytes) -> SinkSpec:
        d = json.loads(text)
        return cls(Path(d["folder"]), bool(d["rerun"]), bool(d["mcap"]), int(d["every"]))


__all__ = ["McapSink", "RerunSink", "SinkSpec", "read_mcap"]
