/* CabinRobot: the C twin of component.py (ports, step) and the arm kinematics (the maths,
 * in ../robot/arm_kinematics.h; the check and the outputs in ../robot/arm_plant.h).
 * Floating base + 2-section pneumatic continuum arm with ideal bellow rate control; see
 * README.md. No FMI code: the shared plumbing calls these functions. */
#include "model.h"
#include "CabinRobot_ports.h"
#include "../robot/arm_plant.h"

/* state: q (6, m), Pa_dot_prev (5), h_prev (s), saturated (0/1) */
enum { X_Q = 0, X_PA_DOT_PREV = X_Q + N_q, X_H_PREV = X_PA_DOT_PREV + N_Pa_dot,
       X_SATURATED = X_H_PREV + 1, X_N = X_SATURATED + 1 };
const size_t MODEL_N_STATE = X_N;

int model_check(ModelInstance *m) {
    (void)m;  /* every parameter range is declared on the ports: ports_check */
    return 0;
}

void model_init(ModelInstance *m) {
    double *x = m->x;
    for (int i = 0; i < N_q; i++) x[X_Q + i] = m->r[VR_q0 + i];
    for (int i = 0; i < N_Pa_dot; i++) x[X_PA_DOT_PREV + i] = 0.0;
    x[X_H_PREV] = 0.0;
    x[X_SATURATED] = 0.0;
}

void model_outputs(ModelInstance *m) {
    const double *x = m->x;
    cabin_outputs(m, x + X_Q, m->r + VR_qdot, x + X_PA_DOT_PREV, x[X_H_PREV], x[X_SATURATED]);
}

int model_advance(ModelInstance *m, double h) {
    const double *r = m->r;
    double *x = m->x;
    cabin_pa_dot(m, x + X_Q, r + VR_qdot, x + X_PA_DOT_PREV);
    int saturated = 0;
    for (int i = 0; i < N_q; i++) {
        double q_free = x[X_Q + i] + h * r[VR_qdot + i];
        double q_next = cabin_clip(q_free, r[VR_q_min], r[VR_q_max]);
        saturated |= q_next != q_free;
        x[X_Q + i] = q_next;
    }
    x[X_H_PREV] = h;
    x[X_SATURATED] = saturated;
    return 0;
}
