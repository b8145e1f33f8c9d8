"""The hand-written C test FMUs (CTypes, CStair, CCounter), built at test time and driven
by fmpy directly: they pass fmpy's validation and behave as their READMEs say, so master
tests can rely on them."""

from __future__ import annotations

import ctypes
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    defaultCallbacks,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Discard,
    fmi2DoStepStatus,
    fmi2Error,
    fmi2LastSuccessfulTime,
    fmi2OK,
    fmi2PendingStatus,
    fmi2Terminated,
)
from fmpy.validation import validate_fmu

from tests.foreign.build_c_fmu import build_c_fmu

FOLDERS = {"c_types": "CTypes", "c_stair": "CStair", "c_counter": "CCounter"}


@pytest.fixture(scope="module")
def c_fmus(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("c_test_fmus")
    return {model: build_c_fmu(folder, out) for folder, model in FOLDERS.items()}


class Slave:
    """An FMU2Slave with a logger that keeps (status, message) pairs."""

    def __init__(self, fmu: Path, tmp: Path, name: str = "x"):
        self.md = read_model_description(fmu)
        unzip = tmp / f"{self.md.modelName}_{name}"
        shutil.unpack_archive(fmu, unzip, "zip")
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log: list[tuple[int, str]] = []
        self.cb = fmi2CallbackFunctions()
        self.cb.logger = fmi2CallbackLoggerTYPE(
            lambda env, inst, status, cat, msg: self.log.append((status, msg.decode())))
        self.cb.allocateMemory = defaultCallbacks.allocateMemory
        self.cb.freeMemory = defaultCallbacks.freeMemory
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=str(unzip),
                             modelIdentifier=self.md.coSimulation.modelIdentifier,
                             instanceName=name)
        self.fmu.instantiate(callbacks=self.cb)

    def init(self, start: float = 0.0, **reals):
        self.fmu.setupExperiment(startTime=start)
        self.fmu.enterInitializationMode()
        for name, value in reals.items():
            self.fmu.setReal([self.vr[name]], [value])
        self.fmu.exitInitializationMode()

    def fails(self, status: int, call, *args) -> str:
        """Run a call that must fail with ``status``; return the message it logged."""
        before = len(self.log)
        with pytest.raises(FMICallException) as info:
            call(*args)
        assert info.value.status == status
        assert len(self.log) == before + 1, self.log[before:]
        assert self.log[-1][0] == status
        return self.log[-1][1]

    def close(self):
        self.fmu.freeInstance()


@pytest.mark.parametrize("model", FOLDERS.values())
def test_fmpy_validates_each_c_fmu(c_fmus, model):
    assert validate_fmu(str(c_fmus[model])) == []


@pytest.mark.parametrize("model", FOLDERS.values())
def test_each_binary_is_pure_c(c_fmus, model, tmp_path):
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm not installed")
    shutil.unpack_archive(c_fmus[model], tmp_path, "zip")
    (lib,) = (tmp_path / "binaries").rglob("*.so")
    undefined = subprocess.run([nm, "-D", "--undefined-only", str(lib)], capture_output=True,
                               text=True, check=True).stdout
    assert "fmi2DoStep" in subprocess.run([nm, "-D", "--defined-only", str(lib)],
                                          capture_output=True, text=True).stdout
    assert not [line for line in undefined.splitlines() if " Py" in line or " _Py" in line]


# --- CStair ------------------------------------------------------------------------------
@pytest.mark.parametrize("step", [0.2, 0.7])
def test_fmpy_stops_cstair_at_stop_at(c_fmus, step):
    res = simulate_fmu(c_fmus["CStair"], stop_time=12.0, output_interval=step)
    assert res["time"][-1] == 9.0 and res["ramp"][-1] == 9.0 and res["counter"][-1] == 10
    assert res["time"][-2] < 9.0 - 1e-6  # fmpy stopped at the Discard, not at stop_time
    np.testing.assert_array_equal(res["counter"], np.floor(res["time"] + 1e-9) + 1)
    np.testing.assert_allclose(res["ramp"], res["time"], rtol=0, atol=1e-12)


def test_cstair_stop_at_parameter(c_fmus):
    res = simulate_fmu(c_fmus["CStair"], stop_time=10.0, output_interval=0.1,
                       start_values={"stop_at": 2.5})
    assert res["time"][-1] == 2.5 and res["counter"][-1] == 3
    assert len(res) == 26


