"""Reading our MCAP files back (tests, tools), also the files of a killed run."""

from __future__ import annotations

import io
import struct
from collections.abc import Iterator
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk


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


__all__ = ["read_mcap", "read_metadata"]
