"""Port references, parsed and resolved in one place.

A reference names a component and either a whole port or one element of a vector port:
``plant.Pa`` (all of ``Pa[1]``..``Pa[5]``) or ``plant.Pa[3]`` (1-based, as FMI names it).
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

_INDEXED = re.compile(r"^(?P<port>.+)\[(?P<i>\d+)\]$")


@dataclass(frozen=True)
class PortRef:
    """``component.name``; ``name`` is a port (``Pa``) or one flat element (``Pa[3]``)."""

    component: str
    name: str

    def __str__(self) -> str:
        return f"{self.component}.{self.name}"


def parse_port_ref(ref: str) -> PortRef | None:
    """``"plant.Pa[3]"`` -> PortRef("plant", "Pa[3]"); None unless of the form comp.port."""
    comp, dot, name = ref.partition(".")
    return PortRef(comp, name) if dot and comp and name else None


def split_index(flat_name: str) -> tuple[str, int]:
    """``Pa[3]`` -> (``Pa``, 2): the port and the 0-based index; a scalar -> (name, 0)."""
    m = _INDEXED.match(flat_name)
    return (m["port"], int(m["i"]) - 1) if m else (flat_name, 0)


def flat_names(variables: Mapping[str, Any], name: str) -> list[str]:
    """The flat variables ``name`` denotes: itself if it is one (a scalar port or one
    element, ``Pa[3]``), else the elements of the port ``Pa`` in index order; [] if none.
    ``variables``: flat name -> an object with ``port`` and ``index``."""
    if name in variables:
        return [name]
    names = [n for n, v in variables.items() if v.port == name]
    return sorted(names, key=lambda n: variables[n].index)
