"""Logging overhead (docs/design.md §9): the paper circle through its FMUs, as ``znn-cosim
run`` does it (``orchestrator.run.runner.execute``: sinks, summary, summary.json), with no
sinks, with each sink and with both, alternating, several times each; prints the median wall
and CPU times, the overhead against no sinks and the file sizes.

Targets: both sinks add at most 25 % to the run without them; each file at most 15 MB for
the 20 s run with every signal at every tick.

    python benchmarks/bench_logging.py [--stop 20] [--repeats 3] [--fmu-dir DIR]
                                       [--only both] [--signals 'plant.[!b]*,path.*']

``--fmu-dir`` runs the FMUs of another folder (e.g. freshly built native ones) in place of
``fmus/``. ``--signals`` logs a subset (``[logging] signals`` globs) instead of every signal.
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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from orchestrator.cosim.scenario import check_scenario  # noqa: E402
from orchestrator.run.runner import execute  # noqa: E402
from orchestrator.run.session import Simulation  # noqa: E402

SCENARIO = ROOT / "scenarios" / "paper_circle.toml"
CONFIGS = {"none": (False, False), "mcap": (False, True), "rerun": (True, False),
           "both": (True, True)}


def _cpu() -> float:
    """CPU time of this process (all threads) and of its finished children (the writer
    process), s."""
    return sum(r.ru_utime + r.ru_stime for r in (resource.getrusage(resource.RUSAGE_SELF),
                                                 resource.getrusage(resource.RUSAGE_CHILDREN)))


def run_once(text: str, stop: float, config: str, out: Path) -> tuple[float, float, dict]:
    """(wall, cpu, file sizes) of one run: execute() with the sinks opened and closed."""
    sc = check_scenario(text, SCENARIO, stop_time=stop)
    rerun, mcap = CONFIGS[config]
    with Simulation(sc) as sim:
        for p in out.glob("run.*"):
            p.unlink()
        c0, t0 = _cpu(), time.perf_counter()
        result = execute(sim, out, rerun=rerun, mcap=mcap)
        wall, cpu = time.perf_counter() - t0, _cpu() - c0
    assert result.ok, result.error
    return wall, cpu, {p.name: p.stat().st_size for p in sorted(out.glob("run.*"))}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=20.0, help="sim time, s (step 1 ms)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--fmu-dir", type=Path, help="folder of the FMUs to run instead of fmus/")
    ap.add_argument("--only", help="comma-separated subset of " + ", ".join(CONFIGS))
    ap.add_argument("--signals", help="comma-separated globs of the ports to log "
                                      "(default: every signal)")
    a = ap.parse_args(argv)
    configs = [c for c in CONFIGS if a.only is None or c in a.only.split(",")]
    if "none" not in configs:
        configs.insert(0, "none")
    text = SCENARIO.read_text()
    if a.fmu_dir is not None:
        text = text.replace('"../fmus/', f'"{a.fmu_dir.resolve()}/')
    if a.signals:
        globs = ", ".join(f'"{g}"' for g in a.signals.split(","))
        text = text.replace("[logging]\n", f"[logging]\nsignals = [{globs}]\n", 1)
    times: dict[str, list[tuple[float, float]]] = {c: [] for c in configs}
    sizes: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        run_once(text, 0.2, "both", out)  # warm-up: imports, rerun's threads
        for _ in range(a.repeats):  # alternate, so drifting machine load hits all alike
            for c in configs:
                wall, cpu, sz = run_once(text, a.stop, c, out)
                times[c].append((wall, cpu))
                sizes[c] = sz
    ticks = int(round(a.stop / 1e-3)) + 1
    print(f"paper circle, {a.stop:g} s sim at 1 ms ({ticks} ticks), "
          f"{'signals ' + a.signals if a.signals else 'every signal'} at every "
          f"tick, FMUs from {a.fmu_dir or 'fmus/'}; {a.repeats} repeats, medians; load "
          f"average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    base_w = statistics.median(w for w, _ in times["none"])
    base_c = statistics.median(c for _, c in times["none"])
    print(f"{'sinks':>6} {'wall s':>8} {'+wall':>7} {'cpu s':>8} {'+cpu':>7}  files")
    for c in configs:
        w = statistics.median(x for x, _ in times[c])
        u = statistics.median(x for _, x in times[c])
        files = ", ".join(f"{k} {v / 1e6:.2f} MB ({v / a.stop / 1e6:.2f} MB/s sim)"
                          for k, v in sizes[c].items())
        print(f"{c:>6} {w:8.3f} {100 * (w / base_w - 1):6.1f}% {u:8.3f} "
              f"{100 * (u / base_c - 1):6.1f}%  {files}")
    for c in configs:
        print(f"wall {c:>6}: " + " ".join(f"{w:.3f}" for w, _ in times[c]))
    # a load burst hits the runs of one repeat alike: the ratio within each repeat
    paired = {c: statistics.median(w / n for (w, _), (n, _) in zip(times[c], times["none"],
                                                                   strict=True))
              for c in configs if c != "none"}
    print("added wall, median of the ratios within a repeat: " + ", ".join(
        f"{c} {100 * (r - 1):.1f}%" for c, r in paired.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
