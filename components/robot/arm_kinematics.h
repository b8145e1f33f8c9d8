/* Constant-curvature kinematics of the floating base + 2-section, 6-bellow arm: the C twin
 * of the arm kinematics in Python (kinematics.py) (same formulas, same order of operations; see that file and README.md
 * for the maths). Lengths m, angles rad, masses kg. Header-only, no FMI, no allocation:
 * included by CabinRobot.c and PneumaticCabinRobot.c. 3x3 matrices are row-major [9]. */
#ifndef ZNN_ARM_KINEMATICS_H
#define ZNN_ARM_KINEMATICS_H

#include <math.h>

#define ARM_SQRT3 1.7320508075688772  /* sqrt(3), correctly rounded */
#define ARM_SMALL_S 1e-4              /* theta^2 below which f1, f2 use their Taylor series */
#define ARM_VERTICAL_RHO 1e-9         /* |(nx, ny)| below which n counts as vertical */
#define ARM_TINY 1e-300               /* rad: keeps sin(x)/x finite at x = 0 */
#define ARM_BACKBONE_POINTS 11        /* per section, both ends included */

typedef struct {
    double d;           /* m, bellow distance */
    double m1, m2;      /* kg, section masses */
    double mass;        /* kg, m0 + m1 + m2 */
    double b0[3];       /* m, base CM to arm root (base frame) */
} ArmGeometry;

typedef struct {
    double Pa[5];       /* x, y, z (m), alpha1, alpha2 (rad) */
    double r0[3];       /* m, base CM (inertial frame) */
    double RB[9];       /* base attitude */
    double R_end[9];    /* end-effector frame */
    double J[30];       /* dPa/dq row-major 5x6 (m/m, rad/m); only with jacobian */
} ArmKinematics;

static inline void arm_mv(const double A[9], const double v[3], double out[3]) {
    double x = v[0], y = v[1], z = v[2];
    out[0] = A[0] * x + A[1] * y + A[2] * z;
    out[1] = A[3] * x + A[4] * y + A[5] * z;
    out[2] = A[6] * x + A[7] * y + A[8] * z;
}

static inline void arm_mm(const double A[9], const double B[9], double out[9]) {
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++)
            out[3 * r + c] = A[3 * r] * B[c] + A[3 * r + 1] * B[3 + c] + A[3 * r + 2] * B[6 + c];
}

/* (l m, wx rad, wy rad) of one section from its bellow lengths q[0..2] (m). */
static inline void arm_lw(const double *q, double d, double lw[3]) {
    lw[0] = (q[0] + q[1] + q[2]) / 3;
    lw[1] = (2 * q[0] - q[1] - q[2]) / (3 * d);
    lw[2] = (q[1] - q[2]) / (ARM_SQRT3 * d);
}

/* f1, f2 of s = theta^2 and their derivatives d/ds. */
static inline void arm_f12(double s, double f[4]) {
    if (s < ARM_SMALL_S) {
        f[0] = 0.5 - s / 24 + s * s / 720;
        f[1] = 1 - s / 6 + s * s / 120;
        f[2] = -1.0 / 24 + s / 360 - s * s / 13440;
        f[3] = -1.0 / 6 + s / 60 - s * s / 2520;
        return;
    }
    double th = sqrt(s), c = cos(th);
    double f2 = sin(th) / th, f1 = (1 - c) / s;
    f[0] = f1;
    f[1] = f2;
    f[2] = (f2 / 2 - f1) / s;
    f[3] = (c - f2) / (2 * s);
}

/* One arc: p, f = (f1, f2, df1, df2) and, if R is not NULL, its rotation. */
static inline void arm_arc(const double lw[3], double *R, double p[3], double f[4]) {
    double l = lw[0], wx = lw[1], wy = lw[2];
    double s = wx * wx + wy * wy;
    arm_f12(s, f);
    double f1 = f[0], f2 = f[1];
    p[0] = l * wy * f1;
    p[1] = -l * wx * f1;
    p[2] = l * f2;
    if (!R) return;
    double a = f1 * wx * wy, b = f2 * wx, c = f2 * wy;
    R[0] = 1 - f1 * wy * wy; R[1] = a; R[2] = c;
    R[3] = a; R[4] = 1 - f1 * wx * wx; R[5] = -b;
    R[6] = -c; R[7] = b; R[8] = 1 - f1 * s;
}

