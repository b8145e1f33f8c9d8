"""One SSP archive under every SSP tool installed here, each from its own API with nothing
edited: the position RMSE (mm) each gets and its wall time (s), beside our master's.

- ours: ``Simulation.load(ARCHIVE)`` (what ``znn-cosim run ARCHIVE`` runs);
- ecospy: ``EcosSimulation(ssp_path=ARCHIVE, step_size=h)``, ``init(0, "default")``, one
  ``step()`` per tick;
- libcosim: ``CosimExecution.from_ssp_file(ARCHIVE)`` (the step from the archive), a
  last-value observer, one ``step()`` per tick; its observer has nothing before the first
  step, so its record is t = h .. stop;
- FMPy: ``simulate_ssp(ARCHIVE, stop_time=stop, step_size=h)``; it labels its rows from
  t = 0 with the outputs after the first step.

Each tool's RMSE is over its own record; ``ours at its points`` is ours over the same time
points. Make the archive first, e.g.:

    znn-cosim export paper_circle_causal -o paper_circle_causal.ssp
    python benchmarks/bench_ssp_tools.py paper_circle_causal.ssp
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from orchestrator.cosim.scenario import load_scenario  # noqa: E402
from orchestrator.run.metrics import summarize  # noqa: E402
from orchestrator.run.session import Simulation  # noqa: E402

PD = [f"Pd[{i}]" for i in range(1, 6)]
PA = [f"Pa[{i}]" for i in range(1, 6)]


def rmse(res: dict) -> float:
    """Position RMSE (mm) of a record {time (s), path.Pd, plant.Pa}."""
    return summarize(res)["position_rmse_mm"]


def record(time_s: np.ndarray, rows: np.ndarray) -> dict:
    return {"time": time_s, "path.Pd": rows[:, :5], "plant.Pa": rows[:, 5:]}


def at(res: dict, ticks: np.ndarray, h: float) -> dict:
    keep = np.isin(np.rint(res["time"] / h).astype(int), ticks)
    return {k: v[keep] for k, v in res.items()}


def ours(path: Path) -> dict:
    with Simulation.load(path, keep_results=True) as sim:
        sim.run()
        r = sim.results()
    return {k: r[k] for k in ("time", "path.Pd", "plant.Pa")}


def ecospy(path: Path, h: float, n: int) -> dict:
    from tests.ecospy_loader import load_ecospy

    eco = load_ecospy()
    names = [f"path::{v}" for v in PD] + [f"plant::{v}" for v in PA]
    rows = []
    with eco.EcosSimulation(ssp_path=str(path), step_size=h) as sim:
        sim.init(0.0, "default")
        rows.append([sim.get_real(v) for v in names])
        for _ in range(n):
            sim.step()
            rows.append([sim.get_real(v) for v in names])
        sim.terminate()
    return record(h * np.arange(n + 1), np.array(rows))


def libcosim(path: Path, h: float, n: int) -> dict:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(str(path))
    observer = CosimObserver.create_last_value()  # kept referenced: __del__ frees it
    execution.add_observer(observer)
    index = {u: execution.slave_index_from_instance_name(u) for u in ("path", "plant")}

    def refs(unit, ports):
        names = {v.name.decode(): v.reference for v in execution.slave_variables(index[unit])}
        return [names[p] for p in ports]

    pd, pa = refs("path", PD), refs("plant", PA)
    rows = []
    for _ in range(n):
        execution.step()
        rows.append(observer.last_real_values(index["path"], pd)
                    + observer.last_real_values(index["plant"], pa))
    return record(h * np.arange(1, n + 1), np.array(rows))


def fmpy(path: Path, h: float, n: int, stop: float) -> dict:
    from fmpy.ssp.simulation import simulate_ssp

    r = simulate_ssp(str(path), stop_time=stop, step_size=h)
    rows = np.column_stack([r[f"path.{v}"] for v in PD] + [r[f"plant.{v}"] for v in PA])
    keep = np.rint(r["time"] / h).astype(int) <= n  # its time += h may add a step
    return record(r["time"][keep], rows[keep])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("archive", type=Path)
    args = ap.parse_args()
    sc = load_scenario(args.archive)
    h, n, stop = sc.step, sc.n_steps, sc.stop
    print(f"{args.archive.name}: {stop:g} s at h = {h:g} s")
    t0 = time.perf_counter()
    mine = ours(args.archive)
    print(f"  ours      {rmse(mine):.7f} mm   ({time.perf_counter() - t0:.1f} s)")
    tools = {"ecospy": ("ecospy", lambda: ecospy(args.archive, h, n)),
             "libcosim": ("libcosimpy", lambda: libcosim(args.archive, h, n)),
             "FMPy": ("fmpy", lambda: fmpy(args.archive, h, n, stop))}
    for label, (module, run) in tools.items():
        if importlib.util.find_spec(module) is None:
            print(f"  {label:9s} not installed")
            continue
        t0 = time.perf_counter()
        res = run()
        wall = time.perf_counter() - t0
        ticks = np.rint(res["time"] / h).astype(int)
        same = rmse(at(mine, ticks, h))
        got = rmse(res)
        print(f"  {label:9s} {got:.7f} mm   ({wall:.1f} s); ours at its points "
              f"{same:.7f} mm, {100 * (got / same - 1):+.2f} %")


if __name__ == "__main__":
    main()
