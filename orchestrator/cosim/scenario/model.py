"""The checked scenario as data: its components, connections, time grid and options."""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from components import REGISTRY
from orchestrator.cosim.model_info import ModelInfo
from orchestrator.cosim.plan import Connection

PROJECT_ROOT = Path(__file__).resolve().parents[3]
_PACKAGE_DIR = Path(__file__).resolve().parents[2]  # orchestrator/


def is_source_checkout(root: Path = PROJECT_ROOT) -> bool:
    """True when running from a writable project folder (a clone, or ``pip install -e``);
    False for an installed package (``root`` is then site-packages) or a read-only clone."""
    return (root / "pyproject.toml").is_file() and os.access(root, os.W_OK)


def user_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/znn-cosim`` (default ``~/.cache/znn-cosim``)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "znn-cosim"


# the bundled scenarios: the project's scenarios/, or the copy installed with the package
# (orchestrator/scenarios, a link to scenarios/ in the source tree)
SCENARIO_DIR = PROJECT_ROOT / "scenarios" if (PROJECT_ROOT / "scenarios").is_dir() \
    else _PACKAGE_DIR / "scenarios"
# our FMUs are built here: the project's fmus/, else a user cache (never site-packages)
FMU_DIR = PROJECT_ROOT / "fmus" if is_source_checkout() else user_cache_dir() / "fmus"
# The causal circle: Tables 2-3 agree with the paper formulation's within 1 % in every cell
# (docs/paper/formulations.md), and any FMI master can run it (no feedthrough via the plant).
DEFAULT_SCENARIO = SCENARIO_DIR / "paper_circle_causal.toml"
# where the bundled scenarios point for our FMUs ("../fmus/<name>.fmu")
_BUNDLED_FMU_REF = SCENARIO_DIR.parent / "fmus"
# the folders of our builds under it: native FMI 2.0, native FMI 3.0, pythonfmu
OUR_FMU_SUBDIRS = ("", "fmi3", "python")


TOO_DEEP = "nested too deeply to read (arrays or inline tables within each other)"


class ScenarioError(ValueError):
    """Every problem of a scenario, one per line."""

    def __init__(self, problems: list[str], source: str = "scenario"):
        self.problems = problems
        if len(problems) == 1:  # one line: the message a user sees first
            super().__init__(f"{source}: {problems[0]}")
        else:
            super().__init__(f"{source}: {len(problems)} problem(s)\n"
                             + "\n".join(f"  - {p}" for p in problems))


@dataclass
class ComponentSpec:
    name: str
    info: ModelInfo
    parameters: dict[str, Any]            # flat variable name -> value
    fmu: Path | None = None               # None: in-process component
    component: str | None = None
    inputs: dict[str, Any] = field(default_factory=dict)  # unconnected input -> start value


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
    tracking: dict[str, str] = field(default_factory=dict)  # role -> "component.port"

    @property
    def n_steps(self) -> int:
        return int(round((self.stop - self.start) / self.step))


def parse_value(text: str) -> Any:
    """A ``--set`` value: TOML syntax (numbers, booleans, arrays, quoted strings), else str."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
    except RecursionError:  # tomllib recurses once per nested array or inline table
        raise ScenarioError([f"value {text[:20]!r}... is nested too deeply"], "--set") from None


def parse_overrides(items: list[str] | None) -> dict[str, Any]:
    """``--set component.parameter=value`` items as the overrides ``load_scenario`` takes."""
    sets = {}
    for item in items or []:
        key, eq, value = item.partition("=")
        if not eq:
            raise ScenarioError([f"--set {item!r}: expected component.parameter=value"], "--set")
        sets[key.strip()] = parse_value(value.strip())
    return sets


def resolve_fmu(base: Path, ref: str) -> Path:
    """The FMU file of ``fmu = ref`` in a scenario in folder ``base``. One of our models
    named where the bundled scenarios point (``../fmus/<name>.fmu``, or ``python/`` or
    ``fmi3/`` under it) is the one in FMU_DIR, which is elsewhere for an installed package."""
    fmu = (base / ref).resolve()
    ref_dir = _BUNDLED_FMU_REF.resolve()
    if fmu.stem in REGISTRY and fmu.parent in [ref_dir / sub for sub in OUR_FMU_SUBDIRS]:
        return FMU_DIR.resolve() / fmu.relative_to(ref_dir)
    return fmu


def our_fmu(spec: Any, base: Path) -> Path | None:
    """The FMU path of a component table if it names one of our models under FMU_DIR
    (native FMI 2.0 where the model has a C file), FMU_DIR/fmi3/ (native FMI 3.0) or
    FMU_DIR/python/ (pythonfmu)."""
    if not isinstance(spec, dict) or "component" in spec or not isinstance(spec.get("fmu"), str):
        return None
    fmu = resolve_fmu(base, spec["fmu"])
    ours = fmu.parent in [(FMU_DIR / sub).resolve() for sub in OUR_FMU_SUBDIRS]
    return fmu if ours and fmu.stem in REGISTRY else None
