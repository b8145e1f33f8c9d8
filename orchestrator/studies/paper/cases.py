"""The runs of the paper (Wang et al. 2023) and the numbers it publishes (docs/design.md §8.1).

Every run goes through the co-simulation (FMUs by default). Runs are described by four
labels — path, activation, gamma, noise — plus a variant: ``main`` (h = 1 ms, as the
scenarios), ``h0.5ms`` (the step-size check), ``fixedJ`` (Eq. 26 off: J stays J(0)) and
``causal`` (the causal formulation: CausalZnnController fed only the sampled Pa and q, the
``*_causal`` scenarios, h = 1 ms).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from orchestrator.run.metrics import transient_figures
from orchestrator.studies.sweep import Case

GAMMAS = (1.0, 3.0, 5.0, 10.0)
ACTIVATIONS = ("laf", "psaf")
NOISES = ("none", "sinusoidal", "abrupt")
TABLE3_GAMMA = 5.0
SCENARIOS = {"circle": "paper_circle", "clover": "paper_clover"}
CAUSAL_SCENARIOS = {"circle": "paper_circle_causal", "clover": "paper_clover_causal"}
AGREE = 0.01                # relative difference within which the two formulations agree
FINE_STEP = 0.5e-3          # s, the step-size check
TRANSIENT_S = 2.0           # s, window excluded by the "after the transient" figures
QUICK_STOP_S = 1.0          # s, stop time of every run with --quick

# Published values, for comparison only (Tables 2 and 3 of the paper).
PAPER_TABLE2 = {
    ("position_rmse_mm", "laf"): (18.4735, 1.1464, 0.7206, 0.3767),
    ("position_rmse_mm", "psaf"): (1.6312, 0.9611, 0.5402, 0.2605),
    ("orientation_rmse_rad", "laf"): (0.0489, 0.0011, 0.0007, 0.0003),
    ("orientation_rmse_rad", "psaf"): (0.0018, 0.0010, 0.0006, 0.0002),
}
PAPER_TABLE3 = {  # no noise, sinusoidal, abrupt at gamma = 5
    ("position_rmse_mm", "laf"): (0.7206, 3.8376, 0.9218),
    ("position_rmse_mm", "psaf"): (0.5402, 1.2127, 0.6194),
    ("orientation_rmse_rad", "laf"): (0.0007, 0.0094, 0.0007),
    ("orientation_rmse_rad", "psaf"): (0.0006, 0.0005, 0.0006),
}

# The paper gives the abrupt noise's height only (0.04); onset, duration and the rows it
# acts on are the Disturbance defaults (10 s, 1 s, position rows), stated in the report.
NOISE_OVERRIDES = {
    "none": {"noise.kind": "none"},
    "sinusoidal": {"noise.kind": "sinusoidal", "noise.amplitude": 0.005},
    "abrupt": {"noise.kind": "abrupt", "noise.amplitude": 0.04},
}
FIGURE_SERIES = ("path.Pd", "plant.Pa", "plant.q", "plant.r0")
METRICS = "paper_transient"  # orchestrator.studies.sweep.metrics.REGISTRY


def case_name(variant: str, path: str, activation: str, gamma: float, noise: str) -> str:
    return f"{variant}-{path}-{activation}-g{gamma:g}-{noise}"


def make_case(variant: str, path: str, activation: str, gamma: float, noise: str,
              quick: bool, inprocess: bool) -> Case:
    overrides = {"controller.activation": activation, "controller.gamma": gamma,
                 **NOISE_OVERRIDES[noise]}
    if variant == "fixedJ":
        overrides["controller.update_jacobian"] = False
    labels = {"variant": variant, "path": path, "activation": activation, "gamma": gamma,
              "noise": noise}
    return Case(name=case_name(variant, path, activation, gamma, noise),
                scenario=(CAUSAL_SCENARIOS if variant == "causal" else SCENARIOS)[path],
                overrides=overrides, swept=labels,
                stop_time=QUICK_STOP_S if quick else None,
                step=FINE_STEP if variant == "h0.5ms" else None, inprocess=inprocess,
                series=FIGURE_SERIES if variant == "main" else (), metrics=METRICS)


def circle_runs() -> list[tuple[str, float, str]]:
    """(activation, gamma, noise) of Tables 2 and 3 (gamma 5 without noise is in both)."""
    runs = [(a, g, "none") for a in ACTIVATIONS for g in GAMMAS]
    runs += [(a, TABLE3_GAMMA, n) for a in ACTIVATIONS for n in NOISES if n != "none"]
    return runs


def all_cases(quick: bool = False, inprocess: bool = False) -> list[Case]:
    """Main runs (Tables 2-3, clover) in both formulations, the h = 0.5 ms check, and the
    fixed-J ablation."""
    cases = []
    for variant in ("main", "causal"):
        cases += [make_case(variant, "circle", a, g, n, quick, inprocess)
                  for a, g, n in circle_runs()]
        cases += [make_case(variant, "clover", a, TABLE3_GAMMA, "none", quick, inprocess)
                  for a in ACTIVATIONS]
    cases += [make_case("h0.5ms", "circle", a, g, n, quick, inprocess)
              for a, g, n in circle_runs()]
    cases += [make_case("fixedJ", "circle", a, g, "none", quick, inprocess)
              for a in ACTIVATIONS for g in GAMMAS]
    return cases


def transient_metrics(results: dict[str, np.ndarray]) -> dict[str, Any]:
    """:func:`orchestrator.run.metrics.transient_figures` after TRANSIENT_S;
    ``position_component_max_mm`` is what the paper's Figs. 8d and 9d plot."""
    return transient_figures(results, TRANSIENT_S)
