"""Wall time of the whole paper reproduction (docs/design.md §9: 30 s or less on 2 cores).

Runs ``znn-cosim paper`` (every run: Tables 2-3, clover, the h = 0.5 ms check and the
fixed-J ablation, then tables, figures and the report) as a subprocess, ``--repeats`` times,
and prints each wall time and the median.

    python benchmarks/bench_paper.py [--repeats 3] [--inprocess] [--quick]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S = 30.0


def time_paper(extra: list[str]) -> tuple[float, dict[str, float]]:
    """One ``znn-cosim paper`` into a fresh temporary folder: wall time (s), and the summed
    wall time of the runs per variant (worker-seconds, from runs.json)."""
    with tempfile.TemporaryDirectory() as out:
        cmd = [sys.executable, "-m", "orchestrator.cli", "paper", "--out", out, "-q", *extra]
        start = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - start
        per_variant: dict[str, float] = {}
        for row in json.loads((Path(out) / "runs.json").read_text()):
            per_variant[row["variant"]] = per_variant.get(row["variant"], 0.0) + row["wall_time_s"]
        return wall, per_variant


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--inprocess", action="store_true", help="no FMUs")
    parser.add_argument("--quick", action="store_true", help="1 s runs (smoke test)")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    extra = ["--workers", str(args.workers)]
    extra += ["--inprocess"] if args.inprocess else []
    extra += ["--quick"] if args.quick else []
    times = []
    for i in range(args.repeats):
        wall, per_variant = time_paper(extra)
        times.append(wall)
        parts = ", ".join(f"{k} {v:.1f}" for k, v in per_variant.items())
        print(f"repeat {i + 1}/{args.repeats}: {wall:.1f} s wall; worker-seconds per variant: "
              f"{parts} (main = Tables 2-3 + clover)", flush=True)
    median = statistics.median(times)
    mode = "in-process" if args.inprocess else "FMUs"
    print(f"znn-cosim paper ({mode}{', quick' if args.quick else ''}, {args.workers} workers): "
          f"median {median:.1f} s over {len(times)} run(s); target <= {TARGET_S:g} s "
          f"({'met' if median <= TARGET_S else 'not met'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