def test_cstair_discards_the_step_reaching_stop_at_and_reports_termination(c_fmus, tmp_path):
    s = Slave(c_fmus["CStair"], tmp_path)
    fmu = s.fmu
    s.init()
    assert fmu.getBooleanStatus(fmi2Terminated) is False
    t, h, n = 0.0, 0.2, 0
    while True:
        try:
            fmu.doStep(t, h)
        except FMICallException as exc:
            assert exc.status == fmi2Discard
            break
        n += 1
        t = n * h  # as fmpy and our master count time
        assert fmu.getBooleanStatus(fmi2Terminated) is False
        assert fmu.getInteger([s.vr["counter"]]) == [int(np.floor(t + 1e-9)) + 1]
    assert n == 44 and abs(t - 8.8) < 1e-12  # the doStep starting at 8.8 was discarded
    assert s.log[-1][0] == fmi2Discard and "stop_at = 9 s" in s.log[-1][1]
    assert fmu.getBooleanStatus(fmi2Terminated) is True
    assert fmu.getRealStatus(fmi2LastSuccessfulTime) == 9.0  # exactly
    assert fmu.getInteger([s.vr["counter"]]) == [10]
    assert fmu.getReal([s.vr["ramp"], s.vr["stop_at"]]) == [9.0, 9.0]
    # the FMU has no asynchronous steps: the other kinds are not available
    for call, kind in [(fmu.getStatus, fmi2DoStepStatus), (fmu.getStringStatus, fmi2PendingStatus),
                       (fmu.getBooleanStatus, fmi2DoStepStatus)]:
        with pytest.raises(FMICallException) as info:
            call(kind)
        assert info.value.status == fmi2Discard
    msg = s.fails(fmi2Error, fmu.doStep, 9.0, h)
    assert "ended at stop_at = 9 s" in msg
    fmu.terminate()
    s.close()


def test_cstair_logs_its_errors(c_fmus, tmp_path):
    s = Slave(c_fmus["CStair"], tmp_path)
    assert "must be after the start time" in s.fails(
        fmi2Error, lambda: s.init(start=10.0))
    s.close()
    s = Slave(c_fmus["CStair"], tmp_path, "y")
    s.init()
    assert "fixed parameter" in s.fails(fmi2Error, s.fmu.setReal, [s.vr["stop_at"]], [5.0])
    assert "is an output" in s.fails(fmi2Error, s.fmu.setReal, [s.vr["ramp"]], [5.0])
    assert "not the FMU time" in s.fails(fmi2Error, s.fmu.doStep, 1.0, 0.1)
    s.close()


# --- CTypes ------------------------------------------------------------------------------
def test_ctypes_model_description_has_every_type(c_fmus):
    md = read_model_description(c_fmus["CTypes"])
    types = {v.name: (v.type, v.causality, v.variability) for v in md.modelVariables}
    for name, type_ in [("real", "Real"), ("int", "Integer"), ("bool", "Boolean"),
                        ("enum", "Enumeration"), ("string", "String")]:
        variability = "continuous" if type_ == "Real" else "discrete"
        assert types[f"{name}_in"] == (type_, "input", variability)
        assert types[f"{name}_out"][:2] == (type_, "output")
    assert [i.name for i in md.typeDefinitions[0].items] == ["Option1", "Option2", "Option3"]
    deps = {u.variable.name: [d.name for d in u.dependencies] for u in md.outputs}
    assert deps == {"real_out": ["real_in"], "int_out": ["int_in"], "bool_out": ["bool_in"],
                    "enum_out": ["enum_in"], "string_out": ["string_in"], "count": []}


def test_ctypes_outputs_follow_inputs_at_once(c_fmus, tmp_path):
    s = Slave(c_fmus["CTypes"], tmp_path)
    fmu, vr = s.fmu, s.vr
    s.init(gain=2.5)
    # start values
    assert fmu.getReal([vr["real_out"], vr["count"]]) == [0.0, 0.0]
    assert fmu.getInteger([vr["int_out"], vr["enum_out"]]) == [0, 1]
    assert fmu.getBoolean([vr["bool_out"]]) == [False]
    assert fmu.getString([vr["string_out"]]) == [b""]
    for k, (x, i, b, e, text) in enumerate([(1.5, -7, True, 3, "héllo 100%"),
                                            (-0.25, 2**31 - 1, False, 2, "")]):
        fmu.setReal([vr["real_in"]], [x])
        fmu.setInteger([vr["int_in"], vr["enum_in"]], [i, e])
        fmu.setBoolean([vr["bool_in"]], [b])
        fmu.setString([vr["string_in"]], [text])
        # direct feedthrough: no doStep needed
        assert fmu.getReal([vr["real_out"], vr["count"]]) == [2.5 * x, float(k)]
        assert fmu.getInteger([vr["int_out"], vr["enum_out"]]) == [i, e]
        assert fmu.getBoolean([vr["bool_out"]]) == [b]
        assert fmu.getString([vr["string_out"], vr["string_in"]]) == [text.encode()] * 2
        fmu.doStep(float(k), 1.0)
    assert fmu.getReal([vr["count"]]) == [2.0]
    s.close()


