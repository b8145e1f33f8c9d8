"""Scenario checks of the wiring: every connection resolved to ports of the right
causality and type, every input driven once, and no feedthrough cycle without a delayed
connection."""

from __future__ import annotations

from components import REGISTRY
from orchestrator.cosim.fmi_types import FLOATS
from orchestrator.cosim.model_info import ModelInfo
from orchestrator.cosim.plan import Connection, CycleError, compile_plan
from orchestrator.cosim.ports import parse_port_ref, split_index
from orchestrator.cosim.units import VariableQueries


class _StaticUnit(VariableQueries):
    """Just enough of a unit for the evaluation-plan check."""

    def __init__(self, name: str, info: ModelInfo):
        self.name, self.variables, self.dependencies = name, info.variables, info.dependencies
        self.fmi_version = info.fmi_version


def index_detail(info, name) -> str:
    """``": index 9 is out of range (q has q[1]..q[6])"`` for an element past a vector
    port's end, else ""."""
    port, index = split_index(name)
    whole = info.port_names(port) if port != name else []
    if not whole:
        return ""
    return f": index {index + 1} is out of range ({port} has {port}[1]..{port}[{len(whole)}])"


def _resolve(ref, components, causality, problems, where):
    """Flat names of ``comp.port`` (or ``comp.port[i]``), with a problem if it fails."""
    parsed = parse_port_ref(ref)
    if parsed is None:
        problems.append(f"{where}: {ref!r} is not of the form component.port")
        return None
    comp, port = parsed.component, parsed.name
    spec = components.get(comp)
    if spec is None:
        problems.append(f"{where}: unknown component {comp!r}")
        return None
    info = spec.info
    names = info.port_names(port)  # a port, or one element such as "Pa[3]"
    if not names:
        # one of our models may say why it lacks a port others have (absent_ports)
        why = getattr(REGISTRY.get(info.model_name), "absent_ports", {}).get(port)
        problems.append(f"{where}: {info.model_name} has no port {comp}.{port}"
                        f"{index_detail(info, port)}" + (f": {why}" if why else ""))
        return None
    actual = info.variables[names[0]].causality
    if actual != causality:
        problems.append(f"{where}: {comp}.{port} is {actual}, not {causality}")
        return None
    return comp, names


# into Real (FMI 3 Float64), where declared: the types whose every value is exact in a
# float64 (FMI 3 Int64 and UInt64 are not, beyond 2**53)
CONVERTIBLE = ("Integer", "Boolean", "Enumeration", "Float32", "Int8", "UInt8", "Int16",
               "UInt16", "UInt32")


def type_problem(source: str, target: str, convert: bool) -> str:
    """Why a ``source``-typed output cannot drive a ``target``-typed input ("" if it can):
    the same type (``fmi_types``: FMI 2 Real is FMI 3 Float64, Integer is Int32), or a
    declared conversion into a Real of a type exact in a float64 (``CONVERTIBLE``).
    Nothing converts implicitly; Binary is not connected."""
    if source == "Binary" or target == "Binary":
        return " (Binary variables are not connected by this master)"
    if source == target:
        return ""
    if target == "Real" and source in CONVERTIBLE:
        return "" if convert else " (declare the conversion: { to = \"...\", convert = true })"
    return " (no conversion between these types)"


def type_label(v) -> str:
    """``Real``, or ``Real (FMI 3 Float64)`` where the modelDescription names it so."""
    return v.type if not v.fmi_type or v.fmi_type == v.type else \
        f"{v.type} (FMI 3 {v.fmi_type})"


def enum_text(v) -> str:
    """An Enumeration's declared type as ``Option {Option1=1, Option2=2}``."""
    return f"{v.declared_type} {{" + ", ".join(f"{n}={k}" for n, k in v.items) + "}"