/* dp/dl, dp/dwx, dp/dwy of one arc. */
static inline void arm_arc_dp(const double lw[3], const double f[4], double dp[3][3]) {
    double l = lw[0], wx = lw[1], wy = lw[2], f1 = f[0], f2 = f[1];
    double gx1 = 2 * wx * f[2], gy1 = 2 * wy * f[2], gx2 = 2 * wx * f[3], gy2 = 2 * wy * f[3];
    dp[0][0] = wy * f1; dp[0][1] = -wx * f1; dp[0][2] = f2;
    dp[1][0] = l * wy * gx1; dp[1][1] = l * (-f1 - wx * gx1); dp[1][2] = l * gx2;
    dp[2][0] = l * (f1 + wy * gy1); dp[2][1] = -l * wx * gy1; dp[2][2] = l * gy2;
}

/* dR/dwx, dR/dwy of one arc (dR/dl = 0). */
static inline void arm_arc_dR(const double lw[3], const double f[4], double dR[2][9]) {
    double wx = lw[1], wy = lw[2], f1 = f[0], f2 = f[1];
    double s = wx * wx + wy * wy;
    double gx1 = 2 * wx * f[2], gy1 = 2 * wy * f[2], gx2 = 2 * wx * f[3], gy2 = 2 * wy * f[3];
    double x01 = f1 * wy + gx1 * wx * wy, y01 = f1 * wx + gy1 * wx * wy;
    double *X = dR[0], *Y = dR[1];
    X[0] = -gx1 * wy * wy; X[1] = x01; X[2] = gx2 * wy;
    X[3] = x01; X[4] = -2 * f1 * wx - gx1 * wx * wx; X[5] = -f2 - gx2 * wx;
    X[6] = -gx2 * wy; X[7] = f2 + gx2 * wx; X[8] = -(gx1 * s + 2 * f1 * wx);
    Y[0] = -2 * f1 * wy - gy1 * wy * wy; Y[1] = y01; Y[2] = f2 + gy2 * wy;
    Y[3] = y01; Y[4] = -gy1 * wx * wx; Y[5] = -gy2 * wx;
    Y[6] = -f2 - gy2 * wy; Y[7] = gy2 * wx; Y[8] = -(gy1 * s + 2 * f1 * wy);
}

/* R_B = Rx(a) Ry(b) Rz(t), Eq. 6. */
static inline void arm_rot_base(const double att[3], double R[9]) {
    double ca = cos(att[0]), sa = sin(att[0]), cb = cos(att[1]), sb = sin(att[1]);
    double ct = cos(att[2]), st = sin(att[2]);
    double sasb = sa * sb, casb = -ca * sb;
    R[0] = cb * ct; R[1] = -cb * st; R[2] = sb;
    R[3] = sasb * ct + ca * st; R[4] = sasb * -st + ca * ct; R[5] = -sa * cb;
    R[6] = casb * ct + sa * st; R[7] = casb * -st + sa * ct; R[8] = ca * cb;
}

/* (phi rad, kappa 1/m, l m) of one section, Eq. 2 (Webster & Jones argument order). */
static inline void arm_section_configuration(const double *q, double d, double *phi,
                                             double *kappa, double *l) {
    double q1 = q[0], q2 = q[1], q3 = q[2];
    *phi = atan2(ARM_SQRT3 * (q2 + q3 - 2 * q1), 3 * (q2 - q3));
    double a = q1 - q2, b = q2 - q3, c = q3 - q1;
    double sq = 0.5 * (a * a + b * b + c * c);
    *kappa = 2 * sqrt(sq) / (d * (q1 + q2 + q3));
    *l = (q1 + q2 + q3) / 3;
}

/* The section map M (l, wx, wy) = M q, row-major. */
static inline void arm_section_map(double d, double M[9]) {
    M[0] = 1.0 / 3; M[1] = 1.0 / 3; M[2] = 1.0 / 3;
    M[3] = 2 / (3 * d); M[4] = -1 / (3 * d); M[5] = -1 / (3 * d);
    M[6] = 0.0; M[7] = 1 / (ARM_SQRT3 * d); M[8] = -1 / (ARM_SQRT3 * d);
}

