"""The FMI 2.0 co-simulation modelDescription of a component, from its port declaration.

Shared by the pythonfmu build (``components.fmu.adapter``) and the native C build
(``components.fmu.native.build``); imports neither pythonfmu nor a compiler.
"""

from __future__ import annotations

import uuid
from collections.abc import Mapping, Sequence
from typing import Any
from xml.etree.ElementTree import Element, SubElement

from components.contract import Component, Kind, Port, Type

GENERATOR = "znn-cosim components.fmu.adapter"

# the paper's task: 20 s at 1 ms
DEFAULT_EXPERIMENT = {"startTime": "0", "stopTime": "20", "stepSize": "0.001"}

_CONVERT = {Type.REAL: float, Type.INTEGER: int, Type.BOOLEAN: bool, Type.STRING: str}


def causality(port: Port) -> str:
    return {Kind.INPUT: "input", Kind.OUTPUT: "output", Kind.PARAMETER: "parameter"}[port.kind]


def variability(port: Port) -> str:
    return port.variability


def initial(port: Port) -> str | None:
    return {Kind.INPUT: None, Kind.OUTPUT: "calculated", Kind.PARAMETER: "exact"}[port.kind]


def start_values(port: Port) -> list[Any]:
    conv = _CONVERT[port.type]
    if port.size is None:
        return [conv(port.coerce(port.start))]
    return [conv(v) for v in port.start_values()]


_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
_DERIVED = {"Hz": {"s": -1}, "N": {"kg": 1, "m": 1, "s": -2}, "Pa": {"kg": 1, "m": -1, "s": -2}}


def base_unit(unit: str) -> dict[str, int] | None:
    """SI exponents of a unit string like ``m/s2``, ``rad/s``, ``1/m``, ``kg``, ``Hz``, ``1``.

    None when a symbol is not known (the Unit is then declared without a BaseUnit).
    """
    exps: dict[str, int] = {}
    num, _, den = unit.partition("/")
    for sign, part in ((1, num), (-1, den)):
        for tok in filter(None, part.replace("*", ".").split(".")):
            sym = tok.rstrip("-0123456789")
            power = int(tok[len(sym):] or 1)
            if sym == "1" or (sym == "" and tok == "1"):
                continue
            if sym in _BASE_UNITS:
                exps[sym] = exps.get(sym, 0) + sign * power
            elif sym in _DERIVED:
                for k, v in _DERIVED[sym].items():
                    exps[k] = exps.get(k, 0) + sign * power * v
            else:
                return None
    return {k: v for k, v in exps.items() if v}


def _fmt(value: Any, typ: Type) -> str:
    if typ is Type.REAL:
        return repr(float(value))  # shortest round-trip form: start values are exact
    if typ is Type.INTEGER:
        return str(int(value))
    if typ is Type.BOOLEAN:
        return "true" if value else "false"
    return str(value)


def add_units_categories_experiment(root: Element, units, log_categories: Mapping[str, str],
                                    default_experiment) -> None:
    """The UnitDefinitions (with each unit's SI base-unit exponents), LogCategories and
    DefaultExperiment elements, the same in FMI 2.0 and 3.0, in the order both want."""
    if units:
        defs = SubElement(root, "UnitDefinitions")
        for u in units:
            unit_el = SubElement(defs, "Unit", {"name": u})
            exps = base_unit(u)
            if exps is not None:
                SubElement(unit_el, "BaseUnit", {k: str(v) for k, v in exps.items()})
    cats = SubElement(root, "LogCategories")
    for name, text in log_categories.items():
        SubElement(cats, "Category", {"name": name, "description": text})
    if default_experiment:
        SubElement(root, "DefaultExperiment", dict(default_experiment))


def model_description(component: type[Component], guid: str, model_identifier: str,
                      log_categories: Mapping[str, str], *,
                      generation_tool: str = f"{GENERATOR} (PythonFMU)",
                      needs_execution_tool: bool = True,
                      source_files: Sequence[str] = (),
                      default_experiment: Mapping[str, str] | None = DEFAULT_EXPERIMENT
                      ) -> Element:
    """The complete FMI 2.0 co-simulation modelDescription, from the port declaration.

    ``source_files`` (C files compiled into the binary) become ``<SourceFiles>``.
    """
    root = Element("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": component.fmu_name, "guid": guid,
        "description": component.fmu_description or component.__doc__ or component.fmu_name,
        "generationTool": generation_tool,
        "variableNamingConvention": "structured", "numberOfEventIndicators": "0"})
    cs = SubElement(root, "CoSimulation", {
        "modelIdentifier": model_identifier,
        "needsExecutionTool": "true" if needs_execution_tool else "false",
        "canHandleVariableCommunicationStepSize": "true", "canInterpolateInputs": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canNotUseMemoryManagementFunctions": "true",
        "canGetAndSetFMUstate": "true", "canSerializeFMUstate": "true",
        "providesDirectionalDerivative": "false"})
    if source_files:
        files = SubElement(cs, "SourceFiles")
        for name in source_files:
            SubElement(files, "File", {"name": name})
    units = sorted({u for p in component.ports if p.type is Type.REAL for u in p.units()})
    add_units_categories_experiment(root, units, log_categories, default_experiment)
    variables = SubElement(root, "ModelVariables")
    index: dict[str, int] = {}
    for port, first in component.layout():
        units_ = port.units()
        starts = start_values(port)
        for i, name in enumerate(port.flat_names()):
            index[name] = first + i + 1
            desc = port.description or port.name
            if port.is_vector:
                desc = f"{desc} (element {i + 1} of {port.size})"
            attrs = {"name": name, "valueReference": str(first + i), "description": desc,
                     "causality": causality(port), "variability": variability(port)}
            init = initial(port)
            if init is not None:
                attrs["initial"] = init
            sv = SubElement(variables, "ScalarVariable", attrs)
            type_attrs = {}
            if port.kind is not Kind.OUTPUT:
                type_attrs["start"] = _fmt(starts[i], port.type)
            if port.type is Type.REAL:
                type_attrs["unit"] = units_[i]
            # the inclusive numeric bounds of the declared range (components.contract.Range)
            for attr, bound in (("min", port.fmi_min), ("max", port.fmi_max)):
                if bound is not None:
                    type_attrs[attr] = _fmt(bound, port.type)
            SubElement(sv, port.type.value, type_attrs)
    structure = SubElement(root, "ModelStructure")
    feedthrough = component.feedthrough()
    params = [n for p in component.ports_of(Kind.PARAMETER) for n in p.flat_names()]
    if feedthrough:
        outs = SubElement(structure, "Outputs")
        for name, ins in feedthrough.items():
            deps = [index[n] for n in ins]
            SubElement(outs, "Unknown", {"index": str(index[name]),
                                         "dependencies": " ".join(map(str, sorted(deps)))})
        # Initial unknowns (outputs are initial="calculated"): the feedthrough inputs plus
        # every parameter (the initial state is computed from the parameters).
        init_el = SubElement(structure, "InitialUnknowns")
        for name, ins in feedthrough.items():
            deps = [index[n] for n in ins] + [index[n] for n in params]
            SubElement(init_el, "Unknown", {"index": str(index[name]),
                                            "dependencies": " ".join(map(str, sorted(deps)))})
    return root


def guid_for(component: type[Component], source_hash: str) -> str:
    """Deterministic GUID: the same sources give the same GUID."""
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL,
                                f"znn-cosim:{component.fmu_name}:{source_hash}")) + "}"
