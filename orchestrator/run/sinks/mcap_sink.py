"""MCAP sink: one JSON channel per component output group, plus a Foxglove 3D scene.

Layout (docs/design.md §6):
- topic ``/<unit>/<port>`` (e.g. ``/plant/Pa``), message encoding ``json``, schema encoding
  ``jsonschema``: an object with one number property per flat name (``"Pa[1]"``), the unit
  in each property's description (and in ``"unit"``). Non-finite values are written as
  ``null`` (``json.dumps`` would write ``NaN``, which is not JSON);
- ``log_time`` = ``publish_time`` = sim time in integer ns (tick k at start + k*step),
  ``sequence`` = the tick;
- ``/scene``: ``foxglove.SceneUpdate`` (protobuf): the arm backbone, the base box (in frame
  ``base``), the desired and travelled paths (accumulated); ``/tf``: ``foxglove.FrameTransform``
  ``world -> base`` and ``world -> end_effector``;
- metadata records ``run`` (scenario text, parameters, FMU SHA-256, package version) and, on
  close, ``status``.

Each ``write`` is one zstd-compressed chunk (messages in time order, with message indexes),
flushed to the file, so a killed run leaves every completed block readable by a streaming
reader (:func:`read_mcap` falls back to one when the summary is missing). ``close`` writes
the summary and footer. The bytes only depend on the data: the same run gives the same file.

The chunk writer is small and local (records from ``mcap.records``) because
``mcap.writer.Writer.add_message`` costs ~4 us per message in Python; here a block of
messages is packed in one go.
"""

from __future__ import annotations

import io
import json
import struct
import zlib
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import StreamReader, breakup_chunk

from orchestrator.run.recording import RunInfo, SignalGroup, json_safe

from .scene import PathTrace, base_box, scene_frames, scene_layout

try:
    import orjson
except ImportError:  # pragma: no cover - a dependency; the fallback is ~3x slower
    orjson = None
try:
    import fcntl
except ImportError:  # pragma: no cover - not on Windows
    fcntl = None
try:
    import zstandard
except ImportError:  # pragma: no cover - mcap depends on zstandard
    zstandard = None
import lz4.frame

MAGIC = b"\x89MCAP0\r\n"
LIBRARY = "znn-cosim orchestrator.run.sinks.mcap_sink"
# message record header: opcode, record length, channel, sequence, log time, publish time
_MSG_DTYPE = np.dtype([("op", "u1"), ("len", "<u8"), ("cid", "<u2"), ("seq", "<u4"),
                       ("log", "<u8"), ("pub", "<u8")])
assert _MSG_DTYPE.itemsize == 31


