/* ZnnController's law (Eq. 28) and Eq. 26 step (the damped pseudo-inverse every
 * controller shares is in ../controllers.h; the parameter ranges are generated),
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
#include "../controllers.h"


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

#ifdef VR_qdot_eps
/* One forward-Euler step (h s) of Eq. 26 with the damped qdot^+, in place on J:
 * J + h (Pa_ddot - J qddot + gamma (Pa_dot - J qdot)) qdot^+. */
static void znn_eq26_step(const ModelInstance *m, double *J, double h, const double *pa_dot,
                          const double *pa_ddot, const double *qdot, const double *qddot) {
    double Jqdd[NP], Jq[NP], res[NP], pinv_row[NQ], qq = 0.0;
    double gamma = m->r[VR_gamma], eps = m->r[VR_qdot_eps];
    controller_mat_vec(J, qddot, Jqdd);
    controller_mat_vec(J, qdot, Jq);
    for (int j = 0; j < NP; j++) res[j] = pa_ddot[j] - Jqdd[j] + gamma * (pa_dot[j] - Jq[j]);
    for (int k = 0; k < NQ; k++) qq += qdot[k] * qdot[k];
    for (int k = 0; k < NQ; k++) pinv_row[k] = qdot[k] / (qq + eps * eps);
    for (int j = 0; j < NP; j++)
        for (int k = 0; k < NQ; k++) J[NQ * j + k] += h * (res[j] * pinv_row[k]);
}
#endif

#endif
