/* The plan's per-tick sequence for a block of ticks, in C (orchestrator/cosim/kernel.py).
 *
 * It calls each FMU's fmi2Set/Get and fmi2DoStep through the function pointers the
 * Python side loaded, in the plan's order, on the same row as the Python executor, and
 * returns at the end of the block or at the first call whose status fails (above
 * fmi2Warning, as the choke point) or the first screen that finds a non-finite value:
 * the Python side then reports it through the unit's choke point. No Python C-API: it is
 * loaded with ctypes and releases nothing but what it is given.
 *
 * FMI 3 units: a GET3/SET3 op is one fmi3Get<T>/fmi3Set<T> call on whole arrays (`nvr`
 * value references from `vr3`, `n_values` values in the op's own typed buffer at `buf`),
 * each slot at its position `pos` among the values; fmi3DoStep's flags are written where
 * the unit keeps them, and a step that asks to terminate or returns early ends the block
 * as a failing status does. An Int64/UInt64 value beyond 2^53 ends it as INEXACT.
 */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <time.h>

typedef int (*get_real_f)(void *, const uint32_t *, size_t, double *);
typedef int (*set_real_f)(void *, const uint32_t *, size_t, const double *);
typedef int (*get_int_f)(void *, const uint32_t *, size_t, int32_t *);
typedef int (*set_int_f)(void *, const uint32_t *, size_t, const int32_t *);
typedef int (*do_step_f)(void *, double, double, int);
typedef int (*values3_f)(void *, const uint32_t *, size_t, void *, size_t);
typedef int (*do_step3_f)(void *, double, double, bool, bool *, bool *, bool *, double *);

/* op kinds, and the FMI functions timed per unit (kernel.py has the same numbers) */
enum { GET_REAL, GET_INT, GET_BOOL, SET_REAL, SET_INT, SET_BOOL, SCREEN, GET3, SET3 };
/* FMI 3 value types (kernel.py: ELEMS) */
enum { E_F64, E_F32, E_I8, E_U8, E_I16, E_U16, E_I32, E_U32, E_I64, E_U64, E_BOOL };
enum { F_DO_STEP, F_GET_REAL, F_SET_REAL, F_GET_INT, F_SET_INT, F_GET_BOOL, F_SET_BOOL, N_F };
static const int FN_OF[] = {F_GET_REAL, F_GET_INT, F_GET_BOOL, F_SET_REAL, F_SET_INT,
                            F_SET_BOOL, 0, F_GET_REAL, F_SET_REAL};

typedef struct {
    int32_t kind, unit, n, first;   /* first: into vrs, slots and pos */
    int32_t elem, nvr, vr3, n_values; /* FMI 3 only: value type, vrs at vr3, values */
    int64_t buf;                    /* FMI 3 only: byte offset of its values in hold */
    void *fn;                       /* FMI 3 only: fmi3Get<T> or fmi3Set<T> */
} op_t;

typedef struct {
    void *component;
    void *fn[N_F];
    const int64_t *log_seq;  /* the unit's count of log messages, for the choke point */
    int32_t fmi3;            /* fn[F_DO_STEP] is fmi3DoStep, its flags go to flags3 */
    bool *flags3;            /* eventHandlingNeeded, terminateSimulation, earlyReturn */
    double *last3;           /* lastSuccessfulTime */
} unit_t;

typedef struct {
    int32_t n_signals, n_ops, n_delayed, n_steps;
    const unit_t *units;
    const op_t *ops, *delayed;
    const uint32_t *vrs;
    const int64_t *slots;
    const int32_t *steps;    /* unit per doStep, in order */
    const uint32_t *vr3;     /* FMI 3 ops' distinct value references */
    const int64_t *pos;      /* FMI 3 ops: per slot, its place among the op's values */
    unsigned char *hold;     /* FMI 3 ops' typed values */
    double *cur;             /* the tick's row (shared with the Python executor) */
    double *scratch;         /* as long as the longest call */
    int32_t *ints;
    int64_t *ns;             /* [unit * N_F + function] += ns * weight on timed ticks */
} plan_t;

enum { DONE, FAILED_STATUS, NON_FINITE, STEP_FLAGS, INEXACT };
enum { IN_DELAYED, IN_SEQUENCE, IN_STEP };

