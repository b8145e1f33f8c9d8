"""The FMI 3.0 builds of the native models (``fmus/fmi3/<Name>.fmu``): valid, one array
variable per vector port, loadable by a C host, and equal bit for bit to the FMI 2.0 build
of the same model file driven the same way (by a C host and by fmpy's own simulation).

The tests that run a scenario through our master skip until the master has an FMI 3 unit
(detected: the master refuses an FMI 3 FMU today), with the master's own reason.
"""

from __future__ import annotations

import ctypes
import re
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path as FsPath

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Slave, fmi3IntermediateUpdateCallback, fmi3LogMessageCallback
from fmpy.validation import validate_fmu

import components
from components.contract import Type
from components.fmu.build import FMI3_SUBDIR, build_model
from components.fmu.description3 import TYPE3, time_reference, variable_unit
from components.fmu.native.build import (
    PLATFORMS,
    MissingDependency,
    binary_folder,
    compiler,
    fmi_headers_dir,
    has_native,
    host_platform,
    source_hash,
)
from components.fmu.stamp import stored_hash
from tests.fmi3_support import build_and_skip_unless_master_runs, fmi3_models
from tests.native_equivalence import unzipped

NATIVE = [n for n, cls in components.REGISTRY.items() if has_native(cls)]
HOST = host_platform()
SUFFIX = PLATFORMS[HOST][1]
TESTS = FsPath(__file__).resolve().parents[1]
ROOT = TESTS.parent
H = 1e-3

pytestmark = pytest.mark.skipif(HOST != "linux64", reason="the C hosts use dlopen (linux)")


@pytest.fixture(scope="module")
def fmi3_dir(fmu_dir):
    """Every native model's FMI 3.0 build, beside the FMI 2.0 ones in ``fmu_dir``."""
    out = fmu_dir / FMI3_SUBDIR
    for name in NATIVE:
        try:
            build_model(components.REGISTRY[name], out, flavour="fmi3")
        except MissingDependency:  # MuJoCo not installed: its test skips
            pass
    return out


def fmi3_fmu(fmi3_dir: FsPath, name: str) -> FsPath:
    path = fmi3_dir / f"{name}.fmu"
    if not path.is_file():
        pytest.skip(f"{name}: not built here (an optional package is missing)")
    return path


@pytest.fixture(scope="module")
def unzip(fmu_dir, fmi3_dir, tmp_path_factory):
    """(FMI 2 folder, FMI 3 folder) of a model, each extracted once."""
    root = tmp_path_factory.mktemp("fmi3")
    cache: dict[str, tuple[FsPath, FsPath]] = {}

    def get(name: str) -> tuple[FsPath, FsPath]:
        if name not in cache:
            cache[name] = (unzipped(fmu_dir / f"{name}.fmu", root / "fmi2" / name),
                           unzipped(fmi3_fmu(fmi3_dir, name), root / "fmi3" / name))
        return cache[name]
    return get


def _host(tmp_path_factory, source: str) -> FsPath:
    out = tmp_path_factory.mktemp(source) / source
    cmd = [*compiler(HOST), "-O2", f"-I{fmi_headers_dir()}", str(TESTS / "native" /
           f"{source}.c"), "-o", str(out), "-ldl", "-lm"]
    subprocess.run(cmd, check=True, capture_output=True)
    return out


@pytest.fixture(scope="module")
def c_hosts(tmp_path_factory):
    """The FMI 2.0 and FMI 3.0 C hosts (tests/native/c_host.c, c_host3.c)."""
    return _host(tmp_path_factory, "c_host"), _host(tmp_path_factory, "c_host3")


# --- the modelDescription ---------------------------------------------------------------
@pytest.mark.parametrize("name", NATIVE)
def test_fmpy_validate(fmi3_dir, name):
    assert validate_fmu(str(fmi3_fmu(fmi3_dir, name))) == []


