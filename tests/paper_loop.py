"""The paper's closed loop wired in code, for tests and benchmarks.

The bundled scenarios wire the same loop as data; a test checks that the two agree::

    path  --Pd, Pd_dot------------------> controller --qdot--> plant
    noise --zeta------------------------> controller
    plant --Pa, Pa_dot, Pa_ddot, q------> controller
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from components import CabinRobot, DesiredPath, Disturbance, ZnnController
from orchestrator.cosim.master import Connection, Master
from orchestrator.cosim.units import InProcessUnit, Unit

PAPER_MODELS = {"path": DesiredPath, "plant": CabinRobot, "noise": Disturbance,
                "controller": ZnnController}
PAPER_WIRING = (
    ("path", "Pd", "controller", "Pd"),
    ("path", "Pd_dot", "controller", "Pd_dot"),
    ("plant", "Pa", "controller", "Pa"),
    ("plant", "Pa_dot", "controller", "Pa_dot"),
    ("plant", "Pa_ddot", "controller", "Pa_ddot"),
    ("plant", "q", "controller", "q"),
    ("noise", "zeta", "controller", "zeta"),
    ("controller", "qdot", "plant", "qdot"),
)
# the causal formulation (CausalZnnController): no Pa_dot/Pa_ddot, so no feedthrough
# through the plant
CAUSAL_WIRING = tuple(w for w in PAPER_WIRING if w[1] not in ("Pa_dot", "Pa_ddot"))


def connect(units: Mapping[str, Unit], wiring=PAPER_WIRING) -> list[Connection]:
    """Port-level wiring expanded element by element (``Pa[1] -> Pa[1]``, ...)."""
    result = []
    for src, out, dst, inp in wiring:
        outs, ins = units[src].port_names(out), units[dst].port_names(inp)
        if len(outs) != len(ins) or not outs:
            raise ValueError(f"cannot wire {src}.{out} ({len(outs)}) -> {dst}.{inp} ({len(ins)})")
        result += [Connection(src, o, dst, i) for o, i in zip(outs, ins, strict=True)]
    return result


def paper_loop(stop: float, step: float = 1e-3, *,
               models: Mapping[str, Any] | None = None,
               params: Mapping[str, Mapping[str, Any]] | None = None,
               make: Callable[[str, Any], Unit] = InProcessUnit,
               wiring=PAPER_WIRING) -> Master:
    """A master over the paper's four components (s); ``models`` replaces some of them,
    ``params`` sets flat parameters per component, ``make`` builds each unit (in-process
    by default; e.g. ``lambda name, cls: FmuUnit(name, fmus[cls])`` for FMUs)."""
    chosen = {**PAPER_MODELS, **(models or {})}
    units = {name: make(name, cls) for name, cls in chosen.items()}
    for name, unit in units.items():
        unit.setup(0.0, dict((params or {}).get(name, {})))
    return Master(list(units.values()), connect(units, wiring), 0.0, stop, step)
