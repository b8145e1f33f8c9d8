"""Sweep spec files (TOML): the scenario, the overrides, the axes and the named cases,
expanded into :class:`~orchestrator.studies.sweep.cases.Case` objects."""

from __future__ import annotations

import itertools
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.cosim.scenario import ScenarioError
from orchestrator.cosim.scenario.model import TOO_DEEP
from orchestrator.studies.sweep.cases import Case

_SPEC_KEYS = {"scenario", "stop_time", "step", "inprocess", "series", "every", "run_folders",
              "metrics", "set", "axes", "cases"}
_CASE_KEYS = {"name", "scenario", "stop_time", "step", "set"}




# --- the spec -------------------------------------------------------------------------------
@dataclass
class SweepSpec:
    scenario: str
    axes: dict[str, list[Any]] = field(default_factory=dict)
    cases: list[dict[str, Any]] = field(default_factory=list)
    overrides: dict[str, Any] = field(default_factory=dict)
    stop_time: float | None = None
    step: float | None = None
    inprocess: bool = False
    series: tuple[str, ...] = ()
    every: int = 10
    run_folders: bool = False
    metrics: str | None = None

    def count(self) -> int:
        """The number of runs :meth:`expand` gives, without building them."""
        n = max(1, len(self.cases))
        for values in self.axes.values():
            n *= len(values)
        return n

    def check_size(self, limit: int) -> None:
        """Refuse (ScenarioError, with the count) a sweep of more than ``limit`` runs."""
        n = self.count()
        if n > limit:
            raise ScenarioError([f"{n} runs is more than the {limit} a sweep may have "
                                 f"(--max-cases N raises the limit)"], "sweep")

    def expand(self, out: Path | None = None) -> list[Case]:
        """Every run: each named case (or the spec itself) crossed with every axis point."""
        named = self.cases or [{"name": ""}]
        keys = list(self.axes)
        result = []
        for base in named:
            for values in itertools.product(*(self.axes[k] for k in keys)):
                swept = dict(zip(keys, values, strict=True))
                name = _case_name(base.get("name", ""), swept)
                folder = str(out / "runs" / _safe(name)) if self.run_folders and out else None
                result.append(Case(
                    name=name, scenario=str(base.get("scenario", self.scenario)),
                    overrides={**self.overrides, **base.get("set", {}), **swept}, swept=swept,
                    stop_time=base.get("stop_time", self.stop_time),
                    step=base.get("step", self.step), inprocess=self.inprocess,
                    series=self.series, every=self.every, metrics=self.metrics,
                    folder=folder))
        return result


def _case_name(prefix: str, swept: dict[str, Any]) -> str:
    parts = [prefix] if prefix else []
    parts += [f"{k}={v}" for k, v in swept.items()]
    return ",".join(parts) or "run"


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_.=" else "_" for c in name)


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a sweep spec; every problem is reported at once (ScenarioError)."""
    from orchestrator.cosim.scenario.load import read_text

    path = Path(path)
    if not path.exists():
        raise ScenarioError(["sweep spec not found"], str(path))
    try:
        doc = tomllib.loads(read_text(path, "sweep spec"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"cannot read sweep spec: {exc}"], str(path)) from exc
    except RecursionError:
        raise ScenarioError([f"cannot read sweep spec: {TOO_DEEP}"], str(path)) from None
    problems = [f"unknown key {k!r} (known: {', '.join(sorted(_SPEC_KEYS))})"
                for k in doc if k not in _SPEC_KEYS]
    if not isinstance(doc.get("scenario"), str):
        problems.append('missing scenario = "name or path"')
    axes = doc.get("axes", {})
    for key, values in axes.items():
        if not isinstance(values, list) or not values:
            problems.append(f"[axes] {key!r}: expected a non-empty list of values")
    if "metrics" in doc:  # a registered name: a spec imports nothing by name
        from orchestrator.studies.sweep import metrics

        try:
            metrics.get(doc["metrics"])
        except KeyError as exc:
            problems.append(str(exc))
    for i, case in enumerate(doc.get("cases", [])):
        problems += [f"[[cases]] #{i + 1}: unknown key {k!r}" for k in case if k not in _CASE_KEYS]
    if problems:
        raise ScenarioError(problems, str(path))
    scenario = doc["scenario"]
    if (path.parent / scenario).exists():  # relative to the spec, else a bundled name
        scenario = str((path.parent / scenario).resolve())
    return SweepSpec(scenario=scenario, axes=axes, cases=list(doc.get("cases", [])),
                     overrides=dict(doc.get("set", {})), stop_time=doc.get("stop_time"),
                     step=doc.get("step"), inprocess=bool(doc.get("inprocess", False)),
                     series=tuple(doc.get("series", ())), every=int(doc.get("every", 10)),
                     run_folders=bool(doc.get("run_folders", False)),
                     metrics=doc.get("metrics"))


# --- one run (in a worker) ------------------------------------------------------------------
