"""The C kernel and the Python executor run the same plan (``orchestrator/cosim/plan.py``):
bit-for-bit the same rows on every bundled scenario, and the same termination, errors,
non-finite outputs and delayed inputs, through the same choke point.

Topologies: the bundled scenarios; ``stair`` (CStair ends the run) beside ``counter``
(CCounter); the default causal circle with the C path FMU failing at 0.25 s or giving a
non-finite radius; the causal circle with the plant's pose delayed by one step; two FMI 3
CFmi3Arrays, ``a.y -> b.u`` delayed and ``b.z[1] -> a.u[2]`` (part of an array: the
Python executor), or ``a.y -> b.u`` delayed alone, ending the run or reading an Int64 the
row cannot hold.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from orchestrator.cosim.scenario import (
    DEFAULT_SCENARIO,
    FMU_DIR,
    SCENARIO_DIR,
    check_scenario,
    load_scenario,
)
from orchestrator.cosim.units import UnitError
from orchestrator.run.session import Simulation
from tests.fmi3_support import build_and_skip_unless_master_runs, fmi3_models
from tests.foreign.build_c_fmu import build_c_fmu, build_c_path_fmu
from tests.foreign.c_fmi3_build import build_c_fmi3_fmu

STOP = 1.2  # s: two blocks of 500 ticks and part of a third


def run(scenario, executor: str) -> dict:
    """Every observable of a run: the rows, where it ended, the error text, the units'
    times, the String outputs, the summary."""
    with Simulation(scenario, keep_results=True, executor=executor) as sim:
        error = None
        try:
            sim.run()
        except UnitError as exc:
            error = (str(exc), exc.unit, exc.function, exc.status, exc.time)
        m = sim.master
        out = {"rows": m.results[:m.ticks_done].tobytes(), "ticks_done": m.ticks_done,
               "tick": m.tick, "n_steps": m.n_steps, "error": error,
               "terminated": str(m.terminated) if m.terminated else None,
               "times": [u.time for u in sim.units], "strings": list(m.strings),
               "summary": repr(sim.summary()) if m.ticks_done else None}
        return {"executor": m.executor.name, "reason": m.executor_reason, **out}


def assert_same(kernel: dict, python: dict) -> None:
    assert kernel["executor"] == "c-kernel", kernel["reason"]
    assert python["executor"] == "python"
    for key in python:
        if key not in ("executor", "reason"):
            assert kernel[key] == python[key], key


@pytest.mark.parametrize("path", sorted(SCENARIO_DIR.glob("*.toml")), ids=lambda p: p.stem)
def test_every_bundled_scenario_gives_the_same_bits_under_both_executors(path, project_fmus):
    if names := fmi3_models(path):  # built here; skipped while the master refuses FMI 3
        build_and_skip_unless_master_runs(names, project_fmus)
    sc = load_scenario(path, stop_time=STOP)
    auto, python = run(sc, "auto"), run(sc, "python")
    if auto["executor"] == "python":  # only where a unit needs the interpreter
        assert "pythonfmu" in auto["reason"]
        assert auto["rows"] == python["rows"]
        return
    assert_same(auto, python)


@pytest.fixture(scope="module")
def foreign(tmp_path_factory):
    out = tmp_path_factory.mktemp("executor_fmus")
    fmus = {m: build_c_fmu(f, out) for f, m in (("c_stair", "CStair"),
                                                  ("c_counter", "CCounter"),
                                                  ("c_types", "CTypes"))}
    fmus["CPath"] = build_c_path_fmu(out)
    fmus["CFmi3Arrays"] = build_c_fmi3_fmu("c_fmi3_arrays", out)
    return fmus


def fmi3_arrays(fmus, partial=False, **a_params) -> str:
    params = "\n".join(f"{k} = {v}" for k, v in a_params.items())
    return f"""
