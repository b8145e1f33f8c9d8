/* Stopper (tests only): ends the simulation at the step that reaches stop_time (s). */
#include "model.h"
#include "Stopper_ports.h"

const size_t MODEL_N_STATE = 0;

int model_check(ModelInstance *m) { (void)m; return 0; }
void model_init(ModelInstance *m) { (void)m; }
void model_outputs(ModelInstance *m) { m->r[VR_t] = m->t; }

int model_advance(ModelInstance *m, double h)
{
    if (m->t + h >= m->r[VR_stop_time] - 1e-12) m->terminate = 1;
    return 0;
}