/* dPa/dq from the (l, wx, wy) columns of the position (dpos) and of n (dn). */
static void arm_jacobian_rows(const double dpos[6][3], const double dn[6][3], const double n[3],
                              double rho2, double rho, double d, double J[30]) {
    double M[9];
    arm_section_map(d, M);
    double n0 = n[0], n1 = n[1], n2 = n[2];
    double den = rho2 + n2 * n2;
    double rows[5][6];
    int vertical = !(rho > ARM_VERTICAL_RHO);
    for (int c = 0; c < 6; c++) {
        for (int i = 0; i < 3; i++) rows[i][c] = dpos[c][i];
        if (!vertical) {
            rows[3][c] = (n0 * dn[c][1] - n1 * dn[c][0]) / rho2;
            rows[4][c] = (rho * dn[c][2] - n2 * ((n0 * dn[c][0] + n1 * dn[c][1]) / rho)) / den;
        }
    }
    int last = vertical ? 3 : 5;
    for (int r = 0; r < last; r++)
        for (int sec = 0; sec < 2; sec++)
            for (int j = 0; j < 3; j++) {
                const double *a = rows[r] + 3 * sec;
                J[6 * r + 3 * sec + j] = a[0] * M[j] + a[1] * M[3 + j] + a[2] * M[6 + j];
            }
    if (!vertical) return;
    /* vertical n: alpha1 is undefined (its row is 0) and |d(nx, ny)| is not linear */
    double dnq[3][6];
    for (int i = 0; i < 3; i++)
        for (int sec = 0; sec < 2; sec++)
            for (int j = 0; j < 3; j++) {
                const double *a = dn[3 * sec], *b = dn[3 * sec + 1], *c = dn[3 * sec + 2];
                dnq[i][3 * sec + j] = a[i] * M[j] + b[i] * M[3 + j] + c[i] * M[6 + j];
            }
    for (int c = 0; c < 6; c++) {
        J[18 + c] = 0.0;
        J[24 + c] = (rho * dnq[2][c] - n2 * hypot(dnq[0][c], dnq[1][c])) / den;
    }
}

/* FK (Eqs. 1, 6-15) and, if jacobian, J = dPa/dq, for bellow lengths q[6] (m) and base
 * attitude att[3] (rad). */
static void arm_forward(const ArmGeometry *g, const double q[6], const double att[3],
                        int jacobian, ArmKinematics *k) {
    double lw1[3], lw2[3], h1[3], h2[3];
    arm_lw(q, g->d, lw1);
    arm_lw(q + 3, g->d, lw2);
    for (int i = 0; i < 3; i++) {  /* half arcs: the section CMs */
        h1[i] = 0.5 * lw1[i];
        h2[i] = 0.5 * lw2[i];
    }
    double R1[9], R2[9], p1[3], p2[3], p1h[3], p2h[3], F1[4], F2[4], H1[4], H2[4];
    arm_arc(lw1, R1, p1, F1);
    arm_arc(lw2, R2, p2, F2);
    arm_arc(h1, NULL, p1h, H1);
    arm_arc(h2, NULL, p2h, H2);
    double *RB = k->RB;
    arm_rot_base(att, RB);
    const double *b = g->b0;
    double m1 = g->m1, m2 = g->m2, mass = g->mass;

    /* base frame: a1, a2 are the section CMs (Eq. 12), e the section 2 root */
    double e[3], R1p2[3], R1p2h[3], tip[3], a1[3], a2[3], cm[3], u[3], r0[3], pos[3];
    arm_mv(R1, p2, R1p2);
    arm_mv(R1, p2h, R1p2h);
    for (int i = 0; i < 3; i++) {
        e[i] = b[i] + p1[i];
        tip[i] = e[i] + R1p2[i];
        a1[i] = b[i] + p1h[i];
        a2[i] = e[i] + R1p2h[i];
        cm[i] = (m1 * a1[i] + m2 * a2[i]) / mass;
        u[i] = tip[i] - cm[i];
    }
    arm_mv(RB, cm, r0);
    arm_mv(RB, u, pos);
    double RB1[9];
    arm_mm(RB, R1, RB1);
    arm_mm(RB1, R2, k->R_end);
    double n[3] = {k->R_end[2], k->R_end[5], k->R_end[8]};
    double rho2 = n[0] * n[0] + n[1] * n[1];
    double rho = sqrt(rho2);
    k->Pa[0] = pos[0];
    k->Pa[1] = pos[1];
    k->Pa[2] = pos[2];
    k->Pa[3] = atan2(n[1], n[0]);
    k->Pa[4] = atan2(n[2], rho);
    for (int i = 0; i < 3; i++) k->r0[i] = -r0[i];
    if (!jacobian) return;

    /* u = tip - cm_arm moves by (1 - c2) dp1 - c1 dp1h / 2 + dR1 (p2 - c2 p2h) for section 1
     * and R1 (dp2 - c2 dp2h / 2) for section 2; n = R_B R1 R2 e_z */
    double dp1[3][3], dp2[3][3], dp1h[3][3], dp2h[3][3], dR1[2][9], dR2[2][9];
    arm_arc_dp(lw1, F1, dp1);
    arm_arc_dp(lw2, F2, dp2);
    arm_arc_dp(h1, H1, dp1h);
    arm_arc_dp(h2, H2, dp2h);
    arm_arc_dR(lw1, F1, dR1);
    arm_arc_dR(lw2, F2, dR2);
    double c1 = m1 / mass, c2 = m2 / mass;
    double k1 = 1 - c2, k2 = 0.5 * c1, k3 = 0.5 * c2;
    double v[3], r2z[3] = {R2[2], R2[5], R2[8]};
    for (int i = 0; i < 3; i++) v[i] = p2[i] - c2 * p2h[i];
    double dpos[6][3], dn[6][3], du[3], w[3], t[3];
    for (int c = 0; c < 3; c++) {
        for (int i = 0; i < 3; i++) du[i] = k1 * dp1[c][i] - k2 * dp1h[c][i];
        if (c == 0) {  /* dR/dl = 0 */
            dn[c][0] = dn[c][1] = dn[c][2] = 0.0;
        } else {
            arm_mv(dR1[c - 1], v, w);
            for (int i = 0; i < 3; i++) du[i] = du[i] + w[i];
            arm_mv(dR1[c - 1], r2z, t);
            arm_mv(RB, t, dn[c]);
        }
        arm_mv(RB, du, dpos[c]);
    }
    for (int c = 0; c < 3; c++) {
        for (int i = 0; i < 3; i++) du[i] = dp2[c][i] - k3 * dp2h[c][i];
        arm_mv(RB1, du, dpos[3 + c]);
        if (c == 0) {
            dn[3][0] = dn[3][1] = dn[3][2] = 0.0;
        } else {
            const double *dR = dR2[c - 1];
            double col[3] = {dR[2], dR[5], dR[8]};
            arm_mv(RB1, col, dn[3 + c]);
        }
    }
    arm_jacobian_rows(dpos, dn, n, rho2, rho, g->d, k->J);
}

