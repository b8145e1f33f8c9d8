"""Rerun (.rrd) sink: every output of every unit on the timelines ``step`` and ``sim_time``.

Layout (docs/design.md §6):
- ``/<unit>/<port>``: batched ``Scalars`` (one column per flat name) sent with
  ``send_columns`` per block, with static ``SeriesLines`` names ``"Pa[1] [m]"``; a port
  whose elements have several units is one entity per run of one unit,
  ``/<unit>/<port>/<first>-<last>`` (1-based flat indices: ``/plant/Pa/1-3`` in m,
  ``/plant/Pa/4-5`` in rad), so a plot holds one unit (:func:`entity_parts`); a String
  output is a ``TextLog`` at ``/<unit>/<name>``, logged where it changes;
- ``/world``: the 3D scene (see :mod:`orchestrator.run.sinks.scene`): ``/world/base``
  (Transform3D + static Boxes3D), ``/world/arm`` (LineStrips3D backbone), with a plant that
  gives them ``/world/bellows`` and ``/world/discs`` (LineStrips3D),
  ``/world/end_effector`` (Transform3D + TransformAxes3D), ``/world/desired_path`` and
  ``/world/travelled_path`` (LineStrips3D, accumulated; the desired path is also logged
  static over the whole run on close);
- ``/metadata``: static ``TextDocument`` (scenario, run facts) and ``AnyValues``;
- a default blueprint: the 3D view and the panels of the paper's Fig. 8.

Deterministic: no wall-clock ``log_time``, no recording properties (start time), and a
recording id derived from the run's content, so the same run twice logs the same data
(chunk ids are still random, so the bytes differ).
"""

from __future__ import annotations

import hashlib
import json
import uuid
from functools import lru_cache
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr
import rerun.blueprint as rrb

from orchestrator.run.recording import RunInfo, SignalGroup, logged_rows, skipped_last_row

from .scene import EE_AXIS_LENGTH, PathTrace, base_box, scene_frames, scene_layout

APPLICATION_ID = "znn_cosim"
CLOSE_FLUSH_S = 30.0  # s the last flush may take; a healthy one takes milliseconds
# 3D-scene frames per chunk, whatever the block size: the viewer (0.41) showed no arm at the
# end of a recording whose scene chunks shrank from 100 frames to 25 (the writer child's
# last batch goes block by block)
SCENE_CHUNK_FRAMES = 25
ARM_RGB = (230, 140, 40)  # the backbone's colour in the 3D scene


def series_name(name: str, unit: str) -> str:
    return f"{name} [{unit}]"


def entity_path(group: SignalGroup) -> str:
    return f"/{group.source}/{group.port}"


def entity_parts(group: SignalGroup) -> list[tuple[str, list[int]]]:
    """(entity path, positions in the group) for each run of consecutive elements with one
    unit: the port's own path when it has one unit, else ``<path>/<first>-<last>`` (1-based
    flat indices)."""
    runs: list[list[int]] = []
    for i, unit in enumerate(group.units):
        if runs and group.units[runs[-1][-1]] == unit:
            runs[-1].append(i)
        else:
            runs.append([i])
    if len(runs) <= 1:
        return [(entity_path(group), list(range(len(group.units))))]
    return [(f"{entity_path(group)}/{r[0] + 1}-{r[-1] + 1}", r) for r in runs]


def time_series_panels(info: RunInfo) -> list[tuple[str, str]]:
    """(title, entity) of the default blueprint's time-series panels: the paper's Fig. 8
    (bellow lengths, base displacement, position and orientation error) for the ports that
    exist, one panel per entity, so each shows only its own series, of the unit in its
    title."""
    labels = {"q": "Bellow lengths", "r0": "Base displacement"}
    panels = []
    for port in ("q", "r0", "e"):
        g = _find_group(info, port)
        if g is None:
            continue
        parts = entity_parts(g)
        for path, pos in parts:
            unit = g.units[pos[0]]
            label = labels.get(port) or {"m": "Position error", "rad": "Orientation error"}.get(
                unit, "Tracking error")
            which = port if len(parts) == 1 else f"{port}[{pos[0] + 1}..{pos[-1] + 1}]"
            panels.append((f"{label} {which} ({unit})", path))
    return panels


