"""A small chunked MCAP writer: a block of messages packed into one compressed chunk.

``mcap.writer.Writer.add_message`` costs ~4 us per message in Python; here a whole block is
packed in one go from numpy arrays, with the records of ``mcap.records``. Each chunk is
flushed to the file, so a killed run leaves every completed block readable.
"""

from __future__ import annotations

import struct
import zlib

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

try:
    import zstandard
except ImportError:  # pragma: no cover - mcap depends on zstandard
    zstandard = None
import lz4.frame

MAGIC = b"\x89MCAP0\r\n"
LIBRARY = "znn-cosim orchestrator.run.sinks.mcap_writer"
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
        # level -1: 1 % larger than level 1 on our doubles, at 0.55x its time
        self._zstd = zstandard.ZstdCompressor(level=-1) if compression == "zstd" else None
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
        self.write_records(raw, cids, times, offsets)

    def write_records(self, raw: bytes, cids: np.ndarray, times: np.ndarray,
                      offsets: np.ndarray) -> None:
        """One chunk of already-packed message records ``raw``; per message its channel,
        log time (ns) and offset in ``raw`` (for the message indexes)."""
        n = len(cids)
        if n == 0:
            return
        t_lo, t_hi = int(times.min()), int(times.max())
        if self._zstd is not None:
            packed = self._zstd.compress(raw)
        elif self.compression == "lz4":
            packed = lz4.frame.compress(raw)
        else:
            packed = raw
        compression = self.compression if self.compression in ("zstd", "lz4") else ""
        # the Chunk record (as mcap.records.Chunk writes it), its data not copied again
        name = compression.encode()
        chunk_head = struct.pack(f"<BQQQQII{len(name)}sQ", Opcode.CHUNK,
                                 40 + len(name) + len(packed), t_lo, t_hi, len(raw),
                                 zlib.crc32(raw), len(name), name, len(packed))
        chunk_length = len(chunk_head) + len(packed)
        chunk_start = self.stream.tell()
        index_parts = []
        index_offsets = {}
        pos = chunk_start + chunk_length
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
        self.stream.write(chunk_head)
        self.stream.write(packed)
        self.stream.write(index_bytes)
        self.stream.flush()
        self.chunk_indexes.append(ChunkIndex(
            message_start_time=t_lo, message_end_time=t_hi, chunk_start_offset=chunk_start,
            chunk_length=chunk_length, message_index_offsets=index_offsets,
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


__all__ = ["ChunkedMcapWriter", "MAGIC"]
