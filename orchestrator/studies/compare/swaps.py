"""Plant and controller swapped in a parsed scenario (fixed ports make them exchangeable).

A scenario here is the dict ``tomllib`` reads from a scenario file; the swap replaces a
component's FMU (or in-process component) and drops what the new one does not declare,
and ``toml_text.dumps`` writes the result back as TOML for the workers to load.
"""

from __future__ import annotations

import copy
import os
from pathlib import Path
from typing import Any

from components import REGISTRY
from orchestrator.cosim.ports import parse_port_ref, split_index
from orchestrator.cosim.scenario import FMU_DIR
from orchestrator.cosim.scenario.toml_text import toml_value


def swap_components(doc: dict[str, Any], models: dict[str, str]) -> tuple[dict, list[str]]:
    """``doc`` with component ``role`` replaced by our model ``models[role]`` (a REGISTRY
    name), for every role in ``models``; ``doc`` itself is left as it was.

    The component's ``fmu`` becomes ``FMU_DIR/<model>.fmu`` (absolute; see
    :func:`relocate`), or its ``component`` the model when it ran in-process. Parameters
    the new model does not declare (the ZNN-only ``activation``, ``p``, ``xi`` for another
    controller) are dropped, and so are connections into inputs it does not have, and
    those from an output it does not have into an input the reader declares a diagnostic
    (``diagnostic_inputs``); any other connection from an output it does not have is an
    error (something needs it).
    Returns the new scenario and one note per thing dropped.
    """
    out, notes = copy.deepcopy(doc), []
    declared = {}
    for role, model in models.items():
        comp, cls = out["components"][role], REGISTRY[model]
        declared[role] = {p.name: p for p in cls.ports}
        if "component" in comp:
            comp["component"] = model
        else:
            comp["fmu"] = str(FMU_DIR / f"{model}.fmu")
        params = comp.get("parameters")
        if params is not None:
            gone = [k for k in params if k.partition("[")[0] not in declared[role]]
            comp["parameters"] = {k: v for k, v in params.items() if k not in gone}
            notes += [f"dropped {role}.parameters.{k} = {toml_value(params[k])} (not a "
                      f"parameter of {model})" for k in gone]
    # connections after every swap: one into an input that is gone is dropped, so only a
    # missing output that something still reads is an error
    connections = {}
    for src, dst in out.get("connections", {}).items():
        role = next((r for r in models if _port_of(dst, r) not in (None, *declared[r])), None)
        if role is not None:
            notes.append(f"dropped connection {src} -> {dst} ({models[role]} has no such "
                         "input)")
            continue
        missing = next((m for r, m in models.items()
                        if _port_of(src, r) not in (None, *declared[r])), None)
        if missing is not None:
            reader = _role_model(out, dst)
            if _port_of(dst, parse_port_ref(dst).component) in getattr(
                    REGISTRY.get(reader), "diagnostic_inputs", ()):
                notes.append(f"dropped connection {src} -> {dst} ({missing} has no such "
                             f"output; {reader} reads it only for a diagnostic)")
                continue
            raise ValueError(f"{missing} has no output {src!r}, which {dst!r} reads")
        connections[src] = dst
    if "connections" in out:
        out["connections"] = connections
    return out, notes


def _role_model(doc: dict[str, Any], ref: str) -> str | None:
    """The model name of the component ``ref`` (``comp.port``) names, where it is ours."""
    parsed = parse_port_ref(ref)
    comp = doc["components"].get(parsed.component, {}) if parsed else {}
    if "component" in comp:
        return comp["component"]
    return Path(comp["fmu"]).stem if "fmu" in comp else None


def _port_of(ref: str, role: str) -> str | None:
    """The port name of ``role.port`` / ``role.port[i]``, None for another component's."""
    parsed = parse_port_ref(ref)
    return split_index(parsed.name)[0] if parsed and parsed.component == role else None


def relocate(doc: dict[str, Any], source_dir: Path, target_dir: Path) -> dict[str, Any]:
    """``doc`` (read from a file in ``source_dir``) with every component's relative ``fmu``
    path rewritten for a file in ``target_dir``."""
    out = copy.deepcopy(doc)
    for comp in out.get("components", {}).values():
        if "fmu" in comp:
            fmu = os.path.normpath(os.path.join(source_dir, comp["fmu"]))
            comp["fmu"] = os.path.relpath(fmu, target_dir).replace(os.sep, "/")
    return out


# --- a TOML writer for scenario dicts (tables, scalars, arrays; no arrays of tables) -----
