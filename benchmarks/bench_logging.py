"""Logging overhead (docs/design.md §9: at most 25 %): the paper loop, in-process units.

Runs the closed loop (path, plant, disturbance, ZNN controller via the Master) without sinks
and with both sinks (Rerun + MCAP, every tick), several times each, alternating, and prints
the medians side by side with the ratio and the file sizes.

    python benchmarks/bench_logging.py [--stop 5] [--repeats 5]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

from orchestrator.cosim.master import Master
from orchestrator.run.recording import make_run_info
from orchestrator.run.sinks import McapSink, RerunSink
from tests.paper_loop import paper_loop


def build(stop: float, step: float = 1e-3) -> Master:
    return paper_loop(stop, step)


def _cpu() -> float:
    """CPU time of this process (all threads) and its finished children, s."""
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(
        resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def run_once(stop: float, out: Path | None) -> tuple[float, float]:
    """(wall, cpu) seconds of one run, sinks opened and closed included."""
    m = build(stop)
    sinks = []
    c0 = _cpu()
    t0 = time.perf_counter()
    if out is not None:
        sinks = [RerunSink(out / "run.rrd"), McapSink(out / "run.mcap")]
        info = make_run_info(m, scenario_text="bench", package_version="bench")
        for s in sinks:
            s.open(info)
        m.sinks = sinks
    m.run()
    m.flush()
    for s in sinks:
        s.close(None)
    return time.perf_counter() - t0, _cpu() - c0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=5.0, help="sim time, s (step 1 ms)")
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        run_once(0.2, out)  # warm-up: imports, rerun's threads
        bare, logged = [], []
        for _ in range(a.repeats):  # alternate, so drifting machine load hits both alike
            bare.append(run_once(a.stop, None))
            logged.append(run_once(a.stop, out))
        sizes = {p.name: p.stat().st_size for p in sorted(out.iterdir())}
    mb, ml = (statistics.median(w for w, _ in x) for x in (bare, logged))
    cb, cl = (statistics.median(c for _, c in x) for x in (bare, logged))
    ticks = int(round(a.stop / 1e-3)) + 1
    print(f"loop: {a.stop:g} s sim at 1 ms ({ticks} ticks), in-process units, "
          f"{a.repeats} repeats, medians; load average {os.getloadavg()[0]:.2f} on "
          f"{os.cpu_count()} CPUs")
    print(f"{'':>10} {'no sinks':>10} {'both sinks':>11} {'ratio':>7}")
    print(f"{'wall':>10} {mb:9.3f}s {ml:10.3f}s {ml / mb:7.3f}")
    print(f"{'cpu':>10} {cb:9.3f}s {cl:10.3f}s {cl / cb:7.3f}   (all threads and children)")
    print("wall no sinks:   " + " ".join(f"{w:.3f}" for w, _ in bare))
    print("wall with sinks: " + " ".join(f"{w:.3f}" for w, _ in logged))
    for name, size in sizes.items():
        print(f"{name}: {size / 1e6:.2f} MB ({size / ticks:.0f} B/tick)")
    print(f"wall overhead {100 * (ml / mb - 1):.1f} % (target <= 25 %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
