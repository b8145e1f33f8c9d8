"""The FMI 3.0 co-simulation modelDescription of a native model, from its port declaration.

The FMI 3 twin of :func:`components.fmu.description.model_description` (whose unit and
start-value helpers it uses), written for the native C build (``fmi3_slave.c``):

- each port is ONE variable: a vector port is an array with ``<Dimension start="n"/>``
  and a space-separated start; its value reference is that of its first element in the
  FMI 2 layout (``Component.layout``), so scalars keep their FMI 2 value reference;
- Real is ``Float64``, Integer ``Int32``, Boolean ``Boolean``, String ``String``
  (start as a ``<Start value=...>`` child);
- units: FMI 3 gives a variable one unit. A vector whose elements share one unit (``q``:
  m) declares it; a vector that mixes units (``Pa``: m, m, m, rad, rad) declares none
  rather than a wrong one, and its description lists the unit of each element;
- min/max come from the port's ``fmi_min``/``fmi_max`` when it declares them;
- the independent variable ``time`` (s; FMI 3 requires one) has the value reference after
  the last element (``N_VARS``); it can only be read;
- ModelStructure: one ``Output`` and one ``InitialUnknown`` per output port, with whole
  variables as dependencies (``providesPerElementDependencies="false"``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any
from xml.etree.ElementTree import Element, SubElement

from components.contract import Component, Kind, Port, Type
from components.fmu.description import (
    DEFAULT_EXPERIMENT,
    _fmt,
    add_units_categories_experiment,
    causality,
    initial,
    start_values,
)

TYPE3 = {Type.REAL: "Float64", Type.INTEGER: "Int32", Type.BOOLEAN: "Boolean",
         Type.STRING: "String"}


def variable_unit(port: Port) -> str | None:
    """The FMI 3 unit of a Real port: its elements' common unit, else None (mixed)."""
    if port.type is not Type.REAL:
        return None
    units = set(port.units())
    return units.pop() if len(units) == 1 else None


def _description(port: Port) -> str:
    desc = port.description or port.name
    if port.is_vector:
        desc = f"{desc} ({port.size} elements)"
        if port.type is Type.REAL and variable_unit(port) is None:
            desc = f"{desc[:-1]}; units {', '.join(port.units())})"
    return desc


def _limits(port: Port) -> dict[str, str]:
    """min/max from the port's declared valid range, when it has one."""
    attrs = {}
    if port.type in (Type.REAL, Type.INTEGER):
        for attr, key in (("fmi_min", "min"), ("fmi_max", "max")):
            value = getattr(port, attr, None)
            if value is not None:
                attrs[key] = _fmt(value, port.type)
    return attrs


def time_reference(component: type[Component]) -> int:
    """The value reference of ``time``: the one after the last flat element."""
    return sum(port.width for port in component.ports)


def model_description3(component: type[Component], token: str, model_identifier: str,
                       log_categories: Mapping[str, str], *, generation_tool: str,
                       default_experiment: Mapping[str, str] | None = DEFAULT_EXPERIMENT
                       ) -> Element:
    """The complete FMI 3.0 co-simulation modelDescription (``token``: the
    instantiationToken, made like the FMI 2 GUID)."""
    root = Element("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": component.fmu_name, "instantiationToken": token,
        "description": component.fmu_description or component.__doc__ or component.fmu_name,
        "generationTool": generation_tool, "variableNamingConvention": "structured"})
    SubElement(root, "CoSimulation", {
        "modelIdentifier": model_identifier, "needsExecutionTool": "false",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUState": "true", "canSerializeFMUState": "true",
        "providesDirectionalDerivatives": "false", "providesAdjointDerivatives": "false",
        "providesPerElementDependencies": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "providesIntermediateUpdate": "false", "mightReturnEarlyFromDoStep": "false",
        "canReturnEarlyAfterIntermediateUpdate": "false", "hasEventMode": "false",
        "providesEvaluateDiscreteStates": "false"})
    units = sorted({u for p in component.ports if (u := variable_unit(p)) is not None} | {"s"})
    add_units_categories_experiment(root, units, log_categories, default_experiment)
    variables = SubElement(root, "ModelVariables")
    SubElement(variables, "Float64", {
        "name": "time", "valueReference": str(time_reference(component)),
        "description": "Simulation time", "causality": "independent",
        "variability": "continuous", "unit": "s"})
    vr_of: dict[str, int] = {}
    for port, vr in component.layout():
        vr_of[port.name] = vr
        attrs = {"name": port.name, "valueReference": str(vr),
                 "description": _description(port), "causality": causality(port),
                 "variability": port.variability}
        init = initial(port)
        if init is not None:
            attrs["initial"] = init
        starts: list[Any] = start_values(port)
        if port.kind is not Kind.OUTPUT and port.type is not Type.STRING:
            attrs["start"] = " ".join(_fmt(v, port.type) for v in starts)
        if (unit := variable_unit(port)) is not None:
            attrs["unit"] = unit
        attrs.update(_limits(port))
        var = SubElement(variables, TYPE3[port.type], attrs)
        if port.kind is not Kind.OUTPUT and port.type is Type.STRING:
            for v in starts:
                SubElement(var, "Start", {"value": str(v)})
        if port.is_vector:
            SubElement(var, "Dimension", {"start": str(port.size)})
    structure = SubElement(root, "ModelStructure")
    outputs = component.ports_of(Kind.OUTPUT)
    params = [vr_of[p.name] for p in component.ports_of(Kind.PARAMETER)]
    for tag, extra in (("Output", []), ("InitialUnknown", params)):
        # initially an output also depends on every parameter (the initial state does)
        for port in outputs:
            deps = sorted({vr_of[d] for d in port.depends_on} | set(extra))
            SubElement(structure, tag, {"valueReference": str(vr_of[port.name]),
                                        "dependencies": " ".join(map(str, deps))})
    return root


def build_description3(model_identifier: str, sources: list[str]) -> Element:
    """``sources/buildDescription.xml``: how to compile the FMU's C files (FMI 3.0)."""
    root = Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    config = SubElement(root, "BuildConfiguration", {"modelIdentifier": model_identifier})
    files = SubElement(config, "SourceFileSet", {"language": "C99"})
    for name in sources:
        SubElement(files, "SourceFile", {"name": name})
    SubElement(config, "Library", {"name": "m", "external": "true"})
    return root
