"""``znn-cosim recover RUN_DIR``: complete the files of a run that was killed.

A killed run leaves ``run.mcap`` without summary and footer, ``run.rrd`` without its
footer, and no ``summary.json``. Every block the sinks flushed is in those files; here:
- ``run.mcap`` is rewritten from its readable chunks (a torn last chunk is dropped) with
  a summary, message indexes and footer, so the ``mcap`` package's default reader opens it;
- ``run.rrd`` is re-encoded by ``rerun rrd merge --continue-on-error`` into a file that
  ``rerun rrd verify`` accepts;
- ``summary.json`` gets the tracking figures of the ticks logged in ``run.mcap`` (else in
  ``run.rrd``; status ``"killed"``; with ``every`` > 1 or a signal subset the figures cover
  what was logged).
Each file is written beside the old one and renamed over it, so a second recover (or one
that fails half way) never loses data.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np

UNFINISHED = ("run.mcap", "run.rrd")


def is_unfinished(folder: Path) -> bool:
    """A run folder whose run never wrote its summary (killed, or still running)."""
    folder = Path(folder)
    return (folder / "scenario.toml").exists() and not (folder / "summary.json").exists() \
        and any((folder / n).exists() for n in UNFINISHED)


def unfinished_note(folder: Path) -> str:
    return (f"{folder} holds a run that did not finish (no summary.json): "
            f"`znn-cosim recover {folder}` completes its files")


def recover_mcap(path: Path) -> dict:
    """Rewrite ``path`` from its readable chunks; returns what was kept."""
    from mcap.records import Channel, Chunk, Metadata, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk

    from orchestrator.run.sinks.mcap_writer import ChunkedMcapWriter

    tmp = path.with_suffix(".mcap.recovering")
    ticks = set()
    kept = {"chunks": 0, "messages": 0}
    with open(path, "rb") as src, open(tmp, "wb") as dst:
        w = ChunkedMcapWriter(dst)
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        statuses = []

        def add(rec) -> None:
            if isinstance(rec, Schema) and rec.id not in schema_ids:
                schema_ids[rec.id] = w.add_schema(rec.name, rec.encoding, rec.data)
            elif isinstance(rec, Channel) and rec.id not in channel_ids:
                channel_ids[rec.id] = w.add_channel(rec.topic, rec.message_encoding,
                                                    schema_ids.get(rec.schema_id, 0),
                                                    rec.metadata)
            elif isinstance(rec, Metadata):
                if rec.name == "status":
                    statuses.append(rec)
                else:
                    w.add_metadata(rec.name, dict(rec.metadata))

        records = StreamReader(src, skip_magic=False, emit_chunks=True).records
        while True:
            try:
                rec = next(records)
            except StopIteration:
                break
            except Exception:  # noqa: BLE001 - the torn tail of a killed writer
                break
            if not isinstance(rec, Chunk):
                add(rec)
                continue
            try:
                inner = list(breakup_chunk(rec, validate_crc=True))
            except Exception:  # noqa: BLE001 - a torn chunk
                break
            msgs = []
            for r in inner:
                if hasattr(r, "channel_id"):
                    msgs.append(r)
                else:
                    add(r)
            if msgs:
                w.write_chunk(np.array([channel_ids[m.channel_id] for m in msgs], np.uint16),
                              np.array([m.sequence for m in msgs], np.int64),
                              np.array([m.log_time for m in msgs], np.int64),
                              [m.data for m in msgs])
                kept["chunks"] += 1
                kept["messages"] += len(msgs)
                ticks.update(m.sequence for m in msgs
                             if "fields" in w.channels[channel_ids[m.channel_id]].metadata)
        for s in statuses:
            w.add_metadata(s.name, dict(s.metadata))
        if not statuses:
            w.add_metadata("status", {"status": "killed", "error": "the run was killed; "
                                      "recovered by znn-cosim recover"})
        w.finish()
    os.replace(tmp, path)
    kept["ticks"] = len(ticks)
    kept["last_tick"] = max(ticks) if ticks else None
    return kept


def recover_rrd(path: Path) -> None:
    """Re-encode ``path`` through ``rerun rrd merge`` (it adds the footer and manifests)."""
    from orchestrator.run.replay import rerun_command

    tmp = path.with_suffix(".rrd.recovering")
    proc = subprocess.run([*rerun_command(), "rrd", "merge", "--continue-on-error", "-o",
                           str(tmp), str(path)], capture_output=True, text=True,
                          env={**os.environ, "RERUN_ANALYTICS": "0"})
    if proc.returncode != 0 or not tmp.exists():
        tmp.unlink(missing_ok=True)
        raise RuntimeError(f"rerun rrd merge failed: {proc.stderr.strip()[-500:]}")
    os.replace(tmp, path)


def summary_from_mcap(path: Path, roles: dict[str, str] | None = None) -> dict:
    """The run's figures from the signals logged in ``path`` (see ``metrics.summarize``);
    ``roles``: the run's [tracking] (None: found by port name)."""
    from orchestrator.run.metrics import summarize
    from orchestrator.run.sinks.mcap_read import read_metadata, read_signals

    sig = read_signals(path)
    run = read_metadata(path).get("run", {})
    if not sig:
        return {"samples": 0}
    ticks = next(iter(sig.values()))[0]
    start, step = float(run.get("start_s", 0.0)), float(run.get("step_s", 0.0))
    results: dict[str, np.ndarray] = {"time": start + ticks * step}
    for key, (t, _, vals) in sig.items():
        if len(t) != len(ticks):
            continue
        unit, port = key.strip("/").split("/", 1)
        results[f"{unit}.{port}"] = vals
    s = summarize(results, roles)
    s.update(steps=int(ticks[-1]) if len(ticks) else 0, every=int(run.get("every", 1)),
             logged_signals=json.loads(run.get("signals", "[]")) or "all")
    return s


