"""3D-scene geometry shared by the Rerun and MCAP sinks (docs/design.md §6).

Roles are found by port names, so foreign FMUs with the same ports work too:
the unit with a ``backbone`` output is the plant (``Pa``, ``r0``, optional ``attitude``
output), the unit with a ``Pd`` output is the path. Without a ``backbone`` output there is
no scene. Any missing piece (no ``r0``, no ``Pa``, no path) is just left out.

Base attitude: a plant that simulates its base's rotation (MujocoCabinRobot) gives it as a
``base_quat`` output (w, x, y, z). Otherwise the plant's ``attitude`` is an *input* and the
master records outputs only: the scene uses an output port named ``attitude`` (3 wide) if
some unit has one (the plant first), and otherwise takes the attitude as 0 (the paper's
value).

Bellows and discs: a plant with a ``bellow_lines`` output (each of its 6 bellows as a
polyline, the same number of stations as its backbone) gets them drawn, and a ring through
the three bellows of a section at each station that is a disc (every station, unless the
plant has a ``discs`` parameter, set in the scenario or, for our own model, its default:
then the stations at whole disc indices).

Frames: ``world`` (inertial), ``base`` (at r0, rotated by R_B = Rx(alpha) Ry(beta) Rz(theta),
Eq. 6) and ``end_effector`` (at Pa[1..3], z axis along the tool direction
n = (cos a2 cos a1, cos a2 sin a1, sin a2), i.e. R = Rz(alpha1) Ry(pi/2 - alpha2); the roll
about n is not part of the 5-DOF pose and is taken as 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from components.robot.kinematics import base_rotation
from orchestrator.run.recording import RunInfo, SignalGroup

BASE_HALF_XY = 0.1  # m, drawn half width of the base box (the paper gives no size)
EE_AXIS_LENGTH = 0.04  # m


@dataclass
class SceneLayout:
    """Where the scene's inputs sit in the signal row (``None``: absent)."""

    plant: str
    backbone: list[int]
    r0: list[int] | None = None
    pa: list[int] | None = None
    attitude: list[int] | None = None
    path: str | None = None
    pd: list[int] | None = None
    base_quat: list[int] | None = None   # w, x, y, z
    bellows: list[int] | None = None     # 6 polylines of n_points / 2 stations each
    ring_stations: list[int] | None = None  # station indices (per section) with a disc

    @property
    def n_points(self) -> int:
        return len(self.backbone) // 3


def _find(groups: list[SignalGroup], port: str, width: int | None = None,
          source: str | None = None) -> SignalGroup | None:
    for g in groups:
        if g.port == port and (source is None or g.source == source) \
                and (width is None or len(g.columns) >= width):
            return g
    return None


def _default_discs(info: RunInfo, plant: str):
    """The ``discs`` start value of the plant's model when it is one of ours, else None."""
    from components import REGISTRY

    cls = REGISTRY.get(info.models.get(plant, ""))
    return cls.default_params().get("discs") if cls is not None else None


def scene_layout(info: RunInfo) -> SceneLayout | None:
    """The scene's columns, or ``None`` when no unit has a ``backbone`` output."""
    bb = _find(info.groups, "backbone")
    if bb is None or len(bb.columns) < 6 or len(bb.columns) % 3:
        return None
    plant = bb.source
    r0 = _find(info.groups, "r0", 3, plant)
    pa = _find(info.groups, "Pa", 5, plant)
    att = _find(info.groups, "attitude", 3, plant) or _find(info.groups, "attitude", 3)
    pd = _find(info.groups, "Pd", 3)
    quat = _find(info.groups, "base_quat", 4, plant)
    bellows = _find(info.groups, "bellow_lines", None, plant)
    n_points = len(bb.columns) // 3
    if bellows is not None and (n_points % 2 or len(bellows.columns) != 3 * 3 * n_points):
        bellows = None  # 6 bellows of one section's stations each, or nothing
    rings = None
    if bellows is not None:
        per_section = n_points // 2
        discs = info.parameters.get(plant, {}).get("discs", _default_discs(info, plant))
        rings = list(range(per_section))
        if isinstance(discs, int) and discs > 0 and per_section > 1:
            rings = [i for i in rings if (i * discs) % (per_section - 1) == 0]
    return SceneLayout(plant=plant, backbone=list(bb.columns),
                       r0=r0.columns[:3] if r0 else None,
                       pa=pa.columns[:5] if pa else None,
                       attitude=att.columns[:3] if att else None,
                       path=pd.source if pd else None,
                       pd=pd.columns[:3] if pd else None,
                       base_quat=quat.columns[:4] if quat else None,
                       bellows=list(bellows.columns) if bellows else None,
                       ring_stations=rings)


