"""The compare's swaps: a parsed scenario with plant/controller replaced, written back as TOML."""

from __future__ import annotations

import copy
import tomllib
from pathlib import Path

import pytest

from orchestrator.cosim.scenario import FMU_DIR, SCENARIO_DIR, load_scenario
from orchestrator.cosim.scenario.toml_text import dumps
from orchestrator.studies.compare.swaps import relocate, swap_components


def _paper(stem="paper_circle") -> dict:
    return tomllib.loads((SCENARIO_DIR / f"{stem}.toml").read_text())


@pytest.mark.parametrize("stem", ["paper_circle", "paper_clover"])
def test_dumps_round_trips_the_paper_scenarios(stem):
    doc = _paper(stem)
    assert tomllib.loads(dumps(doc)) == doc


def test_dumps_round_trips_awkward_values():
    doc = {"title": 'quote " back\\slash \u00e9 tab\t', "flag": False, "n": -3,
           "x": [1e-4, 2.5e300, float("inf"), -0.0], "empty": {},
           "a": {"b": {"c": [1, 2], "J0[1]": 0.5}, "d": "e"},
           "connections": {"plant.Pa[2]": "controller.Pa[2]"}}
    back = tomllib.loads(dumps(doc, ["a comment"]))
    assert back == doc
    assert str(back["x"][3]) == "-0.0"
    with pytest.raises(TypeError):
        dumps({"rows": [{"a": 1}]})


def test_swap_replaces_the_fmu_and_drops_undeclared_parameters():
    doc = _paper()
    before = copy.deepcopy(doc)
    out, notes = swap_components(doc, {"plant": "PneumaticCabinRobot",
                                       "controller": "BroydenController"})
    assert doc == before                      # the input is not modified
    assert out["components"]["plant"]["fmu"] == str(FMU_DIR / "PneumaticCabinRobot.fmu")
    assert out["components"]["controller"]["fmu"] == str(FMU_DIR / "BroydenController.fmu")
    assert out["components"]["controller"]["parameters"] == {"gamma": 5.0}
    assert [n.split(" = ")[0] for n in notes] == [
        "dropped controller.parameters.activation", "dropped controller.parameters.p",
        "dropped controller.parameters.xi"]
    assert out["connections"] == doc["connections"]   # the fixed ports need no rewiring
    same, notes = swap_components(doc, {"controller": "ZnnController"})
    assert same["components"]["controller"]["parameters"] == doc["components"]["controller"][
        "parameters"] and notes == []


def test_swap_drops_connections_into_missing_inputs_and_rejects_missing_outputs():
    doc = {"components": {"plant": {"component": "CabinRobot"},
                          "controller": {"component": "ZnnController"}},
           "connections": {"plant.Pa": "controller.Pa", "plant.q[1]": "controller.q[1]"}}
    out, notes = swap_components(doc, {"controller": "Disturbance"})
    assert out["components"]["controller"] == {"component": "Disturbance"}
    assert out["connections"] == {} and len(notes) == 2
    doc["connections"] = {"controller.qdot": "plant.qdot"}
    with pytest.raises(ValueError, match="no output"):
        swap_components(doc, {"controller": "Disturbance"})


def test_relocated_swap_loads_as_the_swapped_scenario(tmp_path):
    folder = tmp_path / "deep" / "scenarios"
    folder.mkdir(parents=True)
    swapped, _ = swap_components(_paper("paper_clover"), {"controller": "ModelBasedController"})
    moved = relocate(swapped, SCENARIO_DIR, folder)
    for comp in moved["components"].values():
        assert not Path(comp["fmu"]).is_absolute()
        assert (folder / comp["fmu"]).resolve() == (FMU_DIR / Path(comp["fmu"]).name).resolve()
    target = folder / "x.toml"
    target.write_text(dumps(moved))
    sc = load_scenario(target)
    assert sc.components["controller"].info.model_name == "ModelBasedController"
    assert sc.components["plant"].info.model_name == "CabinRobot"
    assert sc.components["path"].parameters["shape"] == "clover"
    assert sc.connections == load_scenario("paper_clover").connections
