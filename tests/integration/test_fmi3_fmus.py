"""The master as an FMI 3.0 master, through the hand-written FMI 3 C test FMUs of
``tests/foreign`` (``c_fmi3_build``): they pass fmpy's validation; run through the master
their outputs equal fmpy's own simulation of them (``simulate_fmu``, or fmpy's FMU3Slave
stepped by hand where ``simulate_fmu`` cannot: String, connected units, a structural
parameter set away from its start); and the master refuses what it does not run.

Topologies (``->`` a connection, ``(ft)`` direct feedthrough):

    types:   a (CFmi3Types) -(every numeric type and Boolean, ft)-> b (CFmi3Types)
    arrays:  a (CFmi3Arrays, n = 5) -(y -> u, Float64[3], ft)-> b (CFmi3Arrays);
             b.y -> a.u delayed (the whole array)
    mixed:   c (CTypes, FMI 2) -(Real -> Float64, Integer -> Int32)-> b (CFmi3Types)
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu

from orchestrator.cli import main
from orchestrator.cosim.fmu3_unit import Fmu3Unit
from orchestrator.cosim.fmu_unit import open_fmu
from orchestrator.cosim.scenario import ScenarioError, check_scenario
from orchestrator.cosim.units import UnitError
from orchestrator.run.session import Simulation
from tests.foreign.build_c_fmu import build_c_fmu
from tests.foreign.c_fmi3_build import C_FMI3_FOLDERS, build_c_fmi3_fmu, refused_variant

H = 0.1  # s
NUMERIC = ("f32", "f64", "i8", "u8", "i16", "u16", "i32", "u32", "i64", "u64", "b")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("fmi3_fmus")
    built = {m: build_c_fmi3_fmu(f, out) for f, m in C_FMI3_FOLDERS.items()}
    built["CTypes"] = build_c_fmu("c_types", out)
    return built


def scenario(body: str, stop: float = 0.5) -> str:
    return f"[simulation]\nstart = 0.0\nstop = {stop}\nstep = {H}\n{body}"


def run_both(text: str) -> tuple[dict, dict]:
    """Results and the master's rows under the C kernel ("auto") and the Python executor."""
    out = []
    for executor in ("auto", "python"):
        with Simulation(check_scenario(text), keep_results=True, executor=executor) as sim:
            sim.run()
            m = sim.master
            out.append({"results": sim.results(), "rows": m.results[:m.ticks_done].tobytes(),
                        "executor": m.executor.name, "reason": m.executor_reason,
                        "terminated": str(m.terminated) if m.terminated else None,
                        "strings": list(m.strings)})
    return out[0], out[1]


def test_the_fmi3_test_fmus_pass_fmpy_validation(fmus):
    for model in C_FMI3_FOLDERS.values():
        assert validate_fmu(str(fmus[model])) == [], model
        assert read_model_description(str(fmus[model])).fmiVersion == "3.0"


def test_every_type_equals_fmpys_simulation_and_terminates_alike(fmus):
    """One CFmi3Types with stop_after = 4: each numeric and Boolean output, in its own
    type, equals simulate_fmu's at every sample; both end after the 4th step."""
    text = scenario(f'[components.a]\nfmu = "{fmus["CFmi3Types"]}"\n'
                    "[components.a.parameters]\nstop_after = 4\n", stop=1.0)
    with Simulation(check_scenario(text), keep_results=True) as sim:
        sim.run()
        ours = sim.results()
        assert str(sim.master.terminated).startswith("terminated by a at t = 0.4 s")
        final_string = sim.get("a.y_s")
    theirs = simulate_fmu(str(fmus["CFmi3Types"]), stop_time=1.0, output_interval=H,
                          start_values={"stop_after": 4})
    np.testing.assert_array_equal(ours["time"], theirs["time"])
    for t in NUMERIC:
        mine, ref = ours[f"a.y_{t}"], theirs[f"y_{t}"]
        np.testing.assert_array_equal(mine, ref, err_msg=t)
        assert mine.dtype.kind == ("f" if t[0] == "f" else "b" if t == "b" else "iu"[
            t == "u64"]) and (t != "f32" or mine.dtype == np.float32), t
    slave = _slave(fmus["CFmi3Types"], {"stop_after": 4})
    for k in range(4):
        slave.doStep(k * H, H)
    assert final_string == slave.getString([24])[0]
    slave.terminate()
    slave.freeInstance()


