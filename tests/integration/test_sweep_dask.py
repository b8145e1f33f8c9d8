"""Sweeps on a Dask distributed cluster: the same table as the local process pool, with
the scenario and FMUs shipped to the workers inside the cases."""

from __future__ import annotations

import csv
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest

from orchestrator.cli import main
from orchestrator.cosim.scenario import FMU_DIR, load_scenario
from orchestrator.studies.sweep import SweepSpec, bundle_cases, run_cases, run_on_dask, table

ROOT = Path(__file__).resolve().parents[2]

distributed = pytest.importorskip("distributed")

STOP = 0.2  # s


def shipped(path) -> bool:
    """Inside a private bundle folder of a worker process (not the project's files)."""
    from orchestrator.studies.sweep.cases import BUNDLE_PREFIX

    tmp = Path(tempfile.gettempdir())
    return any(p.name.startswith(BUNDLE_PREFIX) and p.parent == tmp for p in Path(path).parents)


def numbers(rows):
    """The rows without the wall time (the only thing allowed to vary)."""
    return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in rows]


@pytest.fixture(scope="module")
def spec(project_fmus):
    return SweepSpec(scenario="paper_circle_causal", stop_time=STOP,
                     axes={"controller.gamma": [3.0, 10.0],
                           "controller.activation": ["laf", "psaf"]})


def test_bundle_unpacks_the_scenario_with_its_own_fmus(spec):
    [case, *_] = bundle_cases(spec.expand())
    names = sorted(Path(rel).name for rel, _ in case.bundle.fmus)
    assert names == ["CabinRobot.fmu", "CausalZnnController.fmu", "Disturbance.fmu",
                     "Path.fmu"]
    path = case.bundle.unpack()
    assert shipped(path) and case.bundle.unpack() == path
    assert path.parents[1].stat().st_mode & 0o777 == 0o700  # private to this user
    sc = load_scenario(path, build=False)
    for comp in sc.components.values():
        assert comp.fmu.is_relative_to(path.parents[1].resolve())
        assert comp.fmu.read_bytes() == (FMU_DIR / comp.fmu.name).read_bytes()
    # this process would remove it at its exit, which comes after the session's leftover check
    shutil.rmtree(path.parents[1])


def test_a_process_removes_its_bundle_folder_when_it_exits(spec):
    code = ("from orchestrator.studies.sweep import SweepSpec, bundle_cases; "
            "[case, *_] = bundle_cases(SweepSpec(scenario='paper_circle_causal', "
            "stop_time=0.2).expand()); print(case.bundle.unpack())")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    path = Path(proc.stdout.strip())
    assert shipped(path), path
    assert not path.parents[1].exists()  # written, then removed at the child's exit


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as c:
        yield c


def test_dask_local_cluster_gives_the_process_pool_table(spec, cluster):
    with ProcessPoolExecutor(max_workers=2) as pool:
        local = run_cases(spec.expand(), executor=pool, progress=False)
    remote = run_on_dask(spec.expand(), cluster.scheduler_address, progress=False)
    assert all(r.ok for r in remote), [r.message for r in remote]
    assert numbers(table(remote)) == numbers(table(local))
    # the workers ran the shipped copies, not the project's files
    assert all(shipped(r.summary["scenario"]) for r in remote)
    assert len({r.summary["position_rmse_mm"] for r in remote}) == 4


def test_cli_sweep_on_a_scheduler(cluster, tmp_path, project_fmus):
    spec_file = tmp_path / "spec.toml"
    spec_file.write_text(f"""
scenario = "paper_circle_causal"
stop_time = {STOP}
[axes]
"controller.gamma" = [3.0, 10.0]
""")
    out = tmp_path / "out"
    assert main(["sweep", str(spec_file), "--scheduler", cluster.scheduler_address,
                 "--out", str(out), "-q"]) == 0
    with (out / "sweep.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [r["controller.gamma"] for r in rows] == ["3.0", "10.0"]
    assert all(r["status"] == "ok" for r in rows)
