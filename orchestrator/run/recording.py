"""What the master hands to logging sinks (Rerun, MCAP): the run's layout and signal blocks.

A sink receives ``open(info)``, then ``write(first_tick, block)`` for consecutive blocks of
recorded ticks (rows of ``block`` are ticks, columns follow ``info.signals``), optionally
``write_strings(changes)`` after a block (the String outputs where they changed: (tick,
values in ``info.strings`` order)), and finally ``close(error)`` with ``None`` on success or
the failure message. Sinks must copy what they
keep (the master reuses its buffers) and must leave a readable file after every ``write``.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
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
    type: str = "Real"   # FMI type: Real, Integer, Boolean or Enumeration (row: float64)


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
    strings: tuple[tuple[str, str], ...] = ()  # (unit, flat name) of the String outputs

    @property
    def log_groups(self) -> list[SignalGroup]:
        """The groups the sinks log: those matching ``log_signals`` (all without any).
        The 3D scene and the summary use every group, whatever is logged."""
        if not self.log_signals:
            return self.groups
        return [g for g in self.groups if matches(f"{g.source}.{g.port}", self.log_signals)]

    @property
    def log_strings(self) -> list[tuple[int, str, str]]:
        """(index in ``strings``, unit, name) of the String outputs the sinks log (by the
        same globs as ``log_groups``, over ``component.port``)."""
        return [(i, u, n) for i, (u, n) in enumerate(self.strings)
                if not self.log_signals or matches(f"{u}.{n.split('[')[0]}", self.log_signals)]

    def tick_ns(self, tick: int) -> int:
        """Simulation time of a tick in integer ns (exact for steps that are whole ns)."""
        return int(round(self.start * 1e9)) + tick * int(round(self.step * 1e9))

    def to_json(self) -> str:
        """The run's facts as JSON text, for a writer process started anew (no pickle: the
        text can only be data). A parameter value JSON has no type for goes as its str, as
        the sinks write it; floats go exactly, NaN and infinities included."""
        return json.dumps(asdict(self), default=str)

    @classmethod
    def from_json(cls, text: str | bytes) -> RunInfo:
        """The RunInfo of :meth:`to_json`: its tuples are tuples again."""
        d = json.loads(text)
        return cls(**{**d, "signals": [tuple(s) for s in d["signals"]],
                      "groups": [SignalGroup(**g) for g in d["groups"]],
                      "log_signals": tuple(d["log_signals"]),
                      "strings": tuple(tuple(s) for s in d["strings"])})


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
            g = groups[(unit, port)] = SignalGroup(unit, port, [], [], [], var.description,
                                                   var.type)
        g.columns.append(col)
        g.names.append(name)
        g.units.append(var.physical_unit or "1")
    return list(groups.values())


def make_run_info(master, **meta) -> RunInfo:
    """RunInfo of a compiled master; ``meta`` fills the optional fields."""
    signals = list(master.plan.signals)
    return RunInfo(signals=signals, groups=signal_groups(master.units, signals),
                   start=master.start, step=master.step_size, n_ticks=master.n_steps + 1,
                   models={u.name: u.model_name for u in master.units},
                   strings=tuple(master.plan.strings), **meta)


# bytes per logged tick, before compression: 8 per signal, plus per message (MCAP: a 31-byte
# record header and a 16-byte index entry per component) or per entity (Rerun: a 16-byte
# row id, two 8-byte times and a 4-byte list offset per port). Compression saves 5-20 % on
# the paper circle's doubles, so these figures are upper bounds.
MCAP_PER_COMPONENT = 47
RRD_PER_PORT = 36
MCAP_FIXED, RRD_FIXED = 50_000, 200_000  # schemas, metadata, blueprint, static scene


def log_estimate(scenario) -> dict[str, Any]:
    """What a run of ``scenario`` writes and keeps, in bytes: ``mcap``/``rrd`` (0 when off),
    ``results`` (the whole history, kept only on request in the Python API), per tick."""
    from orchestrator.cosim.scenario.options import recorded_ports

    globs = scenario.logging.get("signals") or ["*"]
    ports = recorded_ports(scenario.components)
    width = {}
    for name, spec in scenario.components.items():
        for port, flat in spec.info.ports("output").items():
            width[f"{name}.{port}"] = len(flat)
    logged = [p for p in ports if matches(p, globs)]
    n_sig = sum(width[p] for p in ports)
    n_log = sum(width[p] for p in logged)
    units = len({p.split(".", 1)[0] for p in logged})
    ticks = scenario.n_steps + 1
    every = int(scenario.logging.get("every", 1))
    logged_ticks = (ticks + every - 1) // every + (1 if (ticks - 1) % every else 0)  # + last
    per_mcap = 8 * n_log + MCAP_PER_COMPONENT * units
    per_rrd = 8 * n_log + RRD_PER_PORT * len(logged)
    return {"signals": n_sig, "logged_signals": n_log, "ticks": ticks,
            "logged_ticks": logged_ticks,
            "mcap": (MCAP_FIXED + per_mcap * logged_ticks
                     if scenario.logging.get("mcap", True) else 0),
            "rrd": (RRD_FIXED + per_rrd * logged_ticks
                    if scenario.logging.get("rerun", True) else 0),
            "results": 8 * n_sig * ticks, "per_tick_mcap": per_mcap, "per_tick_rrd": per_rrd}


def logged_rows(info: RunInfo, first_tick: int, n: int, every: int) -> np.ndarray:
    """Rows of a block of ``n`` ticks from ``first_tick`` that a sink logging every
    ``every``-th tick writes: the multiples of ``every`` and the run's last tick."""
    ticks = first_tick + np.arange(n)
    return np.flatnonzero((ticks % every == 0) | (ticks == info.n_ticks - 1))


def skipped_last_row(first_tick: int, block: np.ndarray, selected: np.ndarray):
    """(tick, row copy) of the block's last row where ``every`` skipped it (``selected``:
    the logged rows of the block), else None. A sink writes it on close, so a run that ends
    early (terminated, failed, interrupted) still logs its last tick."""
    if len(block) and (not len(selected) or selected[-1] != len(block) - 1):
        return first_tick + len(block) - 1, block[-1].copy()
    return None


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
