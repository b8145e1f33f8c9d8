"""Tier 1: the plant's kinematics against analytic facts (paper Eqs. 2, 4-6, 10-15;
docs/design.md §7.1)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from components.cabin_robot.kinematics import (
    ArmGeometry,
    arc_pose,
    backbone,
    base_rotation,
    forward,
    section_configuration,
    system_cm,
)

GEO = ArmGeometry()
Q0 = np.array([0.200, 0.210, 0.190, 0.200, 0.210, 0.190])
ZERO_ATT = np.zeros(3)

# bellow lengths in the paper's working range (m) and base attitudes (rad)
q_valid = arrays(np.float64, 6, elements=st.floats(0.16, 0.24))
attitudes = arrays(np.float64, 3, elements=st.floats(-np.pi, np.pi))


# --- independent reference: the paper's printed formulas -----------------------------------
def eq4_rotation(phi: float, kappa: float, l: float) -> np.ndarray:
    """Eq. 4 exactly as printed (c = cos, s = sin)."""
    c, s = np.cos(phi), np.sin(phi)
    ck, sk = np.cos(kappa * l), np.sin(kappa * l)
    return np.array([
        [c * c * (ck - 1) + 1, s * c * (ck - 1), c * sk],
        [s * c * (ck - 1), c * c * (1 - ck) + ck, s * sk],
        [-c * sk, -s * sk, ck],
    ])


def eq5_translation(phi: float, kappa: float, l: float) -> np.ndarray:
    """Eq. 5 (and Eq. 12 with l -> l/2)."""
    return np.array([np.cos(phi) * (1 - np.cos(kappa * l)) / kappa,
                     np.sin(phi) * (1 - np.cos(kappa * l)) / kappa,
                     np.sin(kappa * l) / kappa])


def rx(a):
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def ry(b):
    return np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])


def rz(t):
    return np.array([[np.cos(t), -np.sin(t), 0], [np.sin(t), np.cos(t), 0], [0, 0, 1]])


def lw_of(q3: np.ndarray) -> np.ndarray:
    return GEO.section_map() @ q3


# --- FK at the paper's q(0) ----------------------------------------------------------------
def test_fk_at_q0_matches_design():
    """docs/design.md §7.1: FK(q(0)) ~ (85.98, 0, 436.44) mm, alpha = (0, 1.1089) rad (quoted to
    0.01 mm / 1e-4 rad, so the tolerances are half a unit of the last printed digit)."""
    pa = forward(Q0, ZERO_ATT, GEO).Pa
    np.testing.assert_allclose(pa[:3] * 1e3, [85.98, 0.0, 436.44], atol=0.005)
    np.testing.assert_allclose(pa[3:], [0.0, 1.1089], atol=0.5e-4)


def test_fk_at_q0_close_to_path_start():
    """docs/design.md §7.1: b0 = 0.1 m puts FK(q(0)) within 1.6 mm of the circle's start Pd(0)."""
    pa = forward(Q0, ZERO_ATT, GEO).Pa
    assert np.linalg.norm(pa[:3] - [0.0875, 0.0, 0.4362]) < 1.6e-3


# --- CM conservation (Eqs. 10-13) ------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(q=q_valid, att=attitudes)
def test_system_cm_stays_at_origin(q, att):
    assert np.linalg.norm(system_cm(q, att, GEO)) < 1e-12


@settings(max_examples=60, deadline=None)
@given(q=q_valid, att=attitudes)
def test_cm_and_tip_from_paper_equations(q, att):
    """Eqs. 10-14 rebuilt from the printed Eqs. 4, 5, 6, 12: r0 makes the mass-weighted CM
    zero, and the tip is r0 + R_B (b0 + O_1 + R_1 O_2)."""
    cfg = [section_configuration(q[0:3], GEO.d), section_configuration(q[3:6], GEO.d)]
    assume(min(c[1] for c in cfg) > 0.05)  # the printed forms divide by kappa
    (p1, k1, l1), (p2, k2, l2) = cfg
    R1, R2 = eq4_rotation(p1, k1, l1), eq4_rotation(p2, k2, l2)
    O1, O2 = eq5_translation(p1, k1, l1), eq5_translation(p2, k2, l2)
    O1m, O2m = eq5_translation(p1, k1, l1 / 2), eq5_translation(p2, k2, l2 / 2)
    RB = rx(att[0]) @ ry(att[1]) @ rz(att[2])
    b0 = np.array(GEO.b0)
    kin = forward(q, att, GEO)
    r0 = kin.r0
    r1 = r0 + RB @ b0 + RB @ O1m                           # Eq. 10
    r2 = r0 + RB @ b0 + RB @ O1 + RB @ R1 @ O2m
    cm = (GEO.m0 * r0 + GEO.m1 * r1 + GEO.m2 * r2) / (GEO.m0 + GEO.m1 + GEO.m2)  # Eq. 11
    assert np.linalg.norm(cm) < 1e-12
    np.testing.assert_allclose(kin.Pa[:3], r0 + RB @ (b0 + O1 + R1 @ O2), atol=1e-12)  # Eq. 14
    n = RB @ R1 @ R2 @ [0, 0, 1]                                                        # Eq. 15
    np.testing.assert_allclose(kin.R_end[:, 2], n, atol=1e-12)
    np.testing.assert_allclose(kin.Pa[4], np.arctan2(n[2], np.hypot(n[0], n[1])), atol=1e-12)
    assume(np.hypot(n[0], n[1]) > 1e-6)
    assert abs(np.angle(np.exp(1j * (kin.Pa[3] - np.arctan2(n[1], n[0]))))) < 1e-9  # Eq. 1


