"""Sweep cases: one independent, deterministic run each, run in worker processes (or on
a Dask cluster) into rows of one table."""

from __future__ import annotations

import csv
import json
import os
import shutil
import time
import tomllib
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.cosim.scenario import ScenarioError, load_scenario
from orchestrator.run.recording import json_safe

DEFAULT_WORKERS = 2  # the target machine has 2 cores (docs/design.md §9)
MAX_CASES = 10_000  # a sweep larger than this is refused unless --max-cases raises it


def check_workers(workers: int, option: str = "--workers") -> None:
    """Refuse a worker count below 1 (ScenarioError), before anything is built."""
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ScenarioError([f"{option} {workers}: must be an integer >= 1"], option)


def is_scalar(value) -> bool:
    return value is None or isinstance(value, bool | int | float | str)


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
    metrics: str | None = None                            # a name in sweep.metrics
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
        """Write the bundle into a private folder of this process (once per process,
        removed when it exits) and return the scenario file's path there; the FMUs sit
        where its relative paths point. Never a shared folder: another user could plant
        files in one."""
        import hashlib
        import tempfile
        from multiprocessing.util import Finalize

        h = hashlib.sha256(self.text.encode())
        for rel, data in self.fmus:
            h.update(rel.encode() + hashlib.sha256(data).digest())
        key = h.hexdigest()
        if key in _UNPACKED and _UNPACKED[key].is_file():
            return _UNPACKED[key]
        root = Path(tempfile.mkdtemp(prefix=BUNDLE_PREFIX))  # mode 0700, ours
        # run at exit of this process, also a pool or Dask worker (atexit is not)
        Finalize(None, shutil.rmtree, args=(str(root), True), exitpriority=0)
        for rel, data in self.fmus:
            target = (root / "scenario" / rel).resolve()
            if not target.is_relative_to(root.resolve()):
                raise ScenarioError([f"fmu = {rel!r} points outside the scenario's folder: "
                                     "cannot ship it to a worker"], self.filename)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        scenario = root / "scenario" / self.filename
        scenario.parent.mkdir(parents=True, exist_ok=True)
        scenario.write_text(self.text)
        _UNPACKED[key] = scenario
        return scenario


BUNDLE_PREFIX = "znn-cosim-bundle-"  # of each process's private bundle folders
_UNPACKED: dict[str, Path] = {}  # bundle hash -> its scenario file in this process


def _die_with_parent() -> None:
    """In a pool worker: be killed when the sweep's process dies (Linux), so a killed
    sweep leaves no worker running its cases on."""
    import ctypes
    import signal

    try:
        ctypes.CDLL("libc.so.6").prctl(1, signal.SIGKILL)  # 1: PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux with glibc
        return
    if os.getppid() == 1:  # the parent died before the call
        os._exit(1)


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
            if key not in row and is_scalar(value) and key not in ("status", "error"):
                row[key] = value
        return row


def run_case(case: Case) -> CaseResult:
    """Load, run and summarise one case. Never raises: failures come back as a row."""
    from orchestrator.run.runner import execute
    from orchestrator.run.session import Simulation

    wall = time.perf_counter()
    try:
        source = case.bundle.unpack() if case.bundle is not None else case.scenario
        sim = Simulation.load(source, case.overrides, case.stop_time, case.inprocess,
                              step=case.step, keep_results=True,  # metrics, series
                              build=case.scenario not in _BUILT)
    except Exception as exc:  # ScenarioError, UnitError during setup, anything else
        return _failed(case, exc, wall)
    try:
        folder = Path(case.folder) if case.folder else None
        if folder is not None:
            folder.mkdir(parents=True, exist_ok=True)
        logging = sim.scenario.logging
        result = execute(sim, folder, rerun=logging["rerun"], mcap=logging["mcap"],
                         every=logging["every"])
        results = sim.results(copy=False)  # read by the metrics, the series copied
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


def resolve(name: str) -> Callable[[dict[str, np.ndarray]], dict[str, Any]]:
    """A registered metrics name -> its function (names travel to workers as text; nothing
    is imported by name: see :mod:`orchestrator.studies.sweep.metrics`)."""
    from orchestrator.studies.sweep import metrics

    return metrics.get(name)


# --- many runs ------------------------------------------------------------------------------
def run_cases(cases: Sequence[Case], executor: Executor | None = None,
              workers: int = DEFAULT_WORKERS, progress: bool = True) -> list[CaseResult]:
    """Run every case on ``executor`` (default: a local pool of ``workers`` processes).

    Results come back in the order of ``cases``, whatever order they finish in. The longest
    runs are submitted first so that the workers finish close together.
    """
    own = executor is None
    if own:
        check_workers(workers, "workers")
    build_fmus_once(cases)
    if own:
        executor = case_pool(workers, len(cases))
    try:
        return gather(submit_cases(cases, executor), progress)
    finally:
        if own:
            executor.shutdown(wait=True, cancel_futures=True)


def case_pool(workers: int, n_cases: int) -> ProcessPoolExecutor:
    """A local pool for ``n_cases`` runs: no more processes than runs (each extra one is a
    forked interpreter doing nothing)."""
    return ProcessPoolExecutor(max_workers=max(1, min(workers, n_cases)),
                               initializer=_start_worker)


def _start_worker() -> None:
    """A pool worker's setup: die with the sweep's process, and keep freed memory for the
    next run's history."""
    from orchestrator.run.memory import keep_freed_memory

    _die_with_parent()
    keep_freed_memory()


def submit_cases(cases: Sequence[Case], executor: Executor) -> list[tuple[Case, Future]]:
    """Submit every case, the longest first; (case, future) in the order of ``cases``."""
    order = sorted(range(len(cases)), key=lambda i: -_cost(cases[i]))
    futures = {i: executor.submit(run_case, cases[i]) for i in order}
    return [(cases[i], futures[i]) for i in range(len(cases))]


def gather(submitted: Sequence[tuple[Case, Future]], progress: bool = True
           ) -> list[CaseResult]:
    """The results of :func:`submit_cases`, in its order, as they finish."""
    index = {fut: i for i, (_, fut) in enumerate(submitted)}
    results: list[CaseResult | None] = [None] * len(submitted)
    for fut in _progress(as_completed(index), len(index), progress):
        i = index[fut]
        try:
            results[i] = fut.result()
        except Exception as exc:  # the worker itself died, or the case did not pickle
            results[i] = _failed(submitted[i][0], exc, time.perf_counter())
    return results


def _progress(iterable, total: int, enabled: bool):
    if not enabled:
        return iterable
    from tqdm import tqdm

    return tqdm(iterable, total=total, unit="run", desc="sweep")


def _cost(case: Case) -> float:
    """Relative cost of a run: its number of steps (defaults: the paper's 20 s at 1 ms)."""
    return (case.stop_time or 20.0) / (case.step or 1e-3)


_BUILT: set[str] = set()  # scenarios whose FMUs this process (or its parent) built


def build_fmus_once(cases: Sequence[Case]) -> None:
    """Build missing or stale FMUs in this process, so workers never build them at once
    (a forked worker knows they are built and does not check again); each FMU is checked
    once, however many of the scenarios name it."""
    built: set[Path] = set()
    for scenario in sorted({c.scenario for c in cases if not c.inprocess}):
        try:
            load_scenario(scenario, built=built)
            _BUILT.add(scenario)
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
            except KeyError as exc:
                problems[str(exc)] = None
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