[simulation]
start = 0.0
stop = {STOP}
step = 0.001
[components.a]
fmu = "{fmus['CFmi3Arrays']}"
[components.a.parameters]
n = 5
{params}
[components.b]
fmu = "{fmus['CFmi3Arrays']}"
[connections]
"a.y" = {{ to = "b.u", delayed = true }}
"b.z[1]" = "a.u[2]"
""".replace('"b.z[1]" = "a.u[2]"', '"b.z[1]" = "a.u[2]"' if partial else "")


@pytest.mark.parametrize("params", [{}, {"stop_after": 700}, {"stop_after": 500},
                                    {"offset": 2**53 - 600}],
                         ids=["arrays", "terminate", "terminate-at-block-end", "inexact"])
def test_fmi3_units_give_the_same_bits_ends_and_errors_under_both_executors(foreign, params):
    """FMI 3 arrays (one sized by a structural parameter), a delayed whole-array set,
    terminateSimulation inside a block and on a block's last tick, and an Int64 output
    that grows past 2**53 (refused, not rounded): the same under both."""
    sc = check_scenario(fmi3_arrays(foreign, **params))
    kernel, python = run(sc, "auto"), run(sc, "python")
    assert_same(kernel, python)
    partial = run(check_scenario(fmi3_arrays(foreign, partial=True, **params)), "auto")
    assert partial["executor"] == "python" and "part of an FMI 3 array" in partial["reason"]
    if "stop_after" in params:
        assert python["terminated"].startswith("terminated by a")
        assert python["ticks_done"] == params["stop_after"] + 1
    elif "offset" in params:
        message, unit, function, status, _ = python["error"]
        assert (unit, function, status) == ("a", "fmi3GetInt64", "not exact")
        # ticks = offset + steps passes 2**53 after step 601: ticks 0..600 are recorded
        assert python["ticks_done"] == 601
    else:
        assert python["error"] is None and python["ticks_done"] == round(STOP / 0.001) + 1


def stair(fmus, stop_at: float) -> str:
    return f"""
