"""Foxglove protobuf messages for the MCAP scene (``foxglove-schemas-protobuf``)."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.timestamp_pb2 import Timestamp
from mcap_protobuf.schema import build_file_descriptor_set

from ._signal_proto import varint as _varint

ARM_COLOR = (0.9, 0.55, 0.16, 1.0)
BELLOW_COLOR = (0.35, 0.67, 0.43, 1.0)
DISC_COLOR = (0.78, 0.78, 0.82, 1.0)
DESIRED_COLOR = (0.24, 0.63, 1.0, 1.0)
TRAVELLED_COLOR = (1.0, 0.31, 0.31, 1.0)
BASE_COLOR = (0.47, 0.55, 0.67, 0.8)

_TYPES = {"SceneUpdate": SceneUpdate, "FrameTransform": FrameTransform}


def schema(name: str) -> tuple[str, str, bytes]:
    """(name, encoding, data) of a Foxglove schema for ``add_schema``."""
    cls = _TYPES[name]
    return cls.DESCRIPTOR.full_name, "protobuf", \
        build_file_descriptor_set(cls).SerializeToString(deterministic=True)


def _stamp(ns: int) -> Timestamp:
    ts = Timestamp()
    ts.FromNanoseconds(int(ns))
    return ts


def _ld(field: int, payload: bytes) -> bytes:
    """A length-delimited field (sub-message or string)."""
    return _varint(field << 3 | 2) + _varint(len(payload)) + payload


def _timestamp(ns: int) -> bytes:
    """Field 1 (``timestamp``) of a SceneEntity or FrameTransform; zero parts left out, as
    protobuf does."""
    sec, nanos = divmod(int(ns), 1_000_000_000)
    return _ld(1, (b"\x08" + _varint(sec) if sec else b"")
               + (b"\x10" + _varint(nanos) if nanos else b""))


def _vectors(field: int, values: np.ndarray) -> np.ndarray:
    """(n, 2 + 9 m) uint8: per row of ``values`` (n, m < 14 doubles), the length-delimited
    field ``field`` holding a message of m doubles as fields 1..m (Vector3, Point3,
    Quaternion), every one written; packed with numpy, not message by message."""
    v = np.ascontiguousarray(np.asarray(values, dtype="<f8"))
    n, m = v.shape
    rec = np.empty((n, 2 + 9 * m), dtype=np.uint8)
    rec[:, 0], rec[:, 1] = field << 3 | 2, 9 * m
    b = v.view(np.uint8).reshape(n, m, 8)
    for j in range(m):
        rec[:, 2 + 9 * j] = (j + 1) << 3 | 1
        rec[:, 3 + 9 * j:11 + 9 * j] = b[:, j]
    return rec


@lru_cache(maxsize=64)
def _line_parts(eid: str, frame: str, color: tuple, thickness: float,
                kind: int = LinePrimitive.LINE_STRIP) -> tuple[bytes, bytes]:
    """The fixed parts of a line entity: the SceneEntity fields after the timestamp and the
    LinePrimitive fields before the points."""
    line = LinePrimitive(type=kind, pose=Pose(orientation=Quaternion(w=1.0)),
                         thickness=thickness, scale_invariant=False,
                         color=Color(r=color[0], g=color[1], b=color[2], a=color[3]))
    entity = SceneEntity(frame_id=frame, id=eid, frame_locked=True)
    return (entity.SerializeToString(deterministic=True),
            line.SerializeToString(deterministic=True))


def line_entity(eid: str, frame: str, ns: int, points: np.ndarray, color, thickness: float
                ) -> bytes:
    """A serialized SceneEntity with one line strip (for :func:`scene_update`)."""
    return line_entities(eid, frame, [ns], np.asarray(points, dtype=float)[None], color,
                         thickness)[0]


def segment_entities(eid: str, frame: str, ns, strips: np.ndarray, color, thickness: float
                     ) -> list[bytes]:
    """Serialized SceneEntities, one per time (ns), each one ``LINE_LIST`` of every segment
    of that row's strips (``strips``: (n, strips, points, 3))."""
    strips = np.asarray(strips, dtype=float)
    pairs = np.stack([strips[:, :, :-1], strips[:, :, 1:]], axis=3)  # (n, k, p - 1, 2, 3)
    return line_entities(eid, frame, ns, pairs.reshape(len(strips), -1, 3), color, thickness,
                         LinePrimitive.LINE_LIST)


def line_entities(eid: str, frame: str, ns, strips: np.ndarray, color, thickness: float,
                  kind: int = LinePrimitive.LINE_STRIP) -> list[bytes]:
    """Serialized SceneEntities with one line strip each, one per time (ns) and strip of
    ``strips`` (n, points, 3): the points (``LinePrimitive.points``, field 5) of all of them
    packed with numpy in one go; a Point3 object per point would cost ~100x more."""
    rest, line = _line_parts(eid, frame, tuple(color), float(thickness), kind)
    strips = np.asarray(strips, dtype=float)
    n = len(strips)
    if not n:
        return []
    points = _vectors(5, strips.reshape(-1, 3)).reshape(n, -1)
    width = points.shape[1]
    head = _varint(11 << 3 | 2) + _varint(len(line) + width) + line
    raw = points.tobytes()
    return [_timestamp(t) + rest + head + raw[j * width:(j + 1) * width]
            for j, t in enumerate(ns)]


def cube_entity(eid: str, frame: str, ns: int, half_sizes: np.ndarray, centre: np.ndarray
                ) -> SceneEntity:
    c = BASE_COLOR
    cube = CubePrimitive(
        pose=Pose(position=Vector3(x=float(centre[0]), y=float(centre[1]), z=float(centre[2])),
                  orientation=Quaternion(w=1.0)),
        size=Vector3(x=2 * float(half_sizes[0]), y=2 * float(half_sizes[1]),
                     z=2 * float(half_sizes[2])),
        color=Color(r=c[0], g=c[1], b=c[2], a=c[3]))
    return SceneEntity(timestamp=_stamp(ns), frame_id=frame, id=eid, cubes=[cube],
                       frame_locked=True)


def scene_update(entities: list) -> bytes:
    """A serialized SceneUpdate of entities (SceneEntity messages or their bytes)."""
    return b"".join(_ld(2, e if isinstance(e, bytes) else e.SerializeToString(deterministic=True))
                    for e in entities)


def frame_transforms(parent: str, child: str, ns, translations, quaternions) -> list[bytes]:
    """Serialized FrameTransforms ``parent -> child``, one per time (ns) with its
    translation (n, 3) and xyzw quaternion (n, 4)."""
    frames = _ld(2, parent.encode()) + _ld(3, child.encode())
    tr = _vectors(4, translations).tobytes()
    rot = _vectors(5, quaternions).tobytes()
    a, b = 29, 38
    return [_timestamp(t) + frames + tr[a * k:a * k + a] + rot[b * k:b * k + b]
            for k, t in enumerate(ns)]
