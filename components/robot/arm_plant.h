/* The arm plant's geometry and outputs (CabinRobot's), shared by CabinRobot.c and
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
