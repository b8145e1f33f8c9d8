"""``znn-cosim paper``: every run of Wang et al. (2023) through the co-simulation, then
Tables 2-3 beside the published values, Figs. 8-13, the claims and REPORT.md.

    from orchestrator.studies.paper import reproduce
    reproduce(Path("logs/paper"), quick=True, inprocess=True)

Modules: ``cases`` (the runs, the published numbers), ``tables``, ``figures``, ``claims``,
``evidence`` (why numbers differ), ``report``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

from orchestrator.studies.sweep import DEFAULT_WORKERS, table, write_table
from orchestrator.studies.sweep.cases import (
    build_fmus_once,
    case_pool,
    check_workers,
    gather,
    submit_cases,
)


def reproduce(out: Path, quick: bool = False, inprocess: bool = False,
              workers: int = DEFAULT_WORKERS, progress: bool = True,
              command: str = "znn-cosim paper") -> dict:
    """Run everything, write every file into ``out``; returns {"failed": [...], "wall_time_s"}.

    The runs the figures draw go first; then one worker draws the figures while the others
    run the rest, so none waits at the end (and this process never imports matplotlib)."""
    from orchestrator.studies.paper.cases import all_cases
    from orchestrator.studies.paper.claims import claims_json, evaluate_claims
    from orchestrator.studies.paper.figures import write_figures
    from orchestrator.studies.paper.report import ReportProvenance, write_report
    from orchestrator.studies.paper.tables import by_name, write_tables

    wall = time.perf_counter()
    cases = all_cases(quick, inprocess)
    check_workers(workers, "workers")
    build_fmus_once(cases)
    drawn = [c for c in cases if c.series]
    pool = case_pool(workers, len(cases))
    try:
        head = gather(submit_cases(drawn, pool), progress)
        out.mkdir(parents=True, exist_ok=True)
        # one worker draws them all (each worker that draws imports matplotlib, 0.9 s)
        drawing = pool.submit(write_figures, by_name(head), out)
        rest = submit_cases([c for c in cases if not c.series], pool)
        figures = drawing.result()
        by_case = {r.case.name: r for r in head + gather(rest, progress)}
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    results = [by_case[c.name] for c in cases]
    write_table(table(results), out, "runs")
    runs = by_name(results)
    texts = write_tables(runs, out)
    claims = evaluate_claims(runs)
    (out / "claims.json").write_text(json.dumps(claims_json(claims), indent=1) + "\n")
    failed = [r.case.name for r in results if not r.ok]
    info = ReportProvenance(command, fmus=not inprocess, quick=quick, workers=workers,
                   wall_time_s=time.perf_counter() - wall, n_runs=len(results),
                   n_failed=len(failed))
    write_report(out, info, runs, texts, claims, figures)
    return {"failed": failed, "wall_time_s": info.wall_time_s,
            "messages": {r.case.name: r.message for r in results if not r.ok}}


def cmd_paper(args) -> int:
    from orchestrator.run.runner import LOG_DIR, check_out_folder
    from orchestrator.studies.sweep.cases import check_workers

    out = Path(args.out) if args.out else (
        LOG_DIR / f"paper-{datetime.now(UTC).strftime('%Y%m%d-%H%M%S')}")
    command = " ".join(["znn-cosim paper", *(["--out", args.out] if args.out else []),
                        *(["--quick"] if args.quick else []),
                        *(["--inprocess"] if args.inprocess else [])])
    check_workers(args.workers)
    check_out_folder(out)  # before any run
    done = reproduce(out, args.quick, args.inprocess, args.workers, not args.quiet, command)
    print(f"wrote {out}/REPORT.md ({done['wall_time_s']:.1f} s)")
    for name in done["failed"]:
        print(f"  failed: {name}: {done['messages'][name].splitlines()[0]}", file=sys.stderr)
    return 1 if done["failed"] else 0


def add_command(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("paper", help="reproduce the paper's Tables 2-3 and Figs. 8-13",
                       description="Run every case of the paper through the co-simulation "
                                   "(circle: LAF/PSAF x gamma 1, 3, 5, 10 and two noises; "
                                   "clover; the h = 0.5 ms check; the fixed-J ablation) and "
                                   "write the tables, figures and REPORT.md.")
    p.add_argument("--out", metavar="DIR", help="output folder (default: logs/paper-<time>)")
    p.add_argument("--quick", action="store_true",
                   help="stop every run at 1 s (a smoke test, not the paper's numbers)")
    p.add_argument("--inprocess", action="store_true",
                   help="step our models in-process instead of through their FMUs")
    p.add_argument("--workers", type=int, default=DEFAULT_WORKERS, metavar="N",
                   help=f"worker processes (default: {DEFAULT_WORKERS})")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_paper)
