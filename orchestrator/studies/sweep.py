"""Parameter sweeps: many runs of a scenario, in parallel worker processes, into one table.

A sweep spec (TOML)::

    scenario = "paper_circle"      # bundled name or path (relative to the spec file)
    stop_time = 2.0                # s, optional: replaces the scenario's stop
    step = 0.001                   # s, optional: replaces the scenario's step
    inprocess = false              # step our models in-process instead of through FMUs
    series = ["plant.Pa", "path.Pd"]   # time series to keep per run (optional)
    every = 10                     # keep every Nth sample of those series
    run_folders = false            # true: each run writes run.rrd/run.mcap under runs/
    metrics = "pkg.module:function"    # optional: extra summary fields from full results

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

from __future__ import annotations

import argparse
import csv
import importlib
import itertools
import json
import os
import shutil
import time
import tomllib
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.cosim.scenario import ScenarioError, load_scenario
from orchestrator.run.recording import json_safe

DEFAULT_WORKERS = 2  # the target machine has 2 cores (docs/design.md §9)
_SPEC_KEYS = {"scenario", "stop_time", "step", "inprocess", "series", "every", "run_folders",
              "metrics", "set", "axes", "cases"}
_CASE_KEYS = {"name", "scenario", "stop_time", "step", "set"}


@dataclass(frozen=True)
class Case:
    """One run: a scenario with overrides. Picklable, so it can go to a worker process."""

    name: str
    scenario: str
    overrides: dict[str, Any] = field(default_factory=dict)
    swept: dict[str, Any] = field(default_factory=dict)   # the axis values of this run
    stop_time: float | None = None                        # s
    step: float | None = None                             # s
    inprocess: bool = False
    series: tuple[str, ...] = ()
    every: int = 10
    metrics: str | None = None                            # "module:function"
    folder: str | None = None                             # run folder (with sinks) or None
    bundle: Bundle | None = None  # the scenario and its FMUs, for workers on other machines


@dataclass(frozen=True)
class Bundle:
    """A scenario file with the FMUs it names, as bytes: what a worker on another machine
    needs to run it (see :func:`bundle_cases`). ``fmus`` pairs each component's ``fmu =``
    text (relative to the scenario file) with the file's bytes."""

    filename: str
    text: str
    fmus: tuple[tuple[str, bytes], ...]

    def unpack(self) -> Path:
        """Write the bundle into a folder named by its hash (once per worker) and return
        the scenario file's path there; the FMUs sit where its relative paths point."""
        import hashlib
        import tempfile

        h = hashlib.sha256(self.text.encode())
        for rel, data in self.fmus:
            h.update(rel.encode() + hashlib.sha256(data).digest())
        root = Path(tempfile.gettempdir()) / "znn-cosim-bundles" / h.hexdigest()[:16]
        scenario = root / "scenario" / self.filename
        if scenario.exists():
            return scenario
        tmp = root.with_name(f"{root.name}.{os.getpid()}")
        for rel, data in self.fmus:
            target = (tmp / "scenario" / rel).resolve()
            if not target.is_relative_to(tmp.resolve()):
                raise ScenarioError([f"fmu = {rel!r} points outside the scenario's folder: "
                                     "cannot ship it to a worker"], self.filename)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        (tmp / "scenario").mkdir(parents=True, exist_ok=True)
        (tmp / "scenario" / self.filename).write_text(self.text)
        try:
            tmp.rename(root)  # atomic: two processes of one worker may race here
        except OSError:
            shutil.rmtree(tmp, ignore_errors=True)
        return scenario


def bundle_cases(cases: Sequence[Case]) -> list[Case]:
    """Each FMU case with its scenario and FMUs attached (one Bundle per scenario, shared
    by its cases), so that it runs on a machine without this project's fmus/ or scenario
    files. A scenario that does not load is left to the worker to report."""
    bundles: dict[str, Bundle | None] = {}
    for sc_name in sorted({c.scenario for c in cases if not c.inprocess}):
        try:
            sc = load_scenario(sc_name)
        except ScenarioError:
            bundles[sc_name] = None
            continue
        comps = tomllib.loads(sc.text).get("components", {})
        fmus = tuple((spec["fmu"], (sc.path.parent / spec["fmu"]).read_bytes())
                     for spec in comps.values() if isinstance(spec, dict) and "fmu" in spec)
        bundles[sc_name] = Bundle(sc.path.name, sc.text, fmus)
    return [replace(c, bundle=bundles.get(c.scenario)) if not c.inprocess else c
            for c in cases]


