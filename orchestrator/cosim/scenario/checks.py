"""The checks a scenario passes before anything runs: every problem, naming the component
and the port, gathered into one :class:`ScenarioError`. Nothing here builds or loads."""

from __future__ import annotations

import functools
import math
import tomllib
from pathlib import Path
from typing import Any

from components import REGISTRY
from orchestrator.cosim.fmi_types import FLOATS, INT_RANGE, INTEGERS
from orchestrator.cosim.model_info import ModelInfoError, from_component, from_fmu
from orchestrator.cosim.ports import parse_port_ref, split_index
from orchestrator.cosim.scenario.model import (
    TOO_DEEP,
    ComponentSpec,
    Scenario,
    ScenarioError,
    our_fmu,
    resolve_fmu,
)
from orchestrator.cosim.scenario.options import (
    check_calibration,
    check_logging,
    check_tracking,
)
from orchestrator.cosim.scenario.wiring import (
    check_connections,
    check_cycles,
    check_inputs_driven,
    index_detail,
)

_TOP = {"simulation", "components", "connections", "logging", "calibration", "tracking",
        "description"}
_COMPONENT_KEYS = {"fmu", "component", "parameters", "inputs", "description"}
# a sane bound on the time grid: tick times are integer ns (int64), and 1e12 steps of 1 ms
# is 30 years of simulated time; memory is no limit (the master streams, see validate's
# size figures)
MAX_STEPS = 10**12


def check_overrides_type(overrides: Any) -> None:
    """TypeError unless ``overrides`` is None or a mapping of "component.parameter" text to
    values (a programming error, not a scenario problem)."""
    from collections.abc import Mapping

    if overrides is None:
        return
    if not isinstance(overrides, Mapping):
        raise TypeError(f"overrides must be a mapping of 'component.parameter' to a value "
                        f"(e.g. {{'controller.gamma': 3.0}}), not {type(overrides).__name__} "
                        f"{overrides!r:.40}")
    bad = [k for k in overrides if not isinstance(k, str)]
    if bad:
        raise TypeError(f"overrides: every key must be a 'component.parameter' string, not "
                        f"{bad[0]!r}")


def check_scenario(text: str, path: Path | None = None,
                   overrides: dict[str, Any] | None = None, stop_time: float | None = None,
                   inprocess: bool = False, step: float | None = None) -> Scenario:
    """Check scenario ``text`` (read from ``path``, for relative FMU paths) without
    building or loading anything; raises ScenarioError with every problem."""
    src = str(path) if path else "scenario"
    check_overrides_type(overrides)
    problems: list[str] = []
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"not valid TOML: {exc}"], src) from exc
    except RecursionError:
        raise ScenarioError([TOO_DEEP], src) from None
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
    connections = check_connections(doc.get("connections", {}), components, problems,
                                     broken, excused)
    warnings = check_inputs_driven(components, connections, problems, excused)
    order = check_cycles(components, connections, problems)
    logging = check_logging(doc.get("logging", {}), components, problems)
    calibration = check_calibration(doc.get("calibration"), components, problems, warnings,
                                     broken)
    tracking = check_tracking(doc.get("tracking"), components, problems, broken)

    if problems:
        raise ScenarioError(problems, src)
    return Scenario(path, text, start, stop, step, components, connections, logging,
                    calibration, warnings, order, tracking)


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


def name_problem(name: str) -> str | None:
    """Why a component name cannot be used, or None. Names become file names (the SSP's
    .ssv files, run folders) and MCAP topics, so they stay printable ASCII without path
    separators or parent references."""
    if not name:
        return "the name is empty"
    if "/" in name or "\\" in name or ".." in name:
        return "the name may not hold '/', '\\' or '..' (it becomes a file name)"
    if not name.isascii() or not name.isprintable():
        return ("the name must be printable ASCII (no NUL, control or non-ASCII "
                "characters: it becomes a file name and an MCAP topic)")
    return None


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
        bad = name_problem(name)
        if bad:
            problems.append(f"component {name!r}: {bad}")
            continue
        if not isinstance(spec, dict):
            problems.append(f"component {name!r}: expected a table")
            continue
        for key in spec:
            if key not in _COMPONENT_KEYS:
                problems.append(f"component {name!r}: unknown key {key!r}")
        info, fmu = _model_info(name, spec, base, inprocess, problems)
        if info is None:
            continue
        tables = {}
        for key in ("parameters", "inputs"):
            table = spec.get(key, {})
            if not isinstance(table, dict):
                problems.append(f"component {name!r}: {key} must be a table of "
                                "name = value")
                table = {}
            tables[key] = dict(table)
        for key, value in by_comp.get(name, {}).items():  # --set: an input or a parameter
            names = info.port_names(key) or info.port_names(split_index(key)[0])
            is_input = bool(names) and info.variables[names[0]].causality == "input"
            tables["inputs" if is_input else "parameters"][key] = value
        info = _sized(info, fmu, tables["parameters"], problems)
        flat = _check_values(name, info, tables["parameters"], "parameter", problems)
        inputs = _check_values(name, info, tables["inputs"], "input", problems)
        result[name] = ComponentSpec(name, info, flat, fmu,
                                     None if fmu else info.model_name, inputs)
    return result


