/* CausalZnnController: the C twin of component.py and estimator.py. ZnnController's law
 * and guards (../znn/znn_law.h); the Eq. 26 update from the sampled y = [Pa, q]
 * (backward and second differences, optionally Butterworth low-passed first). See
 * README.md. No FMI code, no allocation. */
#include <math.h>
#include <string.h>

#include "model.h"
#include "CausalZnnController_ports.h"
#include "../znn/znn_law.h"

#define NY (NP + NQ)   /* one sample y = [Pa (5), q (6)] */
#define MAX_SECTIONS 4 /* filter_order <= 8 */
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* state: J (5x6), J^+ (6x5, kept with J), samples (0..2), y1, y2 (y_{k-1}, y_{k-2}), h1, h2
 * (s), filter_h (s, 0 until designed), zi_started, the filter delay line zi (sections x 2
 * x NY, DF-II transposed) and its sections (b0, b1, b2, a1, a2), designed for filter_h */
enum {
    X_J = 0, X_PINV = X_J + N_J, X_SAMPLES = X_PINV + N_J, X_Y1 = X_SAMPLES + 1,
    X_Y2 = X_Y1 + NY, X_H1 = X_Y2 + NY, X_H2, X_FILTER_H, X_ZI_STARTED, X_ZI, X_SOS = X_ZI + MAX_SECTIONS * 2 * NY,
    X_N = X_SOS + MAX_SECTIONS * 5
};
const size_t MODEL_N_STATE = X_N;

static int n_sections(const ModelInstance *m) { return (m->i[VR_filter_order] + 1) / 2; }

int model_check(ModelInstance *m) {
    (void)m;  /* every parameter range is declared on the ports: ports_check */
    return 0;
}

void model_init(ModelInstance *m) { controller_start(m, X_N, X_J, X_PINV); }

/* Butterworth low-pass of filter_order poles, -3 dB at filter_cutoff (Hz), for the
 * sample period h (s): scipy.signal.butter(order, cutoff, output='sos', fs=1/h), up to
 * how the gain is spread (here each section has unit DC gain) and the section order;
 * the same transfer function. Bilinear transform with the pre-warped analog cutoff w
 * (normalised as scipy does, fs = 2): analog poles w (-cos t -/+ j sin t) map to sections
 * (1 + 2 z^-1 + z^-2) w^2 / D / (1 + a1 z^-1 + a2 z^-2) with D = 16 + 8 w cos t + w^2. */
static int design(ModelInstance *m, double h) {
    double fc = m->r[VR_filter_cutoff];
    if (!(fc > 0 && fc < 0.5 / h)) {
        char a[PY_REPR_LEN], b[PY_REPR_LEN];
        m->error(m, "filter cutoff %s Hz must lie in (0, %g) Hz, below the Nyquist "
                 "frequency of the step h = %s s", py_repr(fc, a), 0.5 / h, py_repr(h, b));
        return 1;
    }
    int order = m->i[VR_filter_order];
    double wn = 2.0 * fc * h, w = 4.0 * tan(M_PI * wn / 2.0), w2 = w * w;
    double *sos = m->x + X_SOS;
    int s = 0;
    for (int k = order - 1; k > 0; k -= 2, s++) {  /* conjugate pairs, t = pi k / (2 order) */
        double c = cos(M_PI * k / (2.0 * order));
        double D = 16.0 + 8.0 * w * c + w2;
        double g = w2 / D;
        double *sec = sos + 5 * s;
        sec[0] = g; sec[1] = 2.0 * g; sec[2] = g;
        sec[3] = -2.0 * (16.0 - w2) / D;
        sec[4] = (16.0 - 8.0 * w * c + w2) / D;
    }
    if (order % 2) {  /* the real pole -w: (1 + z^-1) g / (1 - p z^-1), p = (4 - w)/(4 + w) */
        double *sec = sos + 5 * s;
        double g = w / (4.0 + w);
        sec[0] = g; sec[1] = g; sec[2] = 0.0;
        sec[3] = -(4.0 - w) / (4.0 + w);
        sec[4] = 0.0;
    }
    return 0;
}

/* The filter's delay line at the steady state of the constant input x0 (sosfilt_zi). */
static void filter_start(ModelInstance *m, const double *x0) {
    const double *sos = m->x + X_SOS;
    double *zi = m->x + X_ZI, scale = 1.0;
    for (int s = 0; s < n_sections(m); s++) {
        const double *c = sos + 5 * s;
        double gain = (c[0] + c[1] + c[2]) / (1.0 + c[3] + c[4]);
        double z1 = c[2] - c[4] * gain, z0 = c[1] - c[3] * gain + z1;
        for (int j = 0; j < NY; j++) {
            zi[(2 * s) * NY + j] = scale * z0 * x0[j];
            zi[(2 * s + 1) * NY + j] = scale * z1 * x0[j];
        }
        scale *= gain;
    }
    m->x[X_ZI_STARTED] = 1.0;
}