def test_ctypes_copies_strings(c_fmus, tmp_path):
    s = Slave(c_fmus["CTypes"], tmp_path)
    s.init()
    buf = ctypes.create_string_buffer(b"first value")
    vr = (ctypes.c_uint * 1)(s.vr["string_in"])
    assert s.fmu.fmi2SetString(s.fmu.component, vr, 1,
                               (ctypes.c_char_p * 1)(ctypes.cast(buf, ctypes.c_char_p))) == fmi2OK
    buf.value = b"overwritten"  # the caller's memory changes after the call
    out = (ctypes.c_void_p * 1)()
    s.fmu.fmi2GetString(s.fmu.component, (ctypes.c_uint * 1)(s.vr["string_out"]), 1,
                        ctypes.cast(out, ctypes.POINTER(ctypes.c_char_p)))
    assert out[0] != ctypes.addressof(buf)
    assert ctypes.string_at(out[0]) == b"first value"
    s.close()


def test_ctypes_logs_its_errors(c_fmus, tmp_path):
    s = Slave(c_fmus["CTypes"], tmp_path)
    s.init()
    fmu, vr = s.fmu, s.vr
    assert "no item of Option (1..3)" in s.fails(fmi2Error, fmu.setInteger, [vr["enum_in"]], [4])
    assert fmu.getInteger([vr["enum_out"]]) == [1]  # the rejected value was not taken
    assert "bool_out (vr 1) is an output" in s.fails(fmi2Error, fmu.setBoolean,
                                                     [vr["bool_out"]], [True])
    assert "gain is a fixed parameter" in s.fails(fmi2Error, fmu.setReal, [vr["gain"]], [3.0])
    assert "unknown value reference 9" in s.fails(fmi2Error, fmu.getString, [9])
    s.close()


def test_fmpy_simulates_ctypes_with_inputs(c_fmus):
    signals = np.array([(0.0, 0.75, 4, True, 3), (1.0, 0.75, 4, True, 3)],
                       dtype=[("time", "f8"), ("real_in", "f8"), ("int_in", "i4"),
                              ("bool_in", "?"), ("enum_in", "i4")])
    res = simulate_fmu(c_fmus["CTypes"], stop_time=1.0, output_interval=0.25, input=signals,
                       start_values={"gain": -2.0})
    assert list(res["time"]) == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert np.all(res["real_out"] == -1.5) and np.all(res["int_out"] == 4)
    assert np.all(res["bool_out"]) and np.all(res["enum_out"] == 3)
    assert list(res["count"]) == [0.0, 1.0, 2.0, 3.0, 4.0]


# --- CCounter ----------------------------------------------------------------------------
def test_ccounter_has_only_an_integer_output(c_fmus):
    md = read_model_description(c_fmus["CCounter"])
    assert {(v.name, v.type, v.causality) for v in md.modelVariables} == {
        ("count", "Integer", "output"), ("increment", "Integer", "parameter")}


@pytest.mark.parametrize("increment", [1, 3, -2])
def test_fmpy_simulates_ccounter(c_fmus, increment):
    res = simulate_fmu(c_fmus["CCounter"], stop_time=1.0, output_interval=0.1,
                       start_values={} if increment == 1 else {"increment": increment})
    assert len(res) == 11
    np.testing.assert_array_equal(res["count"], increment * np.arange(11))


def test_ccounter_counts_variable_steps_and_logs_errors(c_fmus, tmp_path):
    s = Slave(c_fmus["CCounter"], tmp_path)
    s.init()
    t = 0.0
    for h in [0.1, 0.5, 1e-3, 2.0]:
        s.fmu.doStep(t, h)
        t += h
    assert s.fmu.getInteger([s.vr["count"]]) == [4]
    assert "count (vr 0) is an output" in s.fails(fmi2Error, s.fmu.setInteger, [0], [5])
    assert "only Integers" in s.fails(fmi2Error, s.fmu.getReal, [0])
    s.fmu.terminate()
    assert "only allowed between" in s.fails(fmi2Error, s.fmu.doStep, t, 0.1)
    s.close()
