"""MCAP sink: one protobuf channel per component (a message per tick, a field per output
port), plus a Foxglove 3D scene.

Layout (docs/design.md §6):
- topic ``/<unit>`` (e.g. ``/plant``), message and schema encoding ``protobuf``: schema
  ``znn_cosim.<unit>`` with one field per output port, ``double`` or ``repeated double``
  (``orchestrator.run.sinks._signal_proto``); Foxglove plots ``/plant.Pa[0]``. Names, units
  and descriptions are in the field comments of the descriptor and in the channel's
  ``fields`` metadata (JSON: port, flat names, units, description per field);
- ``log_time`` = ``publish_time`` = sim time in integer ns (tick k at start + k*step),
  ``sequence`` = the tick;
- ``/scene``: ``foxglove.SceneUpdate`` (protobuf): the arm backbone, the desired and
  travelled paths (accumulated); ``/scene/base``: the base box (in frame ``base``), once;
  ``/tf``: ``foxglove.FrameTransform`` ``world -> base`` and ``world -> end_effector``;
- ``/<unit>/strings`` (``znn_cosim.<unit>_strings``): the unit's String outputs, one
  message at each tick where one of them changed (Foxglove shows the latest);
- metadata records ``run`` (scenario text, parameters, FMU SHA-256, package version,
  logged signal globs) and, on close, ``status``.

Each ``write`` is one zstd-compressed chunk (messages in time order, with message indexes),
flushed to the file, so a killed run leaves every completed block readable by a streaming
reader (:func:`read_mcap` falls back to one when the summary is missing; ``znn-cosim
recover`` rewrites the file whole). ``close`` writes the summary and footer. The bytes only
depend on the data: the same run gives the same file.

The chunk writer is ``mcap_writer``; ``mcap_read`` reads the files back.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

from orchestrator.run.recording import RunInfo, logged_rows, skipped_last_row

from ._signal_proto import (
    MessageLayout,
    descriptor_set,
    encode_strings,
    field_comment,
    message_name,
    strings_descriptor_set,
)
from .mcap_writer import _MSG_DTYPE, ChunkedMcapWriter
from .scene import PathTrace, base_box, scene_frames, scene_layout

_MESSAGE_OPCODE = 0x05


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
            "signals": json.dumps(list(info.log_signals)),
        })
        by_unit: dict[str, list] = {}
        for g in info.log_groups:
            by_unit.setdefault(g.source, []).append(g)
        self._units = []   # (channel id, layout, offset of its record in a tick's records)
        at = 0
        for unit, groups in by_unit.items():
            sid = w.add_schema(message_name(unit), "protobuf", descriptor_set(unit, groups))
            fields = [{"port": g.port, "names": g.names, "units": g.units, "type": g.type,
                       "description": g.description, "comment": field_comment(g).strip()}
                      for g in groups]
            cid = w.add_channel(f"/{unit}", "protobuf", sid, {"fields": json.dumps(fields)})
            lay = MessageLayout(groups)
            self._units.append((cid, lay, at))
            at += 31 + lay.size
        self._record_size = at
        self._tick_template = np.zeros(at, dtype=np.uint8)
        for cid, lay, at in self._units:
            head = np.zeros(1, dtype=_MSG_DTYPE)
            head["op"], head["len"], head["cid"] = _MESSAGE_OPCODE, 22 + lay.size, cid
            self._tick_template[at:at + 31] = head.view(np.uint8)
            self._tick_template[at + 31:at + 31 + lay.size] = lay.template
        # String outputs: a channel /<unit>/strings per unit, a message where one changes
        self._string_units: list[tuple[int, list[int]]] = []  # (channel, indexes)
        by_unit_s: dict[str, list[tuple[int, str]]] = {}
        for i, unit, name in info.log_strings:
            by_unit_s.setdefault(unit, []).append((i, name))
        for unit, items in by_unit_s.items():
            names = [n for _, n in items]
            sid = w.add_schema(f"{message_name(unit)}_strings", "protobuf",
                               strings_descriptor_set(unit, names))
            self._string_units.append((w.add_channel(
                f"/{unit}/strings", "protobuf", sid, {"strings": json.dumps(names)}),
                [i for i, _ in items]))
        self._tail = None  # (tick, row): the last row handed over, if ``every`` skipped it
        self._strings_last: dict[int, tuple[str, ...]] = {}
        self._strings_seq = 0
        self.layout = scene_layout(info)
        if self.layout is not None:
            from . import _foxglove
            self._fx = _foxglove
            scene_sid = w.add_schema(*_foxglove.schema("SceneUpdate"))
            self._scene_ch = w.add_channel("/scene", "protobuf", scene_sid)
            # the base box never changes: its own topic, sent once (a viewer that seeks
            # gets the latest message of each topic, so it is always there)
            self._base_ch = w.add_channel("/scene/base", "protobuf", scene_sid)
            self._tf_ch = w.add_channel("/tf", "protobuf", w.add_schema(
                *_foxglove.schema("FrameTransform")))
            self._scene_seq = 0
            self._tf_seq = 0
            self._box = None
            self._desired = PathTrace(self.trace_every, final_tick=info.n_ticks - 1)
            self._travelled = PathTrace(self.trace_every, final_tick=info.n_ticks - 1)
        self._file.flush()

    def _tick_ns(self, ticks: np.ndarray) -> np.ndarray:
        start = int(round(self.info.start * 1e9))
        step = int(round(self.info.step * 1e9))
        return start + ticks.astype(np.int64) * step

    def write(self, first_tick: int, block) -> None:
        if self.writer is None or self.closed:
            return
        block = np.asarray(block)
        sel = logged_rows(self.info, first_tick, len(block), self.every)
        self._tail = skipped_last_row(first_tick, block, sel)
        ns = self._tick_ns(first_tick + sel)
        recs = self._records(first_tick + sel, ns, block[sel])
        scene = self._scene_messages(first_tick, block) if self.layout is not None else []
        n, U, R = len(sel), len(self._units), self._record_size
        if not n and not scene:
            return
        # each scene message goes after the signal records of its tick (time order):
        # message j before signal row at_row[j] (the scene is in time order, so at_row too)
        s_cid = np.array([m[0] for m in scene], dtype=np.uint16)
        s_t = np.array([m[2] for m in scene], dtype=np.int64)
        s_raw = [_record(*m) for m in scene]
        s_len = np.array([len(r) for r in s_raw], dtype=np.uint64)
        at_row = np.searchsorted(ns, s_t, side="right")
        before = np.concatenate([[0], np.cumsum(s_len)]).astype(np.uint64)  # scene bytes
        shift = before[np.searchsorted(at_row, np.arange(n), side="right")]  # per row
        within = np.array([at for _, _, at in self._units], dtype=np.uint64)
        sig_off = (np.arange(n, dtype=np.uint64)[:, None] * np.uint64(R)
                   + shift[:, None] + within).reshape(-1)
        s_off = at_row.astype(np.uint64) * np.uint64(R) + before[:-1]
        parts, row = [], 0
        for r, raw in zip(at_row.tolist(), s_raw, strict=True):
            if r > row:
                parts.append(recs[row:r].tobytes())
                row = r
            parts.append(raw)
        parts.append(recs[row:].tobytes())
        cids = np.concatenate([np.tile(np.array([c for c, _, _ in self._units],
                                                dtype=np.uint16), n), s_cid])
        times = np.concatenate([np.repeat(ns, U), s_t])
        offsets = np.concatenate([sig_off, s_off])
        order = np.argsort(offsets, kind="stable")  # file order
        self.writer.write_records(b"".join(parts), cids[order], times[order], offsets[order])

    def _records(self, ticks: np.ndarray, ns: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """(ticks, record size) uint8: each tick's message records, one per unit: a
        per-tick template, then the sequence, times and doubles copied in by slices."""
        n = len(ticks)
        out = np.empty((n, self._record_size), dtype=np.uint8)
        if not n:
            return out
        out[:] = self._tick_template
        seq = np.ascontiguousarray(ticks, dtype="<u4").view(np.uint8).reshape(n, 4)
        t8 = np.ascontiguousarray(ns, dtype="<u8").view(np.uint8).reshape(n, 8)
        for _, lay, at in self._units:  # header: op 0, len 1-8, cid 9-10, seq 11-14,
            out[:, at + 11:at + 15] = seq  # log time 15-22, publish time 23-30
            out[:, at + 15:at + 23] = t8
            out[:, at + 23:at + 31] = t8
            lay.fill(out, at + 31, rows)
        return out

    def _scene_messages(self, first_tick: int, block: np.ndarray) -> list:
        fx, lay, info = self._fx, self.layout, self.info
        msgs: list[tuple[int, int, int, bytes]] = []
        if self._box is None and len(block):
            self._box = base_box(lay, block[0]) if lay.r0 else False
            if self._box:
                t0 = info.tick_ns(first_tick)
                msgs.append((self._base_ch, 0, t0, fx.scene_update(
                    [fx.cube_entity("base_box", "base", t0, *self._box)])))
        sel = logged_rows(self.info, first_tick, len(block), self.scene_every)
        if len(sel):
            fr = scene_frames(lay, block[sel])
            ts = self._tick_ns(first_tick + sel).tolist()
            parts = [fx.line_entities("arm", "world", ts, fr.backbone, fx.ARM_COLOR, 0.012)]
            for eid, strips, color, width in (("bellows", fr.bellows, fx.BELLOW_COLOR, 0.006),
                                              ("discs", fr.discs, fx.DISC_COLOR, 0.004)):
                if strips is not None:
                    parts.append(fx.segment_entities(eid, "world", ts, strips, color, width))
            arm = [fx.scene_update(list(row)) for row in zip(*parts, strict=True)]
            tfs = []
            if fr.base_position is not None:
                tfs.append(fx.frame_transforms("world", "base", ts, fr.base_position,
                                               fr.base_quaternion))
            if fr.ee_position is not None:
                tfs.append(fx.frame_transforms("world", "end_effector", ts, fr.ee_position,
                                               fr.ee_quaternion))
            for j, t in enumerate(ts):
                msgs.append((self._scene_ch, self._scene_seq, t, arm[j]))
                self._scene_seq += 1
                for tf in tfs:
                    msgs.append((self._tf_ch, self._tf_seq, t, tf[j]))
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

    def write_strings(self, changes) -> None:
        """One message per unit whose String outputs changed, at the tick of the change
        (whatever ``every`` is: strings are sparse)."""
        if self.writer is None or self.closed or not self._string_units:
            return
        parts, cids, times = [], [], []
        for tick, values in changes:
            t = int(self._tick_ns(np.array([tick]))[0])
            for cid, idx in self._string_units:
                mine = tuple(values[i] for i in idx)
                if self._strings_last.get(cid) == mine:
                    continue
                self._strings_last[cid] = mine
                parts.append(_record(cid, self._strings_seq, t, encode_strings(list(mine))))
                self._strings_seq += 1
                cids.append(cid)
                times.append(t)
        if parts:
            offsets = np.cumsum([0] + [len(x) for x in parts[:-1]]).astype(np.uint64)
            self.writer.write_records(b"".join(parts), np.array(cids, dtype=np.uint16),
                                      np.array(times, dtype=np.int64), offsets)

    def close(self, error: str | None) -> None:
        if self.writer is None or self.closed:
            return
        self.closed = True
        try:
            if self._tail is not None and self._units:  # a run that ended before its end
                tick, row = self._tail
                ns = self._tick_ns(np.array([tick]))
                self.writer.write_records(
                    self._records(np.array([tick]), ns, row[None]).tobytes(),
                    np.array([c for c, _, _ in self._units], dtype=np.uint16),
                    np.repeat(ns, len(self._units)),
                    np.array([at for _, _, at in self._units], dtype=np.uint64))
            self.writer.add_metadata("status", {"status": "ok" if error is None else "error",
                                                "error": error or ""})
            self.writer.finish()
        finally:
            self._file.close()
            self.writer = None


_HEAD = struct.Struct("<BQHIQQ")  # the fields of _MSG_DTYPE
assert _HEAD.size == _MSG_DTYPE.itemsize


def _record(cid: int, seq: int, t: int, data: bytes) -> bytes:
    return _HEAD.pack(_MESSAGE_OPCODE, 22 + len(data), cid, seq, t, t) + data


__all__ = ["ChunkedMcapWriter", "McapSink"]