def summary_from_rrd(path: Path, roles: dict[str, str] | None = None) -> dict:
    """The run's figures from the ``Scalars`` logged in ``path`` (when there is no MCAP)."""
    from orchestrator.run.metrics import summarize
    from orchestrator.run.sinks.rerun_read import rrd_signals

    signals = rrd_signals(path)
    if not signals:
        return {"samples": 0}
    results: dict[str, np.ndarray] = {}
    ticks = None
    for ent, (steps, ns, vals) in signals.items():
        if ticks is None:
            ticks = steps
            results["time"] = ns * 1e-9
        if len(steps) == len(ticks):
            unit, port = ent.strip("/").split("/", 1)
            results[f"{unit}.{port}"] = vals
    s = summarize(results, roles)
    s["steps"] = int(ticks[-1])
    return s


def _tracking(scenario: Path) -> dict[str, str] | None:
    """The [tracking] roles of the run's copy of its scenario ({} when it has none; None
    without a readable copy: the ports are then found by name)."""
    import tomllib

    try:
        table = tomllib.loads(scenario.read_text()).get("tracking", {})
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, RecursionError):
        return None
    return {k: v for k, v in table.items() if isinstance(v, str)} \
        if isinstance(table, dict) else {}


def recover(folder: Path) -> list[str]:
    """Complete the files of ``folder``; returns one line per file done."""
    folder = Path(folder)
    done = []
    mcap, rrd = folder / "run.mcap", folder / "run.rrd"
    if mcap.exists():
        kept = recover_mcap(mcap)
        done.append(f"{mcap}: {kept['ticks']} ticks in {kept['chunks']} chunks, "
                    f"{kept['messages']} messages, summary and footer written")
    if rrd.exists():
        recover_rrd(rrd)
        done.append(f"{rrd}: re-encoded with its footer")
    summary_path = folder / "summary.json"
    if not summary_path.exists():
        roles = _tracking(folder / "scenario.toml")
        summary = (summary_from_mcap(mcap, roles) if mcap.exists()
                   else summary_from_rrd(rrd, roles) if rrd.exists() else {})
        summary.update(status="killed", error="the run was killed before its end; files "
                       "completed by znn-cosim recover (figures over the logged ticks)",
                       recovered=True)
        from orchestrator.run.recording import json_safe

        summary_path.write_text(json.dumps(json_safe(summary), indent=2))
        done.append(f"{summary_path}: written from the logged ticks")
    return done
