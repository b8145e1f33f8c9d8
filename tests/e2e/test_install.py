"""``pip install .`` (not editable), then ``znn-cosim`` from another folder: the bundled
scenarios ship inside the package and our FMUs are built into the user cache, never into
site-packages. About 20 s: a wheel build, a bare venv, one short run."""

from __future__ import annotations

import glob
import os
import shutil
import site
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SKIP = shutil.ignore_patterns(".git", ".venv", "fmus", "logs", "build", "dist", "*.egg-info",
                              ".pytest_cache", ".hypothesis", ".ruff_cache", "__pycache__")


def test_pip_install_then_run_from_another_folder(tmp_path):
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, symlinks=True, ignore=SKIP)  # keeps orchestrator/scenarios a link
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels),
                    str(src)], check=True, capture_output=True, timeout=300)
    venv = tmp_path / "venv"
    subprocess.run([getattr(sys, "_base_executable", sys.executable), "-m", "venv",
                    "--without-pip", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    venv_site = Path(subprocess.run(
        [str(py), "-c", "import site; print(site.getsitepackages()[0])"],
        capture_output=True, text=True, check=True).stdout.strip())
    # the dependencies from this environment (a path in a .pth is not a site dir, so the
    # editable install of this checkout stays out of it); the package from the wheel
    (venv_site / "zz_deps.pth").write_text("\n".join(site.getsitepackages()) + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "-q",
                    "--no-deps", "--no-index", *glob.glob(str(wheels / "*.whl"))],
                   check=True, capture_output=True, timeout=300)
    work = tmp_path / "work"
    work.mkdir()
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "cache")}
    env.pop("PYTHONPATH", None)

    def znn(*args):
        return subprocess.run([str(venv / "bin" / "znn-cosim"), *args], cwd=work, env=env,
                              capture_output=True, text=True, timeout=600)

    where = subprocess.run([str(py), "-c", "import orchestrator; print(orchestrator.__file__)"],
                           cwd=work, env=env, capture_output=True, text=True)
    assert where.stdout.startswith(str(venv_site)), where  # the installed copy runs
    versions = subprocess.run(  # runs read the version without the metadata: the same one
        [str(py), "-c", "from importlib.metadata import version; "
         "from orchestrator.run.runner import package_version; "
         "print(version('znn-cosim'), package_version())"],
        cwd=work, env=env, capture_output=True, text=True)
    installed, ours = versions.stdout.split()
    assert installed == ours != "", versions
    proc = znn("run", "--stop-time", "0.05", "-q", "--no-rerun", "--no-mcap")
    assert proc.returncode == 0, proc.stderr
    assert "status                   ok" in proc.stdout
    runs = list((work / "logs").glob("paper_circle_causal-*"))  # the default scenario
    assert len(runs) == 1 and (runs[0] / "summary.json").is_file()
    cache = tmp_path / "cache" / "znn-cosim" / "fmus"
    assert {p.name for p in cache.glob("*.fmu")} >= {"CabinRobot.fmu", "CausalZnnController.fmu",
                                                      "Path.fmu", "Disturbance.fmu"}
    assert not list(venv_site.rglob("*.fmu")), "FMUs written into site-packages"
    proc = znn("validate", "paper_clover")
    assert proc.returncode == 0 and "valid (4 components" in proc.stdout, proc.stderr
    proc = znn("build")
    assert proc.returncode == 0 and str(cache) in proc.stdout, proc.stdout