@dataclass
class CaseResult:
    """What a worker sends back: the run summary and a few decimated time series."""

    case: Case
    status: str                    # "ok" or "error"
    message: str | None
    summary: dict[str, Any]
    series: dict[str, np.ndarray]
    wall_time_s: float

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def row(self) -> dict[str, Any]:
        """The table row: case, swept values, status, then the scalar summary fields."""
        row: dict[str, Any] = {"case": self.case.name, "scenario": self.case.scenario,
                               **self.case.swept, "status": self.status,
                               "message": self.message}
        for key, value in self.summary.items():
            if key not in row and _is_scalar(value) and key not in ("status", "error"):
                row[key] = value
        return row


def _is_scalar(value) -> bool:
    return value is None or isinstance(value, bool | int | float | str)


# --- the spec -------------------------------------------------------------------------------
@dataclass
class SweepSpec:
    scenario: str
    axes: dict[str, list[Any]] = field(default_factory=dict)
    cases: list[dict[str, Any]] = field(default_factory=list)
    overrides: dict[str, Any] = field(default_factory=dict)
    stop_time: float | None = None
    step: float | None = None
    inprocess: bool = False
    series: tuple[str, ...] = ()
    every: int = 10
    run_folders: bool = False
    metrics: str | None = None

    def expand(self, out: Path | None = None) -> list[Case]:
        """Every run: each named case (or the spec itself) crossed with every axis point."""
        named = self.cases or [{"name": ""}]
        keys = list(self.axes)
        result = []
        for base in named:
            for values in itertools.product(*(self.axes[k] for k in keys)):
                swept = dict(zip(keys, values, strict=True))
                name = _case_name(base.get("name", ""), swept)
                folder = str(out / "runs" / _safe(name)) if self.run_folders and out else None
                result.append(Case(
                    name=name, scenario=str(base.get("scenario", self.scenario)),
                    overrides={**self.overrides, **base.get("set", {}), **swept}, swept=swept,
                    stop_time=base.get("stop_time", self.stop_time),
                    step=base.get("step", self.step), inprocess=self.inprocess,
                    series=self.series, every=self.every, metrics=self.metrics,
                    folder=folder))
        return result