# --- the analytic Jacobian against central finite differences --------------------------------
FD_STEP = 1e-6  # m
# Central differences err by h^2 |f'''| / 6 + eps |f| / h. The arm's scale is d = 0.05 m, so
# |f'''| ~ 1/d^3 ~ 1e4 (more for alpha1 near a vertical n, by 1/rho^3 with rho >= 0.2 here):
# truncation ~ 1e-12 * 1e4 * 125 / 6 ~ 2e-7 at worst, rounding ~ 2e-16 * 1 / 1e-6 ~ 2e-10,
# against Jacobian entries of order 1-30. A relative tolerance of 1e-5 of the row's largest
# entry leaves a wide margin and still catches any wrong term (those are O(1) relative).
FD_RTOL = 1e-5


def fd_jacobian(q, att, step=FD_STEP):
    J = np.zeros((5, 6))
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = step
        plus, minus = forward(q + dq, att, GEO).Pa, forward(q - dq, att, GEO).Pa
        diff = plus - minus
        diff[3:] = np.angle(np.exp(1j * diff[3:]))  # alpha1 may wrap at +-pi
        J[:, j] = diff / (2 * step)
    return J


@settings(max_examples=60, deadline=None)
@given(q=q_valid, att=attitudes)
def test_jacobian_matches_finite_differences(q, att):
    kin = forward(q, att, GEO, jacobian=True)
    rho = np.hypot(kin.R_end[0, 2], kin.R_end[1, 2])
    assume(rho > 0.2)  # away from the vertical-n singularity of alpha1
    J_fd = fd_jacobian(q, att)
    scale = np.abs(J_fd).max(axis=1, keepdims=True)
    assert np.all(np.abs(kin.J - J_fd) <= FD_RTOL * scale), np.abs(kin.J - J_fd) / scale


def test_jacobian_at_q0_matches_finite_differences():
    kin = forward(Q0, ZERO_ATT, GEO, jacobian=True)
    J_fd = fd_jacobian(Q0, ZERO_ATT)
    np.testing.assert_allclose(kin.J, J_fd, atol=FD_RTOL * np.abs(J_fd).max())


# --- the straight arm (kappa = 0, where Eqs. 4-5 divide by zero) -----------------------------
# Eq. 2's q1^2 + q2^2 + q3^2 - q1 q2 - q2 q3 - q1 q3 would cancel (rounding ~ eps q^2, i.e.
# kappa ~ 2e-7 1/m for equal bellows); the equivalent 0.5 ((q1-q2)^2 + (q2-q3)^2 + (q3-q1)^2)
# used by section_configuration is exactly 0.


@pytest.mark.parametrize("length", [0.16, 0.24])
def test_straight_arm_kappa_exactly_zero(length):
    _, kappa, _ = section_configuration(np.full(3, length), GEO.d)
    assert kappa == 0.0


@pytest.mark.parametrize("length", [0.16, 0.2, 0.24])
def test_straight_arm(length):
    q = np.full(6, length)
    for sec in (q[0:3], q[3:6]):
        phi, kappa, l = section_configuration(sec, GEO.d)
        # the FK never uses this kappa (it works on the linear (l, wx, wy))
        assert kappa == 0.0 and np.isfinite(phi)
        assert l == pytest.approx(length)
    att = np.array([0.3, -0.2, 0.7])
    kin = forward(q, att, GEO, jacobian=True)
    for arr in (kin.Pa, kin.r0, kin.R_end, kin.J):
        assert np.all(np.isfinite(arr))
    # tip straight up (base frame) at b0 + (l1 + l2) e_z from the base CM
    RB = base_rotation(att)
    tip_base = RB.T @ (kin.Pa[:3] - kin.r0)
    np.testing.assert_allclose(tip_base, np.array(GEO.b0) + [0, 0, 2 * length], atol=1e-15)
    np.testing.assert_allclose(kin.R_end, RB, atol=1e-15)
    kin0 = forward(q, ZERO_ATT, GEO, jacobian=True)
    assert kin0.Pa[4] == pytest.approx(np.pi / 2)
    assert np.all(np.isfinite(backbone(q, att, GEO)))


def test_straight_arm_position_jacobian_matches_fd():
    """Position rows are smooth through kappa = 0 (the angle rows are not: alpha1 is
    undefined for a vertical n), so FD must agree there."""
    q = np.full(6, 0.2)
    kin = forward(q, ZERO_ATT, GEO, jacobian=True)
    J_fd = fd_jacobian(q, ZERO_ATT)
    np.testing.assert_allclose(kin.J[:3], J_fd[:3], atol=1e-6)


