"""The native (C) FMUs: loadable without Python, valid, rebuildable from their own sources,
with a safe binary state, and equal to the Python components.

Every model with a C file beside its component (``components/<model>/<FmuName>.c``) is
covered; ``fmu_dir`` (tests/conftest.py) builds those natively.
"""

from __future__ import annotations

import ctypes
import importlib.util
import math
import shutil
import struct
import subprocess
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path as FsPath

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import components
from components import DesiredPath, Disturbance, noise
from components.fmu.native.build import (
    PLATFORMS,
    compile_command,
    compiler,
    fmi_headers_dir,
    has_native,
    host_platform,
)
from orchestrator.cosim.fmu_unit import FmuUnit
from orchestrator.cosim.units import InProcessUnit, UnitError
from tests.native_equivalence import assert_equivalent, quantity_scale, step_alone, unzipped
from tests.paper_loop import paper_loop

NATIVE = [n for n, cls in components.REGISTRY.items() if has_native(cls)]
HOST = host_platform()
SUFFIX = PLATFORMS[HOST][1]
NATIVE_SRC = FsPath(__file__).resolve().parents[2] / "components" / "fmu" / "native"
H = 1e-3

pytestmark = pytest.mark.skipif(HOST != "linux64", reason="the C host uses dlopen (linux)")


@pytest.fixture(scope="module")
def unzip(fmu_dir, tmp_path_factory):
    """Each native FMU, extracted once."""
    root = tmp_path_factory.mktemp("native")
    return {n: unzipped(fmu_dir / f"{n}.fmu", root / n) for n in NATIVE}


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    """tests/native/c_host.c compiled (no Python in it)."""
    out = tmp_path_factory.mktemp("c_host") / "c_host"
    src = FsPath(__file__).resolve().parents[1] / "native" / "c_host.c"
    cmd = [*compiler(HOST), "-O2", f"-I{fmi_headers_dir()}", str(src), "-o", str(out),
           "-ldl", "-lm"]
    subprocess.run(cmd, check=True, capture_output=True)
    return out


def binary(folder: FsPath, name: str) -> FsPath:
    return folder / "binaries" / HOST / f"{name}{SUFFIX}"


def output_vrs(folder: FsPath) -> list[int]:
    md = read_model_description(str(folder / "modelDescription.xml"))
    return [v.valueReference for v in md.modelVariables
            if v.causality == "output" and v.type == "Real"]


def test_every_paper_source_is_native():
    assert {"Path", "Disturbance"} <= set(NATIVE)


def test_every_bundled_scenario_names_native_fmus_only():
    """Each FMU a bundled scenario names is ours and native (the parametrized tests below
    then show it loads in a C host and has no Python symbols)."""
    import tomllib

    root = FsPath(__file__).resolve().parents[2] / "scenarios"
    named = {}
    for f in sorted(root.glob("*.toml")):
        for comp in tomllib.loads(f.read_text()).get("components", {}).values():
            if "fmu" in comp:
                named.setdefault(FsPath(comp["fmu"]).stem, []).append(f.name)
                # fmus/<Name>.fmu, or the FMI 3.0 build fmus/fmi3/<Name>.fmu
                folder = FsPath(comp["fmu"]).parent
                assert folder.name == "fmus" or folder.as_posix().endswith("fmus/fmi3"), (
                    f.name, comp["fmu"])
    assert {"BroydenController", "ModelBasedController", "CausalZnnController"} <= set(named)
    assert set(named) <= set(NATIVE), {n: named[n] for n in set(named) - set(NATIVE)}


