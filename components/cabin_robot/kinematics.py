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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SQRT3 = np.sqrt(3.0)
_SMALL_S = 1e-4  # below this theta^2 the Taylor series of f1, f2 is exact to ~1e-20
_VERTICAL_RHO = 1e-9  # |(nx, ny)| below which n counts as vertical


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


def section_configuration(q_section: np.ndarray, d: float) -> tuple[float, float, float]:
    """(phi rad, kappa 1/m, l m) of one section from its 3 bellow lengths (m), Eq. 2.

    Uses the Webster & Jones argument order (the printed Eq. 2 swaps them).
    """
    q1, q2, q3 = (float(v) for v in q_section)
    phi = float(np.arctan2(SQRT3 * (q2 + q3 - 2 * q1), 3 * (q2 - q3)))
    sq = q1 * q1 + q2 * q2 + q3 * q3 - q1 * q2 - q2 * q3 - q1 * q3
    kappa = 2 * np.sqrt(max(sq, 0.0)) / (d * (q1 + q2 + q3))
    return phi, float(kappa), (q1 + q2 + q3) / 3


def base_rotation(attitude: np.ndarray) -> np.ndarray:
    """R_B = Rx(alpha) Ry(beta) Rz(theta) (Eq. 6); attitude = (alpha, beta, theta) rad."""
    a, b, t = attitude
    ca, sa, cb, sb, ct, st = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(t), np.sin(t)
    rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rz = np.array([[ct, -st, 0], [st, ct, 0], [0, 0, 1]])
    return rx @ ry @ rz


def _f12(s: np.ndarray):
    """f1, f2 and their derivatives d/ds, elementwise, finite at s = 0."""
    s = np.asarray(s, dtype=float)
    small = s < _SMALL_S
    th = np.sqrt(np.where(small, 1.0, s))
    c, sn = np.cos(th), np.sin(th)
    s_safe = np.where(small, 1.0, s)
    f2 = np.where(small, 1 - s / 6 + s * s / 120, sn / th)
    f1 = np.where(small, 0.5 - s / 24 + s * s / 720, (1 - c) / s_safe)
    df2 = np.where(small, -1 / 6 + s / 60 - s * s / 2520, (c - f2) / (2 * s_safe))
    df1 = np.where(small, -1 / 24 + s / 360 - s * s / 13440, (f2 / 2 - f1) / s_safe)
    return f1, f2, df1, df2


def _skew(w: np.ndarray) -> np.ndarray:
    """[w]x for w of shape (..., 3)."""
    z = np.zeros(w.shape[:-1])
    wx, wy, wz = w[..., 0], w[..., 1], w[..., 2]
    return np.stack([
        np.stack([z, -wz, wy], -1),
        np.stack([wz, z, -wx], -1),
        np.stack([-wy, wx, z], -1),
    ], -2)


_E = _skew(np.eye(3))  # _E[k] = [e_k]x


