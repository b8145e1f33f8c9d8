"""SSP 1.0 archives (System Structure and Parameterization) in and out, via pyssp-standard.

Out (:func:`write_ssp`): ``resources/<Model>.fmu`` for every FMU, ``SystemStructure.ssd``
(one Component per unit with its connectors, Real ones with their unit; one Connection per
connected scalar) and ``resources/<component>.ssv`` per component, bound to it by a
ParameterBinding. The time grid is the DefaultExperiment (start, stop); SSP 1.0 has no
step size, so it travels in an annotation of type ``org.znn-cosim.experiment`` (with the
logging options and the [tracking] roles); a foreign archive without it gets the checks'
"missing step" problem. SSP 1.0 has no delayed connections either: a scenario with one is
refused rather than silently changed.

What the other tools' readers need, so each runs the archive as it is (docs/design.md §5):

- a connector for an output, for a connected input and for a set parameter, never for an
  unconnected input (FMPy's ``get_connections`` wires such an input to the source of the
  input before it) nor of type String (OMSimulator's ``Connector::NewConnector`` takes
  Real, Integer, Boolean and Enumeration only, and a failed connector ends the
  component's connector list);
- String parameters in the .ssv only where they differ from the FMU's start value
  (OMSimulator's ``Values::importStartValuesHelper`` reads ssv:Real, ssv:Integer and
  ssv:Boolean and logs an error for anything else);
- the system's type and step for OMSimulator (an ``org.openmodelica`` annotation, first in
  the system's Annotations) and the algorithm and step for libcosim (a
  ``com.opensimulationplatform`` annotation in the DefaultExperiment).

FMI 3 units (:func:`fmi3_notes`): SSP 1.0 has FMI 2's types and scalar connectors only, so
an FMI 3 array goes out as a connector per element (``Pa[1]``..) and each FMI 3 type as the
SSP 1.0 type holding its values (Binary, like String, gets none). Our import reads it back;
FMPy's SSP runner (FMI 2 API) and libcosim (FMI 1 and 2) cannot run it: export says so.

In (:func:`ssp_to_toml`): the archive is unpacked (members and sizes checked) into a per-user
cache folder verified by content; a component's or binding's source must stay inside it. It is
turned into the scenario document the TOML loader reads (FMU paths absolute), so an archive
goes through the same :func:`check_scenario` with the same messages.
"""

from __future__ import annotations

import json
import re
import shutil
import tempfile
import zipfile
from pathlib import Path, PurePosixPath
from typing import Any

from orchestrator.cosim.scenario.model import Scenario, ScenarioError
from orchestrator.cosim.scenario.toml_text import dumps

ANNOTATION = "org.znn-cosim.experiment"
# The system annotations other tools read, matched there by prefixed element name, so the
# prefixes must be exactly these.
OMS_TYPE, OMS_NS = "org.openmodelica", \
    "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
OSP_TYPE, OSP_NS = "com.opensimulationplatform", \
    "http://opensimulationplatform.com/SSP/OSPAnnotations"
FMU_MIME = "application/x-fmu-sharedlibrary"
_SSD = "SystemStructure.ssd"
_BASE = ("kg", "m", "s", "rad")


def base_unit(unit: str) -> dict[str, int | float]:
    """SI exponents of our unit strings (``m/s2`` -> {m: 1, s: -2}; ``Hz`` -> {s: -1};
    ``N*s/m`` -> {kg: 1, s: -1}; ``1`` -> {}), the BaseUnit an SSP Unit definition
    requires."""
    result: dict[str, int | float] = {}
    num, _, den = unit.partition("/")
    for part, sign in ((num, 1), (den, -1)):
        for token in part.split("*"):
            token = token.strip()
            if token in ("", "1"):
                continue
            if token == "Hz":
                result["s"] = result.get("s", 0) - sign
                continue
            if token == "N":  # kg m / s2
                for base, power in (("kg", 1), ("m", 1), ("s", -2)):
                    result[base] = result.get(base, 0) + sign * power
                continue
            m = re.fullmatch(r"(kg|m|s|rad)(\d*)", token)
            if m is None:
                raise ValueError(f"unit {unit!r}: cannot express {token!r} in SI base units")
            result[m[1]] = result.get(m[1], 0) + sign * int(m[2] or 1)
    return {k: v for k, v in result.items() if v}


def _ssv_value(typ: str, value: Any) -> str:
    if typ == "Boolean":
        return "true" if value else "false"
    if typ == "Real":
        return repr(float(value))
    return str(value)


# the SSP 1.0 type that holds the values of each FMI 3 type (the module doc)
SSP_TYPE = {"Float32": "Real", **dict.fromkeys(("Int8", "UInt8", "Int16", "UInt16", "UInt32",
                                                "Int64", "UInt64", "Enumeration"),
                                               "Integer")}


