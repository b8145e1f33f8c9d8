"""What the master hands to logging sinks (Rerun, MCAP): the run's layout and signal blocks.

A sink receives ``open(info)``, then ``write(first_tick, block)`` for consecutive blocks of
recorded ticks (rows of ``block`` are ticks, columns follow ``info.signals``), and finally
``close(error)`` with ``None`` on success or the failure message. Sinks must copy what they
keep (the master reuses its buffers) and must leave a readable file after every ``write``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from fnmatch import fnmatchcase
from typing import Any, Protocol

import numpy as np


@dataclass(frozen=True)
class SignalGroup:
    """One component output port: its flat columns in the signal row, names and units."""

    source: str          # the producing component instance, e.g. "plant"
    port: str            # e.g. "Pa"
    columns: list[int]   # slots in the signal row
    names: list[str]     # flat names, e.g. ["Pa[1]", ...]
    units: list[str]     # unit per column, e.g. ["m", "m", "m", "rad", "rad"]
    description: str = ""


@dataclass
class RunInfo:
    """Static facts of a run. Times: ``start`` and ``step`` in s; tick k is at start + k*step."""

    signals: list[tuple[str, str]]        # (unit, flat output name) per column
    groups: list[SignalGroup]
    start: float
    step: float
    n_ticks: int
    scenario_text: str = ""
    parameters: dict[str, dict[str, Any]] = field(default_factory=dict)
    fmu_sha256: dict[str, str] = field(default_factory=dict)
    models: dict[str, str] = field(default_factory=dict)   # unit -> model name
    package_version: str = ""
    log_signals: tuple[str, ...] = ()   # globs over "component.port"; empty: all

    @property
    def log_groups(self) -> list[SignalGroup]:
        """The groups the sinks log: those matching ``log_signals`` (all without any).
        The 3D scene and the summary use every group, whatever is logged."""
        if not self.log_signals:
            return self.groups
        return [g for g in self.groups if matches(f"{g.source}.{g.port}", self.log_signals)]

    def tick_ns(self, tick: int) -> int:
        """Simulation time of a tick in integer ns (exact for steps that are whole ns)."""
        return int(round(self.start * 1e9)) + tick * int(round(self.step * 1e9))


class Sink(Protocol):
    def open(self, info: RunInfo) -> None: ...

    def write(self, first_tick: int, block) -> None: ...

    def close(self, error: str | None) -> None: ...


def signal_groups(units, signals: list[tuple[str, str]]) -> list[SignalGroup]:
    """Group flat output columns by (unit, port), keeping units and descriptions."""
    by_name = {u.name: u for u in units}
    groups: dict[tuple[str, str], SignalGroup] = {}
    for col, (unit, name) in enumerate(signals):
        var = by_name[unit].variables[name]
        port = var.port or name
        g = groups.get((unit, port))
        if g is None:
            g = groups[(unit, port)] = SignalGroup(unit, port, [], [], [], var.description)
        g.columns.append(col)
        g.names.append(name)
        g.units.append(var.physical_unit or "1")
    return list(groups.values())


def make_run_info(master, **meta) -> RunInfo:
    """RunInfo of a compiled master; ``meta`` fills the optional fields."""
    signals = list(master.plan.signals)
    return RunInfo(signals=signals, groups=signal_groups(master.units, signals),
                   start=master.start, step=master.step_size, n_ticks=master.n_steps + 1,
                   models={u.name: u.model_name for u in master.units}, **meta)


def matches(name: str, patterns) -> bool:
    """``name`` ("component.port") matches one of the shell-style globs (case-sensitive)."""
    return any(fnmatchcase(name, p) for p in patterns)


def json_safe(x):
    """JSON has no NaN or infinity: they become None (null), inside dicts, lists and tuples
    too; numpy scalars become Python numbers."""
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_safe(v) for v in x]
    return x
