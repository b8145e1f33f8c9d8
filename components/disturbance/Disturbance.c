/* Disturbance: the additive noise zeta of Eq. 27 (C twin of component.py; equations in
 * README.md). Units m/s on the position rows, rad/s on the angle rows. The gaussian sample
 * of step k is noise_gauss(seed, k, row), the stream components/noise.py draws. No state
 * beyond the plumbing's step counter. */
#include <math.h>
#include <string.h>

#include "model.h"
#include "noise.h"
#include "Disturbance_ports.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

const size_t MODEL_N_STATE = 0;

static const char *const KINDS[] = {"none", "sinusoidal", "abrupt", "gaussian"};
enum { NONE, SINUSOIDAL, ABRUPT, GAUSSIAN, N_KINDS };

static int kind_of(ModelInstance *m)
{
    for (int k = 0; k < N_KINDS; k++)
        if (strcmp(m->s[VR_kind], KINDS[k]) == 0) return k;
    return -1;
}

int model_check(ModelInstance *m) {
    (void)m;  /* every parameter range is declared on the ports: ports_check */
    return 0;
}

void model_init(ModelInstance *m) { (void)m; }

void model_outputs(ModelInstance *m)
{
    const double *mask = m->r + VR_mask;
    double *zeta = m->r + VR_zeta;
    double t = m->t, amp = m->r[VR_amplitude];
    switch (kind_of(m)) {
    case SINUSOIDAL: {
        double s = amp * sin(2 * M_PI * m->r[VR_frequency] * t);
        for (int j = 0; j < N_zeta; j++) zeta[j] = s * mask[j];
        break;
    }
    case ABRUPT: {
        double onset = m->r[VR_onset];
        int on = onset <= t && t < onset + m->r[VR_duration];
        for (int j = 0; j < N_zeta; j++) zeta[j] = on ? amp * mask[j] : 0.0;
        break;
    }
    case GAUSSIAN: {
        uint64_t seed = (uint64_t)(int64_t)m->i[VR_seed];
        for (int j = 0; j < N_zeta; j++)
            zeta[j] = m->r[VR_sigma] * noise_gauss(seed, m->step, (uint64_t)j) * mask[j];
        break;
    }
    default:
        for (int j = 0; j < N_zeta; j++) zeta[j] = 0.0;
    }
}

int model_advance(ModelInstance *m, double h)
{
    (void)m;
    (void)h;
    return 0;
}
