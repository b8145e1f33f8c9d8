"""The sweep runner: parallel, deterministic, failures reported per row (through FMUs)."""

from __future__ import annotations

import csv
import json
from concurrent.futures import ProcessPoolExecutor

import pytest

from orchestrator.cli import main
from orchestrator.studies.sweep import SweepSpec, load_spec, run_cases, table

STOP = 0.2  # s


def numbers(rows):
    """The rows without the wall time (which is the only thing allowed to vary)."""
    return [{k: v for k, v in row.items() if k != "wall_time_s"} for row in rows]


@pytest.fixture(scope="module")
def spec():
    return SweepSpec(scenario="paper_circle", stop_time=STOP, series=("plant.Pa",), every=10,
                     axes={"controller.gamma": [3.0, 10.0],
                           "controller.activation": ["laf", "psaf"]})


@pytest.fixture(scope="module")
def results(spec):
    return run_cases(spec.expand(), workers=2, progress=False)


def test_every_point_of_the_product_runs(results):
    assert [r.case.swept for r in results] == [
        {"controller.gamma": g, "controller.activation": a}
        for g in (3.0, 10.0) for a in ("laf", "psaf")]
    assert all(r.ok for r in results), [r.message for r in results]
    for r in results:
        assert r.summary["steps"] == round(STOP / 1e-3)
        assert r.series["plant.Pa"].shape == (21, 5)      # 201 samples, every 10th kept
    rmse = {tuple(r.case.swept.values()): r.summary["position_rmse_mm"] for r in results}
    assert rmse[(10.0, "laf")] < rmse[(3.0, "laf")]      # the swept value reached the run


def test_same_spec_same_numbers_on_another_executor(spec, results):
    with ProcessPoolExecutor(max_workers=1) as pool:
        again = run_cases(spec.expand(), executor=pool, progress=False)
    assert numbers(table(again)) == numbers(table(results))


def test_step_override_reaches_the_run():
    [result] = run_cases(SweepSpec(scenario="paper_circle", stop_time=STOP, step=2e-3,
                                   inprocess=True).expand(), workers=1, progress=False)
    assert result.ok and result.summary["steps"] == round(STOP / 2e-3)


def test_cli_reports_a_failing_point_without_losing_the_others(tmp_path):
    spec_file = tmp_path / "spec.toml"
    spec_file.write_text(f"""
scenario = "paper_circle"
stop_time = {STOP}
[set]
"controller.activation" = "laf"
[axes]
"controller.gamma" = [5.0, -1.0]
[[cases]]
name = "quiet"
[[cases]]
name = "sine"
set = {{ "noise.kind" = "sinusoidal" }}
""")
    assert load_spec(spec_file).axes == {"controller.gamma": [5.0, -1.0]}
    assert main(["sweep", str(spec_file), "--out", str(tmp_path / "out"), "-q"]) == 1
    rows = json.loads((tmp_path / "out" / "sweep.json").read_text())
    with (tmp_path / "out" / "sweep.csv").open() as f:
        assert len(list(csv.DictReader(f))) == len(rows) == 4
    by_case = {r["case"]: r for r in rows}
    for name in ("quiet", "sine"):
        good = by_case[f"{name},controller.gamma=5.0"]
        bad = by_case[f"{name},controller.gamma=-1.0"]
        assert good["status"] == "ok" and good["position_rmse_mm"] > 0
        assert bad["status"] == "error" and "gamma" in bad["message"]
        assert bad["position_rmse_mm"] is None
    assert (by_case["sine,controller.gamma=5.0"]["position_rmse_mm"]      # the case's [set]
            != by_case["quiet,controller.gamma=5.0"]["position_rmse_mm"])  # reached the run


def test_bundled_sweep_spec_expands_to_table_2():
    from orchestrator.cosim.scenario import SCENARIO_DIR
    from orchestrator.studies.sweep import load_spec

    spec = load_spec(SCENARIO_DIR / "sweeps" / "gamma_activation.toml")
    cases = spec.expand()
    assert len(cases) == 8
    assert {c.overrides["controller.gamma"] for c in cases} == {1.0, 3.0, 5.0, 10.0}


def test_fmus_named_by_several_scenarios_are_checked_once_a_batch(monkeypatch):
    """build_fmus_once checks each FMU once however many scenarios name it, every FMU
    of every scenario is checked, and the next batch checks them all again (an FMU
    changed in between is not taken for fresh)."""
    import components.fmu.build as fmu_build
    from orchestrator.studies.paper.cases import all_cases
    from orchestrator.studies.sweep.cases import build_fmus_once

    calls: list[str] = []
    real = fmu_build.ensure_built

    def ensure_built(names=None, *args, **kwargs):
        calls.extend(names)
        return real(names, *args, **kwargs)

    monkeypatch.setattr(fmu_build, "ensure_built", ensure_built)
    cases = all_cases()
    assert len({c.scenario for c in cases}) > 1
    build_fmus_once(cases)
    assert sorted(calls) == sorted(set(calls))  # once each
    assert set(calls) == {"Path", "CabinRobot", "Disturbance", "ZnnController",
                          "CausalZnnController"}
    first = list(calls)
    build_fmus_once(cases)
    assert sorted(calls[len(first):]) == sorted(first)  # a new batch checks again
