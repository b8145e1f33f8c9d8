/* What the controllers' C twins share (ZnnController, CausalZnnController,
 * KalmanZnnController, BroydenController, ModelBasedController), as components/controllers.py
 * does in Python: the damped pseudo-inverse of J, J v, and the estimating controllers'
 * start (their parameter ranges are generated into the ports header). Include after the model's generated ports header: it uses its VR_ and N_
 * macros. No allocation. */
#ifndef ZNN_CONTROLLERS_H
#define ZNN_CONTROLLERS_H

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
static void controller_damped_pinv(const double *J, double sigma_min, double damping, double *P) {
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

/* P = the damped pseudo-inverse of the estimate J, with the model's sigma_min and damping:
 * what every estimating controller redoes after J changes. */
static inline void controller_update_pinv(const ModelInstance *m, const double *J, double *P) {
    controller_damped_pinv(J, m->r[VR_sigma_min], m->r[VR_damping], P);
}

#ifdef VR_J0
/* The start of every estimating controller: its n state doubles zeroed, the estimate J
 * (at state offset at_J) = the parameter J0, and its damped pseudo-inverse (at at_pinv). */
static inline void controller_start(ModelInstance *m, size_t n, size_t at_J, size_t at_pinv) {
    memset(m->x, 0, sizeof(double) * n);
    for (int k = 0; k < N_J; k++) m->x[at_J + k] = m->r[VR_J0 + k];
    controller_update_pinv(m, m->x + at_J, m->x + at_pinv);
}
#endif

static void controller_mat_vec(const double *J, const double *v, double out[NP]) {
    for (int i = 0; i < NP; i++) {
        double acc = 0.0;
        for (int k = 0; k < NQ; k++) acc += J[NQ * i + k] * v[k];
        out[i] = acc;
    }
}


#endif