# --- rotations (vectorised over rows; quaternions are x, y, z, w) ---------------------------
def _axis_quat(axis: int, angle: np.ndarray) -> np.ndarray:
    q = np.zeros((len(angle), 4))
    q[:, axis] = np.sin(0.5 * angle)
    q[:, 3] = np.cos(0.5 * angle)
    return q


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a*b of (n, 4) xyzw quaternions."""
    ax, ay, az, aw = a.T
    bx, by, bz, bw = b.T
    return np.stack([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz], axis=1)


def matrix_quaternion(R: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotation matrices as (n, 4) xyzw unit quaternions with w >= 0. Each row
    comes from the candidate of its largest diagonal term (x, y, z or w), which never
    divides by a small number."""
    R = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = R.transpose(1, 2, 0)
    # candidate k is 4 q_k q (q_k = its largest component), one per branch
    cands = np.array([[1 + m00 - m11 - m22, m01 + m10, m02 + m20, m21 - m12],
                      [m01 + m10, 1 - m00 + m11 - m22, m12 + m21, m02 - m20],
                      [m02 + m20, m12 + m21, 1 - m00 - m11 + m22, m10 - m01],
                      [m21 - m12, m02 - m20, m10 - m01, 1 + m00 + m11 + m22]])
    k = np.argmax(np.stack([m00, m11, m22, m00 + m11 + m22]), axis=0)
    q = cands[k, :, np.arange(len(R))]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.where(q[:, 3:4] < 0, -q, q)


def base_quaternion(attitude: np.ndarray) -> np.ndarray:
    """R_B of the plant's kinematics (Eq. 6) as (n, 4) xyzw quaternions."""
    return matrix_quaternion(base_rotation(np.asarray(attitude, dtype=float).reshape(-1, 3)))


def ee_quaternion(alpha1: np.ndarray, alpha2: np.ndarray) -> np.ndarray:
    """Rz(alpha1) Ry(pi/2 - alpha2): maps the local z axis onto the tool direction n."""
    a1 = np.asarray(alpha1, dtype=float).reshape(-1)
    a2 = np.asarray(alpha2, dtype=float).reshape(-1)
    return quat_mul(_axis_quat(2, a1), _axis_quat(1, 0.5 * np.pi - a2))


def tool_direction(alpha1: np.ndarray, alpha2: np.ndarray) -> np.ndarray:
    a1, a2 = np.asarray(alpha1, float), np.asarray(alpha2, float)
    return np.stack([np.cos(a2) * np.cos(a1), np.cos(a2) * np.sin(a1), np.sin(a2)], axis=-1)


@dataclass
class SceneFrames:
    """Scene geometry for a set of rows (n = number of rows)."""

    backbone: np.ndarray                 # (n, points, 3)
    base_position: np.ndarray | None     # (n, 3)
    base_quaternion: np.ndarray | None   # (n, 4) xyzw
    ee_position: np.ndarray | None       # (n, 3)
    ee_quaternion: np.ndarray | None     # (n, 4)
    desired: np.ndarray | None           # (n, 3) Pd[1..3]
    bellows: np.ndarray | None = None    # (n, 6, stations, 3)
    discs: np.ndarray | None = None      # (n, rings, RING_POINTS, 3)


RING_POINTS = 17  # per disc ring, closed (the first point repeated)


def disc_rings(bellows: np.ndarray, spine: np.ndarray, stations: list[int]) -> np.ndarray:
    """(n, 2 * len(stations), RING_POINTS, 3): a circle through the three bellows of each
    section at each listed station, centred on the backbone point there."""
    n, _, per_section, _ = bellows.shape
    angle = np.linspace(0.0, 2 * np.pi, RING_POINTS)
    rings = []
    for sec in (0, 1):
        for i in stations:
            b = bellows[:, 3 * sec:3 * sec + 3, i, :]          # (n, 3 bellows, 3)
            c = spine[:, sec * per_section + i, :]             # (n, 3)
            u = b[:, 0] - c
            r = np.linalg.norm(u, axis=1, keepdims=True)
            u = u / np.where(r > 0, r, 1.0)
            normal = np.cross(b[:, 1] - b[:, 0], b[:, 2] - b[:, 0])
            normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
            v = np.cross(normal, u)
            rings.append(c[:, None] + r[:, None] * (np.cos(angle)[None, :, None] * u[:, None]
                                                    + np.sin(angle)[None, :, None] * v[:, None]))
    return np.stack(rings, axis=1)