def _slave(fmu: Path, params: dict, tmp: Path | None = None) -> FMU3Slave:
    """fmpy's FMU3Slave, instantiated and initialised with ``params`` (by name)."""
    md = read_model_description(str(fmu))
    unzip = Path(shutil.os.path.dirname(fmu)) / f"{fmu.stem}_fmpy_{len(params)}"
    shutil.rmtree(unzip, ignore_errors=True)
    shutil.unpack_archive(fmu, unzip, "zip")
    s = FMU3Slave(guid=md.guid, unzipDirectory=str(unzip),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ref")
    s.instantiate()
    var = {v.name: v for v in md.modelVariables}
    for name, value in params.items():  # in the Instantiated state, as simulate_fmu
        v = var[name]
        getattr(s, f"set{v.type}")([v.valueReference], [value])
    s.enterInitializationMode(startTime=0.0)
    s.exitInitializationMode()
    s.md, s.var = md, var
    return s


def test_connected_units_equal_fmpy_stepping_them_alike(fmus):
    """a -> b for every numeric type and Boolean (direct feedthrough): the same values as
    two fmpy FMU3Slaves stepped in the same order, under both executors."""
    conns = "\n".join(f'"a.y_{t}" = "b.u_{t}"' for t in NUMERIC)
    text = scenario(f'[components.a]\nfmu = "{fmus["CFmi3Types"]}"\n'
                    f'[components.b]\nfmu = "{fmus["CFmi3Types"]}"\n[connections]\n{conns}\n')
    kernel, python = run_both(text)
    assert kernel["rows"] == python["rows"]
    assert "String" in kernel["reason"]  # y_s is read every tick
    a, b = _slave(fmus["CFmi3Types"], {}), _slave(fmus["CFmi3Types"], {})
    for k in range(6):
        for t in NUMERIC:
            ya, yb = a.var[f"y_{t}"], b.var[f"u_{t}"]
            get, put = getattr(a, f"get{ya.type}"), getattr(b, f"set{yb.type}")
            put([yb.valueReference], get([ya.valueReference]))
        for t in NUMERIC:
            for who, s in (("a", a), ("b", b)):
                v = s.var[f"y_{t}"]
                ref = getattr(s, f"get{v.type}")([v.valueReference])[0]
                assert python["results"][f"{who}.y_{t}"][k] == ref, (who, t, k)
        if k < 5:
            a.doStep(k * H, H)
            b.doStep(k * H, H)
    for s in (a, b):
        s.freeInstance()


def test_arrays_equal_fmpys_simulation(fmus):
    """CFmi3Arrays alone: the vector ports y, z (of a 2 x 3 matrix parameter), x (sized by
    the structural parameter n, at its start 3) equal simulate_fmu's arrays. simulate_fmu
    steps by differences of accumulated times, whose last bits differ from the master's
    fixed h, so x and total (sums of h) are compared with fmpy's FMU3Slave stepped with
    the master's communication points, bit for bit."""
    text = scenario(f'[components.a]\nfmu = "{fmus["CFmi3Arrays"]}"\n')
    kernel, python = run_both(text)
    assert kernel["executor"] == "c-kernel", kernel["reason"]
    assert kernel["rows"] == python["rows"]
    ours = python["results"]
    theirs = simulate_fmu(str(fmus["CFmi3Arrays"]), stop_time=0.5, output_interval=H)
    for port, width in (("y", 3), ("z", 2)):
        assert ours[f"a.{port}"].shape == (6, width), port
        np.testing.assert_array_equal(ours[f"a.{port}"], theirs[port], err_msg=port)
    np.testing.assert_allclose(ours["a.x"], theirs["x"], rtol=1e-12)  # the same model
    s = _slave(fmus["CFmi3Arrays"], {})
    for k in range(6):
        np.testing.assert_array_equal(ours["a.x"][k], s.getFloat64([6], 3))
        assert ours["a.total"][k] == s.getFloat64([7])[0]
        if k < 5:
            s.doStep(k * H, H)
    s.freeInstance()


def test_a_structural_parameter_sizes_the_array_and_arrays_connect(fmus):
    """n = 5: a.x has 5 elements, equal to fmpy's FMU3Slave reading 5 values; a.y ->
    b.u (whole arrays) and b.y -> a.u delayed give the same bits under both executors."""
    text = scenario(f'[components.a]\nfmu = "{fmus["CFmi3Arrays"]}"\n'
                    "[components.a.parameters]\nn = 5\n"
                    f'[components.b]\nfmu = "{fmus["CFmi3Arrays"]}"\n[connections]\n'
                    '"a.y" = "b.u"\n"b.y" = { to = "a.u", delayed = true }\n')
    kernel, python = run_both(text)
    assert kernel["executor"] == "c-kernel", kernel["reason"]
    assert kernel["rows"] == python["rows"]
    ours = python["results"]
    assert ours["a.x"].shape == (6, 5) and ours["b.x"].shape == (6, 3)
    a, b = _slave(fmus["CFmi3Arrays"], {"n": 5}), _slave(fmus["CFmi3Arrays"], {})
    prev_by = None
    for k in range(6):
        if prev_by is not None:
            a.setFloat64([2], prev_by)
        b.setFloat64([2], a.getFloat64([3], 3))
        np.testing.assert_array_equal(ours["a.x"][k], a.getFloat64([6], 5))
        np.testing.assert_array_equal(ours["b.x"][k], b.getFloat64([6], 3))
        prev_by = b.getFloat64([3], 3)
        if k < 5:
            a.doStep(k * H, H)
            b.doStep(k * H, H)
    for s in (a, b):
        s.freeInstance()


def test_part_of_an_array_can_be_driven(fmus):
    """Elements of an array input driven by two calls (u[1] delayed, u[2] in the tick; u[3]
    keeps its start value): each FMI call sets the whole array, the elements the other
    call set keep their values. The Python executor runs it and says why."""
    text = scenario(f'[components.a]\nfmu = "{fmus["CFmi3Arrays"]}"\n'
                    "[components.a.parameters]\nA = [3.0, 0.0, 0.0, 0.0, 1.0, 0.5]\n"
                    f'[components.b]\nfmu = "{fmus["CFmi3Arrays"]}"\n[connections]\n'
                    '"a.total" = "b.u[2]"\n"a.ticks" = { to = "b.u[1]", delayed = true }\n')
    with pytest.raises(ScenarioError, match="a.ticks is Int64, b.u.1. is Real"):
        check_scenario(text)
    text = text.replace('"a.ticks"', '"a.z[1]"')
    kernel, python = run_both(text)
    assert kernel["executor"] == "python" and "part of an FMI 3 array" in kernel["reason"]
    ours = python["results"]
    start = read_model_description(str(fmus["CFmi3Arrays"])).modelVariables[2].start.split()
    u1 = np.concatenate([[float(start[0])], ours["a.z"][:-1, 0]])  # the delayed one
    np.testing.assert_array_equal(ours["b.y"], 2 * np.stack(
        [u1, ours["a.total"], np.full(6, float(start[2]))], 1))


def test_a_scenario_may_mix_fmi2_and_fmi3_units(fmus):
    """CTypes (FMI 2) drives CFmi3Types: Real into Float64 and Integer into Int32 are the
    same types; the values arrive."""
    text = scenario(f'[components.c]\nfmu = "{fmus["CTypes"]}"\n[components.c.inputs]\n'
                    'real_in = 2.5\nint_in = -7\nbool_in = true\nenum_in = 3\n'
                    'string_in = "x"\n'
                    f'[components.b]\nfmu = "{fmus["CFmi3Types"]}"\n[connections]\n'
                    '"c.real_out" = "b.u_f64"\n"c.int_out" = "b.u_i32"\n'
                    '"c.bool_out" = "b.u_b"\n"c.string_out" = "b.u_s"\n')
    with Simulation(check_scenario(text), keep_results=True) as sim:
        sim.run()
        res = sim.results()
        assert sim.get("b.y_s") == "x#5"
    np.testing.assert_array_equal(res["b.y_f64"], res["c.real_out"] + np.arange(6))
    np.testing.assert_array_equal(res["b.y_i32"], -7 + np.arange(6))
    np.testing.assert_array_equal(res["b.y_b"], np.arange(6) % 2 == 0)


def test_connection_types_are_checked_and_every_problem_listed(fmus):
    """Float32 into Float64 needs a declared conversion; Int64 into Float64 has none (not
    exact); an Int8 into a UInt8 none either; all three reported at once, naming both ends
    and their types."""
    body = (f'[components.a]\nfmu = "{fmus["CFmi3Types"]}"\n'
            f'[components.b]\nfmu = "{fmus["CFmi3Types"]}"\n[connections]\n'
            '"a.y_f32" = "b.u_f64"\n"a.y_i64" = { to = "b.u_f64", convert = true }\n'
            '"a.y_i8" = "b.u_u8"\n')
    with pytest.raises(ScenarioError) as info:
        check_scenario(scenario(body))
    text = str(info.value)
    assert "a.y_f32 is Float32, b.u_f64 is Real (FMI 3 Float64) (declare the conversion" \
        in text
    assert "a.y_i64 is Int64, b.u_f64 is Real (FMI 3 Float64) (no conversion" in text
    assert "a.y_i8 is Int8, b.u_u8 is UInt8 (no conversion" in text
    ok = body.replace('"a.y_f32" = "b.u_f64"', '"a.y_f32" = { to = "b.u_f32" }').replace(
        '"a.y_i64" = { to = "b.u_f64", convert = true }', '"a.y_f64" = "b.u_f64"').replace(
        '"a.y_i8" = "b.u_u8"', '"a.y_i8" = "b.u_i8"')
    check_scenario(scenario(ok))
    converted = body.split('"a.y_i64"')[0].replace('"b.u_f64"',
                                                  '{ to = "b.u_f64", convert = true }')
    check_scenario(scenario(converted))


def test_parameter_values_are_checked_against_their_fmi3_types(fmus):
    body = (f'[components.a]\nfmu = "{fmus["CFmi3Arrays"]}"\n[components.a.parameters]\n'
            "n = 9\n"
            f'[components.b]\nfmu = "{fmus["CFmi3Types"]}"\n[components.b.parameters]\n'
            "stop_after = -1\n[components.b.inputs]\nu_i8 = 200\n")
    with pytest.raises(ScenarioError) as info:
        check_scenario(scenario(body))
    text = str(info.value)
    assert "a.n = 9 is out of range [1.0, 8.0]" in text
    assert "b.stop_after: -1 does not fit an FMI 3 UInt32 (0..4294967295)" in text
    assert "b.u_i8: 200 does not fit an FMI 3 Int8 (-128..127)" in text


@pytest.mark.parametrize("feature, words", [
    ("clocks", "has clocks (tick): they need event mode"),
    ("model_exchange", "is not a co-simulation FMU (model exchange only)"),
    ("scheduled_execution", "is not a co-simulation FMU (scheduled execution only)"),
])
def test_fmus_needing_what_the_master_does_not_use_are_refused(fmus, tmp_path, feature, words,
                                                               capsys):
    bad = refused_variant(fmus["CFmi3Types"], feature, tmp_path)
    path = tmp_path / "bad.toml"
    path.write_text(scenario(f'[components.a]\nfmu = "{bad}"\n'))
    assert main(["run", str(path), "--out", str(tmp_path / "run"), "-q"]) == 2
    err = capsys.readouterr().err
    assert f"{bad.name} {words}" in err
    with pytest.raises(ValueError, match=words.split(" (")[0].replace("(", r"\(")):
        open_fmu("a", bad)


def test_an_early_return_fails_the_step_and_the_run(fmus, tmp_path, capsys):
    path = tmp_path / "early.toml"
    path.write_text(scenario(f'[components.a]\nfmu = "{fmus["CFmi3Types"]}"\n'
                             "[components.a.parameters]\nearly_return = true\n"))
    assert main(["run", str(path), "--out", str(tmp_path / "run"), "-q"]) == 1
    err = capsys.readouterr().err
    assert "a: fmi3DoStep returned early return at t = 0 s" in err
    assert "earlyReturnAllowed = false" in err


def test_an_int64_beyond_2_53_is_refused_not_rounded(fmus):
    text = scenario(f'[components.a]\nfmu = "{fmus["CFmi3Types"]}"\n'
                    f"[components.a.inputs]\nu_i64 = {2**60}\n")
    with Simulation(check_scenario(text)) as sim, \
            pytest.raises(UnitError, match=r"fmi3GetInt64 returned not exact .*2\*\*53"):
        sim.run()  # the kernel alike: test_executors


def test_the_unit_keeps_state_reports_fmu_errors_and_logs(fmus):
    """FMU state (live and serialised) restores the arrays; an FMU error goes through the
    choke point with the FMU's own message; the log callback reaches the sink."""
    logged = []
    unit = open_fmu("a", fmus["CFmi3Arrays"], log_sink=lambda *m: logged.append(m))
    assert isinstance(unit, Fmu3Unit) and unit.fmi_version == "3.0"
    try:
        unit.setup(0.0, {"n": 4})
        x = unit.port_names("x")
        assert len(x) == 4
        unit.do_step(0.0, H)
        saved, before = unit.get_state(), unit.get_values(x)
        data = unit.serialize_state(saved)
        unit.do_step(H, H)
        assert unit.get_values(x) != before
        unit.set_state(saved)
        assert unit.get_values(x) == before
        unit.do_step(H, H)
        unit.set_state(data)
        assert unit.get_values(x) == before
        with pytest.raises(UnitError) as info:
            unit.set_values({"y[1]": 1.0})  # an output
        e = info.value
        assert (e.unit, e.function, e.status) == ("a", "fmi3SetFloat64", "fmi3Error")
        assert "value reference 3 is not settable" in e.log_message
        assert logged and "not settable" in logged[-1][3]
    finally:
        unit.close()


def test_info_shows_fmi3_types_and_arrays(fmus, capsys):
    assert main(["info", str(fmus["CFmi3Arrays"])]) == 0
    out = capsys.readouterr().out
    assert "CFmi3Arrays (FMI 3.0 co-simulation)" in out
    rows = {line.split()[0]: line.split()[1:3] for line in out.splitlines()
            if line.startswith("  ") and not line.startswith("  file")
            and not line.startswith("  can")}
    assert rows["x[1..3]"] == ["Float64", "output"] and rows["A[1..6]"][0] == "Float64"
    assert rows["n"] == ["UInt64", "structural"]


def test_a_run_writes_both_sinks_with_fmi3_types(fmus, tmp_path):
    """The MCAP and Rerun files hold every numeric FMI 3 type and the arrays, as the
    master recorded them."""
    from orchestrator.run.sinks.mcap_read import read_signals
    from orchestrator.run.sinks.rerun_read import rrd_signals

    path = tmp_path / "types.toml"
    path.write_text(scenario(f'[components.a]\nfmu = "{fmus["CFmi3Types"]}"\n'
                             f'[components.x]\nfmu = "{fmus["CFmi3Arrays"]}"\n'))
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "-q"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    theirs = simulate_fmu(str(fmus["CFmi3Types"]), stop_time=0.5, output_interval=H)
    mcap, rrd = read_signals(out / "run.mcap"), rrd_signals(out / "run.rrd")
    for t in NUMERIC:
        ref = theirs[f"y_{t}"].astype(np.float64)
        np.testing.assert_array_equal(mcap[f"/a/y_{t}"][2][:, 0], ref, err_msg=t)
        np.testing.assert_array_equal(rrd[f"/a/y_{t}"][2][:, 0], ref, err_msg=t)
        assert summary["signals"][f"a.y_{t}"]["final"] == ref[-1]
    assert mcap["/x/x"][2].shape == (6, 3) and rrd["/x/z"][2].shape == (6, 2)


def test_ssp_export_and_import_carry_fmi3_units_and_say_what_others_cannot(fmus, tmp_path,
                                                                           capsys):
    """Arrays (a structural size, a matrix parameter), an FMI 3 UInt32 parameter and a
    Float64 into Float64 connection through an SSP archive: it reads back to the same
    rows; the export notes that FMPy's and libcosim's SSP runners cannot run FMI 3 FMUs."""
    from pyssp_standard.ssd import SSD

    from orchestrator.cosim.scenario import load_scenario
    from orchestrator.cosim.scenario.ssp import unpack

    path = tmp_path / "mix.toml"
    path.write_text(scenario(
        f'[components.a]\nfmu = "{fmus["CFmi3Arrays"]}"\n[components.a.parameters]\n'
        "n = 5\nA = [1.0, 2.0, 0.0, 0.0, 1.0, 0.5]\n"
        f'[components.b]\nfmu = "{fmus["CFmi3Arrays"]}"\n'
        f'[components.t]\nfmu = "{fmus["CFmi3Types"]}"\n[components.t.parameters]\n'
        'stop_after = 9\n[connections]\n"a.y" = "b.u"\n"a.total" = "t.u_f64"\n'))
    archive = tmp_path / "mix.ssp"
    assert main(["export", str(path), "-o", str(archive)]) == 0
    err = capsys.readouterr().err
    assert "a, b, t are FMI 3 FMUs" in err and "FMPy's SSP simulation" in err
    ssd = SSD(unpack(archive) / "SystemStructure.ssd")
    comps = {c.name: {k.name for k in c.connectors} for c in ssd.system.elements}
    assert {"x[5]", "n", "A[6]"} <= comps["a"] and {"u[1]", "u[2]", "u[3]"} <= comps["b"]
    rows = []
    for source in (path, archive):
        with Simulation(load_scenario(source), keep_results=True) as sim:
            sim.run()
            rows.append(sim.master.results[:sim.master.ticks_done].tobytes())
            assert sim.results()["a.x"].shape == (6, 5)
    assert rows[0] == rows[1]


def test_a_c_host_loads_the_test_fmus_and_agrees_with_the_master(fmus, tmp_path):
    """tests/native/c_host3.c (dlopen, no Python) steps CFmi3Arrays 5 times by H and
    reads y, z, x (arrays, one call with nValues) and total: the master's last row, bit
    for bit (printed with 17 digits)."""
    import subprocess
    import zipfile

    from components.fmu.native.build import compiler, fmi_headers_dir, host_platform

    host = tmp_path / "c_host3"
    src = Path(__file__).parents[1] / "native" / "c_host3.c"
    subprocess.run([*compiler(host_platform()), "-O2", f"-I{fmi_headers_dir()}", str(src),
                    "-o", str(host), "-ldl", "-lm"], check=True, capture_output=True)
    fmu = fmus["CFmi3Arrays"]
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path / "unzipped")
    md = read_model_description(str(fmu))
    so = tmp_path / "unzipped" / "binaries" / "x86_64-linux" / "c_fmi3_arrays.so"
    ports = {"y": (3, 3), "z": (5, 2), "x": (6, 3), "total": (7, 1)}
    p = subprocess.run([str(host), str(so), md.instantiationToken, "5", repr(H),
                        *(f"{vr}:{n}" for vr, n in ports.values())],
                       capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    theirs = {(int(vr), int(i)): float(v) for vr, i, v in
              (line.split() for line in p.stdout.splitlines())}
    with Simulation(check_scenario(scenario(f'[components.a]\nfmu = "{fmu}"\n')),
                    keep_results=True) as sim:
        sim.run()
        ours = sim.results()
    for port, (vr, n) in ports.items():
        last = np.atleast_1d(ours[f"a.{port}"][-1])
        assert [theirs[(vr, i)] for i in range(n)] == last.tolist(), port


def test_the_python_api_reads_and_sets_whole_arrays_and_elements(fmus):
    """``Simulation.get``/``set`` on an FMI 3 array and on one element of it: the same
    values as fmpy's FMU3Slave given the same calls."""
    text = scenario(f'[components.a]\nfmu = "{fmus["CFmi3Arrays"]}"\n')
    ref = _slave(fmus["CFmi3Arrays"], {})
    with Simulation(check_scenario(text)) as sim:
        sim.step()
        ref.doStep(0.0, H)
        np.testing.assert_array_equal(sim.get("a.x"), ref.getFloat64([6], 3))
        assert sim.get("a.x[2]") == ref.getFloat64([6], 3)[1]
        sim.set("a.u[2]", 9.0)
        u = ref.getFloat64([2], 3)
        u[1] = 9.0
        ref.setFloat64([2], u)
        np.testing.assert_array_equal(sim.get("a.u"), ref.getFloat64([2], 3))
        sim.set("a.u", [5.0, 6.0, 7.0])
        ref.setFloat64([2], [5.0, 6.0, 7.0])
        np.testing.assert_array_equal(sim.get("a.y"), ref.getFloat64([3], 3))
    ref.freeInstance()


def test_binary_values_are_set_and_read_by_name_but_not_connected(fmus):
    """A Binary input from the scenario (hex text) and the Binary output read with
    ``Simulation.get`` equal fmpy's getBinary after the same steps; a Binary connection
    and a value that is not hex are refused by the checks."""
    body = (f'[components.a]\nfmu = "{fmus["CFmi3Types"]}"\n[components.a.inputs]\n'
            'u_bin = "0a0bfe"\n')
    with Simulation(check_scenario(scenario(body))) as sim:
        for _ in range(3):
            sim.step()
        ours = sim.get("a.y_bin")
    ref = _slave(fmus["CFmi3Types"], {})
    ref.setBinary([27], [bytes.fromhex("0a0bfe")])
    for k in range(3):
        ref.doStep(k * H, H)
    assert ours == ref.getBinary([28])[0] and isinstance(ours, bytes)
    ref.freeInstance()
    bad = body.replace('"0a0bfe"', '"xyz"') + (
        f'[components.b]\nfmu = "{fmus["CFmi3Types"]}"\n[connections]\n'
        '"a.y_bin" = "b.u_bin"\n')
    with pytest.raises(ScenarioError) as info:
        check_scenario(scenario(bad))
    assert "a.u_bin: 'xyz' must be a string of hexadecimal digits (FMI 3 Binary)" \
        in str(info.value)
    assert "a.y_bin is Binary, b.u_bin is Binary (Binary variables are not connected" \
        in str(info.value)
