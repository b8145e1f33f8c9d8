/* CFmi3Arrays: an FMI 3.0 co-simulation test FMU of array variables.
 *
 * u (Float64[3], input) -> y = 2 u (Float64[3], output, direct feedthrough);
 * A (Float64[2][3], parameter) -> z = A u (Float64[2], output, direct feedthrough);
 * n (UInt64, structural parameter, 1..8) sizes x (Float64[n], output, no feedthrough):
 * each doStep adds h * (sum(u) + i) to x[i] (i = 1..n); total = sum(x) (output).
 * ticks (Int64, output) = offset (Int64, parameter) + the number of doSteps; the doStep
 * that makes that number equal to stop_after (UInt32, parameter, 0: never) sets
 * terminateSimulation.
 */
#include "fmi3_common.h"

#define INSTANTIATION_TOKEN "{6a1f3e2c-3b51-4f9a-9e0d-f3f3f3f30002}"
#define N_MAX 8

typedef struct {
    uint64_t n;
    double u[3], y[3], A[6], z[2], x[N_MAX], total;
    int64_t offset, ticks, k;
    uint32_t stop_after;
} Model;

#include "fmi3_common.c"

static const Var VARS[] = {
    {1, T_U64, offsetof(Model, n), 1, -1, 1, 1},
    {2, T_F64, offsetof(Model, u), 3, -1, 1, 0},
    {3, T_F64, offsetof(Model, y), 3, -1, 0, 0},
    {4, T_F64, offsetof(Model, A), 6, -1, 1, 0},
    {5, T_F64, offsetof(Model, z), 2, -1, 0, 0},
    {6, T_F64, offsetof(Model, x), 0, 1, 0, 0},
    {7, T_F64, offsetof(Model, total), 1, -1, 0, 0},
    {8, T_I64, offsetof(Model, offset), 1, -1, 1, 0},
    {9, T_I64, offsetof(Model, ticks), 1, -1, 0, 0},
    {10, T_U32, offsetof(Model, stop_after), 1, -1, 1, 0},
};

static const Var *model_vars(size_t *n) {
    *n = sizeof VARS / sizeof VARS[0];
    return VARS;
}

static void model_reset(Model *m) {
    *m = (Model){0};
    m->n = 3;
    m->u[0] = 1.0; m->u[1] = 2.0; m->u[2] = 3.0;
    m->A[0] = 1.0; m->A[4] = 1.0; m->A[5] = 0.5;
}

static void model_outputs(Model *m) {
    size_t n = m->n < N_MAX ? (size_t)m->n : N_MAX;
    for (int i = 0; i < 3; i++) m->y[i] = 2.0 * m->u[i];
    for (int r = 0; r < 2; r++) {
        m->z[r] = 0.0;
        for (int c = 0; c < 3; c++) m->z[r] += m->A[r * 3 + c] * m->u[c];
    }
    m->total = 0.0;
    for (size_t i = 0; i < n; i++) m->total += m->x[i];
    m->ticks = (int64_t)((uint64_t)m->offset + (uint64_t)m->k);
}

static int model_step(Instance *inst, double t, double h, bool *terminate) {
    (void)t;
    Model *m = &inst->m;
    *terminate = false;
    if (m->n < 1 || m->n > N_MAX) {
        logf_(inst, fmi3Error, "n = %llu is outside 1..%d", (unsigned long long)m->n, N_MAX);
        return -1;
    }
    double s = m->u[0] + m->u[1] + m->u[2];
    for (size_t i = 0; i < m->n; i++) m->x[i] += h * (s + (double)(i + 1));
    m->k++;
    *terminate = m->stop_after != 0 && m->k >= (int64_t)m->stop_after;
    return 0;
}