@pytest.mark.parametrize("name", NATIVE)
def test_each_port_is_one_variable_with_its_dimension(fmi3_dir, name):
    cls = components.REGISTRY[name]
    md = read_model_description(str(fmi3_fmu(fmi3_dir, name)))
    assert md.fmiVersion == "3.0" and md.coSimulation is not None
    assert md.modelExchange is None
    cs = md.coSimulation  # fmpy names the FMI 3 attributes as FMI 2's
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    assert not cs.hasEventMode and not cs.providesIntermediateUpdate
    variables = {v.name: v for v in md.modelVariables}
    time = variables.pop("time")
    assert (time.causality, time.valueReference) == ("independent", time_reference(cls))
    assert set(variables) == {p.name for p in cls.ports}
    for port, vr in cls.layout():
        v = variables[port.name]
        assert (v.type, v.valueReference, v.causality) == (TYPE3[port.type], vr,
                                                            port.kind.value)
        assert [int(d.start) for d in v.dimensions] == ([port.size] if port.is_vector else [])
        if port.type is Type.REAL:
            assert v.unit == variable_unit(port)
        if port.kind.value != "output" and port.type is Type.REAL:
            starts = [float(s) for s in str(v.start).split()]
            assert starts == [float(s) for s in port.start_values()]
    outputs = {u.variable.name: {d.name for d in u.dependencies} for u in md.outputs}
    assert outputs == {p.name: set(p.depends_on) for p in cls.ports
                       if p.kind.value == "output"}


def test_a_mixed_unit_vector_declares_no_unit_and_lists_them():
    """Pa mixes m and rad: one unit per FMI 3 variable cannot say that, so none is declared
    and the description gives the unit of each element; q (all m) keeps its unit."""
    from components.fmu.description3 import model_description3

    root = model_description3(components.REGISTRY["CabinRobot"], "{x}", "CabinRobot", {},
                              generation_tool="test")
    pa = root.find("ModelVariables/Float64[@name='Pa']")
    assert pa.get("unit") is None
    assert "units m, m, m, rad, rad" in pa.get("description")
    assert root.find("ModelVariables/Float64[@name='q']").get("unit") == "m"
    assert root.find("ModelVariables/Float64[@name='backbone']/Dimension").get("start") == "66"


def test_a_declared_valid_range_becomes_min_and_max():
    """A port carrying ``fmi_min``/``fmi_max`` (the valid range declared on the port) gets
    them as the variable's min/max; one without declares neither."""
    from dataclasses import dataclass

    from components.contract import Component, Kind, Port
    from components.fmu.description3 import model_description3

    @dataclass(frozen=True)
    class Ranged(Port):
        fmi_min: float | None = None
        fmi_max: float | None = None

    class Model(Component):
        fmu_name = "Ranged"
        ports = (Ranged("gain", Kind.PARAMETER, "1", 1.0, fmi_min=0.0, fmi_max=10.0),
                 Ranged("count", Kind.PARAMETER, "1", 2, type=Type.INTEGER, fmi_min=1),
                 Port("y", Kind.OUTPUT))

    root = model_description3(Model, "{x}", "Ranged", {}, generation_tool="test")
    gain, count, y = (root.find(f"ModelVariables/*[@name='{n}']")
                      for n in ("gain", "count", "y"))
    assert (gain.get("min"), gain.get("max")) == ("0.0", "10.0")
    assert (count.tag, count.get("min"), count.get("max")) == ("Int32", "1", None)
    assert y.get("min") is None and y.get("max") is None


def test_compile_command_uses_the_plumbing_of_the_version(tmp_path):
    from components.fmu.native.build import compile_command

    for version, slave in ((2, "fmi2_slave.c"), (3, "fmi3_slave.c")):
        cmd = compile_command(["cc"], "Path", "linux64", tmp_path / "Path.so", version=version)
        assert cmd[cmd.index("Path.c") + 1] == slave
    assert (binary_folder("linux64", 3), binary_folder("win64", 3),
            binary_folder("darwin64", 3)) == ("x86_64-linux", "x86_64-windows", "x86_64-darwin")


def test_build_description_lists_the_compiled_files(unzip):
    _, folder = unzip("Path")
    root = ET.parse(folder / "sources" / "buildDescription.xml").getroot()
    listed = {f.get("name") for f in root.iter("SourceFile")}
    assert listed == {"Path.c", "fmi3_slave.c"}
    assert all((folder / "sources" / f).is_file() for f in listed)
    assert (folder / "binaries" / binary_folder(HOST, 3) / f"Path{SUFFIX}").is_file()