/* y_k: the raw sample, or it low-passed from the delay line zi (written to zf, which may
 * be zi itself to commit the step). */
static void sample(const ModelInstance *m, double y[NY], const double *zi, double *zf) {
    const double *r = m->r;
    for (int j = 0; j < NP; j++) y[j] = r[VR_Pa + j];
    for (int j = 0; j < NQ; j++) y[NP + j] = r[VR_q + j];
    if (!(r[VR_filter_cutoff] > 0)) return;
    const double *sos = m->x + X_SOS;
    for (int s = 0; s < n_sections(m); s++) {
        const double *c = sos + 5 * s;
        const double *z0 = zi + 2 * s * NY, *z1 = z0 + NY;
        double *f0 = zf + 2 * s * NY, *f1 = f0 + NY;
        for (int j = 0; j < NY; j++) {  /* DF-II transposed, as sosfilt */
            double xin = y[j], out = c[0] * xin + z0[j];
            double n0 = c[1] * xin - c[3] * out + z1[j];
            f1[j] = c[2] * xin - c[4] * out;
            f0[j] = n0;
            y[j] = out;
        }
    }
}

void model_outputs(ModelInstance *m) {
    double *r = m->r;
    const double *x = m->x, *J = x + X_J;
    znn_law(m, x + X_PINV, r + VR_qdot);
    for (int j = 0; j < NP; j++) r[VR_e + j] = r[VR_Pd + j] - r[VR_Pa + j];
    if (x[X_SAMPLES] >= 1) {
        double y[NY], zf[MAX_SECTIONS * 2 * NY], rate[NY], Jq[NP];
        sample(m, y, x + X_ZI, zf);
        for (int j = 0; j < NY; j++) rate[j] = (y[j] - x[X_Y1 + j]) / x[X_H1];
        controller_mat_vec(J, rate + NP, Jq);
        for (int j = 0; j < NP; j++) r[VR_eps + j] = rate[j] - Jq[j];
    } else {  /* one sample: no rate yet */
        for (int j = 0; j < NP; j++) r[VR_eps + j] = 0.0;
    }
    memcpy(r + VR_J, J, sizeof(double) * N_J);
}

int model_advance(ModelInstance *m, double h) {
    double *x = m->x;
    if (m->r[VR_filter_cutoff] > 0) {
        double fh = x[X_FILTER_H];
        if (fh == 0) {
            if (design(m, h)) return 1;
            x[X_FILTER_H] = h;
        } else if (fabs(h - fh) > 1e-9 * fh) {
            char a[PY_REPR_LEN], b[PY_REPR_LEN];
            m->error(m, "filter_cutoff > 0 needs a constant communication step: the low-pass "
                     "is designed for h = %s s, this step is %s s", py_repr(fh, a), py_repr(h, b));
            return 1;
        }
        if (!x[X_ZI_STARTED]) {
            double raw[NY];
            for (int j = 0; j < NP; j++) raw[j] = m->r[VR_Pa + j];
            for (int j = 0; j < NQ; j++) raw[NP + j] = m->r[VR_q + j];
            filter_start(m, raw);
        }
    }
    double y[NY];
    sample(m, y, x + X_ZI, x + X_ZI);  /* commits the delay line */
    if (m->i[VR_update_jacobian] && x[X_SAMPLES] >= 2) {
        double rate[NY], acc[NY], h1 = x[X_H1], h2 = x[X_H2];
        for (int j = 0; j < NY; j++) {
            double y1 = x[X_Y1 + j], y2 = x[X_Y2 + j];
            rate[j] = (y[j] - y1) / h1;
            acc[j] = 2.0 * ((y[j] - y1) / h1 - (y1 - y2) / h2) / (h1 + h2);
        }
        znn_eq26_step(m, x + X_J, h, rate, acc, rate + NP, acc + NP);
        controller_update_pinv(m, m->x + X_J, m->x + X_PINV);
    }
    if (x[X_SAMPLES] < 2) x[X_SAMPLES] += 1;
    memcpy(x + X_Y2, x + X_Y1, sizeof(double) * NY);
    memcpy(x + X_Y1, y, sizeof(double) * NY);
    x[X_H2] = x[X_H1];
    x[X_H1] = h;
    return 0;
}