def fmi3_notes(scenario: Scenario) -> list[str]:
    """What an archive of ``scenario`` cannot carry to the other tools: one note when it
    has FMI 3 units."""
    units = [n for n, s in scenario.components.items() if s.info.fmi_version.startswith("3")]
    if not units:
        return []
    return [f"{', '.join(units)} {'is an FMI 3 FMU' if len(units) == 1 else 'are FMI 3 FMUs'}"
            ": SSP 1.0 has no FMI 3 types or arrays, so the archive names array elements "
            "(x[1]..) and FMI 3 types as SSP 1.0 types; znn-cosim reads it back, FMPy's SSP "
            "simulation (FMI 2 API only) and libcosim (FMI 1 and 2) cannot run it"]


def write_ssp(scenario: Scenario, parameters: dict[str, dict[str, Any]], out: Path) -> Path:
    """Write ``scenario`` with ``parameters`` (component -> flat name -> value, e.g. the
    session's, with the calibrated ``J0[i]``) as the SSP archive ``out``."""
    from pyssp_standard import SSP, SSV, Annotation
    from pyssp_standard.common_content_ssc import (
        TypeBoolean,
        TypeInteger,
        TypeReal,
        TypeString,
    )
    from pyssp_standard.ssd import (
        Component,
        Connection,
        Connector,
        DefaultExperiment,
        ParameterBinding,
        System,
    )
    from pyssp_standard.unit import BaseUnit, Unit

    problems = [f"connection {c.source}.{c.output} -> {c.target}.{c.input} is delayed: SSP 1.0 "
                "has no delayed connections (export a scenario without them, e.g. the causal "
                "one)" for c in scenario.connections if c.delayed]
    problems += [f"component {n!r} is in-process ({s.component}): SSP needs an FMU"
                 for n, s in scenario.components.items() if s.fmu is None]
    if problems:
        raise ScenarioError(problems, str(scenario.path or "scenario"))
    kinds = {"Real": lambda u: TypeReal(u or None), "Integer": lambda u: TypeInteger(),
             "Enumeration": lambda u: TypeInteger(), "Boolean": lambda u: TypeBoolean(),
             "String": lambda u: TypeString()}
    kinds.update({t: kinds[k] for t, k in SSP_TYPE.items() if t not in kinds})
    connected = {(c.target, c.input) for c in scenario.connections}
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.unlink(missing_ok=True)
    with tempfile.TemporaryDirectory(prefix="znn-ssp-") as tmp, \
            SSP(out, mode="w") as ssp:
        fmus: dict[Path, str] = {}
        for spec in scenario.components.values():
            if spec.fmu in fmus:
                continue
            name = spec.fmu.name
            if f"resources/{name}" in fmus.values():  # same file name, another folder
                name = f"{len(fmus)}_{name}"
            copy = Path(tmp) / "fmus" / name
            copy.parent.mkdir(exist_ok=True)
            shutil.copyfile(spec.fmu, copy)
            fmus[spec.fmu] = f"resources/{name}"
            ssp.add_resource(copy)
        with ssp.system_structure as ssd:
            ssd.name = scenario.path.stem if scenario.path else "scenario"
            ssd.version = "1.0"
            system = System(name=ssd.name)
            units: set[str] = set()
            for name, spec in scenario.components.items():
                comp = Component()
                comp.name, comp.component_type = name, FMU_MIME
                comp.source = fmus[spec.fmu]
                params = {k: v for k, v in parameters.get(name, spec.parameters).items()
                          if not _string_default(spec.info.variables[k], v)}
                for var in spec.info.variables.values():
                    if var.type in ("String", "Binary"):
                        continue
                    if var.causality == "output" or var.name in params or \
                            (name, var.name) in connected:
                        kind = "parameter" if var.causality == "structuralParameter" \
                            else var.causality
                        comp.connectors.append(Connector(name=var.name, kind=kind,
                                                         type_=kinds[var.type](
                                                             var.physical_unit)))
                        if var.type in ("Real", "Float32") and var.physical_unit:
                            units.add(var.physical_unit)
                if params:
                    ssv_path = Path(tmp) / f"{name}.ssv"
                    with SSV(ssv_path, mode="w") as ssv:
                        for pname, value in params.items():
                            var = spec.info.variables[pname]
                            typ = SSP_TYPE.get(var.type, var.type)
                            ssv.add_parameter(pname, typ, value=_ssv_value(typ, value),
                                              unit=var.physical_unit or None)
                        for p in ssv.parameters:  # pyssp writes absent attributes as None
                            attrs = p["type_value"].parameter
                            for key in [k for k, v in attrs.items() if v is None]:
                                del attrs[key]
                    ssp.add_resource(ssv_path)
                    binding = ParameterBinding(source=f"resources/{name}.ssv")
                    comp.parameter_bindings = [binding]
                system.elements.append(comp)
            for c in scenario.connections:
                system.connections.append(Connection(
                    start_element=c.source, start_connector=c.output,
                    end_element=c.target, end_connector=c.input))
            ssd.system = system
            for u in sorted(units):
                ssd.units.add_unit(Unit(u, base_unit=BaseUnit(base_unit(u))))
            exp = DefaultExperiment()
            exp.start_time, exp.stop_time = scenario.start, scenario.stop
            note = Annotation(ANNOTATION)
            extra = {"tracking": json.dumps(scenario.tracking)} if scenario.tracking else {}
            note.add_dict("Experiment", {"stepSize": repr(scenario.step),  # one child only
                                         **{k: json.dumps(v) for k, v in
                                            scenario.logging.items()}, **extra})
            exp.annotations.add_annotation(note)
            ssd.default_experiment = exp
        _finish_ssd(ssp.get_file_temp_path(_SSD), scenario.step)
    return out


