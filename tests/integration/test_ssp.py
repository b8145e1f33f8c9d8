"""SSP 1.0 in and out: our export is a compliant archive that round-trips to the same
wiring and parameters, goes through the same checks as TOML, and runs under ecospy from the
.ssp file alone with the tracking of our own master.

STOP: 2 s of the 20 s causal circle (as in test_ecospy.py: the full circle takes about 40 s
per master here)."""

from __future__ import annotations

import json
import zipfile
from dataclasses import astuple
from pathlib import Path

import numpy as np
import pytest

from orchestrator.cli import main
from orchestrator.cosim.scenario import ScenarioError, check_scenario, load_scenario
from orchestrator.cosim.scenario.ssp import base_unit, ssp_to_toml, write_ssp
from orchestrator.run.export import export_ssp
from orchestrator.run.session import Simulation, summarize
from tests.ecospy_loader import load_ecospy

STOP = 2.0  # s
pyssp = pytest.importorskip("pyssp_standard")


@pytest.fixture(scope="module")
def causal(project_fmus):
    return load_scenario("paper_circle_causal", stop_time=STOP)


@pytest.fixture(scope="module")
def archive(causal, tmp_path_factory):
    return export_ssp(causal, tmp_path_factory.mktemp("ssp") / "paper_circle_causal.ssp")


def compliance_problems(path: Path) -> list[str]:
    """pyssp-standard's compliance check (the SSD and every SSV against the SSP 1.0
    schemas) and its connection check; [] when the archive passes."""
    problems = []
    with pyssp.SSP(path, mode="r") as ssp:
        for doc in [ssp.system_structure, *ssp.ssv]:
            try:
                doc.__check_compliance__()
            except Exception as exc:  # xmlschema's validation errors
                problems.append(f"{doc.file_path.name}: {str(exc).splitlines()[0]}")
        problems += ssp.system_structure.check_connections()
    return problems


def test_archive_holds_fmus_ssd_and_ssv(archive, causal):
    names = zipfile.ZipFile(archive).namelist()
    assert "SystemStructure.ssd" in names
    for spec in causal.components.values():
        assert f"resources/{spec.fmu.name}" in names
    assert "resources/controller.ssv" in names


def test_archive_is_compliant(archive):
    assert compliance_problems(archive) == []


def test_round_trip_gives_the_same_wiring_and_parameters(archive, causal):
    with Simulation(causal) as sim:
        calibrated = sim.parameters
    back = load_scenario(archive)
    assert (back.start, back.stop, back.step) == (causal.start, causal.stop, causal.step)
    assert back.logging == causal.logging
    assert list(back.components) == list(causal.components)
    for name, spec in causal.components.items():
        got = back.components[name]
        assert got.info.model_name == spec.info.model_name
        assert got.fmu.read_bytes() == spec.fmu.read_bytes()
        assert got.parameters == calibrated[name]          # J0 included, bit for bit
    assert len([k for k in back.components["controller"].parameters if k.startswith("J0[")]) \
        == 30
    assert sorted(map(astuple, back.connections)) == sorted(map(astuple, causal.connections))
    assert back.order == causal.order and back.calibration is None


def test_units_reach_the_connectors(archive):
    with pyssp.SSP(archive, mode="r") as ssp:
        ssd = ssp.system_structure
        plant = next(e for e in ssd.system.elements if e.name == "plant")
        units = {c.name: c.type_.unit for c in plant.connectors}
        assert units["Pa[1]"] == "m" and units["Pa[4]"] == "rad" and units["qdot[1]"] == "m/s"
        assert {"m", "m/s", "rad"} <= set(ssd.units.units)


def test_base_units():
    assert base_unit("m/s2") == {"m": 1, "s": -2}
    assert base_unit("Hz") == {"s": -1} and base_unit("1/s") == {"s": -1}
    assert base_unit("1") == {} and base_unit("rad/m") == {"rad": 1, "m": -1}
    # the MuJoCo plant's forces, stiffnesses and dampings
    assert base_unit("N") == {"kg": 1, "m": 1, "s": -2}
    assert base_unit("N*s/m") == {"kg": 1, "s": -1}
    assert base_unit("N*m*s/rad") == {"kg": 1, "m": 2, "s": -1, "rad": -1}
    with pytest.raises(ValueError):
        base_unit("furlong")


