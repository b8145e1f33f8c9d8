"""Run an exported .ssp under libcosimpy (libcosim, a C++ master) as a whole process.

    python benchmarks/libcosim_run.py NAME.ssp [--step 0.001] [--stop 20] [--rmse]

libcosim counts time in nanoseconds: the step and stop times are converted here (a step
of ``1e-3`` passed as is would truncate to 0 ns). With ``--rmse`` the path's ``Pd`` and
the plant's ``Pa`` position are observed every step and the position RMSE (mm) over
every sample, t = 0 included, is printed as JSON.
"""

from __future__ import annotations

import argparse
import json
import math

NS = 1_000_000_000


def run(ssp: str, step: float, stop: float, rmse: bool = False) -> dict:
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)  # its default prints every FMI call
    execution = CosimExecution.from_ssp_file(ssp, step_size=int(round(step * NS)))
    keep = [execution]  # every libcosim object stays referenced while the run lives
    n = int(round(stop / step))
    out: dict = {"steps": n}
    if not rmse:
        ok = execution.simulate_until(int(round(stop * NS)))
        out["ok"] = bool(ok)
        return out
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    vrs = {}
    for unit, port in (("path", "Pd"), ("plant", "Pa")):
        found = {v.name.decode(): v.reference
                 for v in execution.slave_variables(index[unit])}
        vrs[unit] = [found[f"{port}[{i}]"] for i in (1, 2, 3)]
    observer = CosimObserver.create_time_series(buffer_size=n + 2)
    keep.append(observer)
    execution.add_observer(observer)
    for unit, refs in vrs.items():
        for vr in refs:
            observer.start_time_series(index[unit], vr, CosimVariableType.REAL)
    out["ok"] = bool(execution.simulate_until(int(round(stop * NS))))
    cols = {}
    for unit, refs in vrs.items():
        cols[unit] = [observer.time_series_real_samples(index[unit], vr, 0, n + 2)[2]
                      for vr in refs]
    m = min(len(c) for cs in cols.values() for c in cs)
    sq = sum(sum((cols["plant"][k][i] - cols["path"][k][i]) ** 2 for k in range(3))
             for i in range(m))
    out.update(samples=m, position_rmse_mm=1e3 * math.sqrt(sq / m))
    del keep
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ssp")
    ap.add_argument("--step", type=float, default=1e-3, help="s")
    ap.add_argument("--stop", type=float, default=20.0, help="s")
    ap.add_argument("--rmse", action="store_true")
    args = ap.parse_args()
    print(json.dumps(run(args.ssp, args.step, args.stop, args.rmse)))


if __name__ == "__main__":
    main()