def _string_default(var, value: Any) -> bool:
    """A String parameter at the FMU's own start value (left out of the .ssv)."""
    return var.type == "String" and var.start is not None and str(value) == str(var.start)


def _finish_ssd(ssd_path: Path, step: float) -> None:
    """The system annotations for OMSimulator and libcosim, and the schema's order of the
    root's children (pyssp-standard 0.9.1 writes DefaultExperiment before Units; the schema
    wants System, Enumerations, Units, DefaultExperiment, MetaData, ...)."""
    from lxml import etree

    old = etree.parse(str(ssd_path)).getroot()
    # the prefixes are declared on the root: libcosim's reader (a boost property tree)
    # takes an xmlns attribute inside osp:Algorithm for an algorithm and refuses it
    root = etree.Element(old.tag, dict(old.attrib),
                         nsmap={**old.nsmap, "oms": OMS_NS, "osp": OSP_NS})
    root.extend(list(old))
    tree = etree.ElementTree(root)
    ns = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
    ssc = "{http://ssp-standard.org/SSP1/SystemStructureCommon}"
    system = root.find(f"{ns}System")
    # last child of ssd:System, as the schema orders it
    notes = etree.SubElement(system, f"{ns}Annotations")
    # OMSimulator reads only the first ssc:Annotation (Model::getSystemType): a
    # FixedStepMaster makes the system weakly coupled (co-simulation FMUs)
    oms = etree.SubElement(notes, f"{ssc}Annotation", type=OMS_TYPE)
    info = etree.SubElement(etree.SubElement(oms, f"{{{OMS_NS}}}Annotations"),
                            f"{{{OMS_NS}}}SimulationInformation")
    etree.SubElement(info, f"{{{OMS_NS}}}FixedStepMaster", description="oms-ma",
                     stepSize=repr(step))
    # libcosim's ssp_parser takes its algorithm and step from the DefaultExperiment
    exp_notes = root.find(f"{ns}DefaultExperiment/{ns}Annotations")
    osp = etree.SubElement(exp_notes, f"{ssc}Annotation", type=OSP_TYPE)
    algorithm = etree.SubElement(osp, f"{{{OSP_NS}}}Algorithm")
    etree.SubElement(algorithm, f"{{{OSP_NS}}}FixedStepAlgorithm", baseStepSize=repr(step))
    rank = {f"{ns}{t}": i for i, t in enumerate(
        ("System", "Enumerations", "Units", "DefaultExperiment", "MetaData",
         "SignalDictionaries", "Annotations"))}
    children = sorted(root, key=lambda e: rank.get(e.tag, len(rank)))
    for child in children:
        root.append(child)  # re-appending moves it, in sorted order
    etree.indent(tree, space="  ")
    tree.write(str(ssd_path), xml_declaration=True, encoding="utf-8", pretty_print=True)


# --- in -------------------------------------------------------------------------------------
def unpack(path: Path) -> Path:
    """The archive's verified per-user cache folder (``unpacked.py``: kept, the FMUs must
    outlive the run; checked by content, never trusted by name)."""
    from orchestrator.cosim.archive import ArchiveError, regular_file
    from orchestrator.cosim.unpacked import unpacked_archive

    try:
        if not zipfile.is_zipfile(regular_file(path, "SSP")):
            raise ScenarioError(["not an SSP archive (zip)"], str(path))
        return unpacked_archive(path, "SSP")
    except ArchiveError as exc:  # its message names the archive: once is enough
        raise ScenarioError([str(exc).removeprefix(f"{path}: ")], str(path)) from None
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise ScenarioError([f"not an SSP archive (zip): {exc}"], str(path)) from None