typedef struct {
    int32_t result, phase, index, status;
    int64_t mark, ticks_recorded, ticks_stepped;
} outcome_t;

static int64_t now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

static double load(int elem, const unsigned char *b, int64_t i) {
    switch (elem) {
    case E_F64: return ((const double *)b)[i];
    case E_F32: return (double)((const float *)b)[i];
    case E_I8: return (double)((const int8_t *)b)[i];
    case E_U8: return (double)((const uint8_t *)b)[i];
    case E_I16: return (double)((const int16_t *)b)[i];
    case E_U16: return (double)((const uint16_t *)b)[i];
    case E_I32: return (double)((const int32_t *)b)[i];
    case E_U32: return (double)((const uint32_t *)b)[i];
    case E_I64: return (double)((const int64_t *)b)[i];
    case E_U64: return (double)((const uint64_t *)b)[i];
    default: return ((const bool *)b)[i] ? 1.0 : 0.0;
    }
}

static void store(int elem, unsigned char *b, int64_t i, double v) {
    switch (elem) {
    case E_F64: ((double *)b)[i] = v; break;
    case E_F32: ((float *)b)[i] = (float)v; break;
    case E_I8: ((int8_t *)b)[i] = (int8_t)v; break;
    case E_U8: ((uint8_t *)b)[i] = (uint8_t)v; break;
    case E_I16: ((int16_t *)b)[i] = (int16_t)v; break;
    case E_U16: ((uint16_t *)b)[i] = (uint16_t)v; break;
    case E_I32: ((int32_t *)b)[i] = (int32_t)v; break;
    case E_U32: ((uint32_t *)b)[i] = (uint32_t)v; break;
    case E_I64: ((int64_t *)b)[i] = (int64_t)v; break;
    case E_U64: ((uint64_t *)b)[i] = (uint64_t)v; break;
    default: ((bool *)b)[i] = v != 0.0; break;
    }
}

#define EXACT_LIMIT 9007199254740992LL /* 2^53 */

/* One get or set (not a screen) on `row`; returns the FMI status, or -1 when an Int64 or
 * UInt64 value read does not fit the row exactly. */
static int call(const plan_t *p, const op_t *op, const double *from, int64_t weight) {
    const unit_t *u = &p->units[op->unit];
    const uint32_t *vr = p->vrs + op->first;
    const int64_t *slot = p->slots + op->first;
    size_t n = (size_t)op->n;
    int status = 0;
    int64_t t0 = weight ? now_ns() : 0;
    switch (op->kind) {
    case GET_REAL:
        status = ((get_real_f)u->fn[F_GET_REAL])(u->component, vr, n, p->scratch);
        for (size_t k = 0; k < n; k++) p->cur[slot[k]] = p->scratch[k];
        break;
    case GET_INT:
    case GET_BOOL:
        status = ((get_int_f)u->fn[op->kind == GET_INT ? F_GET_INT : F_GET_BOOL])(
            u->component, vr, n, p->ints);
        for (size_t k = 0; k < n; k++) p->cur[slot[k]] = (double)p->ints[k];
        break;
    case SET_REAL:
        for (size_t k = 0; k < n; k++) p->scratch[k] = from[slot[k]];
        status = ((set_real_f)u->fn[F_SET_REAL])(u->component, vr, n, p->scratch);
        break;
    case SET_INT:
        for (size_t k = 0; k < n; k++) p->ints[k] = (int32_t)from[slot[k]];
        status = ((set_int_f)u->fn[F_SET_INT])(u->component, vr, n, p->ints);
        break;
    case SET_BOOL:
        for (size_t k = 0; k < n; k++) p->ints[k] = from[slot[k]] != 0.0;
        status = ((set_int_f)u->fn[F_SET_BOOL])(u->component, vr, n, p->ints);
        break;
    case GET3: {
        unsigned char *b = p->hold + op->buf;
        const int64_t *pos = p->pos + op->first;
        status = ((values3_f)op->fn)(u->component, p->vr3 + op->vr3, (size_t)op->nvr, b,
                                     (size_t)op->n_values);
        if (status > 1) break;
        for (size_t k = 0; k < n; k++) {
            /* compared as integers: the nearest double of 2^53 + 1 is 2^53 */
            int64_t i64 = op->elem == E_I64 ? ((const int64_t *)b)[pos[k]] : 0;
            if ((op->elem == E_I64 && (i64 > EXACT_LIMIT || i64 < -EXACT_LIMIT)) ||
                (op->elem == E_U64 && ((const uint64_t *)b)[pos[k]] > EXACT_LIMIT)) {
                status = -1;
                break;
            }
            p->cur[slot[k]] = load(op->elem, b, pos[k]);
        }
        break;
    }
    case SET3: {
        unsigned char *b = p->hold + op->buf;
        const int64_t *pos = p->pos + op->first;
        for (size_t k = 0; k < n; k++) store(op->elem, b, pos[k], from[slot[k]]);
        status = ((values3_f)op->fn)(u->component, p->vr3 + op->vr3, (size_t)op->nvr, b,
                                     (size_t)op->n_values);
        break;
    }
    }
    if (weight) p->ns[op->unit * N_F + FN_OF[op->kind]] += (now_ns() - t0) * weight;
    return status;
}

