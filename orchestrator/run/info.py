"""Human-readable descriptions for ``znn-cosim info``."""

from __future__ import annotations

import re
from pathlib import Path

from orchestrator.cosim.fmi_types import FLOATS
from orchestrator.cosim.model_info import ModelInfo, from_fmu
from orchestrator.cosim.scenario import Scenario, ScenarioError


def _distinct(values: list[str], sep: str = "/") -> str:
    """``a`` when every element of a port agrees, else ``a/b`` in first-seen order."""
    return sep.join(dict.fromkeys(values))


def _port_rows(info: ModelInfo) -> list[str]:
    """One line per port: name and size, type, causality, variability, units (per element,
    distinct ones), description, then feedthrough (outputs) or start (parameters)."""
    rows = []
    for causality in ("input", "output", "parameter", "structuralParameter"):
        ports = info.ports(causality)
        if not ports:
            continue
        rows.append(f"{'structural parameters' if causality[0] == 's' else causality + 's'}:")
        for port, names in ports.items():
            v = info.variables[names[0]]
            elems = [info.variables[n] for n in names]
            # FMI 2 gives only a Real a unit, FMI 3 a Float32 or Float64
            units = _distinct([(e.physical_unit or "1") if e.type in FLOATS else "-"
                               for e in elems], ", ")
            size = f"[1..{len(names)}]" if len(names) > 1 or names[0] != port else ""
            description = re.sub(r"\s*\(element \d+ of \d+\)$", "", v.description)
            # the type as the modelDescription names it (FMI 3: Float64, Int32, ...)
            typ = _distinct([e.fmi_type or e.type for e in elems])
            role = "structural" if causality == "structuralParameter" else causality
            line = (f"  {port + size:<18} {typ:<11} {role:<9} "
                    f"{_distinct([e.variability for e in elems]):<10} "
                    f"[{units}]  {description}")
            if causality == "output":
                deps = sorted({info.variables[d].port for n in names
                               for d in info.dependencies.get(n, ())})
                line += f"  (feedthrough from: {', '.join(deps) if deps else 'none'})"
            if causality in ("parameter", "structuralParameter"):
                starts = [info.variables[n].start for n in names]
                line += f"  (start {starts[0] if len(starts) == 1 else starts})"
            rows.append(line)
    return rows


def describe_fmu(path: Path) -> str:
    info = from_fmu(path)
    head = [f"{info.model_name} (FMI {info.fmi_version} co-simulation): {info.description}",
            f"  file: {path}", f"  can get/set state: {info.can_get_state}"]
    return "\n".join(head + _port_rows(info))


def describe_scenario(sc: Scenario) -> str:
    lines = [f"scenario {sc.path}", f"  time: {sc.start} .. {sc.stop} s, step {sc.step} s "
             f"({sc.n_steps} steps)", "components:"]
    for name, spec in sc.components.items():
        src = spec.fmu if spec.fmu else f"in-process {spec.component}"
        lines.append(f"  {name}: {spec.info.model_name} from {src}")
        for key, value in spec.parameters.items():
            lines.append(f"      {key} = {value!r}")
        for key, value in spec.inputs.items():
            lines.append(f"      input {key} = {value!r}")
    lines.append("connections:")
    grouped: dict[tuple, int] = {}
    for c in sc.connections:
        sp = spec_port(sc, c.source, c.output)
        tp = spec_port(sc, c.target, c.input)
        types = (sc.components[c.source].info.variables[c.output].type,
                 sc.components[c.target].info.variables[c.input].type)
        key = (c.source, sp, c.target, tp, c.delayed, types)
        grouped[key] = grouped.get(key, 0) + 1
    for (s, sp, t, tp, delayed, types), n in grouped.items():
        kind = "" if types == ("Real", "Real") else \
            f", {types[0]}" if types[0] == types[1] else f", {types[0]} as {types[1]}"
        lines.append(f"  {s}.{sp} -> {t}.{tp}  ({n} value{'s' * (n > 1)}{kind}"
                     f"{', delayed' if delayed else ''})")
    if sc.tracking:
        lines.append("tracking (the summary's figures compare): " + ", ".join(
            f"{role} {ref}" for role, ref in sc.tracking.items()))
    lines.append("evaluation order at each communication point, then doStep on all:")
    for i, (unit, names) in enumerate(sc.order, start=1):
        ports = list(dict.fromkeys(sc.components[unit].info.variables[n].port for n in names))
        lines.append(f"  {i}. {unit}: {', '.join(ports)}")
    lines.append("feedthrough along the connections (connected input => connected output "
                 "within one communication point; a Jacobi master delays each by one step):")
    for unit, text in connected_feedthrough(sc):
        lines.append(f"  {unit}: {text}")
    for w in sc.warnings:
        lines.append(f"note: {w}")
    return "\n".join(lines)


