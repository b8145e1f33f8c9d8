"""The component contract: ports declared once, as data, and pure step functions.

A component is a class with a tuple of :class:`Port` and four methods:

- ``check(params) -> list[str]``: every out-of-range parameter, as messages that name the
  parameter and its allowed range (empty when all are valid);
- ``initial_state(params) -> State``: the explicit state record (components that draw
  random numbers declare an integer ``seed`` parameter; there is no global RNG);
- ``outputs(t, state, inputs, params) -> dict``: output values at time ``t`` (s), reading
  only the inputs each output declares in ``depends_on`` plus the state;
- ``advance(t, h, state, inputs, params) -> State``: the state at ``t + h`` with inputs
  held constant over ``[t, t + h]``.

Nothing here knows about FMI: the FMU adapter (``components.fmu``) and the orchestrator's
in-process unit both read the same declaration. Scalars are Python floats/ints/bools/strs;
vector ports (``size`` set) are 1-D float64 arrays.
"""

from __future__ import annotations

import copy
import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np


class Kind(enum.Enum):
    INPUT = "input"
    OUTPUT = "output"
    PARAMETER = "parameter"


class Type(enum.Enum):
    REAL = "Real"
    INTEGER = "Integer"
    BOOLEAN = "Boolean"
    STRING = "String"


@dataclass(frozen=True)
class Port:
    """One port. ``size=None`` is a scalar; an int is a vector flattened to ``name[1..size]``.

    ``depends_on`` lists, for outputs, the inputs with direct feedthrough (FMI
    ModelStructure dependencies). ``choices`` restricts string parameters. ``unit`` is one
    unit string or a tuple with one per element.
    """

    name: str
    kind: Kind
    unit: str | tuple[str, ...] = "1"
    start: Any = 0.0
    description: str = ""
    size: int | None = None
    type: Type = Type.REAL
    depends_on: tuple[str, ...] = ()
    choices: tuple[str, ...] = ()

    @property
    def width(self) -> int:
        return 1 if self.size is None else self.size

    @property
    def is_vector(self) -> bool:
        return self.size is not None

    @property
    def variability(self) -> str:
        """FMI 2 variability: parameters are fixed (set before initialisation only);
        Real inputs and outputs continuous, others discrete."""
        if self.kind is Kind.PARAMETER:
            return "fixed"
        return "continuous" if self.type is Type.REAL else "discrete"

    def flat_names(self) -> list[str]:
        """FMI 2 variable names: ``x`` for scalars, ``x[1]``..``x[n]`` for vectors."""
        if self.size is None:
            return [self.name]
        return [f"{self.name}[{i}]" for i in range(1, self.size + 1)]

    def units(self) -> list[str]:
        """Unit per flat element (a vector may mix units, e.g. Pa = m, m, m, rad, rad)."""
        if isinstance(self.unit, tuple):
            assert len(self.unit) == self.width, self.name
            return list(self.unit)
        return [self.unit] * self.width

    def start_values(self) -> list[Any]:
        """Start value per flat element."""
        if self.size is None:
            return [self.start]
        arr = np.broadcast_to(np.asarray(self.start, dtype=float), (self.size,))
        return [float(v) for v in arr]

    def coerce(self, value: Any) -> Any:
        """Value in the contract's in-memory form (float, int, bool, str or float64 array)."""
        if self.size is not None:
            arr = np.array(value, dtype=float).reshape(-1)
            if arr.size == 1 and self.size != 1:
                arr = np.full(self.size, arr[0])
            if arr.size != self.size:
                raise ValueError(f"{self.name}: expected {self.size} values, got {arr.size}")
            return arr
        if isinstance(value, np.ndarray):
            value = value.reshape(-1)[0] if value.size == 1 else value
        if self.type is Type.REAL:
            return float(value)
        if self.type is Type.INTEGER:
            return int(value)
        if self.type is Type.BOOLEAN:
            return bool(value)
        return str(value)


def inp(name: str, unit: str = "1", start: Any = 0.0, description: str = "", size=None, **kw):
    return Port(name, Kind.INPUT, unit, start, description, size, **kw)


