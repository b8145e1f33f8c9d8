"""MujocoCabinRobot: microseconds per 1 ms plant step, beside MuJoCo stepping the same model
alone, from one run on one machine.

For each discretisation (discs per section) it times, interleaved over several rounds:

- ``fmu``: the native FMU through fmpy as a master drives it: set ``qdot``, ``fmi2DoStep``,
  get ``Pa`` and ``q`` (the FMU's work: set-point integration, ``mj_step2`` + ``mj_step1``,
  the state copy and the outputs, plus fmpy's ctypes calls);
- ``fmu doStep``: ``fmi2DoStep`` alone;
- ``mj_step``: MuJoCo's own loop on the same compiled model (``mujoco.mj_step(m, d,
  nstep)``, no Python per step): the physics floor the FMU is measured against.

It prints medians (and min..max over the rounds) and the ratio FMU / mj_step. The design
target is at most 40 us per step at the default discretisation (5 discs per section).

    python benchmarks/bench_mujoco.py [--steps 5000] [--rounds 7] [--discs 5,10,20]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from components import MujocoCabinRobot
from components.fmu.build import ensure_built
from components.mujoco_robot.component import import_mujoco
from components.mujoco_robot.mjcf import mjcf
from orchestrator.cosim.scenario import FMU_DIR

H = 1e-3


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def fmu_slave(fmu: Path, unzipped: str, discs: int) -> tuple[FMU2Slave, dict[str, int]]:
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation
                  .modelIdentifier, instanceName=f"plant{discs}")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setInteger([vr["discs"]], [discs])
    s.exitInitializationMode()
    return s, vr


def time_fmu(s: FMU2Slave, vr: dict[str, int], k0: int, steps: int, io: bool) -> float:
    """us per step over ``steps`` steps from tick ``k0``."""
    qdot = [vr[f"qdot[{i}]"] for i in range(1, 7)]
    outs = [vr[f"Pa[{i}]"] for i in range(1, 6)] + [vr[f"q[{i}]"] for i in range(1, 7)]
    w = 2 * np.pi * 0.5
    commands = [list(0.005 * w * np.cos(w * (k0 + k) * H + np.arange(6))) for k in range(steps)]
    t0 = time.perf_counter()
    if io:
        for k in range(steps):
            s.setReal(qdot, commands[k])
            s.doStep((k0 + k) * H, H)
            s.getReal(outs)
    else:
        for k in range(steps):
            s.doStep((k0 + k) * H, H)
    return (time.perf_counter() - t0) / steps * 1e6


def time_mujoco(model, data, steps: int) -> float:
    mujoco = import_mujoco()
    t0 = time.perf_counter()
    mujoco.mj_step(model, data, nstep=steps)
    return (time.perf_counter() - t0) / steps * 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=5000, help="steps per timed round")
    ap.add_argument("--rounds", type=int, default=7, help="interleaved rounds (median)")
    ap.add_argument("--discs", default="5,10,20", help="discs per section to time")
    args = ap.parse_args()
    fmu = ensure_built([MujocoCabinRobot.fmu_name], FMU_DIR)[MujocoCabinRobot.fmu_name]
    mujoco = import_mujoco()
    print(f"machine: {_cpu()}, {platform.machine()}, Python {platform.python_version()}, "
          f"MuJoCo {mujoco.__version__}")
    print(f"{args.rounds} interleaved rounds of {args.steps} steps of 1 ms; median "
          f"(min..max) us per step")
    print(f"{'discs':>5} {'nv':>4} {'fmu (set+step+get)':>22} {'fmu doStep':>22} "
          f"{'mj_step':>22} {'fmu / mj_step':>14}")
    with tempfile.TemporaryDirectory(prefix="znn_bench_mujoco_") as tmp:
        unzipped = extract(str(fmu), unzipdir=tmp)
        for discs in (int(d) for d in args.discs.split(",")):
            s, vr = fmu_slave(fmu, unzipped, discs)
            params = MujocoCabinRobot.make_params({"discs": discs})
            model = mujoco.MjSpec.from_string(mjcf(params)).compile()
            data = mujoco.MjData(model)
            full, step, raw = [], [], []
            k = 0
            for _ in range(args.rounds):
                full.append(time_fmu(s, vr, k, args.steps, io=True))
                k += args.steps
                step.append(time_fmu(s, vr, k, args.steps, io=False))
                k += args.steps
                raw.append(time_mujoco(model, data, args.steps))
            s.terminate()
            s.freeInstance()

            def cell(xs):
                return f"{statistics.median(xs):7.1f} ({min(xs):.1f}..{max(xs):.1f})"

            ratio = [a / b for a, b in zip(full, raw, strict=True)]
            print(f"{discs:>5} {model.nv:>4} {cell(full):>22} {cell(step):>22} "
                  f"{cell(raw):>22} {statistics.median(ratio):>13.2f}x")
    print("target: fmu (set+step+get) <= 40 us at the default 5 discs per section")


if __name__ == "__main__":
    main()
