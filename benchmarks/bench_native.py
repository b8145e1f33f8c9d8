"""Native C FMUs vs pythonfmu FMUs vs in-process Python, from one run on one machine.

Runs the paper circle (scenarios/paper_circle.toml, no logging) three ways through our
master and prints medians side by side with their ratios (target: native at most 1/10 of
in-process Python):

- native: ``fmus/<Name>.fmu`` (the C FMU where the model has a C file; the table says
  which components are native), with the C kernel and again with the Python executor,
- pythonfmu: ``fmus/python/<Name>.fmu``,
- in-process: the Python components stepped directly.

Each row names the executor that ran it. Then the master's own cost per tick with
do-nothing units (in-process, and C FMUs under both executors, as bench_master.py),
and, when ecospy is installed (``pip install ecospy tbb``), the same native FMUs driven by
ecospy (a C++ master; its fixed-step algorithm is Jacobi, so its numbers differ from ours
and only the wall time is compared).

    python benchmarks/bench_native.py [--stop 20] [--repeats 3] [--skip-python-fmu]
"""

from __future__ import annotations

import argparse
import statistics
import time

from bench_master import master_alone_line
from fmpy import read_model_description
from null_fmu import machine
from peers import ecospy_loop

from components.fmu.build import PYTHON_SUBDIR, ensure_built
from orchestrator.cosim.scenario import FMU_DIR, PROJECT_ROOT, build_fmus, check_scenario
from orchestrator.run.session import Simulation
from orchestrator.studies.compare.foreign import load_ecospy

SCENARIO = PROJECT_ROOT / "scenarios" / "paper_circle.toml"


def scenario_text(flavour: str) -> str:
    text = SCENARIO.read_text()
    if flavour == "python":
        text = text.replace('"../fmus/', f'"../fmus/{PYTHON_SUBDIR}/')
    return text


def timed_run(flavour: str, stop: float, executor: str = "auto") -> float:
    """Wall time (s) of the run alone: set-up and teardown are outside the timer."""
    return timed_run_by(flavour, stop, executor)[0]


def timed_run_by(flavour: str, stop: float, executor: str = "auto") -> tuple[float, str]:
    """(wall time of the run alone in s, the executor that ran it)."""
    sc = check_scenario(scenario_text(flavour), SCENARIO, stop_time=stop,
                        inprocess=flavour == "inprocess")
    with Simulation(sc, executor=executor) as sim:
        t0 = time.perf_counter()
        sim.run()
        return time.perf_counter() - t0, sim.master.executor.name


def native_components() -> dict[str, bool]:
    sc = check_scenario(scenario_text("native"), SCENARIO, stop_time=0.01)
    result = {}
    for name, spec in sc.components.items():
        md = read_model_description(str(spec.fmu))
        result[f"{name} ({md.modelName})"] = "(C)" in (md.generationTool or "")
    return result


def ecospy_run(stop: float) -> float | None:
    """Wall time (s) of ecospy stepping the native paper circle, or None without ecospy."""
    ecospy = load_ecospy()
    if ecospy is None:
        return None
    sc = check_scenario(scenario_text("native"), SCENARIO, stop_time=stop)
    with Simulation(check_scenario(scenario_text("native"), SCENARIO,
                                   stop_time=sc.step)) as sim:
        return ecospy_loop(ecospy, sc, sim.calibrated_J0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=20.0, help="simulated time per run (s)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--skip-python-fmu", action="store_true",
                    help="leave out the (slow) pythonfmu runs")
    args = ap.parse_args()
    # (label, flavour, executor)
    rows = [("native FMUs", "native", "auto"), ("native, Python executor", "native", "python"),
            ("in-process", "inprocess", "auto")]
    if not args.skip_python_fmu:
        rows.append(("pythonfmu FMUs", "python", "auto"))
    ensure_built(out_dir=FMU_DIR)
    if not args.skip_python_fmu:
        ensure_built(out_dir=FMU_DIR / PYTHON_SUBDIR, flavour="python")
    build_fmus(scenario_text("native"), SCENARIO.parent)
    for _, flavour, executor in rows:
        timed_run(flavour, 0.05, executor)  # warm caches
    times: dict[str, list[float]] = {label: [] for label, _, _ in rows}
    names: dict[str, str] = {}
    for _ in range(args.repeats):  # interleaved so drift hits all alike
        for label, flavour, executor in rows:
            wall, names[label] = timed_run_by(flavour, args.stop, executor)
            times[label].append(wall)
    steps = int(round(args.stop / 1e-3))
    print(f"machine: {machine()}")
    print("native components: " + ", ".join(f"{k}{'' if v else ' [pythonfmu]'}"
                                            for k, v in native_components().items()))
    print(f"paper circle, {args.stop:g} s at 1 ms ({steps} steps), no logging, "
          f"median of {args.repeats}:")
    print(f"  {'':25}{'executor':>10}{'wall (s)':>10}{'us/step':>10}{'/ in-process':>14}"
          f"{'paired':>10}")
    med = {k: statistics.median(v) for k, v in times.items()}
    for label, _, _ in rows:
        ratios = [a / b for a, b in zip(times[label], times["in-process"], strict=True)]
        print(f"  {label:25}{names[label]:>10}{med[label]:10.3f}"
              f"{med[label] / steps * 1e6:10.1f}{med[label] / med['in-process']:14.3f}"
              f"{statistics.median(ratios):10.3f}")
    print("  (/ in-process: ratio of the medians; paired: median of the per-round ratios)")
    print("  target: native / in-process <= 0.1")
    print(master_alone_line(args.repeats))
    eco = [ecospy_run(args.stop) for _ in range(args.repeats)]
    if eco[0] is None:
        print("  ecospy: not installed (pip install ecospy tbb)")
    else:
        m = statistics.median(eco)
        print(f"  ecospy (C++ master) on the native FMUs: {m:.3f} s, "
              f"{m / steps * 1e6:.1f} us/step, {m / med['native FMUs']:.3f} x our "
              f"master ({names['native FMUs']})")


if __name__ == "__main__":
    main()
