"""The README's first command on a machine without a C compiler: ``znn-cosim run`` builds
the native FMUs with the ``ziglang`` package (a dependency) and says so, one line per FMU.

The project is copied to a fresh folder (so its ``fmus/`` is empty and every FMU the
default scenario names gets built) and run in a subprocess whose PATH holds only the
environment's scripts (no ``cc``) and with ``CC`` unset. The first zig build fills zig's
own cache (about 20 s here); later ones take seconds.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_FMUS = ("Path", "CabinRobot", "Disturbance", "CausalZnnController")


@pytest.fixture
def project_copy(tmp_path):
    dest = tmp_path / "project"
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for folder in ("components", "orchestrator", "scenarios"):
        shutil.copytree(ROOT / folder, dest / folder, symlinks=True, ignore=ignore)
    shutil.copy2(ROOT / "pyproject.toml", dest / "pyproject.toml")
    return dest


def test_run_builds_the_fmus_with_zig_when_there_is_no_cc(project_copy, tmp_path):
    scripts = Path(sys.executable).parent
    env = {k: v for k, v in os.environ.items() if k != "CC"}
    env.update(PATH=str(scripts), PYTHONPATH=str(project_copy), RERUN_ANALYTICS="0")
    assert shutil.which("cc", path=env["PATH"]) is None
    assert shutil.which("znn-cosim", path=env["PATH"]) is not None
    r = subprocess.run(["znn-cosim", "run", "--stop-time", "0.1", "--out",
                        str(tmp_path / "run")], cwd=project_copy, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    lines = [ln for ln in r.stderr.splitlines() if ": built" in ln]
    fmus = project_copy / "fmus"
    assert sorted(lines) == sorted(f"{fmus / n}.fmu: built (native, linux64 by zig cc)"
                                   for n in DEFAULT_FMUS), r.stderr[-3000:]
    for name in DEFAULT_FMUS:
        with zipfile.ZipFile(fmus / f"{name}.fmu") as z:
            binary = z.read(f"binaries/linux64/{name}.so")
        # zig's clang and LLD sign the binary; the system gcc would leave "GCC: (...)"
        assert b"Linker: LLD" in binary and b"GCC: (" not in binary, name
    assert (tmp_path / "run" / "summary.json").is_file()
