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

The chunk writer is ``mcap_writer``; ``mcap_read`` reads the files back.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from orchestrator.run.recording import RunInfo, SignalGroup, json_safe

from .scene import PathTrace, base_box, scene_frames, scene_layout

try:
    import orjson
except ImportError:  # pragma: no cover - a dependency; the fallback is ~3x slower
    orjson = None

from .mcap_writer import ChunkedMcapWriter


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


__all__ = ["ChunkedMcapWriter", "McapSink"]