[simulation]
start = 0.0
stop = 2.0
step = 0.001
[components.stair]
fmu = "{fmus['CStair']}"
[components.stair.parameters]
stop_at = {stop_at}
[components.counter]
fmu = "{fmus['CCounter']}"
"""


@pytest.mark.parametrize("stop_at", [0.75, 0.7505, 1.0])
def test_termination_is_the_same_under_both_executors(foreign, stop_at):
    """At a step's end (0.75, 1.0: that tick recorded last, 1.0 on a block's end) or
    inside a step (0.7505: the run ends at its start)."""
    sc = check_scenario(stair(foreign, stop_at))
    kernel, python = run(sc, "auto"), run(sc, "python")
    assert_same(kernel, python)
    assert python["terminated"].startswith("terminated by stair")
    assert python["ticks_done"] == int(stop_at / 0.001) + 1


def causal_with_c_path(fmus, **params) -> str:
    text = DEFAULT_SCENARIO.read_text().replace('"../fmus/', f'"{FMU_DIR}/')
    text = text.replace(f'fmu = "{FMU_DIR}/Path.fmu"', f'fmu = "{fmus["CPath"]}"')
    for key, value in params.items():
        text = text.replace("[components.path.parameters]",
                            f"[components.path.parameters]\n{key} = {value}")
    return text


@pytest.mark.parametrize("fail_at", [0.25, 0.5])
def test_an_fmu_error_is_reported_alike_under_both_executors(foreign, project_fmus, fail_at):
    """CPath's doStep returns fmi2Error from fail_at (0.5: the first tick of a block):
    the same message (unit, function, status, time, the FMU's log), rows and times."""
    sc = check_scenario(causal_with_c_path(foreign, fail_at=fail_at), stop_time=1.0)
    kernel, python = run(sc, "auto"), run(sc, "python")
    assert_same(kernel, python)
    message, unit, function, status, t = python["error"]
    assert (unit, function, status) == ("path", "fmi2DoStep", "fmi2Error")
    assert t == pytest.approx(fail_at) and "planted failure" in message
    assert python["ticks_done"] == round(fail_at / 1e-3) + 1


def test_a_non_finite_output_is_blamed_alike_under_both_executors(foreign, project_fmus):
    """A radius of 1e308 m: the controller's command overflows at the first step."""
    text = causal_with_c_path(foreign).replace("size = 0.05", "size = 1e308")
    sc = check_scenario(text, stop_time=0.1)
    kernel, python = run(sc, "auto"), run(sc, "python")
    assert_same(kernel, python)
    message, unit, function, status, t = python["error"]
    assert (unit, status, t) == ("controller", "non-finite output", 0.001)
    assert "qdot[1]" in message and python["ticks_done"] == 1


def test_delayed_connections_are_the_same_under_both_executors(project_fmus):
    text = DEFAULT_SCENARIO.read_text().replace('"../fmus/', f'"{FMU_DIR}/')
    assert '"plant.Pa" = "controller.Pa"' in text
    text = text.replace('"plant.Pa" = "controller.Pa"',
                        '"plant.Pa" = { to = "controller.Pa", delayed = true }')
    sc = check_scenario(text, stop_time=STOP)
    assert any(c.delayed for c in sc.connections)
    assert_same(run(sc, "auto"), run(sc, "python"))


def test_string_calls_go_through_the_python_executor(foreign):
    conns = "\n".join(f'"a.{t}_out" = "b.{t}_in"' for t in ("real", "int", "bool", "string"))
    text = f"""
[simulation]
start = 0.0
stop = 0.01
step = 0.001
[components.a]
fmu = "{foreign['CTypes']}"
[components.a.inputs]
string_in = "x"
[components.b]
fmu = "{foreign['CTypes']}"
[connections]
{conns}
"""
    python = run(check_scenario(text), "auto")
    assert python["executor"] == "python" and "String" in python["reason"]
    assert python["strings"] and python["ticks_done"] == 11


def test_the_kernel_can_be_asked_for_and_refuses_what_it_cannot_drive(project_fmus):
    sc = load_scenario("paper_circle_causal", stop_time=0.01, inprocess=True)
    with pytest.raises(RuntimeError, match="not an FMU"):
        Simulation(sc, executor="kernel")
    with Simulation(sc) as sim:
        assert sim.master.executor.name == "python"
        assert "not an FMU" in sim.master.executor_reason


def test_timing_is_sampled_alike(project_fmus):
    """The kernel samples the same ticks with the same weights: the same calls of every
    unit are timed under both."""
    sc = load_scenario("paper_circle_causal", stop_time=0.5)
    times = {}
    for executor in ("auto", "python"):
        with Simulation(sc, executor=executor) as sim:
            before = {u.name: u.timing() for u in sim.units}
            sim.run()
            times[executor] = {u.name: {k: v - before[u.name][k] for k, v in
                                        u.timing().items()} for u in sim.units}
    for unit, t in times["auto"].items():
        assert t["doStep"] > 0 and t["get"] > 0, (unit, t)
        # a unit without inputs (the path) sets nothing under either
        assert {k: v > 0 for k, v in t.items()} == \
            {k: v > 0 for k, v in times["python"][unit].items()}, unit
        assert np.isfinite(list(t.values())).all()


def test_the_kernel_is_built_once_into_the_user_cache_by_source_hash():
    from orchestrator.cosim import kernel

    lib = kernel.library()
    path = Path(lib._name)
    assert path.name == "kernel.so" and path.parent.parent == kernel.cache_dir()
    assert len(path.parent.name) == 64 and path.stat().st_mode & 0o022 == 0
    assert kernel.library() is lib


def test_without_a_compiler_the_python_executor_runs_and_says_why(project_fmus, monkeypatch,
                                                                   tmp_path):
    from components.fmu.native import build
    from orchestrator.cosim import kernel

    def no_compiler(platform):
        raise build.BuildError("no C compiler for linux64")

    monkeypatch.setattr(build, "compiler", no_compiler)
    monkeypatch.setattr(kernel, "_LIB", None)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))  # nothing built there yet
    sc = load_scenario("paper_circle_causal", stop_time=0.01)
    with Simulation(sc) as sim:
        assert sim.master.executor.name == "python"
        assert "no C compiler" in sim.master.executor_reason
        sim.run()
