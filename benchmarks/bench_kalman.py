"""Cost per step of KalmanZnnController beside the causal and the paper ZNN, three ways:

- the C model alone (``model_outputs`` + ``model_advance``, no FMI: the test driver of
  ``tests/native_model.py``), ns per step, on the default parameters with a still input;
- the native FMU inside the 20 s circle through our master (the controller's sampled
  doStep + get + set time, ``Unit.timing``), us per step;
- the Python component in-process (``outputs`` twice and ``advance`` once per step, as
  the master calls them, on a recorded trajectory), us per step.

    python benchmarks/bench_kalman.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from components import CausalZnnController, KalmanZnnController, ZnnController  # noqa: E402
from orchestrator.run.session import Simulation  # noqa: E402
from tests.native_model import NativeModel, c_compiler, compile_model  # noqa: E402

SCENARIOS = {KalmanZnnController: "circle_noisy", CausalZnnController: "circle_noisy_causal",
             ZnnController: "paper_circle"}


def c_ns_per_step(cls, lib, n=20000) -> float:
    m = NativeModel(cls, lib)
    try:
        m.set_all(cls.make_params())
        m.init()
        return m.bench(n, 1e-3)[1]
    finally:
        m.close()


def fmu_us_per_step(name: str) -> tuple[float, list[dict]]:
    """The controller unit's time per step in the 20 s run, and the recorded inputs."""
    with Simulation.load(name, keep_results=True) as sim:
        sim.run()
        unit = next(u for u in sim.master.units if u.name == "controller")
        total = sum(unit.timing().values())
        res = sim.results()
        steps = sim.master.ticks_done - 1
    rows = [{"Pd": res["path.Pd"][k], "Pd_dot": res["path.Pd_dot"][k],
             "Pa": res["plant.Pa"][k], "q": res["plant.q"][k], "zeta": np.zeros(5),
             "Pa_dot": res.get("plant.Pa_dot", np.zeros((k + 1, 5)))[k],
             "Pa_ddot": res.get("plant.Pa_ddot", np.zeros((k + 1, 5)))[k]}
            for k in range(0, len(res["time"]))]
    return total / steps * 1e6, rows


def python_us_per_step(cls, rows, h=1e-3) -> float:
    comp = cls()
    params = cls.make_params()
    names = {p.name for p in cls.ports}
    rows = [{k: v for k, v in r.items() if k in names} for r in rows]
    state = comp.initial_state(params)
    t0 = time.perf_counter()
    for k, inputs in enumerate(rows):
        comp.outputs(k * h, state, inputs, params)
        comp.outputs(k * h, state, inputs, params)
        state = comp.advance(k * h, h, state, inputs, params)
    return (time.perf_counter() - t0) / len(rows) * 1e6


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    libs = {}
    if c_compiler():
        tmp = Path(tempfile.mkdtemp(prefix="bench_kalman_"))
        libs = {cls: compile_model(cls, tmp) for cls in SCENARIOS}
    print(f"{'controller':24} {'C model (ns/step)':>18} {'FMU in run (us/step)':>21} "
          f"{'Python (us/step)':>17}")
    for cls, scenario in SCENARIOS.items():
        c = (statistics.median(c_ns_per_step(cls, libs[cls]) for _ in range(args.repeats))
             if cls in libs else float("nan"))
        fmu, rows = [], None
        for _ in range(args.repeats):
            us, rows = fmu_us_per_step(scenario)
            fmu.append(us)
        py = statistics.median(python_us_per_step(cls, rows[:4000])
                               for _ in range(max(1, args.repeats // 2)))
        print(f"{cls.fmu_name:24} {c:18.0f} {statistics.median(fmu):21.2f} {py:17.1f}")
    print(f"(median of {args.repeats}; FMU figures from the master's sampled per-unit timing, "
          "scenarios: " + ", ".join(f"{c.fmu_name} {s}" for c, s in SCENARIOS.items()) + ")")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
