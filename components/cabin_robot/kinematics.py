"""Constant-curvature kinematics of the floating base + 2-section, 6-bellow arm (no FMI).

All lengths in m, angles in rad, masses in kg.

Each section i is parametrised by its arc length ``l`` and its rotation vector
``w = l * (-kappa sin phi, kappa cos phi, 0)`` (rad). Both are *linear* in the bellow
lengths (Webster & Jones), so the map stays smooth through the straight arm (kappa = 0),
where the paper's Eqs. 4-5 divide by zero:

    l  = (q1 + q2 + q3) / 3
    wx = (2 q1 - q2 - q3) / (3 d)
    wy = (q2 - q3) / (sqrt(3) d)

The section's tip pose follows from Rodrigues' formula with the smooth functions
``f2(s) = sin(theta)/theta`` and ``f1(s) = (1 - cos theta)/theta^2`` of ``s = theta^2``:

    R = I + f2 [w]x + f1 [w]x^2                          (= Eq. 4)
    p = l * (wy f1, -wx f1, f2)                            (= Eq. 5)

Base attitude (Eq. 6): ``R_B = Rx(alpha) Ry(beta) Rz(theta)``. CM conservation
(Eqs. 10-13) with each section's CM at half its arc (Eq. 12) gives the base CM
``r0 = -R_B (m1 a1 + m2 a2) / (m0 + m1 + m2)``. The task-space output (Eqs. 1, 14, 15) is
``Pa = [x, y, z, alpha1, alpha2]`` with ``n = R_B R1 R2 e_z``,
``alpha1 = atan2(ny, nx)`` and ``alpha2 = atan2(nz, hypot(nx, ny))``.

Speed: :func:`forward` runs up to twice per simulated millisecond, on 2-4 element
quantities where each numpy call costs more than the arithmetic. It is written with Python
floats and :mod:`math` (3x3 matrices as row-major 9-tuples) and builds arrays only for its
results; :func:`arc_pose` wraps the same scalar code for callers that want arrays, and
:func:`backbone` is vectorised over its many points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

SQRT3 = np.sqrt(3.0)
_SQRT3 = float(SQRT3)  # a Python float: np.float64 would make the scalar code below slow
_SMALL_S = 1e-4  # below this theta^2 the Taylor series of f1, f2 is exact to ~1e-20
_VERTICAL_RHO = 1e-9  # |(nx, ny)| below which n counts as vertical
_TINY = 1e-300  # rad; keeps sin(x)/x finite at x = 0 (see backbone)


@dataclass(frozen=True)
class ArmGeometry:
    """Geometry and mass properties. ``d`` (m) bellow radius; masses (kg); ``b0`` (m) base CM
    to arm root, in the base frame."""

    d: float = 0.05
    m0: float = 5.0
    m1: float = 0.5
    m2: float = 0.5
    b0: tuple[float, float, float] = (0.0, 0.0, 0.1)

    def section_map(self) -> np.ndarray:
        """3x3 matrix M with (l, wx, wy) = M @ (q1, q2, q3)."""
        d = self.d
        return np.array([
            [1 / 3, 1 / 3, 1 / 3],
            [2 / (3 * d), -1 / (3 * d), -1 / (3 * d)],
            [0.0, 1 / (SQRT3 * d), -1 / (SQRT3 * d)],
        ])


@lru_cache(maxsize=32)
def _section_map(d: float) -> np.ndarray:
    """Read-only ``ArmGeometry(d=d).section_map()``, cached: it is needed every step."""
    M = ArmGeometry(d=d).section_map()
    M.setflags(write=False)
    return M


@lru_cache(maxsize=32)
def _fractions(n: int) -> tuple[np.ndarray, ...]:
    """Read-only constants of the n backbone points per section: the arc fractions f = 0..1,
    f^2 / 2, and (f, f / 2) stacked as (2, 1, n)."""
    f = np.linspace(0.0, 1.0, n)
    out = (f, 0.5 * f * f, np.array([f, 0.5 * f])[:, None, :])
    for a in out:
        a.setflags(write=False)
    return out


def _floats(x) -> list[float]:
    """A 1-D vector as a list of Python floats (fast path for float ndarrays)."""
    return x.tolist() if isinstance(x, np.ndarray) else [float(v) for v in x]


def _lw(q1: float, q2: float, q3: float, d: float) -> tuple[float, float, float]:
    """(l m, wx rad, wy rad) of one section from its bellow lengths (m): ``M @ q``."""
    return (q1 + q2 + q3) / 3, (2 * q1 - q2 - q3) / (3 * d), (q2 - q3) / (_SQRT3 * d)


def section_configuration(q_section: np.ndarray, d: float) -> tuple[float, float, float]:
    """(phi rad, kappa 1/m, l m) of one section from its 3 bellow lengths (m), Eq. 2.

    Uses the Webster & Jones argument order (the printed Eq. 2 swaps them).
    """
    q1, q2, q3 = _floats(q_section)
    phi = math.atan2(_SQRT3 * (q2 + q3 - 2 * q1), 3 * (q2 - q3))
    # = q1^2 + q2^2 + q3^2 - q1 q2 - q2 q3 - q1 q3, without its cancellation (exactly 0
    # for equal bellows)
    sq = 0.5 * ((q1 - q2) ** 2 + (q2 - q3) ** 2 + (q3 - q1) ** 2)
    kappa = 2 * math.sqrt(sq) / (d * (q1 + q2 + q3))
    return phi, float(kappa), (q1 + q2 + q3) / 3


def _rot_base(a: float, b: float, t: float) -> tuple[float, ...]:
    """Rx(a) Ry(b) Rz(t) as a row-major 9-tuple; Rx Ry = [[cb, 0, sb], [sa sb, ca, -sa cb],
    [-ca sb, sa, ca cb]] multiplied out."""
    ca, sa, cb, sb, ct, st = math.cos(a), math.sin(a), math.cos(b), math.sin(b), \
        math.cos(t), math.sin(t)
    sasb, casb = sa * sb, -ca * sb
    return (cb * ct, -cb * st, sb,
            sasb * ct + ca * st, sasb * -st + ca * ct, -sa * cb,
            casb * ct + sa * st, casb * -st + sa * ct, ca * cb)


def base_rotation(attitude) -> np.ndarray:
    """R_B = Rx(alpha) Ry(beta) Rz(theta) (Eq. 6) of attitudes (..., 3) = (alpha, beta,
    theta) rad, shape (..., 3, 3): one attitude or a row per tick."""
    a = np.asarray(attitude, dtype=float)
    rows = [_rot_base(*r) for r in a.reshape(-1, 3).tolist()]
    return np.array(rows).reshape(a.shape[:-1] + (3, 3))


def _mv(A, v) -> tuple[float, float, float]:
    """A v for a row-major 9-tuple A and a 3-vector v."""
    x, y, z = v
    return (A[0] * x + A[1] * y + A[2] * z, A[3] * x + A[4] * y + A[5] * z,
            A[6] * x + A[7] * y + A[8] * z)


def _mm(A, B) -> tuple[float, ...]:
    """A B for row-major 9-tuples."""
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = B
    return (A[0] * b0 + A[1] * b3 + A[2] * b6, A[0] * b1 + A[1] * b4 + A[2] * b7,
            A[0] * b2 + A[1] * b5 + A[2] * b8,
            A[3] * b0 + A[4] * b3 + A[5] * b6, A[3] * b1 + A[4] * b4 + A[5] * b7,
            A[3] * b2 + A[4] * b5 + A[5] * b8,
            A[6] * b0 + A[7] * b3 + A[8] * b6, A[6] * b1 + A[7] * b4 + A[8] * b7,
            A[6] * b2 + A[7] * b5 + A[8] * b8)


def _f12(s: float) -> tuple[float, float, float, float]:
    """f1, f2 and their derivatives d/ds for one Python float s = theta^2: (f1, f2,
    df1/ds, df2/ds), finite at s = 0."""
    if s < _SMALL_S:
        return (0.5 - s / 24 + s * s / 720, 1 - s / 6 + s * s / 120,
                -1 / 24 + s / 360 - s * s / 13440, -1 / 6 + s / 60 - s * s / 2520)
    th = math.sqrt(s)
    c = math.cos(th)
    f2 = math.sin(th) / th
    f1 = (1 - c) / s
    return f1, f2, (f2 / 2 - f1) / s, (c - f2) / (2 * s)


def _arc(l: float, wx: float, wy: float, rotation: bool = True):
    """One arc in Python floats: (R as a 9-tuple or None, p, (f1, f2, df1, df2))."""
    s = wx * wx + wy * wy
    f = _f12(s)
    f1, f2 = f[0], f[1]
    p = (l * wy * f1, -l * wx * f1, l * f2)
    if not rotation:
        return None, p, f
    a, b, c = f1 * wx * wy, f2 * wx, f2 * wy
    return (1 - f1 * wy * wy, a, c, a, 1 - f1 * wx * wx, -b, -c, b, 1 - f1 * s), p, f


def _arc_dp(l: float, wx: float, wy: float, f) -> tuple[tuple[float, float, float], ...]:
    """dp/dl, dp/dwx, dp/dwy of one arc."""
    f1, f2, df1, df2 = f
    gx1, gy1, gx2, gy2 = 2 * wx * df1, 2 * wy * df1, 2 * wx * df2, 2 * wy * df2
    return ((wy * f1, -wx * f1, f2),
            (l * wy * gx1, l * (-f1 - wx * gx1), l * gx2),
            (l * (f1 + wy * gy1), -l * wx * gy1, l * gy2))


def _arc_dR(wx: float, wy: float, f) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """dR/dwx, dR/dwy of one arc as 9-tuples (dR/dl = 0)."""
    f1, f2, df1, df2 = f
    s = wx * wx + wy * wy
    gx1, gy1, gx2, gy2 = 2 * wx * df1, 2 * wy * df1, 2 * wx * df2, 2 * wy * df2
    x01 = f1 * wy + gx1 * wx * wy
    y01 = f1 * wx + gy1 * wx * wy
    return ((-gx1 * wy * wy, x01, gx2 * wy,
             x01, -2 * f1 * wx - gx1 * wx * wx, -f2 - gx2 * wx,
             -gx2 * wy, f2 + gx2 * wx, -(gx1 * s + 2 * f1 * wx)),
            (-2 * f1 * wy - gy1 * wy * wy, y01, f2 + gy2 * wy,
             y01, -gy1 * wx * wx, -gy2 * wx,
             -f2 - gy2 * wy, gy2 * wx, -(gy1 * s + 2 * f1 * wy)))


def arc_pose(l: float, wx: float, wy: float, with_derivative: bool = False):
    """Pose (R (3, 3), p (3,)) of one constant-curvature arc of length ``l`` (m) and
    rotation vector (wx, wy, 0) (rad), and, if asked, dR (3, 3, 3) and dp (3, 3): the
    derivatives with respect to (l, wx, wy) on axis 0. The same code :func:`forward` runs."""
    l, wx, wy = float(l), float(wx), float(wy)
    R, p, f = _arc(l, wx, wy)
    R, p = np.array(R).reshape(3, 3), np.array(p)
    if not with_derivative:
        return R, p
    dR = np.array([(0.0,) * 9, *_arc_dR(wx, wy, f)]).reshape(3, 3, 3)
    return R, p, dR, np.array(_arc_dp(l, wx, wy, f))


@dataclass(frozen=True)
class Kinematics:
    """Everything the plant reports for one (q, attitude)."""

    Pa: np.ndarray          # (5,) [x, y, z (m), alpha1, alpha2 (rad)]
    r0: np.ndarray          # (3,) base CM (m)
    R_base: np.ndarray      # (3, 3)
    R_end: np.ndarray       # (3, 3) end-effector frame in the inertial frame
    J: np.ndarray | None    # (5, 6) dPa/dq (m/m, rad/m), None unless asked


def forward(q: np.ndarray, attitude: np.ndarray, geo: ArmGeometry,
            jacobian: bool = False) -> Kinematics:
    """FK (and optionally its Jacobian) for bellow lengths q (6,) m and base attitude (3,) rad."""
    q11, q12, q13, q21, q22, q23 = _floats(q)
    d = float(geo.d)
    lw1, lw2 = _lw(q11, q12, q13, d), _lw(q21, q22, q23, d)
    h1 = (0.5 * lw1[0], 0.5 * lw1[1], 0.5 * lw1[2])  # half arcs: the section CMs
    h2 = (0.5 * lw2[0], 0.5 * lw2[1], 0.5 * lw2[2])
    R1, p1, F1 = _arc(*lw1)
    R2, p2, F2 = _arc(*lw2)
    _, p1h, H1 = _arc(*h1, rotation=False)
    _, p2h, H2 = _arc(*h2, rotation=False)
    RB = _rot_base(*_floats(attitude))
    bx, by, bz = (float(v) for v in geo.b0)
    m1, m2 = float(geo.m1), float(geo.m2)
    mass = float(geo.m0 + geo.m1 + geo.m2)

    # base frame: a1, a2 are the section CMs (Eq. 12), e the section 2 root
    e = (bx + p1[0], by + p1[1], bz + p1[2])
    R1p2, R1p2h = _mv(R1, p2), _mv(R1, p2h)
    tip = (e[0] + R1p2[0], e[1] + R1p2[1], e[2] + R1p2[2])
    a1 = (bx + p1h[0], by + p1h[1], bz + p1h[2])
    a2 = (e[0] + R1p2h[0], e[1] + R1p2h[1], e[2] + R1p2h[2])
    cm = ((m1 * a1[0] + m2 * a2[0]) / mass, (m1 * a1[1] + m2 * a2[1]) / mass,
          (m1 * a1[2] + m2 * a2[2]) / mass)
    r0 = _mv(RB, cm)
    pos = _mv(RB, (tip[0] - cm[0], tip[1] - cm[1], tip[2] - cm[2]))
    RB1 = _mm(RB, R1)
    R_end = _mm(RB1, R2)
    n0, n1, n2 = R_end[2], R_end[5], R_end[8]
    rho2 = n0 * n0 + n1 * n1
    rho = math.sqrt(rho2)
    Pa = np.array([pos[0], pos[1], pos[2], math.atan2(n1, n0), math.atan2(n2, rho)])
    J = None
    if jacobian:
        J = _jacobian(lw1, lw2, h1, h2, (F1, F2, H1, H2), R1, R2, p2, p2h, RB, RB1,
                      m1, m2, mass, (n0, n1, n2), rho2, rho, d)
    return Kinematics(Pa=Pa, r0=np.array([-r0[0], -r0[1], -r0[2]]),
                      R_base=np.array(RB).reshape(3, 3), R_end=np.array(R_end).reshape(3, 3),
                      J=J)


def _jacobian(lw1, lw2, h1, h2, fs, R1, R2, p2, p2h, RB, RB1, m1, m2, mass, n, rho2, rho, d):
    """dPa/dq (5, 6) for :func:`forward`, built column by column in (l, wx, wy) of each
    section and mapped to q with the section map at the end (everything before the
    angles is linear in these columns)."""
    F1, F2, H1, H2 = fs
    dp1, dp2 = _arc_dp(*lw1, F1), _arc_dp(*lw2, F2)
    dp1h, dp2h = _arc_dp(*h1, H1), _arc_dp(*h2, H2)
    dR1, dR2 = _arc_dR(lw1[1], lw1[2], F1), _arc_dR(lw2[1], lw2[2], F2)
    # u = tip - cm_arm (base frame) with cm_arm = c1 a1 + c2 a2, c_i = m_i / mass, moves by
    #   (1 - c2) dp1 - c1 dp1h / 2 + dR1 (p2 - c2 p2h)   for section 1,
    #   R1 (dp2 - c2 dp2h / 2)                           for section 2
    # (d/dlw of a half arc's p(lw / 2) is p'(lw / 2) / 2); n = R_B R1 R2 e_z
    c1, c2 = m1 / mass, m2 / mass
    k1, k2, k3 = 1 - c2, 0.5 * c1, 0.5 * c2
    v = (p2[0] - c2 * p2h[0], p2[1] - c2 * p2h[1], p2[2] - c2 * p2h[2])
    r2z = (R2[2], R2[5], R2[8])
    zero = (0.0, 0.0, 0.0)
    dpos, dn = [], []  # per (l, wx, wy) column: d(pos) and d(n), inertial frame
    for k in range(3):
        a, b = dp1[k], dp1h[k]
        du = (k1 * a[0] - k2 * b[0], k1 * a[1] - k2 * b[1], k1 * a[2] - k2 * b[2])
        if k == 0:  # dR/dl = 0
            dn.append(zero)
        else:
            dR = dR1[k - 1]
            w = _mv(dR, v)
            du = (du[0] + w[0], du[1] + w[1], du[2] + w[2])
            dn.append(_mv(RB, _mv(dR, r2z)))
        dpos.append(_mv(RB, du))
    for k in range(3):
        a, b = dp2[k], dp2h[k]
        dpos.append(_mv(RB1, (a[0] - k3 * b[0], a[1] - k3 * b[1], a[2] - k3 * b[2])))
        if k == 0:
            dn.append(zero)
        else:
            dR = dR2[k - 1]
            dn.append(_mv(RB1, (dR[2], dR[5], dR[8])))
    M = _section_map(d)
    n0, n1, n2 = n
    if rho > _VERTICAL_RHO:
        # the angle rows are linear in d(n) here, so they map to q like the position rows
        rows = [[c[i] for c in dpos] for i in range(3)]
        rows.append([(n0 * c[1] - n1 * c[0]) / rho2 for c in dn])
        rows.append([(rho * c[2] - n2 * ((n0 * c[0] + n1 * c[1]) / rho)) / (rho2 + n2 * n2)
                     for c in dn])
        return (np.array(rows).reshape(5, 2, 3) @ M).reshape(5, 6)
    # vertical n: alpha1 is undefined (its row is 0) and |d(nx, ny)| is not linear
    A = (np.array([[c[i] for c in dpos + dn] for i in range(3)]).reshape(3, 4, 3) @ M)
    A = A.reshape(3, 2, 6)
    dnq = A[:, 1]
    J = np.zeros((5, 6))
    J[:3] = A[:, 0]
    J[4] = (rho * dnq[2] - n2 * np.hypot(dnq[0], dnq[1])) / (rho2 + n2 * n2)
    return J


def _base_frame_cms(q, geo: ArmGeometry):
    """Section CMs a1, a2 (m, base frame, Eq. 12) for bellow lengths q (m)."""
    qf = _floats(q)
    d = float(geo.d)
    lw1, lw2 = _lw(*qf[0:3], d), _lw(*qf[3:6], d)
    R1, p1, _ = _arc(*lw1)
    _, p1h, _ = _arc(*(0.5 * v for v in lw1), rotation=False)
    _, p2h, _ = _arc(*(0.5 * v for v in lw2), rotation=False)
    b0 = np.asarray(geo.b0, dtype=float)
    return b0 + p1h, b0 + p1 + np.array(_mv(R1, p2h))


def system_cm(q: np.ndarray, attitude: np.ndarray, geo: ArmGeometry) -> np.ndarray:
    """Mass-weighted mean of base and section CMs in the inertial frame (m); 0 by Eq. 10."""
    kin = forward(q, attitude, geo)
    a1, a2 = _base_frame_cms(q, geo)
    RB = kin.R_base
    total = (geo.m0 * kin.r0 + geo.m1 * (kin.r0 + RB @ a1) + geo.m2 * (kin.r0 + RB @ a2))
    return total / (geo.m0 + geo.m1 + geo.m2)


def backbone(q: np.ndarray, attitude: np.ndarray, geo: ArmGeometry,
             points_per_section: int = 11, kin: Kinematics | None = None) -> np.ndarray:
    """Points along the arm centreline in the inertial frame, shape (2 n, 3) m.

    Section 1 from the arm root to its tip, then section 2 from its root (= section 1 tip,
    repeated) to the end effector. ``kin``: ``forward(q, attitude, geo)`` if already at hand
    (only its r0 and R_base are used), to save computing it again.
    """
    n = points_per_section
    qf = _floats(q)
    d = float(geo.d)
    (l1, wx1, wy1), (l2, wx2, wy2) = _lw(*qf[0:3], d), _lw(*qf[3:6], d)
    if kin is None:
        kin = forward(q, attitude, geo)
    RB = kin.R_base.ravel().tolist()
    R1, p1, _ = _arc(l1, wx1, wy1)
    r0 = kin.r0.tolist()
    bx, by, bz = (float(v) for v in geo.b0)
    o1 = _mv(RB, (bx, by, bz))                       # section roots, inertial frame
    o2 = _mv(RB, (bx + p1[0], by + p1[1], bz + p1[2]))
    # the point at arc fraction f is p(f lw) = (l wy g, -l wx g, l f f2(f th)) with
    # g = f^2 f1(f th). f1(x) = (sin(x/2) / (x/2))^2 / 2 avoids the cancellation of
    # (1 - cos x) / x^2, and the offset _TINY makes sin(x)/x = 1 at x = 0 (it vanishes in
    # x + _TINY for any x > 1e-284), so no Taylor branch is needed here
    f, ff_half, f_and_half = _fractions(n)
    x = np.array([[math.sqrt(wx1 * wx1 + wy1 * wy1)],
                  [math.sqrt(wx2 * wx2 + wy2 * wy2)]]) * f_and_half + _TINY
    sinc = np.sin(x) / x                 # (f th, f th / 2; section; point)
    # point = root + R (g a + h b) with a = l (wy, -wx, 0), b = (0, 0, l) in the section
    # frame: one (point, [g, h, 1]) @ ([R a, R b, root]) product per section, with R a,
    # R b and the roots in Python floats
    w = np.empty((2, n, 3))
    np.multiply(ff_half, sinc[1] * sinc[1], out=w[:, :, 0])
    np.multiply(f, sinc[0], out=w[:, :, 1])
    w[:, :, 2] = 1.0
    R2 = _mm(RB, R1)
    cols = np.array([[_mv(RB, (l1 * wy1, -l1 * wx1, 0.0)), (RB[2] * l1, RB[5] * l1, RB[8] * l1),
                      (r0[0] + o1[0], r0[1] + o1[1], r0[2] + o1[2])],
                     [_mv(R2, (l2 * wy2, -l2 * wx2, 0.0)), (R2[2] * l2, R2[5] * l2, R2[8] * l2),
                      (r0[0] + o2[0], r0[1] + o2[1], r0[2] + o2[2])]])
    return (w @ cols).reshape(2 * n, 3)
