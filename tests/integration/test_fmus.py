"""The four paper components as FMUs: equal to the in-process components, valid, and
driveable by fmpy on their own and by the master in the closed loop.

The FMUs are built once (``fmu_dir`` in tests/conftest.py) and reused while the sources
are unchanged.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi2 import calloc as _calloc
from fmpy.fmi2 import free as _free
from fmpy.validation import validate_fmu

from components import CabinRobot, CausalZnnController, DesiredPath, Disturbance, ZnnController
from components.contract import Kind
from orchestrator.cosim.fmu_unit import FmuUnit
from orchestrator.cosim.master import Master
from orchestrator.cosim.units import InProcessUnit, flat_variables
from tests.paper_loop import CAUSAL_WIRING, paper_loop

PAPER = {"Path": DesiredPath, "CabinRobot": CabinRobot, "Disturbance": Disturbance,
         "ZnnController": ZnnController, "CausalZnnController": CausalZnnController}
# non-default parameters of every type (String, Integer, Boolean, Real)
PARAMS = {
    "Path": {"shape": "clover", "size": 0.02, "duration": 10.0},
    "CabinRobot": {"d": 0.055, "q_min": 0.15},
    "Disturbance": {"kind": "gaussian", "seed": 7, "sigma": 0.01},
    "ZnnController": {"activation": "laf", "p": 5, "xi": 2.5, "update_jacobian": True,
                      "gamma": 4.0},
    "CausalZnnController": {"activation": "laf", "gamma": 4.0, "filter_cutoff": 20.0,
                            "filter_order": 3},
}
H = 1e-3


LOOP_PARAMS = {"noise": {"kind": "sinusoidal", "amplitude": 0.005},
               "controller": {"activation": "psaf", "gamma": 5.0}}


def loop(make) -> Master:
    return paper_loop(1.0, H, params=LOOP_PARAMS, make=make)


def close_all(master: Master) -> None:
    for u in master.units:
        u.close()


# --- the declaration reaches the modelDescription -----------------------------------------
@pytest.mark.parametrize("name", PAPER)
def test_fmpy_validate_reports_no_problems(fmu_dir, name):
    assert validate_fmu(str(fmu_dir / f"{name}.fmu")) == []


@pytest.mark.parametrize("name", PAPER)
def test_model_description_matches_the_declaration(fmu_dir, name):
    cls = PAPER[name]
    path = fmu_dir / f"{name}.fmu"
    md = read_model_description(str(path))
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    flat = flat_variables(cls)
    assert [v.name for v in md.modelVariables] == list(flat)
    units = {u.name for u in md.unitDefinitions}
    raw = ET.fromstring(zipfile.ZipFile(path).read("modelDescription.xml"))
    initial = {sv.get("name"): sv.get("initial") for sv in raw.iter("ScalarVariable")}
    for v in md.modelVariables:
        ref = flat[v.name]
        assert (v.valueReference, v.causality, v.type) == (ref.vr, ref.causality, ref.type)
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit == ref.physical_unit and v.unit in units, v.name
        expected = {"input": None, "output": "calculated", "parameter": "exact"}[v.causality]
        assert initial[v.name] == expected
        assert (v.start is None) == (v.causality == "output")
    # ModelStructure/Outputs: exactly the declared feedthrough ("" when there is none)
    deps = cls.feedthrough()
    outs = raw.findall("ModelStructure/Outputs/Unknown")
    assert len(outs) == len(deps)
    for u in outs:
        var = md.modelVariables[int(u.get("index")) - 1]
        assert "dependencies" in u.attrib
        got = [md.modelVariables[int(i) - 1].name for i in u.get("dependencies").split()]
        assert sorted(got, key=lambda n: flat[n].vr) == sorted(deps[var.name],
                                                                key=lambda n: flat[n].vr)
    init = raw.findall("ModelStructure/InitialUnknowns/Unknown")
    assert [u.get("index") for u in init] == [u.get("index") for u in outs]


@pytest.mark.parametrize("name", PAPER)
def test_fmu_unit_reads_the_same_layout(fmu_dir, name):
    unit = FmuUnit(name, fmu_dir / f"{name}.fmu")
    try:
        ref = InProcessUnit(name, PAPER[name])
        def layout(u):  # FMI 2 has units on Real variables only
            return {n: (v.vr, v.causality, v.type,
                        v.physical_unit if v.type == "Real" else "", v.port, v.index,
                        None if v.causality == "output" else v.start, v.variability)
                    for n, v in u.variables.items()}
        assert layout(unit) == layout(ref)
        for n, v in unit.variables.items():  # vector elements say which element they are
            assert v.description.startswith(ref.variables[n].description), n
        assert {k: set(v) for k, v in unit.dependencies.items()} == \
               {k: set(v) for k, v in ref.dependencies.items()}
        assert unit.can_get_state
    finally:
        unit.close()
    # unpacked once into the content-keyed cache, which outlives the unit
    from orchestrator.cosim.unpacked import cache_root

    assert unit.unzip_dir.parent == cache_root()
    assert (unit.unzip_dir / "modelDescription.xml").is_file()


# --- each FMU through fmpy's FMU2Slave equals the in-process component --------------------
def _quiet_callbacks(messages: list):
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, inst, status, cat, msg: messages.append(msg))
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(_calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(_free)
    return cb


@pytest.mark.parametrize("name", PAPER)
def test_fmu_stepped_by_fmpy_equals_in_process(python_fmu_dir, name, capfd):
    """The pythonfmu FMU runs the component itself: bitwise. (The native FMUs are compared
    within 1e-9 in test_native_fmus.py and tests/unit/test_native_models.py.)"""
    fmu_dir = python_fmu_dir
    cls = PAPER[name]
    ref = InProcessUnit(name, cls)
    ref.setup(0.0, PARAMS[name])
    flat = flat_variables(cls)
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    unzip = extract(str(fmu_dir / f"{name}.fmu"))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    messages: list = []
    fmu.instantiate(callbacks=_quiet_callbacks(messages))
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    for pname, value in PARAMS[name].items():
        vr = [flat[pname].vr]
        {"Real": fmu.setReal, "Integer": fmu.setInteger, "Boolean": fmu.setBoolean,
         "String": fmu.setString}[flat[pname].type](vr, [value])
    fmu.exitInitializationMode()
    ins = [v.vr for v in flat.values() if v.causality == "input"]
    outs = [v.vr for v in flat.values() if v.causality == "output"]
    ins_a, outs_a = np.array(ins, dtype=np.uint32), np.array(outs, dtype=np.uint32)
    rng = np.random.default_rng(1)
    worst = 0.0
    try:
        for k in range(200):
            t = k * H
            if ins:
                x = 1e-2 * rng.standard_normal(len(ins))
                fmu.setReal(ins, list(x))
                ref.set_real(ins_a, x)
            a = np.array(fmu.getReal(outs))
            b = ref.get_real(outs_a)
            worst = max(worst, float(np.max(np.abs(a - b))))
            np.testing.assert_array_equal(a, b, err_msg=f"{name} at t = {t}")
            fmu.doStep(t, H)
            ref.do_step(t, H)
        fmu.terminate()
    finally:
        fmu.freeInstance()
    assert worst == 0.0  # bitwise
    assert messages == []
    assert capfd.readouterr().out == ""


@pytest.mark.parametrize("name", PAPER)
def test_fmpy_simulates_each_fmu_standalone(fmu_dir, name):
    # no ``logger``: fmpy would route it through its global logger proxy, which dangles
    # once the callback is collected; our FMUs log nothing with logging off
    result = simulate_fmu(str(fmu_dir / f"{name}.fmu"), stop_time=0.05, output_interval=H)
    assert len(result) >= 50
    for field in result.dtype.names:
        assert np.all(np.isfinite(result[field])), field


# --- the closed loop of four FMUs -----------------------------------------------------------
def test_closed_loop_of_fmus_matches_in_process(fmu_dir, capfd):
    ref = loop(lambda n, cls: InProcessUnit(n, cls))
    fmus = loop(lambda n, cls: FmuUnit(n, fmu_dir / f"{cls.fmu_name}.fmu"))
    try:
        assert fmus.plan.order == ref.plan.order
        assert fmus.plan.signals == ref.plan.signals
        ref.run()
        fmus.run()
    finally:
        close_all(fmus)
    assert fmus.ticks_done == ref.ticks_done == 1001
    np.testing.assert_allclose(fmus.results, ref.results, rtol=0, atol=1e-9)
    e = fmus.signal("controller", [f"e[{i}]" for i in range(1, 4)])
    assert np.linalg.norm(e[-1]) < np.linalg.norm(e[0]) + 1e-3  # it tracks
    assert capfd.readouterr().out == ""


def _assert_restores(m: Master, at: int, until: int) -> np.ndarray:
    """Save every unit's state at tick ``at``, run to ``until``, restore (the handle, then
    the bytes) and rerun: the same results, bitwise. Returns them."""
    m.run(until_tick=at)                               # inputs set at ``at``
    states = [u.get_state() for u in m.units]
    blobs = [u.serialize_state(s) for u, s in zip(m.units, states, strict=True)]
    m.run(until_tick=until)
    first = m.results[at:until + 1].copy()
    for restore in (states, blobs):
        for u, s in zip(m.units, restore, strict=True):
            u.set_state(s)
        m.tick, m._evaluated = at, False
        m.results[at + 1:] = np.nan
        m.run(until_tick=until)
        np.testing.assert_array_equal(m.results[at:until + 1], first)
    return first


def test_state_round_trip_in_the_loop(fmu_dir):
    m = loop(lambda n, cls: FmuUnit(n, fmu_dir / f"{cls.fmu_name}.fmu"))
    try:
        _assert_restores(m, 500, 600)
    finally:
        close_all(m)


def test_causal_filter_state_round_trip_in_the_loop(fmu_dir):
    """The causal controller's low-pass delay line is restored with the FMU state."""
    m = paper_loop(0.6, H, models={"controller": CausalZnnController}, wiring=CAUSAL_WIRING,
                   params={"controller": {"filter_cutoff": 10.0, "filter_order": 2},
                           **{k: v for k, v in LOOP_PARAMS.items() if k != "controller"}},
                   make=lambda n, cls: FmuUnit(n, fmu_dir / f"{cls.fmu_name}.fmu"))
    try:
        _assert_restores(m, 300, 400)
        eps = m.signal("controller", [f"eps[{i}]" for i in range(1, 6)])
        assert np.any(eps[300:401] != 0)  # the filtered estimates were in use
    finally:
        close_all(m)


