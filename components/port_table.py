"""Markdown port tables generated from a component's port declaration.

``port_table_markdown(cls)`` renders one table (name, kind, size, unit, start, description
with the allowed values of a parameter, feedthrough dependencies). Run
``python -m components.port_table`` to rewrite the table between the ``<!-- ports -->``
and ``<!-- /ports -->`` markers of each component README, so the tables never drift from
the code (``tests/unit/test_readmes.py`` checks they are current).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Any

import numpy as np

from components.contract import Component, Kind, Port

START, END = "<!-- ports -->", "<!-- /ports -->"
HERE = Path(__file__).resolve().parent


def _readmes() -> dict[Path, type[Component]]:
    """The README of every registered component: the one in the folder of its module."""
    from components import REGISTRY

    result: dict[Path, type[Component]] = {}
    for cls in REGISTRY.values():
        readme = Path(sys.modules[cls.__module__].__file__).resolve().parent / "README.md"
        if readme in result:
            raise ValueError(f"{cls.__name__} and {result[readme].__name__} share {readme}")
        result[readme] = cls
    return result


def _fmt_number(v: Any) -> str:
    if isinstance(v, bool):
        return str(v).lower()
    if isinstance(v, int | np.integer):
        return str(int(v))
    return f"{float(v):.6g}"


def _start(p: Port) -> str:
    if p.kind is Kind.OUTPUT:
        return ""
    if isinstance(p.start, str):
        return f"`{p.start}`"
    if p.size is None:
        return _fmt_number(p.start)
    values = np.broadcast_to(np.asarray(p.start, dtype=float), (p.size,))
    if np.all(values == values[0]):
        return f"{_fmt_number(values[0])} (all)"
    if p.size > 6:
        return f"{p.size} values"
    return "(" + ", ".join(_fmt_number(v) for v in values) + ")"


def _unit(p: Port) -> str:
    units = p.units()
    if len(set(units)) == 1:
        return units[0]
    if len(units) <= 6:
        return ", ".join(units)
    runs: list[list] = []  # (unit, count) in order: "1 x18, rad/m x12" for a Jacobian
    for u in units:
        if runs and runs[-1][0] == u:
            runs[-1][1] += 1
        else:
            runs.append([u, 1])
    return ", ".join(u if n == 1 else f"{u} x{n}" for u, n in runs)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def port_table_markdown(cls: type[Component]) -> str:
    """The Markdown table of ``cls.ports``, one row per port, in declaration order."""
    rows = ["| name | kind | size | unit | start | description | feedthrough |",
            "|---|---|---|---|---|---|---|"]
    for p in cls.ports:
        size = "1" if p.size is None else str(p.size)
        desc = p.description
        if p.choices:
            desc += "; one of " + ", ".join(f"`{c}`" for c in p.choices)
        if p.valid is not None:
            desc += f"; allowed: `{p.valid.text(p)}`"
        if p.kind is Kind.OUTPUT:
            deps = ", ".join(p.depends_on) if p.depends_on else "none"
        else:
            deps = ""
        cells = [f"`{p.name}`", p.kind.value, size, _unit(p), _start(p), desc, deps]
        rows.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(rows) + "\n"


_BLOCK = re.compile(re.escape(START) + r"\n.*?" + re.escape(END), re.S)


def render(text: str, cls: type[Component]) -> str:
    """``text`` with the block between the markers replaced by the current table."""
    if START not in text or END not in text:
        raise ValueError(f"no {START} ... {END} markers")
    block = f"{START}\n{port_table_markdown(cls)}{END}"
    return _BLOCK.sub(lambda _m: block, text, count=1)


def main(argv: list[str] | None = None) -> int:
    """Rewrite every README's table; with ``--check`` only report the stale ones."""
    argv = sys.argv[1:] if argv is None else argv
    check = "--check" in argv
    stale = []
    for path, cls in _readmes().items():
        old = path.read_text()
        new = render(old, cls)
        if new != old:
            stale.append(path)
            if not check:
                path.write_text(new)
    for path in stale:
        print(("stale: " if check else "updated: ") + str(path.relative_to(HERE.parent)))
    return 1 if (check and stale) else 0


if __name__ == "__main__":
    raise SystemExit(main())
