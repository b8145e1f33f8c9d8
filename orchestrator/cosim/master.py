"""The lockstep master (docs/design.md §4).

At tick k (``t_k = t0 + k h``, integer ticks, never ``t += h``):
1. evaluate outputs in direct-feedthrough order (a plan compiled once from each unit's
   dependencies): set the inputs whose sources are known, get the outputs that are ready;
2. record every output for ``t_k``;
3. ``doStep(t_k, h)`` on every unit.

A feedthrough cycle is an error unless a connection in it is declared delayed; a delayed
input receives its source's value from the previous tick. After the last step the outputs
at ``t_end`` are evaluated and recorded too, so a run of N steps has N + 1 samples.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from math import isfinite as _isfinite

import numpy as np

from orchestrator.cosim.ports import flat_names
from orchestrator.cosim.units import Unit, UnitError, UnitTerminated


@dataclass(frozen=True)
class Connection:
    """``source.output -> target.input`` on flat variable names."""

    source: str
    output: str
    target: str
    input: str
    delayed: bool = False


class CycleError(ValueError):
    """No evaluation order exists. ``cycles``: each feedthrough cycle as its connections in
    loop order; ``links``: the same as text (``a.y -> b.u``, vector ports merged, see
    :func:`cycle_links`); ``stuck``: the outputs left unevaluated (loops and downstream)."""

    def __init__(self, cycles: list[list[Connection]], links: list[list[str]],
                 stuck: Sequence[str] = ()):
        self.cycles, self.links, self.stuck = cycles, links, list(stuck)
        if links:
            text = "; ".join(f"feedthrough cycle with no delayed connection: {', '.join(ln)} "
                             "(declare one of them delayed = true)" for ln in links)
        else:  # an output waits on a source that is never evaluated
            text = "no evaluation order for: " + ", ".join(self.stuck)
        super().__init__(text)


def feedthrough_cycles(units: Sequence[Unit],
                       connections: Sequence[Connection]) -> list[list[Connection]]:
    """The feedthrough loops: strongly connected components (Tarjan, iterative) of the graph
    on (unit, variable) with edges ``source.output -> target.input`` per non-delayed
    connection and ``input -> output`` per direct dependency. Each component with a cycle
    is returned as its connections in loop order (met on a walk from its first declared
    connection), in declaration order of those; outputs merely downstream are not in any."""
    live = [c for c in connections if not c.delayed]
    succ: dict[tuple[str, str], list[tuple[tuple[str, str], Connection | None]]] = {}
    for c in live:
        succ.setdefault((c.source, c.output), []).append(((c.target, c.input), c))
    for u in units:
        for out, ins in u.dependencies.items():
            for i in ins:
                succ.setdefault((u.name, i), []).append(((u.name, out), None))
    index: dict[tuple[str, str], int] = {}
    low: dict[tuple[str, str], int] = {}
    stack: list[tuple[str, str]] = []
    on_stack: set[tuple[str, str]] = set()
    components: list[set[tuple[str, str]]] = []

    def visit(node, work):
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        work.append((node, iter(succ.get(node, ()))))

    for root in list(succ):
        if root in index:
            continue
        work: list = []
        visit(root, work)
        while work:
            node, edges = work[-1]
            for nxt, _ in edges:
                if nxt not in index:
                    visit(nxt, work)
                    break
                if nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    members = set()
                    while node not in members:
                        members.add(stack.pop())
                    on_stack -= members
                    if len(members) > 1:  # edges alternate unit-to-unit and within a unit
                        components.append(members)
    cycles = []
    for members in components:
        first = next(c for c in live if (c.source, c.output) in members
                     and (c.target, c.input) in members)
        start = (first.source, first.output)
        seen, walk, loop = {start}, [iter(succ[start])], []
        while walk:  # depth first, inside the component
            for nxt, c in walk[-1]:
                if nxt not in members:
                    continue
                if c is not None:
                    loop.append(c)
                if nxt not in seen:
                    seen.add(nxt)
                    walk.append(iter(succ.get(nxt, ())))
                    break
            else:
                walk.pop()
        cycles.append(loop)
    cycles.sort(key=lambda loop: min(live.index(c) for c in loop))
    return cycles


def cycle_links(units: Sequence[Unit], cycle: Sequence[Connection]) -> list[str]:
    """``a.y -> b.u`` per link of a cycle, as a scenario writes it: the elements of one
    connection of whole vector ports (``y[i] -> u[i]`` for every i) merged into their ports,
    any other element on its own (``a.y[2] -> b.u[1]``)."""
    var = {u.name: u.variables for u in units}
    groups: dict[tuple[str, str, str, str], list[Connection]] = {}
    for c in cycle:
        key = (c.source, var[c.source][c.output].port or c.output,
               c.target, var[c.target][c.input].port or c.input)
        groups.setdefault(key, []).append(c)
    links = []
    for (s, sp, t, tp), cs in groups.items():
        whole = (len(cs) == len(flat_names(var[s], sp)) == len(flat_names(var[t], tp))
                 and all(var[s][c.output].index == var[t][c.input].index for c in cs))
        links += ([f"{s}.{sp} -> {t}.{tp}"] if whole else
                  [f"{c.source}.{c.output} -> {c.target}.{c.input}" for c in cs])
    return links


@dataclass
class _Get:
    unit: Unit
    vrs: np.ndarray
    slots: np.ndarray  # where the values go in the signal row (String: in ``strings``)
    type: str = "Real"
    names: tuple[str, ...] = ()


@dataclass
class _Set:
    unit: Unit
    vrs: np.ndarray
    slots: np.ndarray  # where the values come from in the signal row (String: ``strings``)
    type: str = "Real"
    names: tuple[str, ...] = ()


@dataclass
class Plan:
    """The evaluation order, compiled once: alternating set and get actions.

    ``signals`` are the outputs held in the float64 signal row, Real, Integer, Boolean
    and Enumeration alike (an int32 is exact in a float64; a Boolean is 0.0 or 1.0);
    ``strings`` are the String outputs, passed along their connections, not in the row.
    """

    actions: list[_Get | _Set]
    delayed: list[_Set]
    signals: list[tuple[str, str]]               # (unit, flat output) per row slot
    order: list[tuple[str, list[str]]] = field(default_factory=list)  # for `info`
    strings: list[tuple[str, str]] = field(default_factory=list)      # String outputs


def _by_type(unit, names: list[str]) -> dict[str, list[str]]:
    """``names`` grouped by FMI type, in order (value references are unique per type)."""
    groups: dict[str, list[str]] = {}
    for n in names:
        groups.setdefault(unit.variables[n].type, []).append(n)
    return groups


def compile_plan(units: Sequence[Unit], connections: Sequence[Connection]) -> Plan:
    """Order every unit's outputs so each is read after the inputs it depends on are set.

    Every output is evaluated: numeric ones into the signal row, String ones into the
    string table. A target reads its source's slot whatever the two types are; the scenario
    check allows only equal types, or a numeric source into a Real target where the
    connection declares the conversion."""
    by_name = {u.name: u for u in units}
    outputs = [(u.name, o) for u in units for o in u.outputs()]
    signals = [s for s in outputs if by_name[s[0]].variables[s[1]].type != "String"]
    strings = [s for s in outputs if by_name[s[0]].variables[s[1]].type == "String"]
    slot = {s: i for i, s in enumerate(signals)} | {s: i for i, s in enumerate(strings)}
    driver = {(c.target, c.input): c for c in connections}
    done: set[tuple[str, str]] = set()
    inputs_set: set[tuple[str, str]] = set()
    actions: list[_Get | _Set] = []
    order: list[tuple[str, list[str]]] = []
    pending = {u.name: [o for n, o in outputs if n == u.name] for u in units}

    def source_ready(unit: str, inp: str) -> bool:
        c = driver.get((unit, inp))
        return c is None or c.delayed or (c.source, c.output) in done

    def source_slot(unit: str, inp: str) -> int:
        c = driver[(unit, inp)]
        return slot[(c.source, c.output)]

    def emit_sets(unit: Unit, wanted: list[str]) -> None:
        todo = [i for i in wanted if (unit.name, i) not in inputs_set
                and (c := driver.get((unit.name, i))) is not None and not c.delayed
                and (c.source, c.output) in done]
        for typ, names in _by_type(unit, todo).items():
            actions.append(_Set(unit, unit.vrs(names),
                                np.array([source_slot(unit.name, i) for i in names]),
                                typ, tuple(names)))
        inputs_set.update((unit.name, i) for i in todo)

    while any(pending.values()):
        progressed = False
        for u in units:
            ready = [o for o in pending[u.name]
                     if all(source_ready(u.name, i) for i in u.dependencies.get(o, ()))]
            if not ready:
                continue
            needed = sorted({i for o in ready for i in u.dependencies.get(o, ())},
                            key=lambda n: (u.variables[n].type, u.variables[n].vr))
            emit_sets(u, needed)
            for typ, names in _by_type(u, ready).items():
                actions.append(_Get(u, u.vrs(names), np.array([slot[(u.name, o)]
                                                               for o in names]),
                                    typ, tuple(names)))
            order.append((u.name, ready))
            done.update((u.name, o) for o in ready)
            pending[u.name] = [o for o in pending[u.name] if o not in ready]
            progressed = True
        if not progressed:
            stuck = [f"{n}.{o}" for n, outs in pending.items() for o in outs]
            cycles = feedthrough_cycles(units, connections)
            raise CycleError(cycles, [cycle_links(units, c) for c in cycles], stuck)
    for u in units:  # every remaining connected input, for doStep
        emit_sets(u, [i for i in u.inputs()])
    delayed = []
    for c in connections:
        if c.delayed:
            tgt = by_name[c.target]
            delayed.append(_Set(tgt, tgt.vrs([c.input]), np.array([slot[(c.source, c.output)]]),
                                tgt.variables[c.input].type, (c.input,)))
    return Plan(actions, delayed, signals, order, strings)


TIMING_BLOCK = 8  # Master.run times one tick in each block of this many (see timed_ticks)
_PHI = (5 ** 0.5 - 1) / 2


def timed_ticks(start: int, end: int, block: int = TIMING_BLOCK):
    """The ticks of ``start..end-1`` whose unit calls are timed, with their weights: one
    tick in each block of ``block`` ticks (the last block may be shorter), weighted by the
    block's length, so the weights sum to the ticks run. Its place in the block follows a
    Weyl sequence (``frac(j phi)`` for block j), which has no period, so a model whose cost
    repeats every few ticks is not sampled always at its slow or its fast tick."""
    for j, lo in enumerate(range(start, end, block)):
        n = min(block, end - lo)
        yield lo + int((j * _PHI) % 1.0 * n), n


class HistoryNotKept(RuntimeError):
    """The run kept only a window of ticks, not its whole history."""


class Master:
    """Advances units in lockstep and hands every signal at every tick to its sinks.

    With ``keep=True`` (the default here) ``results`` is a (ticks, signals) float64 array
    filled up to ``ticks_done``. With ``keep=False`` only a window of ``flush_every`` + 1
    rows is held, so memory does not grow with the run length; ``results`` then raises
    :class:`HistoryNotKept`. ``taps`` and then ``sinks`` (see ``orchestrator.run.recording``)
    get the recorded rows in blocks of ``flush_every`` ticks, so a killed run loses at most
    that many; they must copy what they keep.
    """

    flush_every = 500  # ticks: ~25 ms of a native run; fewer, larger blocks for the sinks

    def __init__(self, units: Sequence[Unit], connections: Sequence[Connection],
                 start: float, stop: float, step: float, keep: bool = True):
        if not (step > 0 and math.isfinite(step) and math.isfinite(stop - start)):
            raise ValueError(f"start, stop and step must be finite and step > 0 s (got "
                             f"{start}, {stop}, {step})")
        self.units = list(units)
        self.start, self.step_size = float(start), float(step)
        self.n_steps = int(round((stop - start) / step))
        self.plan = compile_plan(self.units, connections)
        self._cur = np.zeros(len(self.plan.signals))
        self._row_at = 0  # the buffer row being evaluated (the failure path fills it)
        self.strings = [""] * len(self.plan.strings)  # String outputs of the current tick
        # (tick, values) where the String outputs changed, since the last flush: strings are
        # discrete and rare, so the sinks record them on change
        self._string_changes: list[tuple[int, tuple[str, ...]]] = []
        self._strings_seen: list[str] | None = None
        self._ops = self._compile_ops()
        self._delayed_ops = [self._delayed_op(a) for a in self.plan.delayed]
        self._do_steps = [u.do_step for u in self.units]
        self.tick = 0
        self.keep = keep
        rows = self.n_steps + 1 if keep else min(self.n_steps + 1, self.flush_every + 1)
        self._buf = np.full((rows, len(self.plan.signals)), np.nan)
        self._base = 0  # the tick of the buffer's row 0
        self.ticks_done = 0
        self._evaluated = False
        self.taps: list = []   # always fed (e.g. the running summary), before the sinks
        self.sinks: list = []
        self._flushed = 0
        self.terminated: UnitTerminated | None = None  # set when a unit ended the run

    @property
    def results(self) -> np.ndarray:
        """Every recorded tick, (ticks, signals); only on a master built with ``keep``."""
        if not self.keep:
            raise HistoryNotKept(
                "this run kept only a window of ticks, not its history: build the master "
                "with keep=True (Simulation.load(..., keep_results=True)) to read results")
        return self._buf

    @property
    def last_row(self) -> np.ndarray:
        """The signal row of the last evaluated tick (a view; NaN before the first)."""
        return self._buf[max(self.ticks_done - 1 - self._base, 0)]

    def time(self, tick: int | None = None) -> float:
        return self.start + (self.tick if tick is None else tick) * self.step_size

    @property
    def times(self) -> np.ndarray:
        return self.start + np.arange(self.ticks_done) * self.step_size

    def evaluate(self) -> np.ndarray:
        """Outputs at the current tick, in plan order; recorded into ``results``."""
        self._evaluate()
        return self._buf[self._row_at]

    def _evaluate(self) -> None:
        at = self.tick - self._base
        if at >= len(self._buf):
            self._slide()
            at = self.tick - self._base
        if self._delayed_ops and self.tick > 0:
            prev = self._buf[at - 1]
            for set_delayed in self._delayed_ops:
                set_delayed(prev)
        self._row_at = at
        for op in self._ops:
            op()
        self._buf[at] = self._cur
        if self.strings and self.strings != self._strings_seen:
            self._strings_seen = list(self.strings)
            self._string_changes.append((self.tick, tuple(self.strings)))
        self.ticks_done = self.tick + 1
        self._evaluated = True
        if self.ticks_done - self._flushed >= self.flush_every:
            self.flush()

    def _compile_ops(self) -> list[Callable[[], object]]:
        """The plan's actions as argument-free calls, run in order each tick.

        ``_cur`` is the tick's row, written in place: a get writes straight into its slots
        when they are contiguous (else into a scratch array, then scattered), a set reads
        its slots from it; each unit call is bound once to those arrays. Finite screen: one
        dot product over the whole row before each set that follows a get, and at the end
        (stale slots hold last tick's values, screened then), so a non-finite output is
        caught before it reaches another unit and blamed on the first get of the tick that
        produced one (see _screen_failed)."""
        cur = self._cur
        dot = cur.dot
        ops: list[Callable[[], object]] = []
        gets: list[_Get] = []  # in plan order, for blame
        unscreened = False

        def screen(gets: tuple[_Get, ...]) -> Callable[[], object]:
            def check() -> None:
                # non-finite when any value is (one cheap call), or on overflow, which the
                # full test clears
                if not _isfinite(dot(cur)) and not np.isfinite(cur).all():
                    self._screen_failed(gets, self._buf[self._row_at])
            return check

        def scattered(call, view, slots) -> Callable[[], object]:
            def get() -> None:
                call()
                cur[slots] = view
            return get

        def gathered(call, view, slots) -> Callable[[], object]:
            def set_() -> None:
                view[:] = cur[slots]  # faster than cur.take(slots, out=view)
                call()
            return set_

        for a in self.plan.actions:
            is_get = isinstance(a, _Get)
            if a.type == "String":  # not in the row: nothing to screen
                ops.append(self._string_op(a))
                continue
            if not is_get and unscreened:
                ops.append(screen(tuple(gets)))
                unscreened = False
            lo = int(a.slots[0]) if len(a.slots) else 0
            contiguous = np.array_equal(a.slots, np.arange(lo, lo + len(a.slots)))
            view = cur[lo:lo + len(a.slots)] if contiguous else np.empty(len(a.slots))
            if is_get:
                call = a.unit.bind_get(a.type, a.vrs, view, a.names)
                ops.append(call if contiguous else scattered(call, view, a.slots))
                gets.append(a)
                unscreened = True
            else:
                call = a.unit.bind_set(a.type, a.vrs, view, a.names)
                ops.append(call if contiguous else gathered(call, view, a.slots))
        if unscreened:
            ops.append(screen(tuple(gets)))
        return ops

    def _string_op(self, a: _Get | _Set) -> Callable[[], object]:
        """A get or set of String variables through the ``strings`` table (the slow, any
        type path of the unit: strings are rare and short)."""
        strings, unit, pairs = self.strings, a.unit, list(zip(a.names, a.slots.tolist(),
                                                              strict=True))
        if isinstance(a, _Get):
            def get() -> None:
                values = unit.get_values([n for n, _ in pairs])
                for n, s in pairs:
                    strings[s] = values[n]
            return get

        def set_() -> None:
            unit.set_values({n: strings[s] for n, s in pairs})
        return set_

    def _delayed_op(self, a: _Set) -> Callable[[np.ndarray], object]:
        """Sets a delayed input from the previous tick's row (``prev``); a String one from
        the string table, which still holds the previous tick's values then."""
        if a.type == "String":
            op = self._string_op(a)
            return lambda prev: op()
        buf = np.empty(len(a.slots))
        call = a.unit.bind_set(a.type, a.vrs, buf, a.names)
        slots = a.slots

        def set_delayed(prev: np.ndarray) -> None:
            prev.take(slots, out=buf)
            call()
        return set_delayed

    def _screen_failed(self, gets: tuple[_Get, ...], row: np.ndarray) -> None:
        """Raise for the first get of this tick (in plan order) that read a non-finite
        value, after recording the outputs read before it into ``row``."""
        cur = self._cur
        for action in gets:
            values = cur[action.slots]
            if not np.isfinite(values).all():
                cur[~np.isfinite(cur)] = 0.0  # the screen's stale-slot premise holds again
                self._raise_non_finite(action, values)
            row[action.slots] = values
        # only stale slots (a screen failed before, caught by the caller): clear them
        cur[~np.isfinite(cur)] = 0.0

    def _raise_non_finite(self, action: _Get, values: np.ndarray) -> None:
        names = [self.plan.signals[s][1] for s, v in zip(action.slots, values, strict=True)
                 if not np.isfinite(v)]
        raise UnitError(action.unit.name, "fmi2GetReal", "non-finite output", self.time(),
                        "non-finite values in " + ", ".join(names[:8])
                        + (" ..." if len(names) > 8 else ""))

    def flush(self) -> None:
        """Hand the rows recorded since the last flush to every tap and sink, and the String
        changes to those that take them (``write_strings(changes)``: (tick, values in
        ``plan.strings`` order) per change)."""
        if self.ticks_done > self._flushed:
            block = self._buf[self._flushed - self._base:self.ticks_done - self._base]
            changes, self._string_changes = self._string_changes, []
            for sink in (*self.taps, *self.sinks):
                sink.write(self._flushed, block)
                if changes and hasattr(sink, "write_strings"):
                    sink.write_strings(changes)
            self._flushed = self.ticks_done

    def _slide(self) -> None:
        """Window mode: flush, then keep only the last row (delayed inputs read it)."""
        self.flush()
        self._buf[0] = self._buf[self.ticks_done - 1 - self._base]
        self._buf[1:] = np.nan
        self._base = self.ticks_done - 1

    def step(self) -> None:
        """Record the current tick (if not yet) and advance every unit by one step."""
        if self.tick >= self.n_steps:
            raise StopIteration("the run is at its stop time")
        if not self._evaluated:
            self._evaluate()
        t, h = self.start + self.tick * self.step_size, self.step_size  # as self.time()
        try:
            for do_step in self._do_steps:
                do_step(t, h)
        except UnitTerminated as stop:
            self._end_early(stop, t, h)
            return
        self.tick += 1
        self._evaluated = False

    def _end_early(self, stop: UnitTerminated, t: float, h: float) -> None:
        """A unit ended the simulation during the step from ``t`` (s). The units after it
        finish the step; when the unit got to the step's end (its last successful time is
        ``t + h``) that tick is evaluated and recorded as the last one, else the run ends
        at ``t``, the last tick every unit reached."""
        self.terminated = stop
        rest = self._do_steps[[u.name for u in self.units].index(stop.unit) + 1:]
        for do_step in rest:
            try:
                do_step(t, h)
            except UnitTerminated:  # a second request in the same step: the first is named
                pass
        if abs(stop.last_time - (t + h)) <= 1e-6 * h:
            self.tick += 1
            self._evaluated = False
            self.evaluate()
        self.n_steps = self.tick

    def run(self, until_tick: int | None = None,
            on_tick: Callable[[int], None] | None = None) -> None:
        """Step up to ``until_tick`` (default: the end) and evaluate the final tick."""
        end = self.n_steps if until_tick is None else min(until_tick, self.n_steps)
        if self._evaluated and self.tick < end:
            self.step()  # its outputs were evaluated (and timed) already: time it whole
            if on_tick is not None:
                on_tick(self.tick)
            end = min(end, self.n_steps)  # a unit may have ended the run
        # per-unit timing on sampled ticks only: the others make no clock calls
        samples = timed_ticks(self.tick, end)
        timed, weight = next(samples, (end, 0))
        evaluate, do_steps, start, h = self._evaluate, self._do_steps, self.start, self.step_size
        try:
            self._weigh(0)
            for tick in range(self.tick, end):  # step(), unrolled
                if tick == timed:
                    self._weigh(weight)
                evaluate()
                t = start + tick * h  # as self.time()
                try:
                    for do_step in do_steps:
                        do_step(t, h)
                except UnitTerminated as stop:
                    self._end_early(stop, t, h)
                    break
                self.tick = tick + 1
                self._evaluated = False
                if tick == timed:
                    self._weigh(0)
                    timed, weight = next(samples, (end, 0))
                if on_tick is not None:
                    on_tick(tick + 1)
        finally:
            self._weigh(1)
        if not self._evaluated:
            self.evaluate()

    def _weigh(self, weight: int) -> None:
        for u in self.units:
            u.timing_weight = weight

    def signal(self, unit: str, port_names: Sequence[str]) -> np.ndarray:
        """Recorded columns for flat outputs of a unit, shape (ticks_done, len(port_names))."""
        idx = [self.plan.signals.index((unit, n)) for n in port_names]
        return self.results[: self.ticks_done, idx]

