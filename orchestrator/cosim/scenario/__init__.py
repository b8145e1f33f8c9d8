"""Scenario files (TOML): loading and the checks that run before anything else.

A scenario::

    [simulation]            # s
    start = 0.0
    stop = 20.0
    step = 0.001

    [components.plant]      # an FMU (path relative to this file) ...
    fmu = "../fmus/CabinRobot.fmu"
    [components.plant.parameters]
    q_min = 0.12

    [components.ctrl]       # ... or a built-in component stepped in-process
    component = "ZnnController"

    [connections]           # source output = target input(s); vector ports expand
    "path.Pd" = "ctrl.Pd"
    "plant.Pa" = ["ctrl.Pa", "other.Pa"]
    "ctrl.qdot" = { to = "plant.qdot", delayed = true }

    [logging]
    rerun = true
    mcap = true
    every = 1               # log every Nth tick

    [calibration]           # optional model-free J(0): plant drives, controller receives
    plant = "plant"
    controller = "ctrl"
    delta = 1e-4            # m
    settle = 0.0            # s at rest after each drive (a dynamic plant), 0..10

:func:`load_scenario` gathers every problem (naming component and port) and raises one
:class:`ScenarioError` listing them all.
"""

from orchestrator.cosim.scenario.checks import check_scenario
from orchestrator.cosim.scenario.load import build_fmus, load_scenario
from orchestrator.cosim.scenario.model import (
    DEFAULT_SCENARIO,
    FMU_DIR,
    PROJECT_ROOT,
    SCENARIO_DIR,
    ComponentSpec,
    Scenario,
    ScenarioError,
    parse_overrides,
    parse_value,
)

__all__ = ["DEFAULT_SCENARIO", "FMU_DIR", "PROJECT_ROOT", "SCENARIO_DIR", "ComponentSpec",
           "Scenario", "ScenarioError", "build_fmus", "check_scenario", "load_scenario",
           "parse_overrides", "parse_value"]
