"""The generated C header of a native FMU: value references, sizes and start values.

Everything in it comes from the component's Python port declaration
(``components.contract``), so the C model file repeats none of it by hand. For a port
``Pa`` (a vector of 5) the header defines ``VR_Pa`` (its first value reference) and
``N_Pa`` (5); a component's ``native_constants`` (name -> number) become ``#define``s;
the start values sit in tables indexed by value reference, which the shared
plumbing copies into the instance at instantiation.

It also defines the parameter checks, generated from each port's ``valid`` range and
``choices`` with the Python messages word for word (``components.contract.Port.problem``):
``ports_check(m)`` (the declared ranges alone) and ``parameters_check(m)`` (those, then the
model file's own ``model_check`` only when they hold), which the FMI plumbing calls.
"""

from __future__ import annotations

from components.contract import Component, Kind, Port, Range, Type

_KIND = {Kind.INPUT: 0, Kind.OUTPUT: 1, Kind.PARAMETER: 2}
_TYPE = {Type.REAL: 0, Type.INTEGER: 1, Type.BOOLEAN: 2, Type.STRING: 3}


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _c_text(text: str) -> str:
    """A C string literal of ``text`` that printf prints as ``text``."""
    return _c_string(text.replace("%", "%%"))


def _bound_expr(component: type[Component], b, integer: bool) -> str:
    """The C value of a bound: a literal, or the named parameter's value."""
    if isinstance(b, str):
        other = component.port(b)
        if other.kind is not Kind.PARAMETER or other.is_vector or other.type is not Type.REAL:
            raise ValueError(f"{component.__name__}: a range bound {b!r} must name a scalar "
                             "Real parameter")
        return f"m->r[VR_{b}]"
    return str(int(b)) if integer else repr(float(b))


def _range_check(component: type[Component], port: Port, rng: Range) -> list[str]:
    """C statements that report ``port`` out of ``rng`` (one m->error, n += 1)."""
    integer = port.type is Type.INTEGER
    arr, ctype = ("m->i", "int") if integer else ("m->r", "double")
    conds = []
    for bound in (rng.lower(), rng.upper()):
        if bound is not None:
            conds.append(f"v {bound[0]} {_bound_expr(component, bound[1], integer)}")
    if rng.finite and not integer:
        conds.append("isfinite(v)")
    if rng.odd:
        conds.append("v % 2 != 0")
    names = []  # the name bounds the message shows, in order
    allowed = rng.text(port, lambda b: names.append(b) or "\0")
    parts = allowed.split("\0")
    fmt = "%s".join(p.replace("%", "%%") for p in parts)
    lines = [f"    {{   /* {port.name}: {rng.text(port).replace('*/', '* /')} */",
             "        int ok = 1" + (", any = 0;" if rng.nonzero else ";"),
             f"        for (int k = 0; k < N_{port.name}; k++) {{",
             f"            {ctype} v = {arr}[VR_{port.name} + k];",
             f"            ok &= {' && '.join(conds) or '1'};",
             *(["            any |= v != 0;"] if rng.nonzero else []),
             "        }",
             *(["        ok &= any;"] if rng.nonzero else [])]
    lines += ["        if (!ok) {",
              f"            char value[N_{port.name} * (PY_REPR_LEN + 2) + 4];"]
    if port.is_vector:
        lines.append(f"            py_list({arr} + VR_{port.name}, N_{port.name}, value, "
                     "sizeof value);")
    elif integer:
        lines.append(f'            snprintf(value, sizeof value, "%d", {arr}[VR_{port.name}]);')
    else:
        lines.append(f"            py_repr({arr}[VR_{port.name}], value);")
    args = ["value"]
    for k, b in enumerate(names):
        lines.append(f"            char b{k}[PY_REPR_LEN];")
        args.append(f"py_repr(m->r[VR_{b}], b{k})")
    text = _c_string(f"{port.name} = %s is out of range: allowed {fmt}")
    lines += [f"            m->error(m, {text}, {', '.join(args)});",
              "            n++;",
              "        }",
              "    }"]
    return lines


def _choices_check(port: Port) -> list[str]:
    """C statements that report a string parameter outside its choices."""
    ok = " || ".join(f"strcmp(s, {_c_string(c)}) == 0" for c in port.choices)
    text = _c_text(f"{port.name} = ") + ' "%s" ' + \
        _c_text(f" must be one of {list(port.choices)}")
    return [f"    {{   /* {port.name}: one of {', '.join(port.choices)} */",
            f"        const char *s = m->s[VR_{port.name}];",
            f"        if (!s || !({ok})) {{",
            "            char rep[256];",
            f"            m->error(m, {text}, s ? py_str_repr(s, rep, sizeof rep) : \"None\");",
            "            n++;",
            "        }",
            "    }"]


def checks(component: type[Component]) -> list[str]:
    """The C ``ports_check`` and ``parameters_check`` of ``component`` (see the module)."""
    body = []
    for port in component.ports_of(Kind.PARAMETER):
        if port.choices:
            body += _choices_check(port)
        if port.valid is not None:
            if port.type not in (Type.REAL, Type.INTEGER) or \
                    (port.valid.odd and port.type is not Type.INTEGER):
                raise ValueError(f"{component.__name__}.{port.name}: a range needs a Real or "
                                 "Integer parameter (odd: Integer)")
            body += _range_check(component, port, port.valid)
    return [
        "/* The declared ranges and choices of the parameters (components.contract.Range),",
        " * worded as the Python check: one m->error per problem; returns their number. */",
        "static inline int ports_check(ModelInstance *m) {",
        "    int n = 0;",
        *body,
        "    (void)m;",
        "    return n;",
        "}",
        "",
        "/* What the plumbing calls: the declared ranges, then (only when they hold) the",
        " * model file's own model_check. */",
        "static inline int parameters_check(ModelInstance *m) {",
        "    int n = ports_check(m);",
        "    return n ? n : model_check(m);",
        "}",
    ]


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
        '#include "model.h"',
        '#include "py_check.h"',
        "",
        *checks(component),
        "",
        f"#endif  /* {guard} */",
        "",
    ]
    return "\n".join(lines)
