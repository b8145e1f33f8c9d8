"""Scenario files (TOML): loading and the checks that run before anything else.

A scenario::

    [simulation]            # s
    start = 0.0
    stop = 20.0
    step = 0.001

    [components.plant]      # an FMU (path relative to this file) ...
    fmu = "../fmus/CabinRobot.fmu"
    [components.plant.parameters]
    q_min = 0.12

    [components.ctrl]       # ... or a built-in component stepped in-process
    component = "ZnnController"

    [connections]           # source output = target input(s); vector ports expand
    "path.Pd" = "ctrl.Pd"
    "plant.Pa" = ["ctrl.Pa", "other.Pa"]
    "ctrl.qdot" = { to = "plant.qdot", delayed = true }

    [logging]
    rerun = true
    mcap = true
    every = 1               # log every Nth tick

    [calibration]           # optional model-free J(0): plant drives, controller receives
    plant = "plant"
    controller = "ctrl"
    delta = 1e-4            # m

:func:`load_scenario` gathers every problem (naming component and port) and raises one
:class:`ScenarioError` listing them all.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from components import REGISTRY
from orchestrator.cosim.master import Connection, CycleError, compile_plan
from orchestrator.cosim.model_info import ModelInfo, ModelInfoError, from_component, from_fmu
from orchestrator.cosim.ports import parse_port_ref
from orchestrator.cosim.units import VariableQueries

PROJECT_ROOT = Path(__file__).resolve().parents[2]
SCENARIO_DIR = PROJECT_ROOT / "scenarios"
FMU_DIR = PROJECT_ROOT / "fmus"
DEFAULT_SCENARIO = SCENARIO_DIR / "paper_circle.toml"
_TOP = {"simulation", "components", "connections", "logging", "calibration", "description"}
_COMPONENT_KEYS = {"fmu", "component", "parameters", "description"}
_LOGGING = {"rerun": True, "mcap": True, "every": 1}


class ScenarioError(ValueError):
    """Every problem of a scenario, one per line."""

    def __init__(self, problems: list[str], source: str = "scenario"):
        self.problems = problems
        super().__init__(f"{source}: {len(problems)} problem(s)\n"
                         + "\n".join(f"  - {p}" for p in problems))


@dataclass
class ComponentSpec:
    name: str
    info: ModelInfo
    parameters: dict[str, Any]            # flat variable name -> value
    fmu: Path | None = None               # None: in-process component
    component: str | None = None


@dataclass
class Scenario:
    path: Path | None
    text: str
    start: float
    stop: float
    step: float
    components: dict[str, ComponentSpec]
    connections: list[Connection]
    logging: dict[str, Any]
    calibration: dict[str, Any] | None
    warnings: list[str] = field(default_factory=list)
    order: list[tuple[str, list[str]]] = field(default_factory=list)

    @property
    def n_steps(self) -> int:
        return int(round((self.stop - self.start) / self.step))


class _StaticUnit(VariableQueries):
    """Just enough of a unit for the evaluation-plan check."""

    def __init__(self, name: str, info: ModelInfo):
        self.name, self.variables, self.dependencies = name, info.variables, info.dependencies


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax (numbers, booleans, arrays, quoted strings), else str."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def load_scenario(source: str | Path | None = None, overrides: dict[str, Any] | None = None,
                  stop_time: float | None = None, inprocess: bool = False,
                  build: bool = True, step: float | None = None) -> Scenario:
    """Read and check a scenario file (default: the bundled paper circle).

    ``overrides`` maps ``component.parameter`` to values (as with ``--set``);
    ``stop_time`` and ``step`` (s) replace the file's [simulation] values;
    ``inprocess`` steps our own models in-process instead of through their FMUs (the speed
    baseline); ``build`` first (re)builds our FMUs under ``fmus/`` that the file names,
    when missing or stale (:func:`build_fmus`), then checks.
    """
    path = Path(source) if source is not None else DEFAULT_SCENARIO
    if not path.exists() and (SCENARIO_DIR / path).exists():
        path = SCENARIO_DIR / path
    if not path.exists() and (SCENARIO_DIR / f"{path}.toml").exists():
        path = SCENARIO_DIR / f"{path}.toml"
    if not path.exists():
        raise ScenarioError([f"scenario file not found: {source}"], str(source))
    text = path.read_text()
    if build and not inprocess:
        build_fmus(text, path.parent)
    return check_scenario(text, path, overrides, stop_time, inprocess, step)


def _our_fmu(spec: Any, base: Path) -> Path | None:
    """The FMU path of a component table if it names one of our models under fmus/
    (native where the model has a C file) or fmus/python/ (pythonfmu)."""
    if not isinstance(spec, dict) or "component" in spec or "fmu" not in spec:
        return None
    fmu = (base / spec["fmu"]).resolve()
    ours = fmu.parent in (FMU_DIR.resolve(), (FMU_DIR / "python").resolve())
    return fmu if ours and fmu.stem in REGISTRY else None


def build_fmus(text: str, base: Path | None = None) -> None:
    """The step before the checks: build our FMUs under ``fmus/`` that scenario ``text``
    names (paths relative to ``base``, default the working folder) when missing or stale.
    Anything malformed is left to :func:`check_scenario` to report."""
    try:
        comps = tomllib.loads(text).get("components")
    except tomllib.TOMLDecodeError:
        return
    if not isinstance(comps, dict):
        return
    base = base if base is not None else Path.cwd()
    fmus = [f for f in (_our_fmu(spec, base) for spec in comps.values()) if f]
    if fmus:
        from components.fmu.build import ensure_built

        for folder in dict.fromkeys(f.parent for f in fmus):
            names = [f.stem for f in fmus if f.parent == folder]
            ensure_built(list(dict.fromkeys(names)), folder,
                         flavour="auto" if folder == FMU_DIR.resolve() else "python")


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
    connections = _check_connections(doc.get("connections", {}), components, problems)
    warnings = _check_inputs_driven(components, connections, problems)
    order = _check_cycles(components, connections, problems)
    logging = _check_logging(doc.get("logging", {}), problems)
    calibration = _check_calibration(doc.get("calibration"), components, problems, warnings)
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
    if stop_time is not None:
        vals["stop"] = float(stop_time)
    if step_time is not None:
        vals["step"] = float(step_time)
    start, stop, step = vals["start"], vals["stop"], vals["step"]
    if step <= 0:
        problems.append(f"[simulation]: step = {step} must be > 0 s")
    elif stop <= start:
        problems.append(f"[simulation]: stop = {stop} must be > start = {start} s")
    else:
        n = (stop - start) / step
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            problems.append(f"[simulation]: (stop - start) / step = {n:.6g} is not a whole "
                            "number of steps")
    return start, stop, step


def _model_info(name, spec, base, inprocess, problems):
    if "fmu" in spec and "component" in spec:
        problems.append(f"component {name!r}: give either fmu or component, not both")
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
    fmu = (base / spec["fmu"]).resolve()
    if inprocess and _our_fmu(spec, base) is not None:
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
        params = dict(spec.get("parameters", {}))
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
            problems.append(f"{comp}.{pname}: unknown parameter of {info.model_name} "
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
        problems.append(f"{where}: {info.model_name} has no port {comp}.{port}")
        return None
    actual = info.variables[names[0]].causality
    if actual != causality:
        problems.append(f"{where}: {comp}.{port} is {actual}, not {causality}")
        return None
    return comp, names


def _check_connections(table, components, problems) -> list[Connection]:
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


def _check_inputs_driven(components, connections, problems) -> list[str]:
    """Undriven inputs without a start value are errors; with one, a warning."""
    driven = {(c.target, c.input) for c in connections}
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


def _check_logging(table, problems):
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
        elif key != "every" and not isinstance(value, bool):
            problems.append(f"[logging]: {key} = {value!r} must be true or false")
        else:
            result[key] = value
    return result


def _check_calibration(table, components, problems, warnings):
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
