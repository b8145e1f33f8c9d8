"""What a run would write and keep, against the free disk and memory (``validate``)."""

from __future__ import annotations

import os


def check_sizes(scenario) -> tuple[list[str], list[str]]:
    """What the run writes and would keep (lines), and problems: logs beyond the free disk."""
    import shutil

    from orchestrator.run.recording import log_estimate
    from orchestrator.run.runner import LOG_DIR

    est = log_estimate(scenario)
    logs = est["mcap"] + est["rrd"]
    where = LOG_DIR if LOG_DIR.exists() else LOG_DIR.parent
    free = shutil.disk_usage(where).free
    lines = [f"  logs: at most {human_size(logs)} ({est['logged_signals']} of {est['signals']} "
             f"signals, {est['logged_ticks']} logged ticks; run.mcap {human_size(est['mcap'])}, "
             f"run.rrd {human_size(est['rrd'])}); {human_size(free)} free at {where}"]
    memory = available_memory()
    note = f"; {human_size(memory)} of memory available" if memory else ""
    lines.append(f"  memory: a CLI run holds a window of ticks; keeping the whole history "
                 f"(Simulation keep_results=True) needs {human_size(est['results'])}{note}")
    problems = []
    if logs > free:
        problems.append(f"the logs would need {human_size(logs)} but {where} has "
                        f"{human_size(free)} free: log fewer ticks (--every N), fewer signals "
                        "([logging] signals = [...]) or none (--no-rerun --no-mcap)")
    if memory and est["results"] > memory:
        lines.append("  note: keep_results=True would not fit in memory here")
    return lines, problems


def human_size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000
    return f"{n:.3g} PB"


def available_memory() -> int | None:
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None
