"""Python API: load a scenario, run it (whole or step by step), read results, summarise.

    from orchestrator.run.session import Simulation
    with Simulation.load("paper_circle", overrides={"controller.gamma": 3.0}) as sim:
        sim.run_until(5.0)
        print(sim.get("plant.Pa"))
        sim.run()
        print(sim.summary())         # tracking figures, computed as the run goes

    # the whole history only when asked (memory grows with the run length):
    with Simulation.load("paper_circle", keep_results=True) as sim:
        sim.run()
        res = sim.results()          # {"time": (n,), "plant.Pa": (n, 5), ...}
"""

from __future__ import annotations

import functools
import time
from pathlib import Path
from typing import Any

import numpy as np

from components import REGISTRY
from orchestrator.cosim.calibration import calibrate_jacobian
from orchestrator.cosim.master import HistoryNotKept, Master
from orchestrator.cosim.ports import parse_port_ref
from orchestrator.cosim.scenario import ComponentSpec, Scenario, load_scenario
from orchestrator.cosim.units import InProcessUnit, Unit, UnitError
from orchestrator.run.metrics import SUMMARY_TRANSIENT_S, RunningSummary, summarize


def make_unit(spec: ComponentSpec, log_sink=None) -> Unit:
    """The unit of a checked component: an FmuUnit, or our component in-process.
    ``log_sink(unit, status, category, message)`` receives the FMU's log messages."""
    if spec.fmu is None:
        return InProcessUnit(spec.name, REGISTRY[spec.component])
    from orchestrator.cosim.fmu_unit import open_fmu

    return open_fmu(spec.name, spec.fmu, log_sink=log_sink)


def _open(method):
    """Refuse a closed simulation: its units are freed, and an FMU called after
    fmi2FreeInstance crashes the process."""

    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        if self._closed:
            raise RuntimeError(f"the simulation is closed: {method.__name__}() needs an open "
                               "one (call it inside the with block, or load it again)")
        return method(self, *args, **kwargs)

    return wrapper