def arc_poses(lw: np.ndarray, with_derivative: bool = False):
    """Pose (R, p) of constant-curvature arcs given (l, wx, wy) rows of shape (..., 3).

    Returns R (..., 3, 3), p (..., 3) and, if asked, dR (..., 3, 3, 3) and dp (..., 3, 3),
    the derivatives with respect to (l, wx, wy) on axis -3 resp. -2.
    """
    l, wx, wy = lw[..., 0], lw[..., 1], lw[..., 2]
    w = np.stack([wx, wy, np.zeros_like(wx)], -1)
    s = wx * wx + wy * wy
    f1, f2, df1, df2 = _f12(s)
    W = _skew(w)
    W2 = W @ W
    R = np.eye(3) + f2[..., None, None] * W + f1[..., None, None] * W2
    p = l[..., None] * np.stack([wy * f1, -wx * f1, f2], -1)
    if not with_derivative:
        return R, p
    dR = np.zeros(lw.shape[:-1] + (3, 3, 3))
    dp = np.zeros(lw.shape[:-1] + (3, 3))
    dp[..., 0, :] = np.stack([wy * f1, -wx * f1, f2], -1)
    common = df2[..., None, None] * W + df1[..., None, None] * W2
    for k, wk in ((0, wx), (1, wy)):
        Ek = _E[k]
        dR[..., k + 1, :, :] = (f2[..., None, None] * Ek + f1[..., None, None] * (Ek @ W + W @ Ek)
                                + 2 * wk[..., None, None] * common)
    two_wx, two_wy = 2 * wx, 2 * wy
    dp[..., 1, :] = l[..., None] * np.stack(
        [wy * df1 * two_wx, -f1 - wx * df1 * two_wx, df2 * two_wx], -1)
    dp[..., 2, :] = l[..., None] * np.stack(
        [f1 + wy * df1 * two_wy, -wx * df1 * two_wy, df2 * two_wy], -1)
    return R, p, dR, dp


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
    M = geo.section_map()
    lw = np.stack([M @ q[0:3], M @ q[3:6]])            # (2 sections, 3)
    lw_all = np.concatenate([lw, 0.5 * lw])            # tips, then half arcs (CMs)
    out = arc_poses(lw_all, with_derivative=jacobian)
    R, p = out[0], out[1]
    R1, R2 = R[0], R[1]
    p1, p2, p1h, p2h = p[0], p[1], p[2], p[3]
    b0 = np.asarray(geo.b0, dtype=float)
    mass = geo.m0 + geo.m1 + geo.m2
    RB = base_rotation(attitude)

    tip = b0 + p1 + R1 @ p2                      # base frame
    a1 = b0 + p1h
    a2 = b0 + p1 + R1 @ p2h
    cm_arm = (geo.m1 * a1 + geo.m2 * a2) / mass
    r0 = -RB @ cm_arm
    pos = RB @ (tip - cm_arm)
    R_end = RB @ R1 @ R2
    n = R_end[:, 2]
    rho2 = n[0] ** 2 + n[1] ** 2
    rho = np.sqrt(rho2)
    Pa = np.array([pos[0], pos[1], pos[2], np.arctan2(n[1], n[0]), np.arctan2(n[2], rho)])
    J = None
    if jacobian:
        dR, dp = out[2], out[3]
        # chain (l, wx, wy) -> q: tips scale 1, half arcs scale 0.5
        dRq = np.einsum("spij,pk->skij", dR, M)   # (4, 3 q, 3, 3)
        dpq = np.einsum("spi,pk->ski", dp, M)     # (4, 3 q, 3)
        dRq[2:] *= 0.5
        dpq[2:] *= 0.5
        dtip = np.concatenate([dpq[0] + dRq[0] @ p2, (R1 @ dpq[1].T).T])      # (6, 3)
        da1 = np.concatenate([dpq[2], np.zeros((3, 3))])
        da2 = np.concatenate([dpq[0] + dRq[0] @ p2h, (R1 @ dpq[3].T).T])
        dpos = (dtip - (geo.m1 * da1 + geo.m2 * da2) / mass) @ RB.T             # (6, 3)
        dn = np.concatenate([(RB @ dRq[0] @ R2)[:, :, 2], (RB @ R1 @ dRq[1])[:, :, 2]])
        # azimuths of n; alpha1 is undefined for a vertical n, so its row is then 0
        if rho > _VERTICAL_RHO:
            da_1 = (n[0] * dn[:, 1] - n[1] * dn[:, 0]) / rho2
            drho = (n[0] * dn[:, 0] + n[1] * dn[:, 1]) / rho
        else:
            da_1 = np.zeros(6)
            drho = np.hypot(dn[:, 0], dn[:, 1])
        da_2 = (rho * dn[:, 2] - n[2] * drho) / (rho2 + n[2] ** 2)
        J = np.vstack([dpos.T, da_1, da_2])
    return Kinematics(Pa=Pa, r0=r0, R_base=RB, R_end=R_end, J=J)


def system_cm(q: np.ndarray, attitude: np.ndarray, geo: ArmGeometry) -> np.ndarray:
    """Mass-weighted mean of base and section CMs in the inertial frame (m); 0 by Eq. 10."""
    M = geo.section_map()
    lw = np.stack([M @ q[0:3], M @ q[3:6]])
    R, p = arc_poses(np.concatenate([lw, 0.5 * lw]))
    kin = forward(q, attitude, geo)
    b0 = np.asarray(geo.b0, dtype=float)
    a1 = b0 + p[2]
    a2 = b0 + p[0] + R[0] @ p[3]
    RB = kin.R_base
    total = (geo.m0 * kin.r0 + geo.m1 * (kin.r0 + RB @ a1) + geo.m2 * (kin.r0 + RB @ a2))
    return total / (geo.m0 + geo.m1 + geo.m2)


def backbone(q: np.ndarray, attitude: np.ndarray, geo: ArmGeometry,
             points_per_section: int = 11) -> np.ndarray:
    """Points along the arm centreline in the inertial frame, shape (2 n, 3) m.

    Section 1 from the arm root to its tip, then section 2 from its root (= section 1 tip,
    repeated) to the end effector.
    """
    M = geo.section_map()
    f = np.linspace(0.0, 1.0, points_per_section)
    lw1, lw2 = M @ q[0:3], M @ q[3:6]
    R, p = arc_poses(np.concatenate([f[:, None] * lw1, f[:, None] * lw2]))
    n = points_per_section
    R1, p1 = R[n - 1], p[n - 1]
    b0 = np.asarray(geo.b0, dtype=float)
    pts = np.concatenate([b0 + p[:n], b0 + p1 + p[n:] @ R1.T])
    kin = forward(q, attitude, geo)
    return kin.r0 + pts @ kin.R_base.T
