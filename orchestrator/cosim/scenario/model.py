"""The checked scenario as data: its components, connections, time grid and options."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from components import REGISTRY
from orchestrator.cosim.master import Connection
from orchestrator.cosim.model_info import ModelInfo

PROJECT_ROOT = Path(__file__).resolve().parents[3]
SCENARIO_DIR = PROJECT_ROOT / "scenarios"
FMU_DIR = PROJECT_ROOT / "fmus"
DEFAULT_SCENARIO = SCENARIO_DIR / "paper_circle.toml"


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


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax (numbers, booleans, arrays, quoted strings), else str."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def our_fmu(spec: Any, base: Path) -> Path | None:
    """The FMU path of a component table if it names one of our models under fmus/."""
    if not isinstance(spec, dict) or "component" in spec or not isinstance(spec.get("fmu"), str):
        return None
    fmu = (base / spec["fmu"]).resolve()
    return fmu if fmu.parent == FMU_DIR.resolve() and fmu.stem in REGISTRY else None