def test_fmu_reads_outputs_for_new_inputs_at_the_same_point(fmu_dir):
    """Direct feedthrough: getReal after setReal at one communication point sees the inputs."""
    unit = FmuUnit("plant", fmu_dir / "CabinRobot.fmu")
    try:
        unit.setup(0.0, {})
        qdot, pa_dot = unit.vrs(unit.port_names("qdot")), unit.vrs(unit.port_names("Pa_dot"))
        assert np.all(unit.get_real(pa_dot) == 0)
        unit.set_real(qdot, np.full(6, 0.01))
        v1 = unit.get_real(pa_dot)
        unit.set_real(qdot, np.full(6, 0.02))
        np.testing.assert_allclose(unit.get_real(pa_dot), 2 * v1, rtol=1e-12)
        assert np.any(v1 != 0)
    finally:
        unit.close()


def test_every_paper_port_has_unit_and_description_in_fmpy_info(fmu_dir):
    from fmpy.util import fmu_info

    text = fmu_info(str(fmu_dir / "CabinRobot.fmu"), causalities=["input", "output",
                                                                      "parameter"])
    for port in CabinRobot.ports:
        assert port.description.split(",")[0] in text
        if port.kind is not Kind.PARAMETER:
            for name in port.flat_names():
                assert name in text


