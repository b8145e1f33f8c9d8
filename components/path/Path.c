/* Path: the paper's circle or clover with its analytic rate (C twin of component.py; the
 * equations are in README.md). Lengths m, angles rad, time s. No state. */
#include <math.h>
#include <string.h>

#include "model.h"
#include "Path_ports.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

const size_t MODEL_N_STATE = 0;

static int is_circle(ModelInstance *m) { return strcmp(m->s[VR_shape], "circle") == 0; }

int model_check(ModelInstance *m) {
    (void)m;  /* every parameter range is declared on the ports: ports_check */
    return 0;
}

void model_init(ModelInstance *m) { (void)m; }

void model_outputs(ModelInstance *m)
{
    double t = m->t, k = m->r[VR_size], td = m->r[VR_duration], tilt = m->r[VR_tilt];
    double pos[3], vel[3];
    /* same operation order as components/path/component.py */
    if (is_circle(m)) {
        double a = 0.5 * M_PI * t / td;
        double sa = sin(a);
        double s = pow(sa, 2.0);
        double ds = 2 * sa * cos(a) * 0.5 * M_PI / td;
        double u = 2 * M_PI * s, du = 2 * M_PI * ds;
        double cu = cos(u), su = sin(u), ct = cos(tilt), st = sin(tilt);
        pos[0] = k * cu - k;
        pos[1] = k * ct * su;
        pos[2] = k * st * su;
        vel[0] = -k * su * du;
        vel[1] = k * ct * cu * du;
        vel[2] = k * st * cu * du;
    } else {
        double w3 = 3 * M_PI / td, w1 = M_PI / td;
        double s3 = sin(w3 * t), c3 = cos(w3 * t), s1 = sin(w1 * t), c1 = cos(w1 * t);
        pos[0] = k * s3 * c1;
        pos[1] = k * s3 * s1;
        pos[2] = 0.0;
        vel[0] = k * (w3 * c3 * c1 - w1 * s3 * s1);
        vel[1] = k * (w3 * c3 * s1 + w1 * s3 * c1);
        vel[2] = 0.0;
    }
    double *pd = m->r + VR_Pd, *pd_dot = m->r + VR_Pd_dot;
    for (int j = 0; j < 3; j++) {
        pd[j] = pos[j] + m->r[VR_start + j];
        pd_dot[j] = vel[j];
    }
    pd[3] = m->r[VR_orientation];
    pd[4] = m->r[VR_orientation + 1];
    pd_dot[3] = 0.0;
    pd_dot[4] = 0.0;
}

int model_advance(ModelInstance *m, double h)
{
    (void)m;
    (void)h;
    return 0;
}
