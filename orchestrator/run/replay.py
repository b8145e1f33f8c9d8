"""Replay a logged run in the Rerun viewer: ``replay(run_dir) -> exit code``.

Opens ``run_dir/run.rrd`` (or the .rrd passed directly) in the native viewer, using the
``rerun`` executable next to this Python (the venv's), else ``python -m rerun``. Without a
display (Linux with neither DISPLAY nor WAYLAND_DISPLAY) it prints how to open the file
elsewhere instead, and returns 0 (nothing failed; there is just no screen here).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

EXIT_MISSING = 2


def rrd_path(run_dir: str | Path) -> Path:
    p = Path(run_dir)
    return p if p.suffix == ".rrd" else p / "run.rrd"


def rerun_command() -> list[str]:
    """The viewer command: the venv's ``rerun`` script, else ``python -m rerun``."""
    exe = Path(sys.executable).parent / ("rerun.exe" if os.name == "nt" else "rerun")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("rerun")
    if found:
        return [found]
    return [sys.executable, "-m", "rerun"]


def has_display(env: dict[str, str] | None = None) -> bool:
    env = os.environ if env is None else env
    if sys.platform.startswith("linux"):
        return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))
    return True  # macOS and Windows always have a window server for a desktop session


def headless_message(rrd: Path) -> str:
    mcap = rrd.with_suffix(".mcap")
    lines = [
        f"No display here (DISPLAY and WAYLAND_DISPLAY are unset), so the viewer is not "
        f"opened. The recording is {rrd}.",
        "Open it on a machine with a screen (pip install rerun-sdk==0.41.*):",
        f"    rerun {rrd}",
        "or serve it to a browser from here and open the printed URL (forward the ports "
        "9090 and 9876 if remote):",
        f"    rerun --web-viewer {rrd}",
        "or render a screenshot headless:",
        f"    xvfb-run -a rerun --renderer vulkan --screenshot-to shot.png {rrd}",
    ]
    if mcap.exists():
        lines.append(f"The MCAP log {mcap} opens in Foxglove or `rerun {mcap}`.")
    return "\n".join(lines)


def replay(run_dir: str | Path, *, wait: bool = True) -> int:
    """Open the run's .rrd in the Rerun viewer; returns an exit code.

    0: the viewer ran (and exited normally, with ``wait``), or no display and the
    instructions were printed; 2: no recording at ``run_dir``; otherwise the viewer's code.
    """
    rrd = rrd_path(run_dir)
    if not rrd.is_file():
        print(f"replay: no recording at {rrd}", file=sys.stderr)
        return EXIT_MISSING
    if not has_display():
        print(headless_message(rrd))
        return 0
    cmd = [*rerun_command(), str(rrd)]
    try:
        proc = subprocess.Popen(cmd)
    except OSError as exc:
        print(f"replay: could not start the viewer ({' '.join(cmd)}): {exc}", file=sys.stderr)
        return 1
    if not wait:
        return 0
    try:
        return proc.wait()
    except KeyboardInterrupt:
        proc.terminate()
        return 130
