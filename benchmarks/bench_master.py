"""Master overhead: FMU co-simulation vs in-process stepping of the same components.

Runs the paper circle (4 components, no logging) through the same master loop, alternately
through the four FMUs and in-process, and prints medians side by side with their ratio
(docs/design.md §9 target: FMU / in-process <= 1.3), plus the master's own cost per
communication point with do-nothing units, and one full paper run's wall time.

    python benchmarks/bench_master.py [--stop 2.0] [--repeats 5] [--full]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from orchestrator.cosim.master import Connection, Master
from orchestrator.cosim.units import Unit, Variable
from orchestrator.run.session import Simulation


class NullUnit(Unit):
    """A unit that does nothing: n outputs, n inputs, all outputs feed through."""

    def __init__(self, name: str, n: int):
        self.name = self.model_name = name
        self.variables = {f"y[{i}]": Variable(f"y[{i}]", i - 1, "output", port="y", index=i - 1)
                          for i in range(1, n + 1)}
        self.variables.update({f"u[{i}]": Variable(f"u[{i}]", n + i - 1, "input", port="u",
                                                   index=i - 1) for i in range(1, n + 1)})
        self.dependencies = {f"y[{i}]": () for i in range(1, n + 1)}
        self._values = np.zeros(2 * n)

    def setup(self, start_time, parameters):
        pass

    def get_real(self, vrs):
        return self._values[vrs]

    def set_real(self, vrs, values):
        self._values[vrs] = values

    def do_step(self, t, h):
        pass

    def get_values(self, names):
        return {n: float(self._values[self.variables[n].vr]) for n in names}

    def set_values(self, values):
        for n, v in values.items():
            self._values[self.variables[n].vr] = v

    def get_state(self):
        return self._values.copy()

    def set_state(self, state):
        self._values[:] = state

    def close(self):
        pass


def timed_run(inprocess: bool, stop: float) -> float:
    sim = Simulation.load("paper_circle", stop_time=stop, inprocess=inprocess)
    try:
        t0 = time.perf_counter()
        sim.run()
        return time.perf_counter() - t0
    finally:
        sim.close()


def master_overhead_us(ticks: int = 20000) -> float:
    """Per-tick cost of the master itself: 4 units, 8 port connections of 5-6 values."""
    units = [NullUnit(f"u{i}", 6) for i in range(4)]
    conns = [Connection(f"u{i}", f"y[{k}]", f"u{(i + 1) % 4}", f"u[{k}]")
             for i in range(4) for k in range(1, 7)]
    for u in units:
        u.setup(0.0, {})
    m = Master(units, conns, 0.0, ticks * 1e-3, 1e-3)
    t0 = time.perf_counter()
    m.run()
    return (time.perf_counter() - t0) / ticks * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=2.0, help="simulated time per run (s)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--full", action="store_true", help="also time one 20 s paper run")
    args = ap.parse_args()
    timed_run(False, 0.05)  # build FMUs / warm caches
    fmu, inproc = [], []
    for _ in range(args.repeats):  # alternate so drift hits both alike
        fmu.append(timed_run(False, args.stop))
        inproc.append(timed_run(True, args.stop))
    steps = int(round(args.stop / 1e-3))
    mf, mi = statistics.median(fmu), statistics.median(inproc)
    ratios = [a / b for a, b in zip(fmu, inproc, strict=True)]
    print(f"paper circle, {args.stop} s at 1 ms ({steps} steps), no logging, "
          f"median of {args.repeats}:")
    print(f"  {'':24}{'wall (s)':>10}{'us/step':>10}")
    print(f"  {'FMU co-simulation':24}{mf:10.3f}{mf / steps * 1e6:10.1f}")
    print(f"  {'in-process':24}{mi:10.3f}{mi / steps * 1e6:10.1f}")
    print(f"  ratio FMU / in-process: median {statistics.median(ratios):.2f} "
          f"(min {min(ratios):.2f}, max {max(ratios):.2f}; target <= 1.3)")
    oh = [master_overhead_us() for _ in range(args.repeats)]
    print(f"  master loop alone (do-nothing units): {statistics.median(oh):.1f} us/step")
    if args.full:
        print(f"  one 20 s paper run through FMUs, no logging: {timed_run(False, 20.0):.2f} s")


if __name__ == "__main__":
    main()
