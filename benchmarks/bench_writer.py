"""One logged run from a host process with another thread (a Dask worker, a Jupyter kernel):
the 20 s paper circle through its FMUs, both sinks, every signal at every tick, with the
sinks in a writer child started by exec (what such a host gets, docs/design.md §6) or in
process. Time the whole process (the sinks' imports included) from outside:

    /usr/bin/time -f "%e s" python benchmarks/bench_writer.py --writer exec
    /usr/bin/time -f "%e s" python benchmarks/bench_writer.py --writer in-process

``--writer fork`` runs without the extra thread (a fork is only safe so), for comparison.
Prints the writer used and ``execute``'s own wall time (s, the run and the sinks' close).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--writer", choices=("exec", "in-process", "fork"), default="exec")
    ap.add_argument("--stop", type=float, default=20.0, help="sim time, s (step 1 ms)")
    a = ap.parse_args(argv)
    stop = threading.Event()
    if a.writer != "fork":
        threading.Thread(target=stop.wait, daemon=True).start()

    from orchestrator.run.runner import execute
    from orchestrator.run.session import Simulation

    try:
        with tempfile.TemporaryDirectory(prefix="znn-bench-") as tmp, \
                Simulation.load("paper_circle", stop_time=a.stop) as sim:
            result = execute(sim, Path(tmp), writer=a.writer, made_in_child=True)
    finally:
        stop.set()
    assert result.ok, result.error
    print(f"writer {result.summary['writer']}, execute {result.summary['wall_time_s']:.3f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
