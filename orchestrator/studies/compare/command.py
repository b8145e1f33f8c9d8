"""``znn-cosim compare``: run the grid, write the table, plot and README."""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import Executor
from pathlib import Path

from orchestrator.studies.compare import damping
from orchestrator.studies.compare.causal import (
    filter_markdown,
    foreign_markdown,
    lag_markdown,
    study_rows,
)
from orchestrator.studies.compare.foreign import foreign_rows
from orchestrator.studies.compare.grid import LOST_MM, QUICK_STOP_S, make_cases, write_scenarios
from orchestrator.studies.compare.plot import plot
from orchestrator.studies.compare.readme import readme
from orchestrator.studies.compare.table import markdown_table, rows_of
from orchestrator.studies.sweep import DEFAULT_WORKERS, run_cases, write_table


def compare(out: Path, quick: bool = False, workers: int = DEFAULT_WORKERS,
            inprocess: bool = False, executor: Executor | None = None,
            progress: bool = False, command: str = "znn-cosim compare",
            only: str | None = None) -> list[dict]:
    """Run the grid into ``out``; returns the table rows (as in compare.json).
    ``only = "damping"`` runs the damping study alone (damping.* only; returns [])."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    wall = time.perf_counter()
    cases = [] if only == "damping" else make_cases(out, quick, inprocess)
    if damping.available():
        cases += damping.make_cases(write_scenarios(out / "scenarios", quick)[0], quick, inprocess,
                                    QUICK_STOP_S if quick else None)
    elif only == "damping":
        raise ValueError("the damping study needs MuJoCo: pip install '.[mujoco]'")
    results = run_cases(cases, executor=executor, workers=workers, progress=progress)
    damp = damping.rows(results)
    if damp:
        damping.write(damp, out, QUICK_STOP_S if quick else 20.0)
    if only == "damping":
        return []
    results = [r for r in results if r.case.swept.get("study") != "damping"]
    rows = rows_of([r for r in results if "study" not in r.case.swept], out)
    write_table(rows, out, "compare")
    lag, filt = study_rows(results, "lag"), study_rows(results, "filter")
    foreign = foreign_rows(LOST_MM, QUICK_STOP_S if quick else None)
    for stem, title, data, md in (
            ("lag_sweep", "Causal ZNN PSAF, circle: bellow lag sweep", lag, lag_markdown),
            ("filter", "Causal ZNN PSAF, circle: Pa noise with and without the low-pass",
             filt, filter_markdown),
            ("ecospy", "Our FMUs under ecospy (no feedthrough ordering)", foreign,
             foreign_markdown)):
        if data:
            write_table(data, out, stem)
            (out / f"{stem}.md").write_text(f"# {title}\n\n{md(data)}")
    (out / "compare.md").write_text(
        f"# Controllers x plants ({'quick, ' if quick else ''}gamma = 5)\n\n"
        "Errors against the true pose FK(q). See README.md for the setup and the status "
        "rule.\n\n" + markdown_table(rows))
    plot(rows, out / "compare.png")
    wall = time.perf_counter() - wall
    (out / "README.md").write_text(readme(rows, wall_s=wall, workers=workers, quick=quick,
                                          inprocess=inprocess, command=command, lag=lag,
                                          filt=filt, foreign=foreign, damping_rows=damp))
    meta = {"wall_time_s": wall, "workers": workers, "quick": quick, "inprocess": inprocess,
            "runs": len(rows), "study_runs": len(lag) + len(filt) + len(damp),
            "ecospy_runs": len(foreign), "command": command}
    (out / "compare_meta.json").write_text(json.dumps(meta, indent=1) + "\n")
    return rows


def cmd_compare(args) -> int:
    from orchestrator.run.runner import LOG_DIR, check_out_folder
    from orchestrator.studies.sweep.cases import check_workers

    check_workers(args.workers)
    out = Path(args.out) if args.out else LOG_DIR / "compare"
    command = "znn-cosim compare" + (f" --out {args.out}" if args.out else "") \
        + (" --quick" if args.quick else "") + (" --inprocess" if args.inprocess else "") \
        + (f" --workers {args.workers}" if args.workers != DEFAULT_WORKERS else "")
    check_out_folder(out)  # before any run
    rows = compare(out, args.quick, args.workers, args.inprocess, progress=not args.quiet,
                   command=command, only=args.only)
    if args.only == "damping":
        print(f"wrote {out}/damping.md, damping.csv, damping.json, damping.png")
        return 0
    counts = {s: sum(r["status"] == s for r in rows) for s in ("tracks", "diverged", "failed")}
    print(f"{len(rows)} grid runs: {counts['tracks']} track, {counts['diverged']} diverged, "
          f"{counts['failed']} failed; wrote {out}/README.md, compare.md, compare.csv, "
          "compare.json, compare.png")
    return 0


def add_command(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", help="controllers x plants on the circle and clover",
                       description="Run ZNN PSAF/LAF (paper and causal formulations), "
                                   "Broyden (dq from the command and measured) and the "
                                   "model-based controller on the ideal, lagged, noisy and "
                                   "lagged-and-noisy plants, circle and clover, with and "
                                   "without the sinusoidal disturbance; then the causal "
                                   "ZNN's lag sweep and Pa-noise filter study, and (when "
                                   "ecospy is installed) both ZNN formulations under ecospy, "
                                   "and (when MuJoCo is installed) the damping and pose-noise "
                                   "study on the MuJoCo arm; "
                                   "write tables (Markdown, CSV, JSON), a plot and README.md.")
    p.add_argument("--out", metavar="DIR", help="output folder (default: logs/compare)")
    p.add_argument("--quick", action="store_true",
                   help=f"{QUICK_STOP_S:g} s per run instead of 20 s (a smoke test)")
    p.add_argument("--workers", type=int, default=DEFAULT_WORKERS, metavar="N",
                   help=f"worker processes (default: {DEFAULT_WORKERS})")
    p.add_argument("--inprocess", action="store_true",
                   help="step our models in-process instead of through their FMUs")
    p.add_argument("--only", choices=("damping",),
                   help="run one study alone: damping (the MuJoCo arm's damping ratio x pose "
                        "noise; needs MuJoCo)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_compare)