# --- the build: where it goes, its stamp -------------------------------------------------
def test_fmi3_build_has_its_own_stamp_and_is_kept_when_unchanged(fmu_dir, fmi3_dir, tmp_path):
    cls = components.REGISTRY["Path"]
    h2, h3 = source_hash(cls, [HOST]), source_hash(cls, [HOST], version=3)
    assert h2 != h3
    assert stored_hash(fmu_dir / "Path.fmu") == h2
    assert stored_hash(fmi3_dir / "Path.fmu") == h3
    assert (fmi3_dir / "Path.sha256").read_text().split()[0] == h3
    lines: list[str] = []
    build_model(cls, fmi3_dir, flavour="fmi3", log=lines.append)
    assert lines == [f"{fmi3_dir / 'Path.fmu'}: up to date (native, FMI 3.0)"]
    md2 = read_model_description(str(fmu_dir / "Path.fmu"))
    md3 = read_model_description(str(fmi3_dir / "Path.fmu"))
    assert md2.guid != md3.instantiationToken  # two binaries, two tokens


# --- a C host, symbols ------------------------------------------------------------------
def _real_outputs(cls) -> list[tuple[int, int]]:
    return [(vr, p.width) for p, vr in cls.layout()
            if p.kind.value == "output" and p.type is Type.REAL]


@pytest.mark.parametrize("name", NATIVE)
def test_c_host_loads_fmi3_and_equals_fmi2_bitwise(unzip, c_hosts, name):
    """1000 steps in a C host: every Real output (arrays read whole, with nValues) equals
    the FMI 2.0 build's in the FMI 2.0 C host, bit for bit."""
    cls = components.REGISTRY[name]
    f2, f3 = unzip(name)
    outs = _real_outputs(cls)
    md2 = read_model_description(str(f2 / "modelDescription.xml"))
    md3 = read_model_description(str(f3 / "modelDescription.xml"))
    so2 = f2 / "binaries" / binary_folder(HOST, 2) / f"{name}{SUFFIX}"
    so3 = f3 / "binaries" / binary_folder(HOST, 3) / f"{name}{SUFFIX}"
    flat = [vr + i for vr, n in outs for i in range(n)]
    p2 = subprocess.run([str(c_hosts[0]), str(so2), md2.guid, "1000", str(H), *map(str, flat)],
                        capture_output=True, text=True, timeout=60)
    p3 = subprocess.run([str(c_hosts[1]), str(so3), md3.instantiationToken, "1000", str(H),
                         *(f"{vr}:{n}" for vr, n in outs)],
                        capture_output=True, text=True, timeout=60)
    assert p2.returncode == 0, p2.stderr
    assert p3.returncode == 0, p3.stderr
    v2 = {int(a): b for a, b in (line.split() for line in p2.stdout.splitlines())}
    v3 = {int(a) + int(i): b for a, i, b in (line.split() for line in p3.stdout.splitlines())}
    assert len(v3) == len(flat) > 0
    assert v3 == v2  # printed with 17 digits: equal text is equal bits


