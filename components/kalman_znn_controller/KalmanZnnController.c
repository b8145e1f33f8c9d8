/* KalmanZnnController: the C twin of component.py. ZnnController's law and J^+
 * (../znn/znn_law.h) on a row-wise Kalman estimate of J from high-passed samples of
 * y = [Pa, q]; an optional first-order low-pass on the command. See README.md. No FMI
 * code, no allocation. */
#include <math.h>
#include <string.h>

#include "model.h"
#include "KalmanZnnController_ports.h"
#include "../znn/znn_law.h"

#define NY (NP + NQ)  /* one sample y = [Pa (5), q (6)] */
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* state: J (5x6), J^+ (6x5, kept with J), P (6x6, 1/m^2), ybar (NY), started, qdot_f (6,
 * m/s: the low-passed command), h_cmd (s: the step the command filter last ran with) */
enum {
    X_J = 0, X_PINV = X_J + N_J, X_P = X_PINV + N_J, X_YBAR = X_P + NQ * NQ,
    X_STARTED = X_YBAR + NY, X_QDOT_F, X_H_CMD = X_QDOT_F + NQ, X_N
};
const size_t MODEL_N_STATE = X_N;

int model_check(ModelInstance *m) {
    (void)m;  /* every parameter range is declared on the ports: ports_check */
    return 0;
}

void model_init(ModelInstance *m) {
    controller_start(m, X_N, X_J, X_PINV);
    for (int k = 0; k < NQ; k++) m->x[X_P + NQ * k + k] = m->r[VR_p0];  /* P = p0 I */
}

/* 1 - exp(-h/T): the weight of the first-order low-pass ybar <- ybar + a (y - ybar) */
static double smoothing(double h, double T) { return -expm1(-h / T); }

/* phi = q - qbar (m), z = Pa - Pabar; zero before the first sample */
static void excursion(const ModelInstance *m, double phi[NQ], double z[NP]) {
    const double *r = m->r, *x = m->x;
    int on = x[X_STARTED] != 0;
    for (int j = 0; j < NP; j++) z[j] = on ? r[VR_Pa + j] - x[X_YBAR + j] : 0.0;
    for (int k = 0; k < NQ; k++) phi[k] = on ? r[VR_q + k] - x[X_YBAR + NP + k] : 0.0;
}

/* the commanded rate: the law's, or it through the first-order low-pass */
static void command(const ModelInstance *m, double qdot[NQ]) {
    const double *x = m->x;
    znn_law(m, x + X_PINV, qdot);
    double fc = m->r[VR_command_cutoff], h = x[X_H_CMD];
    if (fc == 0 || h == 0) return;
    double b = smoothing(h, 1.0 / (2.0 * M_PI * fc));
    for (int k = 0; k < NQ; k++) qdot[k] = x[X_QDOT_F + k] + b * (qdot[k] - x[X_QDOT_F + k]);
}

void model_outputs(ModelInstance *m) {
    double *r = m->r;
    const double *x = m->x, *J = x + X_J;
    double phi[NQ], z[NP], Jphi[NP];
    command(m, r + VR_qdot);
    for (int j = 0; j < NP; j++) r[VR_e + j] = r[VR_Pd + j] - r[VR_Pa + j];
    excursion(m, phi, z);
    controller_mat_vec(J, phi, Jphi);
    for (int j = 0; j < NP; j++) r[VR_eps + j] = (z[j] - Jphi[j]) / r[VR_highpass_time];
    memcpy(r + VR_J, J, sizeof(double) * N_J);
}

/* K = P phi / (1 + phi' P phi); J += (z - J phi) K'; P -= K (P phi)'; P += w_step I */
static void kalman_step(double *J, double *P, const double phi[NQ], const double z[NP],
                        double w_step) {
    double Pphi[NQ], K[NQ], Jphi[NP], s = 1.0;
    for (int i = 0; i < NQ; i++) {
        double acc = 0.0;
        for (int k = 0; k < NQ; k++) acc += P[NQ * i + k] * phi[k];
        Pphi[i] = acc;
    }
    for (int i = 0; i < NQ; i++) s += phi[i] * Pphi[i];
    for (int i = 0; i < NQ; i++) K[i] = Pphi[i] / s;
    controller_mat_vec(J, phi, Jphi);
    for (int j = 0; j < NP; j++)
        for (int k = 0; k < NQ; k++) J[NQ * j + k] += (z[j] - Jphi[j]) * K[k];
    for (int i = 0; i < NQ; i++)
        for (int k = 0; k < NQ; k++) P[NQ * i + k] -= K[i] * Pphi[k];
    for (int i = 0; i < NQ; i++)  /* symmetrise, as the Python: 0.5 (P + P') */
        for (int k = i + 1; k < NQ; k++) {
            double a = 0.5 * (P[NQ * i + k] + P[NQ * k + i]);
            P[NQ * i + k] = a;
            P[NQ * k + i] = a;
        }
    for (int i = 0; i < NQ; i++) P[NQ * i + i] += w_step;
}

int model_advance(ModelInstance *m, double h) {
    const double *r = m->r;
    double *x = m->x, fc = r[VR_command_cutoff];
    if (fc > 0 && !(fc < 0.5 / h)) {
        char a[PY_REPR_LEN], b[PY_REPR_LEN];
        m->error(m, "command_cutoff %s Hz must lie below the Nyquist frequency %g Hz of the "
                 "step h = %s s", py_repr(fc, a), 0.5 / h, py_repr(h, b));
        return 1;
    }
    double qdot_f[NQ];
    command(m, qdot_f);
    if (x[X_STARTED]) {
        double phi[NQ], z[NP];
        excursion(m, phi, z);
        if (m->i[VR_update_jacobian]) {
            double norm = 0.0, w_step = h * r[VR_drift];
            for (int k = 0; k < NQ; k++) norm += phi[k] * phi[k];
            if (sqrt(norm) >= r[VR_dq_min]) {
                kalman_step(x + X_J, x + X_P, phi, z, w_step);
                controller_update_pinv(m, m->x + X_J, m->x + X_PINV);
            } else {
                for (int i = 0; i < NQ; i++) x[X_P + NQ * i + i] += w_step;
            }
        }
        double a = smoothing(h, r[VR_highpass_time]);
        for (int j = 0; j < NP; j++) x[X_YBAR + j] += a * (r[VR_Pa + j] - x[X_YBAR + j]);
        for (int k = 0; k < NQ; k++)
            x[X_YBAR + NP + k] += a * (r[VR_q + k] - x[X_YBAR + NP + k]);
    } else {
        for (int j = 0; j < NP; j++) x[X_YBAR + j] = r[VR_Pa + j];
        for (int k = 0; k < NQ; k++) x[X_YBAR + NP + k] = r[VR_q + k];
    }
    x[X_STARTED] = 1.0;
    memcpy(x + X_QDOT_F, qdot_f, sizeof(double) * NQ);
    x[X_H_CMD] = h;
    return 0;
}
