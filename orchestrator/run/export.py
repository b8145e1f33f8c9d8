"""``znn-cosim export``: a scenario as an SSP 1.0 archive any SSP tool can run.

The parameter values written are the session's: the scenario's, with the controller's J(0)
calibrated on the plant exactly as a run does it (an SSP tool does no calibration).
"""

from __future__ import annotations

import argparse
import os
import stat
import sys
import tempfile
from pathlib import Path

from orchestrator.cosim.scenario import Scenario, ScenarioError, load_scenario, parse_overrides
from orchestrator.cosim.scenario.ssp import fmi3_notes, write_ssp
from orchestrator.run.session import Simulation


def check_target(out: Path) -> None:
    """Refuse (ScenarioError) an archive target that is not a regular file or a new name:
    a folder, a device such as /dev/null, a FIFO, or a path under a file."""
    try:
        st = os.stat(out)
    except FileNotFoundError:
        parent = out.parent
        if parent.exists() and not parent.is_dir():
            raise ScenarioError([f"{parent} is not a folder"], "-o") from None
        return
    except OSError as exc:
        raise ScenarioError([f"{out}: {exc.strerror}"], "-o") from exc
    if stat.S_ISDIR(st.st_mode):
        raise ScenarioError([f"{out} is a folder: give the archive's file name "
                             "(NAME.ssp)"], "-o")
    if not stat.S_ISREG(st.st_mode):
        raise ScenarioError([f"{out} is not a regular file: the archive is written "
                             "only to a new or regular file"], "-o")


def export_ssp(scenario: Scenario, out: Path) -> Path:
    """Calibrate as the session does, then write ``out`` (.ssp); returns its path. The
    archive is written beside ``out`` under a temporary name and renamed into place, so a
    failure leaves ``out`` as it was."""
    out = Path(out)
    check_target(out)
    with Simulation(scenario) as sim:
        parameters = {name: dict(p) for name, p in sim.parameters.items()}
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        write_ssp(scenario, parameters, tmp)
        umask = os.umask(0)
        os.umask(umask)
        # mkstemp makes 0600; write_ssp recreates the file today, but were it to write in
        # place the archive would be private
        os.chmod(tmp, 0o666 & ~umask)
        check_target(out)  # again: it may have changed while the archive was written
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return out


def cmd_export(args) -> int:
    scenario = load_scenario(args.scenario, parse_overrides(args.set), args.stop_time)
    out = Path(args.out) if args.out else Path(f"{Path(scenario.path).stem}.ssp")
    check_target(out)  # before the calibration runs
    print(export_ssp(scenario, out))
    for note in fmi3_notes(scenario):
        print(f"note: {note}", file=sys.stderr)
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