def _inside(folder: Path, source: str, what: str, path: Path) -> Path:
    """``folder/source`` when it stays inside the unpacked archive ``folder``; a source
    that is absolute, a URI, or leaves it (``..``, a link) is refused."""
    target = (folder / source).resolve()
    if PurePosixPath(source).is_absolute() or ":" in source or \
            not target.is_relative_to(folder.resolve()):
        raise ScenarioError([f"{what}: source {source!r} is outside the archive; refused"],
                            str(path))
    return target


def ssp_to_toml(path: str | Path) -> str:
    """The scenario document (TOML text) of SSP archive ``path``; what the archive lacks
    (a component's FMU, the step size) is left for the checks to report."""
    from pyssp_standard.ssd import SSD, Component

    from orchestrator.cosim.archive import ArchiveError, check_xml_file

    path = Path(path)
    folder = unpack(path)
    if not (folder / _SSD).is_file():
        raise ScenarioError([f"the archive has no {_SSD}"], str(path))
    try:
        check_xml_file(folder / _SSD, path)
        ssd = SSD(folder / _SSD)
    except ArchiveError as exc:
        raise ScenarioError([str(exc).removeprefix(f"{path}: ")], str(path)) from None
    except Exception as exc:  # lxml and pyssp raise various errors on a malformed file
        raise ScenarioError([f"{_SSD}: {exc}"], str(path)) from exc
    problems: list[str] = []
    doc: dict[str, Any] = {"simulation": {}, "components": {}, "connections": {}}
    if ssd.default_experiment is not None:
        doc["simulation"] = {"start": ssd.default_experiment.start_time,
                             "stop": ssd.default_experiment.stop_time}
        for ann in ssd.default_experiment.annotations.root:
            if ann.get("type") != ANNOTATION:
                continue
            for child in ann:
                if child.tag != "Experiment":
                    continue
                attrs = dict(child.attrib)
                if "stepSize" in attrs:
                    doc["simulation"]["step"] = float(attrs.pop("stepSize"))
                try:
                    if "tracking" in attrs:
                        doc["tracking"] = json.loads(attrs.pop("tracking"))
                    doc["logging"] = {k: json.loads(v) for k, v in attrs.items()}
                except ValueError:
                    problems.append(f"annotation {ANNOTATION}: unreadable {attrs}")
    system = ssd.system
    for comp in (system.elements if system else []):
        if not isinstance(comp, Component):
            problems.append(f"element {getattr(comp, 'name', '?')!r}: nested systems are "
                            "not supported")
            continue
        table: dict[str, Any] = {}
        if comp.component_type not in (None, FMU_MIME):
            problems.append(f"component {comp.name!r}: type {comp.component_type!r} is not "
                            f"an FMU ({FMU_MIME})")
        if comp.source:
            table["fmu"] = str(_inside(folder, comp.source, f"component {comp.name!r}",
                                       path))
        params: dict[str, Any] = {}
        for binding in comp.parameter_bindings or []:
            params.update(_binding_values(folder, comp.name, binding, problems, path))
        if params:
            table["parameters"] = params
        doc["components"][comp.name] = table
    for c in (system.connections if system else []):
        src = f"{c.start_element}.{c.start_connector}"
        dst = f"{c.end_element}.{c.end_connector}"
        if c.start_element is None or c.end_element is None:
            problems.append(f"connection {c.start_connector} -> {c.end_connector}: "
                            "connections to the system's own connectors are not supported")
            continue
        doc["connections"].setdefault(src, []).append(dst)
    if problems:
        raise ScenarioError(problems, str(path))
    return dumps(doc)


def _binding_values(folder, comp, binding, problems, path) -> dict[str, Any]:
    from pyssp_standard import SSV

    from orchestrator.cosim.archive import check_xml_file

    if binding.ssv is not None:
        parameters = binding.ssv.parameters
    elif binding.source:
        try:
            ssv = _inside(folder, binding.source, f"component {comp!r}", path)
            check_xml_file(ssv, path)
            parameters = SSV(ssv).parameters
        except ScenarioError:
            raise
        except Exception as exc:
            problems.append(f"component {comp!r}: parameter values {binding.source}: {exc}")
            return {}
    else:
        return {}
    prefix = binding.prefix or ""
    values = {}
    for p in parameters:
        name = p["name"].removeprefix(prefix)
        raw = p["type_value"].parameter.get("value")
        typ = p["type_name"]
        try:
            if typ == "Real":
                values[name] = float(raw)
            elif typ in ("Integer", "Enumeration"):
                values[name] = int(raw)
            elif typ == "Boolean":
                values[name] = {"true": True, "false": False, "1": True, "0": False}[raw]
            else:
                values[name] = raw or ""
        except (KeyError, TypeError, ValueError):
            problems.append(f"{comp}.{name}: {typ} value {raw!r} cannot be read")
    return values
