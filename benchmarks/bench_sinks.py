"""The sinks' own cost, without the FMUs: the paper circle is run once through its FMUs
(history kept), then its signal blocks are fed to each sink as the master does (500 ticks
at a time, from a reused buffer), several times; prints the median wall time, the CPU time
of the calling (simulation) thread and of the process (which adds Rerun's own threads).

The CPU times are steadier than wall times on a loaded machine, and the minimum over
repeats steadier still, so this is the benchmark for the sinks' per-block overhead;
``bench_logging.py`` gives what they add to a run.

    python benchmarks/bench_sinks.py [--stop 20] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestrator.cosim.master import Master  # noqa: E402
from orchestrator.cosim.scenario import load_scenario  # noqa: E402
from orchestrator.run.recording import make_run_info  # noqa: E402
from orchestrator.run.session import Simulation  # noqa: E402
from orchestrator.run.sinks.mcap_sink import McapSink  # noqa: E402
from orchestrator.run.sinks.rerun_sink import RerunSink  # noqa: E402

SINKS = {"mcap": lambda out: McapSink(out / "run.mcap"),
         "rerun": lambda out: RerunSink(out / "run.rrd")}


def feed(make, info, rows: np.ndarray, out: Path) -> tuple[float, float, float]:
    """(wall, calling-thread CPU, process CPU) in s of open, every block, close."""
    sink = make(out)
    buf = np.empty((Master.flush_every, rows.shape[1]))
    t0, c0, p0 = time.perf_counter(), time.thread_time(), time.process_time()
    sink.open(info)
    for k in range(0, len(rows), Master.flush_every):
        block = buf[:len(rows[k:k + Master.flush_every])]
        block[:] = rows[k:k + Master.flush_every]
        sink.write(k, block)
    sink.close(None)
    return time.perf_counter() - t0, time.thread_time() - c0, time.process_time() - p0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=20.0, help="sim time, s (step 1 ms)")
    ap.add_argument("--repeats", type=int, default=5)
    a = ap.parse_args(argv)
    sc = load_scenario(ROOT / "scenarios" / "paper_circle.toml", stop_time=a.stop)
    with Simulation(sc, keep_results=True) as sim:
        sim.run()
        rows = np.array(sim.master.results)
        info = make_run_info(sim.master, scenario_text=sc.text)
    res: dict[str, list] = {k: [] for k in SINKS}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        for make in SINKS.values():  # warm-up: imports, rerun's threads
            feed(make, info, rows[:1000], out)
        for _ in range(a.repeats):
            for k, make in SINKS.items():
                res[k].append(feed(make, info, rows, out))
    print(f"{len(rows)} ticks x {rows.shape[1]} signals, {a.repeats} repeats: median (min) s")
    for k, v in res.items():
        w, t, p = (f"{statistics.median(x[i] for x in v):.3f} ({min(x[i] for x in v):.3f})"
                   for i in range(3))
        print(f"{k:>6}: wall {w}, calling-thread CPU {t}, process CPU {p}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