static int fail(outcome_t *out, int result, int phase, int index, int status, int64_t mark) {
    out->result = result;
    out->phase = phase;
    out->index = index;
    out->status = status;
    out->mark = mark;
    return result;
}

/* Ticks first .. first + n - 1: delayed sets (from the previous row: `prev` for the
 * first), the sequence, the row into rows[i], doStep on every unit. `timed` (ascending)
 * and `weights`: the ticks whose calls are timed, and what each counts for. */
int znn_run_block(const plan_t *p, int64_t first, int64_t n, double *rows,
                  const double *prev, double start, double h, const int64_t *timed,
                  const int64_t *weights, int64_t n_timed, outcome_t *out) {
    int64_t next = 0;
    size_t width = (size_t)p->n_signals;
    out->result = DONE;
    for (int64_t i = 0; i < n; i++) {
        int64_t tick = first + i;
        double t = start + (double)tick * h; /* as Master.time() */
        while (next < n_timed && timed[next] < tick) next++;
        int64_t w = next < n_timed && timed[next] == tick ? weights[next] : 0;
        const double *before = i == 0 ? prev : rows + (size_t)(i - 1) * width;
        if (tick > 0 && before != NULL) {
            for (int32_t j = 0; j < p->n_delayed; j++) {
                const op_t *op = &p->delayed[j];
                int64_t mark = *p->units[op->unit].log_seq;
                int status = call(p, op, before, w);
                if (status > 1) return fail(out, FAILED_STATUS, IN_DELAYED, j, status, mark);
            }
        }
        for (int32_t j = 0; j < p->n_ops; j++) {
            const op_t *op = &p->ops[j];
            if (op->kind == SCREEN) {
                for (size_t k = 0; k < width; k++)
                    if (!isfinite(p->cur[k])) return fail(out, NON_FINITE, IN_SEQUENCE, j, 0, 0);
                continue;
            }
            int64_t mark = *p->units[op->unit].log_seq;
            int status = call(p, op, p->cur, w);
            if (status < 0) return fail(out, INEXACT, IN_SEQUENCE, j, 0, mark);
            if (status > 1) return fail(out, FAILED_STATUS, IN_SEQUENCE, j, status, mark);
        }
        memcpy(rows + (size_t)i * width, p->cur, width * sizeof(double));
        out->ticks_recorded = tick + 1;
        for (int32_t j = 0; j < p->n_steps; j++) {
            const unit_t *u = &p->units[p->steps[j]];
            int64_t mark = *u->log_seq;
            int64_t t0 = w ? now_ns() : 0;
            int status;
            if (u->fmi3) {
                bool *f = u->flags3;
                f[1] = f[2] = false;
                status = ((do_step3_f)u->fn[F_DO_STEP])(u->component, t, h, true, &f[0], &f[1],
                                                        &f[2], u->last3);
            } else {
                status = ((do_step_f)u->fn[F_DO_STEP])(u->component, t, h, 1);
            }
            if (w) p->ns[p->steps[j] * N_F + F_DO_STEP] += (now_ns() - t0) * w;
            if (status > 1) return fail(out, FAILED_STATUS, IN_STEP, j, status, mark);
            if (u->fmi3 && (u->flags3[1] || u->flags3[2]))  /* terminate, early return */
                return fail(out, STEP_FLAGS, IN_STEP, j, status, mark);
        }
        out->ticks_stepped = tick + 1;
    }
    return DONE;
}
