"""The plan: what the master does at every tick, compiled once, as plain data (§4).

- :func:`dependency_graph`: (unit, variable) nodes, edges along the undelayed connections
  and each unit's input -> output feedthrough;
- :func:`feedthrough_cycles`: its loops (an error unless a connection in them is delayed);
- :func:`compile_plan`: the per-tick sequence, each :class:`Call` one FMI call on one unit
  with its value references and row slots, and :class:`Screen` where the row is checked
  for non-finite values; then the delayed sets and the doStep order.

The scenario checks read it (the order, the cycles), and so do both executors
(``executor.PythonExecutor`` and the C kernel, ``kernel.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from orchestrator.cosim.fmi_types import NOT_IN_ROW, call_name
from orchestrator.cosim.ports import flat_names
from orchestrator.cosim.units import Unit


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


Node = tuple[str, str]  # (unit, flat variable)


def dependency_graph(units: Sequence[Unit], connections: Sequence[Connection]
                     ) -> dict[Node, list[tuple[Node, Connection | None]]]:
    """Successors of each (unit, variable): ``source.output -> target.input`` per undelayed
    connection (with it), ``input -> output`` per direct dependency (with None)."""
    succ: dict[Node, list[tuple[Node, Connection | None]]] = {}
    for c in connections:
        if not c.delayed:
            succ.setdefault((c.source, c.output), []).append(((c.target, c.input), c))
    for u in units:
        for out, ins in u.dependencies.items():
            for i in ins:
                succ.setdefault((u.name, i), []).append(((u.name, out), None))
    return succ


def feedthrough_cycles(units: Sequence[Unit],
                       connections: Sequence[Connection]) -> list[list[Connection]]:
    """The feedthrough loops: strongly connected components (Tarjan, iterative) of the graph
    on (unit, variable) with edges ``source.output -> target.input`` per non-delayed
    connection and ``input -> output`` per direct dependency. Each component with a cycle
    is returned as its connections in loop order (met on a walk from its first declared
    connection), in declaration order of those; outputs merely downstream are not in any."""
    live = [c for c in connections if not c.delayed]
    succ = dependency_graph(units, connections)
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


@dataclass(frozen=True, eq=False)
class Call:
    """One FMI call of the tick: ``fmi`` (``fmi2GetReal``, ``fmi3SetFloat32``, ...) on
    ``unit`` for the value references ``vrs`` (flat ``names``; the elements of an FMI 3
    array share its value reference), whose values go to or come from ``slots`` of the
    signal row (String and Binary: of the string table)."""

    unit: str
    fmi: str
    type: str
    vrs: np.ndarray
    slots: np.ndarray
    names: tuple[str, ...]

    @property
    def is_get(self) -> bool:
        return self.fmi[4:7] == "Get"

    @property
    def in_row(self) -> bool:
        """Numeric: its values are in the signal row (String and Binary are not)."""
        return self.type not in NOT_IN_ROW


@dataclass(frozen=True)
class Screen:
    """Every value of the row must be finite here: before each set that follows a get, and
    at the end of the evaluation, so a non-finite output reaches no other unit. It is
    blamed on the first get of the tick (in plan order) that read one."""


@dataclass
class Plan:
    """The evaluation order, compiled once.

    ``sequence`` runs each tick: the calls that set inputs and get outputs, with the
    screens; ``delayed`` sets the delayed inputs from the previous tick's row first (from
    tick 1); ``steps`` is the order of doStep. ``signals`` are the outputs held in the
    float64 signal row, Real, Integer, Boolean and Enumeration alike (an int32 is exact in
    a float64; a Boolean is 0.0 or 1.0); ``strings`` are the String outputs, passed along
    their connections, not in the row.
    """

    sequence: list[Call | Screen]
    delayed: list[Call]
    steps: list[str]
    signals: list[tuple[str, str]]               # (unit, flat output) per row slot
    order: list[tuple[str, list[str]]] = field(default_factory=list)  # for `info`
    strings: list[tuple[str, str]] = field(default_factory=list)      # String outputs
    graph: dict = field(default_factory=dict)    # dependency_graph

    @property
    def calls(self) -> list[Call]:
        return [c for c in self.sequence if isinstance(c, Call)]


def _call(unit, get: bool, typ: str, names: list[str], slots: list[int]) -> Call:
    return Call(unit.name, call_name(unit.fmi_version, get, typ), typ, unit.vrs(names),
                np.array(slots, dtype=np.int64), tuple(names))


def _by_type(unit, names: list[str]) -> dict[str, list[str]]:
    """``names`` grouped by FMI type, in order."""
    groups: dict[str, list[str]] = {}
    for n in names:
        groups.setdefault(unit.variables[n].type, []).append(n)
    return groups


def _with_screens(calls: list[Call]) -> list[Call | Screen]:
    """A screen before each numeric set that follows a numeric get, and at the end
    (String and Binary calls are not in the row: nothing to screen)."""
    out: list[Call | Screen] = []
    unscreened = False
    for c in calls:
        if c.in_row:
            if c.is_get:
                unscreened = True
            elif unscreened:
                out.append(Screen())
                unscreened = False
        out.append(c)
    if unscreened:
        out.append(Screen())
    return out


def compile_plan(units: Sequence[Unit], connections: Sequence[Connection]) -> Plan:
    """Order every unit's outputs so each is read after the inputs it depends on are set.

    Every output is evaluated: numeric ones into the signal row, String ones into the
    string table. A target reads its source's slot whatever the two types are; the scenario
    check allows only equal types, or a numeric source into a Real target where the
    connection declares the conversion."""
    by_name = {u.name: u for u in units}
    # Binary outputs are not evaluated: they are not connected (the scenario check)
    outputs = [(u.name, o) for u in units for o in u.outputs()
               if u.variables[o].type != "Binary"]
    signals = [s for s in outputs if by_name[s[0]].variables[s[1]].type not in NOT_IN_ROW]
    strings = [s for s in outputs if by_name[s[0]].variables[s[1]].type in NOT_IN_ROW]
    slot = {s: i for i, s in enumerate(signals)} | {s: i for i, s in enumerate(strings)}
    driver = {(c.target, c.input): c for c in connections}
    done: set[tuple[str, str]] = set()
    inputs_set: set[tuple[str, str]] = set()
    calls: list[Call] = []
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
            calls.append(_call(unit, False, typ, names,
                               [source_slot(unit.name, i) for i in names]))
        inputs_set.update((unit.name, i) for i in todo)

    while any(pending.values()):
        progressed = False
        for u in units:
            ready = [o for o in pending[u.name]
                     if all(source_ready(u.name, i) for i in u.dependencies.get(o, ()))]
            if not ready:
                continue
            needed = sorted({i for o in ready for i in u.dependencies.get(o, ())},
                            key=lambda n: (u.variables[n].type, u.variables[n].vr,
                                           u.variables[n].index))
            emit_sets(u, needed)
            for typ, names in _by_type(u, ready).items():
                calls.append(_call(u, True, typ, names, [slot[(u.name, o)] for o in names]))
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
    delayed: list[Call] = []
    merged: dict[tuple[str, str], tuple[list[str], list[int]]] = {}
    for c in connections:
        if c.delayed:
            tgt = by_name[c.target]
            typ = tgt.variables[c.input].type
            if tgt.fmi_version.startswith("3"):  # one call per type: whole arrays
                names, slots = merged.setdefault((c.target, typ), ([], []))
                names.append(c.input)
                slots.append(slot[(c.source, c.output)])
                continue
            delayed.append(_call(tgt, False, typ, [c.input], [slot[(c.source, c.output)]]))
    for (target, typ), (names, slots) in merged.items():
        delayed.append(_call(by_name[target], False, typ, names, slots))
    return Plan(_with_screens(calls), delayed, [u.name for u in units], signals, order,
                strings, dependency_graph(units, connections))
