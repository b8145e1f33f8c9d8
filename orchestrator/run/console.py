"""How a run's summary and its per-unit timing print on the console (units in the text)."""

from __future__ import annotations

import sys


def print_summary(summary: dict) -> None:
    rows = [
        ("status", (summary.get("terminated") or f"{summary.get('status')}") + (
            f" ({len(summary['warnings'])} plausibility warning(s), below)"
            if summary.get("warnings") else "")),
        ("steps", summary.get("steps")),
        ("position RMSE", fmt_value(summary.get("position_rmse_mm"), "mm")),
        ("orientation RMSE", fmt_value(summary.get("orientation_rmse_rad"), "rad")),
        ("max position error", fmt_value(summary.get("position_max_mm"), "mm")
         + (f" (after t = {summary['transient_s']:g} s: "
            f"{fmt_value(summary['position_max_after_transient_mm'], 'mm')})"
            if summary.get("position_max_after_transient_mm") is not None else "")),
        ("max orientation error", fmt_value(summary.get("orientation_max_rad"), "rad")),
        ("bellow range", f"{fmt_value(summary.get('bellow_min_mm'), '')}.."
                         f"{fmt_value(summary.get('bellow_max_mm'), 'mm')}"),
        ("bellows on a limit", "n/a" if summary.get("saturated_fraction") is None
         else f"{summary['saturated_fraction']:.1%} of the time"),
        ("base displacement (max)", fmt_value(summary.get("base_displacement_max_mm"), "mm")),
        ("wall time", fmt_value(summary.get("wall_time_s"), "s")),
    ]
    for name, value in rows:
        print(f"  {name:<24} {value}")
    print_timing(summary.get("unit_timing"))
    for w in summary.get("warnings") or []:
        print(f"warning: {w}", file=sys.stderr)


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
