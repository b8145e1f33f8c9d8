"""Per-unit timing: wall time in doStep, get and set per unit, in summary.json, at the end
of ``run`` and in ``info`` of a run folder; setup and calibration are not counted."""

from __future__ import annotations

import json
import time

import pytest

from components import REGISTRY
from orchestrator.cli import main
from orchestrator.cosim.units import timing_group
from orchestrator.run.runner import execute
from orchestrator.run.session import Simulation

SLEEP = 2e-3  # s added to each controller doStep


def test_timing_groups():
    assert timing_group("fmi2DoStep") == "doStep"
    assert timing_group("fmi2GetReal") == "get" and timing_group("fmi2GetString") == "get"
    assert timing_group("fmi2SetReal") == "set" and timing_group("fmi2SetBoolean") == "set"
    for other in ("fmi2SetupExperiment", "fmi2GetFMUstate", "fmi2SetFMUstate",
                  "fmi2Terminate", "fmi2EnterInitializationMode"):
        assert timing_group(other) is None


def test_a_slow_unit_shows_where_the_time_goes(monkeypatch):
    cls = REGISTRY["CausalZnnController"]
    advance = cls.advance

    def slow(self, *args):
        time.sleep(SLEEP)
        return advance(self, *args)

    monkeypatch.setattr(cls, "advance", slow)
    sim = Simulation.load("paper_circle_causal", stop_time=0.05, inprocess=True)
    with sim:
        t = execute(sim, None, rerun=False, mcap=False).summary["unit_timing"]
    n = 50
    assert t["controller"]["doStep_s"] >= n * SLEEP
    assert t["controller"]["doStep_s"] > 5 * t["plant"]["doStep_s"]
    assert t["controller"]["share"] == max(v["share"] for v in t.values())
    assert sum(v["share"] for v in t.values()) == pytest.approx(1.0)


def test_run_reports_timing_per_fmu_and_info_shows_it(project_fmus, tmp_path, capsys):
    out = tmp_path / "run"
    # 1000 ticks, 125 of them timed: with 100 (13 timed, a loop of under 1 ms) one preempted
    # call, counted 8-fold, made a unit's estimate 1.23 times the wall time on a loaded CI
    assert main(["run", "paper_circle_causal", "--stop-time", "1.0", "--out", str(out),
                 "--no-rerun", "--no-mcap", "-q"]) == 0
    printed = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["writer"] is None  # no sinks
    t = summary["unit_timing"]
    assert set(t) == {"path", "plant", "noise", "controller", "master"}
    for unit in ("path", "plant", "noise", "controller"):
        assert t[unit]["doStep_s"] > 0 and t[unit]["get_s"] > 0
        assert 0 < t[unit]["share"] < 1
        assert f"{unit:<22} {t[unit]['doStep_s']:8.3f}s" in printed
    assert t["controller"]["set_s"] > 0 and t["plant"]["set_s"] > 0   # driven units
    units_total = sum(v["total_s"] for k, v in t.items() if k != "master")
    assert units_total <= summary["wall_time_s"]
    assert main(["info", str(out)]) == 0
    shown = capsys.readouterr().out
    assert "wall time per unit" in shown and "controller" in shown and "status: ok" in shown


def test_calibration_is_not_counted(project_fmus):
    with Simulation.load("paper_circle_causal", stop_time=0.002) as sim:
        before = sim._unit("plant").timing()["doStep"]    # 12 calibration steps
        assert before > 0
        t = execute(sim, None, rerun=False, mcap=False).summary["unit_timing"]
        after = sim._unit("plant").timing()["doStep"]
    assert t["plant"]["doStep_s"] == pytest.approx(after - before)
