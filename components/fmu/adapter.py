"""One generic adapter: any component of the contract as a pythonfmu ``Fmi2Slave``.

Nothing here is specific to a component: the variables, the modelDescription and the
behaviour all come from the component's port declaration (``components.contract``).

- Variables are registered in the order of ``Component.layout()`` (declaration order,
  vectors flattened to ``name[1]..name[n]``), the layout the master's in-process unit reads
  too, so value references agree in and out of FMI; ModelStructure lists
  ``Component.feedthrough()``.
- Outputs are computed lazily, as in ``InProcessUnit``: setting an input marks the outputs
  dirty, and the next output read recomputes them for the current inputs at the current
  communication point (direct feedthrough).
- Parameters are checked at exitInitializationMode with ``component.check``; each message
  names the parameter and its allowed range. pythonfmu turns the raised exception into an
  error status (``fmi2Fatal`` in pythonfmu 0.7.0: its C layer maps every Python exception to
  that) and forwards the logged messages to the FMI logger first.
- An exception in a step is logged with its traceback through the FMI logger and the step
  returns ``False``, which pythonfmu reports as ``fmi2Discard`` (the instance stays valid,
  so a careless host cannot crash on a second call).
- FMU state = every variable value + the component's explicit state + time, serialised
  as checked, versioned JSON (``state_codec``; never pickle: a state may come from a file),
  where pythonfmu's default only saves registered variables.
- No FMU writes to stdout: all messages go through the FMI logger.
"""

from __future__ import annotations

import ctypes
import functools
import os
import sys
import traceback
from typing import Any, ClassVar
from xml.etree.ElementTree import Element

import numpy as np
from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

from components.contract import Component, Kind, Port, Type, copy_state
from components.fmu import description, state_codec
from components.fmu.description import GENERATOR, guid_for, model_description, start_values

# re-exported for callers that knew them here
__all__ = ["ComponentSlave", "ParameterError", "slave_class", "model_description", "guid_for",
           "GENERATOR", "base_unit"]
base_unit = description.base_unit

_CONVERT = {Type.REAL: float, Type.INTEGER: int, Type.BOOLEAN: bool, Type.STRING: str}
_PYFMU_TYPE = {Type.REAL: Real, Type.INTEGER: Integer, Type.BOOLEAN: Boolean, Type.STRING: String}


class ParameterError(ValueError):
    """Invalid parameters at exitInitializationMode (message names parameter and range)."""


# pythonfmu 0.7.0: when a Python call raises, its C layer releases its references to the
# slave instance, its class and its log queue (cleanPyObject), and fmi2FreeInstance releases
# them a second time. Every raise that leaves an entry point therefore first takes one extra
# reference to each, so the double release leaves live (leaked) objects instead of freed
# memory that later crashes the host. The references are taken in C and owned by no Python
# container: a list holding them would release them all at interpreter exit.
def _hold(slave: Fmi2Slave) -> None:
    for obj in (slave, type(slave), slave.log_queue):
        ctypes.pythonapi.Py_IncRef(ctypes.py_object(obj))


def _entry(method):
    """Wrap an FMI entry point: hold the references pythonfmu will over-release on a raise."""
    @functools.wraps(method)
    def wrapper(self, *args, **kwargs):
        try:
            return method(self, *args, **kwargs)
        except BaseException:
            _hold(self)
            raise
    return wrapper


def _initial(port: Port) -> Fmi2Initial | None:
    name = description.initial(port)
    return None if name is None else Fmi2Initial[name]