def check_connections(table, components, problems, broken=frozenset(),
                       excused=None) -> list[Connection]:
    result: list[Connection] = []
    if not isinstance(table, dict):
        problems.append("[connections] must be a table of \"source.output\" = \"target.input\"")
        return result
    driven: dict[tuple[str, str], str] = {}
    for src_ref, targets in table.items():
        items = targets if isinstance(targets, list) else [targets]
        for item in items:
            delayed = convert = False
            if isinstance(item, dict):
                extra = sorted(set(item) - {"to", "delayed", "convert"})
                if extra:
                    problems.append(f"connection {src_ref!r}: unknown key(s) {extra} "
                                    "(known: to, delayed, convert)")
                flags = []
                for key in ("delayed", "convert"):
                    flag = item.get(key, False)
                    if not isinstance(flag, bool):
                        problems.append(f"connection {src_ref!r}: {key} = {flag!r} must be "
                                        "true or false")
                        flag = False
                    flags.append(flag)
                delayed, convert = flags
                item = item.get("to")
            if not isinstance(item, str):
                problems.append(f"connection {src_ref!r}: target must be \"component.input\"")
                continue
            where = f"connection {src_ref} -> {item}"
            ends = [parse_port_ref(r) for r in (src_ref, item)]
            if any(e is not None and e.component in broken for e in ends):
                dst = _resolve(item, components, "input", [], where)
                if dst is not None and excused is not None:
                    excused.update((dst[0], n) for n in dst[1])
                continue
            src = _resolve(src_ref, components, "output", problems, where)
            dst = _resolve(item, components, "input", problems, where)
            if src is None or dst is None:
                continue
            (sc, snames), (dc, dnames) = src, dst
            if len(snames) != len(dnames):
                problems.append(f"{where}: size mismatch ({len(snames)} vs {len(dnames)})")
                continue
            sinfo, dinfo = components[sc].info, components[dc].info
            mismatches: list[str] = []
            pairs = []
            for sn, dn in zip(snames, dnames, strict=True):
                sv, dv = sinfo.variables[sn], dinfo.variables[dn]
                problem = type_problem(sv.type, dv.type, convert)
                if problem:
                    mismatches.append(f"type mismatch {sc}.{sn} is {type_label(sv)}, "
                                      f"{dc}.{dn} is {type_label(dv)}{problem}")
                elif sv.type == dv.type == "Enumeration" and sv.items and dv.items \
                        and sv.items != dv.items:
                    mismatches.append(f"enumeration mismatch {sc}.{sn} is {enum_text(sv)}, "
                                      f"{dc}.{dn} is {enum_text(dv)} (the items must be the "
                                      "same names with the same values)")
                elif (sv.type == dv.type and sv.type in FLOATS and sv.physical_unit
                      and dv.physical_unit
                      and sv.physical_unit != dv.physical_unit):
                    mismatches.append(f"unit mismatch {sc}.{sn} [{sv.physical_unit}] -> "
                                      f"{dc}.{dn} [{dv.physical_unit}]")
                else:
                    pairs.append((sn, dn))
            if mismatches:
                more = f" (and {len(mismatches) - 1} more)" if len(mismatches) > 1 else ""
                problems.append(f"{where}: {mismatches[0]}{more}")
                continue
            twice = [(sn, dn) for sn, dn in pairs if (dc, dn) in driven]
            if twice:
                sn, dn = twice[0]
                more = f" (and {len(twice) - 1} more)" if len(twice) > 1 else ""
                problems.append(f"{dc}.{dn} is driven twice: by {driven[(dc, dn)]} and "
                                f"by {sc}.{sn}{more}")
                continue
            for sn, dn in pairs:
                driven[(dc, dn)] = f"{sc}.{sn}"
                result.append(Connection(sc, sn, dc, dn, delayed))
    return result


def check_inputs_driven(components, connections, problems, excused=frozenset()) -> list[str]:
    """Undriven inputs without a start value are errors; with one from the model, a
    warning; with one from the scenario (``inputs`` table or ``--set``), fine. An input
    both connected and given a value is an error: the connection would overwrite it."""
    sources = {(c.target, c.input): f"{c.source}.{c.output}" for c in connections}
    driven = set(sources) | set(excused)
    warnings = []
    for name, spec in components.items():
        loose: dict[str, list[str]] = {}
        for n in spec.inputs:
            if (name, n) in sources:
                problems.append(f"{name}.{n} is given a start value but is connected "
                                f"(from {sources[(name, n)]}), which overwrites it: "
                                "drop one of them")
        for v in spec.info.variables.values():
            if v.causality == "input" and (name, v.name) not in driven \
                    and v.name not in spec.inputs:
                if v.start is None:
                    problems.append(f"{name}.{v.name} is an input with no connection and no "
                                    f"start value (give one: [components.{name}.inputs] or "
                                    f"--set {name}.{v.name}=...)")
                else:
                    loose.setdefault(v.port or v.name, []).append(v.name)
        warnings += [f"{name}.{port} is not connected: it keeps its start value"
                     for port in loose]
    return warnings


def check_cycles(components, connections, problems):
    """The evaluation order; else one problem per feedthrough loop, naming its connections
    as the scenario writes them and how to break it."""
    units = [_StaticUnit(n, s.info) for n, s in components.items()]
    try:
        return compile_plan(units, connections).order
    except CycleError as exc:
        if not exc.links:
            problems.append(str(exc))
        for links in exc.links:
            src, dst = links[-1].split(" -> ")
            problems.append(f"feedthrough cycle with no delayed connection: {', '.join(links)} "
                            f"(declare one of them delayed, e.g. \"{src}\" = "
                            f"{{ to = \"{dst}\", delayed = true }})")
        return []
