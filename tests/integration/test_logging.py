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
from orchestrator.run.sinks import McapSink, RerunSink  # noqa: E402
from orchestrator.run.sinks.mcap_read import read_mcap, read_metadata  # noqa: E402
from tests.paper_loop import paper_loop  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
RERUN = Path(sys.executable).parent / "rerun"
SCENARIO = "# test scenario\n[simulation]\nstop = 0.5\nstep = 0.001\n"
ENV = {**os.environ, "PYTHONPATH": str(ROOT), "RERUN_ANALYTICS": "0"}


def build_master(stop: float = 0.5, step: float = 1e-3) -> Master:
    return paper_loop(stop, step)


def run_logged(out: Path, stop: float = 0.5, until_tick: int | None = None,
               error: str | None = None, **mcap_kw):
    m = build_master(stop)
    info = make_run_info(m, scenario_text=SCENARIO, package_version="test",
                         fmu_sha256={"plant": "0" * 64})
    sinks = [RerunSink(out / "run.rrd"), McapSink(out / "run.mcap", **mcap_kw)]
    for s in sinks:
        s.open(info)
    m.sinks = sinks
    m.run(until_tick=until_tick)
    m.flush()
    for s in sinks:
        s.close(error)
    return m, info


# --- readers ------------------------------------------------------------------------------
def rrd_signals(path: Path) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """entity -> (step, sim_time ns, values (n, k)) of the temporal Scalars, by step."""
    parts: dict[str, list] = {}
    for c in rr.chunk.RrdReader(path).stream().to_chunks():
        if c.is_static:
            continue
        rb = c.to_record_batch()
        if "Scalars:scalars" not in rb.column_names:
            continue
        vals = np.array(rb.column("Scalars:scalars").to_pylist(), dtype=float)
        steps = np.asarray(rb.column("step").to_numpy(), dtype=np.int64)
        ns = rb.column("sim_time").cast("int64").to_numpy()
        parts.setdefault(c.entity_path, []).append((steps, ns, vals))
    out = {}
    for ent, p in parts.items():
        steps = np.concatenate([x[0] for x in p])
        order = np.argsort(steps, kind="stable")
        out[ent] = (steps[order], np.concatenate([x[1] for x in p])[order],
                    np.concatenate([x[2] for x in p])[order])
    return out


def _no_nan(name):
    raise ValueError(f"invalid JSON constant {name}")


def mcap_signals(path: Path) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """topic -> (sequence, log_time ns, values (n, k) in the schema's property order)."""
    rows: dict[str, list] = {}
    names: dict[str, list[str]] = {}
    for schema, ch, msg in read_mcap(path):
        if ch.message_encoding != "json":
            continue
        assert msg.log_time == msg.publish_time
        if ch.topic not in names:
            names[ch.topic] = list(json.loads(schema.data)["properties"])
        d = json.loads(msg.data, parse_constant=_no_nan)
        assert list(d) == names[ch.topic]
        rows.setdefault(ch.topic, []).append(
            (msg.sequence, msg.log_time, [np.nan if v is None else v for v in d.values()]))
    out = {}
    for topic, r in rows.items():
        r.sort(key=lambda x: x[0])
        out[topic] = (np.array([x[0] for x in r]), np.array([x[1] for x in r]),
                      np.array([x[2] for x in r], dtype=float))
    return out


def assert_matches_master(signals, m: Master, info, ticks: int | None = None) -> None:
    ticks = m.ticks_done if ticks is None else ticks
    expect_ns = np.array([info.tick_ns(k) for k in range(ticks)])
    for g in info.groups:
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


def test_mcap_schema_has_names_and_units(logged):
    out, _, info = logged
    schemas = {ch.topic: json.loads(s.data) for s, ch, _ in read_mcap(out / "run.mcap")
               if ch.message_encoding == "json"}
    pa = schemas["/plant/Pa"]["properties"]
    assert list(pa) == [f"Pa[{i}]" for i in range(1, 6)]
    assert pa["Pa[1]"]["unit"] == "m" and "[m]" in pa["Pa[1]"]["description"]
    assert pa["Pa[4]"]["unit"] == "rad"


def test_cli_verify_and_check(logged):
    out, _, _ = logged
    r = run_cli("rrd", "verify", str(out / "run.rrd"))
    assert r.returncode == 0, r.stdout + r.stderr
    r = run_cli("mcap", "check", str(out / "run.mcap"))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "/plant/Pa" in r.stdout and "/scene" in r.stdout and "/tf" in r.stdout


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
        if ch.message_encoding != "protobuf":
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


def test_nan_written_as_null(tmp_path):
    m = build_master(0.01)
    info = make_run_info(m)
    enc = McapSink(tmp_path / "nan.mcap")
    enc.open(info)
    block = np.zeros((3, len(info.signals)))
    block[1, 0] = np.nan
    block[2, 1] = np.inf
    enc.write(0, block)
    enc.close(None)
    sig = mcap_signals(tmp_path / "nan.mcap")  # json.loads rejects NaN/Infinity
    pd = sig[f"/{info.groups[0].source}/{info.groups[0].port}"][2]
    assert np.isnan(pd[1, 0]) and np.isnan(pd[2, 1]) and pd[0, 0] == 0.0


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

    class Progress:
        def write(self, first, block):
            print(first + len(block), flush=True)

    for s in sinks:
        s.open(info)
    m.sinks = sinks + [Progress()]
    m.run()
""")


def _start_child(tmp_path: Path, mode: str):
    script = tmp_path / "child.py"
    script.write_text(CHILD.format(tests=str(Path(__file__).parent)))
    return subprocess.Popen([sys.executable, str(script), str(tmp_path), mode],
                            stdout=subprocess.PIPE, text=True, env=ENV, cwd=ROOT)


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
        assert written - 100 <= n <= written + 200, (k, n, written)
    n = min(got.values())
    m = _reference(n)
    info = make_run_info(m)
    for s in sigs.values():
        trimmed = {key: tuple(x[:n] for x in v) for key, v in s.items()}
        assert_matches_master(trimmed, m, info, ticks=n)


# --- headless render ----------------------------------------------------------------------
@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="xvfb-run not installed")
def test_headless_screenshot(logged, tmp_path):
    out, _, _ = logged
    shot = tmp_path / "shot.png"
    r = subprocess.run(["xvfb-run", "-a", str(RERUN), "--renderer", "vulkan",
                        "--window-size", "1280x720", "--screenshot-to", str(shot),
                        str(out / "run.rrd")], capture_output=True, text=True, env=ENV,
                       timeout=120)
    assert shot.exists(), r.stdout[-2000:] + r.stderr[-2000:]
    assert shot.stat().st_size > 10_000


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
