"""Timeline logging to Rerun (.rrd) and MCAP (docs/design.md §6): exact read-back, CLI checks,
determinism, errors, SIGKILL, SIGTERM/SIGINT and a headless render."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

rr = pytest.importorskip("rerun")

from orchestrator.cosim.master import Master  # noqa: E402
from orchestrator.run.recording import make_run_info  # noqa: E402
from orchestrator.run.sink_process import KILLED, SinkProcess  # noqa: E402
from orchestrator.run.sinks import McapSink, RerunSink  # noqa: E402
from orchestrator.run.sinks.mcap_read import (  # noqa: E402
    read_mcap,
    read_metadata,
    read_signals,
)
from orchestrator.run.sinks.rerun_read import rrd_signals  # noqa: E402
from orchestrator.run.sinks.rerun_sink import time_series_panels  # noqa: E402
from tests.paper_loop import paper_loop  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
RERUN = Path(sys.executable).parent / "rerun"
SCENARIO = "# test scenario\n[simulation]\nstop = 0.5\nstep = 0.001\n"
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "RERUN_ANALYTICS": "0"}


def build_master(stop: float = 0.5, step: float = 1e-3) -> Master:
    return paper_loop(stop, step)


def run_logged(out: Path, stop: float = 0.5, until_tick: int | None = None,
               error: str | None = None, log_signals: tuple[str, ...] = (),
               writer_process: bool = False, every: int = 1, **mcap_kw):
    m = build_master(stop)
    info = make_run_info(m, scenario_text=SCENARIO, package_version="test",
                         fmu_sha256={"plant": "0" * 64}, log_signals=log_signals)
    sinks = [RerunSink(out / "run.rrd", every=every),
             McapSink(out / "run.mcap", every=every, **mcap_kw)]
    if writer_process:
        sinks = [SinkProcess(sinks)]
    for s in sinks:
        s.open(info)
    for s in sinks:
        m.observe(s)
    m.run(until_tick=until_tick)
    m.flush()
    for s in sinks:
        s.close(error)
    return m, info


# --- readers ------------------------------------------------------------------------------
def mcap_signals(path: Path) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``/<unit>/<port>`` -> (sequence, log_time ns, values (n, k)), decoded by the generic
    protobuf decoder."""
    for _, ch, msg in read_mcap(path):
        assert msg.log_time == msg.publish_time, ch.topic
    return read_signals(path)


def assert_matches_master(signals, m: Master, info, ticks: int | None = None) -> None:
    ticks = m.ticks_done if ticks is None else ticks
    expect_ns = np.array([info.tick_ns(k) for k in range(ticks)])
    assert set(signals) == {f"/{g.source}/{g.port}" for g in info.log_groups}
    for g in info.log_groups:
        key = f"/{g.source}/{g.port}"
        assert key in signals, key
        steps, ns, vals = signals[key]
        np.testing.assert_array_equal(steps, np.arange(ticks))
        np.testing.assert_array_equal(ns, expect_ns)
        ref = m.results[:ticks, g.columns]
        assert vals.shape == ref.shape, key
        assert np.array_equal(vals, ref), key  # exact, bit for bit


def run_cli(*args, timeout=60):
    return subprocess.run([str(RERUN), *args], capture_output=True, text=True, env=ENV,
                          timeout=timeout)


# --- a logged run shared by several tests -------------------------------------------------
@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    m, info = run_logged(out)
    return out, m, info


def test_rrd_values_equal_results(logged):
    out, m, info = logged
    assert m.ticks_done == 501
    assert_matches_master(rrd_signals(out / "run.rrd"), m, info)


def test_mcap_values_equal_results(logged):
    out, m, info = logged
    assert_matches_master(mcap_signals(out / "run.mcap"), m, info)
    meta = read_metadata(out / "run.mcap")
    assert meta["run"]["scenario_text"] == SCENARIO
    assert json.loads(meta["run"]["fmu_sha256"]) == {"plant": "0" * 64}
    assert meta["status"]["status"] == "ok"


