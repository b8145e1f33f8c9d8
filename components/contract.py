"""The component contract: ports declared once, as data, and pure step functions.

A component is a class with a tuple of :class:`Port` and four methods:

- ``check(params) -> list[str]``: every out-of-range parameter, as messages that name the
  parameter and its allowed range (empty when all are valid). The ranges are data on the
  ports (``valid=Range(...)``, ``choices``); the native FMUs' C check and the
  modelDescription's min/max are generated from the same data;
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
import operator
from collections.abc import Callable, Mapping, Sequence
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


Bound = float | int | str | None
"""A bound of a :class:`Range`: a number, or the name of another (scalar) parameter."""


@dataclass(frozen=True)
class Range:
    """The valid values of a parameter, checked on every element of a vector.

    ``gt``/``ge`` (lower) and ``lt``/``le`` (upper) are exclusive/inclusive bounds, each a
    number or the name of another scalar parameter (its value at check time, e.g.
    ``Range(gt="q_min")``). nan fails every bound. ``finite`` refuses inf and nan too;
    ``odd`` (integers) refuses even values; ``nonzero`` (vectors) refuses all elements 0.
    ``note`` is shown after the range in the message. Only inclusive numeric bounds can
    be an FMI ``min``/``max``; the rest lives in the generated checks alone.
    """

    gt: Bound = None
    ge: Bound = None
    lt: Bound = None
    le: Bound = None
    finite: bool = False
    odd: bool = False
    nonzero: bool = False
    note: str = ""

    def __post_init__(self) -> None:
        if self.gt is not None and self.ge is not None:
            raise ValueError("Range: give gt or ge, not both")
        if self.lt is not None and self.le is not None:
            raise ValueError("Range: give lt or le, not both")

    def lower(self) -> tuple[str, Bound] | None:
        """(">" or ">=", bound) or None."""
        return (">", self.gt) if self.gt is not None else \
            ((">=", self.ge) if self.ge is not None else None)

    def upper(self) -> tuple[str, Bound] | None:
        """("<" or "<=", bound) or None."""
        return ("<", self.lt) if self.lt is not None else \
            (("<=", self.le) if self.le is not None else None)

    def holds(self, value: Any, params: Mapping[str, Any]) -> bool:
        """True when ``value`` (a scalar or every element of a vector) is in the range;
        a name bound reads ``params``."""
        v = np.asarray(value, dtype=float).reshape(-1)
        good = np.ones(v.shape, dtype=bool)
        with np.errstate(invalid="ignore"):
            for bound in (self.lower(), self.upper()):
                if bound is not None:
                    op, b = bound
                    good &= _OPS[op](v, float(params[b]) if isinstance(b, str) else b)
        if self.finite:
            good &= np.isfinite(v)
        if self.odd:
            good &= np.asarray(value).reshape(-1) % 2 != 0
        ok = bool(np.all(good))
        return ok and bool(np.any(v != 0)) if self.nonzero else ok

    def text(self, port: Port, show: Callable[[str], str] | None = None) -> str:
        """The allowed range as the message words it: e.g. ``d > 0 m``,
        ``0 <= update_gain <= 1``, ``q_min (0.12) < q0[i] < q_max (0.28) m``;
        ``show(name)`` gives a name bound's value (None: the name alone)."""
        def bound(b: Bound) -> str:
            if isinstance(b, str):
                return b if show is None else f"{b} ({show(b)})"
            return repr(b)
        x = f"{port.name}[i]" if port.is_vector else port.name
        lo, hi = self.lower(), self.upper()
        lo_s = None if lo is None else (bound(lo[1]), "<" if lo[0] == ">" else "<=")
        hi_s = None if hi is None else (hi[0], bound(hi[1]))
        if self.finite and port.type is Type.REAL:
            lo_s = lo_s or ("-inf", "<")
            hi_s = hi_s or ("<", "inf")
        if lo_s and hi_s:
            core = f"{lo_s[0]} {lo_s[1]} {x} {hi_s[0]} {hi_s[1]}"
        elif lo_s:
            core = f"{x} {lo[0]} {lo_s[0]}"
        elif hi_s:
            core = f"{x} {hi_s[0]} {hi_s[1]}"
        else:
            core = x
        if port.type is Type.INTEGER:
            core = ("odd integer " if self.odd else "integer ") + core
        units = list(dict.fromkeys(port.units()))
        if port.type is Type.REAL and units != ["1"]:
            core += f" {units[0]}" if len(units) == 1 else f" ({', '.join(units)})"
        if self.nonzero:
            core += ", not all zero"
        return f"{core} ({self.note})" if self.note else core