class ChunkedMcapWriter:
    """A minimal MCAP writer: one chunk per :meth:`write_chunk`, flushed at once.

    Schemas, channels and metadata go into the data section as they come (so streaming
    readers see them before the chunks that use them) and are repeated in the summary.
    """

    def __init__(self, stream, compression: str = "zstd", profile: str = ""):
        if compression == "zstd" and zstandard is None:
            compression = "lz4"
        self.stream = stream
        self.compression = compression
        self._zstd = zstandard.ZstdCompressor(level=1) if compression == "zstd" else None
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.chunk_indexes: list[ChunkIndex] = []
        self.metadata_indexes: list[MetadataIndex] = []
        self.counts: dict[int, int] = {}
        self.n_messages = 0
        self.t_min: int | None = None
        self.t_max = 0
        self.finished = False
        self.stream.write(MAGIC)
        self._put(Header(profile=profile, library=LIBRARY))
        self.stream.flush()

    def _put(self, record) -> int:
        """Write one top-level record; returns its offset."""
        rb = RecordBuilder()
        record.write(rb)
        offset = self.stream.tell()
        self.stream.write(rb.end())
        return offset

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = len(self.schemas) + 1
        self.schemas[sid] = Schema(id=sid, name=name, encoding=encoding, data=data)
        self._put(self.schemas[sid])
        return sid

    def add_channel(self, topic: str, encoding: str, schema_id: int,
                    metadata: dict[str, str] | None = None) -> int:
        cid = len(self.channels) + 1
        self.channels[cid] = Channel(id=cid, topic=topic, message_encoding=encoding,
                                     schema_id=schema_id, metadata=dict(metadata or {}))
        self.counts[cid] = 0
        self._put(self.channels[cid])
        return cid

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        rec = Metadata(name=name, metadata={k: str(v) for k, v in data.items()})
        rb = RecordBuilder()
        rec.write(rb)
        raw = rb.end()
        offset = self.stream.tell()
        self.stream.write(raw)
        self.metadata_indexes.append(MetadataIndex(offset=offset, length=len(raw), name=name))
        self.stream.flush()

    def write_chunk(self, cids: np.ndarray, seqs: np.ndarray, times: np.ndarray,
                    datas: list[bytes]) -> None:
        """One chunk of messages (channel ids, sequences, log times in ns, payloads), which
        must be in time order; packed with numpy, not record by record."""
        n = len(datas)
        if n == 0:
            return
        lens = np.fromiter(map(len, datas), dtype=np.int64, count=n)
        head = np.empty(n, dtype=_MSG_DTYPE)
        head["op"] = int(Opcode.MESSAGE)
        head["len"] = 22 + lens
        head["cid"] = cids
        head["seq"] = seqs
        head["log"] = times
        head["pub"] = times
        hb = head.tobytes()
        parts: list[bytes] = [b""] * (2 * n)
        parts[1::2] = datas
        parts[0::2] = [hb[i:i + 31] for i in range(0, 31 * n, 31)]
        raw = b"".join(parts)
        offsets = np.zeros(n, dtype=np.uint64)
        np.cumsum(31 + lens[:-1], out=offsets[1:])
        t_lo, t_hi = int(times.min()), int(times.max())
        if self._zstd is not None:
            packed = self._zstd.compress(raw)
        elif self.compression == "lz4":
            packed = lz4.frame.compress(raw)
        else:
            packed = raw
        compression = self.compression if self.compression in ("zstd", "lz4") else ""
        chunk = Chunk(compression=compression, data=packed, message_start_time=t_lo,
                      message_end_time=t_hi, uncompressed_crc=zlib.crc32(raw),
                      uncompressed_size=len(raw))
        rb = RecordBuilder()
        chunk.write(rb)
        chunk_bytes = rb.end()
        chunk_start = self.stream.tell()
        index_parts = []
        index_offsets = {}
        pos = chunk_start + len(chunk_bytes)
        pairs = np.empty((n, 2), dtype="<u8")
        pairs[:, 0] = times
        pairs[:, 1] = offsets
        for cid in np.unique(cids).tolist():
            entries = pairs[cids == cid].tobytes()
            rec = struct.pack("<BQHI", Opcode.MESSAGE_INDEX, 6 + len(entries), cid,
                              len(entries)) + entries
            index_offsets[cid] = pos
            pos += len(rec)
            index_parts.append(rec)
            self.counts[cid] += len(entries) // 16
        index_bytes = b"".join(index_parts)
        self.stream.write(chunk_bytes + index_bytes)
        self.stream.flush()
        self.chunk_indexes.append(ChunkIndex(
            message_start_time=t_lo, message_end_time=t_hi, chunk_start_offset=chunk_start,
            chunk_length=len(chunk_bytes), message_index_offsets=index_offsets,
            message_index_length=len(index_bytes), compression=compression,
            compressed_size=len(packed), uncompressed_size=len(raw)))
        self.n_messages += n
        self.t_min = t_lo if self.t_min is None else min(self.t_min, t_lo)
        self.t_max = max(self.t_max, t_hi)

    def finish(self) -> None:
        """Data end, summary (schemas, channels, statistics, indexes, offsets), footer."""
        if self.finished:
            return
        self.finished = True
        self._put(DataEnd(data_section_crc=0))
        summary_start = self.stream.tell()
        rb = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(opcode, records):
            if not records:
                return
            start = rb.count
            for r in records:
                r.write(rb)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=rb.count - start))

        group(Opcode.SCHEMA, list(self.schemas.values()))
        group(Opcode.CHANNEL, list(self.channels.values()))
        group(Opcode.STATISTICS, [Statistics(
            message_count=self.n_messages, schema_count=len(self.schemas),
            channel_count=len(self.channels), attachment_count=0,
            metadata_count=len(self.metadata_indexes), chunk_count=len(self.chunk_indexes),
            message_start_time=self.t_min or 0, message_end_time=self.t_max,
            channel_message_counts=dict(self.counts))])
        group(Opcode.CHUNK_INDEX, self.chunk_indexes)
        group(Opcode.METADATA_INDEX, self.metadata_indexes)
        offset_start = summary_start + rb.count
        for o in offsets:
            o.write(rb)
        summary = rb.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offset_start),
                         crc)
        self.stream.write(summary)
        self._put(Footer(summary_start=summary_start, summary_offset_start=offset_start,
                         summary_crc=crc))
        self.stream.write(MAGIC)
        self.stream.flush()