def recording_id(info: RunInfo) -> str:
    """A content-derived id: same scenario and layout, same id."""
    h = hashlib.sha256()
    h.update(info.scenario_text.encode())
    h.update(json.dumps([info.signals, info.start, info.step, info.n_ticks,
                         info.fmu_sha256], sort_keys=True, default=str).encode())
    return str(uuid.UUID(bytes=h.digest()[:16], version=4))


def _ns(info: RunInfo, ticks: np.ndarray) -> np.ndarray:
    start = int(round(info.start * 1e9))
    step = int(round(info.step * 1e9))
    return (start + ticks.astype(np.int64) * step).astype("timedelta64[ns]")


def _timelines(info: RunInfo, ticks: np.ndarray) -> list:
    """The ``step`` and ``sim_time`` index columns of ``ticks``."""
    return [rr.TimeColumn("step", sequence=ticks.astype(np.int64)),
            rr.TimeColumn("sim_time", duration=_ns(info, ticks))]


@lru_cache(maxsize=256)
def _list_offsets(n: int, k: int) -> pa.Array:
    """Offsets of n lists of k values (the same for every full block of a port)."""
    return pa.array(np.arange(0, n * k + 1, k, dtype=np.int32))


class _ScalarColumn:
    """A ``Scalars`` component column built straight from a (rows, k) float64 array: what
    ``rr.Scalars.columns(scalars=v)`` gives (a list<double> array, one list per row), at a
    quarter of its cost. ``send_columns`` only calls these two methods."""

    _descriptor = rr.Scalars.descriptor_scalars()

    def __init__(self, values: np.ndarray):
        n, k = values.shape
        self._array = pa.ListArray.from_arrays(
            _list_offsets(n, k), pa.array(np.ascontiguousarray(values, dtype=np.float64)
                                          .reshape(-1)))

    def component_descriptor(self):
        return self._descriptor

    def as_arrow_array(self) -> pa.Array:
        return self._array


class _StripColumn:
    """A ``LineStrips3D`` strips column from (rows, points, 3) floats (one strip per row) or
    (rows, strips, points, 3):
    what ``LineStrips3D.columns(strips=...).partition([1] * rows)`` gives, at 1/30 of its
    cost."""

    _descriptor = rr.LineStrips3D.descriptor_strips()
    _type = pa.list_(pa.field("item", pa.list_(pa.field(
        "item", pa.list_(pa.field("item", pa.float32(), nullable=False), 3),
        nullable=False))))

    def __init__(self, strips: np.ndarray):
        if strips.ndim == 3:  # one strip per row
            strips = strips[:, None]
        n, k, p, _ = strips.shape  # rows, strips per row, points per strip
        inner = self._type.value_type
        points = pa.FixedSizeListArray.from_arrays(
            pa.array(np.ascontiguousarray(strips, dtype=np.float32).reshape(-1)),
            type=inner.value_type)
        self._array = pa.ListArray.from_arrays(
            _list_offsets(n, k), pa.ListArray.from_arrays(_list_offsets(n * k, p), points,
                                                          type=inner), type=self._type)

    def component_descriptor(self):
        return self._descriptor

    def as_arrow_array(self) -> pa.Array:
        return self._array


def _find_group(info: RunInfo, port: str) -> SignalGroup | None:
    return next((g for g in info.log_groups if g.port == port), None)


