"""The checks a scenario passes before anything runs: every problem, naming the component
and the port, gathered into one :class:`ScenarioError`. Nothing here builds or loads."""

from __future__ import annotations

import math
import tomllib
from fnmatch import fnmatchcase
from pathlib import Path
from typing import Any

from components import REGISTRY
from orchestrator.cosim.master import Connection, CycleError, compile_plan
from orchestrator.cosim.model_info import ModelInfo, ModelInfoError, from_component, from_fmu
from orchestrator.cosim.ports import parse_port_ref, split_index
from orchestrator.cosim.scenario.model import (
    ComponentSpec,
    Scenario,
    ScenarioError,
    our_fmu,
    resolve_fmu,
)
from orchestrator.cosim.units import VariableQueries

_TOP = {"simulation", "components", "connections", "logging", "calibration", "description"}
_COMPONENT_KEYS = {"fmu", "component", "parameters", "description"}
_LOGGING = {"rerun": True, "mcap": True, "every": 1, "signals": []}
# a sane bound on the time grid: tick times are integer ns (int64), and 1e12 steps of 1 ms
# is 30 years of simulated time; memory is no limit (the master streams, see validate's
# size figures)
MAX_STEPS = 10**12


class _StaticUnit(VariableQueries):
    """Just enough of a unit for the evaluation-plan check."""

    def __init__(self, name: str, info: ModelInfo):
        self.name, self.variables, self.dependencies = name, info.variables, info.dependencies


def check_scenario(text: str, path: Path | None = None,
                   overrides: dict[str, Any] | None = None, stop_time: float | None = None,
                   inprocess: bool = False, step: float | None = None) -> Scenario:
    """Check scenario ``text`` (read from ``path``, for relative FMU paths) without
    building or loading anything; raises ScenarioError with every problem."""
    src = str(path) if path else "scenario"
    problems: list[str] = []
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"not valid TOML: {exc}"], src) from exc
    base = path.parent if path else Path.cwd()
    for key in doc:
        if key not in _TOP:
            problems.append(f"unknown section [{key}] (known: {', '.join(sorted(_TOP))})")

    start, stop, step = _check_simulation(doc.get("simulation"), stop_time, problems, step)
    components = _check_components(doc.get("components"), base, overrides or {}, inprocess,
                                   problems)
    # components that failed their own checks: their problem is reported once, not again
    # by every connection, input or calibration that names them
    table = doc.get("components")
    broken = {str(n) for n in table if n not in components} if isinstance(table, dict) \
        else set()
    excused: set[tuple[str, str]] = set()  # inputs wired to a broken component
    connections = _check_connections(doc.get("connections", {}), components, problems,
                                     broken, excused)
    warnings = _check_inputs_driven(components, connections, problems, excused)
    order = _check_cycles(components, connections, problems)
    logging = _check_logging(doc.get("logging", {}), components, problems)
    calibration = _check_calibration(doc.get("calibration"), components, problems, warnings,
                                     broken)
    if problems:
        raise ScenarioError(problems, src)
    return Scenario(path, text, start, stop, step, components, connections, logging,
                    calibration, warnings, order)


def _check_simulation(sim, stop_time, problems, step_time=None):
    if not isinstance(sim, dict):
        problems.append("missing [simulation] with start, stop and step (s)")
        return 0.0, 0.0, 1.0
    for key in sim:
        if key not in ("start", "stop", "step"):
            problems.append(f"[simulation]: unknown key {key!r} (known: start, stop, step)")
    vals = {}
    for key, default in (("start", 0.0), ("stop", None), ("step", None)):
        v = sim.get(key, default)
        if v is None:
            problems.append(f"[simulation]: missing {key} (s)")
            v = 1.0
        elif not isinstance(v, int | float) or isinstance(v, bool) or not math.isfinite(v):
            problems.append(f"[simulation]: {key} = {v!r} must be a finite number (s)")
            v = 1.0
        vals[key] = float(v)
    for key, given, option in (("stop", stop_time, "--stop-time"), ("step", step_time, "step")):
        if given is None:
            continue
        if isinstance(given, bool) or not isinstance(given, int | float) \
                or not math.isfinite(given):
            problems.append(f"{option} {given!r}: must be a finite number (s)")
            return vals["start"], 1.0, 1.0
        vals[key] = float(given)
    start, stop, step = vals["start"], vals["stop"], vals["step"]
    if step <= 0:
        problems.append(f"[simulation]: step = {step} must be > 0 s")
    elif stop <= start:
        problems.append(f"[simulation]: stop = {stop} must be > start = {start} s")
    else:
        n = (stop - start) / step
        if not math.isfinite(n) or n > MAX_STEPS:
            problems.append(f"[simulation]: (stop - start) / step = {n:.6g} steps is more "
                            f"than the {MAX_STEPS:.0e} a run may have (tick times are integer "
                            "ns); raise step or lower stop")
        elif abs(n - round(n)) > 1e-9 * max(1.0, n):
            problems.append(f"[simulation]: (stop - start) / step = {n:.6g} is not a whole "
                            "number of steps")
        elif round(n) < 1:
            problems.append(f"[simulation]: step = {step} s is longer than the run "
                            f"({stop - start} s)")
    return start, stop, step


