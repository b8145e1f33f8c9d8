"""The MCAP scene's hand-packed Foxglove messages decode to what the protobuf classes
build from the same values (any field order and zero field aside, protobuf compares
decoded messages)."""

from __future__ import annotations

import numpy as np
import pytest
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.timestamp_pb2 import Timestamp

from orchestrator.run.sinks import _foxglove as fx

TIMES = [0, 1_000_000, 999_000_000, 1_000_000_000, 20_000_000_000, 3 * 2**40 + 17,
         -1_500_000]


def _stamp(ns: int) -> Timestamp:
    ts = Timestamp()
    ts.FromNanoseconds(ns)
    return ts


@pytest.mark.parametrize("ns", TIMES)
def test_line_entity_decodes_as_built_by_protobuf(ns):
    pts = np.random.default_rng(ns % 97).normal(size=(22, 3))
    pts[3] = 0.0
    got = SceneUpdate.FromString(fx.scene_update(
        [fx.line_entity("arm", "world", ns, pts, fx.ARM_COLOR, 0.012)]))
    c = fx.ARM_COLOR
    line = LinePrimitive(type=LinePrimitive.LINE_STRIP, pose=Pose(orientation=Quaternion(w=1.0)),
                         thickness=0.012, scale_invariant=False,
                         color=Color(r=c[0], g=c[1], b=c[2], a=c[3]),
                         points=[Point3(x=x, y=y, z=z) for x, y, z in pts])
    want = SceneUpdate(entities=[SceneEntity(timestamp=_stamp(ns), frame_id="world", id="arm",
                                             lines=[line], frame_locked=True)])
    assert got == want


def test_frame_transforms_decode_as_built_by_protobuf():
    rng = np.random.default_rng(1)
    tr, q = rng.normal(size=(len(TIMES), 3)), rng.normal(size=(len(TIMES), 4))
    tr[0], q[1, :3] = 0.0, 0.0
    got = fx.frame_transforms("world", "end_effector", TIMES, tr, q)
    assert len(got) == len(TIMES)
    for k, ns in enumerate(TIMES):
        want = FrameTransform(timestamp=_stamp(ns), parent_frame_id="world",
                              child_frame_id="end_effector",
                              translation=Vector3(x=tr[k, 0], y=tr[k, 1], z=tr[k, 2]),
                              rotation=Quaternion(x=q[k, 0], y=q[k, 1], z=q[k, 2], w=q[k, 3]))
        assert FrameTransform.FromString(got[k]) == want
