"""Protobuf messages of a component's outputs, one message per tick, built from numpy.

The schema of unit ``plant`` is ``znn_cosim.plant`` (proto3): one field per output port
in the order of the signal groups, ``double`` for a scalar port and ``repeated double``
(packed) for a vector port, so Foxglove plots ``/plant.Pa[0]``. Each field's comment in the
descriptor (``SourceCodeInfo``) gives the flat names, units and description.

Every field is always written (also 0.0, which a proto3 encoder would omit; decoders accept
it), so a message has a fixed layout: the tags and lengths are the same for every tick and
only the doubles change. A block of ticks is then one numpy scatter, not a Python loop.
"""

from __future__ import annotations

import re
from functools import lru_cache

import numpy as np
from google.protobuf import descriptor_pb2

from orchestrator.run.recording import SignalGroup

PACKAGE = "znn_cosim"


@lru_cache(maxsize=4096)  # tags, lengths, and a run's few distinct times
def varint(n: int) -> bytes:
    """Protobuf base-128 varint; a negative int64 as its two's complement (10 bytes)."""
    n &= (1 << 64) - 1
    out = bytearray()
    while True:
        b, n = n & 0x7F, n >> 7
        out.append(b | (0x80 if n else 0))
        if not n:
            return bytes(out)


def _ident(name: str) -> str:
    s = re.sub(r"\W", "_", name)
    return s if s and not s[0].isdigit() else f"_{s}"


# per FMI type: protobuf field type, wire type, bytes per value, little-endian dtype;
# all fixed width (a Boolean varint of 0 or 1 is one byte), so every message of a unit
# has the same layout
_D = descriptor_pb2.FieldDescriptorProto
FIELD_TYPES = {
    "Real": (_D.TYPE_DOUBLE, 1, 8, "<f8"),
    "Integer": (_D.TYPE_SFIXED32, 5, 4, "<i4"),
    "Enumeration": (_D.TYPE_SFIXED32, 5, 4, "<i4"),
    "Boolean": (_D.TYPE_BOOL, 0, 1, "u1"),
    # FMI 3's other types (fmi_types), each in the smallest fixed-width field that holds it
    "Float32": (_D.TYPE_FLOAT, 5, 4, "<f4"),
    "Int8": (_D.TYPE_SFIXED32, 5, 4, "<i4"),
    "Int16": (_D.TYPE_SFIXED32, 5, 4, "<i4"),
    "UInt8": (_D.TYPE_FIXED32, 5, 4, "<u4"),
    "UInt16": (_D.TYPE_FIXED32, 5, 4, "<u4"),
    "UInt32": (_D.TYPE_FIXED32, 5, 4, "<u4"),
    "Int64": (_D.TYPE_SFIXED64, 1, 8, "<i8"),
    "UInt64": (_D.TYPE_FIXED64, 1, 8, "<u8"),
}


def is_vector(g: SignalGroup) -> bool:
    return len(g.names) > 1 or g.names[0] != g.port


def field_comment(g: SignalGroup) -> str:
    units = ", ".join(g.units)
    names = f"{g.names[0]}..{g.names[-1]}" if len(g.names) > 1 else g.names[0]
    return f" {names} [{units}] {g.description}".rstrip()


def message_name(unit: str) -> str:
    return f"{PACKAGE}.{_ident(unit)}"


def descriptor_set(unit: str, groups: list[SignalGroup]) -> bytes:
    """A serialized ``FileDescriptorSet`` with the message of ``unit``'s output groups."""
    f = descriptor_pb2.FileDescriptorProto(name=f"{PACKAGE}/{_ident(unit)}.proto",
                                           package=PACKAGE, syntax="proto3")
    msg = f.message_type.add(name=_ident(unit))
    for i, g in enumerate(groups, start=1):
        msg.field.add(name=_ident(g.port), number=i, type=FIELD_TYPES[g.type][0],
                      label=_D.LABEL_REPEATED if is_vector(g) else _D.LABEL_OPTIONAL,
                      json_name=g.port)
        # path: message_type (4) #0, field (2) #i-1
        f.source_code_info.location.add(path=[4, 0, 2, i - 1],
                                        leading_comments=field_comment(g))
    f.source_code_info.location.add(path=[4, 0], leading_comments=f" Outputs of {unit}, "
                                    "one message per tick; units per field.")
    return descriptor_pb2.FileDescriptorSet(file=[f]).SerializeToString(deterministic=True)


class MessageLayout:
    """A unit's message as a byte template (tags and lengths) and the spans where each
    port's doubles go, so a block of ticks is filled with one slice copy per port."""

    def __init__(self, groups: list[SignalGroup]):
        head = bytearray()
        # (byte offset, signal columns, dtype of the values)
        self.spans: list[tuple[int, list[int], str]] = []
        for i, g in enumerate(groups, start=1):
            _, wire, width, dtype = FIELD_TYPES[g.type]
            if is_vector(g):
                head += varint(i << 3 | 2) + varint(width * len(g.columns))
            else:
                head += varint(i << 3 | wire)
            self.spans.append((len(head), list(g.columns), dtype))
            head += bytes(width * len(g.columns))
        self.template = np.frombuffer(bytes(head), dtype=np.uint8)
        self.size = len(head)

    def fill(self, out: np.ndarray, at: int, rows: np.ndarray) -> None:
        """Write the messages of ``rows`` (a signal block) into ``out[:, at:at + size]``,
        which must already hold the template."""
        for off, cols, dtype in self.spans:
            vals = np.ascontiguousarray(rows[:, cols], dtype=dtype)  # ints: exact in the row
            out[:, at + off:at + off + vals.itemsize * len(cols)] = vals.view(np.uint8)

    def encode(self, rows: np.ndarray) -> np.ndarray:
        """(n, size) uint8: one serialized message per row of the signal block."""
        out = np.empty((len(rows), self.size), dtype=np.uint8)
        out[:] = self.template
        if len(rows):
            self.fill(out, 0, rows)
        return out


def strings_descriptor_set(unit: str, names: list[str]) -> bytes:
    """A ``FileDescriptorSet`` with message ``znn_cosim.<unit>_strings``: one ``string``
    field per String output (flat ``names``), written where any of them changes."""
    ident = f"{_ident(unit)}_strings"
    f = descriptor_pb2.FileDescriptorProto(name=f"{PACKAGE}/{ident}.proto", package=PACKAGE,
                                           syntax="proto3")
    msg = f.message_type.add(name=ident)
    for i, n in enumerate(names, start=1):
        msg.field.add(name=_ident(n), number=i, type=_D.TYPE_STRING, json_name=n)
    f.source_code_info.location.add(path=[4, 0], leading_comments=f" String outputs of {unit}"
                                    ", one message where any of them changes.")
    return descriptor_pb2.FileDescriptorSet(file=[f]).SerializeToString(deterministic=True)


def encode_strings(values: list[str]) -> bytes:
    """One ``<unit>_strings`` message: every field written, in field order (UTF-8)."""
    out = bytearray()
    for i, v in enumerate(values, start=1):
        data = v.encode("utf-8")
        out += varint(i << 3 | 2) + varint(len(data)) + data
    return bytes(out)