def _model_info(name, spec, base, inprocess, problems):
    if "fmu" in spec and "component" in spec:
        problems.append(f"component {name!r}: give either fmu or component, not both")
        return None, None
    for key in ("fmu", "component"):
        if key in spec and not isinstance(spec[key], str):
            problems.append(f"component {name!r}: {key} = {spec[key]!r} must be a string")
            return None, None
    if "component" in spec:
        cls = REGISTRY.get(spec["component"])
        if cls is None:
            problems.append(f"component {name!r}: unknown built-in component "
                            f"{spec['component']!r} (known: {', '.join(REGISTRY)})")
            return None, None
        return from_component(cls), None
    if "fmu" not in spec:
        problems.append(f"component {name!r}: missing fmu = \"path/to/model.fmu\"")
        return None, None
    fmu = resolve_fmu(base, spec["fmu"])
    if inprocess and our_fmu(spec, base) is not None:
        return from_component(REGISTRY[fmu.stem]), None
    try:
        return from_fmu(fmu), fmu
    except ModelInfoError as exc:
        problems.append(f"component {name!r}: {exc}")
        return None, None


def _check_components(comps, base, overrides, inprocess, problems):
    result: dict[str, ComponentSpec] = {}
    if not isinstance(comps, dict) or not comps:
        problems.append("no [components.NAME] tables")
        return result
    by_comp: dict[str, dict[str, Any]] = {}
    for key, value in overrides.items():
        ref = parse_port_ref(key)
        if ref is None:
            problems.append(f"--set {key}: expected component.parameter=value")
            continue
        comp, pname = ref.component, ref.name
        if comp not in comps:
            problems.append(f"--set {key}: unknown component {comp!r}")
            continue
        by_comp.setdefault(comp, {})[pname] = value
    for name, spec in comps.items():
        if not isinstance(spec, dict):
            problems.append(f"component {name!r}: expected a table")
            continue
        for key in spec:
            if key not in _COMPONENT_KEYS:
                problems.append(f"component {name!r}: unknown key {key!r}")
        info, fmu = _model_info(name, spec, base, inprocess, problems)
        if info is None:
            continue
        params = spec.get("parameters", {})
        if not isinstance(params, dict):
            problems.append(f"component {name!r}: parameters must be a table of "
                            "name = value")
            params = {}
        params = dict(params)
        params.update(by_comp.get(name, {}))
        flat = _check_parameters(name, info, params, problems)
        result[name] = ComponentSpec(name, info, flat, fmu,
                                     None if fmu else info.model_name)
    return result


def _check_parameters(comp, info, params, problems) -> dict[str, Any]:
    """Flatten parameter values, check names, sizes, types and ranges."""
    ports = info.ports()
    flat: dict[str, Any] = {}
    for pname, value in params.items():
        names = info.port_names(pname)  # a port, or one element such as "J0[3]"
        if not names or info.variables[names[0]].causality != "parameter":
            known = sorted(p for p, n in ports.items()
                           if info.variables[n[0]].causality == "parameter")
            port, _ = split_index(pname)
            whole = info.port_names(port)
            if whole and info.variables[whole[0]].causality == "parameter":
                problems.append(f"{comp}.{pname}{_index_detail(info, pname)}")
                continue
            if whole:
                what = f"{info.variables[whole[0]].causality} of {info.model_name}, not a " \
                       "parameter"
            else:
                what = f"unknown parameter of {info.model_name}"
            problems.append(f"{comp}.{pname}: {what}{_index_detail(info, pname)} "
                            f"(parameters: {', '.join(known)})")
            continue
        values = value if isinstance(value, list) else [value]
        if len(values) != len(names):
            problems.append(f"{comp}.{pname}: expected {len(names)} value(s), got {len(values)}")
            continue
        for n, v in zip(names, values, strict=True):
            var = info.variables[n]
            err = _type_problem(var.type, v)
            if err:
                problems.append(f"{comp}.{n}: {err}")
                continue
            lo, hi = info.ranges.get(n, (None, None))
            if var.type == "Real" and ((lo is not None and v < lo) or (hi is not None and v > hi)):
                problems.append(f"{comp}.{n} = {v} is out of range [{lo}, {hi}]")
            flat[n] = v
    cls = REGISTRY.get(info.model_name)
    if cls is not None:
        problems.extend(f"{comp}.{msg}" for msg in _component_range_problems(cls, info, flat))
    return flat


