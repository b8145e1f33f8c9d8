/* ModelBasedController: the C twin of component.py (see README.md). The known-model
 * Jacobian J = dPa/dq at the measured q (the constant-curvature kinematics of
 * ../robot/arm_kinematics.h, CabinRobot's), and qdot = J^+ (Pd_dot + gamma (Pd - Pa) +
 * zeta) with the damped pseudo-inverse shared by the controllers (../controllers.h).
 * Stateless: every output is a function of the inputs and parameters. No FMI code. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model.h"
#include "ModelBasedController_ports.h"
#include "../controllers.h"
#include "../robot/arm_kinematics.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

const size_t MODEL_N_STATE = 0;

int model_check(ModelInstance *m) {
    (void)m;  /* every parameter range is declared on the ports: ports_check */
    return 0;
}

void model_init(ModelInstance *m) { (void)m; }

void model_outputs(ModelInstance *m) {
    double *r = m->r, P[NQ * NP], v[NP], Jq[NP];
    ArmGeometry g;
    ArmKinematics k;
    g.d = r[VR_d];
    g.m1 = r[VR_m1];
    g.m2 = r[VR_m2];
    g.mass = r[VR_m0] + r[VR_m1] + r[VR_m2];
    for (int i = 0; i < 3; i++) g.b0[i] = r[VR_b0 + i];
    arm_forward(&g, r + VR_q, r + VR_attitude, 1, &k);
    controller_update_pinv(m, k.J, P);
    for (int j = 0; j < NP; j++)
        v[j] = r[VR_Pd_dot + j] + r[VR_gamma] * (r[VR_Pd + j] - r[VR_Pa + j]) + r[VR_zeta + j];
    for (int c = 0; c < NQ; c++) {
        double acc = 0.0;
        for (int j = 0; j < NP; j++) acc += P[NP * c + j] * v[j];
        r[VR_qdot + c] = acc;
    }
    controller_mat_vec(k.J, r + VR_qdot, Jq);
    for (int j = 0; j < NP; j++) {
        r[VR_e + j] = r[VR_Pd + j] - r[VR_Pa + j];
        r[VR_eps + j] = r[VR_Pa_dot + j] - Jq[j];
    }
    memcpy(r + VR_J, k.J, sizeof(double) * N_J);
}

int model_advance(ModelInstance *m, double h) {
    (void)m;
    (void)h;
    return 0;
}
