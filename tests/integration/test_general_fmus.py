"""The master as a general FMI 2.0 master, through the hand-written C test FMUs of
``tests/foreign`` (built here with fmpy's tooling): every type connected and recorded,
inputs given values by the scenario, FMU-requested termination, an Integer-only FMU and the
generic summary. Each test runs the CLI and checks the files it writes.

Topologies (``->`` a connection, ``(ft)`` direct feedthrough):

    types:   a (CTypes, inputs from the scenario) -(every type, ft)-> b (CTypes)
    convert: a.int_out -(convert = true)-> b.real_in
    stair:   stair (CStair, ends the run at stop_at) ; counter (CCounter) beside it
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu
from mcap.reader import make_reader

from orchestrator.cli import main
from orchestrator.cosim.scenario import ScenarioError, load_scenario
from orchestrator.run.session import Simulation
from orchestrator.run.sinks.mcap_read import read_signals
from orchestrator.run.sinks.rerun_read import rrd_signals
from tests.foreign.build_c_fmu import build_c_fmu

INPUTS = {"real_in": 2.5, "int_in": -7, "bool_in": True, "enum_in": 3, "string_in": "héllo"}
TYPED = ("real", "int", "bool", "enum", "string")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("general_fmus")
    return {m: build_c_fmu(f, out) for f, m in
            (("c_types", "CTypes"), ("c_stair", "CStair"), ("c_counter", "CCounter"))}


def types_scenario(fmus, connections: str | None = None, stop=0.01, step=0.001) -> str:
    conns = connections if connections is not None else "\n".join(
        f'"a.{t}_out" = "b.{t}_in"' for t in TYPED)
    return f"""