def _component_range_problems(cls, info, flat) -> list[str]:
    """Our own models know their allowed ranges: ask the component's check()."""
    values: dict[str, Any] = {}
    for name, v in flat.items():
        var = info.variables[name]
        values.setdefault(var.port, {})[var.index] = v
    overrides = {}
    for port, by_index in values.items():
        p = cls.port(port)
        if p.is_vector:
            arr = list(p.coerce(p.start))
            for i, v in by_index.items():
                arr[i] = v
            overrides[port] = arr
        else:
            overrides[port] = by_index[0]
    try:
        params = cls.make_params(overrides)
    except (KeyError, ValueError, TypeError) as exc:
        return [str(exc)]
    return cls().check(params)


def _type_problem(ftype: str, v: Any) -> str | None:
    if ftype == "Real" and (isinstance(v, bool) or not isinstance(v, int | float)):
        return f"{v!r} must be a number"
    if ftype == "Real" and not math.isfinite(v):
        return f"{v!r} must be finite"
    if ftype == "Integer" and (isinstance(v, bool) or not isinstance(v, int)):
        return f"{v!r} must be an integer"
    if ftype == "Boolean" and not isinstance(v, bool):
        return f"{v!r} must be true or false"
    if ftype == "String" and not isinstance(v, str):
        return f"{v!r} must be a string"
    return None


def _index_detail(info, name) -> str:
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
        problems.append(f"{where}: {info.model_name} has no port {comp}.{port}"
                        f"{_index_detail(info, port)}")
        return None
    actual = info.variables[names[0]].causality
    if actual != causality:
        problems.append(f"{where}: {comp}.{port} is {actual}, not {causality}")
        return None
    return comp, names