def test_values_through_the_writer_process_equal_results(tmp_path):
    """What `znn-cosim run` does: the sinks in the writer process, fed 500 ticks at a time
    and writing 2000 at a time (3001 ticks: two batches and the rest at close)."""
    m, info = run_logged(tmp_path, stop=3.0, writer_process=True)
    assert m.ticks_done == 3001
    assert_matches_master(rrd_signals(tmp_path / "run.rrd"), m, info)
    assert_matches_master(mcap_signals(tmp_path / "run.mcap"), m, info)
    assert run_cli("rrd", "verify", str(tmp_path / "run.rrd")).returncode == 0
    assert read_metadata(tmp_path / "run.mcap")["status"]["status"] == "ok"


def test_mcap_schema_has_names_and_units(logged):
    """One protobuf channel per component, a field per port; the descriptor's comments and
    the channel metadata carry the flat names and units."""
    from google.protobuf import descriptor_pb2

    out, _, info = logged
    seen = {ch.topic: (s, ch) for s, ch, _ in read_mcap(out / "run.mcap")
            if ch.message_encoding == "protobuf" and "fields" in ch.metadata}
    assert set(seen) == {f"/{u}" for u in info.models}
    schema, ch = seen["/plant"]
    assert schema.name == "znn_cosim.plant" and schema.encoding == "protobuf"
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    (f,) = fds.file
    fields = {fd.name: fd for fd in f.message_type[0].field}
    plant_ports = [g.port for g in info.groups if g.source == "plant"]
    assert list(fields) == plant_ports
    assert fields["Pa"].label == fields["Pa"].LABEL_REPEATED
    assert fields["Pa"].type == fields["Pa"].TYPE_DOUBLE
    comments = {tuple(loc.path): loc.leading_comments for loc in f.source_code_info.location}
    pa_comment = comments[(4, 0, 2, plant_ports.index("Pa"))]
    assert "Pa[1]..Pa[5] [m, m, m, rad, rad]" in pa_comment
    meta = {x["port"]: x for x in json.loads(ch.metadata["fields"])}
    assert meta["Pa"]["names"] == [f"Pa[{i}]" for i in range(1, 6)]
    assert meta["Pa"]["units"] == ["m", "m", "m", "rad", "rad"]