def test_nearly_straight_arm_is_continuous():
    """No jump between the Taylor branch and the closed form of f1, f2."""
    base = np.full(6, 0.2)
    pa0 = forward(base, ZERO_ATT, GEO).Pa
    for eps in (1e-12, 1e-9, 1e-7, 1e-5):
        q = base + eps * np.array([1.0, 0, -1, 0.5, -1, 0.5])
        pa = forward(q, ZERO_ATT, GEO).Pa
        assert np.linalg.norm(pa[:3] - pa0[:3]) < 1e-2 * 1e3 * eps + 1e-15


# --- Eqs. 4 and 5 against arc_pose -----------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(q3=arrays(np.float64, 3, elements=st.floats(0.16, 0.24)))
def test_arc_pose_equals_eq4_and_eq5(q3):
    phi, kappa, l = section_configuration(q3, GEO.d)
    assume(kappa > 1e-3)
    R, p = arc_pose(*lw_of(q3))
    np.testing.assert_allclose(R, eq4_rotation(phi, kappa, l), atol=1e-12)
    np.testing.assert_allclose(p, eq5_translation(phi, kappa, l), atol=1e-12)


def test_arc_pose_derivative_matches_fd():
    lw = lw_of(np.array([0.2, 0.23, 0.17]))
    R, p, dR, dp = arc_pose(*lw, with_derivative=True)
    for k in range(3):
        step = np.zeros(3)
        step[k] = 1e-7
        Rp, pp = arc_pose(*(lw + step))
        Rm, pm = arc_pose(*(lw - step))
        np.testing.assert_allclose(dR[k], (Rp - Rm) / 2e-7, atol=1e-6)
        np.testing.assert_allclose(dp[k], (pp - pm) / 2e-7, atol=1e-7)


# --- Eq. 2 consistency -----------------------------------------------------------------------
@settings(max_examples=100, deadline=None)
@given(q3=arrays(np.float64, 3, elements=st.floats(0.16, 0.24)))
def test_section_configuration_consistent_with_rotation_vector(q3):
    """kappa l = |w| (the bending angle), w = kappa l (-sin phi, cos phi), l = mean(q)."""
    phi, kappa, l = section_configuration(q3, GEO.d)
    lw = lw_of(q3)
    assert l == pytest.approx(lw[0], rel=1e-14) and l == pytest.approx(q3.mean(), rel=1e-14)
    assert kappa * l == pytest.approx(np.hypot(lw[1], lw[2]), rel=1e-9,
                                      abs=1e-15)
    np.testing.assert_allclose(kappa * l * np.array([-np.sin(phi), np.cos(phi)]), lw[1:],
                               atol=1e-15)
    # Eq. 2's kappa, with its radicand in the equivalent non-cancelling form
    q1, q2, q3_ = q3
    radicand = 0.5 * ((q1 - q2) ** 2 + (q2 - q3_) ** 2 + (q3_ - q1) ** 2)
    kappa_eq2 = 2 * np.sqrt(radicand) / (GEO.d * (q1 + q2 + q3_))
    assert kappa == pytest.approx(kappa_eq2, rel=1e-12, abs=1e-15)


def test_phi_argument_order():
    """docs/design.md §7.1: with atan2(sqrt3 (q2+q3-2q1), 3 (q2-q3)), q(0) gives phi = 0
    (bend toward +x) and hence alpha1 = 0; the printed order would give pi/2."""
    phi, kappa, _ = section_configuration(Q0[0:3], GEO.d)
    assert phi == pytest.approx(0.0, abs=1e-15) and kappa > 0
    # q2 = q3 < q1: atan2(negative, 0) = -pi/2
    phi, _, _ = section_configuration(np.array([0.22, 0.2, 0.2]), GEO.d)
    assert phi == pytest.approx(-np.pi / 2)


# --- Eq. 6 -----------------------------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(att=attitudes)
def test_base_rotation_orthonormal(att):
    R = base_rotation(att)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(R, rx(att[0]) @ ry(att[1]) @ rz(att[2]), atol=1e-15)


def test_base_rotation_axes():
    a = 0.4
    np.testing.assert_allclose(base_rotation([a, 0, 0]) @ [1, 0, 0], [1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(base_rotation([0, a, 0]) @ [0, 1, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(base_rotation([0, 0, a]) @ [0, 0, 1], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(base_rotation([0, 0, a]) @ [1, 0, 0],
                               [np.cos(a), np.sin(a), 0], atol=1e-15)
    np.testing.assert_allclose(base_rotation(ZERO_ATT), np.eye(3))


def test_attitude_rotates_the_whole_pose():
    """Rotating the base rotates Pa's position and n about the system CM (the origin)."""
    att = np.array([0.0, 0.0, 0.5])
    k0, k1 = forward(Q0, ZERO_ATT, GEO), forward(Q0, att, GEO)
    np.testing.assert_allclose(k1.Pa[:3], rz(0.5) @ k0.Pa[:3], atol=1e-15)
    assert k1.Pa[3] == pytest.approx(k0.Pa[3] + 0.5)
    assert k1.Pa[4] == pytest.approx(k0.Pa[4])
