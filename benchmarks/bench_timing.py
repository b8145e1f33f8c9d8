"""Cost of the per-unit timing: the 20 s paper circle with no unit call timed, with the
sampled timing of ``Master.run`` (one tick in 8, the default) and with every call timed.

The three variants differ only in ``orchestrator.cosim.master.timed_ticks`` (which ticks
are timed, with what weight); runs are interleaved and the costs are medians of the
per-round differences to the untimed run (us per step).

    python benchmarks/bench_timing.py [--stop 20] [--repeats 5] [--inprocess]
"""

from __future__ import annotations

import argparse
import statistics

from bench_native import timed_run

from orchestrator.cosim import master

VARIANTS = {
    "none": lambda start, end, block=0: iter(()),
    "sampled": master.timed_ticks,
    "every tick": lambda start, end, block=0: ((k, 1) for k in range(start, end)),
}


def us_per_step(flavour: str, stop: float) -> float:
    return timed_run(flavour, stop) / round(stop / 1e-3) * 1e6  # the scenario's 1 ms step


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=20.0, help="simulated time per run (s)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--inprocess", action="store_true", help="in-process units, not native")
    args = ap.parse_args()
    flavour = "inprocess" if args.inprocess else "native"
    runs: dict[str, list[float]] = {k: [] for k in VARIANTS}
    original = master.timed_ticks
    try:
        for _ in range(args.repeats):
            for name, ticks in VARIANTS.items():
                master.timed_ticks = ticks
                runs[name].append(us_per_step(flavour, args.stop))
    finally:
        master.timed_ticks = original
    print(f"paper circle, {args.stop:g} s at 1 ms, {flavour}, median of {args.repeats}:")
    for name, v in runs.items():
        cost = statistics.median(a - b for a, b in zip(v, runs["none"], strict=True))
        print(f"  {name:12}{statistics.median(v):9.2f} us/step   timing cost {cost:+6.2f}")


if __name__ == "__main__":
    main()