/* Arm centreline (inertial frame), 2 * ARM_BACKBONE_POINTS points as x1, y1, z1, x2, ...:
 * section 1 from the arm root to its tip, then section 2 from its root to the end effector.
 * k: arm_forward at the same (q, attitude) (its r0 and RB are used). */
static void arm_backbone(const ArmGeometry *g, const double q[6], const ArmKinematics *k,
                         double *out) {
    enum { N = ARM_BACKBONE_POINTS };
    double lw[2][3], R1[9], p1[3], F1[4];
    arm_lw(q, g->d, lw[0]);
    arm_lw(q + 3, g->d, lw[1]);
    const double *RB = k->RB, *r0 = k->r0, *b = g->b0;
    arm_arc(lw[0], R1, p1, F1);
    double e[3] = {b[0] + p1[0], b[1] + p1[1], b[2] + p1[2]};
    double o[2][3], R[2][9];
    arm_mv(RB, b, o[0]);  /* section roots, inertial frame */
    arm_mv(RB, e, o[1]);
    for (int i = 0; i < 9; i++) R[0][i] = RB[i];
    arm_mm(RB, R1, R[1]);
    /* point at arc fraction f: root + R (g a + h b) with a = l (wy, -wx, 0), b = (0, 0, l),
     * g = f^2 f1(f th), h = f f2(f th), f1(x) = (sin(x/2) / (x/2))^2 / 2 */
    for (int sec = 0; sec < 2; sec++) {
        double l = lw[sec][0], wx = lw[sec][1], wy = lw[sec][2];
        double th = sqrt(wx * wx + wy * wy);
        double av[3] = {l * wy, -l * wx, 0.0}, A[3], B[3], root[3];
        arm_mv(R[sec], av, A);
        for (int i = 0; i < 3; i++) {
            B[i] = R[sec][3 * i + 2] * l;
            root[i] = r0[i] + o[sec][i];
        }
        for (int j = 0; j < N; j++) {
            double f = j == N - 1 ? 1.0 : j * (1.0 / (N - 1));
            double x0 = th * f + ARM_TINY, x1 = th * (0.5 * f) + ARM_TINY;
            double s0 = sin(x0) / x0, s1 = sin(x1) / x1;
            double gw = (0.5 * f * f) * (s1 * s1), hw = f * s0;
            double *pt = out + 3 * (N * sec + j);
            for (int i = 0; i < 3; i++) pt[i] = gw * A[i] + hw * B[i] + root[i];
        }
    }
}

#endif
