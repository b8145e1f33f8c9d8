"""Parameter values at and beside every declared range of a component, for the range tests.

:func:`cases` reads the port declarations (``Port.valid``, ``Port.choices``) and gives, for
each bound, the value on it and the nearest one on the other side (``math.nextafter`` for
Real, +-1 for Integer), each element of a vector in turn (the last one, the others left at
their start values), the other parameter moved onto the value for a bound that names it,
nan and +-inf, all zeros for ``nonzero``, an even value for ``odd``, and a string outside
``choices``. Each case says whether the port's value is allowed, worked out here from the
bound's meaning with Python's own comparisons (not with ``Range.holds``), so a test can
check the generated checks against it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from components.contract import Component, Kind, Port, Type


@dataclass(frozen=True)
class Case:
    cls: type[Component]
    port: str                 # the parameter the case is about
    overrides: dict[str, Any]
    allowed: bool | None      # is the port's value allowed (None: not this case's question)
    label: str

    def __repr__(self) -> str:
        return self.label


def _with(port: Port, defaults: dict[str, Any], value: Any) -> Any:
    """``value`` for a scalar, or the start vector with its last element set to ``value``."""
    if not port.is_vector:
        return value
    arr = np.array(defaults[port.name], dtype=float)
    arr[-1] = value
    return arr


def _value(b: Any, defaults: dict[str, Any]) -> float:
    return float(defaults[b]) if isinstance(b, str) else b


def _inside(op: str, x: float, b: float) -> bool:
    return {">": x > b, ">=": x >= b, "<": x < b, "<=": x <= b}[op]


def cases(cls: type[Component]) -> list[Case]:
    """Every generated case of ``cls`` (see the module)."""
    defaults = cls.default_params()
    out: list[Case] = []
    for port in cls.ports_of(Kind.PARAMETER):
        name = port.name
        for bad in port.choices and ("not " + port.choices[0], "it's", ""):
            out.append(Case(cls, name, {name: bad}, False, f"{cls.__name__}.{name}={bad!r}"))
        r = port.valid
        if r is None:
            continue
        integer = port.type is Type.INTEGER
        start = defaults[name]
        start_el = float(np.asarray(start, dtype=float).reshape(-1)[-1])

        def allowed(x: float, r=r, integer=integer) -> bool:
            ok = all(_inside(op, x, _value(b, defaults))
                     for op, b in filter(None, (r.lower(), r.upper())))
            if r.finite and not integer:
                ok = ok and math.isfinite(x)
            if r.odd:
                ok = ok and int(x) % 2 != 0
            return ok

        for bound in filter(None, (r.lower(), r.upper())):
            op, b = bound
            bv = _value(b, defaults)
            away = -math.inf if op in (">", ">=") else math.inf
            if integer:
                step = 1 if away > 0 else -1
                near = [int(bv), int(bv) + step, int(bv) - step]
            else:
                near = [bv, math.nextafter(bv, away), math.nextafter(bv, -away)]
            for x in near:
                out.append(Case(cls, name, {name: _with(port, defaults, x)}, allowed(x),
                                f"{cls.__name__}.{name}[{op} {b}]={x!r}"))
            if isinstance(b, str):
                # the rule seen from the other side: the named parameter moved onto this
                # port's (start) value
                out.append(Case(cls, name, {b: start_el}, False if op in (">", "<") else None,
                                f"{cls.__name__}.{b}={start_el!r} (bound of {name})"))
        if not integer:
            for x in (math.nan, math.inf, -math.inf):
                out.append(Case(cls, name, {name: _with(port, defaults, x)}, allowed(x),
                                f"{cls.__name__}.{name}={x!r}"))
        if r.nonzero:
            out.append(Case(cls, name, {name: np.zeros(port.width)}, False,
                            f"{cls.__name__}.{name}=zeros"))
        if r.odd:
            x = int(start) + 1
            out.append(Case(cls, name, {name: x}, allowed(x), f"{cls.__name__}.{name}={x} (even)"))
    return out
