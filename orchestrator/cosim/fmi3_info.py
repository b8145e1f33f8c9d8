"""What the master reads from an FMI 3.0 modelDescription: which FMUs it refuses, and the
flat variables and feedthrough of the rest.

An FMI 3 array variable is one value reference holding ``prod(shape)`` values; the master
sees it as a vector port exactly like an FMI 2 ``Pa[1]``..``Pa[5]`` group: flat variables
``Pa[1]``..``Pa[n]`` (row-major, 1-based, as FMI 3 serialises arrays) that share the
array's value reference, with ``port = "Pa"`` and ``index`` their position in it. The FMI 3
unit assembles the calls on whole arrays from them (``fmu3_unit``). A dimension is fixed
(``<Dimension start=..>``) or the value of a structural parameter
(``<Dimension valueReference=..>``): its start value here, the value the scenario sets
once the unit is set up.
"""

from __future__ import annotations

from collections.abc import Mapping
from math import prod

from orchestrator.cosim.fmi_types import FROM_FMI3, python_value
from orchestrator.cosim.ports import split_index
from orchestrator.cosim.units import Variable


class Fmi3Refused(ValueError):
    """An FMI 3 FMU needs a feature this master does not use."""


def refusal(md, name: str) -> str | None:
    """Why FMU ``name`` (fmpy ModelDescription ``md`` of FMI 3) cannot run here, or None.
    The master instantiates for co-simulation without event mode and without early
    return: an FMU with clocks needs event mode (FMI 3.0, section 4.1.4), and one without
    a CoSimulation interface is not a co-simulation FMU."""
    if md.coSimulation is None:
        kinds = [k for k, i in (("model exchange", md.modelExchange),
                                ("scheduled execution", md.scheduledExecution)) if i]
        return (f"{name} is not a co-simulation FMU ({' and '.join(kinds) or 'no interface'}"
                " only); this master runs FMI 3 co-simulation FMUs")
    clocks = [v.name for v in md.modelVariables if v.type == "Clock"]
    if clocks:
        return (f"{name} has clocks ({', '.join(clocks[:5])}): they need event mode, which "
                "this master does not use (FMI 3 event mode and clocks are not supported)")
    clocked = [v.name for v in md.modelVariables if v.clocks]
    if clocked:
        return (f"{name} has clocked variables ({', '.join(clocked[:5])}): they need event "
                "mode, which this master does not use")
    return None


def shape_of(sv, structural: Mapping[int, int] | None = None) -> tuple[int, ...]:
    """The array shape of ``sv``; ``structural``: value reference -> the value of a
    structural parameter (else its start value)."""
    shape = []
    for d in sv.dimensions:
        if d.start is not None:
            shape.append(int(d.start))
        elif structural and d.valueReference in structural:
            shape.append(int(structural[d.valueReference]))
        else:
            shape.append(int(d.variable.start))
    return tuple(shape)


def _starts(sv, type_: str, n: int) -> list:
    if sv.start is None:
        return [None] * n
    if type_ in ("String", "Binary"):
        return [python_value(type_, sv.start)] * n
    parts = str(sv.start).split()
    if len(parts) == 1:  # one value for every element
        parts = parts * n
    return [python_value(type_, p) for p in parts[:n]] + [None] * max(0, n - len(parts))


def variables3_from(md, structural: Mapping[int, int] | None = None) -> dict[str, Variable]:
    """Flat variables of an FMI 3 ModelDescription: a scalar as itself, an array as its
    elements ``x[1]``..``x[n]`` (see the module doc)."""
    variables: dict[str, Variable] = {}
    for sv in md.modelVariables:
        type_ = FROM_FMI3.get(sv.type)
        if type_ is None:  # Clock: refused before (refusal)
            continue
        phys = sv.unit or (sv.declaredType.unit if sv.declaredType is not None else None) or ""
        declared = sv.declaredType if sv.type == "Enumeration" else None
        items = tuple((i.name, int(i.value)) for i in getattr(declared, "items", None) or ())
        # FMI 3: a "calculatedParameter"/"structuralParameter" is a parameter to the master
        common = dict(physical_unit=phys, description=sv.description or "",
                      variability=sv.variability or "",
                      declared_type=declared.name if declared is not None else "",
                      items=items, fmi_type=sv.type)
        if not sv.dimensions:
            port, index = split_index(sv.name)
            variables[sv.name] = Variable(sv.name, sv.valueReference, sv.causality, type_,
                                          start=_starts(sv, type_, 1)[0], port=port,
                                          index=index, **common)
            continue
        n = prod(shape_of(sv, structural))
        for i, start in enumerate(_starts(sv, type_, n)):
            flat = f"{sv.name}[{i + 1}]"
            variables[flat] = Variable(flat, sv.valueReference, sv.causality, type_,
                                       start=start, port=sv.name, index=i, **common)
    return variables


def dependencies3_from(md, variables: Mapping[str, Variable]) -> dict[str, tuple[str, ...]]:
    """Direct feedthrough per flat output: every element of an output array depends on
    every element of the inputs it lists (per-element dependencies are not read); an
    output without dependency information depends on every input."""
    by_vr: dict[int, list[str]] = {}
    for v in variables.values():
        by_vr.setdefault(v.vr, []).append(v.name)
    inputs = tuple(n for n, v in variables.items() if v.causality == "input")
    listed = {u.variable.valueReference: u for u in md.outputs}
    deps: dict[str, tuple[str, ...]] = {}
    for name, v in variables.items():
        if v.causality != "output":
            continue
        u = listed.get(v.vr)
        if u is None or u.dependencies is None:
            deps[name] = inputs
        else:
            deps[name] = tuple(n for d in u.dependencies if d.causality == "input"
                               for n in by_vr.get(d.valueReference, ()))
    return deps


def structural_parameters(md) -> dict[str, int]:
    """Name -> value reference of the structural parameters that size an array."""
    used = {d.valueReference for sv in md.modelVariables for d in sv.dimensions
            if d.start is None}
    return {sv.name: sv.valueReference for sv in md.modelVariables
            if sv.valueReference in used}


def bounds3(xml: bytes) -> dict[int, tuple[float | None, float | None]]:
    """``min``/``max`` per value reference, read from the modelDescription itself (fmpy
    0.3 reads them for Float and Int variables, not for the UInt ones)."""
    import xml.etree.ElementTree as ET

    out = {}
    root = ET.fromstring(xml)
    for el in root.findall("ModelVariables/*"):
        lo, hi = el.get("min"), el.get("max")
        if (lo is not None or hi is not None) and el.get("valueReference") is not None:
            out[int(el.get("valueReference"))] = (None if lo is None else float(lo),
                                                  None if hi is None else float(hi))
    return out
