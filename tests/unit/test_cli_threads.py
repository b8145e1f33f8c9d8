"""The CLI runs numpy's OpenBLAS on one thread unless the user set otherwise: its worker
threads spin after numpy loads, on the core the writer child and sweep workers need. Each
case runs in a fresh process (a thread pool starts when numpy loads, once per process)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
THREADS_AFTER_NUMPY = """
import os, sys
from orchestrator import cli
if sys.argv[1] == "cli":
    try:
        cli.main(["--help"])
    except SystemExit:
        pass
import numpy
print(len(os.listdir("/proc/self/task")), os.environ.get("OPENBLAS_NUM_THREADS"))
"""

pytestmark = [
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc/self/task"),
    pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="one core: OpenBLAS starts no pool"),
]


def threads_after_numpy(how: str, **env: str) -> tuple[int, str]:
    clean = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS",
                                                             "OMP_NUM_THREADS")}
    proc = subprocess.run([sys.executable, "-c", THREADS_AFTER_NUMPY, how], cwd=ROOT,
                          env={**clean, **env}, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    count, value = proc.stdout.split()[-2:]
    return int(count), value


def test_numpy_alone_starts_a_thread_pool():  # what the CLI prevents: the test can fail
    count, value = threads_after_numpy("plain")
    assert count > 1 and value == "None"


def test_the_cli_loads_numpy_with_one_blas_thread():
    assert threads_after_numpy("cli") == (1, "1")


def test_a_users_own_setting_is_kept():
    count, value = threads_after_numpy("cli", OPENBLAS_NUM_THREADS="2")
    assert (count, value) == (2, "2")
