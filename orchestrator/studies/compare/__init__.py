"""Controllers x plants through the co-simulation: ``znn-cosim compare``.

Every run is the paper's circle or clover scenario, parsed, with plant and/or controller
swapped in the data (``swaps.swap_components``: the fixed ports make plant and
controller exchangeable), plus ``--set`` overrides for the plant model, the controller
variant and the disturbance. The grid:

- controllers: ZNN PSAF, ZNN LAF (ZnnController), causal ZNN PSAF, LAF
  (CausalZnnController, filter off), Broyden (BroydenController defaults,
  ``dq_source = command``), Broyden with ``dq_source = measured``, model-based
  (ModelBasedController);
- plants: ideal (CabinRobot), a 20 ms bellow lag (PneumaticCabinRobot ``tau = 0.02``),
  Pa sensor noise (PneumaticCabinRobot ``sigma_Pa = 1e-4`` m / rad, no lag), both; the
  MuJoCo arm (MujocoCabinRobot) lightly and heavily damped (every controller but the paper
  ZNN, which needs a ``Pa_dot`` it does not have: ``grid_keys``);
- paths: circle, clover; gamma = 5 (the scenarios' value); disturbance: none or sinusoidal
  (Disturbance ``kind = sinusoidal`` with its defaults, the paper's 0.005 sin(5 pi t / Td)).

Then the causal ZNN's studies (PSAF, circle): a bellow-lag sweep (``lag_sweep.*``), Pa noise
with and without its low-pass over a few seeds (``filter.*``), and, when ecospy is
installed, both ZNN formulations under ecospy (``ecospy.*``, ``foreign``); and, when
MuJoCo is installed, the damping and pose-noise study (``damping.*``, ``damping``: the
MuJoCo arm's least-damped mode at damping ratios 0.05-0.8 x pose noise 0-0.3 mm for the
causal ZNN and KalmanZnnController, the paper formulation beside them on the kinematic
plant; ``--only damping`` runs it alone).

Output (``--out DIR``): ``compare.md`` / ``compare.csv`` / ``compare.json`` (one row per
run, failures and divergences included), ``compare.png`` (position RMSE, grouped bars,
log scale), ``README.md`` (a discussion generated from the numbers) and ``scenarios/`` (the
swapped scenario files that ran). The runs go through :func:`orchestrator.studies.sweep.run_cases`
on any ``concurrent.futures.Executor`` (default: a pool of ``--workers`` processes).

Errors are measured against the **true** pose FK(q) of the plant's bellow lengths: with
sensor noise the plant's ``Pa`` output is the noisy measurement (the RMSE against it is in
``position_rmse_measured_mm``).

Modules by job: ``grid`` (the cases), ``causal`` (the causal ZNN's studies and findings),
``foreign`` (ecospy), ``swaps`` (plant/controller swapped in a
scenario), ``runs`` (per-run figures, in the worker), ``table``, ``plot``, ``findings`` and
``readme`` (the discussion), ``command`` (the CLI).
"""

from __future__ import annotations

from orchestrator.studies.compare import damping
from orchestrator.studies.compare.command import add_command, cmd_compare, compare
from orchestrator.studies.compare.grid import (
    CONTROLLERS,
    DISTURBANCES,
    LOST_MM,
    PATHS,
    PLANTS,
    QUICK_STOP_S,
    SIGMA_PA,
    TAU_S,
    grid_keys,
    make_cases,
    unwired_pairs,
    write_scenarios,
)
from orchestrator.studies.compare.readme import readme, verdict_line
from orchestrator.studies.compare.runs import metrics
from orchestrator.studies.compare.swaps import swap_components
from orchestrator.studies.compare.table import COLUMNS, markdown_table, rows_of, status_of

__all__ = ["COLUMNS", "CONTROLLERS", "DISTURBANCES", "LOST_MM", "PATHS", "PLANTS",
           "QUICK_STOP_S", "SIGMA_PA", "TAU_S", "add_command", "cmd_compare", "compare",
           "damping", "grid_keys", "make_cases", "unwired_pairs",
           "markdown_table", "metrics", "readme", "rows_of", "status_of", "swap_components",
           "verdict_line", "write_scenarios"]
