"""The speed targets of docs/design.md §9 measured side by side, in one run on one machine.

- whole process: ``znn-cosim run --no-rerun --no-mcap`` (the default 20 s scenario) against
  libcosimpy running the same scenario exported as ``.ssp`` (``libcosim_run.py``), as whole
  processes, interleaved; target <= 0.75, and <= 1.2 with both sinks on;
- the loop: our run of the same native FMUs (the C kernel) against ecospy's; target <= 0.5;
- the master alone: four do-nothing C FMUs (``null_fmu.py``), 24 values a tick; target
  <= 1 us per tick (and the Python executor's figure beside it), and ecospy on the same
  ring: the two masters without the models' own time;
- with ``--paper``: ``znn-cosim paper`` wall time; target <= 10 s on 2 cores.

Medians of ``--repeats`` rounds; "paired" is the median of the per-round ratios, which
holds when the machine's speed drifts between rounds.

    python benchmarks/bench_ratios.py [--repeats 5] [--paper]
"""

from __future__ import annotations

import argparse
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from null_fmu import build_null_fmu, machine, master_alone_us
from peers import ecospy_loop, ecospy_null_us

from orchestrator.cosim.scenario import load_scenario
from orchestrator.run.session import Simulation
from orchestrator.studies.compare.foreign import load_ecospy

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CLI = [sys.executable, "-m", "orchestrator.cli"]


def cache_bytecode() -> None:
    """Compile the project's modules to bytecode, as an installed package has them: where
    PYTHONDONTWRITEBYTECODE is set, every timed process would compile them from source
    anew (about 0.1 s of CPU a run)."""
    import compileall

    for package in ("orchestrator", "components"):
        compileall.compile_dir(ROOT / package, quiet=1)


def whole(cmd: list[str]) -> tuple[float, float]:
    """(wall, cpu) seconds of ``cmd`` as a process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def ratio_line(name: str, ours: list[float], theirs: list[float], target: str) -> str:
    paired = statistics.median(a / b for a, b in zip(ours, theirs, strict=True))
    a, b = statistics.median(ours), statistics.median(theirs)
    return (f"  {name:<34}{a:9.3f}{b:9.3f}{a / b:9.3f}{paired:9.3f}   target {target}")


def loop_ours(scenario: str) -> float:
    with Simulation(load_scenario(scenario)) as sim:
        assert sim.master.executor.name == "c-kernel", sim.master.executor_reason
        t0 = time.perf_counter()
        sim.run()
        return time.perf_counter() - t0


def loop_ecospy(ecospy, scenario: str) -> float:
    sc = load_scenario(scenario)
    with Simulation(load_scenario(scenario, stop_time=sc.step)) as sim:
        return ecospy_loop(ecospy, sc, sim.calibrated_J0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--scenario", default="paper_circle_causal")
    ap.add_argument("--paper", action="store_true", help="also time `znn-cosim paper`")
    args = ap.parse_args()
    cache_bytecode()
    tmp = Path(tempfile.mkdtemp(prefix="znn_bench_"))
    try:
        ssp = tmp / "scenario.ssp"
        subprocess.run([*CLI, "export", args.scenario, "-o", str(ssp)], check=True,
                       stdout=subprocess.DEVNULL)
        sc = load_scenario(args.scenario)
        libcosim = [sys.executable, str(HERE / "libcosim_run.py"), str(ssp),
                    "--step", str(sc.step), "--stop", str(sc.stop - sc.start)]
        runs = {"bare": [], "sinks": [], "libcosim": []}
        cpu = {k: [] for k in runs}
        for k in range(args.repeats + 1):  # the first round warms the caches
            for name, cmd in (("bare", [*CLI, "run", args.scenario, "--no-rerun", "--no-mcap",
                                        "-q", "--out", str(tmp / f"bare{k}")]),
                              ("libcosim", libcosim),
                              ("sinks", [*CLI, "run", args.scenario, "-q",
                                         "--out", str(tmp / f"sinks{k}")])):
                wall, c = whole(cmd)
                if k:
                    runs[name].append(wall)
                    cpu[name].append(c)
        ecospy = load_ecospy()
        ours_loop, eco_loop = [], []
        loop_ours(args.scenario)
        for _ in range(args.repeats):
            ours_loop.append(loop_ours(args.scenario))
            if ecospy is not None:
                eco_loop.append(loop_ecospy(ecospy, args.scenario))
        null = build_null_fmu(tmp / "null")
        alone = {e: statistics.median(master_alone_us(null, e) for _ in range(args.repeats))
                 for e in ("kernel", "python")}
        eco_alone = None if ecospy is None else statistics.median(
            ecospy_null_us(ecospy, null) for _ in range(args.repeats))
        paper = None
        if args.paper:
            paper = whole([*CLI, "paper", "--out", str(tmp / "paper"), "-q"])
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(f"machine: {machine()}")
    print(f"scenario: {args.scenario} ({sc.stop - sc.start:g} s at {sc.step:g} s), "
          f"medians of {args.repeats}")
    print(f"  {'':<34}{'ours':>9}{'theirs':>9}{'ratio':>9}{'paired':>9}")
    print(ratio_line("whole process, no sinks (wall s)", runs["bare"], runs["libcosim"],
                     "<= 0.75 x libcosimpy"))
    print(ratio_line("whole process, no sinks (cpu s)", cpu["bare"], cpu["libcosim"], "-"))
    print(ratio_line("whole process, both sinks (wall s)", runs["sinks"], runs["libcosim"],
                     "<= 1.2 x libcosimpy"))
    if eco_loop:
        print(ratio_line("the loop, C kernel vs ecospy (s)", ours_loop, eco_loop,
                         "<= 0.5 x ecospy"))
    else:
        print(f"  the loop, C kernel: {statistics.median(ours_loop):.3f} s "
              "(ecospy not installed: pip install ecospy tbb)")
    print(f"  master alone, 4 do-nothing C FMUs: {alone['kernel']:.2f} us/tick with the C "
          f"kernel (target <= 1), {alone['python']:.2f} us/tick with the Python executor")
    if eco_alone is not None:  # the masters without the models' own time
        print(f"  the same ring under ecospy: {eco_alone:.2f} us/tick (ours: "
              f"{alone['kernel'] / eco_alone:.3f} of it)")
    if paper is not None:
        print(f"  znn-cosim paper: {paper[0]:.1f} s wall, {paper[1]:.1f} s cpu "
              "(target <= 10 s on 2 cores)")


if __name__ == "__main__":
    main()
