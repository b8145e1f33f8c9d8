"""Parameter sweeps: many runs of a scenario, in parallel worker processes, into one table.

A sweep spec (TOML)::

    scenario = "paper_circle"      # bundled name or path (relative to the spec file)
    stop_time = 2.0                # s, optional: replaces the scenario's stop
    step = 0.001                   # s, optional: replaces the scenario's step
    inprocess = false              # step our models in-process instead of through FMUs
    series = ["plant.Pa", "path.Pd"]   # time series to keep per run (optional)
    every = 10                     # keep every Nth sample of those series
    run_folders = false            # true: each run writes run.rrd/run.mcap under runs/
    metrics = "compare"            # optional: extra summary fields, a name in sweep.metrics

    [set]                          # overrides applied to every run
    "controller.p" = 3

    [axes]                         # Cartesian product of these values
    "controller.gamma" = [1, 3, 5, 10]
    "controller.activation" = ["laf", "psaf"]

    [[cases]]                      # optional named cases, each crossed with the axes
    name = "sinusoidal"
    set = { "noise.kind" = "sinusoidal" }

Each run is independent and deterministic, so the same spec gives the same numbers whatever
the number of workers or the order in which runs finish. A run that fails (a ScenarioError,
a UnitError or any other exception) becomes a row with ``status = "error"`` and its message;
the other runs are unaffected.
"""


from orchestrator.studies.sweep.cases import (
    DEFAULT_WORKERS,
    Bundle,
    Case,
    CaseResult,
    bundle_cases,
    check_cases,
    resolve,
    run_case,
    run_cases,
    table,
    write_series,
    write_table,
)
from orchestrator.studies.sweep.command import add_command, cmd_sweep, run_on_dask
from orchestrator.studies.sweep.spec import SweepSpec, load_spec

__all__ = ["DEFAULT_WORKERS", "Bundle", "Case", "CaseResult", "SweepSpec", "add_command",
           "bundle_cases", "check_cases", "cmd_sweep", "load_spec", "resolve", "run_case",
           "run_cases", "run_on_dask", "table", "write_series", "write_table"]
