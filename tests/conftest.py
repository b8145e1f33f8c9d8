"""Shared fixtures: the FMUs, built once per session (kept between sessions while unchanged).

The session runs with a temp folder of its own (``TMPDIR``, inherited by every subprocess),
so that at its end any temp folder of ours left in it is found and fails the session,
without counting other processes on the machine."""

from __future__ import annotations

import os
import re
import shutil
import signal
import tempfile
from pathlib import Path

import pytest

# A session started with Ctrl-C ignored (a background job of a non-interactive shell:
# `cmd &` in a script) passes that on to every process it starts, and the CLI rightly keeps
# ignoring it; the Ctrl-C tests need it as a terminal gives it.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# the prefixes of every temp file or folder the project and its tests make
OURS = re.compile(r"^(znn[-_]|\.?znn)")
# pytest-xdist workers inherit the controller's folder, and the controller checks it once
# every worker has finished (a worker's own exit status never reaches the session's)
XDIST_WORKER = "PYTEST_XDIST_WORKER" in os.environ
if XDIST_WORKER:
    SESSION_TMP = Path(os.environ["TMPDIR"])
else:
    SESSION_TMP = Path(tempfile.mkdtemp(prefix="pytest-znn-session-"))
    os.environ["TMPDIR"] = str(SESSION_TMP)
tempfile.tempdir = None  # gettempdir() reads TMPDIR again


def pytest_sessionfinish(session, exitstatus):
    if XDIST_WORKER:
        return
    left = sorted(p.name for p in SESSION_TMP.iterdir() if OURS.match(p.name))
    if left:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED
        print(f"\nerror: temp folders of ours left behind in {SESSION_TMP}: "
              + ", ".join(left))
    elif exitstatus == pytest.ExitCode.OK:  # kept on a failure, for its tmp_path folders
        shutil.rmtree(SESSION_TMP, ignore_errors=True)


def copy_builds(src: Path, dst: Path, subdirs=("",)) -> None:
    """Copy the FMUs built in ``src`` (and its ``subdirs``) into ``dst``, each with its
    source-hash file, so a build into ``dst`` finds them up to date and compiles nothing
    that ``src`` already has. The build's own check decides: a stale copy is rebuilt."""
    for sub in subdirs:
        for fmu in (src / sub).glob("*.fmu"):
            target = dst / sub / fmu.name
            target.parent.mkdir(parents=True, exist_ok=True)
            for f in (fmu, fmu.with_suffix(".sha256")):
                if f.is_file():
                    shutil.copy2(f, target.with_suffix(f.suffix))


@pytest.fixture(scope="session")
def fmu_dir(request, tmp_path_factory, project_fmus):
    """Folder with every REGISTRY FMU (native where the model has a C file); rebuilt only
    when the components' sources change (the project's up-to-date builds are copied in
    first: one compile of each model per session)."""
    from components.fmu.build import ensure_built

    cache = getattr(request.config, "cache", None)
    out = cache.mkdir("znn_fmus") if cache is not None else tmp_path_factory.mktemp("fmus")
    copy_builds(project_fmus, out)
    ensure_built(out_dir=out)
    return out


@pytest.fixture(scope="session")
def python_fmu_dir(fmu_dir):
    """The pythonfmu FMU of every REGISTRY model (``fmu_dir/python``), also for the models
    ``fmu_dir`` holds as native FMUs."""
    from components.fmu.build import PYTHON_SUBDIR, ensure_built

    out = fmu_dir / PYTHON_SUBDIR
    ensure_built(out_dir=out, flavour="python")
    return out


@pytest.fixture(scope="session")
def project_fmus():
    """Our FMUs in the project's fmus/ folder, for tests that check scenario text directly
    (check_scenario builds nothing; load_scenario builds first)."""
    from components.fmu.build import ensure_built
    from orchestrator.cosim.scenario import FMU_DIR

    ensure_built(out_dir=FMU_DIR)
    return FMU_DIR
