"""Master overhead: FMU co-simulation vs in-process stepping of the same components.

Runs the paper circle (4 components, no logging) through the same master loop, alternately
through the four FMUs (with the C kernel, then the Python executor) and in-process (the
Python executor: the kernel drives only FMUs), and prints medians side by side with their
ratio (docs/design.md §9 target: FMU / in-process <= 1.3) and the executor of each row. Then
the master's own cost per communication point with do-nothing units: in-process ones, and
C FMUs under both executors.

    python benchmarks/bench_master.py [--stop 2.0] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from null_fmu import build_null_fmu, machine, master_alone_us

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


def timed_run(inprocess: bool, stop: float, executor: str = "auto") -> tuple[float, str]:
    """(wall time of the run alone in s, the executor that ran it)."""
    sim = Simulation.load("paper_circle", stop_time=stop, inprocess=inprocess,
                          executor=executor)
    try:
        t0 = time.perf_counter()
        sim.run()
        return time.perf_counter() - t0, sim.master.executor.name
    finally:
        sim.close()


def master_overhead_us(ticks: int = 20000) -> float:
    """Per-tick cost (us) of the master itself with 4 in-process do-nothing units in a ring,
    6 values a link (the Python executor: the kernel drives only FMUs)."""
    units = [NullUnit(f"u{i}", 6) for i in range(4)]
    conns = [Connection(f"u{i}", f"y[{k}]", f"u{(i + 1) % 4}", f"u[{k}]")
             for i in range(4) for k in range(1, 7)]
    for u in units:
        u.setup(0.0, {})
    m = Master(units, conns, 0.0, ticks * 1e-3, 1e-3)
    t0 = time.perf_counter()
    m.run()
    return (time.perf_counter() - t0) / ticks * 1e6


def master_alone_line(repeats: int) -> str:
    """The master's own cost per tick (medians of ``repeats``, us) with 4 do-nothing units
    in a ring: in-process ones, and C FMUs under each executor."""
    oh = statistics.median(master_overhead_us() for _ in range(repeats))
    with tempfile.TemporaryDirectory(prefix="znn_bench_") as tmp:
        null = build_null_fmu(Path(tmp))
        alone = {e: statistics.median(master_alone_us(null, e) for _ in range(repeats))
                 for e in ("kernel", "python")}
    return ("  master alone, 4 do-nothing units in a ring (us/tick): "
            f"in-process {oh:.2f} (Python executor); C FMUs {alone['kernel']:.2f} with the C "
            f"kernel, {alone['python']:.2f} with the Python executor")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=2.0, help="simulated time per run (s)")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    rows = {"FMU co-simulation": (False, "auto"), "FMU, Python executor": (False, "python"),
            "in-process": (True, "auto")}
    for inprocess, executor in rows.values():
        timed_run(inprocess, 0.05, executor)  # build FMUs / warm caches
    times: dict[str, list[float]] = {k: [] for k in rows}
    names: dict[str, str] = {}
    for _ in range(args.repeats):  # interleaved so drift hits all alike
        for label, (inprocess, executor) in rows.items():
            wall, names[label] = timed_run(inprocess, args.stop, executor)
            times[label].append(wall)
    steps = int(round(args.stop / 1e-3))
    print(f"machine: {machine()}")
    print(f"paper circle, {args.stop} s at 1 ms ({steps} steps), no logging, "
          f"median of {args.repeats}:")
    print(f"  {'':24}{'executor':>10}{'wall (s)':>10}{'us/step':>10}{'/ in-process':>14}")
    base = statistics.median(times["in-process"])
    for label, walls in times.items():
        m = statistics.median(walls)
        print(f"  {label:24}{names[label]:>10}{m:10.3f}{m / steps * 1e6:10.1f}"
              f"{m / base:14.2f}")
    paired = [a / b for a, b in zip(times["FMU co-simulation"], times["in-process"],
                                    strict=True)]
    print(f"  paired FMU / in-process: median {statistics.median(paired):.2f} "
          f"(min {min(paired):.2f}, max {max(paired):.2f}; target <= 1.3)")
    print(master_alone_line(args.repeats))


if __name__ == "__main__":
    main()