_OPS = {">": operator.gt, ">=": operator.ge, "<": operator.lt, "<=": operator.le}


@dataclass(frozen=True)
class Port:
    """One port. ``size=None`` is a scalar; an int is a vector flattened to ``name[1..size]``.

    ``depends_on`` lists, for outputs, the inputs with direct feedthrough (FMI
    ModelStructure dependencies). ``choices`` restricts string parameters, ``valid`` (a
    :class:`Range`) numeric ones. ``unit`` is one unit string or a tuple with one per
    element.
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
    valid: Range | None = None

    @property
    def fmi_min(self) -> float | int | None:
        """The FMI ``min`` attribute: the inclusive numeric lower bound of ``valid``."""
        return self._fmi_bound(None if self.valid is None else self.valid.ge)

    @property
    def fmi_max(self) -> float | int | None:
        """The FMI ``max`` attribute: the inclusive numeric upper bound of ``valid``."""
        return self._fmi_bound(None if self.valid is None else self.valid.le)

    def _fmi_bound(self, b: Bound) -> float | int | None:
        if b is None or isinstance(b, str):
            return None
        return int(b) if self.type is Type.INTEGER else float(b)

    def problem(self, value: Any, params: Mapping[str, Any]) -> str | None:
        """The message for ``value`` of this parameter when it is not allowed, else None:
        ``<name> = <value> is out of range: allowed <range>`` or ``... must be one of``."""
        if self.choices and value not in self.choices:
            return f"{self.name} = {value!r} must be one of {list(self.choices)}"
        if self.valid is None or self.valid.holds(value, params):
            return None
        if self.is_vector:
            shown = repr(np.asarray(value, dtype=float).tolist())
        else:
            shown = repr(int(value) if self.type is Type.INTEGER else float(value))
        allowed = self.valid.text(self, lambda b: repr(float(params[b])))
        return f"{self.name} = {shown} is out of range: allowed {allowed}"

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
    def check_ports(cls, params: Mapping[str, Any]) -> list[str]:
        """The declared ranges and choices of every parameter, in declaration order (the
        generated C ``ports_check`` gives the same messages)."""
        errs = []
        for p in cls.ports_of(Kind.PARAMETER):
            msg = p.problem(params[p.name], params)
            if msg is not None:
                errs.append(msg)
        return errs

    def check(self, params: Mapping[str, Any]) -> list[str]:
        """The declared ranges, then (only when they hold) :meth:`check_model`."""
        return self.check_ports(params) or self.check_model(params)

    # --- behaviour (override) --------------------------------------------------------------
    def check_model(self, params: Mapping[str, Any]) -> list[str]:
        """Checks that cannot be declared as a range (none of our models has one yet)."""
        return []

    def initial_state(self, params: Mapping[str, Any]) -> State:
        return {}

    def outputs(self, t: float, state: State, inputs: Mapping[str, Any],
                params: Mapping[str, Any]) -> dict[str, Any]:
        raise NotImplementedError

    def advance(self, t: float, h: float, state: State, inputs: Mapping[str, Any],
                params: Mapping[str, Any]) -> State:
        return state


def as_vector(values: Sequence[float]) -> np.ndarray:
    return np.asarray(values, dtype=float).reshape(-1)
