/* Test-only host for ONE native model file (compiled together with it and its generated
 * ports header into a shared library): an instance with the start values, and the
 * model.h calls exposed to ctypes, without the FMI plumbing. PORTS_HEADER names the
 * header (-DPORTS_HEADER='"CabinRobot_ports.h"'). */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "model.h"
#include PORTS_HEADER

typedef struct {
    ModelInstance m;
    double r[N_VARS];
    int i[N_VARS];
    const char *s[N_VARS];
    char *owned[N_VARS];  /* strings set through drv_set_string */
    double *x;
    char errors[8192];    /* every m->error message, one per line */
} Driver;

static void on_error(ModelInstance *m, const char *fmt, ...) {
    Driver *d = (Driver *)m;
    size_t len = strlen(d->errors);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(d->errors + len, sizeof d->errors - len, fmt, ap);
    va_end(ap);
    len = strlen(d->errors);
    if (len + 1 < sizeof d->errors) strcat(d->errors, "\n");
}

Driver *drv_new(void) {
    Driver *d = calloc(1, sizeof *d);
    for (int k = 0; k < N_VARS; k++) {
        d->r[k] = START_REAL[k];
        d->i[k] = START_INT[k];
        d->s[k] = START_STRING[k];
    }
    d->x = calloc(MODEL_N_STATE ? MODEL_N_STATE : 1, sizeof(double));
    d->m.r = d->r;
    d->m.i = d->i;
    d->m.s = d->s;
    d->m.x = d->x;
    d->m.error = on_error;
    return d;
}

void drv_free(Driver *d) {
    if (d->m.release) d->m.release(&d->m);  /* what the model owns beyond its state */
    for (int k = 0; k < N_VARS; k++) free(d->owned[k]);
    free(d->x);
    free(d);
}

int drv_n_vars(void) { return N_VARS; }
int drv_n_state(void) { return (int)MODEL_N_STATE; }
double *drv_real(Driver *d) { return d->r; }
int *drv_int(Driver *d) { return d->i; }
double *drv_state(Driver *d) { return d->x; }
const char *drv_errors(Driver *d) { return d->errors; }
double drv_time(Driver *d) { return d->m.t; }
unsigned long long drv_step(Driver *d) { return d->m.step; }

void drv_set_string(Driver *d, int vr, const char *value) {
    free(d->owned[vr]);
    d->owned[vr] = strdup(value);
    d->s[vr] = d->owned[vr];
}

int drv_check(Driver *d) {
    d->errors[0] = '\0';
    return parameters_check(&d->m);
}

void drv_init(Driver *d) { model_init(&d->m); }
void drv_outputs(Driver *d) { model_outputs(&d->m); }

int drv_advance(Driver *d, double h) {
    int rc = model_advance(&d->m, h);
    d->m.t += h;
    d->m.step++;
    return rc;
}

static double now_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec * 1e9 + t.tv_nsec;
}

/* ns per call: model_outputs alone (n calls, state held), and one step = model_outputs +
 * model_advance (n steps of h, the model's own state evolves, inputs held). */
void drv_bench(Driver *d, int n, double h, double *ns_outputs, double *ns_step) {
    double a = now_ns();
    for (int k = 0; k < n; k++) model_outputs(&d->m);
    double b = now_ns();
    for (int k = 0; k < n; k++) {
        model_outputs(&d->m);
        model_advance(&d->m, h);
        d->m.t += h;
        d->m.step++;
    }
    double c = now_ns();
    *ns_outputs = (b - a) / n;
    *ns_step = (c - b) / n;
}
