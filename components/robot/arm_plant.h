/* The arm plant's geometry and outputs (CabinRobot's), shared by CabinRobot.c and
 * PneumaticCabinRobot.c (which has CabinRobot's ports plus parameters). Include after the
 * model's generated ports header: it uses its VR_ and N_ macros. */
#ifndef ZNN_ARM_PLANT_H
#define ZNN_ARM_PLANT_H

#include <stdlib.h>
#include <string.h>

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

/* The last arm_forward (with J) and everything it was computed from: q (6), the attitude
 * (3) and the geometry (7). A step needs J at the q whose outputs the get before it
 * computed; keyed by every input, so it is never stale and the FMU state needs none. */
enum { CABIN_KEY_N = 16 };
typedef struct {
    double key[CABIN_KEY_N];
    ArmKinematics k;
    int valid;
} CabinMemo;

static void cabin_release(ModelInstance *m) {
    free(m->data);
    m->data = NULL;
}

/* arm_forward(g, q, attitude, with J) into k, through the memo in m->data (made at the
 * first call; without memory for it, every call computes). */
static void cabin_kinematics(ModelInstance *m, const double q[6], ArmGeometry *g,
                             ArmKinematics *k) {
    const double *att = m->r + VR_attitude;
    cabin_geometry(m, g);
    double key[CABIN_KEY_N] = {q[0], q[1], q[2], q[3], q[4], q[5], att[0], att[1], att[2],
                               g->d, g->m1, g->m2, g->mass, g->b0[0], g->b0[1], g->b0[2]};
    if (!m->data && (m->data = calloc(1, sizeof(CabinMemo)))) m->release = cabin_release;
    CabinMemo *memo = m->data;
    if (memo && memo->valid && memcmp(memo->key, key, sizeof key) == 0) {
        *k = memo->k;
        return;
    }
    arm_forward(g, q, att, 1, k);
    if (memo) {
        memcpy(memo->key, key, sizeof key);
        memo->k = *k;
        memo->valid = 1;
    }
}

/* Pa_dot = J(q) rate (m/s in, Eq. 17) at the model's attitude input. */
static void cabin_pa_dot(ModelInstance *m, const double q[6], const double rate[6],
                         double pa_dot[5]) {
    ArmGeometry g;
    ArmKinematics k;
    cabin_kinematics(m, q, &g, &k);
    cabin_mat_vec(k.J, rate, pa_dot);
}

/* Every CabinRobot output at bellow lengths q (m) and bellow rates rate (m/s), with the
 * backward-difference history (Pa_dot_prev, h_prev s; none while h_prev = 0). */
static void cabin_outputs(ModelInstance *m, const double q[6], const double rate[6],
                          const double pa_dot_prev[5], double h_prev, double saturated) {
    double *r = m->r;
    ArmGeometry g;
    ArmKinematics k;
    cabin_kinematics(m, q, &g, &k);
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
