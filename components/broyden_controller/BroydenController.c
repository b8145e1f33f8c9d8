/* BroydenController: the C twin of component.py (see README.md). Resolved-rate law
 * qdot = J^+ (Pd_dot + gamma (Pd - Pa) + zeta) with the damped pseudo-inverse shared by
 * the controllers (../controllers.h), and Broyden's rank-one secant update of J in
 * model_advance, after the step's command was sent with the old J. No FMI code. */
#include <math.h>
#include <string.h>

#include "model.h"
#include "BroydenController_ports.h"
#include "../controllers.h"

/* state: J (5x6 row-major), the reference Pa_ref (m, rad) and q_ref (m) at the last update
 * point, the commanded change dq_cmd (m) since then, started (0 until the first step), and
 * J^+ (6x5), a function of J and the parameters kept with it */
enum { X_J = 0, X_PA_REF = X_J + N_J, X_Q_REF = X_PA_REF + NP, X_DQ_CMD = X_Q_REF + NQ,
       X_STARTED = X_DQ_CMD + NQ, X_PINV = X_STARTED + 1, X_N = X_PINV + N_J };
const size_t MODEL_N_STATE = X_N;

static int command_source(const ModelInstance *m) {
    return strcmp(m->s[VR_dq_source], "command") == 0;
}

int model_check(ModelInstance *m) {
    (void)m;  /* every parameter range is declared on the ports: ports_check */
    return 0;
}

void model_init(ModelInstance *m) { controller_start(m, X_N, X_J, X_PINV); }

/* The law: qdot (m/s) from J^+ (6x5) and the inputs. */
static void law(const ModelInstance *m, const double *P, double qdot[NQ]) {
    const double *r = m->r;
    double v[NP];
    for (int j = 0; j < NP; j++)
        v[j] = r[VR_Pd_dot + j] + r[VR_gamma] * (r[VR_Pd + j] - r[VR_Pa + j]) + r[VR_zeta + j];
    for (int k = 0; k < NQ; k++) {
        double acc = 0.0;
        for (int j = 0; j < NP; j++) acc += P[NP * k + j] * v[j];
        qdot[k] = acc;
    }
}

void model_outputs(ModelInstance *m) {
    double *r = m->r, Jq[NP];
    const double *J = m->x + X_J;
    law(m, m->x + X_PINV, r + VR_qdot);
    controller_mat_vec(J, r + VR_qdot, Jq);
    for (int j = 0; j < NP; j++) {
        r[VR_e + j] = r[VR_Pd + j] - r[VR_Pa + j];
        r[VR_eps + j] = r[VR_Pa_dot + j] - Jq[j];
    }
    memcpy(r + VR_J, J, sizeof(double) * N_J);
}

/* J += gain (dPa - J dq) dq^T / (dq^T dq + dq_eps^2); nothing when gain or the
 * denominator is 0. */
static void broyden(ModelInstance *m, const double dq[NQ], const double dPa[NP]) {
    double gain = m->r[VR_update_gain], eps = m->r[VR_dq_eps], den = 0.0, Jdq[NP];
    double *J = m->x + X_J;
    for (int k = 0; k < NQ; k++) den += dq[k] * dq[k];
    den += eps * eps;
    if (gain == 0 || den == 0) return;
    double g = gain / den;
    controller_mat_vec(J, dq, Jdq);
    for (int j = 0; j < NP; j++) {
        double res = dPa[j] - Jdq[j];
        for (int k = 0; k < NQ; k++) J[NQ * j + k] += g * (res * dq[k]);
    }
    controller_update_pinv(m, m->x + X_J, m->x + X_PINV);
}

int model_advance(ModelInstance *m, double h) {
    const double *Pa = m->r + VR_Pa, *q = m->r + VR_q;
    double *x = m->x, qdot[NQ];
    law(m, x + X_PINV, qdot);  /* the command sent over this step, with the old J */
    int reset = !x[X_STARTED];
    if (!reset) {
        double dq[NQ], dPa[NP], norm2 = 0.0;
        for (int k = 0; k < NQ; k++) {
            dq[k] = command_source(m) ? x[X_DQ_CMD + k] : q[k] - x[X_Q_REF + k];
            norm2 += dq[k] * dq[k];
        }
        if (sqrt(norm2) >= m->r[VR_dq_min]) {
            for (int j = 0; j < NP; j++) dPa[j] = Pa[j] - x[X_PA_REF + j];
            broyden(m, dq, dPa);
            reset = 1;
        }
    }
    if (reset) {
        memcpy(x + X_PA_REF, Pa, sizeof(double) * NP);
        memcpy(x + X_Q_REF, q, sizeof(double) * NQ);
        for (int k = 0; k < NQ; k++) x[X_DQ_CMD + k] = 0.0;
    }
    for (int k = 0; k < NQ; k++) x[X_DQ_CMD + k] += h * qdot[k];
    x[X_STARTED] = 1.0;
    return 0;
}