# --- the slave --------------------------------------------------------------------------
class ComponentSlave(Fmi2Slave):
    """Generic pythonfmu slave for ``component_cls`` (set by :func:`slave_class`)."""

    component_cls: ClassVar[type[Component]]
    source_hash: ClassVar[str] = ""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        cls = self.component_cls
        self.description = cls.fmu_description
        # pythonfmu put the resources folder at sys.path[0] for the import of the slave
        # module; the module is imported now, so leave the host's sys.path as it was.
        res = self.resources
        if res and os.path.isfile(os.path.join(res, "slavemodule.txt")) and res in sys.path:
            sys.path.remove(res)
        self.component = cls()
        self._ports = cls.layout()
        vals: list[Any] = []
        kinds = {t: set() for t in Type}
        settable = {t: set() for t in Type}
        inputs_only = {t: set() for t in Type}
        for port, first in self._ports:
            vals.extend(start_values(port))
            vrs = range(first, first + port.width)
            kinds[port.type].update(vrs)
            if port.kind is not Kind.OUTPUT:
                settable[port.type].update(vrs)
            if port.kind is Kind.INPUT:
                inputs_only[port.type].update(vrs)
        self._vals = vals
        self._type_vrs = {t: frozenset(v) for t, v in kinds.items()}
        self._settable_init = {t: frozenset(v) for t, v in settable.items()}
        self._settable_run = {t: frozenset(v) for t, v in inputs_only.items()}
        self._settable = self._settable_init
        self._in_ports = [(p, f) for p, f in self._ports if p.kind is Kind.INPUT]
        self._out_ports = [(p, f) for p, f in self._ports if p.kind is Kind.OUTPUT]
        self._par_ports = [(p, f) for p, f in self._ports if p.kind is Kind.PARAMETER]
        self._out_vr_set = frozenset(f + i for p, f in self._out_ports for i in range(p.width))
        # input values are rebuilt per port, only for the ports set since the last build
        self._in_index = {p.name: (f, p.width, p.is_vector) for p, f in self._in_ports}
        self._port_of_vr: list[str | None] = [None] * len(vals)
        for port, first in self._in_ports:
            self._port_of_vr[first:first + port.width] = [port.name] * port.width
        self._in_cache: dict[str, Any] = {}
        self._stale: set[str | None] = set(self._in_index)
        for port, first in self._ports:
            var_cls = _PYFMU_TYPE[port.type]
            for i, name in enumerate(port.flat_names()):
                vr = first + i
                self.register_variable(var_cls(
                    name, causality=Fmi2Causality[description.causality(port)],
                    variability=Fmi2Variability[description.variability(port)],
                    initial=_initial(port), description=port.description,
                    getter=self._getter(vr), setter=self._setter(vr, port.type)))
        self.params: dict[str, Any] = {}
        self.state: dict[str, Any] = {}
        self.time = 0.0
        self._initialized = False
        self._dirty = True

    # pythonfmu's per-variable accessors (used by its defaults only; the fast paths below
    # work on the value list directly)
    def _getter(self, vr: int):
        def get():
            if self._dirty and vr in self._out_vr_set:
                self._refresh()
            return self._vals[vr]
        return get

    def _setter(self, vr: int, typ: Type):
        conv = _CONVERT[typ]

        def set_(value):
            self._vals[vr] = conv(value)
            self._stale.add(self._port_of_vr[vr])
            self._dirty = True
        return set_

    # --- XML -----------------------------------------------------------------------------
    def to_xml(self, model_options: dict[str, str] | None = None) -> Element:
        return model_description(self.component_cls, guid_for(self.component_cls,
                                                               self.source_hash),
                                 self.modelName, self.log_categories)

    # --- values --------------------------------------------------------------------------
    def _port_value(self, port: Port, first: int) -> Any:
        if port.size is None:
            return self._vals[first]
        return np.array(self._vals[first:first + port.width], dtype=float)

    def _inputs(self) -> dict[str, Any]:
        cache = self._in_cache
        if self._stale:
            vals = self._vals
            for name in self._stale:
                spec = self._in_index.get(name)
                if spec is not None:
                    first, width, vector = spec
                    cache[name] = (np.array(vals[first:first + width], dtype=float) if vector
                                   else vals[first])
            self._stale.clear()
        return dict(cache)

    def _collect_params(self) -> dict[str, Any]:
        return {p.name: p.coerce(self._port_value(p, f)) for p, f in self._par_ports}

    def _refresh(self) -> None:
        if not self._initialized:  # outputs read in initialization mode
            params = self._checked_params()
            state = self.component.initial_state(params)
        else:
            params, state = self.params, self.state
        outs = self.component.outputs(self.time, state, self._inputs(), params)
        vals = self._vals
        for port, first in self._out_ports:
            value = outs[port.name]
            if port.size is None:
                vals[first] = _CONVERT[port.type](value)
            else:
                vals[first:first + port.width] = np.asarray(value, dtype=float).tolist()
        self._dirty = False

    def _checked_params(self) -> dict[str, Any]:
        params = self._collect_params()
        errors = self.component.check(params)
        if errors:
            text = (f"{self.component_cls.fmu_name} ({self.instance_name}): invalid "
                    "parameters: " + "; ".join(errors))
            self.log(text, Fmi2Status.error)
            raise ParameterError(text)
        return params

    @_entry
    def _get(self, vrs, typ: Type) -> list:
        if not self._type_vrs[typ].issuperset(vrs):
            bad = [vr for vr in vrs if vr not in self._type_vrs[typ]]
            raise TypeError(f"valueReference(s) {bad} are not of type {typ.value}")
        if self._dirty:
            self._refresh()
        vals = self._vals
        return [vals[vr] for vr in vrs]

    @_entry
    def _set(self, vrs, values, typ: Type) -> None:
        if not self._settable[typ].issuperset(vrs):
            bad = [vr for vr in vrs if vr not in self._settable[typ]]
            raise TypeError(f"valueReference(s) {bad} cannot be set as {typ.value} now "
                            "(wrong type, an output, or a parameter after initialization)")
        vals = self._vals
        if typ is Type.REAL:
            for vr, v in zip(vrs, values, strict=True):
                vals[vr] = v
        else:
            conv = _CONVERT[typ]
            for vr, v in zip(vrs, values, strict=True):
                vals[vr] = conv(v)
        self._stale.update(map(self._port_of_vr.__getitem__, vrs))
        self._dirty = True

    def get_real(self, vrs):
        return self._get(vrs, Type.REAL)

    def get_integer(self, vrs):
        return self._get(vrs, Type.INTEGER)

    def get_boolean(self, vrs):
        return self._get(vrs, Type.BOOLEAN)

    def get_string(self, vrs):
        return self._get(vrs, Type.STRING)

    def set_real(self, vrs, values):
        self._set(vrs, values, Type.REAL)

    def set_integer(self, vrs, values):
        self._set(vrs, values, Type.INTEGER)

    def set_boolean(self, vrs, values):
        self._set(vrs, values, Type.BOOLEAN)

    def set_string(self, vrs, values):
        self._set(vrs, values, Type.STRING)

    # --- life cycle ----------------------------------------------------------------------
    @_entry
    def setup_experiment(self, start_time: float, stop_time=None, tolerance=None):
        self.time = float(start_time)
        self._dirty = True

    @_entry
    def enter_initialization_mode(self):
        self._initialized = False
        self._settable = self._settable_init
        self._dirty = True

    @_entry
    def exit_initialization_mode(self):
        try:
            self.params = self._checked_params()
            self.state = self.component.initial_state(self.params)
        except ParameterError:
            raise
        except Exception:
            self.log("exitInitializationMode failed:\n" + traceback.format_exc(),
                     Fmi2Status.error)
            raise
        self._initialized = True
        self._settable = self._settable_run
        self._dirty = True

    @_entry
    def do_step(self, current_time: float, step_size: float) -> bool:
        try:
            self.state = self.component.advance(current_time, step_size, self.state,
                                                self._inputs(), self.params)
        except Exception:
            self.log(f"{self.component_cls.fmu_name} ({self.instance_name}): doStep at "
                     f"t = {current_time!r} s, h = {step_size!r} s raised:\n"
                     + traceback.format_exc(), Fmi2Status.error)
            return False  # pythonfmu: fmi2Discard; the instance stays usable
        self.time = current_time + step_size
        self._dirty = True
        return True

    @_entry
    def terminate(self):
        pass

    # --- FMU state -----------------------------------------------------------------------
    @_entry
    def _get_fmu_state(self) -> dict[str, Any]:
        return {"vals": list(self._vals), "state": copy_state(self.state),
                "params": copy_state(self.params), "time": self.time,
                "initialized": self._initialized}

    @_entry
    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        if "error" in state:
            raise ValueError(f"cannot restore the FMU state: {state['error']}")
        vals = state["vals"]
        if not isinstance(vals, list) or len(vals) != len(self._vals) or \
                not isinstance(state.get("time"), float | int):
            raise ValueError("cannot restore the FMU state: not one of "
                             f"{self.component_cls.fmu_name}")
        self._vals[:] = state["vals"]
        self.state = copy_state(state["state"])
        self.params = copy_state(state["params"])
        self.time = state["time"]
        self._initialized = state["initialized"]
        self._settable = self._settable_run if self._initialized else self._settable_init
        self._stale.update(self._in_index)
        self._dirty = True  # recompute outputs from the restored state and inputs

    # called on the class: an exception here would be over-released too, and there is no
    # instance to hold, so these report problems through the state instead of raising
    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        try:
            return state_codec.dumps(state)
        except Exception as e:
            return state_codec.dumps({"error": f"serialisation failed: {e!r}"})

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> dict[str, Any]:
        try:
            state = state_codec.loads(data)  # JSON, checked: nothing in it is run
        except Exception as e:
            return {"error": f"not a serialised {GENERATOR} state: {e}"}
        if not ({"vals", "state"} <= state.keys() or "error" in state):
            return {"error": f"not a serialised {GENERATOR} state"}
        return state


def slave_class(component: type[Component], source_hash: str = "") -> type[ComponentSlave]:
    """A concrete ``Fmi2Slave`` subclass for ``component``."""
    return type(f"{component.fmu_name}Slave", (ComponentSlave,),
                {"component_cls": component, "source_hash": source_hash,
                 "__module__": __name__})