def _case_name(prefix: str, swept: dict[str, Any]) -> str:
    parts = [prefix] if prefix else []
    parts += [f"{k}={v}" for k, v in swept.items()]
    return ",".join(parts) or "run"


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_.=" else "_" for c in name)


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a sweep spec; every problem is reported at once (ScenarioError)."""
    from orchestrator.cosim.scenario.load import read_text

    path = Path(path)
    if not path.exists():
        raise ScenarioError(["sweep spec not found"], str(path))
    try:
        doc = tomllib.loads(read_text(path, "sweep spec"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"cannot read sweep spec: {exc}"], str(path)) from exc
    problems = [f"unknown key {k!r} (known: {', '.join(sorted(_SPEC_KEYS))})"
                for k in doc if k not in _SPEC_KEYS]
    if not isinstance(doc.get("scenario"), str):
        problems.append('missing scenario = "name or path"')
    axes = doc.get("axes", {})
    for key, values in axes.items():
        if not isinstance(values, list) or not values:
            problems.append(f"[axes] {key!r}: expected a non-empty list of values")
    for i, case in enumerate(doc.get("cases", [])):
        problems += [f"[[cases]] #{i + 1}: unknown key {k!r}" for k in case if k not in _CASE_KEYS]
    if problems:
        raise ScenarioError(problems, str(path))
    scenario = doc["scenario"]
    if (path.parent / scenario).exists():  # relative to the spec, else a bundled name
        scenario = str((path.parent / scenario).resolve())
    return SweepSpec(scenario=scenario, axes=axes, cases=list(doc.get("cases", [])),
                     overrides=dict(doc.get("set", {})), stop_time=doc.get("stop_time"),
                     step=doc.get("step"), inprocess=bool(doc.get("inprocess", False)),
                     series=tuple(doc.get("series", ())), every=int(doc.get("every", 10)),
                     run_folders=bool(doc.get("run_folders", False)),
                     metrics=doc.get("metrics"))


# --- one run (in a worker) ------------------------------------------------------------------
def run_case(case: Case) -> CaseResult:
    """Load, run and summarise one case. Never raises: failures come back as a row."""
    from orchestrator.run.runner import execute
    from orchestrator.run.session import Simulation

    wall = time.perf_counter()
    try:
        source = case.bundle.unpack() if case.bundle is not None else case.scenario
        sim = Simulation.load(source, case.overrides, case.stop_time, case.inprocess,
                              step=case.step, keep_results=True)  # metrics, series
    except Exception as exc:  # ScenarioError, UnitError during setup, anything else
        return _failed(case, exc, wall)
    try:
        folder = Path(case.folder) if case.folder else None
        if folder is not None:
            folder.mkdir(parents=True, exist_ok=True)
        logging = sim.scenario.logging
        result = execute(sim, folder, rerun=logging["rerun"], mcap=logging["mcap"],
                         every=logging["every"])
        results = sim.results()
        summary = dict(result.summary)
        if case.metrics and sim.master.ticks_done:
            summary.update(resolve(case.metrics)(results))
        series = {k: results[k][:: case.every].copy() for k in ("time", *case.series)
                  if k in results}
        status = "ok" if result.ok else "error"
        return CaseResult(case, status, result.error, summary, series,
                          time.perf_counter() - wall)
    except Exception as exc:
        return _failed(case, exc, wall)
    finally:
        sim.close()


def _failed(case: Case, exc: BaseException, wall: float) -> CaseResult:
    message = f"{type(exc).__name__}: {exc}"
    if not isinstance(exc, ScenarioError):
        message += "\n" + "".join(traceback.format_exception(exc)[-3:])
    return CaseResult(case, "error", message.strip(), {}, {}, time.perf_counter() - wall)


def resolve(ref: str) -> Callable[[dict[str, np.ndarray]], dict[str, Any]]:
    """``"package.module:function"`` -> the function (names travel to workers as text)."""
    module, _, name = ref.partition(":")
    return getattr(importlib.import_module(module), name)


# --- many runs ------------------------------------------------------------------------------
def run_cases(cases: Sequence[Case], executor: Executor | None = None,
              workers: int = DEFAULT_WORKERS, progress: bool = True) -> list[CaseResult]:
    """Run every case on ``executor`` (default: a local pool of ``workers`` processes).

    Results come back in the order of ``cases``, whatever order they finish in. The longest
    runs are submitted first so that the workers finish close together.
    """
    _build_fmus_once(cases)
    own = executor is None
    if own:
        executor = ProcessPoolExecutor(max_workers=workers)
    results: list[CaseResult | None] = [None] * len(cases)
    try:
        order = sorted(range(len(cases)), key=lambda i: -_cost(cases[i]))
        futures = {executor.submit(run_case, cases[i]): i for i in order}
        for fut in _progress(as_completed(futures), len(futures), progress):
            i = futures[fut]
            try:
                results[i] = fut.result()
            except Exception as exc:  # the worker itself died, or the case did not pickle
                results[i] = _failed(cases[i], exc, time.perf_counter())
    finally:
        if own:
            executor.shutdown(wait=True, cancel_futures=True)
    return results


def _progress(iterable, total: int, enabled: bool):
    if not enabled:
        return iterable
    from tqdm import tqdm

    return tqdm(iterable, total=total, unit="run", desc="sweep")


def _cost(case: Case) -> float:
    """Relative cost of a run: its number of steps (defaults: the paper's 20 s at 1 ms)."""
    return (case.stop_time or 20.0) / (case.step or 1e-3)


def _build_fmus_once(cases: Sequence[Case]) -> None:
    """Build missing or stale FMUs in this process, so workers never build them at once."""
    for scenario in sorted({c.scenario for c in cases if not c.inprocess}):
        try:
            load_scenario(scenario)
        except ScenarioError:
            pass  # the workers report it in the rows of this scenario


def check_cases(cases: Sequence[Case]) -> None:
    """Before anything runs (and building the FMUs the workers need, so they never build
    at once): every scenario, with its stop time and step, must pass its checks, and
    every overridden parameter, kept series and metrics function must exist. Values are
    left to each run: a sweep may cross into a range its model refuses, and those points
    become rows with their error. Raises one ScenarioError listing every problem."""
    from orchestrator.cosim.ports import parse_port_ref

    problems: dict[str, None] = {}
    loaded: dict[tuple, Any] = {}
    for case in cases:
        key = (case.scenario, case.stop_time, case.step, case.inprocess)
        if key not in loaded:
            try:
                loaded[key] = load_scenario(case.scenario, stop_time=case.stop_time,
                                            inprocess=case.inprocess, step=case.step)
            except ScenarioError as exc:
                loaded[key] = None
                problems.update(dict.fromkeys(f"{case.scenario}: {p}" for p in exc.problems))
        sc = loaded[key]
        if sc is None:
            continue
        for ref in case.overrides:
            parsed = parse_port_ref(ref)
            spec = sc.components.get(parsed.component) if parsed else None
            names = spec.info.port_names(parsed.name) if spec else []
            if not names or spec.info.variables[names[0]].causality != "parameter":
                known = ", ".join(sorted(sc.components)) if spec is None else ", ".join(
                    p for p, n in spec.info.ports("parameter").items())
                what = "component" if spec is None else f"parameter of {spec.info.model_name}"
                problems[f"{ref}: unknown {what} in {case.scenario} (known: {known})"] = None
        for ref in case.series:
            if ref == "time":
                continue
            parsed = parse_port_ref(ref)
            spec = sc.components.get(parsed.component) if parsed else None
            if spec is None or not spec.info.ports("output").get(parsed.name):
                problems[f"series {ref!r}: not an output port of {case.scenario}"] = None
        if case.metrics:
            try:
                resolve(case.metrics)
            except Exception as exc:
                problems[f"metrics = {case.metrics!r}: cannot be loaded "
                         f"({type(exc).__name__}: {exc})"] = None
    if problems:
        raise ScenarioError(list(problems), "sweep")


# --- the table ------------------------------------------------------------------------------
def table(results: Sequence[CaseResult]) -> list[dict[str, Any]]:
    """One row per run; every row has every column (missing values are None)."""
    rows = [r.row() for r in results]
    columns: dict[str, None] = {}
    for row in rows:
        columns.update(dict.fromkeys(row))
    return [{c: row.get(c) for c in columns} for row in rows]


def write_table(rows: Sequence[dict[str, Any]], folder: Path, stem: str) -> list[Path]:
    """``stem.csv`` and ``stem.json`` in ``folder`` (NaN and infinity become empty/null)."""
    folder.mkdir(parents=True, exist_ok=True)
    rows = [json_safe(row) for row in rows]
    csv_path, json_path = folder / f"{stem}.csv", folder / f"{stem}.json"
    with csv_path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else [])
        writer.writeheader()
        writer.writerows(rows)
    json_path.write_text(json.dumps(rows, indent=1) + "\n")
    return [csv_path, json_path]


