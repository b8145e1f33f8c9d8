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
Each file is written beside the old one, verified, and only then renamed over it, so a
second recover (or one that fails half way) never loses data. Refused (RecoverRefused):
a file we did not write or cannot improve, a folder a live run holds (its lock file
names a running process), and a folder another recover is working on.
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
from pathlib import Path

import numpy as np

UNFINISHED = ("run.mcap", "run.rrd")
RRD_MAGIC = b"RRF"  # every Rerun .rrd begins with "RRF" and a format digit


class RecoverRefused(ValueError):
    """recover will not touch this folder or file (an input problem: exit 2)."""

    def __init__(self, path: Path, reason: str):
        super().__init__(f"{path}: {reason}")
        self.path = path


def is_unfinished(folder: Path) -> bool:
    """A run folder whose run never wrote its summary (killed, or still running)."""
    folder = Path(folder)
    return (folder / "scenario.toml").exists() and not (folder / "summary.json").exists() \
        and any((folder / n).exists() for n in UNFINISHED)


def unfinished_note(folder: Path) -> str:
    return (f"{folder} holds a run that did not finish (no summary.json): "
            f"`znn-cosim recover {folder}` completes its files")


def _mcap_header(path: Path):
    """The Header record of ``path``; RecoverRefused unless it is an MCAP file our writer
    began (a file of another tool is not ours to rewrite)."""
    from mcap.records import Header
    from mcap.stream_reader import StreamReader

    from orchestrator.run.sinks.mcap_writer import LIBRARY, MAGIC

    with open(path, "rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise RecoverRefused(path, "not an MCAP file (no MCAP magic): left as it is")
        f.seek(0)
        try:
            header = next(StreamReader(f, skip_magic=False).records)
        except Exception:  # noqa: BLE001 - a torn header: nothing to recover from
            header = None
    if not isinstance(header, Header):
        raise RecoverRefused(path, "no readable MCAP header: left as it is")
    if header.library != LIBRARY:
        raise RecoverRefused(path, f"written by {header.library or 'another tool'!r}, not "
                             "by znn-cosim: left as it is")
    return header


def mcap_complete(path: Path) -> int | None:
    """The message count of ``path`` when the mcap package's default reader opens it with
    its summary and reads every message, else None."""
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                return None
            n = sum(1 for _ in reader.iter_messages())
    except Exception:  # noqa: BLE001 - any reader error: not complete
        return None
    return n if n == summary.statistics.message_count else None


def recover_mcap(path: Path) -> dict:
    """Rewrite ``path`` from its readable chunks; returns what was kept. A file we did not
    write is refused, one already complete is left as it is, and the new file replaces the
    old only once the default reader reads every message kept."""
    from mcap.records import Channel, Chunk, Metadata, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk

    from orchestrator.run.sinks.mcap_writer import ChunkedMcapWriter

    _mcap_header(path)
    complete = mcap_complete(path)
    if complete is not None:
        return {"chunks": None, "messages": complete, "ticks": None, "last_tick": None,
                "complete": True}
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
    if kept["messages"] == 0:  # an empty "recovered" file would be no better
        tmp.unlink(missing_ok=True)
        raise RecoverRefused(path, "no complete chunk to recover (the run was killed before "
                             "its first block was written): left as it is")
    if mcap_complete(tmp) != kept["messages"]:
        tmp.unlink(missing_ok=True)
        raise RuntimeError(f"{path}: the recovered file does not verify; the original is "
                           "left as it is")
    os.replace(tmp, path)
    kept["complete"] = False
    kept["ticks"] = len(ticks)
    kept["last_tick"] = max(ticks) if ticks else None
    return kept


def recover_rrd(path: Path) -> None:
    """Re-encode ``path`` through ``rerun rrd merge`` (it adds the footer and manifests)."""
    from orchestrator.run.replay import rerun_command

    with open(path, "rb") as f:
        if f.read(len(RRD_MAGIC)) != RRD_MAGIC:
            raise RecoverRefused(path, "not a Rerun recording (no RRF magic): left as it is")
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


def _check_not_live(folder: Path) -> None:
    """RecoverRefused when a live run holds ``folder`` (its lock names a running process);
    a stale lock (the process is gone) does not block."""
    from orchestrator.run.runner import LOCK_NAME, _pid_alive

    lock = folder / LOCK_NAME
    try:
        text = lock.read_text().strip()
    except FileNotFoundError:
        return
    except OSError as exc:
        raise RecoverRefused(lock, f"cannot read the run's lock: {exc.strerror}") from None
    pid = int(text) if text.isdigit() else 0
    if pid == 0 or (pid != os.getpid() and _pid_alive(pid)):  # 0: being written now
        raise RecoverRefused(folder, f"a live run holds it (process {pid or '?'}, "
                             f"{LOCK_NAME}): recover it after that run ends")


@contextlib.contextmanager
def _exclusive(folder: Path):
    """Hold an exclusive lock on ``folder`` itself (flock on its descriptor: no file left
    behind); RecoverRefused if another recover holds it."""
    import fcntl

    fd = os.open(folder, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RecoverRefused(folder, "another recover is working on it") from None
        yield
    finally:
        os.close(fd)  # releases the lock


def recover_holds(folder: Path) -> bool:
    """Whether a recover is working on ``folder`` now (it holds the folder's flock)."""
    import fcntl

    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)  # a lock taken here goes with it
    return False


def recover(folder: Path) -> list[str]:
    """Complete the files of ``folder``; returns one line per file done. RecoverRefused
    (nothing changed) for a live run's folder, one another recover holds, or a file we did
    not write."""
    folder = Path(folder)
    with _exclusive(folder):
        _check_not_live(folder)
        return _recover(folder)


def _recover(folder: Path) -> list[str]:
    done = []
    mcap, rrd = folder / "run.mcap", folder / "run.rrd"
    if mcap.exists():  # refuse before any file changes
        _mcap_header(mcap)
    if rrd.exists():
        with open(rrd, "rb") as f:
            if f.read(len(RRD_MAGIC)) != RRD_MAGIC:
                raise RecoverRefused(rrd, "not a Rerun recording (no RRF magic): left as "
                                     "it is")
    if mcap.exists():
        kept = recover_mcap(mcap)
        done.append(f"{mcap}: already complete ({kept['messages']} messages), left as it is"
                    if kept["complete"] else
                    f"{mcap}: {kept['ticks']} ticks in {kept['chunks']} chunks, "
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

        tmp = summary_path.with_suffix(".json.recovering")
        tmp.write_text(json.dumps(json_safe(summary), indent=2))
        os.replace(tmp, summary_path)  # never a half-written summary.json
        done.append(f"{summary_path}: written from the logged ticks")
    return done
