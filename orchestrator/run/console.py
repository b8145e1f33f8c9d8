"""How a run's summary and its per-unit timing print on the console (units in the text)."""

from __future__ import annotations

import sys


def print_summary(summary: dict) -> None:
    """Status and steps; the tracking figures where the scenario declares [tracking];
    min, max and final of each recorded port when there are few (all are in summary.json);
    wall time per unit; plausibility warnings on stderr."""
    rows = [
        ("status", (summary.get("terminated") or f"{summary.get('status')}") + (
            f" ({len(summary['warnings'])} plausibility warning(s), below)"
            if summary.get("warnings") else "")),
        ("steps", summary.get("steps")),
    ]
    if "position_rmse_mm" in summary:
        rows += [
            ("position RMSE", fmt_value(summary.get("position_rmse_mm"), "mm")),
            ("orientation RMSE", fmt_value(summary.get("orientation_rmse_rad"), "rad")),
            ("max position error", fmt_value(summary.get("position_max_mm"), "mm")
             + (f" (after t = {summary['transient_s']:g} s: "
                f"{fmt_value(summary['position_max_after_transient_mm'], 'mm')})"
                if summary.get("position_max_after_transient_mm") is not None else "")),
            ("max orientation error", fmt_value(summary.get("orientation_max_rad"), "rad")),
        ]
    if "bellow_min_mm" in summary:
        rows.append(("bellow range", f"{fmt_value(summary.get('bellow_min_mm'), '')}.."
                                     f"{fmt_value(summary.get('bellow_max_mm'), 'mm')}"))
    if summary.get("saturated_fraction") is not None:
        rows.append(("bellows on a limit", f"{summary['saturated_fraction']:.1%} of the time"))
    if "base_displacement_max_mm" in summary:
        rows.append(("base displacement (max)",
                     fmt_value(summary.get("base_displacement_max_mm"), "mm")))
    rows.append(("wall time", fmt_value(summary.get("wall_time_s"), "s")))
    if summary.get("executor"):
        rows.append(("executor", summary["executor"] + (f" ({summary['executor_reason']})"
                                                        if summary.get("executor_reason")
                                                        else "")))
    for name, value in rows:
        print(f"  {name:<24} {value}")
    print_signals(summary.get("signals") or {}, tracked="position_rmse_mm" in summary)
    for key, value in list((summary.get("strings") or {}).items())[:SIGNAL_ROWS]:
        print(f"    {key:<22} final {value!r} (String)")
    print_timing(summary.get("unit_timing"))
    for w in summary.get("warnings") or []:
        print(f"warning: {w}", file=sys.stderr)


SIGNAL_ROWS = 12  # ports printed when the scenario declares no tracking


def print_signals(signals: dict, tracked: bool) -> None:
    """Min, max and final per recorded port (up to SIGNAL_ROWS; every element of a vector
    port in brackets); only a count when tracking figures were printed."""
    if not signals:
        return
    if tracked or len(signals) > SIGNAL_ROWS:
        print(f"  {'recorded ports':<24} {len(signals)} (min, max and final of each in "
              "summary.json)")
        if tracked:
            return
    print(f"  {'port':<24} {'min':>12} {'max':>12} {'final':>12}")
    for key, fig in list(signals.items())[:SIGNAL_ROWS]:
        cols = [_compact(fig[k]) for k in ("min", "max", "final")]
        print(f"    {key:<22} {cols[0]:>12} {cols[1]:>12} {cols[2]:>12}")


def _compact(v) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(f"{x:.4g}" for x in v[:3]) + (", ..]" if len(v) > 3 else "]")
    return f"{v:.6g}"


def print_timing(timing: dict | None) -> None:
    """The per-unit wall-time table of a summary's ``unit_timing``."""
    if not timing:
        return
    print(f"  {'wall time per unit':<24} {'doStep':>9} {'get':>9} {'set':>9} {'share':>7}")
    for unit, t in timing.items():
        cols = [f"{t[k]:8.3f}s" if k in t else f"{'':9}" for k in ("doStep_s", "get_s", "set_s")]
        share = f"{100 * t['share']:6.1f}%" if t.get("share") is not None else "    n/a"
        print(f"    {unit:<22} {' '.join(cols)} {share}")


def fmt_value(v, unit):
    return "n/a" if v is None else f"{v:.6g} {unit}".rstrip()
