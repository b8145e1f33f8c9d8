/* ZnnController's law (Eq. 28), damped pseudo-inverse, Eq. 26 step and parameter check,
 * shared by ZnnController.c and CausalZnnController.c (which has the same law and
 * parameters) and KalmanZnnController.c (the law without Eq. 26, so no qdot_eps). Include
 * after the model's generated ports header: it uses its VR_ macros. No allocation. */
#ifndef ZNN_ZNN_LAW_H
#define ZNN_ZNN_LAW_H

#include <float.h>
#include <math.h>
#include <string.h>

#include "model.h"
#include "py_check.h"

#define NP N_Pd    /* task-space dimension (rows of J) */
#define NQ N_qdot  /* bellows (columns of J) */

/* Damped Moore-Penrose inverse (6x5 row-major) of J (5x6 row-major): V diag(s / (s^2 +
 * lambda^2)) U^T, lambda^2 = damping^2 (1 - (s_min / sigma_min)^2) only when the smallest
 * singular value s_min < sigma_min. One-sided Jacobi on A = J^T: rotations V make the
 * columns b_i of A V orthogonal, |b_i| = s_i, and J = V diag(s) (b_i / s_i)^T, so J^+ =
 * sum_i b_i v_i^T / (s_i^2 + lambda^2) (no division by a vanishing s_i). */
