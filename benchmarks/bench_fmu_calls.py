"""FMI call cost of our FMUs against the same components in-process (a benchmark, not a test).

    python benchmarks/bench_fmu_calls.py [--repeats N] [--calls N] [--stop T] [--out DIR]

For each paper component, from one run: us per call of doStep, getReal (outputs clean, i.e.
the pure call), setReal, and setReal + getReal (outputs recomputed, i.e. the feedthrough
path the master uses), for ``InProcessUnit``, ``FmuUnit`` and -- for reference -- fmpy's own
``FMU2Slave`` API on the same FMU; then the wall time of the 4-unit closed loop (path,
plant, noise, ZNN/PSAF at h = 1 ms) over ``--stop`` s of sim time with InProcessUnits and
with FmuUnits. Figures are medians over the repeats; ratios are FmuUnit / in-process.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi2 import calloc as _calloc
from fmpy.fmi2 import free as _free

from components import CabinRobot, DesiredPath, Disturbance, ZnnController
from components.fmu.build import ensure_built
from orchestrator.cosim.fmu_unit import FmuUnit
from orchestrator.cosim.units import InProcessUnit
from tests.paper_loop import paper_loop

MODELS = {"Path": DesiredPath, "CabinRobot": CabinRobot, "Disturbance": Disturbance,
          "ZnnController": ZnnController}
H = 1e-3
_QUIET = fmi2CallbackLoggerTYPE(lambda *args: None)


def median_per_call(fn, n: int, repeats: int) -> float:
    """Median over repeats of the mean us per call of fn(k) over n calls."""
    runs = []
    for _ in range(repeats):
        t = time.perf_counter()
        for k in range(n):
            fn(k)
        runs.append((time.perf_counter() - t) / n * 1e6)
    return statistics.median(runs)


def unit_costs(unit, n: int, repeats: int) -> dict[str, float]:
    ins = unit.vrs(unit.inputs())
    outs = unit.vrs(unit.outputs())
    x = np.full(len(ins), 1e-4)
    res = {"doStep": median_per_call(lambda k: unit.do_step(k * H, H), n, repeats)}
    unit.get_real(outs)
    res["getReal"] = median_per_call(lambda k: unit.get_real(outs), n, repeats)
    if len(ins):
        res["setReal"] = median_per_call(lambda k: unit.set_real(ins, x), n, repeats)

        def set_get(k):
            unit.set_real(ins, x)
            unit.get_real(outs)
        res["set+get"] = median_per_call(set_get, n, repeats)
    return res


def fmpy_costs(fmu_path: Path, n: int, repeats: int) -> dict[str, float]:
    """The same calls through fmpy's FMU2Slave API (lists in, lists out)."""
    from fmpy import extract, read_model_description

    md = read_model_description(str(fmu_path))
    unzip = extract(str(fmu_path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    cb = fmi2CallbackFunctions()
    cb.logger = _QUIET
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(_free)
    fmu.instantiate(callbacks=cb)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    ins = [v.valueReference for v in md.modelVariables if v.causality == "input"]
    outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
    x = [1e-4] * len(ins)
    try:
        res = {"doStep": median_per_call(lambda k: fmu.doStep(k * H, H), n, repeats)}
        fmu.getReal(outs)
        res["getReal"] = median_per_call(lambda k: fmu.getReal(outs), n, repeats)
        if ins:
            res["setReal"] = median_per_call(lambda k: fmu.setReal(ins, x), n, repeats)

            def set_get(k):
                fmu.setReal(ins, x)
                fmu.getReal(outs)
            res["set+get"] = median_per_call(set_get, n, repeats)
        fmu.terminate()
    finally:
        fmu.freeInstance()
    return res


def loop_wall(make, stop: float) -> tuple[float, np.ndarray]:
    m = paper_loop(stop, H, params={"controller": {"activation": "psaf"}}, make=make)
    units = m.units
    t = time.perf_counter()
    m.run()
    wall = time.perf_counter() - t
    for u in units:
        u.close()
    return wall, m.results


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--stop", type=float, default=2.0, help="closed-loop sim time (s)")
    ap.add_argument("--out", default="fmus", help="FMU folder (built if stale)")
    args = ap.parse_args()
    paths = ensure_built(list(MODELS), out_dir=args.out)

    print(f"us per call, median of {args.repeats} x {args.calls} calls "
          "(ratio = FmuUnit / in-process)")
    print(f"{'model':<14}{'call':<9}{'in-process':>11}{'FmuUnit':>10}{'ratio':>8}"
          f"{'fmpy API':>10}")
    for name, cls in MODELS.items():
        ref = InProcessUnit(name, cls)
        ref.setup(0.0, {})
        fmu = FmuUnit(name, paths[name])
        fmu.setup(0.0, {})
        try:
            a = unit_costs(ref, args.calls, args.repeats)
            b = unit_costs(fmu, args.calls, args.repeats)
        finally:
            fmu.close()
        c = fmpy_costs(paths[name], args.calls, args.repeats)
        for call in a:
            print(f"{name:<14}{call:<9}{a[call]:>11.2f}{b[call]:>10.2f}"
                  f"{b[call] / a[call]:>7.2f}x{c[call]:>10.2f}")

    walls = {"in-process": [], "FmuUnit": []}
    for _ in range(max(1, args.repeats // 2 + 1)):
        w_ref, r_ref = loop_wall(lambda n, cls: InProcessUnit(n, cls), args.stop)
        w_fmu, r_fmu = loop_wall(lambda n, cls: FmuUnit(n, paths[cls.fmu_name]), args.stop)
        walls["in-process"].append(w_ref)
        walls["FmuUnit"].append(w_fmu)
    dev = float(np.max(np.abs(r_fmu - r_ref)))
    steps = int(round(args.stop / H))
    w_ref, w_fmu = statistics.median(walls["in-process"]), statistics.median(walls["FmuUnit"])
    print(f"\nclosed loop, {args.stop:g} s at h = {H * 1e3:g} ms ({steps} steps), median of "
          f"{len(walls['FmuUnit'])} runs")
    print(f"{'in-process':>12}{'4 FMUs':>10}{'ratio':>8}{'us/step FMU':>13}{'max |diff|':>12}")
    print(f"{w_ref:>11.3f}s{w_fmu:>9.3f}s{w_fmu / w_ref:>7.2f}x{w_fmu / steps * 1e6:>13.1f}"
          f"{dev:>12.2e}")


if __name__ == "__main__":
    main()
