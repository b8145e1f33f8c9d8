"""Foxglove protobuf messages for the MCAP scene (``foxglove-schemas-protobuf``)."""

from __future__ import annotations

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

ARM_COLOR = (0.9, 0.55, 0.16, 1.0)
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


def _points_field(points: np.ndarray) -> bytes:
    """``LinePrimitive.points`` (field 5: Point3 x, y, z as fields 1-3) packed with numpy;
    building a Point3 object per point costs ~100x more."""
    pts = np.ascontiguousarray(np.asarray(points, dtype="<f8").reshape(-1, 3))
    rec = np.empty((len(pts), 29), dtype=np.uint8)
    rec[:, 0], rec[:, 1] = 0x2A, 27          # field 5, length-delimited, 27 bytes
    rec[:, 2], rec[:, 11], rec[:, 20] = 0x09, 0x11, 0x19   # x, y, z: 64-bit fields 1-3
    v = pts.view(np.uint8).reshape(len(pts), 24)
    rec[:, 3:11], rec[:, 12:20], rec[:, 21:29] = v[:, 0:8], v[:, 8:16], v[:, 16:24]
    return rec.tobytes()


def line_entity(eid: str, frame: str, ns: int, points: np.ndarray, color, thickness: float
                ) -> SceneEntity:
    line = LinePrimitive(type=LinePrimitive.LINE_STRIP, pose=Pose(orientation=Quaternion(w=1.0)),
                         thickness=thickness, scale_invariant=False,
                         color=Color(r=color[0], g=color[1], b=color[2], a=color[3]))
    line = LinePrimitive.FromString(line.SerializeToString() + _points_field(points))
    return SceneEntity(timestamp=_stamp(ns), frame_id=frame, id=eid, lines=[line],
                       frame_locked=True)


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


def scene_update(entities: list[SceneEntity]) -> bytes:
    return SceneUpdate(entities=entities).SerializeToString(deterministic=True)


def frame_transform(parent: str, child: str, ns: int, translation, quaternion) -> bytes:
    x, y, z = (float(v) for v in translation)
    qx, qy, qz, qw = (float(v) for v in quaternion)
    return FrameTransform(timestamp=_stamp(ns), parent_frame_id=parent, child_frame_id=child,
                          translation=Vector3(x=x, y=y, z=z),
                          rotation=Quaternion(x=qx, y=qy, z=qz, w=qw)
                          ).SerializeToString(deterministic=True)