[simulation]
start = 0.0
stop = {stop}
step = {step}
[components.a]
fmu = "{fmus['CTypes']}"
[components.a.inputs]
real_in = 2.5
int_in = -7
bool_in = true
enum_in = 3
string_in = "héllo"
[components.b]
fmu = "{fmus['CTypes']}"
[components.b.parameters]
gain = 2.0
[connections]
{conns}
"""


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def test_every_type_connects_records_and_reads_back(fmus, tmp_path, capsys):
    """Inputs from the scenario reach a, every type passes a -> b at once (feedthrough), and
    both files hold the numeric outputs at every tick as exact values; String outputs
    travel along their connection and are recorded where they change."""
    path = write(tmp_path, "types", types_scenario(fmus))
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "-q"]) == 0
    printed = capsys.readouterr().out
    assert "b.string_out           final 'héllo' (String)" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["strings"] == {"a.string_out": "héllo",
                                                                "b.string_out": "héllo"}
    expect = {"a.real_out": 2.5, "b.real_out": 5.0, "a.int_out": -7, "b.int_out": -7,
              "a.bool_out": 1, "b.bool_out": 1, "a.enum_out": 3, "b.enum_out": 3}
    for key, value in expect.items():
        assert summary["signals"][key] == {"min": value, "max": value, "final": value}, key
    assert "position_rmse_mm" not in summary  # no [tracking]: no tracking figures
    assert "position RMSE" not in printed and "b.int_out" in printed

    mcap = read_signals(out / "run.mcap")
    rrd = rrd_signals(out / "run.rrd")
    for key, value in expect.items():
        unit, port = key.split(".")
        ticks, _, vals = mcap[f"/{unit}/{port}"]
        np.testing.assert_array_equal(ticks, np.arange(11))
        np.testing.assert_array_equal(vals[:, 0], value)
        np.testing.assert_array_equal(rrd[f"/{unit}/{port}"][2][:, 0], value)
    # the MCAP fields are typed: integers and booleans, not doubles
    with open(out / "run.mcap", "rb") as f:
        meta = {c.topic: json.loads(c.metadata["fields"]) for c in
                make_reader(f).get_summary().channels.values() if "fields" in c.metadata}
    types = {f["port"]: f["type"] for f in meta["/b"]}
    assert types == {"real_out": "Real", "count": "Real", "int_out": "Integer",
                     "enum_out": "Enumeration", "bool_out": "Boolean"}


def test_strings_pass_along_and_results_keep_each_type(fmus, tmp_path):
    """String outputs travel (read with ``get``); ``results()`` gives Integer and
    Enumeration ports as int64 and Boolean ones as bool."""
    sc = load_scenario(write(tmp_path, "strings", types_scenario(fmus)))
    with Simulation(sc, keep_results=True) as sim:
        sim.run()
        assert sim.get("b.string_out") == "héllo"
        assert sim.get("b.int_out") == -7 and sim.get("b.bool_out") is True
        res = sim.results()
    assert res["b.int_out"].dtype == np.int64 and res["b.enum_out"].dtype == np.int64
    assert res["b.bool_out"].dtype == np.bool_ and res["b.bool_out"].all()
    np.testing.assert_array_equal(res["b.int_out"], -7)
    assert res["b.real_out"].dtype == np.float64 and "b.string_out" not in res


def test_set_gives_an_unconnected_input_its_value_on_the_command_line(fmus, tmp_path):
    """``--set a.int_in=9`` on an unconnected input: a and b read 9."""
    path = write(tmp_path, "types", types_scenario(fmus))
    out = tmp_path / "run"
    assert main(["run", str(path), "--out", str(out), "-q", "--no-rerun",
                 "--set", "a.int_in=9", "--set", "a.real_in=-1.25"]) == 0
    s = json.loads((out / "summary.json").read_text())["signals"]
    assert s["b.int_out"]["final"] == 9 and s["b.real_out"]["final"] == -2.5


def test_inputs_are_checked_like_parameters(fmus, tmp_path):
    """A start value for a connected input, a wrong type, an unknown input and an input
    nobody gives a value are each reported, naming component and port."""
    text = types_scenario(fmus).replace("[components.b.parameters]",
                                        "[components.b.inputs]\nreal_in = 1.0\nint_in = 2.5\n"
                                        "nope = 1\n[components.b.parameters]")
    text = text.replace('"a.bool_out" = "b.bool_in"\n', "")
    with pytest.raises(ScenarioError) as info:
        load_scenario(write(tmp_path, "bad", text))
    report = str(info.value)
    assert "b.real_in is given a start value but is connected (from a.real_out)" in report
    assert "b.int_in: 2.5 must be an integer" in report
    assert "b.nope: unknown input of CTypes" in report
    # bool_in has a start value in its modelDescription: a note, not a problem
    assert "b.bool_in" not in report


def test_info_shows_scenario_inputs_and_connection_types(fmus, tmp_path, capsys):
    text = types_scenario(fmus, '"a.int_out" = { to = "b.real_in", convert = true }\n'
                                '"a.string_out" = "b.string_in"')
    assert main(["info", str(write(tmp_path, "info", text))]) == 0
    printed = capsys.readouterr().out
    assert "input int_in = -7" in printed and "input string_in = 'héllo'" in printed
    assert "a.int_out -> b.real_in  (1 value, Integer as Real)" in printed
    assert "a.string_out -> b.string_in  (1 value, String)" in printed


def test_integer_into_real_needs_a_declared_conversion(fmus, tmp_path):
    plain = types_scenario(fmus, '"a.int_out" = "b.real_in"')
    with pytest.raises(ScenarioError, match=r"type mismatch a.int_out is Integer, b.real_in "
                                            r"is Real \(declare the conversion"):
        load_scenario(write(tmp_path, "plain", plain))
    declared = types_scenario(fmus, '"a.int_out" = { to = "b.real_in", convert = true }')
    with Simulation(load_scenario(write(tmp_path, "conv", declared))) as sim:
        sim.run()
        assert sim.get("b.real_out") == -14.0
    with pytest.raises(ScenarioError, match="no conversion between these types"):
        load_scenario(write(tmp_path, "back", types_scenario(
            fmus, '"a.real_out" = { to = "b.int_in", convert = true }')))


def with_enumeration(fmu: Path, out: Path, items: str, name: str = "Option") -> Path:
    """A copy of the CTypes FMU whose ``Option`` type has ``items`` (and type ``name``)."""
    import zipfile

    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w") as dst:
        for entry in src.infolist():
            data = src.read(entry)
            if entry.filename == "modelDescription.xml":
                text = data.decode()
                head, rest = text.split("<Enumeration>", 1)
                _, tail = rest.split("</Enumeration>", 1)
                text = f"{head}<Enumeration>{items}</Enumeration>{tail}"
                data = text.replace('"Option"', f'"{name}"').encode()
            dst.writestr(entry, data)
    return out


def test_enumerations_connect_only_with_the_same_items(fmus, tmp_path):
    """An Enumeration output drives an Enumeration input whose declared type has the same
    items (names and values), whatever the type is called; otherwise the check names both
    ports and both item lists."""
    other = with_enumeration(fmus["CTypes"], tmp_path / "Other.fmu",
                             '<Item name="Off" value="0"/><Item name="On" value="1"/>', "Mode")
    same = with_enumeration(fmus["CTypes"], tmp_path / "Same.fmu", "".join(
        f'<Item name="Option{k}" value="{k}"/>' for k in (1, 2, 3)), "Choice")
    text = types_scenario(fmus, '"a.enum_out" = "b.enum_in"')
    with pytest.raises(ScenarioError) as err:
        load_scenario(write(tmp_path, "other", text.replace(
            f'fmu = "{fmus["CTypes"]}"\n[components.b.parameters]',
            f'fmu = "{other}"\n[components.b.parameters]')))
    assert ("enumeration mismatch a.enum_out is Option {Option1=1, Option2=2, Option3=3}, "
            "b.enum_in is Mode {Off=0, On=1}") in str(err.value)
    renamed = text.replace(f'fmu = "{fmus["CTypes"]}"\n[components.b.parameters]',
                           f'fmu = "{same}"\n[components.b.parameters]')
    assert renamed != text
    with Simulation(load_scenario(write(tmp_path, "same", renamed))) as sim:
        sim.run()
        assert sim.get("b.enum_out") == 3


def stair_scenario(fmus, stop_at=9.0, step=0.2, stop=10.0) -> str:
    return f"""