def connected_feedthrough(sc: Scenario) -> list[tuple[str, str]]:
    """Per unit with connected outputs: ``in, ... => out`` for every connected output fed
    through from connected (undelayed) inputs, or ``none (...)`` when they all depend on
    the unit's state and time only."""
    fed = {(c.target, c.input) for c in sc.connections if not c.delayed}
    sources = {(c.source, c.output) for c in sc.connections if not c.delayed}
    rows = []
    for name, spec in sc.components.items():
        info = spec.info
        outs = [o for o in info.ports("output") if any((name, n) in sources
                                                        for n in info.ports("output")[o])]
        if not outs:
            continue
        groups: dict[tuple[str, ...], list[str]] = {}  # fed-through inputs -> outputs
        for port in outs:
            deps = {info.variables[d].port or d for n in info.ports("output")[port]
                    for d in info.dependencies.get(n, ()) if (name, d) in fed}
            if deps:
                key = tuple(p for p in info.ports("input") if p in deps)
                groups.setdefault(key, []).append(port)
        parts = [f"{', '.join(k)} => {', '.join(v)}" for k, v in groups.items()]
        rows.append((name, "; ".join(parts) if parts else
                     f"none (connected {', '.join(outs)}: from its state and time only)"))
    return rows


def spec_port(sc: Scenario, comp: str, flat: str) -> str:
    return sc.components[comp].info.variables[flat].port or flat


def read_summary(folder: Path) -> dict:
    """A run folder's ``summary.json`` as a dict; ScenarioError naming the file when it is
    unreadable, not JSON, nested too deeply or not an object."""
    import json

    path = folder / "summary.json"
    try:
        s = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ScenarioError(["not a UTF-8 text file: a summary.json is JSON text"],
                            str(path)) from None
    except OSError as exc:
        raise ScenarioError([f"cannot read: {exc.strerror or exc}"], str(path)) from None
    except json.JSONDecodeError as exc:
        raise ScenarioError([f"not valid JSON: {exc}"], str(path)) from None
    except RecursionError:
        raise ScenarioError(["nested too deeply to read"], str(path)) from None
    if not isinstance(s, dict):
        raise ScenarioError([f"expected a JSON object, got {type(s).__name__}"], str(path))
    return s


def describe_run(folder: Path, s: dict | None = None) -> str:
    """A run folder's status and figures from its ``summary.json`` (``s``: already read;
    the per-unit timing table is printed by the CLI beside it)."""
    s = read_summary(folder) if s is None else s
    try:
        return _run_lines(folder, s)
    except (TypeError, ValueError, AttributeError) as exc:  # a field of the wrong type
        raise ScenarioError([f"a field has an unexpected value ({exc})"],
                            str(folder / "summary.json")) from None


def _run_lines(folder: Path, s: dict) -> str:
    lines = [f"run {folder}", f"  scenario: {s.get('scenario')}",
             f"  status: {s.get('status')}" + (f" ({s['error']})" if s.get("error") else ""),
             f"  steps: {s.get('steps')} of {s.get('step_s')} s, wall time "
             f"{s.get('wall_time_s', float('nan')):.3f} s"]
    if s.get("executor"):
        lines.append(f"  executor: {s['executor']}"
                     + (f" ({s['executor_reason']})" if s.get("executor_reason") else ""))
    if s.get("writer"):  # where the sinks ran: a writer child started by fork or exec
        lines.append("  sinks: " + ("in process" if s["writer"] == "in-process"
                                    else f"in a writer process ({s['writer']})"))
    if s.get("setup_s"):
        lines.append("  setup: " + ", ".join(f"{k.removesuffix('_s')} {v:.3f} s"
                                             for k, v in s["setup_s"].items()))
    for key in ("position_rmse_mm", "orientation_rmse_rad"):
        if s.get(key) is not None:
            lines.append(f"  {key}: {s[key]:.6g}")
    return "\n".join(lines)
