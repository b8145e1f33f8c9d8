"""In-process cost of the paper's closed loop and its hot spots (a benchmark, not a test).

    python benchmarks/bench_inprocess.py [--repeats N] [--stop T]

Prints the median (and best) of N repeats, in us per call resp. per step, for
``forward(jacobian=True)``, ``forward()``, ``backbone()``, the ZNN law (``law()`` with its
memo cleared, i.e. one SVD-based J^+ per call), and the 4-unit in-process loop (path,
plant, noise, ZNN with PSAF) at h = 1 ms, plus the wall time of that loop. Machines are
noisy: read the medians, and compare runs on the same machine only.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from components import ZnnController
from components.robot.kinematics import ArmGeometry, backbone, forward
from tests.paper_loop import paper_loop


def per_call(fn, n: int, repeats: int) -> list[float]:
    """us per call of fn(), one figure per repeat of n calls."""
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        out.append((time.perf_counter() - t) / n * 1e6)
    return out


def report(name: str, values: list[float], unit: str) -> None:
    print(f"{name:34s} median {statistics.median(values):9.1f} {unit}   "
          f"best {min(values):9.1f} {unit}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--stop", type=float, default=2.0, help="loop stop time (s), h = 1 ms")
    args = ap.parse_args()
    geo = ArmGeometry()
    q = np.array([0.200, 0.210, 0.190, 0.205, 0.215, 0.185])
    att = np.array([0.01, -0.02, 0.03])
    kin = forward(q, att, geo)
    n = 2000
    report("forward(jacobian=True)", per_call(lambda: forward(q, att, geo, True), n,
                                              args.repeats), "us/call")
    report("forward()", per_call(lambda: forward(q, att, geo), n, args.repeats), "us/call")
    report("backbone(kin=...)", per_call(lambda: backbone(q, att, geo, 11, kin=kin), n,
                                         args.repeats), "us/call")

    ctrl = ZnnController()
    params = {p.name: p.coerce(p.start) for p in ZnnController.ports if p.kind.value == "parameter"}
    state = ctrl.initial_state(params)
    rng = np.random.default_rng(0)
    inputs = {name: rng.normal(scale=1e-2, size=5) for name in ("Pd", "Pa", "Pd_dot", "zeta")}

    def law():
        ctrl._law = ctrl._pinv = None  # measure the computation, not the memo
        ctrl.law(0.0, state, inputs, params)
    report("ZNN law (SVD J^+ + PSAF)", per_call(law, n, args.repeats), "us/call")

    steps, walls = 0, []
    for _ in range(args.repeats):
        m = paper_loop(args.stop, params={"controller": {"activation": "psaf"}})
        t = time.perf_counter()
        m.run()
        walls.append(time.perf_counter() - t)
        steps = m.n_steps
    report(f"in-process loop ({steps} steps)", [w / steps * 1e6 for w in walls], "us/step")
    report("  wall for the same run", [w * 1e3 for w in walls], "ms")
    med = statistics.median(walls) / steps
    print(f"  -> a 20 s paper run (20000 steps) takes ~{med * 20000:.2f} s in-process")


if __name__ == "__main__":
    main()
