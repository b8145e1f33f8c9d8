"""``znn-cosim export``: a scenario as an SSP 1.0 archive any SSP tool can run.

The parameter values written are the session's: the scenario's, with the controller's J(0)
calibrated on the plant exactly as a run does it (an SSP tool does no calibration).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from orchestrator.cosim.scenario import Scenario, load_scenario, parse_overrides
from orchestrator.cosim.scenario.ssp import write_ssp
from orchestrator.run.session import Simulation


def export_ssp(scenario: Scenario, out: Path) -> Path:
    """Calibrate as the session does, then write ``out`` (.ssp); returns its path."""
    with Simulation(scenario) as sim:
        parameters = {name: dict(p) for name, p in sim.parameters.items()}
    return write_ssp(scenario, parameters, Path(out))


def cmd_export(args) -> int:
    scenario = load_scenario(args.scenario, parse_overrides(args.set), args.stop_time)
    out = Path(args.out) if args.out else Path(f"{Path(scenario.path).stem}.ssp")
    print(export_ssp(scenario, out))
    return 0


def add_command(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="write a scenario as an SSP 1.0 archive (.ssp)",
                       description="Write SCENARIO as an SSP 1.0 archive: its FMUs under "
                                   "resources/, SystemStructure.ssd (components, connectors "
                                   "with units, connections) and one .ssv of parameter "
                                   "values per component, J0 calibrated as a run does it. "
                                   "Delayed connections are refused (SSP has none).")
    p.add_argument("scenario", help="scenario file or bundled name")
    p.add_argument("-o", "--out", metavar="NAME.ssp",
                   help="archive to write (default: <scenario>.ssp here)")
    p.add_argument("--set", action="append", metavar="COMP.PARAM=VALUE",
                   help="override a parameter (TOML value syntax; repeatable)")
    p.add_argument("--stop-time", type=float, metavar="T", help="stop time (s)")
    p.set_defaults(func=cmd_export)