def _check_connections(table, components, problems, broken=frozenset(),
                       excused=None) -> list[Connection]:
    result: list[Connection] = []
    if not isinstance(table, dict):
        problems.append("[connections] must be a table of \"source.output\" = \"target.input\"")
        return result
    driven: dict[tuple[str, str], str] = {}
    for src_ref, targets in table.items():
        items = targets if isinstance(targets, list) else [targets]
        for item in items:
            delayed = False
            if isinstance(item, dict):
                extra = sorted(set(item) - {"to", "delayed"})
                if extra:
                    problems.append(f"connection {src_ref!r}: unknown key(s) {extra} "
                                    "(known: to, delayed)")
                delayed = item.get("delayed", False)
                if not isinstance(delayed, bool):
                    problems.append(f"connection {src_ref!r}: delayed = {delayed!r} must be "
                                    "true or false")
                    delayed = False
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
                if sv.type != dv.type:
                    mismatches.append(f"type mismatch {sc}.{sn} is {sv.type}, "
                                      f"{dc}.{dn} is {dv.type}")
                elif sv.type != "Real":
                    mismatches.append(f"{sc}.{sn} is {sv.type}: the master connects Real "
                                      "variables only")
                elif (sv.physical_unit and dv.physical_unit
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


def _check_inputs_driven(components, connections, problems, excused=frozenset()) -> list[str]:
    """Undriven inputs without a start value are errors; with one, a warning."""
    driven = {(c.target, c.input) for c in connections} | set(excused)
    warnings = []
    for name, spec in components.items():
        loose: dict[str, list[str]] = {}
        for v in spec.info.variables.values():
            if v.causality == "input" and (name, v.name) not in driven:
                if v.start is None:
                    problems.append(f"{name}.{v.name} is an input with no connection and no "
                                    "start value")
                else:
                    loose.setdefault(v.port or v.name, []).append(v.name)
        warnings += [f"{name}.{port} is not connected: it keeps its start value"
                     for port in loose]
    return warnings


def _check_cycles(components, connections, problems):
    units = [_StaticUnit(n, s.info) for n, s in components.items()]
    try:
        return compile_plan(units, connections).order
    except CycleError as exc:
        problems.append(f"{exc} (declare one connection in the loop delayed: "
                        "{ to = \"...\", delayed = true })")
        return []


def _check_logging(table, components, problems):
    result = dict(_LOGGING)
    if not isinstance(table, dict):
        problems.append("[logging] must be a table")
        return result
    for key, value in table.items():
        if key not in _LOGGING:
            problems.append(f"[logging]: unknown key {key!r} (known: {', '.join(_LOGGING)})")
        elif key == "every" and (not isinstance(value, int) or isinstance(value, bool)
                                 or value < 1):
            problems.append(f"[logging]: every = {value!r} must be an integer >= 1")
        elif key == "signals":
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                problems.append(f"[logging]: signals = {value!r} must be a list of globs "
                                'over component.port, e.g. ["plant.*", "controller.e*"]')
            else:
                result[key] = value
                _check_signal_globs(value, components, problems)
        elif key != "every" and not isinstance(value, bool):
            problems.append(f"[logging]: {key} = {value!r} must be true or false")
        else:
            result[key] = value
    return result


def recorded_ports(components) -> list[str]:
    """``component.port`` of every recorded output (Real outputs, as the master records)."""
    out = []
    for name, spec in components.items():
        for port, flat in spec.info.ports("output").items():
            if spec.info.variables[flat[0]].type == "Real":
                out.append(f"{name}.{port}")
    return out


def _check_signal_globs(globs, components, problems):
    if any(s.info is None for s in components.values()):
        return  # a component failed its own check; its ports are unknown
    names = recorded_ports(components)
    for g in globs:
        if not any(fnmatchcase(n, g) for n in names):
            problems.append(f"[logging]: signals glob {g!r} matches no recorded output "
                            f"(component.port, e.g. {', '.join(names[:6])}, ...)")


def _check_calibration(table, components, problems, warnings, broken=frozenset()):
    if table is None:
        return None
    if not isinstance(table, dict):
        problems.append("[calibration] must be a table with plant and controller")
        return None
    unknown = set(table) - {"plant", "controller", "delta", "enabled"}
    for key in sorted(unknown):
        problems.append(f"[calibration]: unknown key {key!r}")
    if not table.get("enabled", True):
        return None
    plant, ctrl = table.get("plant"), table.get("controller")
    if not isinstance(plant, str) or not isinstance(ctrl, str):
        problems.append("[calibration]: plant and controller must name components "
                        f"(got plant = {plant!r}, controller = {ctrl!r})")
        return None
    if plant in broken or ctrl in broken:
        return None
    delta = table.get("delta", 1e-4)
    plant_ports = components[plant].info.ports() if plant in components else {}
    ctrl_ports = components[ctrl].info.ports() if ctrl in components else {}
    # J0 maps the controller's qdot command to its Pa reading (else the plant's widths);
    # the plant is driven through ports of the same widths
    width = {p: len(ctrl_ports.get(p) or plant_ports.get(p) or []) for p in ("qdot", "Pa")}
    if plant not in components:
        problems.append(f"[calibration]: plant = {plant!r} is not a component")
    else:
        for port, n in width.items():
            if not n or len(plant_ports.get(port, [])) != n:
                problems.append(f"[calibration]: plant {plant}.{port}[1..{n or 'n'}] is "
                                "required")
    n_j0 = width["qdot"] * width["Pa"]
    if ctrl not in components:
        problems.append(f"[calibration]: controller = {ctrl!r} is not a component")
    elif not n_j0 or len(ctrl_ports.get("J0", [])) != n_j0:
        problems.append(f"[calibration]: controller {ctrl}.J0[1..{n_j0 or 'n'}] parameter is "
                        "required")
    if plant in components and not components[plant].info.can_get_state:
        problems.append(f"[calibration]: plant {plant} cannot save and restore its state "
                        "(canGetAndSetFMUstate=false), so it cannot be calibrated without "
                        f"being changed; give {ctrl}.J0 instead")
    if ctrl in components and any(n.startswith("J0[") for n in components[ctrl].parameters):
        warnings.append(f"[calibration] replaces the {ctrl}.J0 given in the scenario or by "
                        "--set")
    if not isinstance(delta, int | float) or isinstance(delta, bool) or not delta > 0:
        problems.append(f"[calibration]: delta = {delta!r} must be > 0 m")
        return None
    return {"plant": plant, "controller": ctrl, "delta": float(delta)} if not unknown else None