def test_host_components_untouched_by_fmu_import(fmu_dir):
    """The FMU imports its bundled copy; the host's ``components`` modules stay the same."""
    import sys

    import components.contract as host_contract

    before = {k: id(v) for k, v in sys.modules.items() if k.startswith("components")}
    path_before = list(sys.path)
    unit = FmuUnit("d", fmu_dir / "Disturbance.fmu")
    unit.setup(0.0, {})
    unit.close()
    after = {k: id(v) for k, v in sys.modules.items() if k.startswith("components")}
    assert before == after and sys.modules["components.contract"] is host_contract
    assert sys.path == path_before


def test_many_instances_of_one_fmu(python_fmu_dir):
    """pythonfmu 0.7.0 drops a reference to the slave module's dict per instantiation; the
    generated script balances it, so instantiating often does not crash the host."""
    import sys

    counts = []
    for _ in range(30):
        unit = FmuUnit("p", python_fmu_dir / "Path.fmu")
        unit.setup(0.0, {})
        unit.close()
        module = next(m for k, m in sys.modules.items() if k.startswith("path_slave_"))
        counts.append(sys.getrefcount(module.__dict__))
    assert min(counts) >= counts[0] > 2


def test_a_unit_reuses_the_description_the_checks_read(fmu_dir, tmp_path, monkeypatch):
    """The scenario checks parse an FMU's modelDescription; its unit then takes that one
    and parses nothing (the same file, unchanged). A changed file is parsed anew."""
    import shutil

    import orchestrator.cosim.fmu_unit as fmu_unit
    from orchestrator.cosim import model_info

    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    fmu = tmp_path / "Path.fmu"
    shutil.copy2(fmu_dir / "Path.fmu", fmu)
    info = model_info.from_fmu(fmu)
    parsed = []
    real = fmu_unit.read_model_description
    monkeypatch.setattr(fmu_unit, "read_model_description",
                        lambda *a, **k: parsed.append(a) or real(*a, **k))
    unit = FmuUnit("path", fmu)
    try:
        assert parsed == [] and unit.model_name == info.model_name
        assert set(unit.variables) == set(info.variables)
    finally:
        unit.close()
    with zipfile.ZipFile(fmu, "a") as z:  # the same model, another file: parsed anew
        z.writestr("documentation/extra.txt", "x")
    unit = FmuUnit("path", fmu)
    unit.close()
    assert len(parsed) == 1