class Simulation:
    """A checked scenario with its units set up and a master ready at the start time.

    ``keep_results``: keep every tick for :meth:`results` (memory grows with the run:
    8 bytes per signal and tick); without it the master holds a bounded window and the
    summary is accumulated as the run goes. ``executor``: "auto" (the C kernel where it
    can drive every unit), "kernel" or "python" (see ``Master``).

    After :meth:`close` (the end of its ``with`` block) every method raises RuntimeError.
    """

    def __init__(self, scenario: Scenario, log_sink=None, keep_results: bool = False,
                 scenario_s: float | None = None, executor: str = "auto"):
        self._closed = False
        self.scenario = scenario
        self._log_sink = log_sink
        self.units: list[Unit] = []
        self.calibrated_J0: np.ndarray | None = None
        # s per setup step, for summary.json (the caller may add the scenario's load)
        self.setup_times: dict[str, float] = dict.fromkeys(
            ("unpack_s", "load_s", "instantiate_s", "calibration_s", "plan_s"), 0.0)
        if scenario_s is not None:  # reading, checking and building what it names
            self.setup_times = {"scenario_s": scenario_s, **self.setup_times}
        try:
            self._setup()
            t0 = time.perf_counter()
            self.master = Master(self.units, scenario.connections, scenario.start,
                                 scenario.stop, scenario.step, keep=keep_results,
                                 executor=executor)
            self.setup_times["plan_s"] = time.perf_counter() - t0
            self._columns = self._port_columns()
            # the summary's "after the transient" window: 2 s, or half of a shorter run
            self._summary = RunningSummary(min(SUMMARY_TRANSIENT_S,
                                               (scenario.stop - scenario.start) / 2),
                                           roles=scenario.tracking, columns=self._columns)
            self._tap = _SummaryTap(self)
            self.master.observe(self._tap)
        except BaseException:
            self.close()
            raise

    @classmethod
    def load(cls, source: str | Path | None = None, overrides: dict[str, Any] | None = None,
             stop_time: float | None = None, inprocess: bool = False,
             step: float | None = None, keep_results: bool = False,
             executor: str = "auto", build: bool = True) -> Simulation:
        """``stop_time`` and ``step`` (s) replace the scenario file's values; ``build``:
        (re)build our FMUs it names first, when missing or stale."""
        t0 = time.perf_counter()
        scenario = load_scenario(source, overrides, stop_time, inprocess, step=step,
                                 build=build)
        return cls(scenario, keep_results=keep_results,
                   scenario_s=time.perf_counter() - t0, executor=executor)

    def _setup(self) -> None:
        sc = self.scenario
        cal = sc.calibration
        specs = list(sc.components.values())
        if cal:  # the plant first: the controller's J0 comes from driving it
            specs.sort(key=lambda s: s.name != cal["plant"])
        params = {s.name: dict(s.parameters) for s in specs}
        times, clock = self.setup_times, time.perf_counter
        for spec in specs:
            t0 = clock()
            unit = make_unit(spec, self._log_sink)
            self.units.append(unit)
            unpack = getattr(unit, "unpack_s", 0.0)
            times["unpack_s"] += unpack
            times["load_s"] += clock() - t0 - unpack
            if cal and spec.name == cal["controller"]:
                for i, v in enumerate(self.calibrated_J0.reshape(-1), start=1):
                    params[spec.name][f"J0[{i}]"] = float(v)
            t0 = clock()
            unit.setup(sc.start, {**params[spec.name], **spec.inputs})  # inputs: start values
            times["instantiate_s"] += clock() - t0
            if cal and spec.name == cal["plant"]:
                t0 = clock()
                self.calibrated_J0 = calibrate_jacobian(unit, sc.start, sc.step, cal["delta"],
                                                       cal.get("settle", 0.0))
                times["calibration_s"] += clock() - t0
        order = {name: i for i, name in enumerate(sc.components)}
        self.units.sort(key=lambda u: order[u.name])
        self.parameters = params

    # --- stepping -------------------------------------------------------------------------
    @property
    @_open
    def time(self) -> float:
        """Current communication point (s)."""
        return self.master.time()

    @_open
    def step(self) -> None:
        self.master.step()

    @_open
    def run_until(self, t: float) -> None:
        """Advance to the communication point nearest t (s) and evaluate its outputs."""
        tick = int(round((t - self.master.start) / self.master.step_size))
        self.master.run(until_tick=tick)

    @_open
    def run(self, on_block=None) -> None:
        """To the stop time; ``on_block(tick)`` after each block of ticks."""
        self.master.run(on_block=on_block)

    # --- variables --------------------------------------------------------------------------
    def _unit(self, comp: str) -> Unit:
        for u in self.units:
            if u.name == comp:
                return u
        raise KeyError(f"unknown component {comp!r}")

    @_open
    def get(self, ref: str) -> Any:
        """Current value of ``component.port`` or ``component.port[i]``, any type (a vector
        port returns an array), read from the unit now: after ``run_until`` these are the
        outputs of the tick just evaluated; after ``step`` the unit is at the next tick and
        has not yet received that tick's inputs."""
        unit, names, scalar = self._resolve(ref)
        if unit.variables[names[0]].type == "Real" and unit.fmi_version == "2.0":
            values = unit.get_real(unit.vrs(names)).copy()  # FMI 3: by name (arrays)
        else:
            values = list(unit.get_values(names).values())
        return values[0] if scalar else np.asarray(values)

    @_open
    def set(self, ref: str, value) -> None:
        """Set an input or a tunable parameter. Unconnected inputs keep the value; connected
        ones are overwritten by the master at the next evaluation. Anything else (an output,
        a fixed parameter) raises ValueError before the unit is touched: FMI forbids it, and
        a unit refusing a set call cannot step again."""
        unit, names, _ = self._resolve(ref)
        var = unit.variables[names[0]]
        if not (var.causality == "input"
                or (var.causality == "parameter" and var.variability == "tunable")):
            what = f"{var.variability} {var.causality}" if var.causality == "parameter" \
                else var.causality
            what = ("an " if what[:1] in "aeiou" else "a ") + what
            raise ValueError(f"cannot set {ref!r}: it is {what}; only inputs and tunable "
                             "parameters can be set while the simulation runs (parameters: "
                             "Simulation.load(..., overrides={...}))")
        if unit.variables[names[0]].type == "Real" and unit.fmi_version == "2.0":
            unit.set_real(unit.vrs(names), np.broadcast_to(np.asarray(value, float), len(names)))
        else:
            values = value if isinstance(value, list | tuple) else [value] * len(names)
            unit.set_values(dict(zip(names, values, strict=True)))

    def _resolve(self, ref: str):
        parsed = parse_port_ref(ref)
        if parsed is None:
            raise KeyError(f"{ref!r} is not of the form component.port")
        unit = self._unit(parsed.component)
        names = unit.port_names(parsed.name)
        if not names:
            raise KeyError(f"{parsed.component} has no port {parsed.name!r}")
        return unit, names, parsed.name in unit.variables

    # --- results ----------------------------------------------------------------------------
    def _port_columns(self) -> dict[str, tuple[list[int], bool, Any]]:
        """``component.port`` -> (signal columns, scalar?, dtype) in the master's row: the
        row is float64; Integer and Enumeration ports come out as int64, Boolean as bool."""
        cols: dict[str, list[int]] = {}
        dtypes: dict[str, Any] = {}
        signals = self.master.plan.signals
        for col, (unit, name) in enumerate(signals):
            var = self._unit(unit).variables[name]
            key = f"{unit}.{var.port or name}"
            cols.setdefault(key, []).append(col)
            dtypes[key] = _DTYPES.get(var.type)
        return {k: (idx, len(idx) == 1 and "[" not in signals[idx[0]][1], dtypes[k])
                for k, idx in cols.items()}

    @_open
    def results(self, copy: bool = True) -> dict[str, np.ndarray]:
        """Recorded signals keyed by ``component.port``; vectors are (ticks, size) arrays.
        Only on a simulation loaded with ``keep_results=True``. ``copy=False``: read-only
        views of the history where a port's columns are consecutive (copying every port
        of a 20 s run costs 30 ms), for a caller that only reads them."""
        m = self.master
        if not m.keep:
            raise HistoryNotKept(
                "results() needs the whole history, which this simulation does not keep: "
                "load it with Simulation.load(..., keep_results=True) (8 bytes per signal "
                f"and tick, {8 * len(m.plan.signals) * (m.n_steps + 1) / 1e6:.3g} MB here); "
                "summary() and get() work without it")
        if copy:
            return _as_ports(m.times, m.results[: m.ticks_done], self._columns)
        history = m.results[: m.ticks_done].view()
        history.flags.writeable = False
        columns = {k: (_as_slice(idx), scalar, dtype)
                   for k, (idx, scalar, dtype) in self._columns.items()}
        return _as_ports(m.times, history, columns)

    @_open
    def summary(self) -> dict[str, Any]:
        """Tracking figures (see :func:`summarize`) of the ticks recorded so far."""
        # not a flush: a failing sink must not stop the summary
        self._tap.catch_up(self.master)
        return self._summary.figures()

    def close(self) -> None:
        self._closed = True
        for u in self.units:
            try:
                u.close()
            except Exception:  # closing must not hide the original failure
                pass

    @_open
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