def _sized(info, fmu, params, problems):
    """``info`` with the array sizes the scenario's FMI 3 structural parameters give (the
    start values give them otherwise)."""
    structural = {k: v for k, v in params.items() if k in info.variables
                  and info.variables[k].causality == "structuralParameter"}
    if not structural or fmu is None:
        return info
    if any(_type_problem(info.variables[k].type, v) for k, v in structural.items()):
        return info  # _check_values reports it
    try:
        return from_fmu(fmu, {info.variables[k].vr: v for k, v in structural.items()})
    except (ModelInfoError, ValueError) as exc:
        problems.append(f"{info.source}: {exc}")
        return info


def _role(var) -> str:
    """An FMI 3 structural parameter is a parameter to the scenario."""
    return "parameter" if var.causality == "structuralParameter" else var.causality


def _check_values(comp, info, params, causality, problems) -> dict[str, Any]:
    """Flatten the values of parameters (or of inputs, their start values), check names,
    causality, sizes, types and ranges."""
    ports = info.ports()
    flat: dict[str, Any] = {}
    plural = f"{causality}s"
    own = our_model(info) if causality == "parameter" else None
    for pname, value in params.items():
        names = info.port_names(pname)  # a port, or one element such as "J0[3]"
        if not names or _role(info.variables[names[0]]) != causality:
            known = sorted(p for p, n in ports.items()
                           if _role(info.variables[n[0]]) == causality)
            port, _ = split_index(pname)
            whole = info.port_names(port)
            if whole and _role(info.variables[whole[0]]) == causality:
                problems.append(f"{comp}.{pname}{index_detail(info, pname)}")
                continue
            if whole:
                what = f"{info.variables[whole[0]].causality} of {info.model_name}, not " \
                       f"a{'n' if causality == 'input' else ''} {causality}"
            else:
                what = f"unknown {causality} of {info.model_name}"
            problems.append(f"{comp}.{pname}: {what}{index_detail(info, pname)} "
                            f"({plural}: {', '.join(known) or 'none'})")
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
            # our own models' min/max come from their declared ranges, which their check()
            # below reports in the words of the FMU's own message
            if own is None and var.type in NUMBERS and \
                    ((lo is not None and v < lo) or (hi is not None and v > hi)):
                problems.append(f"{comp}.{n} = {v} is out of range [{lo}, {hi}]")
            flat[n] = v
    cls = own
    if cls is not None and causality == "parameter":
        problems.extend(f"{comp}.{msg}" for msg in _component_range_problems(cls, info, flat))
    return flat


def our_model(info):
    """The component class of a model of ours, else None. An FMU is ours when our build
    wrote it (its generationTool) and its variables are those of the component of its
    model name: a foreign FMU that only shares a model name gets no range checks of ours."""
    cls = REGISTRY.get(info.model_name)
    if cls is None or info.source.startswith("component:"):
        return cls
    if not info.generation_tool.startswith("znn-cosim components.fmu."):  # adapter, native
        return None
    theirs = {n: (v.causality, v.type) for n, v in info.variables.items()
              if v.causality != "independent"}  # FMI 3's time variable
    return cls if _signature(cls) == theirs else None


@functools.cache  # a class's ports are fixed; every run of a sweep checks its FMUs anew
def _signature(cls) -> dict[str, tuple[str, str]]:
    """Flat variable name -> (causality, type) of one of our component classes (read only)."""
    return {n: (v.causality, v.type) for n, v in from_component(cls).variables.items()}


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
    if ftype in FLOATS and (isinstance(v, bool) or not isinstance(v, int | float)):
        return f"{v!r} must be a number"
    if ftype in FLOATS and not math.isfinite(v):
        return f"{v!r} must be finite"
    if ftype in INTEGERS and (isinstance(v, bool) or not isinstance(v, int)):
        return f"{v!r} must be an integer"
    if ftype in INT_RANGE and not INT_RANGE[ftype][0] <= v <= INT_RANGE[ftype][1]:
        lo, hi = INT_RANGE[ftype]
        return f"{v!r} does not fit an FMI 3 {ftype} ({lo}..{hi})"
    if ftype == "Binary" and not (isinstance(v, str) and _is_hex(v)):
        return f"{v!r} must be a string of hexadecimal digits (FMI 3 Binary)"
    if ftype == "Boolean" and not isinstance(v, bool):
        return f"{v!r} must be true or false"
    if ftype == "String" and not isinstance(v, str):
        return f"{v!r} must be a string"
    return None


NUMBERS = FLOATS | INTEGERS


def _is_hex(text: str) -> bool:
    try:
        bytes.fromhex(text)
    except ValueError:
        return False
    return True
