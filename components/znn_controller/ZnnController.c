/* ZnnController: the C twin of component.py and activation.py (Wang et al. 2023, Eqs.
 * 21-28; see README.md). Control law (Eq. 28) qdot = J^+ (Pd_dot + gamma F(Pd - Pa) + zeta)
 * with the damped pseudo-inverse of the 5x6 J through its SVD (one-sided Jacobi, in
 * ../controllers.h), and the Eq. 26 Jacobian update by forward Euler. No FMI code. */
#include <string.h>

#include "model.h"
#include "ZnnController_ports.h"
#include "../znn/znn_law.h"

/* state: J (5x6 row-major), qdot_prev (6, m/s), h_prev (s), and J^+ (6x5 row-major), a
 * function of J and the parameters kept with it: it changes only when J does */
enum { X_J = 0, X_QDOT_PREV = X_J + N_J, X_H_PREV = X_QDOT_PREV + NQ, X_PINV = X_H_PREV + 1,
       X_N = X_PINV + N_J };
const size_t MODEL_N_STATE = X_N;

int model_check(ModelInstance *m) {
    (void)m;  /* every parameter range is declared on the ports: ports_check */
    return 0;
}

void model_init(ModelInstance *m) { controller_start(m, X_N, X_J, X_PINV); }

void model_outputs(ModelInstance *m) {
    double *r = m->r;
    const double *J = m->x + X_J;
    double *qdot = r + VR_qdot, Jq[NP];
    znn_law(m, m->x + X_PINV, qdot);
    controller_mat_vec(J, qdot, Jq);
    for (int j = 0; j < NP; j++) {
        r[VR_e + j] = r[VR_Pd + j] - r[VR_Pa + j];
        r[VR_eps + j] = r[VR_Pa_dot + j] - Jq[j];
    }
    memcpy(r + VR_J, J, sizeof(double) * N_J);
}

int model_advance(ModelInstance *m, double h) {
    const double *r = m->r;
    double *x = m->x, *qdot_prev = x + X_QDOT_PREV, qdot[NQ];
    znn_law(m, x + X_PINV, qdot);
    if (m->i[VR_update_jacobian]) {  /* Eq. 26 with the backward-difference qddot */
        double h_prev = x[X_H_PREV], qddot[NQ];
        for (int k = 0; k < NQ; k++)
            qddot[k] = h_prev > 0 ? (qdot[k] - qdot_prev[k]) / h_prev : 0.0;
        znn_eq26_step(m, x + X_J, h, r + VR_Pa_dot, r + VR_Pa_ddot, qdot, qddot);
        controller_update_pinv(m, m->x + X_J, m->x + X_PINV);
    }
    memcpy(qdot_prev, qdot, sizeof qdot);
    x[X_H_PREV] = h;
    return 0;
}
