"""The lockstep master (docs/design.md §4).

At tick k (``t_k = t0 + k h``, integer ticks, never ``t += h``):
1. evaluate outputs in direct-feedthrough order (the plan, ``plan.py``, compiled once from
   each unit's dependencies): set the inputs whose sources are known, get the outputs
   that are ready;
2. record every output for ``t_k``;
3. ``doStep(t_k, h)`` on every unit.

A feedthrough cycle is an error unless a connection in it is declared delayed; a delayed
input receives its source's value from the previous tick. After the last step the outputs
at ``t_end`` are evaluated and recorded too, so a run of N steps has N + 1 samples.

An executor runs the plan: the C kernel where it can drive every unit, else the plain
Python executor (``kernel.executor_for``); both give the same rows, bit for bit. The
master runs blocks of ticks up to the next flush and hands each block to its observers.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from orchestrator.cosim.kernel import executor_for
from orchestrator.cosim.plan import (  # noqa: F401 - the master's names for them
    Connection,
    CycleError,
    Plan,
    compile_plan,
    cycle_links,
    feedthrough_cycles,
)
from orchestrator.cosim.units import Unit, UnitTerminated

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
    """Advances units in lockstep and hands every signal at every tick to its observers.

    With ``keep=True`` (the default here) ``results`` is a (ticks, signals) float64 array
    filled up to ``ticks_done``. With ``keep=False`` only a window of ``flush_every`` + 1
    rows is held, so memory does not grow with the run length; ``results`` then raises
    :class:`HistoryNotKept`. The observers (:meth:`observe`: the running summary, the
    sinks, a progress bar; see ``orchestrator.run.recording``) get the recorded rows in
    blocks of ``flush_every`` ticks, in the order they were added, so a killed run loses
    at most one block; they must copy what they keep. ``executor``: "auto" (the C kernel
    where it can), "kernel" or "python"; ``executor_reason`` says why Python runs it.
    """

    flush_every = 500  # ticks: ~25 ms of a native run; fewer, larger blocks for the sinks

    def __init__(self, units: Sequence[Unit], connections: Sequence[Connection],
                 start: float, stop: float, step: float, keep: bool = True,
                 executor: str = "auto"):
        if not (step > 0 and math.isfinite(step) and math.isfinite(stop - start)):
            raise ValueError(f"start, stop and step must be finite and step > 0 s (got "
                             f"{start}, {stop}, {step})")
        self.units = list(units)
        self.start, self.step_size = float(start), float(step)
        self.n_steps = int(round((stop - start) / step))
        self.plan = compile_plan(self.units, connections)
        self.executor, self.executor_reason = executor_for(self.plan, self.units, executor)
        self.tick = 0
        self.keep = keep
        rows = self.n_steps + 1 if keep else min(self.n_steps + 1, self.flush_every + 1)
        self._buf = np.full((rows, len(self.plan.signals)), np.nan)
        self._base = 0  # the tick of the buffer's row 0
        self.ticks_done = 0
        self._evaluated = False
        self.observers: list = []
        self._flushed = 0
        self.terminated: UnitTerminated | None = None  # set when a unit ended the run

    @property
    def strings(self) -> list[str]:
        """The String outputs of the current tick, in ``plan.strings`` order."""
        return self.executor.strings

    def observe(self, observer) -> None:
        """Hand every recorded block to ``observer`` (``write(first_tick, rows)``, and
        ``write_strings(changes)`` where it has one), after the ones added before."""
        self.observers.append(observer)

    @property
    def results(self) -> np.ndarray:
        """Every recorded tick, (ticks, signals); only on a master built with ``keep``."""
        if not self.keep:
            raise HistoryNotKept(
                "this run kept only a window of ticks, not its history: build the master "
                "with keep=True (Simulation.load(..., keep_results=True)) to read results")
        return self._buf

    def rows(self, first: int, end: int) -> np.ndarray:
        """The recorded rows of ticks ``first..end-1`` still held (a view): with a window,
        only those since the last flush (and the last row before it)."""
        if not self._base <= first <= end <= self.ticks_done:
            raise IndexError(f"ticks {first}..{end - 1} are not held (held: "
                             f"{self._base}..{self.ticks_done - 1})")
        return self._buf[first - self._base:end - self._base]

    @property
    def last_row(self) -> np.ndarray:
        """The signal row of the last evaluated tick (a view; NaN before the first)."""
        return self._buf[max(self.ticks_done - 1 - self._base, 0)]

    def time(self, tick: int | None = None) -> float:
        return self.start + (self.tick if tick is None else tick) * self.step_size

    @property
    def times(self) -> np.ndarray:
        return self.start + np.arange(self.ticks_done) * self.step_size

    def _prev(self) -> np.ndarray | None:
        """The previous tick's row, which the delayed inputs read (from tick 1)."""
        return self._buf[self.tick - 1 - self._base] if self.tick > 0 else None

    def evaluate(self) -> np.ndarray:
        """Outputs at the current tick, in plan order; recorded into ``results``."""
        row = self._buf[self.tick - self._base]
        self.executor.evaluate(self.tick, self.time(), row, self._prev())
        self.ticks_done = self.tick + 1
        self._evaluated = True
        self._flush_if_full()
        return row

    def _flush_if_full(self) -> None:
        if self.ticks_done - self._flushed >= self.flush_every:
            self.flush()
            if not self.keep:  # keep only the last row (delayed inputs read it)
                self._buf[0] = self._buf[self.ticks_done - 1 - self._base]
                self._buf[1:] = np.nan
                self._base = self.ticks_done - 1

    def flush(self) -> None:
        """Hand the rows recorded since the last flush to every observer, and the String
        changes to those that take them (``write_strings(changes)``: (tick, values in
        ``plan.strings`` order) per change)."""
        if self.ticks_done > self._flushed:
            block = self.rows(self._flushed, self.ticks_done)
            changes = list(self.executor.string_changes)
            self.executor.string_changes.clear()
            for observer in self.observers:
                observer.write(self._flushed, block)
                if changes and hasattr(observer, "write_strings"):
                    observer.write_strings(changes)
            self._flushed = self.ticks_done

    def step(self) -> None:
        """Record the current tick (if not yet) and advance every unit by one step."""
        if self.tick >= self.n_steps:
            raise StopIteration("the run is at its stop time")
        if not self._evaluated:
            self.evaluate()
        t, h = self.time(), self.step_size
        try:
            self.executor.step(t, h)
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
        steps = self.plan.steps
        by_name = {u.name: u for u in self.units}
        for name in steps[steps.index(stop.unit) + 1:]:
            try:
                by_name[name].do_step(t, h)
            except UnitTerminated:  # a second request in the same step: the first is named
                pass
        if abs(stop.last_time - (t + h)) <= 1e-6 * h:
            self.tick += 1
            self._evaluated = False
            self.evaluate()
        self.n_steps = self.tick

    def run(self, until_tick: int | None = None,
            on_block: Callable[[int], None] | None = None) -> None:
        """Step up to ``until_tick`` (default: the end) and evaluate the final tick;
        ``on_block(tick)`` after each block (a signal check, say)."""
        end = self.n_steps if until_tick is None else min(until_tick, self.n_steps)
        if self._evaluated and self.tick < end:
            self.step()  # its outputs were evaluated (and timed) already: time it whole
            end = min(end, self.n_steps)  # a unit may have ended the run
        timed = dict(timed_ticks(self.tick, end))  # per-unit timing on these ticks only
        ex = self.executor
        try:
            self._weigh(0)
            while self.tick < end and self.terminated is None:
                n = min(end - self.tick, self.flush_every - (self.tick - self._flushed))
                at = self.tick - self._base
                ex.ticks_recorded, ex.ticks_stepped = self.ticks_done, self.tick
                try:
                    ex.run(self.tick, self._buf[at:at + n], self._prev(), self.start,
                           self.step_size, timed)
                except UnitTerminated as stop:
                    self._sync(ex)
                    self._end_early(stop, self.time(), self.step_size)
                    break
                except BaseException:
                    self._sync(ex)
                    raise
                self._sync(ex)
                self._flush_if_full()
                if on_block is not None:
                    on_block(self.tick)
        finally:
            self._weigh(1)
        if not self._evaluated:
            self.evaluate()

    def _sync(self, ex) -> None:
        """The ticks the executor recorded and stepped (it raised, or its block ended)."""
        self.ticks_done, self.tick = ex.ticks_recorded, ex.ticks_stepped
        self._evaluated = self.ticks_done > self.tick

    def _weigh(self, weight: int) -> None:
        for u in self.units:
            u.timing_weight = weight

    def signal(self, unit: str, port_names: Sequence[str]) -> np.ndarray:
        """Recorded columns for flat outputs of a unit, shape (ticks_done, len(port_names))."""
        idx = [self.plan.signals.index((unit, n)) for n in port_names]
        return self.results[: self.ticks_done, idx]