def write_series(results: Sequence[CaseResult], path: Path) -> Path:
    """The kept time series of every run in one ``.npz``: ``<case>/<signal>`` arrays."""
    arrays = {f"{r.case.name}/{k}": v for r in results for k, v in r.series.items()}
    np.savez_compressed(path, **arrays)
    return path


# --- CLI ------------------------------------------------------------------------------------
def cmd_sweep(args) -> int:
    from orchestrator.run.runner import check_out_folder

    spec = load_spec(args.spec)
    if args.inprocess:
        spec = replace(spec, inprocess=True)
    out = Path(args.out) if args.out else _default_out(Path(args.spec).stem)
    check_out_folder(out)  # before any run
    cases = spec.expand(out)
    check_cases(cases)  # a misspelled name fails here, before any run
    if args.scheduler:
        results = run_on_dask(cases, args.scheduler, progress=not args.quiet)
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


def run_on_dask(cases: Sequence[Case], address: str, progress: bool = True) -> list[CaseResult]:
    """Run the cases on the Dask distributed cluster whose scheduler is at ``address``
    (``tcp://host:8786``) through its concurrent.futures executor, each case carrying its
    scenario and FMUs. The workers need this package installed (``pip install
    'znn-cosim[dask]'``), not the FMUs or the scenario files."""
    try:
        from distributed import Client
    except ImportError as exc:
        raise ScenarioError(["--scheduler needs Dask distributed: pip install "
                             "'znn-cosim[dask]'"], "--scheduler") from exc
    _build_fmus_once(cases)
    with Client(address) as client:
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
    p.add_argument("--inprocess", action="store_true",
                   help="step our models in-process instead of through their FMUs")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the cases on a Dask distributed cluster (e.g. tcp://host:8786; "
                        "needs pip install 'znn-cosim[dask]'); the FMUs travel with the cases")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_sweep)
