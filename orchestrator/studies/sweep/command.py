"""``znn-cosim sweep``: the command line of a sweep (local worker processes or Dask)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import replace
from datetime import UTC, datetime
from pathlib import Path

from orchestrator.cosim.scenario import ScenarioError
from orchestrator.studies.sweep.cases import (
    DEFAULT_WORKERS,
    MAX_CASES,
    Case,
    CaseResult,
    build_fmus_once,
    bundle_cases,
    check_cases,
    check_workers,
    run_cases,
    table,
    write_series,
    write_table,
)
from orchestrator.studies.sweep.spec import load_spec


def cmd_sweep(args) -> int:
    from orchestrator.run.runner import check_out_folder

    if not args.scheduler:
        check_workers(args.workers)
    if args.max_cases < 1:
        raise ScenarioError([f"--max-cases {args.max_cases}: must be an integer >= 1"],
                            "--max-cases")
    spec = load_spec(args.spec)
    spec.check_size(args.max_cases)  # before a case is built, a folder made or a worker forked
    if args.inprocess:
        spec = replace(spec, inprocess=True)
    out = Path(args.out) if args.out else _default_out(Path(args.spec).stem)
    check_out_folder(out)  # before any run
    cases = spec.expand(out)
    check_cases(cases)  # a misspelled name fails here, before any run
    if args.scheduler:
        results = run_on_dask(cases, args.scheduler, progress=not args.quiet,
                              connect_timeout=args.connect_timeout)
    else:
        results = run_cases(cases, workers=args.workers, progress=not args.quiet)
    rows = table(results)
    written = write_table(rows, out, "sweep")
    if spec.series:
        written.append(write_series(results, out / "series.npz"))
    failed = [r for r in results if not r.ok]
    print(f"{len(results) - len(failed)}/{len(results)} runs ok; wrote "
          + ", ".join(str(p) for p in written))
    for r in failed:
        print(f"  failed: {r.case.name}: {r.message.splitlines()[0]}")
    return 1 if failed else 0


def run_on_dask(cases: Sequence[Case], address: str, progress: bool = True,
                connect_timeout: float = 5.0) -> list[CaseResult]:
    """Run the cases on the Dask distributed cluster whose scheduler is at ``address``
    (``tcp://host:8786``) through its concurrent.futures executor, each case carrying its
    scenario and FMUs. The workers need this package installed (``pip install
    'znn-cosim[dask]'``), not the FMUs or the scenario files. A scheduler that does not
    answer within ``connect_timeout`` (s) is an input error naming the address."""
    try:
        from distributed import Client
    except ImportError as exc:
        raise ScenarioError(["--scheduler needs Dask distributed: pip install "
                             "'znn-cosim[dask]'"], "--scheduler") from exc
    if not connect_timeout > 0:
        raise ScenarioError([f"--connect-timeout {connect_timeout}: must be > 0 s"],
                            "--connect-timeout")
    build_fmus_once(cases)
    try:
        client = Client(address, timeout=connect_timeout)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ScenarioError([f"no Dask scheduler answers at {address} within "
                             f"{connect_timeout:g} s ({type(exc).__name__}: {exc}); raise "
                             "--connect-timeout for a slow network"], "--scheduler") from None
    with client:
        return run_cases(bundle_cases(cases), executor=client.get_executor(), progress=progress)


def _default_out(stem: str) -> Path:
    from orchestrator.run.runner import LOG_DIR

    return LOG_DIR / f"sweep-{stem}-{datetime.now(UTC).strftime('%Y%m%d-%H%M%S')}"


def add_command(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sweep", help="run a parameter sweep in parallel into one table",
                       description="Run every case of a sweep spec (TOML: a scenario, [set], "
                                   "[axes] crossed, optional [[cases]]) in worker processes "
                                   "and write sweep.csv and sweep.json (and series.npz).")
    p.add_argument("spec", help="sweep spec file (TOML)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: logs/sweep-<time>)")
    p.add_argument("--workers", type=int, default=DEFAULT_WORKERS, metavar="N",
                   help=f"worker processes (default: {DEFAULT_WORKERS})")
    p.add_argument("--max-cases", type=int, default=MAX_CASES, metavar="N",
                   help=f"refuse a sweep of more than N runs (default: {MAX_CASES})")
    p.add_argument("--inprocess", action="store_true",
                   help="step our models in-process instead of through their FMUs")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the cases on a Dask distributed cluster (e.g. tcp://host:8786; "
                        "needs pip install 'znn-cosim[dask]'); the FMUs travel with the cases")
    p.add_argument("--connect-timeout", type=float, default=5.0, metavar="S",
                   help="seconds to wait for the --scheduler to answer (default: 5)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)
