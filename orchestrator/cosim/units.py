"""Units: what the master drives. One interface for FMUs and in-process components.

A unit exposes flat FMI-style variables (``Pa[1]``..), addressed by value reference, and
the FMI co-simulation life cycle. :class:`InProcessUnit` steps a component of the contract
directly (tests and the speed baseline); ``orchestrator.cosim.fmu_unit.FmuUnit`` drives an FMU
through fmpy. The master, the calibration and the Python API only see this interface.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np

from components.contract import Component, Kind, Type, copy_state
from orchestrator.cosim.ports import flat_names


@dataclass(frozen=True)
class Variable:
    """One flat scalar variable. ``causality``: input, output, parameter (or FMI's others)."""

    name: str
    vr: int
    causality: str
    type: str = "Real"
    physical_unit: str = ""   # e.g. "m/s"; "" when the model gives none
    start: Any = None
    description: str = ""
    port: str = ""        # vector port name (``Pa`` for ``Pa[3]``)
    index: int = 0        # 0-based position in the port
    variability: str = ""  # FMI 2: continuous, discrete, fixed, tunable or constant
    # an Enumeration's declared type: its name and its items, (name, value) in order
    declared_type: str = ""
    items: tuple[tuple[str, int], ...] = ()
    # the type as the modelDescription names it (FMI 3 ``Float64`` for ``type`` Real;
    # see ``fmi_types``); "" for FMI 2 and our components, where it is ``type``
    fmi_type: str = ""

    def __post_init__(self):
        if not self.variability:  # FMI 2's default, which only a Real can take
            object.__setattr__(self, "variability",
                               "continuous" if self.type == "Real" else "discrete")


class UnitError(RuntimeError):
    """A unit failed. Names the component, the function, the status, the time and the cause."""

    def __init__(self, unit: str, function: str, status: str, time: float, message: str):
        self.unit, self.function, self.status, self.time = unit, function, status, time
        self.log_message = message
        super().__init__(f"{unit}: {function} returned {status} at t = {time:.6g} s: {message}")


class UnitTerminated(Exception):
    """A unit ended the simulation itself (FMI 2: ``fmi2DoStep`` returned ``fmi2Discard``
    and ``fmi2GetBooleanStatus(fmi2Terminated)`` is true). ``last_time`` (s) is its
    ``fmi2LastSuccessfulTime``: how far it got. Not a failure: the run ends cleanly."""

    def __init__(self, unit: str, time: float, last_time: float, message: str = ""):
        self.unit, self.time, self.last_time, self.log_message = unit, time, last_time, message
        super().__init__(f"terminated by {unit} at t = {last_time:.6g} s"
                         + (f": {message}" if message else ""))


class VariableQueries:
    """Read-only queries over ``variables`` (flat name -> Variable), shared by every unit
    and by the scenario checks' static stand-ins."""

    variables: dict[str, Variable]

    def vrs(self, names: Sequence[str]) -> np.ndarray:
        """Value references of ``names``, read-only: an array fixed once made lets an
        FmuUnit find its converted buffers by identity on the per-tick path."""
        arr = np.array([self.variables[n].vr for n in names], dtype=np.uint32)
        arr.flags.writeable = False
        return arr

    def port_names(self, name: str) -> list[str]:
        """Flat names of a port (``Pa`` -> ``Pa[1]``..``Pa[5]``) or of one variable
        (a scalar, or ``Pa[3]``) -> itself; [] if there is none."""
        return flat_names(self.variables, name)

    def outputs(self) -> list[str]:
        return [n for n, v in self.variables.items() if v.causality == "output"]

    def inputs(self) -> list[str]:
        return [n for n, v in self.variables.items() if v.causality == "input"]


_perf_ns = time.perf_counter_ns


def timing_group(fname: str) -> str | None:
    """``fmi2DoStep``/``fmi3DoStep`` -> doStep; ``fmi2GetReal``, ``fmi3GetFloat32``.. ->
    get; the setters -> set; the life cycle and state calls -> None (not reported)."""
    if fname in ("fmi2DoStep", "fmi3DoStep"):
        return "doStep"
    if "FMUstate" in fname or "FMUState" in fname or fname == "fmi2SetupExperiment":
        return None
    for prefix, group in (("fmi2Get", "get"), ("fmi2Set", "set"), ("fmi3Get", "get"),
                          ("fmi3Set", "set")):
        if fname.startswith(prefix):
            return group
    return None


class Unit(VariableQueries, ABC):
    """The co-simulation slave interface the master uses (FMI 2 semantics, Real fast path)."""

    name: str
    model_name: str
    variables: dict[str, Variable]
    dependencies: dict[str, tuple[str, ...]]   # output -> inputs with direct feedthrough
    can_get_state: bool = True
    fmi_version: str = "2.0"  # of the calls the plan names (our components: FMI 2's)
    wall_ns: dict[str, int]   # FMI function name -> wall time spent in it (ns)
    # what a call's measured time counts for in wall_ns: 1 (every call timed), 0 (not
    # timed), n (a sampled tick standing for n ticks; set by Master.run, see timed_ticks)
    timing_weight: int = 1

    def timing(self) -> dict[str, float]:
        """Wall time (s) spent in doStep, get and set (every type) so far; inside
        ``Master.run`` an estimate from sampled ticks (see ``master.timed_ticks``)."""
        out = {"doStep": 0.0, "get": 0.0, "set": 0.0}
        for fname, ns in getattr(self, "wall_ns", {}).items():
            group = timing_group(fname)
            if group:
                out[group] += ns * 1e-9
        return out

    @abstractmethod
    def setup(self, start_time: float, parameters: Mapping[str, Any]) -> None:
        """Instantiate, set parameters (flat names), and initialise at ``start_time`` (s)."""

    @abstractmethod
    def get_real(self, vrs: np.ndarray) -> np.ndarray: ...

    @abstractmethod
    def set_real(self, vrs: np.ndarray, values: np.ndarray) -> None: ...

    @abstractmethod
    def do_step(self, t: float, h: float) -> None: ...

    # the master's per-tick path: calls bound once to fixed arrays (no per-call lookups)
    def bind_get_real(self, vrs: np.ndarray, out: np.ndarray) -> Callable[[], Any]:
        """A call that reads ``vrs`` into ``out`` (a contiguous float64 array that outlives
        the call)."""
        def get() -> None:
            out[:] = self.get_real(vrs)
        return get

    def bind_set_real(self, vrs: np.ndarray, src: np.ndarray) -> Callable[[], Any]:
        """A call that sets ``vrs`` from ``src`` (a contiguous float64 array, read at each
        call)."""
        def set_() -> None:
            self.set_real(vrs, src)
        return set_

    def bind_get(self, type_: str, vrs: np.ndarray, out: np.ndarray,
                 names: Sequence[str]) -> Callable[[], Any]:
        """A call that reads variables of FMI type ``type_`` (``vrs``, flat ``names``) into
        ``out`` (float64, as ``bind_get_real``): Integer and Enumeration values as they
        are, a Boolean as 0.0 or 1.0."""
        if type_ == "Real":
            return self.bind_get_real(vrs, out)
        names = list(names)

        def get() -> None:
            values = self.get_values(names)
            out[:] = [float(values[n]) for n in names]
        return get

    def bind_set(self, type_: str, vrs: np.ndarray, src: np.ndarray,
                 names: Sequence[str]) -> Callable[[], Any]:
        """A call that sets variables of FMI type ``type_`` from ``src`` (float64, read at
        each call; whole numbers for Integer and Enumeration, nonzero is true)."""
        if type_ == "Real":
            return self.bind_set_real(vrs, src)
        names = list(names)
        cast = bool if type_ == "Boolean" else int

        def set_() -> None:
            self.set_values({n: cast(v) for n, v in zip(names, src.tolist(), strict=True)})
        return set_

    @abstractmethod
    def get_values(self, names: list[str]) -> dict[str, Any]:
        """Variables of any type (Real, Integer, Boolean, String) by flat name."""

    @abstractmethod
    def set_values(self, values: Mapping[str, Any]) -> None:
        """Set variables of any type by flat name."""

    @abstractmethod
    def get_state(self) -> Any: ...

    @abstractmethod
    def set_state(self, state: Any) -> None: ...

    @abstractmethod
    def close(self) -> None:
        """Terminate and free; after an error only free. Safe to call twice."""

def flat_variables(component: type[Component]) -> dict[str, Variable]:
    """The flat variables of a component, from ``Component.layout()`` (the FMU adapter
    registers them from the same layout, so value references agree in and out of FMI)."""
    result: dict[str, Variable] = {}
    for port, first in component.layout():
        for i, (name, phys, start) in enumerate(
                zip(port.flat_names(), port.units(), port.start_values(), strict=True)):
            result[name] = Variable(name, first + i, port.kind.value, port.type.value, phys,
                                    start, port.description, port.name, i, port.variability)
    return result


class InProcessUnit(Unit):
    """Steps a component of the contract directly, with FMU-like lazy outputs."""

    def __init__(self, name: str, component: type[Component]):
        self.name = name
        self.model_name = component.fmu_name
        self.component_cls = component
        self.component = component()
        self.variables = flat_variables(component)
        self.dependencies = component.feedthrough()
        n = len(self.variables)
        self._values = np.zeros(n)       # every Real variable, indexed by vr
        self._other: dict[str, Any] = {}  # non-Real parameters, by port name
        self._slices = {}
        for port in component.ports:
            first = self.variables[port.flat_names()[0]].vr
            self._slices[port.name] = slice(first, first + port.width)
            if port.type is Type.REAL:
                self._values[self._slices[port.name]] = port.start_values()
            else:
                self._other[port.name] = port.coerce(port.start)
        self._inputs = {p.name: self._view(p) for p in component.ports_of(Kind.INPUT)}
        self._scalar_inputs = [(n, self._slices[n].start) for n, v in self._inputs.items()
                               if v is None]
        self._outputs = component.ports_of(Kind.OUTPUT)
        # (name, slice) per output port: _refresh runs several times per step
        self._output_slices = [(p.name, self._slices[p.name]) for p in self._outputs]
        self.params: dict[str, Any] = {}
        self.state: dict[str, Any] = {}
        self.time = 0.0
        self._dirty = True
        self.wall_ns = {"fmi2DoStep": 0, "fmi2GetReal": 0, "fmi2SetReal": 0}

    def _view(self, port):
        return self._values[self._slices[port.name]] if port.is_vector else None

    def _input_values(self) -> dict[str, Any]:
        """Vector inputs as views into the value table, scalar ones as floats."""
        ins = dict(self._inputs)
        for name, vr in self._scalar_inputs:
            ins[name] = float(self._values[vr])
        return ins

    def setup(self, start_time, parameters):
        for name, value in parameters.items():
            var = self.variables[name]
            if var.type == "Real":
                self._values[var.vr] = float(value)
            else:
                self._other[var.port] = self.component_cls.port(var.port).coerce(value)
        self.params = {}
        for port in self.component_cls.ports_of(Kind.PARAMETER):
            if port.type is Type.REAL:
                self.params[port.name] = port.coerce(self._values[self._slices[port.name]])
            else:
                self.params[port.name] = self._other[port.name]
        self.time = start_time
        with self._failing_as("fmi2ExitInitializationMode"):
            errors = self.component.check(self.params)
            if errors:
                raise UnitError(self.name, "fmi2ExitInitializationMode", "fmi2Error",
                                start_time, "; ".join(errors))
            self.state = self.component.initial_state(self.params)
        self._dirty = True

    @contextmanager
    def _failing_as(self, function: str):
        """An exception of the component's code becomes the UnitError an FMU gives (unit,
        FMI function, time, cause), so in-process and FMU runs fail alike."""
        try:
            yield
        except UnitError:
            raise
        except Exception as exc:
            raise UnitError(self.name, function, "fmi2Error", self.time,
                            f"{type(exc).__name__}: {exc}") from exc

    def _refresh(self):
        with self._failing_as("fmi2GetReal"):
            outs = self.component.outputs(self.time, self.state, self._input_values(),
                                          self.params)
        values = self._values
        for name, sl in self._output_slices:
            values[sl] = outs[name]
        self._dirty = False

    def get_real(self, vrs):
        w = self.timing_weight
        t0 = _perf_ns() if w else 0
        if self._dirty:
            self._refresh()  # the lazy output evaluation belongs to get, as in an FMU
        out = self._values[vrs]
        if w:
            self.wall_ns["fmi2GetReal"] += (_perf_ns() - t0) * w
        return out

    def set_real(self, vrs, values):
        w = self.timing_weight
        t0 = _perf_ns() if w else 0
        self._values[vrs] = values
        self._dirty = True
        if w:
            self.wall_ns["fmi2SetReal"] += (_perf_ns() - t0) * w

    def get_values(self, names):
        out = {}
        for name in names:
            var = self.variables[name]
            if var.type == "Real":
                out[name] = float(self.get_real(np.array([var.vr]))[0])
            else:
                out[name] = self._other[var.port]
        return out

    def set_values(self, values):
        for name, value in values.items():
            var = self.variables[name]
            if var.causality == "parameter" and self.params:  # as the FMU adapter does
                raise ValueError(f"{self.name}.{name} is a fixed parameter: set it before setup")
            if var.type == "Real":
                self.set_real(np.array([var.vr]), np.array([float(value)]))
            else:
                self._other[var.port] = self.component_cls.port(var.port).coerce(value)

    def do_step(self, t, h):
        self.time = t
        w = self.timing_weight
        t0 = _perf_ns() if w else 0
        with self._failing_as("fmi2DoStep"):
            self.state = self.component.advance(t, h, self.state, self._input_values(),
                                                self.params)
        self.time = t + h
        self._dirty = True
        if w:
            self.wall_ns["fmi2DoStep"] += (_perf_ns() - t0) * w

    def get_state(self):
        return (copy_state(self.state), self._values.copy(), self.time)

    def set_state(self, state):
        s, values, t = state
        self.state = copy_state(s)
        self._values[:] = values
        self.time = t
        self._dirty = True

    def close(self):
        pass
