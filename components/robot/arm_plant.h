/* The arm plant's parameter check and outputs (CabinRobot's), shared by CabinRobot.c and
 * PneumaticCabinRobot.c (which has CabinRobot's ports plus parameters). Include after the
 * model's generated ports header: it uses its VR_ and N_ macros. */
#ifndef ZNN_ARM_PLANT_H
#define ZNN_ARM_PLANT_H

#include "model.h"
#include "py_check.h"
#include "arm_kinematics.h"

static void cabin_geometry(const ModelInstance *m, ArmGeometry *g) {
    const double *r = m->r;
    g->d = r[VR_d];
    g->m1 = r[VR_m1];
    g->m2 = r[VR_m2];
    g->mass = r[VR_m0] + r[VR_m1] + r[VR_m2];
    for (int i = 0; i < 3; i++) g->b0[i] = r[VR_b0 + i];
}

/* CabinRobot.check: one m->error per problem; returns their number. */
static int cabin_check(ModelInstance *m) {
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
    /* strictly inside, as the Python model: a bellow on its limit starts saturated */
    for (int i = 0; i < N_q0; i++) ok &= r[VR_q0 + i] > lo && r[VR_q0 + i] < hi;
    if (!ok) {
        char los[PY_REPR_LEN], his[PY_REPR_LEN];
        snprintf(allowed, sizeof allowed, "q_min < q0[i] < q_max (%s..%s m)",
                 py_repr(lo, los), py_repr(hi, his));
        n += range_error(m, 0, "q0", py_list(r + VR_q0, N_q0, list, sizeof list), allowed);
    }
    return n;
}

static void cabin_mat_vec(const double J[30], const double *v, double out[5]) {
    for (int i = 0; i < 5; i++) {
        double acc = 0.0;
        for (int k = 0; k < 6; k++) acc += J[6 * i + k] * v[k];
        out[i] = acc;
    }
}

/* Pa_dot = J(q) rate (m/s in, Eq. 17) at the model's attitude input. */
static void cabin_pa_dot(const ModelInstance *m, const double q[6], const double rate[6],
                         double pa_dot[5]) {
    ArmGeometry g;
    ArmKinematics k;
    cabin_geometry(m, &g);
    arm_forward(&g, q, m->r + VR_attitude, 1, &k);
    cabin_mat_vec(k.J, rate, pa_dot);
}

/* Every CabinRobot output at bellow lengths q (m) and bellow rates rate (m/s), with the
 * backward-difference history (Pa_dot_prev, h_prev s; none while h_prev = 0). */
static void cabin_outputs(ModelInstance *m, const double q[6], const double rate[6],
                          const double pa_dot_prev[5], double h_prev, double saturated) {
    double *r = m->r;
    ArmGeometry g;
    ArmKinematics k;
    cabin_geometry(m, &g);
    arm_forward(&g, q, r + VR_attitude, 1, &k);
    for (int i = 0; i < N_Pa; i++) r[VR_Pa + i] = k.Pa[i];
    double pa_dot[5];
    cabin_mat_vec(k.J, rate, pa_dot);
    for (int i = 0; i < N_Pa_dot; i++) {
        r[VR_Pa_dot + i] = pa_dot[i];
        r[VR_Pa_ddot + i] = h_prev > 0 ? (pa_dot[i] - pa_dot_prev[i]) / h_prev : 0.0;
    }
    for (int i = 0; i < N_q; i++) r[VR_q + i] = q[i];
    for (int i = 0; i < N_r0; i++) r[VR_r0 + i] = k.r0[i];
    arm_backbone(&g, q, &k, r + VR_backbone);
    for (int s = 0; s < 2; s++)
        arm_section_configuration(q + 3 * s, g.d, r + VR_phi + s, r + VR_kappa + s, r + VR_l + s);
    r[VR_saturated] = saturated;
}

/* clip(v, lo, hi) as numpy's: NaN stays NaN. */
static inline double cabin_clip(double v, double lo, double hi) {
    if (v < lo) v = lo;
    if (v > hi) v = hi;
    return v;
}

#endif
