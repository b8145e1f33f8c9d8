"""The plain Python executor of the plan (``plan.py``): any unit, every FMI type.

Each :class:`~orchestrator.cosim.plan.Call` is bound once to the unit's own call
(``Unit.bind_get``/``bind_set``, which go through ``FmuUnit``'s choke point), reading and
writing ``cur``, the row of the tick being evaluated; a :class:`Screen` checks the whole
row. The C kernel (``kernel.py``) runs the same plan; both leave the same rows, the same
FMU calls and the same errors. ``ticks_recorded`` and ``ticks_stepped`` say how far a
block got when a call raised.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from orchestrator.cosim.plan import Call, Plan, Screen
from orchestrator.cosim.units import Unit, UnitError


def raise_non_finite(plan: Plan, cur: np.ndarray, gets: Sequence[Call], row: np.ndarray,
                     t: float) -> None:
    """A screen found a non-finite value in ``cur``: raise for the first of this tick's
    ``gets`` (in plan order) that read one, after recording the outputs read before it
    into ``row``. Non-finite slots are cleared (they are stale for the next screen)."""
    for call in gets:
        values = cur[call.slots]
        if not np.isfinite(values).all():
            cur[~np.isfinite(cur)] = 0.0
            names = [plan.signals[s][1] for s, v in zip(call.slots, values, strict=True)
                     if not np.isfinite(v)]
            raise UnitError(call.unit, call.fmi, "non-finite output", t,
                            "non-finite values in " + ", ".join(names[:8])
                            + (" ..." if len(names) > 8 else ""))
        row[call.slots] = values
    cur[~np.isfinite(cur)] = 0.0  # only stale slots: a screen failed before


class PythonExecutor:
    """Runs the plan through the units' Python calls."""

    name = "python"

    def __init__(self, plan: Plan, units: Sequence[Unit]):
        self.plan = plan
        self.units = {u.name: u for u in units}
        self.steps = [self.units[n] for n in plan.steps]
        self.cur = np.zeros(len(plan.signals))   # the tick's row, written in place
        self.strings = [""] * len(plan.strings)  # String outputs of the current tick
        # (tick, values) where they changed, until the master hands them on: strings are
        # discrete and rare, so the sinks record them on change
        self.string_changes: list[tuple[int, tuple[str, ...]]] = []
        self._strings_seen: list[str] | None = None
        self.ticks_recorded = self.ticks_stepped = 0
        self._t, self._row = 0.0, self.cur
        self._ops = []
        gets: list[Call] = []
        for c in plan.sequence:
            if isinstance(c, Screen):
                self._ops.append(self._screen(tuple(gets)))
            else:
                self._ops.append(self._bind(c, self.cur))
                if c.is_get and c.in_row:
                    gets.append(c)
        self._delayed = [self._bind_delayed(c) for c in plan.delayed]

    def _bind(self, c: Call, row: np.ndarray) -> Callable[[], object]:
        """``c`` as an argument-free call on ``row``: straight into or out of its slots
        when they are contiguous, else through a scratch array."""
        unit = self.units[c.unit]
        if not c.in_row:
            return self._string_call(c)
        lo = int(c.slots[0]) if len(c.slots) else 0
        if np.array_equal(c.slots, np.arange(lo, lo + len(c.slots))):
            view = row[lo:lo + len(c.slots)]
            bind = unit.bind_get if c.is_get else unit.bind_set
            return bind(c.type, c.vrs, view, c.names)
        scratch, slots = np.empty(len(c.slots)), c.slots
        if c.is_get:
            get = unit.bind_get(c.type, c.vrs, scratch, c.names)

            def scattered() -> None:
                get()
                row[slots] = scratch
            return scattered
        set_ = unit.bind_set(c.type, c.vrs, scratch, c.names)

        def gathered() -> None:
            scratch[:] = row[slots]
            set_()
        return gathered

    def _string_call(self, c: Call) -> Callable[[], object]:
        """A get or set of String variables through the ``strings`` table (strings are
        rare and short: the unit's any-type path)."""
        strings, unit = self.strings, self.units[c.unit]
        pairs = list(zip(c.names, c.slots.tolist(), strict=True))
        if c.is_get:
            def get() -> None:
                values = unit.get_values([n for n, _ in pairs])
                for n, s in pairs:
                    strings[s] = values[n]
            return get

        def set_() -> None:
            unit.set_values({n: strings[s] for n, s in pairs})
        return set_

    def _bind_delayed(self, c: Call) -> Callable[[np.ndarray], object]:
        """Sets a delayed input from the previous tick's row; a String one from the string
        table, which still holds the previous tick's values then."""
        if not c.in_row:
            op = self._string_call(c)
            return lambda prev: op()
        buf = np.empty(len(c.slots))
        call = self.units[c.unit].bind_set(c.type, c.vrs, buf, c.names)
        slots = c.slots

        def set_delayed(prev: np.ndarray) -> None:
            prev.take(slots, out=buf)
            call()
        return set_delayed

    def _screen(self, gets: tuple[Call, ...]) -> Callable[[], object]:
        cur, isfinite = self.cur, np.isfinite

        def screen() -> None:
            if not isfinite(cur).all():
                raise_non_finite(self.plan, cur, gets, self._row, self._t)
        return screen

    def evaluate(self, tick: int, t: float, row: np.ndarray, prev: np.ndarray | None) -> None:
        """The outputs of ``tick`` (at ``t``) into ``row``; first the delayed inputs, from
        ``prev``. String outputs that changed are noted in ``string_changes``."""
        self._t, self._row = t, row
        if prev is not None:
            for set_delayed in self._delayed:
                set_delayed(prev)
        for op in self._ops:
            op()
        row[:] = self.cur
        if self.strings and self.strings != self._strings_seen:
            self._strings_seen = list(self.strings)
            self.string_changes.append((tick, tuple(self.strings)))

    def step(self, t: float, h: float) -> None:
        for unit in self.steps:
            unit.do_step(t, h)

    def run(self, first: int, rows: np.ndarray, prev: np.ndarray | None, start: float,
            h: float, timed: Mapping[int, int]) -> None:
        """Evaluate, record into ``rows`` and step the ticks ``first, first + 1, ...``;
        the units time their calls on the ticks in ``timed`` (tick -> weight) only."""
        for i, row in enumerate(rows):
            tick = first + i
            t = start + tick * h  # as Master.time()
            w = timed.get(tick)
            if w:
                self._weigh(w)
            self.evaluate(tick, t, row, (prev if i == 0 else rows[i - 1]) if tick > 0
                          else None)
            self.ticks_recorded = tick + 1
            self.step(t, h)
            self.ticks_stepped = tick + 1
            if w:
                self._weigh(0)

    def _weigh(self, weight: int) -> None:
        for u in self.steps:
            u.timing_weight = weight