def test_c_host_refuses_a_wrong_token(unzip, c_hosts):
    _, f3 = unzip("Path")
    so = f3 / "binaries" / binary_folder(HOST, 3) / f"Path{SUFFIX}"
    proc = subprocess.run([str(c_hosts[1]), str(so), "{wrong}", "10", str(H)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert "Path: instantiationToken does not match" in proc.stderr


@pytest.mark.parametrize("name", NATIVE)
def test_shared_object_exports_fmi3_only_and_no_python(unzip, name):
    so = unzip(name)[1] / "binaries" / binary_folder(HOST, 3) / f"{name}{SUFFIX}"
    undefined = subprocess.run(["nm", "-D", "--undefined-only", str(so)], check=True,
                               capture_output=True, text=True).stdout.split()
    assert undefined and not [s for s in undefined if s.lstrip("_").startswith("Py")]
    defined = subprocess.run(["nm", "-D", "--defined-only", str(so)], check=True,
                             capture_output=True, text=True).stdout.splitlines()
    exported = {line.split()[-1] for line in defined if line.strip()}
    # every function fmi3Functions.h declares (fmpy loads them all)
    header = (fmi_headers_dir() / "fmi3Functions.h").read_text()
    declared = set(re.findall(r"FMI3_Export \w+TYPE\s+(fmi3\w+);", header))
    assert len(declared) > 70  # the regex found them
    assert exported == declared


# --- fmpy's own simulation: FMI 3 == FMI 2 -------------------------------------------------
def _flat(result: np.ndarray, name: str) -> np.ndarray:
    """FMI 3 array column ``name`` as (rows, n); FMI 2 columns ``name[i]`` stacked alike."""
    if name in result.dtype.names:
        return np.asarray(result[name]).reshape(len(result), -1)
    cols = [c for c in result.dtype.names if c.startswith(f"{name}[")]
    return np.stack([result[c] for c in cols], axis=1)


def _signal3(t: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    sig = np.zeros(len(t), dtype=[("time", float), ("qdot", float, (qdot.shape[1],))])
    sig["time"], sig["qdot"] = t, qdot
    return sig


def _signal2(t: np.ndarray, qdot: np.ndarray) -> np.ndarray:
    names = [f"qdot[{i + 1}]" for i in range(qdot.shape[1])]
    sig = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in names])
    sig["time"] = t
    for i, n in enumerate(names):
        sig[n] = qdot[:, i]
    return sig


@pytest.mark.parametrize(("name", "params", "with_input"), [
    ("Path", {}, False),
    ("Path", {"shape": "clover", "size": 0.03}, False),
    ("Disturbance", {"kind": "gaussian", "seed": 3, "sigma": 0.1}, False),
    ("CabinRobot", {}, True)])
def test_fmpy_simulation_of_fmi3_equals_fmi2(fmu_dir, fmi3_dir, name, params, with_input):
    cls = components.REGISTRY[name]
    stop = 0.2
    kw = dict(stop_time=stop, step_size=H, output_interval=H, start_values=params)
    if with_input:  # a bellow-rate ramp and sine (m/s), the same on both
        t = np.arange(0.0, stop + H / 2, H)
        qdot = np.stack([1e-3 * np.sin(40 * t + i) for i in range(6)], axis=1)
        r3 = simulate_fmu(str(fmi3_fmu(fmi3_dir, name)), input=_signal3(t, qdot), **kw)
        r2 = simulate_fmu(str(fmu_dir / f"{name}.fmu"), input=_signal2(t, qdot), **kw)
    else:
        r3 = simulate_fmu(str(fmi3_fmu(fmi3_dir, name)), **kw)
        r2 = simulate_fmu(str(fmu_dir / f"{name}.fmu"), **kw)
    np.testing.assert_array_equal(r3["time"], r2["time"])
    outputs = [p for p in cls.ports if p.kind.value == "output" and p.type is Type.REAL]
    assert outputs
    moved = False
    for port in outputs:
        a3, a2 = _flat(r3, port.name), _flat(r2, port.name)
        assert a3.shape == a2.shape == (len(r2), port.width), port.name
        np.testing.assert_array_equal(a3, a2, err_msg=port.name)
        moved |= bool(np.ptp(a3) > 0)
    assert moved  # the run did something


# --- the FMI 3 calls through fmpy: state, arrays, refusals ---------------------------------
class Logged:
    """An FMU3Slave of one build with its log messages collected."""

    def __init__(self, folder: FsPath, name: str, **instantiate):
        self.md = read_model_description(str(folder / "modelDescription.xml"))
        self.messages: list[str] = []
        self.fmu = FMU3Slave(guid=self.md.instantiationToken, unzipDirectory=str(folder),
                             modelIdentifier=name, instanceName="t")

        def log(env, status, category, message):
            self.messages.append(message.decode())
        self.fmu.instantiate(logMessage=log, **instantiate)

    def vr(self, name: str) -> int:
        return next(v.valueReference for v in self.md.modelVariables if v.name == name)


def test_state_get_set_serialize_round_trip(unzip):
    _, folder = unzip("Disturbance")
    u = Logged(folder, "Disturbance")
    f = u.fmu
    f.setString([u.vr("kind")], ["gaussian"])
    f.setFloat64([u.vr("sigma")], [0.5])
    f.enterInitializationMode()
    f.exitInitializationMode()
    zeta = u.vr("zeta")

    def run(k0: int, n: int) -> np.ndarray:
        rows = []
        for k in range(k0, k0 + n):
            rows.append(f.getFloat64([zeta], 5))
            f.doStep(k * H, H)
        return np.array(rows)
    run(0, 10)
    state = f.getFMUState()
    first = run(10, 20)
    f.setFMUState(state)
    again = run(10, 20)
    blob = f.serializeFMUState(state)
    f.setFMUState(f.deserializeFMUState(blob))
    third = run(10, 20)
    f.freeFMUState(state)
    f.terminate()
    f.freeInstance()
    assert first.shape == (20, 5) and np.ptp(first) > 0
    np.testing.assert_array_equal(first, again)
    np.testing.assert_array_equal(first, third)


def test_reset_restarts_from_the_start_values_and_log_categories_are_checked(unzip):
    _, folder = unzip("Disturbance")
    u = Logged(folder, "Disturbance")
    f, zeta = u.fmu, u.vr("zeta")

    def run() -> np.ndarray:
        f.setString([u.vr("kind")], ["gaussian"])
        f.enterInitializationMode()
        f.exitInitializationMode()
        rows = []
        for k in range(10):
            rows.append(f.getFloat64([zeta], 5))
            f.doStep(k * H, H)
        return np.array(rows)
    first = run()
    f.reset()
    assert f.getString([u.vr("kind")]) == ["none"]  # the start value again
    np.testing.assert_array_equal(run(), first)
    assert np.ptp(first) > 0
    f.setDebugLogging(True, ["logCalls", "logStatusError"])  # the declared categories
    assert u.messages == []
    with pytest.raises(FMICallException):
        f.setDebugLogging(True, ["logEverything"])
    assert "unknown log category 'logEverything'" in u.messages[-1]
    f.freeInstance()


def test_array_access_checks_nvalues_and_element_references(unzip):
    _, folder = unzip("Path")
    u = Logged(folder, "Path")
    f, pd = u.fmu, u.vr("Pd")
    f.enterInitializationMode()
    f.exitInitializationMode()
    both = f.getFloat64([pd, u.vr("Pd_dot")], 10)
    np.testing.assert_array_equal(both[:5], f.getFloat64([pd], 5))
    assert f.getFloat64([u.vr("time")], 1) == [0.0]
    lib = f.dll
    vr = (ctypes.c_uint32 * 1)(pd)
    out = (ctypes.c_double * 10)()
    assert lib.fmi3GetFloat64(f.component, vr, 1, out, 4) == 3
    assert "nValues = 4, but the 1 variable holds 5 values" in u.messages[-1]
    vr[0] = pd + 1  # the second element of Pd: not a variable in FMI 3
    assert lib.fmi3GetFloat64(f.component, vr, 1, out, 1) == 3
    assert f"unknown value reference {pd + 1}" in u.messages[-1]
    vr[0] = pd
    assert lib.fmi3GetFloat32(f.component, vr, 1, (ctypes.c_float * 5)(), 5) == 3
    assert "is a Float64 variable, not Float32" in u.messages[-1]
    assert lib.fmi3EnterEventMode(f.component) == 3
    assert "no event mode" in u.messages[-1] and "Path" in u.messages[-1]
    assert lib.fmi3GetClock(f.component, vr, 1, (ctypes.c_bool * 1)()) == 3
    assert "no Clock variables" in u.messages[-1]
    f.terminate()
    f.freeInstance()


def test_event_mode_is_refused_at_instantiation_naming_the_fmu(unzip):
    _, folder = unzip("Path")
    with pytest.raises(Exception, match="Failed to instantiate"):
        Logged(folder, "Path", eventModeUsed=True)
    md = read_model_description(str(folder / "modelDescription.xml"))
    messages: list[str] = []
    fmu = FMU3Slave(guid=md.instantiationToken, unzipDirectory=str(folder),
                    modelIdentifier="Path", instanceName="t")
    cb = fmi3LogMessageCallback(lambda env, status, cat, msg: messages.append(msg.decode()))
    inst = fmu.dll.fmi3InstantiateCoSimulation(b"t", md.instantiationToken.encode(), b"",
                                               False, False, True, False, None, 0, None, cb,
                                               fmi3IntermediateUpdateCallback())
    assert not inst
    assert messages == ["fmi3InstantiateCoSimulation: Path has no event mode (hasEventMode "
                        "= false): instantiate it with eventModeUsed = false"]
    # early return is the importer's permission, never used: instantiation succeeds
    u = Logged(folder, "Path", earlyReturnAllowed=True)
    u.fmu.freeInstance()


def test_a_model_that_ends_the_run_sets_terminate_simulation(tmp_path):
    """A model asking to end (tests/stop_model: at stop_time = 5 ms) gives FMI 3
    terminateSimulation on that step and FMI 2 fmi2Discard with fmi2Terminated; a further
    step is refused in both."""
    from fmpy.fmi2 import FMU2Slave, fmi2Terminated

    from tests.stop_model import Stopper

    f3 = unzipped(build_model(Stopper, tmp_path / "3", flavour="fmi3"), tmp_path / "u3")
    f2 = unzipped(build_model(Stopper, tmp_path / "2"), tmp_path / "u2")
    u = Logged(f3, "Stopper")
    u.fmu.enterInitializationMode()
    u.fmu.exitInitializationMode()
    flags = [u.fmu.doStep(k * H, H) for k in range(5)]
    assert [f[1] for f in flags] == [False] * 4 + [True]  # terminateSimulation
    assert not any(f[0] or f[2] for f in flags)  # no event, no early return
    assert [f[3] for f in flags] == [k * H + H for k in range(5)]  # lastSuccessfulTime
    event, stop, early, last = ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()
    assert u.fmu.dll.fmi3DoStep(u.fmu.component, 5 * H, H, True, ctypes.byref(event),
                                ctypes.byref(stop), ctypes.byref(early),
                                ctypes.byref(last)) == 3
    assert "the model ended the simulation" in u.messages[-1]
    u.fmu.terminate()
    u.fmu.freeInstance()
    md2 = read_model_description(str(f2 / "modelDescription.xml"))
    fmu2 = FMU2Slave(guid=md2.guid, unzipDirectory=str(f2), modelIdentifier="Stopper",
                     instanceName="t")
    fmu2.instantiate()
    fmu2.enterInitializationMode()
    fmu2.exitInitializationMode()
    status = [fmu2.dll.fmi2DoStep(fmu2.component, k * H, H, True) for k in range(6)]
    assert status == [0] * 4 + [2, 3]  # fmi2OK, fmi2Discard at the end, then fmi2Error
    assert fmu2.getBooleanStatus(fmi2Terminated)
    fmu2.terminate()
    fmu2.freeInstance()


# --- through our master (after the FMI 3 unit lands) ---------------------------------------
@pytest.fixture(scope="module")
def project_fmi3(project_fmus):
    """The FMI 3 builds the bundled scenario names, in the project's fmus/fmi3/; skips
    while the master refuses FMI 3."""
    scenario = ROOT / "scenarios" / "paper_circle_causal_fmi3.toml"
    return build_and_skip_unless_master_runs(fmi3_models(scenario), project_fmus)


def test_the_fmi3_scenario_is_the_default_loop_on_the_fmi3_builds():
    import tomllib

    base = tomllib.loads((ROOT / "scenarios" / "paper_circle_causal.toml").read_text())
    fmi3 = tomllib.loads((ROOT / "scenarios" / "paper_circle_causal_fmi3.toml").read_text())
    assert set(fmi3_models(ROOT / "scenarios" / "paper_circle_causal_fmi3.toml")) == {
        FsPath(c["fmu"]).stem for c in base["components"].values()}
    for comp in base["components"].values():
        comp["fmu"] = comp["fmu"].replace("../fmus/", f"../fmus/{FMI3_SUBDIR}/")
    del base["description"], fmi3["description"]
    assert fmi3 == base


def _record(source, stop: float):
    from orchestrator.run.session import Simulation

    with Simulation.load(source, stop_time=stop, keep_results=True) as sim:
        sim.run()
        m = sim.master
        return [f"{u}.{n}" for u, n in m.plan.signals], m.results[:m.ticks_done].copy()


def test_paper_circle_causal_fmi3_equals_fmi2_bitwise(project_fmi3):
    names2, r2 = _record(ROOT / "scenarios" / "paper_circle_causal.toml", 1.0)
    names3, r3 = _record(ROOT / "scenarios" / "paper_circle_causal_fmi3.toml", 1.0)
    assert names3 == names2 and r2.shape[0] == 1001
    np.testing.assert_array_equal(r3, r2)


def test_a_scenario_mixing_fmi2_and_fmi3_units_runs_and_equals_fmi2(project_fmi3, tmp_path):
    """The plant and the path as FMI 3.0, the controller and disturbance as FMI 2.0."""
    text = (ROOT / "scenarios" / "paper_circle_causal.toml").read_text()
    fmus = ROOT / "fmus"
    for name in ("Path", "CabinRobot"):
        text = text.replace(f'"../fmus/{name}.fmu"', f'"{fmus / FMI3_SUBDIR / name}.fmu"')
    text = re.sub(r'"\.\./fmus/(\w+)\.fmu"', lambda m: f'"{fmus / m.group(1)}.fmu"', text)
    mixed = tmp_path / "mixed.toml"
    mixed.write_text(text)
    names2, r2 = _record(ROOT / "scenarios" / "paper_circle_causal.toml", 0.5)
    names_m, rm = _record(mixed, 0.5)
    assert names_m == names2
    np.testing.assert_array_equal(rm, r2)
