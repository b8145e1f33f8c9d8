/* CabinRobot: the C twin of component.py (ports, step) and kinematics.py (the maths, in
 * arm_kinematics.h). Floating base + 2-section pneumatic continuum arm with ideal bellow
 * rate control; see README.md. No FMI code: the shared plumbing calls these functions. */
#include "model.h"
#include "py_check.h"
#include "CabinRobot_ports.h"
#include "arm_kinematics.h"

/* state: q (6, m), Pa_dot_prev (5), h_prev (s), saturated (0/1) */
enum { X_Q = 0, X_PA_DOT_PREV = 6, X_H_PREV = 11, X_SATURATED = 12, X_N = 13 };
const size_t MODEL_N_STATE = X_N;

static void geometry(const ModelInstance *m, ArmGeometry *g) {
    const double *r = m->r;
    g->d = r[VR_d];
    g->m1 = r[VR_m1];
    g->m2 = r[VR_m2];
    g->mass = r[VR_m0] + r[VR_m1] + r[VR_m2];
    for (int i = 0; i < 3; i++) g->b0[i] = r[VR_b0 + i];
}

int model_check(ModelInstance *m) {
    const double *r = m->r;
    char buf[PY_REPR_LEN], allowed[96], list[8 * PY_REPR_LEN];
    int n = 0;
    n += real_range(m, r[VR_d] > 0, "d", r[VR_d], "d > 0 m");
    n += real_range(m, r[VR_m0] > 0, "m0", r[VR_m0], "m0 > 0 kg");
    n += real_range(m, r[VR_m1] > 0, "m1", r[VR_m1], "m1 > 0 kg");
    n += real_range(m, r[VR_m2] > 0, "m2", r[VR_m2], "m2 > 0 kg");
    double lo = r[VR_q_min], hi = r[VR_q_max];
    n += real_range(m, lo > 0, "q_min", lo, "q_min > 0 m");
    snprintf(allowed, sizeof allowed, "q_max > q_min = %s m", py_repr(lo, buf));
    n += real_range(m, hi > lo, "q_max", hi, allowed);
    int ok = 1;
    for (int i = 0; i < N_q0; i++) ok &= r[VR_q0 + i] >= lo && r[VR_q0 + i] <= hi;
    if (!ok) {
        char los[PY_REPR_LEN], his[PY_REPR_LEN];
        snprintf(allowed, sizeof allowed, "q_min <= q0[i] <= q_max (%s..%s m)",
                 py_repr(lo, los), py_repr(hi, his));
        n += range_error(m, 0, "q0", py_list(r + VR_q0, N_q0, list, sizeof list), allowed);
    }
    return n;
}

void model_init(ModelInstance *m) {
    double *x = m->x;
    for (int i = 0; i < N_q; i++) x[X_Q + i] = m->r[VR_q0 + i];
    for (int i = 0; i < N_Pa_dot; i++) x[X_PA_DOT_PREV + i] = 0.0;
    x[X_H_PREV] = 0.0;
    x[X_SATURATED] = 0.0;
}

static void mat_vec(const double J[30], const double *v, double out[5]) {
    for (int r = 0; r < 5; r++) {
        double acc = 0.0;
        for (int c = 0; c < 6; c++) acc += J[6 * r + c] * v[c];
        out[r] = acc;
    }
}

void model_outputs(ModelInstance *m) {
    double *r = m->r;
    const double *x = m->x, *q = x + X_Q;
    ArmGeometry g;
    ArmKinematics k;
    geometry(m, &g);
    arm_forward(&g, q, r + VR_attitude, 1, &k);
    for (int i = 0; i < N_Pa; i++) r[VR_Pa + i] = k.Pa[i];
    double pa_dot[5];
    mat_vec(k.J, r + VR_qdot, pa_dot);
    double h_prev = x[X_H_PREV];  /* 0 before the first step: no history, no acceleration */
    for (int i = 0; i < N_Pa_dot; i++) {
        r[VR_Pa_dot + i] = pa_dot[i];
        r[VR_Pa_ddot + i] = h_prev > 0 ? (pa_dot[i] - x[X_PA_DOT_PREV + i]) / h_prev : 0.0;
    }
    for (int i = 0; i < N_q; i++) r[VR_q + i] = q[i];
    for (int i = 0; i < N_r0; i++) r[VR_r0 + i] = k.r0[i];
    arm_backbone(&g, q, &k, r + VR_backbone);
    for (int s = 0; s < 2; s++)
        arm_section_configuration(q + 3 * s, g.d, r + VR_phi + s, r + VR_kappa + s, r + VR_l + s);
    r[VR_saturated] = x[X_SATURATED];
}

int model_advance(ModelInstance *m, double h) {
    const double *r = m->r;
    double *x = m->x;
    ArmGeometry g;
    ArmKinematics k;
    geometry(m, &g);
    arm_forward(&g, x + X_Q, r + VR_attitude, 1, &k);
    mat_vec(k.J, r + VR_qdot, x + X_PA_DOT_PREV);
    double lo = r[VR_q_min], hi = r[VR_q_max];
    int saturated = 0;
    for (int i = 0; i < N_q; i++) {
        double q_free = x[X_Q + i] + h * r[VR_qdot + i];
        double q_next = q_free;  /* the clip keeps NaN, as numpy's does */
        if (q_next < lo) q_next = lo;
        if (q_next > hi) q_next = hi;
        saturated |= q_next != q_free;
        x[X_Q + i] = q_next;
    }
    x[X_H_PREV] = h;
    x[X_SATURATED] = saturated;
    return 0;
}