def group_schema(g: SignalGroup) -> dict:
    props = {}
    for name, unit in zip(g.names, g.units, strict=True):
        props[name] = {"type": ["number", "null"], "unit": unit,
                       "description": f"{g.description} [{unit}]".strip()}
    return {"$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": f"{g.source}.{g.port}", "description": g.description,
            "type": "object", "properties": props, "required": list(g.names),
            "additionalProperties": False}


def _templates(g: SignalGroup) -> bytes:
    """A per-row message template with one ``%b`` (orjson) or ``%r`` (fallback) per value."""
    slot = b"%b" if orjson is not None else b"%r"
    keys = [json.dumps(n).replace("%", "%%").encode() for n in g.names]
    return b"{" + b",".join(k + b":" + slot for k in keys) + b"}"


def _encode_rows(g: SignalGroup, template: bytes, vals: np.ndarray) -> list[bytes]:
    """One JSON object per row. Floats are written exactly (shortest round-trip form);
    non-finite values become ``null``."""
    n = len(vals)
    if n == 0:
        return []
    if orjson is not None:
        # orjson formats the whole block in C (NaN/inf -> null); one %-format fills the keys
        text = orjson.dumps(np.ascontiguousarray(vals, dtype=np.float64),
                            option=orjson.OPT_SERIALIZE_NUMPY)
        values = text[2:-2].replace(b"],[", b",").split(b",")
        return (b"\n".join([template] * n) % tuple(values)).split(b"\n")
    if np.isfinite(vals).all():
        tmpl = template.decode()
        return [(tmpl % tuple(r)).encode() for r in vals.tolist()]
    out = []
    for r in vals.tolist():
        out.append(json.dumps(json_safe(dict(zip(g.names, r, strict=True))),
                              allow_nan=False, separators=(",", ":")).encode())
    return out