def test_cli_verify_and_check(logged):
    out, _, _ = logged
    r = run_cli("rrd", "verify", str(out / "run.rrd"))
    assert r.returncode == 0, r.stdout + r.stderr
    r = run_cli("mcap", "check", str(out / "run.mcap"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "/plant" in r.stdout and "/scene" in r.stdout and "/tf" in r.stdout


def test_rrd_static_metadata_scene_and_blueprint(logged):
    out, m, _ = logged
    reader = rr.chunk.RrdReader(out / "run.rrd")
    assert reader.blueprints(), "no default blueprint in the file"
    chunks = reader.stream().to_chunks()
    entities = {c.entity_path for c in chunks}
    for e in ("/world/arm", "/world/base", "/world/base/box", "/world/end_effector",
              "/world/desired_path", "/world/travelled_path", "/metadata/scenario"):
        assert e in entities, e
    static_text = [c.to_record_batch().column("TextDocument:text").to_pylist()
                   for c in chunks if c.entity_path == "/metadata/scenario" and c.is_static]
    assert static_text and static_text[0][0] == [SCENARIO]
    names = [c.to_record_batch().column("SeriesLines:names").to_pylist()
             for c in chunks if c.entity_path == "/plant/q" and c.is_static]
    assert names[0][0] == [f"q[{i}] [m]" for i in range(1, 7)]
    # the arm backbone at step 0 is the plant's backbone output at tick 0
    arm = [c.to_record_batch() for c in chunks if c.entity_path == "/world/arm"
           and not c.is_static]
    rb = arm[0]
    first = rb.column("LineStrips3D:strips").to_pylist()[0][0]
    cols = [m.plan.signals.index(("plant", f"backbone[{i}]")) for i in range(1, 67)]
    np.testing.assert_allclose(np.array(first).ravel(), m.results[0, cols], rtol=0, atol=1e-6)
    assert "log_time" not in rb.column_names  # no wall clock in the data


def test_mcap_foxglove_scene(logged):
    from mcap_protobuf.decoder import DecoderFactory
    out, m, info = logged
    dec = DecoderFactory()
    scene, tf = [], []
    for schema, ch, msg in read_mcap(out / "run.mcap"):
        if ch.topic not in ("/scene", "/tf"):
            continue
        obj = dec.decoder_for("protobuf", schema)(msg.data)
        (scene if ch.topic == "/scene" else tf).append((msg.log_time, schema.name, obj))
    assert scene and tf
    assert {n for _, n, _ in scene} == {"foxglove.SceneUpdate"}
    assert {n for _, n, _ in tf} == {"foxglove.FrameTransform"}
    arm0 = next(o for t, _, o in scene if t == 0 and any(e.id == "arm" for e in o.entities))
    pts = [e for e in arm0.entities if e.id == "arm"][0].lines[0].points
    cols = [m.plan.signals.index(("plant", f"backbone[{i}]")) for i in range(1, 67)]
    np.testing.assert_array_equal([[p.x, p.y, p.z] for p in pts],
                                  m.results[0, cols].reshape(-1, 3))
    base = [o for s, ch, msg in read_mcap(out / "run.mcap") if ch.topic == "/scene/base"
            for o in [dec.decoder_for("protobuf", s)(msg.data)]]
    assert len(base) == 1 and base[0].entities[0].cubes[0].size.x > 0
    assert base[0].entities[0].frame_id == "base"
    children = {o.child_frame_id for _, _, o in tf}
    assert children == {"base", "end_effector"}
    ee = next(o for t, _, o in tf if t == 0 and o.child_frame_id == "end_effector")
    pa = m.signal("plant", ["Pa[1]", "Pa[2]", "Pa[3]"])[0]
    np.testing.assert_array_equal([ee.translation.x, ee.translation.y, ee.translation.z], pa)


def test_deterministic(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    ma, info = run_logged(a, stop=0.2)
    mb, _ = run_logged(b, stop=0.2)
    assert np.array_equal(ma.results, mb.results)
    assert (a / "run.mcap").read_bytes() == (b / "run.mcap").read_bytes()
    ra, rb_ = rrd_signals(a / "run.rrd"), rrd_signals(b / "run.rrd")
    assert ra.keys() == rb_.keys()
    for k in ra:
        for x, y in zip(ra[k], rb_[k], strict=True):
            assert np.array_equal(x, y), k
    r = run_cli("rrd", "compare", str(a / "run.rrd"), str(b / "run.rrd"))
    assert r.returncode == 0, r.stdout + r.stderr


def test_a_signal_subset_is_honoured_in_both_files_and_the_scene_stays(tmp_path):
    m, info = run_logged(tmp_path, stop=0.3, log_signals=("plant.*", "controller.e*"))
    logged = {f"{g.source}.{g.port}" for g in info.log_groups}
    assert "plant.q" in logged and "controller.e" in logged and "controller.eps" in logged
    assert "path.Pd" not in logged and "controller.qdot" not in logged
    assert_matches_master(rrd_signals(tmp_path / "run.rrd"), m, info)
    assert_matches_master(mcap_signals(tmp_path / "run.mcap"), m, info)
    topics = {ch.topic for _, ch, _ in read_mcap(tmp_path / "run.mcap")}
    assert topics == {"/plant", "/controller", "/scene", "/scene/base", "/tf"}
    entities = {c.entity_path for c in rr.chunk.RrdReader(tmp_path / "run.rrd").stream()
                .to_chunks()}
    assert "/world/desired_path" in entities  # the scene reads path.Pd, though not logged


def test_every_nth_tick_and_the_last_in_both_files(tmp_path):
    """--every 1000 over 1201 ticks in blocks of 500: ticks 0, 1000 and 1200; the second
    block (500..999) logs nothing."""
    m = build_master(1.2)
    info = make_run_info(m)
    sinks = [RerunSink(tmp_path / "run.rrd", every=1000),
             McapSink(tmp_path / "run.mcap", every=1000)]
    for s in sinks:
        s.open(info)
    for s in sinks:
        m.observe(s)
    m.run()
    m.flush()
    for s in sinks:
        s.close(None)
    for sig in (rrd_signals(tmp_path / "run.rrd"), mcap_signals(tmp_path / "run.mcap")):
        steps, _, vals = sig["/plant/q"]
        np.testing.assert_array_equal(steps, [0, 1000, 1200])
        q = [m.plan.signals.index(("plant", f"q[{i}]")) for i in range(1, 7)]
        np.testing.assert_array_equal(vals, m.results[[0, 1000, 1200]][:, q])


@pytest.mark.parametrize("until_tick", [1234, 1000])
def test_a_run_that_ends_early_logs_its_last_tick_whatever_every_is(tmp_path, until_tick):
    """--every 500 of a 2 s run stopped (as a failure or a termination would) at tick 1234:
    ticks 0, 500, 1000 and, written on close, 1234; stopped at 1000: nothing twice."""
    m, info = run_logged(tmp_path, stop=2.0, until_tick=until_tick, every=500,
                         error="plant: doStep failed", writer_process=True)
    expect = sorted({0, 500, 1000, until_tick})
    for sig in (rrd_signals(tmp_path / "run.rrd"), mcap_signals(tmp_path / "run.mcap")):
        for key, (steps, _, _) in sig.items():
            np.testing.assert_array_equal(steps, expect, err_msg=key)
        g = next(g for g in info.groups if g.port == "q")
        np.testing.assert_array_equal(sig["/plant/q"][2], m.results[expect][:, g.columns])


def test_non_finite_values_read_back_as_written(tmp_path):
    m = build_master(0.01)
    info = make_run_info(m)
    enc = McapSink(tmp_path / "nan.mcap")
    enc.open(info)
    block = np.zeros((3, len(info.signals)))
    block[1, 0] = np.nan
    block[2, 1] = np.inf
    enc.write(0, block)
    enc.close(None)
    sig = mcap_signals(tmp_path / "nan.mcap")
    pd = sig[f"/{info.groups[0].source}/{info.groups[0].port}"][2]
    assert np.isnan(pd[1, 0]) and pd[2, 1] == np.inf and pd[0, 0] == 0.0


def test_error_close_leaves_valid_files(tmp_path):
    m, info = run_logged(tmp_path, stop=1.0, until_tick=250, error="plant: doStep failed")
    assert m.ticks_done == 251
    assert run_cli("rrd", "verify", str(tmp_path / "run.rrd")).returncode == 0
    assert run_cli("mcap", "check", str(tmp_path / "run.mcap")).returncode == 0
    assert_matches_master(rrd_signals(tmp_path / "run.rrd"), m, info)
    assert_matches_master(mcap_signals(tmp_path / "run.mcap"), m, info)
    assert read_metadata(tmp_path / "run.mcap")["status"]["error"] == "plant: doStep failed"


# --- killed and interrupted runs ----------------------------------------------------------
CHILD = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    from test_logging import build_master, SCENARIO
    from orchestrator.run.recording import make_run_info
    from orchestrator.run.sinks import McapSink, RerunSink
    from pathlib import Path
    out = Path(sys.argv[1])
    m = build_master(30.0)
    info = make_run_info(m, scenario_text=SCENARIO)
    sinks = [RerunSink(out / "run.rrd"), McapSink(out / "run.mcap")]
    if sys.argv[2] == "writer":  # in the writer process, as `znn-cosim run` has them
        from orchestrator.run.sink_process import SinkProcess
        sinks = [SinkProcess(sinks)]
    elif sys.argv[2] == "exec":  # a host with another thread: the writer child is exec'd
        import threading
        from orchestrator.run.sink_process import SinkProcess, writer_launch
        from orchestrator.run.sinks import SinkSpec
        threading.Thread(target=threading.Event().wait, daemon=True).start()
        assert writer_launch() == "exec"
        sinks = [SinkProcess(SinkSpec(out), launch="exec")]

    class Progress:
        def write(self, first, block):
            print(first + len(block), flush=True)

    for s in sinks:
        s.open(info)
    for s in sinks + [Progress()]:
        m.observe(s)
    m.run()
""")


def _start_child(tmp_path: Path, mode: str, env: dict | None = None):
    script = tmp_path / "child.py"
    script.write_text(CHILD.format(tests=str(Path(__file__).parent)))
    return subprocess.Popen([sys.executable, str(script), str(tmp_path), mode],
                            stdout=subprocess.PIPE, text=True, env=env or ENV, cwd=ROOT)


def _wait_ticks(proc, n: int, timeout: float = 40.0) -> int:
    t0 = time.monotonic()
    written = 0
    while written < n:
        line = proc.stdout.readline()
        assert line, "child ended early"
        written = int(line)
        assert time.monotonic() - t0 < timeout
    return written


def _reference(ticks: int) -> Master:
    m = build_master(30.0)
    m.run(until_tick=ticks - 1)
    return m


@pytest.mark.filterwarnings("ignore:RRD file has no footer")  # expected: the writer was killed
def test_sigkill_leaves_readable_files(tmp_path):
    proc = _start_child(tmp_path, "plain")
    written = _wait_ticks(proc, 1500)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    sigs = {
        "rrd": rrd_signals(tmp_path / "run.rrd"),          # no footer: read as a stream
        "mcap": mcap_signals(tmp_path / "run.mcap"),       # no summary: streamed
    }
    got = {k: len(v["/plant/Pa"][0]) for k, v in sigs.items()}
    for k, n in got.items():
        assert written - Master.flush_every <= n <= written + 2 * Master.flush_every, \
            (k, n, written)
    n = min(got.values())
    m = _reference(n)
    info = make_run_info(m)
    for s in sigs.values():
        trimmed = {key: tuple(x[:n] for x in v) for key, v in s.items()}
        assert_matches_master(trimmed, m, info, ticks=n)


def test_sigkill_then_recover_gives_complete_files_with_every_flushed_tick(tmp_path):
    """After recover, the mcap package's default reader (summary, indexes) and `rerun rrd
    verify` accept the files; every tick the MCAP sink flushed is there, bit for bit (the
    Rerun sink flushes asynchronously: it may miss the last block); summary.json is new."""
    from mcap.reader import make_reader

    from orchestrator.run.recover import recover

    proc = _start_child(tmp_path, "plain")
    written = _wait_ticks(proc, 1500)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    assert run_cli("rrd", "verify", str(tmp_path / "run.rrd")).returncode != 0
    recover(tmp_path)
    r = run_cli("rrd", "verify", str(tmp_path / "run.rrd"))
    assert r.returncode == 0, r.stdout + r.stderr
    with open(tmp_path / "run.mcap", "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count > 0
        n_read = sum(1 for _ in reader.iter_messages())
    assert n_read == summary.statistics.message_count
    sigs = {"rrd": rrd_signals(tmp_path / "run.rrd"), "mcap": mcap_signals(tmp_path / "run.mcap")}
    got = {k: len(v["/plant/Pa"][0]) for k, v in sigs.items()}
    assert got["mcap"] >= written and got["rrd"] >= written - Master.flush_every, (got, written)
    m = _reference(max(got.values()))
    info = make_run_info(m)
    for k, s in sigs.items():
        n = got[k]
        trimmed = {key: tuple(x[:n] for x in v) for key, v in s.items()}
        assert_matches_master(trimmed, m, info, ticks=n)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "killed" and summary["samples"] == got["mcap"]
    from orchestrator.run.metrics import summarize
    from orchestrator.run.recover import summary_from_rrd

    for k, fig in (("mcap", summary), ("rrd", summary_from_rrd(tmp_path / "run.rrd"))):
        ref = summarize({"time": m.times[:got[k]], **{
            f"{u}.{p}": m.signal(u, [n for (uu, n) in m.plan.signals if uu == u
                                     and n.split("[")[0] == p])[:got[k]]
            for u, p in (("path", "Pd"), ("plant", "Pa"), ("plant", "q"), ("plant", "r0"))}})
        for key in ("samples", "position_rmse_mm", "bellow_min_mm", "base_displacement_max_mm"):
            assert fig[key] == pytest.approx(ref[key], rel=1e-12), (k, key)
    assert read_metadata(tmp_path / "run.mcap")["status"]["status"] == "killed"


def _children(pid: int) -> list[int]:
    return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]


def _wait_gone(pid: int, timeout: float = 30.0) -> None:
    """Until ``pid`` (not our child: init reaps it) has exited."""
    t0 = time.monotonic()
    while Path(f"/proc/{pid}").exists() and \
            Path(f"/proc/{pid}/stat").read_text().split(") ")[-1][:1] != "Z":
        assert time.monotonic() - t0 < timeout, f"writer process {pid} still running"
        time.sleep(0.05)


def test_sigkill_of_the_master_the_writer_process_completes_the_files(tmp_path):
    """The master is killed; its writer process reads end-of-file, writes every tick it was
    handed and closes both files: `rerun rrd verify` and the mcap package's default reader
    accept them without `recover`, with status "killed". `recover` then writes the
    summary.json the run could not."""
    from mcap.reader import make_reader

    from orchestrator.run.recover import recover

    proc = _start_child(tmp_path, "writer")
    written = _wait_ticks(proc, 2500)
    (writer,) = _children(proc.pid)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    _wait_gone(writer)
    r = run_cli("rrd", "verify", str(tmp_path / "run.rrd"))
    assert r.returncode == 0, r.stdout + r.stderr
    with open(tmp_path / "run.mcap", "rb") as f:
        reader = make_reader(f)
        stats = reader.get_summary().statistics
        n_read = sum(1 for _ in reader.iter_messages())
    assert n_read == stats.message_count > 0
    status = read_metadata(tmp_path / "run.mcap")["status"]
    assert status == {"status": "error", "error": KILLED}
    sigs = {"rrd": rrd_signals(tmp_path / "run.rrd"), "mcap": mcap_signals(tmp_path / "run.mcap")}
    got = {k: len(v["/plant/Pa"][0]) for k, v in sigs.items()}
    assert got["rrd"] == got["mcap"] >= written, (got, written)  # nothing handed over is lost
    m = _reference(got["mcap"])
    for s in sigs.values():
        assert_matches_master(s, m, make_run_info(m))
    recover(tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "killed" and summary["samples"] == got["mcap"]


def test_sigkill_of_a_threaded_master_its_exec_child_completes_the_files(tmp_path):
    """A master with another thread execs its writer child; killed, the child finishes both
    files with status "killed", every tick handed over bit for bit, and leaves nothing in
    the temp folder or /dev/shm (its ring is a memory file with no name)."""
    temp = tmp_path / "tmp"
    temp.mkdir()
    shm = set(os.listdir("/dev/shm"))
    proc = _start_child(tmp_path, "exec", env={**ENV, "TMPDIR": str(temp)})
    written = _wait_ticks(proc, 2500)
    (writer,) = _children(proc.pid)
    assert Path(f"/proc/{writer}/cmdline").read_bytes().split(b"\0")[1:4] == [
        b"-P", b"-m", b"orchestrator.run.sink_child"]
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    proc.stdout.close()
    _wait_gone(writer)
    r = run_cli("rrd", "verify", str(tmp_path / "run.rrd"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert read_metadata(tmp_path / "run.mcap")["status"] == {"status": "error",
                                                               "error": KILLED}
    sigs = {"rrd": rrd_signals(tmp_path / "run.rrd"), "mcap": mcap_signals(tmp_path / "run.mcap")}
    got = {k: len(v["/plant/Pa"][0]) for k, v in sigs.items()}
    assert got["rrd"] == got["mcap"] >= written, (got, written)
    m = _reference(got["mcap"])
    for s in sigs.values():
        assert_matches_master(s, m, make_run_info(m))
    assert list(temp.iterdir()) == []
    assert {n for n in set(os.listdir("/dev/shm")) - shm if not n.startswith("sem.")} == set()


# --- headless render ----------------------------------------------------------------------
@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="xvfb-run not installed")
def test_headless_screenshot(logged, tmp_path):
    """The default blueprint renders, and each of its time-series panels holds only its own
    series, of the unit in its title: a panel shows its entity and everything below it,
    and its legend lists every series there (hidden ones greyed)."""
    out, _, info = logged
    shot = tmp_path / "shot.png"
    _screenshot(out / "run.rrd", shot)
    assert shot.stat().st_size > 10_000
    chunks = rr.chunk.RrdReader(out / "run.rrd").stream().to_chunks()
    names = {c.entity_path: c.to_record_batch().column("SeriesLines:names").to_pylist()[0]
             for c in chunks if c.is_static
             and "SeriesLines:names" in c.to_record_batch().column_names}
    plotted = {c.entity_path for c in chunks if not c.is_static
               and "Scalars:scalars" in c.to_record_batch().column_names}
    panels = time_series_panels(info)
    assert [t for t, _ in panels] == ["Bellow lengths q (m)", "Base displacement r0 (m)",
                                      "Position error e[1..3] (m)",
                                      "Orientation error e[4..5] (rad)"]
    for title, path in panels:
        unit = title[title.rindex("(") + 1:-1]
        assert {e for e in plotted if e == path or e.startswith(f"{path}/")} == {path}, title
        assert names[path] and all(n.endswith(f" [{unit}]") for n in names[path]), title
    assert names[panels[2][1]] == [f"e[{i}] [m]" for i in (1, 2, 3)]
    assert names[panels[3][1]] == ["e[4] [rad]", "e[5] [rad]"]


def _screenshot(rrd: Path, shot: Path) -> np.ndarray:
    """The viewer's first frame of ``rrd`` (1280x720), as RGB 0..255."""
    import matplotlib.image as mpimg

    r = subprocess.run(["xvfb-run", "-a", str(RERUN), "--renderer", "vulkan",
                        "--window-size", "1280x720", "--screenshot-to", str(shot), str(rrd)],
                       capture_output=True, text=True, env=ENV, timeout=120)
    assert shot.exists(), r.stdout[-2000:] + r.stderr[-2000:]
    return (mpimg.imread(shot)[..., :3] * 255).astype(int)


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="xvfb-run not installed")
def test_the_arm_is_drawn_at_the_end_of_a_cli_run(tmp_path, project_fmus):
    """`znn-cosim run` (the sinks in the writer child, whose scene chunks once shrank at the
    end of the run): the viewer opens at the last tick, and the 3D scene (the left 55 %)
    shows the arm in its colour."""
    from orchestrator.run.sinks.rerun_sink import ARM_RGB

    out = tmp_path / "run"
    run = subprocess.run([sys.executable, "-m", "orchestrator.cli", "run", "--out", str(out),
                          "-q", "--no-mcap"], cwd=ROOT, capture_output=True, text=True,
                         env=ENV, timeout=300)
    assert run.returncode == 0, run.stderr
    image = _screenshot(out / "run.rrd", tmp_path / "shot.png")
    scene = image[:, : image.shape[1] * 55 // 100]
    arm = (np.abs(scene - np.array(ARM_RGB)).max(axis=-1) < 40).sum()
    assert arm > 1000, f"{arm} pixels of the arm's colour in the scene"


# --- replay -------------------------------------------------------------------------------
def test_replay_headless_prints_instructions(logged, monkeypatch, capsys):
    from orchestrator.run import replay as rp
    out, _, _ = logged
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(rp.sys, "platform", "linux")
    assert rp.replay(out) == 0
    text = capsys.readouterr().out
    assert f"rerun {out / 'run.rrd'}" in text and "--web-viewer" in text


def test_replay_spawns_viewer(logged, monkeypatch):
    from orchestrator.run import replay as rp
    out, _, _ = logged
    seen = []

    class FakeProc:
        def __init__(self, cmd):
            seen.append(cmd)

        def wait(self):
            return 0

    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.setattr(rp.subprocess, "Popen", FakeProc)
    assert rp.replay(out) == 0
    assert seen[0][-1] == str(out / "run.rrd") and "rerun" in " ".join(seen[0])
    assert rp.replay(out / "nothing-here") == rp.EXIT_MISSING
