"""The C parameter check of every native FMU gives the Python check's messages word for
word, for every declared range and choice (the cases of ``tests/range_cases.py``: each
bound, the parameter a bound names, nan and inf, all zeros, an even value, a string
outside its choices).

Each FMU is loaded once through fmpy; each case resets it, sets the case's values in
initialization mode and exits it, and the messages its logger received are compared with
``cls().check(params)``. The FMU's own summary line (``fmi2ExitInitializationMode: n
invalid parameter values``) is not a parameter message and is left out.
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    defaultCallbacks,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Error,
)

import components
from components.contract import Kind, Type
from components.fmu.native.build import has_native
from tests.range_cases import cases

NATIVE = [cls for cls in components.REGISTRY.values() if has_native(cls)]
# MuJoCo's own model_check compiles the model (about 0.3 s) whenever the ranges hold, so its
# valid cases are left to the other models: they run the same generated code
SLOW_WHEN_VALID = {components.REGISTRY["MujocoCabinRobot"]}
CASES = [c for cls in NATIVE for c in cases(cls)
         if cls not in SLOW_WHEN_VALID or cls().check(cls.make_params(c.overrides))]


class Checked:
    """A native FMU in fmpy whose logger keeps the error messages."""

    def __init__(self, cls, fmu, tmp):
        md = read_model_description(str(fmu))
        unzip = tmp / cls.fmu_name
        shutil.unpack_archive(fmu, unzip, "zip")
        self.cls, self.vr = cls, {v.name: v.valueReference for v in md.modelVariables}
        self.log: list[str] = []
        self.cb = fmi2CallbackFunctions()
        # the plumbing passes its text as a printf format, every '%' doubled
        self.cb.logger = fmi2CallbackLoggerTYPE(
            lambda env, inst, status, cat, msg: self.log.append(msg.decode().replace("%%", "%"))
            if status == fmi2Error else None)
        self.cb.allocateMemory = defaultCallbacks.allocateMemory
        self.cb.freeMemory = defaultCallbacks.freeMemory
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=str(unzip),
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName=cls.fmu_name)
        self.fmu.instantiate(callbacks=self.cb)

    def messages(self, overrides) -> list[str]:
        """The parameter messages the FMU logs at exitInitializationMode for ``overrides``."""
        self.fmu.reset()
        self.log.clear()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for name, value in overrides.items():
            port = self.cls.port(name)
            vrs = [self.vr[n] for n in port.flat_names()]
            values = list(np.atleast_1d(port.coerce(value))) if port.is_vector else [value]
            if port.type is Type.REAL:
                self.fmu.setReal(vrs, [float(v) for v in values])
            elif port.type is Type.INTEGER:
                self.fmu.setInteger(vrs, [int(v) for v in values])
            else:
                self.fmu.setString(vrs, [str(v) for v in values])
        try:
            self.fmu.exitInitializationMode()
        except FMICallException:
            pass
        return [m for m in self.log if not m.startswith("fmi2ExitInitializationMode")]


@pytest.fixture(scope="module")
def fmus(fmu_dir, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ranges")
    loaded = {cls: Checked(cls, fmu_dir / f"{cls.fmu_name}.fmu", tmp) for cls in NATIVE}
    yield loaded
    for f in loaded.values():
        f.fmu.freeInstance()


def test_every_native_model_has_cases():
    assert NATIVE and {c.cls for c in CASES} == {
        cls for cls in NATIVE if any(p.valid or p.choices for p in cls.ports_of(Kind.PARAMETER))}


@pytest.mark.parametrize("case", CASES, ids=repr)
def test_c_messages_are_the_python_messages(fmus, case):
    cls = case.cls
    want = cls().check(cls.make_params(case.overrides))
    got = fmus[cls].messages(case.overrides)
    if want:
        assert got == want
    else:
        # valid ranges: the model's own check (e.g. MuJoCo compiling the model) may still
        # refuse, but never with a range or choices message
        assert not [m for m in got if " is out of range: allowed " in m
                    or " must be one of " in m], got
    if case.allowed is not None:
        assert bool([m for m in want if m.startswith(f"{case.port} = ")]) == (not case.allowed)


def test_the_comparison_sees_a_difference(fmus):
    """The test can fail: a Python message for a value the FMU was not given differs."""
    cls = components.REGISTRY["CabinRobot"]
    got = fmus[cls].messages({"d": -1.0})
    assert len(got) == 1 and got == cls().check(cls.make_params({"d": -1.0}))
    assert got != cls().check(cls.make_params({"d": -2.0}))


@pytest.mark.parametrize("inprocess", [False, True])
def test_the_scenario_check_reports_a_range_once_in_the_fmus_words(project_fmus, inprocess):
    """damping >= 0 is also the FMU's min = 0: the scenario check reports it once, as the
    component's check words it (not a second, generic min/max message)."""
    from orchestrator.cosim.scenario import ScenarioError, load_scenario

    with pytest.raises(ScenarioError) as info:
        load_scenario("paper_circle", {"controller.damping": -1.0}, inprocess=inprocess)
    cls = components.REGISTRY["ZnnController"]
    want = [f"controller.{m}" for m in cls().check(cls.make_params({"damping": -1.0}))]
    assert [p for p in info.value.problems if "damping" in p] == want


def test_an_fmi3_build_of_ours_gets_the_same_range_message_as_its_fmi2_build(project_fmus):
    """Our FMI 3.0 builds are ours too (their variables, less FMI 3's ``time``, are the
    component's): an out-of-range parameter is reported in the component's words, once."""
    from orchestrator.cosim.scenario import ScenarioError, load_scenario

    got = {}
    for name in ("paper_circle_causal", "paper_circle_causal_fmi3"):
        with pytest.raises(ScenarioError) as info:
            load_scenario(name, {"plant.d": -1.0})
        got[name] = [p for p in info.value.problems if "plant.d" in p]
    cls = components.REGISTRY["CabinRobot"]
    want = [f"plant.{m}" for m in cls().check(cls.make_params({"d": -1.0}))]
    assert got["paper_circle_causal"] == want
    assert got["paper_circle_causal_fmi3"] == want
