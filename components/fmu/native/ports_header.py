"""The generated C header of a native FMU: value references, sizes and start values.

Everything in it comes from the component's Python port declaration
(``components.contract``), so the C model file repeats none of it by hand. For a port
``Pa`` (a vector of 5) the header defines ``VR_Pa`` (its first value reference) and
``N_Pa`` (5); a component's ``native_constants`` (name -> number) become ``#define``s;
the start values sit in tables indexed by value reference, which the shared
plumbing copies into the instance at instantiation.
"""

from __future__ import annotations

from components.contract import Component, Kind, Type

_KIND = {Kind.INPUT: 0, Kind.OUTPUT: 1, Kind.PARAMETER: 2}
_TYPE = {Type.REAL: 0, Type.INTEGER: 1, Type.BOOLEAN: 2, Type.STRING: 3}


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def ports_header(component: type[Component], guid: str) -> str:
    """The text of ``<fmu_name>_ports.h`` for ``component`` (FMI GUID ``guid``)."""
    name = component.fmu_name
    guard = f"{name.upper()}_PORTS_H"
    layout = component.layout()
    n_vars = sum(port.width for port in component.ports)
    lines = [
        f"/* Generated from the port declaration of {component.__module__}."
        f"{component.__name__}; do not edit. */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        f'#define MODEL_IDENTIFIER "{name}"',
        f"#define MODEL_GUID {_c_string(guid)}",
        f"#define N_VARS {n_vars}",
        "",
    ]
    for cname, value in getattr(component, "native_constants", {}).items():
        lines.append(f"#define {cname} {value!r}")
    for port, vr in layout:
        lines.append(f"#define VR_{port.name} {vr}  /* {port.kind.value} "
                     f"{port.type.value} [{', '.join(dict.fromkeys(port.units()))}] */")
        lines.append(f"#define N_{port.name} {port.width}")
    reals, ints, strings, kinds, types, widths = [], [], [], [], [], []
    for port, _ in layout:
        widths += [str(port.width)] + ["0"] * (port.width - 1)
        for value in port.start_values():
            is_real = port.type is Type.REAL
            reals.append(repr(float(value)) if is_real else "0.0")
            ints.append(str(int(value)) if port.type in (Type.INTEGER, Type.BOOLEAN) else "0")
            strings.append(_c_string(str(value)) if port.type is Type.STRING else "0")
            kinds.append(str(_KIND[port.kind]))
            types.append(str(_TYPE[port.type]))
    lines += [
        "",
        "/* per value reference: 0 input, 1 output, 2 parameter */",
        f"static const int VAR_KIND[N_VARS] = {{{', '.join(kinds)}}};",
        "/* per value reference: 0 Real, 1 Integer, 2 Boolean, 3 String */",
        f"static const int VAR_TYPE[N_VARS] = {{{', '.join(types)}}};",
        "/* per value reference: the port's width at its first element, else 0 (an FMI 3",
        "   variable is a whole port: its value reference is that of its first element) */",
        f"static const int VAR_WIDTH[N_VARS] = {{{', '.join(widths)}}};",
        f"static const double START_REAL[N_VARS] = {{{', '.join(reals)}}};",
        f"static const int START_INT[N_VARS] = {{{', '.join(ints)}}};",
        f"static const char *const START_STRING[N_VARS] = {{{', '.join(strings)}}};",
        "",
        f"#endif  /* {guard} */",
        "",
    ]
    return "\n".join(lines)