[simulation]
start = 0.0
stop = {stop}
step = {step}
[components.stair]
fmu = "{fmus['CStair']}"
[components.stair.parameters]
stop_at = {stop_at}
[components.counter]
fmu = "{fmus['CCounter']}"
[components.counter.parameters]
increment = 3
"""


def test_an_fmu_that_ends_the_run_ends_it_cleanly_with_its_last_sample(fmus, tmp_path,
                                                                       capsys):
    """CStair discards the step from 8.8 s and reports fmi2Terminated with last successful
    time 9.0 s: exit 0, "terminated by stair at t = 9 s", the sample at 9.0 recorded (as
    fmpy does), the counter beside it stepped to 9.0 as well, files complete."""
    out = tmp_path / "run"
    assert main(["run", str(write(tmp_path, "stair", stair_scenario(fmus))), "--out",
                 str(out), "-q"]) == 0
    printed = capsys.readouterr().out
    assert "terminated by stair at t = 9 s" in printed
    s = json.loads((out / "summary.json").read_text())
    assert (s["status"], s["terminated_by"], s["terminated_at_s"]) == ("terminated", "stair",
                                                                       9.0)
    assert s["steps"] == 45 and s["samples"] == 46 and s["t_end_s"] == pytest.approx(9.0)
    assert s["signals"]["stair.counter"] == {"min": 1, "max": 10, "final": 10}
    assert s["signals"]["counter.count"]["final"] == 3 * 45
    ticks, ns, counter = read_signals(out / "run.mcap")["/stair/counter"]
    np.testing.assert_array_equal(ticks, np.arange(46))
    theirs = simulate_fmu(str(fmus["CStair"]), stop_time=10.0, output_interval=0.2)
    assert theirs["time"][-1] == pytest.approx(9.0)
    np.testing.assert_array_equal(counter[:, 0], theirs["counter"])
    with open(out / "run.mcap", "rb") as f:  # complete: the default reader takes it
        assert make_reader(f).get_summary().statistics.message_count > 0


def test_an_fmu_that_stops_inside_a_step_ends_the_run_at_its_start(fmus, tmp_path):
    """stop_at = 9.1 s with 0.2 s steps: the step from 9.0 s gets only to 9.1 s, so the run
    ends at 9.0 s (the last tick every unit reached), still exit 0."""
    out = tmp_path / "run"
    assert main(["run", str(write(tmp_path, "stair", stair_scenario(fmus, stop_at=9.1))),
                 "--out", str(out), "-q", "--no-rerun"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "terminated" and s["terminated_at_s"] == pytest.approx(9.1)
    assert s["samples"] == 46 and s["t_end_s"] == pytest.approx(9.0)


def test_an_integer_only_fmu_is_recorded(fmus, tmp_path):
    """CCounter alone (no Real variable at all): its Integer output is in both files."""
    text = stair_scenario(fmus).split("[components.stair]")[0] + \
        stair_scenario(fmus)[stair_scenario(fmus).index("[components.counter]"):]
    out = tmp_path / "run"
    assert main(["run", str(write(tmp_path, "counter", text)), "--out", str(out), "-q"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "ok" and s["signals"] == {
        "counter.count": {"min": 0, "max": 150, "final": 150}}
    np.testing.assert_array_equal(read_signals(out / "run.mcap")["/counter/count"][2][:, 0],
                                  3 * np.arange(51))
    np.testing.assert_array_equal(rrd_signals(out / "run.rrd")["/counter/count"][2][:, 0],
                                  3 * np.arange(51))


def test_string_changes_are_recorded_where_they_happen(fmus, tmp_path):
    """a.string_in changes after tick 4 (Python API): both files hold each String output
    at tick 0 and at tick 5, where it changed, and nowhere else; a glob that names only
    numeric ports leaves the strings out."""
    from orchestrator.run.recording import make_run_info
    from orchestrator.run.sinks.mcap_read import read_mcap
    from orchestrator.run.sinks.mcap_sink import McapSink
    from orchestrator.run.sinks.rerun_sink import RerunSink

    def record(folder, globs=()):
        sc = load_scenario(write(tmp_path, "s", types_scenario(fmus)))
        with Simulation(sc) as sim:
            info = make_run_info(sim.master, log_signals=globs)
            sinks = [McapSink(folder / "run.mcap"), RerunSink(folder / "run.rrd")]
            for sink in sinks:
                sink.open(info)
            for sink in sinks:
                sim.master.observe(sink)
            sim.run_until(0.004)
            sim.set("a.string_in", "two")
            sim.run()
            sim.master.flush()
            for sink in sinks:
                sink.close(None)

    import rerun as rr
    from mcap_protobuf.decoder import DecoderFactory

    def strings(folder):
        decode, mcap = DecoderFactory(), {}
        for schema, ch, msg in read_mcap(folder / "run.mcap"):
            if ch.topic.endswith("/strings"):
                mcap.setdefault(ch.topic, []).append(
                    (msg.log_time, decode.decoder_for("protobuf", schema)(msg.data).string_out))
        rrd = {}
        for c in rr.chunk.RrdReader(folder / "run.rrd").stream().to_chunks():
            rb = c.to_record_batch()
            if "TextLog:text" in rb.column_names and not c.is_static:
                rrd.setdefault(c.entity_path, []).extend(zip(
                    rb.column("step").to_pylist(),
                    [t[0] for t in rb.column("TextLog:text").to_pylist()], strict=True))
        return mcap, rrd

    (tmp_path / "all").mkdir()
    record(tmp_path / "all")
    mcap, rrd = strings(tmp_path / "all")
    for unit in "ab":
        assert mcap[f"/{unit}/strings"] == [(0, "héllo"), (5_000_000, "two")], mcap
        assert sorted(rrd[f"/{unit}/string_out"]) == [(0, "héllo"), (5, "two")], rrd
    (tmp_path / "some").mkdir()
    record(tmp_path / "some", globs=("a.*", "b.int_out"))
    mcap, rrd = strings(tmp_path / "some")
    assert list(mcap) == ["/a/strings"] and list(rrd) == ["/a/string_out"]


def test_info_shows_types_of_an_fmu(fmus, capsys):
    assert main(["info", str(fmus["CTypes"])]) == 0
    lines = {ln.split()[0]: ln.split()[1:4] for ln in capsys.readouterr().out.splitlines()
             if ln.strip().endswith("]") or "[-]" in ln}
    assert lines.get("enum_in") == ["Enumeration", "input", "discrete"], lines