class McapSink:
    """Writes a run to ``path`` (.mcap). ``every``: log every Nth tick (the last one too).

    ``scene_every``: ticks between scene frames; ``trace_every``: ticks between points of the
    accumulated paths; ``compression``: ``"zstd"``, ``"lz4"`` or ``"none"``.
    """

    def __init__(self, path: str | Path, every: int = 1, scene_every: int = 20,
                 trace_every: int = 20, compression: str = "zstd"):
        if every < 1 or scene_every < 1:
            raise ValueError("every and scene_every must be >= 1")
        self.path = Path(path)
        self.every, self.scene_every, self.trace_every = int(every), int(scene_every), \
            int(trace_every)
        self.compression = compression
        self.writer: ChunkedMcapWriter | None = None
        self._file = None
        self.closed = False

    def open(self, info: RunInfo) -> None:
        self.info = info
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
        w = self.writer = ChunkedMcapWriter(self._file, self.compression)
        w.add_metadata("run", {
            "scenario_text": info.scenario_text,
            "package_version": info.package_version,
            "start_s": repr(info.start), "step_s": repr(info.step),
            "n_ticks": str(info.n_ticks), "every": str(self.every),
            "parameters": json.dumps(info.parameters, sort_keys=True, default=str),
            "fmu_sha256": json.dumps(info.fmu_sha256, sort_keys=True),
            "models": json.dumps(info.models, sort_keys=True),
        })
        self._groups = []
        for g in info.groups:
            sid = w.add_schema(f"{g.source}.{g.port}", "jsonschema",
                               json.dumps(group_schema(g)).encode())
            cid = w.add_channel(f"/{g.source}/{g.port}", "json", sid,
                                {"units": json.dumps(g.units), "names": json.dumps(g.names)})
            self._groups.append((g, cid, _templates(g)))
        self._group_cids = np.array([cid for _, cid, _ in self._groups], dtype=np.uint16)
        self.layout = scene_layout(info)
        if self.layout is not None:
            from . import _foxglove
            self._fx = _foxglove
            self._scene_ch = w.add_channel("/scene", "protobuf", w.add_schema(
                *_foxglove.schema("SceneUpdate")))
            self._tf_ch = w.add_channel("/tf", "protobuf", w.add_schema(
                *_foxglove.schema("FrameTransform")))
            self._scene_seq = 0
            self._tf_seq = 0
            self._box = None
            self._desired = PathTrace(self.trace_every)
            self._travelled = PathTrace(self.trace_every)
        self._file.flush()

    def _selected(self, first_tick: int, n: int, every: int) -> np.ndarray:
        ticks = first_tick + np.arange(n)
        return np.flatnonzero((ticks % every == 0) | (ticks == self.info.n_ticks - 1))

    def _tick_ns(self, ticks: np.ndarray) -> np.ndarray:
        start = int(round(self.info.start * 1e9))
        step = int(round(self.info.step * 1e9))
        return start + ticks.astype(np.int64) * step

    def write(self, first_tick: int, block) -> None:
        if self.writer is None or self.closed:
            return
        block = np.asarray(block)
        sel = self._selected(first_tick, len(block), self.every)
        ticks = first_tick + sel
        rows = block[sel]
        G, n = len(self._groups), len(sel)
        per_group = [_encode_rows(g, tmpl, rows[:, g.columns]) for g, _, tmpl in self._groups]
        datas = [None] * (G * n)
        for j, enc in enumerate(per_group):  # tick-major order: all groups of a tick together
            datas[j::G] = enc
        cids = np.tile(self._group_cids, n)
        seqs = np.repeat(ticks, G)
        times = np.repeat(self._tick_ns(ticks), G)
        if self.layout is not None:
            scene = self._scene_messages(first_tick, block)
            if scene:
                sc, ss, st, sd = zip(*scene, strict=True)
                cids = np.concatenate([cids, np.array(sc, dtype=np.uint16)])
                seqs = np.concatenate([seqs, np.array(ss, dtype=np.int64)])
                times = np.concatenate([times, np.array(st, dtype=np.int64)])
                datas.extend(sd)
                order = np.argsort(times, kind="stable")
                cids, seqs, times = cids[order], seqs[order], times[order]
                datas = [datas[i] for i in order.tolist()]
        self.writer.write_chunk(cids, seqs, times, datas)

    def _scene_messages(self, first_tick: int, block: np.ndarray) -> list:
        fx, lay, info = self._fx, self.layout, self.info
        msgs: list[tuple[int, int, int, bytes]] = []
        if self._box is None and len(block):
            self._box = base_box(lay, block[0]) if lay.r0 else False
        sel = self._selected(first_tick, len(block), self.scene_every)
        if len(sel):
            fr = scene_frames(lay, block[sel])
            for j, s in enumerate(sel.tolist()):
                t = info.tick_ns(first_tick + s)
                ents = [fx.line_entity("arm", "world", t, fr.backbone[j], fx.ARM_COLOR, 0.012)]
                if self._box:
                    ents.append(fx.cube_entity("base_box", "base", t, *self._box))
                msgs.append((self._scene_ch, self._scene_seq, t, fx.scene_update(ents)))
                self._scene_seq += 1
                if fr.base_position is not None:
                    msgs.append((self._tf_ch, self._tf_seq, t, fx.frame_transform(
                        "world", "base", t, fr.base_position[j], fr.base_quaternion[j])))
                    self._tf_seq += 1
                if fr.ee_position is not None:
                    msgs.append((self._tf_ch, self._tf_seq, t, fx.frame_transform(
                        "world", "end_effector", t, fr.ee_position[j], fr.ee_quaternion[j])))
                    self._tf_seq += 1
        t_last = info.tick_ns(first_tick + len(block) - 1)
        ents = []
        for trace, cols, name, color in (
                (self._desired, lay.pd, "desired_path", fx.DESIRED_COLOR),
                (self._travelled, lay.pa[:3] if lay.pa else None, "travelled_path",
                 fx.TRAVELLED_COLOR)):
            if cols is not None and trace.add(first_tick, block[:, cols]):
                ents.append(fx.line_entity(name, "world", t_last, trace.points, color, 0.003))
        if ents:
            msgs.append((self._scene_ch, self._scene_seq, t_last, fx.scene_update(ents)))
            self._scene_seq += 1
        return msgs

    def close(self, error: str | None) -> None:
        if self.writer is None or self.closed:
            return
        self.closed = True
        try:
            self.writer.add_metadata("status", {"status": "ok" if error is None else "error",
                                                "error": error or ""})
            self.writer.finish()
        finally:
            self._file.close()
            self.writer = None


