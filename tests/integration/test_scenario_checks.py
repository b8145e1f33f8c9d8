"""Scenario checks: every planted problem of each broken scenario is reported at once."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from orchestrator.cosim.scenario import ScenarioError, check_scenario, load_scenario
from tests.fake_fmus import vector, write_fake_fmu

pytestmark = pytest.mark.usefixtures("project_fmus")  # check_scenario builds nothing

BROKEN = Path(__file__).resolve().parent.parent / "scenarios" / "broken"


def expected(path: Path) -> list[str]:
    return [line.split("# expect:", 1)[1].strip() for line in path.read_text().splitlines()
            if line.startswith("# expect:")]


def make_fakes(folder: Path) -> None:
    write_fake_fmu(folder / "FAKE_me.fmu", "Me", vector("y", 1, "output"), cosim=False)
    write_fake_fmu(folder / "FAKE_fmi1.fmu", "One", vector("y", 1, "output"), version="1.0")
    (folder / "FAKE_junk.fmu").write_text("not a zip")
    write_fake_fmu(folder / "FAKE_mm_plant.fmu", "MmPlant",
                   vector("Pa", 5, "output", "mm")
                   + [dict(name="mode", causality="output", type="Integer", start=None)])
    write_fake_fmu(folder / "FAKE_filter.fmu", "Filter",
                   [dict(name="u", causality="input", unit="m", start=None),
                    dict(name="y", causality="output", unit="m", deps=[1]),
                    dict(name="count", causality="input", type="Integer", start=0)])


def broken_copy(tmp_path: Path, name: str) -> Path:
    make_fakes(tmp_path)
    target = tmp_path / name
    shutil.copy(BROKEN / name, target)
    return target


@pytest.mark.parametrize("name", sorted(p.name for p in BROKEN.glob("*.toml")))
def test_every_planted_problem_is_reported(tmp_path, name):
    path = broken_copy(tmp_path, name)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, build=False)
    report = "\n".join(info.value.problems)
    missing = [e for e in expected(path) if e not in report]
    assert not missing, f"not reported: {missing}\nreport:\n{report}"
    assert len(info.value.problems) >= len(expected(path))


def test_each_problem_names_component_and_port(tmp_path):
    path = broken_copy(tmp_path, "wiring.toml")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    for problem in info.value.problems:
        assert any(c in problem for c in ("plant.", "ctrl.", "path.")), problem


def test_delayed_connection_breaks_the_cycle():
    text = (BROKEN / "cycle.toml").read_text().replace(
        '"plant.Pa_dot" = "ctrl.zeta"', '"plant.Pa_dot" = { to = "ctrl.zeta", delayed = true }')
    scenario = check_scenario(text)
    assert any(c.delayed for c in scenario.connections)


def fmu_loops_text() -> str:
    """Two plant <-> controller loops through our FMUs (CabinRobot's Pa_dot is fed through
    from qdot, ZnnController's qdot from zeta), and a watcher downstream of the first loop
    (its qdot is stuck too, but it is in no loop)."""
    from orchestrator.cosim.scenario import FMU_DIR

    parts = ["[simulation]\nstart = 0.0\nstop = 0.01\nstep = 0.001"]
    for name, model in (("p1", "CabinRobot"), ("c1", "ZnnController"), ("p2", "CabinRobot"),
                        ("c2", "ZnnController"), ("watch", "ZnnController")):
        parts.append(f'[components.{name}]\nfmu = "{FMU_DIR / model}.fmu"')
    parts.append('[connections]\n"c1.qdot" = "p1.qdot"\n"p1.Pa_dot" = ["c1.zeta", "watch.zeta"]'
                 '\n"c2.qdot" = "p2.qdot"\n"p2.Pa_dot" = "c2.zeta"')
    return "\n".join(parts) + "\n"


def test_fmu_loops_are_each_reported_and_the_hint_breaks_them():
    text = fmu_loops_text()
    with pytest.raises(ScenarioError) as info:
        check_scenario(text)
    loops = [p for p in info.value.problems if "feedthrough cycle" in p]
    hint = 'e.g. "{0}.Pa_dot" = {{ to = "{1}.zeta", delayed = true }})'
    assert loops == [f"feedthrough cycle with no delayed connection: {c}.qdot -> {p}.qdot, "
                     f"{p}.Pa_dot -> {c}.zeta (declare one of them delayed, "
                     + hint.format(p, c) for p, c in (("p1", "c1"), ("p2", "c2"))]
    assert loops == info.value.problems  # nothing else is wrong with it
    # the hint's own text, written into the scenario, breaks each loop
    fixed = text.replace('"c1.zeta"', '{ to = "c1.zeta", delayed = true }').replace(
        '"p2.Pa_dot" = "c2.zeta"', '"p2.Pa_dot" = { to = "c2.zeta", delayed = true }')
    scenario = check_scenario(fixed)
    assert sum(c.delayed for c in scenario.connections) == 10  # 5 elements per loop


def test_valid_bundled_scenarios_pass_in_process():
    for name in ("paper_circle", "paper_clover"):
        sc = load_scenario(name, inprocess=True)
        assert sc.n_steps == 20000
        assert [u for u, _ in sc.order][:2] == ["path", "plant"]


def test_overrides_are_checked_too():
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper_circle", {"controller.gamma": 0.0, "nobody.x": 1,
                                       "controller.nope": 2}, inprocess=True)
    text = "\n".join(info.value.problems)
    assert "gamma = 0.0 is out of range" in text
    assert "unknown component 'nobody'" in text
    assert "controller.nope: unknown parameter" in text


def test_code_wiring_matches_the_bundled_scenarios():
    """tests.paper_loop wires the paper loop in code for tests; it must not drift from the
    scenario files."""
    from tests.paper_loop import PAPER_WIRING

    for name in ("paper_circle", "paper_clover"):
        sc = load_scenario(name, inprocess=True)
        ports = {(c.source, sc.components[c.source].info.variables[c.output].port, c.target,
                  sc.components[c.target].info.variables[c.input].port)
                 for c in sc.connections}
        assert ports == set(PAPER_WIRING)


def test_single_elements_of_vector_parameters_can_be_set():
    sc = load_scenario("paper_circle", {"controller.J0[3]": 0.25}, inprocess=True)
    assert sc.components["controller"].parameters["J0[3]"] == 0.25
    with pytest.raises(ScenarioError) as info:
        load_scenario("paper_circle", {"controller.J0[31]": 0.25}, inprocess=True)
    assert "controller.J0[31]: index 31 is out of range (J0 has J0[1]..J0[30])" \
        in str(info.value)


def test_calibration_over_a_given_J0_is_a_warning():
    sc = load_scenario("paper_circle", {"controller.J0[3]": 0.25}, inprocess=True)
    assert any("replaces the controller.J0" in w for w in sc.warnings)


def test_calibration_of_a_plant_without_state_is_rejected(tmp_path):
    from components import CabinRobot
    from orchestrator.cosim.scenario import DEFAULT_SCENARIO, FMU_DIR
    from orchestrator.cosim.units import flat_variables

    variables = [dict(name=v.name, causality=v.causality, type=v.type, unit=v.physical_unit,
                      start=None if v.causality == "output" else v.start, deps=[])
                 for v in flat_variables(CabinRobot).values()]
    fake = write_fake_fmu(tmp_path / "Stateless.fmu", "Stateless", variables,
                          can_get_state=False)
    text = DEFAULT_SCENARIO.read_text().replace('"../fmus/', f'"{FMU_DIR}/').replace(
        f'"{FMU_DIR}/CabinRobot.fmu"', f'"{fake}"')
    with pytest.raises(ScenarioError) as info:
        check_scenario(text)
    assert any("plant plant cannot save and restore its state" in p and "controller.J0" in p
               for p in info.value.problems), info.value.problems


def test_checks_build_nothing_and_load_builds_first(monkeypatch):
    """check_scenario only checks; load_scenario builds the FMUs it names, then checks."""
    import components.fmu.build as build
    from orchestrator.cosim.scenario import DEFAULT_SCENARIO

    calls = []
    monkeypatch.setattr(build, "ensure_built", lambda names, out, **kw: calls.append(list(names)))
    check_scenario(DEFAULT_SCENARIO.read_text(), DEFAULT_SCENARIO)
    assert calls == []
    load_scenario(DEFAULT_SCENARIO)
    assert calls and set(calls[0]) == {"CabinRobot", "CausalZnnController", "Path",
                                       "Disturbance"}
    load_scenario(DEFAULT_SCENARIO, inprocess=True)
    load_scenario(DEFAULT_SCENARIO, build=False)
    assert len(calls) == 1


def test_calibration_widths_come_from_the_ports():
    """The J0 width needed is the controller's qdot width times its Pa width."""
    from orchestrator.cosim.scenario import DEFAULT_SCENARIO
    from orchestrator.cosim.scenario.options import check_calibration as _check_calibration

    sc = check_scenario(DEFAULT_SCENARIO.read_text(), DEFAULT_SCENARIO)
    table = {"plant": "plant", "controller": "controller"}
    problems: list[str] = []
    assert _check_calibration(table, sc.components, problems, []) is not None
    assert problems == []
    for comp in ("plant", "controller"):  # a 5-bellow arm: qdot[1..5], J0 must be 5 x 5
        sc.components[comp].info.variables.pop("qdot[6]")
    _check_calibration(table, sc.components, problems, [])
    assert problems == ["[calibration]: controller controller.J0[1..25] parameter is required"]


def test_causal_scenarios_have_no_feedthrough_through_the_plant():
    """The causal variants wire the paper loop minus Pa_dot/Pa_ddot, and `info` says the
    plant passes nothing through within a communication point (the paper loop's does)."""
    from orchestrator.run.info import connected_feedthrough, describe_scenario
    from tests.paper_loop import CAUSAL_WIRING

    for name in ("paper_circle_causal", "paper_clover_causal", "circle_pneumatic_causal"):
        sc = load_scenario(name, inprocess=True)
        ports = {(c.source, sc.components[c.source].info.variables[c.output].port, c.target,
                  sc.components[c.target].info.variables[c.input].port)
                 for c in sc.connections}
        assert ports == set(CAUSAL_WIRING), name
        rows = dict(connected_feedthrough(sc))
        assert rows["plant"].startswith("none"), rows
        assert rows["controller"] == "Pd, Pd_dot, Pa, zeta => qdot"
        assert [u for u, _ in sc.order].count("controller") == 1  # evaluated in one pass
        assert "plant: none" in describe_scenario(sc)
    paper = load_scenario("paper_circle", inprocess=True)
    assert dict(connected_feedthrough(paper))["plant"] == "qdot => Pa_dot, Pa_ddot"
    assert [u for u, _ in paper.order].count("controller") == 2


def test_logging_signal_globs_that_match_nothing_are_named():
    from orchestrator.cosim.scenario.model import PROJECT_ROOT

    path = PROJECT_ROOT / "scenarios" / "paper_circle.toml"
    text = path.read_text().replace(
        "every = 1", 'every = 1\nsignals = ["plant.*", "controller.e*", "contoller.e", "x"]')
    with pytest.raises(ScenarioError) as info:
        check_scenario(text, path, inprocess=True)
    assert len(info.value.problems) == 2
    assert "'contoller.e'" in info.value.problems[0] and "'x'" in info.value.problems[1]
    good = text.replace(', "contoller.e", "x"', "")
    assert check_scenario(good, path, inprocess=True).logging["signals"] == [
        "plant.*", "controller.e*"]
    with pytest.raises(ScenarioError, match="list of globs"):
        check_scenario(text.replace('signals = ["plant.*"', 'signals = [1, "plant.*"'), path,
                       inprocess=True)