def out(name: str, unit: str = "1", description: str = "", size=None, depends_on=(), **kw):
    start = kw.pop("start", 0.0)
    return Port(name, Kind.OUTPUT, unit, start, description, size, depends_on=tuple(depends_on),
                **kw)


def param(name: str, unit: str = "1", start: Any = 0.0, description: str = "", size=None, **kw):
    return Port(name, Kind.PARAMETER, unit, start, description, size, **kw)


State = dict[str, Any]
"""Explicit component state: a flat dict of numpy arrays and Python scalars."""


def copy_state(state: State) -> State:
    return {k: (v.copy() if isinstance(v, np.ndarray) else copy.deepcopy(v))
            for k, v in state.items()}


class Component:
    """Base class. Subclasses set ``ports`` and implement the behaviour methods.

    ``fmu_name`` is the FMU's model name (and file stem under ``fmus/``).
    """

    ports: ClassVar[tuple[Port, ...]] = ()
    fmu_name: ClassVar[str] = ""
    fmu_description: ClassVar[str] = ""

    # --- declaration helpers -------------------------------------------------------------
    @classmethod
    def port(cls, name: str) -> Port:
        for p in cls.ports:
            if p.name == name:
                return p
        raise KeyError(f"{cls.__name__} has no port {name!r}")

    @classmethod
    def ports_of(cls, kind: Kind) -> tuple[Port, ...]:
        return tuple(p for p in cls.ports if p.kind is kind)

    @classmethod
    def layout(cls) -> list[tuple[Port, int]]:
        """(port, first value reference) in declaration order, vectors flattened: the one
        variable layout the FMU adapter and the in-process unit share."""
        result, vr = [], 0
        for port in cls.ports:
            result.append((port, vr))
            vr += port.width
        return result

    @classmethod
    def feedthrough(cls) -> dict[str, tuple[str, ...]]:
        """Flat output name -> the flat inputs it depends on directly (``depends_on``
        flattened): what the FMU's ModelStructure declares and the master orders by."""
        deps = {}
        for port in cls.ports_of(Kind.OUTPUT):
            ins = tuple(n for d in port.depends_on for n in cls.port(d).flat_names())
            for name in port.flat_names():
                deps[name] = ins
        return deps

    @classmethod
    def default_params(cls) -> dict[str, Any]:
        return {p.name: p.coerce(p.start) for p in cls.ports_of(Kind.PARAMETER)}

    @classmethod
    def default_inputs(cls) -> dict[str, Any]:
        return {p.name: p.coerce(p.start) for p in cls.ports_of(Kind.INPUT)}

    @classmethod
    def make_params(cls, overrides: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Defaults with ``overrides`` applied; unknown names raise KeyError."""
        params = cls.default_params()
        for name, value in (overrides or {}).items():
            p = cls.port(name)
            if p.kind is not Kind.PARAMETER:
                raise KeyError(f"{cls.__name__}.{name} is not a parameter")
            params[name] = p.coerce(value)
        return params

    @classmethod
    def check_choices(cls, params: Mapping[str, Any]) -> list[str]:
        errs = []
        for p in cls.ports_of(Kind.PARAMETER):
            if p.choices and params[p.name] not in p.choices:
                errs.append(f"{p.name} = {params[p.name]!r} must be one of {list(p.choices)}")
        return errs

    # --- behaviour (override) --------------------------------------------------------------
    def check(self, params: Mapping[str, Any]) -> list[str]:
        return self.check_choices(params)

    def initial_state(self, params: Mapping[str, Any]) -> State:
        return {}

    def outputs(self, t: float, state: State, inputs: Mapping[str, Any],
                params: Mapping[str, Any]) -> dict[str, Any]:
        raise NotImplementedError

    def advance(self, t: float, h: float, state: State, inputs: Mapping[str, Any],
                params: Mapping[str, Any]) -> State:
        return state


def check_range(errs: list[str], name: str, value: float, ok: bool, allowed: str) -> None:
    """Append a message naming the parameter, its value and allowed range when not ``ok``."""
    if not ok:
        errs.append(f"{name} = {value!r} is out of range: allowed {allowed}")


def as_vector(values: Sequence[float]) -> np.ndarray:
    return np.asarray(values, dtype=float).reshape(-1)
