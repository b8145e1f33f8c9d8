/* PneumaticCabinRobot: the C twin of component.py. CabinRobot's kinematics and outputs
 * (../robot/arm_plant.h) with rate-limited first-order bellows and seeded Gaussian
 * noise on Pa (Pa_true: the pose without it); see README.md. No FMI code. */
#include <math.h>

#include "model.h"
#include "noise.h"
#include "PneumaticCabinRobot_ports.h"
#include "../robot/arm_plant.h"

/* state: q (6, m), v (6, m/s: the actual rates), Pa_dot_prev (5), h_prev (s), saturated,
 * noise (5: this step's N(0, 1) sample); the step index is m->step */
enum { X_Q = 0, X_V = X_Q + N_q, X_PA_DOT_PREV = X_V + N_q, X_H_PREV = X_PA_DOT_PREV + N_Pa_dot,
       X_SATURATED = X_H_PREV + 1, X_NOISE = X_SATURATED + 1, X_N = X_NOISE + N_Pa };
const size_t MODEL_N_STATE = X_N;

static int noise_on(const ModelInstance *m) {
    for (int j = 0; j < N_sigma_Pa; j++)
        if (m->r[VR_sigma_Pa + j] > 0) return 1;
    return 0;
}

/* The N(0, 1) sample (5) of step index `step` (components.noise.gauss_vector); zeros
 * when the noise is off. */
static void draw(const ModelInstance *m, unsigned long long step, double *out) {
    int on = noise_on(m);
    for (int j = 0; j < N_Pa; j++)
        out[j] = on ? noise_gauss((uint64_t)m->i[VR_seed], step, (uint64_t)j) : 0.0;
}

int model_check(ModelInstance *m) {
    (void)m;  /* every parameter range is declared on the ports: ports_check */
    return 0;
}

void model_init(ModelInstance *m) {
    double *x = m->x;
    for (int i = 0; i < N_q; i++) {
        x[X_Q + i] = m->r[VR_q0 + i];
        x[X_V + i] = 0.0;
    }
    for (int i = 0; i < N_Pa_dot; i++) x[X_PA_DOT_PREV + i] = 0.0;
    x[X_H_PREV] = 0.0;
    x[X_SATURATED] = 0.0;
    draw(m, 0, x + X_NOISE);
}

/* u = clip(qdot_cmd, -rate_max, rate_max) (m/s) */
static void command(const ModelInstance *m, double u[N_qdot]) {
    double r = m->r[VR_rate_max];
    for (int i = 0; i < N_qdot; i++) u[i] = cabin_clip(m->r[VR_qdot + i], -r, r);
}

/* the actual bellow rates at t_k (right limit), m/s: u for tau = 0, else the state v */
static void actual_rate(const ModelInstance *m, double rate[N_qdot]) {
    if (m->r[VR_tau] == 0) {
        command(m, rate);
    } else {
        for (int i = 0; i < N_qdot; i++) rate[i] = m->x[X_V + i];
    }
}

void model_outputs(ModelInstance *m) {
    const double *x = m->x;
    double rate[N_qdot];
    actual_rate(m, rate);
    cabin_outputs(m, x + X_Q, rate, x + X_PA_DOT_PREV, x[X_H_PREV], x[X_SATURATED]);
    for (int j = 0; j < N_Pa; j++) m->r[VR_Pa_true + j] = m->r[VR_Pa + j];  /* before the noise */
    if (noise_on(m))
        for (int j = 0; j < N_Pa; j++) m->r[VR_Pa + j] += m->r[VR_sigma_Pa + j] * x[X_NOISE + j];
}

int model_advance(ModelInstance *m, double h) {
    const double *r = m->r;
    double *x = m->x, rate[N_qdot], u[N_qdot];
    actual_rate(m, rate);
    command(m, u);
    cabin_pa_dot(m, x + X_Q, rate, x + X_PA_DOT_PREV);
    double tau = r[VR_tau];
    double one_minus_a = tau == 0 ? 1.0 : -expm1(-h / tau);  /* 1 - exp(-h/tau) */
    int saturated = 0;
    for (int i = 0; i < N_q; i++) {
        double q_free, v_next;
        if (tau == 0) {
            q_free = x[X_Q + i] + h * u[i];
            v_next = u[i];
        } else {
            double dv = x[X_V + i] - u[i];
            q_free = x[X_Q + i] + h * u[i] + dv * (tau * one_minus_a);
            v_next = u[i] + dv * (1.0 - one_minus_a);
        }
        double q_next = cabin_clip(q_free, r[VR_q_min], r[VR_q_max]);
        int hit = q_next != q_free;
        if (tau > 0 && hit) v_next = 0.0;  /* a clipped bellow has hit its stop */
        saturated |= hit;
        x[X_Q + i] = q_next;
        x[X_V + i] = v_next;
    }
    x[X_H_PREV] = h;
    x[X_SATURATED] = saturated;
    draw(m, m->step + 1, x + X_NOISE);
    return 0;
}