# --- (a) a C host, (b) no Python symbols, (c) fmpy validate -------------------------------
@pytest.mark.parametrize("name", NATIVE)
def test_c_host_runs_1000_steps(unzip, c_host, name):
    folder = unzip[name]
    md = read_model_description(str(folder / "modelDescription.xml"))
    vrs = output_vrs(folder)
    proc = subprocess.run([str(c_host), str(binary(folder, name)), md.guid, "1000", str(H),
                           *map(str, vrs)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    last = {int(a): float(b) for a, b in (line.split() for line in proc.stdout.split("\n")
                                          if line)}
    # the C host's values at t = 1 s equal the Python component's
    names, ref = step_alone(InProcessUnit("u", components.REGISTRY[name]), {}, None, 1000, H)
    assert_equivalent(ref[-1:], np.array([[last[v] for v in vrs]]), names)


def test_c_host_refuses_a_wrong_guid(unzip, c_host):
    proc = subprocess.run([str(c_host), str(binary(unzip["Path"], "Path")), "{wrong}", "10",
                           str(H)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert "GUID does not match" in proc.stderr


@pytest.mark.parametrize("name", NATIVE)
def test_shared_object_has_no_python_symbols(unzip, name):
    so = binary(unzip[name], name)
    undefined = subprocess.run(["nm", "-D", "--undefined-only", str(so)], check=True,
                               capture_output=True, text=True).stdout.split()
    assert undefined, "nm listed nothing: the check would be empty"
    assert not [s for s in undefined if s.lstrip("_").startswith("Py")], undefined
    defined = subprocess.run(["nm", "-D", "--defined-only", str(so)], check=True,
                             capture_output=True, text=True).stdout.split("\n")
    exported = {line.split()[-1] for line in defined if line.strip()}
    assert "fmi2DoStep" in exported
    assert all(s.startswith("fmi2") for s in exported), exported


@pytest.mark.parametrize("name", NATIVE)
def test_fmpy_validate(fmu_dir, name):
    assert validate_fmu(str(fmu_dir / f"{name}.fmu")) == []


@pytest.mark.parametrize("name", NATIVE)
def test_model_description_is_native(unzip, name):
    md = read_model_description(str(unzip[name] / "modelDescription.xml"))
    cs = md.coSimulation
    assert not cs.needsExecutionTool
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    de = md.defaultExperiment
    assert (float(de.startTime), float(de.stopTime), float(de.stepSize)) == (0.0, 20.0, 1e-3)
    root = ET.parse(unzip[name] / "modelDescription.xml").getroot()
    listed = {f.get("name") for f in root.find("CoSimulation/SourceFiles")}
    assert listed == {f"{name}.c", "fmi2_slave.c"}
    assert all((unzip[name] / "sources" / f).is_file() for f in listed)


# --- (d) the sources in the FMU rebuild it ------------------------------------------------
@pytest.mark.parametrize(("name", "params"), [
    ("Disturbance", {"kind": "gaussian", "seed": 3, "sigma": 0.1}),
    # its C file includes headers from another model's folder (../cabin_robot/)
    ("PneumaticCabinRobot", {"tau": 0.02, "seed": 3, **{f"sigma_Pa[{i}]": 1e-3
                                                          for i in range(1, 6)}})])
def test_rebuild_from_own_sources(unzip, tmp_path, name, params):
    folder = tmp_path / name
    shutil.copytree(unzip[name], folder)
    so = binary(folder, name)
    so.unlink()
    cmd = compile_command(compiler(HOST), name, HOST, so)
    subprocess.run(cmd, cwd=folder / "sources", check=True, capture_output=True)
    assert so.is_file()
    rebuilt = step_alone(FmuUnit("r", folder), params, None, 200, H)
    original = step_alone(FmuUnit("o", unzip[name]), params, None, 200, H)
    np.testing.assert_array_equal(rebuilt[1], original[1])
    assert np.ptp(rebuilt[1]) > 0


# --- (e) state -----------------------------------------------------------------------------
def _steps(unit: FmuUnit, k0: int, n: int) -> np.ndarray:
    vrs = unit.vrs(unit.outputs())
    rows = []
    for k in range(k0, k0 + n):
        rows.append(unit.get_real(vrs))
        unit.do_step(k * H, H)
    return np.array(rows)


GAUSSIAN = {"kind": "gaussian", "seed": 11, "sigma": 0.5}


def test_state_round_trip(unzip):
    u = FmuUnit("d", unzip["Disturbance"])
    try:
        u.setup(0.0, GAUSSIAN)
        _steps(u, 0, 10)
        saved = u.get_state()
        first = _steps(u, 10, 20)
        u.set_state(saved)
        again = _steps(u, 10, 20)
        np.testing.assert_array_equal(first, again)
        assert u.time == pytest.approx(30 * H)
        blob = u.serialize_state(saved)
    finally:
        u.close()
    assert blob[:8] == b"ZNNFMUS\0"
    v = FmuUnit("d2", unzip["Disturbance"])  # another instance continues from the bytes
    try:
        v.setup(0.0, {})
        v.set_state(blob)
        np.testing.assert_array_equal(_steps(v, 10, 20), first)
    finally:
        v.close()


def _fmpy_slave(folder: FsPath, name: str) -> FMU2Slave:
    md = read_model_description(str(folder / "modelDescription.xml"))
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(folder), modelIdentifier=name,
                  instanceName=name)
    s.instantiate(loggingOn=False)
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    return s


def _other_models_state(unzip) -> bytes:
    s = _fmpy_slave(unzip["Path"], "Path")
    try:
        return bytes(s.serializeFMUstate(s.getFMUstate()))
    finally:
        s.terminate()
        s.freeInstance()


def _refused(slave: FMU2Slave, blob: bytes, label: str = "") -> None:
    with pytest.raises(FMICallException) as exc:
        slave.deSerializeFMUstate(blob)
    assert exc.value.status == 3, label  # fmi2Error


def test_deserialize_refuses_garbage_and_other_models(unzip, capfd):
    s = _fmpy_slave(unzip["Disturbance"], "Disturbance")
    try:
        good = bytes(s.serializeFMUstate(s.getFMUstate()))
        cases = {
            "garbage": b"\x00" * 64 + b"not a state",
            "empty magic": b"ZNNFMUS",
            "other model": _other_models_state(unzip),
            "truncated": good[:-1],
            "extended": good + b"\0",
            "version": good[:8] + struct.pack("=I", 99) + good[12:],
            "size field": good[:-8] + struct.pack("=Q", len(good) + 8),
        }
        for label, blob in cases.items():
            _refused(s, blob, label)
        s.doStep(0.0, H)  # the instance is unharmed
        state = s.deSerializeFMUstate(good)
        s.setFMUstate(state)
        s.freeFMUstate(state)
    finally:
        s.terminate()
        s.freeInstance()


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=400), cut=st.integers(0, 400), flip=st.integers(0, 4000))
def test_deserialize_never_accepts_a_damaged_state(unzip, data, cut, flip):
    s = _fmpy_slave(unzip["Disturbance"], "Disturbance")
    try:
        good = bytes(s.serializeFMUstate(s.getFMUstate()))
        damaged = bytearray(good[:cut] + data + good[cut:]) if data else bytearray(good)
        if not data:  # flip one bit instead
            damaged[flip % len(damaged)] ^= 1 << (flip % 8)
        # magic, version, byte order, GUID (58 bytes) and the closing size field: a flip
        # elsewhere (a value) can make a valid, different state
        checked = flip % len(good) < 58 or flip % len(good) >= len(good) - 8
        if not data and not checked:
            return
        _refused(s, bytes(damaged))
    finally:
        s.freeInstance()


def test_reset_and_status(unzip):
    """fmi2Reset returns to the start values; the status queries answer as declared."""
    from fmpy.fmi2 import fmi2Boolean, fmi2Real

    s = _fmpy_slave(unzip["Disturbance"], "Disturbance")
    md = read_model_description(str(unzip["Disturbance"] / "modelDescription.xml"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    zeta = [vr[f"zeta[{i}]"] for i in range(1, 6)]
    try:
        s.terminate()
        s.reset()
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setString([vr["kind"]], ["gaussian"])
        s.exitInitializationMode()
        first = [s.getReal(zeta)]
        for k in range(5):
            s.doStep(k * H, H)
            first.append(s.getReal(zeta))
        t = fmi2Real()
        s.fmi2GetRealStatus(s.component, 2, ctypes.byref(t))  # fmi2LastSuccessfulTime
        assert t.value == pytest.approx(5 * H)
        done = fmi2Boolean(1)
        s.fmi2GetBooleanStatus(s.component, 3, ctypes.byref(done))  # fmi2Terminated
        assert done.value == 0
        s.terminate()
        s.reset()
        assert s.getString([vr["kind"]]) == [b"none"]  # start value again
        s.setupExperiment(startTime=0.0)
        s.enterInitializationMode()
        s.setString([vr["kind"]], ["gaussian"])
        s.exitInitializationMode()
        again = [s.getReal(zeta)]
        for k in range(5):
            s.doStep(k * H, H)
            again.append(s.getReal(zeta))
        assert again == first and np.ptp(first) > 0
    finally:
        s.freeInstance()


# --- errors reach the logger, with the reason ----------------------------------------------
def test_invalid_parameters_are_fmi2error_with_every_reason(unzip):
    u = FmuUnit("p", unzip["Path"], logging_on=False)
    with pytest.raises(UnitError) as exc:
        u.setup(0.0, {"shape": "square", "duration": -1.0, "size": -2.0})
    u.close()
    e = exc.value
    assert e.function == "fmi2ExitInitializationMode" and e.status == "fmi2Error"
    for text in ("shape = 'square' must be one of ['circle', 'clover']",
                 "duration = -1.0 is out of range: allowed duration > 0 s",
                 "size = -2.0 is out of range: allowed size >= 0 m"):
        assert text in str(e)


@pytest.mark.parametrize("call, reason", [
    ("set_output", "is an output and cannot be set"),
    ("unknown_vr", "unknown value reference 999"),
    ("wrong_type", "is a String variable, not Real"),
    ("fixed_parameter", "is a fixed parameter"),
])
def test_bad_access_is_fmi2error_with_reason(unzip, call, reason):
    u = FmuUnit("p", unzip["Path"], logging_on=False)
    try:
        u.setup(0.0, {})
        vr = {"set_output": u.variables["Pd[1]"].vr, "unknown_vr": 999,
              "wrong_type": u.variables["shape"].vr,
              "fixed_parameter": u.variables["size"].vr}[call]
        with pytest.raises(UnitError) as exc:
            u.set_real(np.array([vr], dtype=np.uint32), np.array([1.0]))
        assert exc.value.status == "fmi2Error"
        assert reason in str(exc.value)
    finally:
        u.close()


def test_step_at_the_wrong_time_is_refused(unzip):
    u = FmuUnit("p", unzip["Path"], logging_on=False)
    try:
        u.setup(0.0, {})
        with pytest.raises(UnitError, match="differs from the FMU's time"):
            u.do_step(0.5, H)
    finally:
        u.close()


# --- noise: the C and Python generators give the same bits and doubles --------------------
NOISE_PROBE = r"""
#include <stdio.h>
#include "noise.h"
int main(void) {
    unsigned long long seeds[] = {0ULL, 1ULL, 7ULL, 12345ULL, 0xFFFFFFFFFFFFFFFFULL};
    for (int a = 0; a < 5; a++)
        for (unsigned long long step = 0; step < 40; step += 3)
            for (unsigned long long j = 0; j < 7; j++) {
                double g = noise_gauss(seeds[a], step, j);
                printf("%llu %llu %llu %016llx %a\n", seeds[a], step, j,
                       (unsigned long long)noise_bits(seeds[a], step, j), g);
            }
    return 0;
}
"""


def test_noise_c_equals_python_bitwise(tmp_path):
    (tmp_path / "probe.c").write_text(NOISE_PROBE)
    exe = tmp_path / "probe"
    subprocess.run([*compiler(HOST), "-O2", "-ffp-contract=off", f"-I{NATIVE_SRC}",
                    str(tmp_path / "probe.c"), "-o", str(exe), "-lm"], check=True,
                   capture_output=True)
    lines = subprocess.run([str(exe)], check=True, capture_output=True,
                           text=True).stdout.split("\n")
    rows = [line.split() for line in lines if line]
    assert len(rows) == 5 * 14 * 7
    for seed, step, j, bits, g in rows:
        seed, step, j = int(seed), int(step), int(j)
        assert noise.bits(seed, step, j) == int(bits, 16)
        assert noise.gauss(seed, step, j) == float.fromhex(g), (seed, step, j)


# --- (f) native equals Python ----------------------------------------------------------------
RUN_STEPS = 20000  # the paper's 20 s at 1 ms


@pytest.mark.parametrize("params", [{"shape": "circle"}, {"shape": "clover", "size": 0.02}],
                         ids=["circle", "clover"])
def test_path_whole_run_equals_python(unzip, params):
    ref = step_alone(InProcessUnit("u", DesiredPath), params, None, RUN_STEPS, H)
    nat = step_alone(FmuUnit("u", unzip["Path"]), params, None, RUN_STEPS, H)
    assert_equivalent(ref, nat)
    assert np.ptp(ref[1]) > 0.05  # a moving path, not a trivial comparison


@pytest.mark.parametrize("params", [
    {"kind": "none"},
    {"kind": "sinusoidal", "amplitude": 0.005, "frequency": 0.125},
    {"kind": "abrupt", "amplitude": 0.04, "onset": 10.0, "duration": 1.0},
    {"kind": "gaussian", "sigma": 0.001, "seed": 4},
], ids=lambda p: p["kind"])
def test_disturbance_whole_run_equals_python(unzip, params):
    ref = step_alone(InProcessUnit("u", Disturbance), params, None, RUN_STEPS, H)
    nat = step_alone(FmuUnit("u", unzip["Disturbance"]), params, None, RUN_STEPS, H)
    assert_equivalent(ref, nat)
    if params["kind"] != "none":
        assert np.ptp(ref[1]) > 0


finite = st.floats(allow_nan=False, allow_infinity=False)


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(shape=st.sampled_from(["circle", "clover"]), size=st.floats(0.0, 1.0),
       duration=st.floats(0.05, 100.0), tilt=st.floats(-math.pi, math.pi),
       start=st.lists(st.floats(-1, 1), min_size=3, max_size=3),
       orient=st.lists(st.floats(-3, 3), min_size=2, max_size=2),
       h=st.sampled_from([1e-3, 2.5e-3, 0.01, 0.1]), t0=st.floats(0.0, 50.0))
def test_path_random_parameters_equal_python(unzip, shape, size, duration, tilt, start,
                                              orient, h, t0):
    params = {"shape": shape, "size": size, "duration": duration, "tilt": tilt,
              **{f"start[{i + 1}]": v for i, v in enumerate(start)},
              **{f"orientation[{i + 1}]": v for i, v in enumerate(orient)}}
    ref = step_alone(InProcessUnit("u", DesiredPath), params, None, 60, h, t0)
    nat = step_alone(FmuUnit("u", unzip["Path"]), params, None, 60, h, t0)
    assert_equivalent(ref, nat)


@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kind=st.sampled_from(["none", "sinusoidal", "abrupt", "gaussian"]),
       amplitude=st.floats(-1, 1), frequency=st.floats(0, 50), onset=st.floats(0, 0.2),
       duration=st.floats(0, 0.2), sigma=st.floats(0, 10), seed=st.integers(0, 2**31 - 1),
       mask=st.lists(st.floats(-2, 2), min_size=5, max_size=5),
       h=st.sampled_from([1e-3, 2.5e-3, 0.01]))
def test_disturbance_random_parameters_equal_python(unzip, kind, amplitude, frequency, onset,
                                                    duration, sigma, seed, mask, h):
    params = {"kind": kind, "amplitude": amplitude, "frequency": frequency, "onset": onset,
              "duration": duration, "sigma": sigma, "seed": seed,
              **{f"mask[{i + 1}]": v for i, v in enumerate(mask)}}
    ref = step_alone(InProcessUnit("u", Disturbance), params, None, 80, h)
    nat = step_alone(FmuUnit("u", unzip["Disturbance"]), params, None, 80, h)
    assert_equivalent(ref, nat)


@pytest.mark.parametrize("noise_params", [
    {"kind": "sinusoidal", "amplitude": 0.005}, {"kind": "gaussian", "sigma": 0.002}],
    ids=["sinusoidal", "gaussian"])
def test_paper_loop_with_native_units_equals_python(unzip, noise_params):
    """Every recorded signal of the closed loop, native where available, vs all Python."""
    params = {"noise": noise_params}
    folders = {cls: unzip[cls.fmu_name] for cls in map(components.REGISTRY.get, NATIVE)}

    def make(name, cls):
        return FmuUnit(name, folders[cls]) if cls in folders else InProcessUnit(name, cls)

    runs = []
    for maker in (InProcessUnit, make):
        m = paper_loop(1.0, H, params=params, make=maker)
        try:
            m.run()
            runs.append(m.results[:m.ticks_done].copy())
            names = [f"{unit}.{name}" for unit, name in m.plan.signals]
            units = {u.name: u for u in m.units}
            physical = [units[u].variables[n].physical_unit for u, n in m.plan.signals]
        finally:
            for u in m.units:
                u.close()
    # the plant and the controller are native too: each signal against its quantity's range
    assert_equivalent(runs[0], runs[1], names, scales=quantity_scale(runs[0], physical))


def test_equivalence_helper_can_fail(unzip):
    """The helper catches a difference of 1e-6 of a signal's range."""
    names, ref = step_alone(InProcessUnit("u", DesiredPath), {}, None, 100, H)
    other = ref.copy()
    other[50, 0] += 1e-6 * np.ptp(ref[:, 0])
    with pytest.raises(AssertionError, match=names[0].replace("[", r"\[")):
        assert_equivalent((names, ref), (names, other))


def test_native_fmu_archive_holds_its_sources(fmu_dir):
    with zipfile.ZipFile(fmu_dir / "Disturbance.fmu") as z:
        files = set(z.namelist())
    for f in ("Disturbance.c", "fmi2_slave.c", "model.h", "noise.h", "Disturbance_ports.h",
              "ports.h", "fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"):
        assert f"sources/{f}" in files
    assert f"binaries/{HOST}/Disturbance{SUFFIX}" in files


# --- scenarios name either flavour ----------------------------------------------------------
def test_scenario_names_native_or_pythonfmu():
    """``fmus/<Name>.fmu`` is native where the model has a C file; ``fmus/python/<Name>.fmu``
    is its pythonfmu FMU. Both are built on demand and run the same numbers."""
    from orchestrator.cosim.scenario import FMU_DIR, PROJECT_ROOT, build_fmus, check_scenario
    from orchestrator.run.session import Simulation

    text = (PROJECT_ROOT / "scenarios" / "paper_circle.toml").read_text()
    python = text.replace('"../fmus/Path.fmu"', '"../fmus/python/Path.fmu"')
    assert python != text
    here = PROJECT_ROOT / "scenarios" / "paper_circle.toml"
    build_fmus(text, here.parent)
    build_fmus(python, here.parent)
    native_sc = check_scenario(text, here, stop_time=0.2)
    python_sc = check_scenario(python, here, stop_time=0.2)
    assert native_sc.components["path"].fmu == (FMU_DIR / "Path.fmu").resolve()
    assert python_sc.components["path"].fmu == (FMU_DIR / "python" / "Path.fmu").resolve()
    tools = {}
    for label, sc in (("native", native_sc), ("python", python_sc)):
        md = read_model_description(str(sc.components["path"].fmu))
        tools[label] = md.generationTool
    assert "(C)" in tools["native"] and "PythonFMU" in tools["python"]
    runs = []
    for sc in (native_sc, python_sc):
        with Simulation(sc, keep_results=True) as sim:
            sim.run()
            runs.append(sim.master.results[:sim.master.ticks_done].copy())
    assert runs[0].shape[0] == 201
    assert_equivalent(runs[0], runs[1])


# --- cross-builds through zig ---------------------------------------------------------------
@pytest.mark.skipif(importlib.util.find_spec("ziglang") is None,
                    reason="cross-builds need the ziglang package (a dependency)")
def test_cross_build_win64_and_darwin64(tmp_path):
    """One FMU with Windows and macOS binaries beside the Linux one (the first zig build of
    a target fills zig's cache and takes minutes; later ones seconds)."""
    from components.fmu.native.build import build_native_fmu

    fmu = build_native_fmu(DesiredPath, tmp_path, ["linux64", "win64", "darwin64"])
    with zipfile.ZipFile(fmu) as z:
        names = set(z.namelist())
        dll = z.read("binaries/win64/Path.dll")
        dylib = z.read("binaries/darwin64/Path.dylib")
    assert {"binaries/linux64/Path.so", "binaries/win64/Path.dll",
            "binaries/darwin64/Path.dylib"} <= names
    assert not [n for n in names if n.endswith((".lib", ".pdb"))]
    assert dll[:2] == b"MZ" and b"fmi2DoStep" in dll
    assert dylib[:4] == bytes.fromhex("cffaedfe") and b"fmi2DoStep" in dylib  # Mach-O 64
    assert validate_fmu(str(fmu)) == []


def test_state_and_error_paths_are_memory_safe(unzip, tmp_path):
    """tests/native/state_fuzz.c against the Disturbance rebuilt from its sources with
    AddressSanitizer and UndefinedBehaviorSanitizer (leaks included): 20000 damaged states,
    bad buffers and value references, reset and free, without one memory error."""
    folder = unzip["Disturbance"]
    cc = compiler(HOST)
    san = ["-g", "-O1", "-fsanitize=address,undefined", "-fno-omit-frame-pointer",
           "-fno-sanitize-recover=undefined"]
    so, host = tmp_path / "D.so", tmp_path / "state_fuzz"
    try:
        subprocess.run([*cc, *san, "-fPIC", "-shared", "-I.", "Disturbance.c", "fmi2_slave.c",
                        "-o", str(so), "-lm"], cwd=folder / "sources", check=True,
                       capture_output=True)
        subprocess.run([*cc, *san, f"-I{fmi_headers_dir()}",
                        str(FsPath(__file__).resolve().parents[1] / "native" / "state_fuzz.c"),
                        "-o", str(host), "-ldl"], check=True, capture_output=True)
    except subprocess.CalledProcessError as exc:
        pytest.skip(f"no sanitizer runtime for this compiler: {exc.stderr[-200:]!r}")
    md = read_model_description(str(folder / "modelDescription.xml"))
    kind = next(v.valueReference for v in md.modelVariables if v.name == "kind")
    proc = subprocess.run([str(host), str(so), md.guid, str(kind)], capture_output=True,
                          text=True, timeout=300,
                          env={"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0"})
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Sanitizer" not in proc.stderr and "runtime error" not in proc.stderr
    refused = int(proc.stdout.split()[1])
    assert 19000 < refused < 20000  # a flipped bit in a value is a valid state


def test_two_processes_building_one_fmu_build_it_once(tmp_path):
    """Two runs (or test workers) on a fresh checkout: one builds, the other waits on the
    build lock and finds the FMU up to date."""
    import sys

    script = ("import sys; from components.fmu.build import ensure_built; "
              "ensure_built(['Path'], sys.argv[1], log=print)")
    procs = [subprocess.Popen([sys.executable, "-c", script, str(tmp_path)], text=True,
                              stdout=subprocess.PIPE, cwd=FsPath(__file__).parents[2])
             for _ in range(2)]
    outputs = [p.communicate(timeout=120)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outputs
    assert sorted("built" in out for out in outputs) == [False, True], outputs
    assert any("up to date" in out for out in outputs), outputs
    assert zipfile.ZipFile(tmp_path / "Path.fmu").testzip() is None