_DTYPES = {"Integer": np.int64, "Enumeration": np.int64, "Boolean": np.bool_,  # else float64
           # FMI 3's other types (fmi_types)
           "Float32": np.float32, "UInt64": np.uint64,
           **dict.fromkeys(("Int8", "UInt8", "Int16", "UInt16", "UInt32", "Int64"), np.int64)}


def _as_ports(times: np.ndarray, data: np.ndarray,
              columns: dict[str, tuple[list[int] | slice, bool, Any]]) -> dict[str, np.ndarray]:
    """Rows (ticks, signals) as ``{"time": times, "component.port": (ticks,) or (ticks,
    size)}`` by ``columns`` (see ``Simulation._port_columns``)."""
    out: dict[str, np.ndarray] = {"time": times}
    for key, (idx, scalar, dtype) in columns.items():
        block = data[:, idx] if dtype is None else data[:, idx].astype(dtype)
        out[key] = block[:, 0] if scalar else block
    return out


def _as_slice(idx: list[int]) -> list[int] | slice:
    """``idx`` as a slice where it is a run of consecutive columns (indexing gives a view)."""
    return slice(idx[0], idx[-1] + 1) if idx == list(range(idx[0], idx[-1] + 1)) else idx


class _SummaryTap:
    """Feeds each recorded tick, once, to the simulation's running summary: the blocks the
    master flushes, and on :meth:`catch_up` the ticks still waiting in its window.

    It holds neither the simulation nor the master (the master holds it): without that
    cycle a finished run's history (25 MB for 20 s) is freed when its last reference
    goes, and the next run reuses its pages instead of faulting in fresh ones."""

    def __init__(self, sim: Simulation):
        self.summary = sim._summary
        self.start, self.step_size = sim.master.start, sim.master.step_size  # s
        self.done = 0  # ticks summarised
        # by port only what the tracking figures read (copying every port out of every
        # block cost ~1 us per tick of a native run); the rest from the raw rows. A port
        # on consecutive columns is a view of the block (the figures keep no reference)
        self.columns = {k: (_as_slice(idx), scalar, dtype)
                        for k, (idx, scalar, dtype) in sim._columns.items()
                        if sim._summary.wanted(k)}

    def write(self, first_tick: int, block: np.ndarray) -> None:
        skip = self.done - first_tick
        if skip >= len(block):
            return
        block = block[max(skip, 0):]
        first_tick = max(first_tick, self.done)
        times = self.start + (first_tick + np.arange(len(block))) * self.step_size
        self.summary.add(_as_ports(times, block, self.columns), rows=block)
        self.done = first_tick + len(block)

    def catch_up(self, master: Master) -> None:
        if master.ticks_done > self.done:
            self.write(self.done, master.rows(self.done, master.ticks_done))


__all__ = ["HistoryNotKept", "Simulation", "UnitError", "summarize", "make_unit"]
