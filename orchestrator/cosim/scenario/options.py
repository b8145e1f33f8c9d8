"""Scenario checks of the options: [logging] (sinks, every, signal globs),
[calibration] (plant and controller ports for the model-free J(0)) and [tracking] (the
ports the summary's tracking figures compare)."""

from __future__ import annotations

from fnmatch import fnmatchcase

_LOGGING = {"rerun": True, "mcap": True, "every": 1, "signals": []}
MAX_SETTLE = 10.0  # s: [calibration] settle (12 experiments of this length at most)


def check_logging(table, components, problems):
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


def recorded_ports(components) -> dict[str, list[str]]:
    """``component.port`` -> flat names of every recorded output: all but String ones, as
    the master records."""
    out = {}
    for name, spec in components.items():
        for port, flat in spec.info.ports("output").items():
            if spec.info.variables[flat[0]].type != "String":
                out[f"{name}.{port}"] = flat
    return out


def string_ports(components) -> list[str]:
    """``component.port`` of every String output (recorded where it changes)."""
    return [f"{name}.{port}" for name, spec in components.items()
            for port, flat in spec.info.ports("output").items()
            if spec.info.variables[flat[0]].type == "String"]


# [tracking]: which recorded ports the summary's tracking figures compare (component.port)
TRACKING_ROLES = {
    "desired": "the desired pose (position m in the first three columns, then angles rad)",
    "actual": "the measured pose, of the same width as desired",
    "bellows": "bellow lengths (m): their range",
    "base": "the base position (m): its largest displacement",
    "saturated": "1 where the arm is on a limit: the share of such samples",
}


def check_tracking(table, components, problems, broken=frozenset()) -> dict[str, str]:
    """``role -> "component.port"`` of the [tracking] table ({} without one: the summary
    then has only the per-signal figures)."""
    if table is None:
        return {}
    if not isinstance(table, dict):
        problems.append("[tracking] must be a table of role = \"component.port\"")
        return {}
    result: dict[str, str] = {}
    ports = recorded_ports(components)
    for role, ref in table.items():
        if role not in TRACKING_ROLES:
            problems.append(f"[tracking]: unknown role {role!r} (known: "
                            f"{', '.join(TRACKING_ROLES)})")
        elif not isinstance(ref, str):
            problems.append(f"[tracking]: {role} = {ref!r} must name an output, "
                            '"component.port"')
        elif ref.split(".", 1)[0] in broken:
            continue
        elif ref not in ports:
            problems.append(f"[tracking]: {role} = {ref!r} is not a recorded output port "
                            f"(e.g. {', '.join(list(ports)[:6])})")
        else:
            result[role] = ref
    named = [r for r in ("desired", "actual") if r in table]
    if len(named) == 1:
        problems.append(f"[tracking]: {named[0]} needs "
                        f"{'actual' if named[0] == 'desired' else 'desired'} too")
    elif "desired" in result and "actual" in result \
            and len(ports[result["desired"]]) != len(ports[result["actual"]]):
        problems.append(f"[tracking]: desired {result['desired']} and actual "
                        f"{result['actual']} differ in width "
                        f"({len(ports[result['desired']])} vs {len(ports[result['actual']])})")
    return result


def _check_signal_globs(globs, components, problems):
    if any(s.info is None for s in components.values()):
        return  # a component failed its own check; its ports are unknown
    names = list(recorded_ports(components)) + string_ports(components)
    for g in globs:
        if not any(fnmatchcase(n, g) for n in names):
            problems.append(f"[logging]: signals glob {g!r} matches no recorded output "
                            f"(component.port, e.g. {', '.join(names[:6])}, ...)")


def check_calibration(table, components, problems, warnings, broken=frozenset()):
    if table is None:
        return None
    if not isinstance(table, dict):
        problems.append("[calibration] must be a table with plant and controller")
        return None
    unknown = set(table) - {"plant", "controller", "delta", "settle", "enabled"}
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
    settle = table.get("settle", 0.0)
    bad = False
    if not isinstance(delta, int | float) or isinstance(delta, bool) or not delta > 0:
        problems.append(f"[calibration]: delta = {delta!r} must be > 0 m")
        bad = True
    if (not isinstance(settle, int | float) or isinstance(settle, bool)
            or not 0 <= settle <= MAX_SETTLE):
        problems.append(f"[calibration]: settle = {settle!r} must be 0..{MAX_SETTLE:g} s")
        bad = True
    if bad or unknown:
        return None
    return {"plant": plant, "controller": ctrl, "delta": float(delta), "settle": float(settle)}