def default_blueprint(info: RunInfo) -> rrb.Blueprint:
    """The 3D view beside the panels of the paper's Fig. 8 (those whose ports exist)."""
    # one entity per panel: hiding series of a shared entity would leave them, greyed, in
    # the panel's legend
    panels = [rrb.TimeSeriesView(origin=path, name=title)
              for title, path in time_series_panels(info)]
    scene = rrb.Spatial3DView(
        origin="/world", name="Scene",
        eye_controls=rrb.EyeControls3D(position=[0.55, -0.62, 0.48],
                                       look_target=[0.04, 0.0, 0.17], eye_up=[0.0, 0.0, 1.0]))
    if panels:
        layout = rrb.Horizontal(scene, rrb.Vertical(*panels), column_shares=[3, 2])
    else:
        layout = rrb.Horizontal(scene)
    return rrb.Blueprint(layout, rrb.TimePanel(timeline="sim_time", state="collapsed",
                                                 play_state="following"),
                         rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"))


class RerunSink:
    """Writes a run to ``path`` (.rrd). ``every``: log every Nth tick (the last one too).

    ``scene_every``: ticks between 3D-scene frames; ``trace_every``: ticks between points of
    the accumulated desired and travelled paths.
    """

    def __init__(self, path: str | Path, every: int = 1, scene_every: int = 20,
                 trace_every: int = 20, blueprint: bool = True):
        if every < 1 or scene_every < 1:
            raise ValueError("every and scene_every must be >= 1")
        self.path = Path(path)
        self.every = int(every)
        self.scene_every = int(scene_every)
        self.trace_every = int(trace_every)
        self.blueprint = blueprint
        self.rec: rr.RecordingStream | None = None
        self.info: RunInfo | None = None
        self.closed = False

    # --- Sink protocol ----------------------------------------------------------------------
    def open(self, info: RunInfo) -> None:
        self.info = info
        self.path.parent.mkdir(parents=True, exist_ok=True)
        rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id(info),
                                 send_properties=False)
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        rec.save(self.path, default_blueprint=default_blueprint(info) if self.blueprint
                 else None)
        self.rec = rec
        self._log_metadata(info)
        # (entity, signal-row columns) per logged entity
        self._entities = [(path, [g.columns[i] for i in pos])
                          for g in info.log_groups for path, pos in entity_parts(g)]
        for g in info.log_groups:
            for path, pos in entity_parts(g):
                rec.log(path, rr.SeriesLines(
                    names=[series_name(g.names[i], g.units[i]) for i in pos]), static=True)
        self._tail = None  # (tick, row): the last row handed over, if ``every`` skipped it
        self._strings_last: dict[int, str] = {}
        self.layout = scene_layout(info)
        self._box_done = False
        self._desired = PathTrace(self.trace_every, final_tick=info.n_ticks - 1)
        self._travelled = PathTrace(self.trace_every, final_tick=info.n_ticks - 1)
        if self.layout is not None:
            rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
            rec.log("/world/end_effector", rr.TransformAxes3D(EE_AXIS_LENGTH), static=True)
            # only the style is static: static strips would hide the logged ones
            rec.log("/world/arm", rr.LineStrips3D.from_fields(colors=[ARM_RGB],
                                                              radii=[0.006]), static=True)
            if self.layout.bellows:
                rec.log("/world/bellows", rr.LineStrips3D.from_fields(
                    colors=[[90, 170, 110]], radii=[0.003]), static=True)
            if self.layout.ring_stations and self.layout.bellows:
                rec.log("/world/discs", rr.LineStrips3D.from_fields(
                    colors=[[200, 200, 210]], radii=[0.002]), static=True)
        rec.flush()

    def _log_metadata(self, info: RunInfo) -> None:
        rec = self.rec
        facts = {
            "package_version": info.package_version, "start_s": info.start,
            "step_s": info.step, "n_ticks": info.n_ticks, "every": self.every,
            "models": info.models, "fmu_sha256": info.fmu_sha256,
            "parameters": info.parameters,
        }
        text = "```json\n" + json.dumps(facts, indent=2, sort_keys=True, default=str) + "\n```\n"
        rec.log("/metadata/run", rr.TextDocument(text, media_type=rr.MediaType.MARKDOWN),
                static=True)
        rec.log("/metadata/scenario", rr.TextDocument(info.scenario_text or "(no scenario text)",
                                                      media_type=rr.MediaType.TEXT), static=True)
        rec.log("/metadata/run", rr.AnyValues(
            package_version=info.package_version,
            parameters_json=json.dumps(info.parameters, sort_keys=True, default=str),
            fmu_sha256_json=json.dumps(info.fmu_sha256, sort_keys=True),
            models_json=json.dumps(info.models, sort_keys=True)), static=True)

    def write(self, first_tick: int, block) -> None:
        if self.rec is None or self.closed:
            return
        block = np.asarray(block)
        rec = self.rec
        sel = logged_rows(self.info, first_tick, len(block), self.every)
        self._tail = skipped_last_row(first_tick, block, sel)
        if len(sel):
            # fancy indexing: a copy, the master reuses its buffer
            self._send_signals(first_tick + sel, block[sel])
        if self.layout is not None:
            self._write_scene(first_tick, block)
        # start the flush without waiting: the data reaches the file within milliseconds
        # while the master goes on (close() waits for everything)
        rec.flush(timeout_sec=0.0)

    def _send_signals(self, ticks: np.ndarray, rows: np.ndarray) -> None:
        idx = _timelines(self.info, ticks)
        for path, cols in self._entities:
            # rows[:, cols] is a fresh copy (send_columns keeps references)
            self.rec.send_columns(path, indexes=idx, columns=[_ScalarColumn(rows[:, cols])])

    def _write_scene(self, first_tick: int, block: np.ndarray) -> None:
        rec, info, lay = self.rec, self.info, self.layout
        if not self._box_done and len(block):
            half, centre = base_box(lay, block[0])
            if lay.r0:
                rec.log("/world/base/box", rr.Boxes3D(half_sizes=[half], centers=[centre],
                                                      colors=[[120, 140, 170]],
                                                      fill_mode="solid"), static=True)
            self._box_done = True
        sel = logged_rows(self.info, first_tick, len(block), self.scene_every)
        for k in range(0, len(sel), SCENE_CHUNK_FRAMES):
            part = sel[k:k + SCENE_CHUNK_FRAMES]
            fr = scene_frames(lay, block[part])
            idx = _timelines(info, first_tick + part)
            rec.send_columns("/world/arm", indexes=idx, columns=[_StripColumn(fr.backbone)])
            if fr.bellows is not None:
                rec.send_columns("/world/bellows", indexes=idx,
                                 columns=[_StripColumn(fr.bellows)])
            if fr.discs is not None:
                rec.send_columns("/world/discs", indexes=idx, columns=[_StripColumn(fr.discs)])
            if fr.base_position is not None:
                rec.send_columns("/world/base", indexes=idx, columns=rr.Transform3D.columns(
                    translation=fr.base_position, quaternion=fr.base_quaternion))
            if fr.ee_position is not None:
                rec.send_columns("/world/end_effector", indexes=idx,
                                 columns=rr.Transform3D.columns(translation=fr.ee_position,
                                                                quaternion=fr.ee_quaternion))
        last = first_tick + len(block) - 1
        block_idx = None
        for trace, cols, ent, color in (
                (self._desired, lay.pd, "/world/desired_path", [60, 160, 255]),
                (self._travelled, lay.pa[:3] if lay.pa else None, "/world/travelled_path",
                 [255, 80, 80])):
            if cols is None or not trace.add(first_tick, block[:, cols]):
                continue
            if block_idx is None:
                rec.set_time("step", sequence=last)
                rec.set_time("sim_time", duration=np.timedelta64(info.tick_ns(last), "ns"))
                block_idx = True
            rec.log(ent, rr.LineStrips3D([trace.points], colors=[color], radii=[0.002]))

    def write_strings(self, changes) -> None:
        """Each String output as a ``TextLog`` at ``/<unit>/<name>``, where it changed."""
        if self.rec is None or self.closed:
            return
        logged = self.info.log_strings
        for tick, values in changes:
            self.rec.set_time("step", sequence=tick)
            self.rec.set_time("sim_time", duration=np.timedelta64(self.info.tick_ns(tick), "ns"))
            for i, unit, name in logged:
                if self._strings_last.get(i) != values[i]:
                    self._strings_last[i] = values[i]
                    self.rec.log(f"/{unit}/{name}", rr.TextLog(values[i]))

    def close(self, error: str | None) -> None:
        if self.rec is None or self.closed:
            return
        rec = self.rec
        try:
            if self._tail is not None:  # a run that ended before its end: its last tick
                tick, row = self._tail
                self._send_signals(np.array([tick]), row[None])
            if self.layout is not None and self.layout.pd is not None \
                    and len(self._desired.points):
                rec.log("/world/desired_path", rr.LineStrips3D(
                    [self._desired.points], colors=[[60, 160, 255]], radii=[0.002]),
                    static=True)
            status = "ok" if error is None else f"error: {error}"
            rec.log("/metadata/status", rr.TextDocument(status), static=True)
            # bounded: rerun 0.41 waits for ever on a file writer that died (disk full)
            rec.flush(timeout_sec=CLOSE_FLUSH_S)
        finally:
            self.closed = True
            rec.disconnect()
            self.rec = None