# --- reading (tests, tools) -----------------------------------------------------------------
def read_mcap(path: str | Path) -> Iterator[tuple[Schema | None, Channel, Message]]:
    """All messages of an MCAP file in file order, also from a file whose writer was killed.

    A finished file is read through its summary; one without a footer is read as a stream
    up to the last complete record (a torn chunk at the end is dropped).
    """
    with open(path, "rb") as f:
        try:
            reader = make_reader(f)
            summary = reader.get_summary()
        except (McapError, EOFError, struct.error, ValueError):
            summary = None
        if summary is not None:
            yield from reader.iter_messages(log_time_order=False)
            return
        f.seek(0)
        data = f.read()
    yield from _read_stream(data)


def _read_stream(data: bytes) -> Iterator[tuple[Schema | None, Channel, Message]]:
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    records = StreamReader(io.BytesIO(data), skip_magic=False, emit_chunks=True).records
    while True:
        try:
            rec = next(records)
        except StopIteration:
            return
        except Exception:  # noqa: BLE001 - torn tail of a killed writer
            return
        if isinstance(rec, Chunk):
            try:
                inner = list(breakup_chunk(rec, validate_crc=True))
            except Exception:  # noqa: BLE001
                return
        else:
            inner = [rec]
        for r in inner:
            if isinstance(r, Schema):
                schemas[r.id] = r
            elif isinstance(r, Channel):
                channels[r.id] = r
            elif isinstance(r, Message):
                ch = channels[r.channel_id]
                yield schemas.get(ch.schema_id), ch, r


def read_metadata(path: str | Path) -> dict[str, dict[str, str]]:
    """Metadata records by name (streaming, so it works on killed files too)."""
    out = {}
    with open(path, "rb") as f:
        records = StreamReader(f, skip_magic=False, emit_chunks=True).records
        while True:
            try:
                rec = next(records)
            except Exception:  # noqa: BLE001 - end of file or torn tail
                break
            if isinstance(rec, Metadata):
                out[rec.name] = dict(rec.metadata)
            if isinstance(rec, Footer):
                break
    return out


__all__ = ["ChunkedMcapWriter", "McapSink", "read_mcap", "read_metadata"]