static void znn_damped_pinv(const double *J, double sigma_min, double damping, double *P) {
    double b[NP][NQ], V[NP][NP];
    for (int i = 0; i < NP; i++) {
        for (int k = 0; k < NQ; k++) b[i][k] = J[NQ * i + k];
        for (int k = 0; k < NP; k++) V[k][i] = i == k;  /* V[row][column] */
    }
    for (int sweep = 0; sweep < 60; sweep++) {
        int rotated = 0;
        for (int p = 0; p < NP - 1; p++)
            for (int q = p + 1; q < NP; q++) {
                double alpha = 0.0, beta = 0.0, gamma = 0.0;
                for (int k = 0; k < NQ; k++) {
                    alpha += b[p][k] * b[p][k];
                    beta += b[q][k] * b[q][k];
                    gamma += b[p][k] * b[q][k];
                }
                if (gamma == 0.0 || fabs(gamma) <= DBL_EPSILON * sqrt(alpha * beta)) continue;
                rotated = 1;
                double zeta = (beta - alpha) / (2.0 * gamma);
                double t = (zeta >= 0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
                double c = 1.0 / sqrt(1.0 + t * t), s = c * t;
                for (int k = 0; k < NQ; k++) {
                    double x = b[p][k], y = b[q][k];
                    b[p][k] = c * x - s * y;
                    b[q][k] = s * x + c * y;
                }
                for (int k = 0; k < NP; k++) {
                    double x = V[k][p], y = V[k][q];
                    V[k][p] = c * x - s * y;
                    V[k][q] = s * x + c * y;
                }
            }
        if (!rotated) break;
    }
    double s2[NP], s2min = INFINITY;
    for (int i = 0; i < NP; i++) {
        double acc = 0.0;
        for (int k = 0; k < NQ; k++) acc += b[i][k] * b[i][k];
        s2[i] = acc;
        if (acc < s2min) s2min = acc;
    }
    double smin = sqrt(s2min), lam2 = 0.0;
    if (smin < sigma_min) {
        double ratio = smin / sigma_min;
        lam2 = damping * damping * (1.0 - ratio * ratio);
    }
    double g[NP];
    for (int i = 0; i < NP; i++) g[i] = 1.0 / (s2[i] + lam2);
    for (int k = 0; k < NQ; k++)
        for (int j = 0; j < NP; j++) {
            double acc = 0.0;
            for (int i = 0; i < NP; i++) acc += b[i][k] * g[i] * V[j][i];
            P[NP * k + j] = acc;
        }
}

/* ZnnController.check: one m->error per problem; returns their number. */
static int znn_check(ModelInstance *m) {
    const double *r = m->r;
    const char *act = m->s[VR_activation];
    char buf[128];
    int n = 0;
    if (!act || (strcmp(act, "laf") != 0 && strcmp(act, "psaf") != 0)) {
        m->error(m, "activation = %s must be one of ['laf', 'psaf']",
                 act ? py_str_repr(act, buf, sizeof buf) : "None");
        n++;
    }
    n += real_range(m, r[VR_gamma] > 0, "gamma", r[VR_gamma], "gamma > 0");
    int p = m->i[VR_p];
    snprintf(buf, sizeof buf, "%d", p);
    n += range_error(m, p >= 3 && p % 2 == 1, "p", buf, "odd integer p >= 3");
    n += real_range(m, r[VR_xi] >= 2, "xi", r[VR_xi], "xi >= 2");
#ifdef VR_qdot_eps  /* the ZNN formulations' qdot^+ guard; a law without Eq. 26 has none */
    n += real_range(m, r[VR_qdot_eps] > 0, "qdot_eps", r[VR_qdot_eps], "> 0 m/s");
#endif
    n += real_range(m, r[VR_sigma_min] > 0, "sigma_min", r[VR_sigma_min], "> 0");
    n += real_range(m, r[VR_damping] >= 0, "damping", r[VR_damping], ">= 0");
    int any = 0, finite = 1;
    for (int k = 0; k < N_J0; k++) {
        any |= r[VR_J0 + k] != 0;
        finite &= isfinite(r[VR_J0 + k]) != 0;
    }
    n += range_error(m, any && finite, "J0", "'all zero'",
                     "finite and not all zero (give it or calibrate it from the plant)");
    return n;
}

/* Eq. 28: qdot (m/s) from J^+ (P, 6x5 row-major) and the law's inputs. */
static void znn_law(const ModelInstance *m, const double *P, double qdot[NQ]) {
    const double *r = m->r;
    double gamma = r[VR_gamma], v[NP];
    int psaf = strcmp(m->s[VR_activation], "psaf") == 0;
    double xi = r[VR_xi], p = (double)m->i[VR_p], norm = tanh(0.5 * xi);
    for (int j = 0; j < NP; j++) {
        double e = r[VR_Pd + j] - r[VR_Pa + j], F = e;
        if (psaf) F = fabs(e) >= 1.0 ? pow(e, p) : tanh(0.5 * xi * e) / norm;  /* Eq. 23 */
        v[j] = r[VR_Pd_dot + j] + gamma * F + r[VR_zeta + j];
    }
    for (int k = 0; k < NQ; k++) {
        double acc = 0.0;
        for (int j = 0; j < NP; j++) acc += P[NP * k + j] * v[j];
        qdot[k] = acc;
    }
}

static void znn_mat_vec(const double *J, const double *v, double out[NP]) {
    for (int i = 0; i < NP; i++) {
        double acc = 0.0;
        for (int k = 0; k < NQ; k++) acc += J[NQ * i + k] * v[k];
        out[i] = acc;
    }
}

#ifdef VR_qdot_eps
/* One forward-Euler step (h s) of Eq. 26 with the damped qdot^+, in place on J:
 * J + h (Pa_ddot - J qddot + gamma (Pa_dot - J qdot)) qdot^+. */
static void znn_eq26_step(const ModelInstance *m, double *J, double h, const double *pa_dot,
                          const double *pa_ddot, const double *qdot, const double *qddot) {
    double Jqdd[NP], Jq[NP], res[NP], pinv_row[NQ], qq = 0.0;
    double gamma = m->r[VR_gamma], eps = m->r[VR_qdot_eps];
    znn_mat_vec(J, qddot, Jqdd);
    znn_mat_vec(J, qdot, Jq);
    for (int j = 0; j < NP; j++) res[j] = pa_ddot[j] - Jqdd[j] + gamma * (pa_dot[j] - Jq[j]);
    for (int k = 0; k < NQ; k++) qq += qdot[k] * qdot[k];
    for (int k = 0; k < NQ; k++) pinv_row[k] = qdot[k] / (qq + eps * eps);
    for (int j = 0; j < NP; j++)
        for (int k = 0; k < NQ; k++) J[NQ * j + k] += h * (res[j] * pinv_row[k]);
}
#endif

#endif