def test_delayed_connections_are_refused(causal, tmp_path):
    text = causal.path.read_text().replace('"controller.qdot" = "plant.qdot"',
                                           '"controller.qdot" = { to = "plant.qdot", '
                                           'delayed = true }')
    sc = check_scenario(text, causal.path)
    with pytest.raises(ScenarioError, match="delayed: SSP 1.0 has no delayed connections"):
        write_ssp(sc, {}, tmp_path / "x.ssp")
    assert not (tmp_path / "x.ssp").exists()


def test_an_archive_gets_the_same_checks_and_messages(causal, tmp_path):
    """Bad values written straight into an archive fail with the TOML loader's messages."""
    params = {n: dict(s.parameters) for n, s in causal.components.items()}
    params["controller"].update(gamma=-1.0, p=0)
    bad = write_ssp(causal, params, tmp_path / "bad.ssp")
    with pytest.raises(ScenarioError) as from_ssp:
        load_scenario(bad)
    text = causal.path.read_text().replace("gamma = 5.0", "gamma = -1.0").replace(
        "p = 3\n", "p = 0\n")
    with pytest.raises(ScenarioError) as from_toml:
        check_scenario(text, causal.path, stop_time=STOP)
    assert from_ssp.value.problems == from_toml.value.problems
    assert any("gamma" in p for p in from_ssp.value.problems)


def test_not_an_archive(tmp_path):
    bogus = tmp_path / "bogus.ssp"
    bogus.write_text("not a zip")
    with pytest.raises(ScenarioError, match="not an SSP archive"):
        ssp_to_toml(bogus)


_ecospy = load_ecospy


def ecospy_from_ssp(path: Path, step: float, n_steps: int, read=()) -> dict:
    """Run archive ``path`` under ecospy from the file alone (its parameter set "default",
    the name pyssp-standard gives our SSVs); Pd and Pa at every communication point."""
    ecospy = _ecospy()
    pd = [f"path::Pd[{i}]" for i in range(1, 6)]
    pa = [f"plant::Pa[{i}]" for i in range(1, 6)]
    rows = []
    with ecospy.EcosSimulation(ssp_path=str(path), step_size=step) as sim:
        sim.init(0.0, "default")
        values = {r: sim.get_real(r) for r in read}
        rows.append([sim.get_real(v) for v in pd + pa])
        for _ in range(n_steps):
            sim.step()
            rows.append([sim.get_real(v) for v in pd + pa])
        sim.terminate()
    data = np.array(rows)
    return {"time": step * np.arange(len(rows)), "path.Pd": data[:, :5],
            "plant.Pa": data[:, 5:], "read": values}


def test_ecospy_applies_the_archives_parameters(causal, tmp_path):
    sc = load_scenario("paper_circle_causal", {"controller.gamma": 2.5, "path.size": 0.04},
                       stop_time=0.01)
    path = export_ssp(sc, tmp_path / "set.ssp")
    res = ecospy_from_ssp(path, sc.step, 1, read=("controller::gamma", "path::size"))
    assert res["read"] == {"controller::gamma": 2.5, "path::size": 0.04}


def test_done_when_causal_circle_runs_from_the_ssp_in_ecospy_and_ours(archive, causal,
                                                                      tmp_path):
    """Export, compliance check, ecospy from the .ssp alone, ``znn-cosim run NAME.ssp``:
    the position RMSEs agree within 10%."""
    assert compliance_problems(archive) == []
    theirs = summarize(ecospy_from_ssp(archive, causal.step, causal.n_steps))
    out = tmp_path / "run"
    assert main(["run", str(archive), "--out", str(out), "--no-rerun", "--no-mcap",
                 "-q"]) == 0
    ours = json.loads((out / "summary.json").read_text())
    assert ours["steps"] == causal.n_steps and ours["status"] == "ok"
    assert np.isfinite(theirs["position_rmse_mm"])
    assert theirs["position_rmse_mm"] == pytest.approx(ours["position_rmse_mm"], rel=0.10)
    print(f"position RMSE over {STOP} s: ecospy {theirs['position_rmse_mm']:.4f} mm, "
          f"ours {ours['position_rmse_mm']:.4f} mm")
