"""The metrics functions a sweep spec may name (``metrics = "compare"``): a registry of our
own, so a spec never imports anything by name. Each takes the full results of a run
(``{"time": (n,) s, "plant.Pa": (n, 5), ...}``) and returns extra summary fields."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

Metrics = Callable[[dict[str, np.ndarray]], dict[str, Any]]


# the studies import the sweep package: import them only when a run asks for their metrics
def _compare(results: dict[str, np.ndarray]) -> dict[str, Any]:
    """The comparison's figures (RMSE in mm and rad, lost-track flags)."""
    from orchestrator.studies.compare.runs import metrics

    return metrics(results)


def _paper_transient(results: dict[str, np.ndarray]) -> dict[str, Any]:
    """The paper's transient figures (settling times in s)."""
    from orchestrator.studies.paper.cases import transient_metrics

    return transient_metrics(results)


REGISTRY: dict[str, Metrics] = {"compare": _compare, "paper_transient": _paper_transient}


class UnknownMetrics(KeyError):
    """A metrics name that is not in :data:`REGISTRY`."""

    def __str__(self) -> str:
        return (f"metrics = {self.args[0]!r}: unknown (known: "
                f"{', '.join(sorted(REGISTRY))})")


def get(name: str) -> Metrics:
    """The registered metrics function called ``name``; UnknownMetrics if there is none."""
    if not isinstance(name, str) or name not in REGISTRY:
        raise UnknownMetrics(name)
    return REGISTRY[name]