def scene_frames(layout: SceneLayout, rows: np.ndarray) -> SceneFrames:
    """Geometry of the scene for the given signal rows (float arrays; always fresh copies)."""
    rows = np.asarray(rows, dtype=float)
    n = rows.shape[0]
    spine = rows[:, layout.backbone].reshape(n, layout.n_points, 3)
    att = rows[:, layout.attitude] if layout.attitude else np.zeros((n, 3))
    base_p = rows[:, layout.r0] if layout.r0 else None
    base_q = None
    if layout.r0 and layout.base_quat:
        wxyz = rows[:, layout.base_quat]
        base_q = np.concatenate([wxyz[:, 1:], wxyz[:, :1]], axis=1)  # x, y, z, w
    elif layout.r0:
        base_q = base_quaternion(att)
    ee_p = ee_q = None
    if layout.pa:
        pa = rows[:, layout.pa]
        ee_p = pa[:, :3].copy()
        ee_q = ee_quaternion(pa[:, 3], pa[:, 4])
    desired = rows[:, layout.pd] if layout.pd else None
    bellows = discs = None
    if layout.bellows:
        bellows = rows[:, layout.bellows].reshape(n, 6, layout.n_points // 2, 3)
        if layout.ring_stations:
            discs = disc_rings(bellows, spine, layout.ring_stations)
    return SceneFrames(spine, base_p, base_q, ee_p, ee_q, desired, bellows, discs)


def base_box(layout: SceneLayout, first_row: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half sizes and centre (base frame) of the drawn base box.

    The box is centred on the base CM and reaches up to the arm root, so its top face holds
    the arm: the root offset b0 is read from the first row (backbone point 0 minus r0, in
    the base frame), which keeps foreign plants with another b0 right.
    """
    hz = 0.1
    if layout.r0:
        row = np.asarray(first_row, dtype=float)
        att = row[layout.attitude] if layout.attitude else np.zeros(3)
        b0 = base_rotation(att).T @ (row[layout.backbone[:3]] - row[layout.r0])
        if np.isfinite(b0[2]) and b0[2] > 0.01:
            hz = float(b0[2])
    return np.array([BASE_HALF_XY, BASE_HALF_XY, hz]), np.zeros(3)


class PathTrace:
    """A polyline accumulated over the run (desired or travelled path), sampled every
    ``every`` ticks, so a viewer shows the path up to the current time.

    The sinks resend the whole polyline when :meth:`add` says it is due: once per
    ``publish_every`` ticks and at ``final_tick``, not every block, and past ``max_points``
    the sampling halves (every other point dropped), so the cost of a run stays linear in
    its length."""

    def __init__(self, every: int = 20, publish_every: int = 1000, final_tick: int = -1,
                 max_points: int = 4000):
        self.every = max(1, int(every))
        self.publish_every = max(1, int(publish_every))
        self.final_tick = final_tick
        self.max_points = max(2, int(max_points))
        self._grid: list[np.ndarray] = []
        self._n = 0
        self._tail: np.ndarray | None = None   # the latest point when it is off the grid
        self.last_tick = -1
        self._period = -1

    def add(self, first_tick: int, xyz: np.ndarray) -> bool:
        """Add the sampled rows of a block; True if the polyline is due to be sent."""
        xyz = np.asarray(xyz, dtype=float)
        if not len(xyz):
            return False
        ticks = first_tick + np.arange(len(xyz))
        take = ticks % self.every == 0
        if take.any():
            self._grid.append(xyz[take].copy())
            self._n += int(take.sum())
        self._tail = xyz[-1].copy() if ticks[-1] % self.every else None
        self.last_tick = int(ticks[-1])
        if self._n > self.max_points:  # grid ticks 0, e, 2e, ... -> 0, 2e, 4e, ...
            self._grid = [np.concatenate(self._grid)[::2].copy()]
            self._n = len(self._grid[0])
            self.every *= 2
        period = self.last_tick // self.publish_every
        due = period != self._period or self.last_tick == self.final_tick
        self._period = period
        return due

    @property
    def points(self) -> np.ndarray:
        parts = self._grid + ([self._tail[None]] if self._tail is not None else [])
        if not parts:
            return np.zeros((0, 3))
        return np.concatenate(parts)
