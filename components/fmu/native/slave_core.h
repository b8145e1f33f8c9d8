/* What the FMI 2.0 and FMI 3.0 plumbing (fmi2_slave.c, fmi3_slave.c) share: the instance,
 * the value arrays, the mode checks, logging, stepping and the FMU state (see model.h).
 *
 * Included once by each version file, which first defines
 *   SLAVE_FMI            the function prefix in messages ("fmi2" or "fmi3")
 *   SLAVE_LOGGER_FIELDS  its logger's fields inside Slave
 *   SLAVE_TYPE_NAMES     the names of Real, Integer, Boolean, String in that version
 * and afterwards defines slave_emit (hand one message to its logger). Status codes are
 * the ones both versions number alike: 0 OK, 2 Discard, 3 Error.
 *
 * - Values live in arrays indexed by flat value reference (one per element, as in
 *   model.h); strings are owned copies.
 * - Outputs are lazy: a set marks them dirty and the next get of an output recomputes
 *   them (model_outputs) for the current inputs at the current time.
 * - A step (t, h) advances the state (model_advance), then sets the time to t + h (the
 *   master passes t = t0 + k h from integer ticks, so time never accumulates rounding),
 *   and counts the step (the noise counter).
 * - Every error is logged with its reason, also with debug logging off. Invalid
 *   parameters give Error (never Fatal) and one message per problem.
 * - FMU state: a plain binary layout (below), validated field by field when read back.
 */
#ifndef ZNN_SLAVE_CORE_H
#define ZNN_SLAVE_CORE_H

#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"
#include "ports.h"

enum { ST_OK = 0, ST_DISCARD = 2, ST_ERROR = 3 };
enum { KIND_INPUT = 0, KIND_OUTPUT = 1, KIND_PARAMETER = 2 };
enum { TYPE_REAL = 0, TYPE_INTEGER = 1, TYPE_BOOLEAN = 2, TYPE_STRING = 3 };
enum Mode { MODE_INSTANTIATED = 1, MODE_INIT = 2, MODE_STEP = 3, MODE_TERMINATED = 4,
            MODE_FAILED = 5 };

static const char *const MODE_NAME[] = {"?", "instantiated", "initialization mode",
                                        "step mode", "terminated", "failed"};
static const char *const TYPE_NAME[] = SLAVE_TYPE_NAMES;

typedef struct {
    ModelInstance m;
    SLAVE_LOGGER_FIELDS
    char *name;
    int logging_on;
    int mode;
    int dirty;            /* outputs need model_outputs before a read */
    double r[N_VARS];
    int i[N_VARS];
    const char *s[N_VARS];
} Slave;

static void slave_emit(Slave *sl, int status, const char *category, const char *text);

/* --- logging ------------------------------------------------------------------------- */
static void vlog(Slave *sl, int status, const char *category, const char *fmt, va_list ap)
{
    char text[1024];
    vsnprintf(text, sizeof text, fmt, ap);
    slave_emit(sl, status, category, text);
}

/* errors always reach the logger, debug logging or not */
static void log_error(Slave *sl, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog(sl, ST_ERROR, "logStatusError", fmt, ap);
    va_end(ap);
}

static void log_call(Slave *sl, const char *fmt, ...)
{
    if (!sl->logging_on) return;
    va_list ap;
    va_start(ap, fmt);
    vlog(sl, ST_OK, "logCalls", fmt, ap);
    va_end(ap);
}

static void model_error(ModelInstance *m, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog((Slave *)m->plumbing, ST_ERROR, "logStatusError", fmt, ap);
    va_end(ap);
}

/* 0 when every category is one we log (the names in the modelDescription) */
static int check_categories(Slave *sl, const char *fn, size_t n, const char *const cats[])
{
    for (size_t k = 0; k < n; k++) {
        const char *cat = cats ? cats[k] : NULL;
        if (!cat || (strcmp(cat, "logCalls") && strcmp(cat, "logStatusError"))) {
            log_error(sl, "%s: unknown log category '%s' (known: logCalls, logStatusError)",
                      fn, cat ? cat : "(null)");
            return 1;
        }
    }
    return 0;
}

/* --- instance ------------------------------------------------------------------------ */
static char *copy_string(const char *text)
{
    size_t n = strlen(text ? text : "");
    char *c = (char *)malloc(n + 1);
    if (c) memcpy(c, text ? text : "", n + 1);
    return c;
}

static void free_strings(Slave *sl)
{
    for (int vr = 0; vr < N_VARS; vr++) {
        free((void *)sl->s[vr]);
        sl->s[vr] = NULL;
    }
}

/* start values into the arrays; 0 on success */
static int load_start(Slave *sl)
{
    free_strings(sl);
    for (int vr = 0; vr < N_VARS; vr++) {
        sl->r[vr] = START_REAL[vr];
        sl->i[vr] = START_INT[vr];
        if (VAR_TYPE[vr] == TYPE_STRING && !(sl->s[vr] = copy_string(START_STRING[vr])))
            return 1;
    }
    if (MODEL_N_STATE) memset(sl->m.x, 0, MODEL_N_STATE * sizeof(double));
    sl->m.t = 0.0;
    sl->m.step = 0;
    sl->m.terminate = 0;
    sl->dirty = 1;
    return 0;
}

/* A new instance in MODE_INSTANTIATED with the start values, or NULL (out of memory).
 * The caller fills in its logger fields first through `sl` in `setup`. */
static Slave *slave_new(const char *name, int logging_on, void (*setup)(Slave *, void *),
                        void *arg)
{
    Slave *sl = (Slave *)calloc(1, sizeof(Slave));
    double *x = (double *)calloc(MODEL_N_STATE ? MODEL_N_STATE : 1, sizeof(double));
    char *copy = copy_string(name);
    if (!sl || !x || !copy) {
        free(sl);
        free(x);
        free(copy);
        return NULL;
    }
    setup(sl, arg);
    sl->name = copy;
    sl->logging_on = logging_on;
    sl->m.r = sl->r;
    sl->m.i = sl->i;
    sl->m.s = sl->s;
    sl->m.x = x;
    sl->m.error = model_error;
    sl->m.plumbing = sl;
    if (load_start(sl)) {
        free_strings(sl);
        free(x);
        free(copy);
        free(sl);
        return NULL;
    }
    sl->mode = MODE_INSTANTIATED;
    log_call(sl, SLAVE_FMI "Instantiate: %s (%s)", MODEL_IDENTIFIER, MODEL_GUID);
    return sl;
}

static void slave_free(Slave *sl)
{
    if (!sl) return;
    if (sl->m.release) sl->m.release(&sl->m);
    free_strings(sl);
    free(sl->m.x);
    free(sl->name);
    free(sl);
}

/* 0 when the instance may take `what` in its current mode (mask of allowed modes) */
static int check_mode(Slave *sl, const char *what, unsigned allowed)
{
    if (allowed & (1u << sl->mode)) return 0;
    log_error(sl, "%s: not allowed in %s", what, MODE_NAME[sl->mode]);
    return 1;
}

#define M(mode) (1u << (mode))
#define ANY_LIVE (M(MODE_INSTANTIATED) | M(MODE_INIT) | M(MODE_STEP))

/* compute the outputs if inputs changed; in initialization mode from the initial state */
static int refresh(Slave *sl)
{
    if (!sl->dirty) return 0;
    if (sl->mode == MODE_INSTANTIATED || sl->mode == MODE_INIT) {
        if (model_check(&sl->m) != 0) {
            log_error(sl, "outputs not available: invalid parameters (see above)");
            return 1;
        }
        model_init(&sl->m);
    }
    model_outputs(&sl->m);
    sl->dirty = 0;
    return 0;
}

/* check a flat value reference `vr` (named `shown` to the user) for a get (set = 0) or
 * set (set = 1) of type `type` */
static int check_vr(Slave *sl, const char *fn, unsigned vr, unsigned shown, int type, int set)
{
    if (vr >= (unsigned)N_VARS) {
        log_error(sl, "%s: unknown value reference %u (the model has %d)", fn, shown, N_VARS);
        return 1;
    }
    if (VAR_TYPE[vr] != type) {
        log_error(sl, "%s: value reference %u is a %s variable, not %s", fn, shown,
                  TYPE_NAME[VAR_TYPE[vr]], TYPE_NAME[type]);
        return 1;
    }
    if (!set) return 0;
    if (VAR_KIND[vr] == KIND_OUTPUT) {
        log_error(sl, "%s: value reference %u is an output and cannot be set", fn, shown);
        return 1;
    }
    if (VAR_KIND[vr] == KIND_PARAMETER && sl->mode == MODE_STEP) {
        log_error(sl, "%s: value reference %u is a fixed parameter; set it before "
                  SLAVE_FMI "ExitInitializationMode", fn, shown);
        return 1;
    }
    return 0;
}

/* common front of every get (set = 0) or set (set = 1): mode and array arguments */
static int check_access(Slave *sl, const char *fn, const void *vr, size_t nvr,
                        const void *value, int set)
{
    if (check_mode(sl, fn, set ? ANY_LIVE : ANY_LIVE | M(MODE_TERMINATED))) return 1;
    if (nvr > 0 && (!vr || !value)) {
        log_error(sl, "%s: NULL value reference or value array", fn);
        return 1;
    }
    return 0;
}

/* a copy of `text` into the string slot `vr` (0, or 1 after logging) */
static int store_string(Slave *sl, const char *fn, unsigned vr, const char *text)
{
    char *copy = copy_string(text);
    if (!copy) {
        log_error(sl, "%s: out of memory", fn);
        return 1;
    }
    free((void *)sl->s[vr]);
    sl->s[vr] = copy;
    return 0;
}

/* --- life cycle ---------------------------------------------------------------------- */
/* the experiment's start time (s), once the stop time is known to lie after it */
static int core_setup(Slave *sl, const char *fn, double start_time, int stop_defined,
                      double stop_time)
{
    if (stop_defined && stop_time < start_time) {
        log_error(sl, "%s: stop time %g s is before the start time %g s", fn, stop_time,
                  start_time);
        return ST_ERROR;
    }
    sl->m.t = start_time;
    sl->dirty = 1;
    return ST_OK;
}

static int core_exit_init(Slave *sl)
{
    const char *fn = SLAVE_FMI "ExitInitializationMode";
    if (check_mode(sl, fn, M(MODE_INIT))) return ST_ERROR;
    int problems = model_check(&sl->m);
    if (problems) {
        log_error(sl, "%s: %d invalid parameter value%s (see above)", fn, problems,
                  problems == 1 ? "" : "s");
        return ST_ERROR;  /* still in initialization mode: the host may correct them */
    }
    model_init(&sl->m);
    sl->m.step = 0;
    sl->dirty = 1;
    sl->mode = MODE_STEP;
    return ST_OK;
}

static int core_terminate(Slave *sl)
{
    if (check_mode(sl, SLAVE_FMI "Terminate", M(MODE_STEP))) return ST_ERROR;
    sl->mode = MODE_TERMINATED;
    return ST_OK;
}

static int core_reset(Slave *sl)
{
    if (load_start(sl)) {
        log_error(sl, SLAVE_FMI "Reset: out of memory");
        sl->mode = MODE_FAILED;
        return ST_ERROR;
    }
    sl->mode = MODE_INSTANTIATED;
    return ST_OK;
}

/* One communication step from t by h. ST_OK with sl->m.terminate set when the model asked
 * to end the simulation (the step itself completed). */
static int core_do_step(Slave *sl, double t, double h)
{
    const char *fn = SLAVE_FMI "DoStep";
    if (check_mode(sl, fn, M(MODE_STEP))) return ST_ERROR;
    if (sl->m.terminate) {
        log_error(sl, "%s: the model ended the simulation at t = %.17g s", fn, sl->m.t);
        return ST_ERROR;
    }
    if (!(h > 0.0)) {
        log_error(sl, "%s: step size %g s must be > 0", fn, h);
        return ST_ERROR;
    }
    double tol = 1e-9 * (1.0 + (sl->m.t < 0 ? -sl->m.t : sl->m.t));
    if (t - sl->m.t > tol || sl->m.t - t > tol) {
        log_error(sl, "%s: communication point %.17g s differs from the FMU's time %.17g s",
                  fn, t, sl->m.t);
        return ST_ERROR;
    }
    sl->m.t = t;
    if (model_advance(&sl->m, h) != 0) {
        log_error(sl, "%s: the step from t = %.17g s by h = %g s failed (see above); only "
                  SLAVE_FMI "Reset or " SLAVE_FMI "FreeInstance from here", fn, t, h);
        sl->mode = MODE_FAILED;
        return ST_ERROR;
    }
    sl->m.t = t + h;
    sl->m.step++;
    sl->dirty = 1;
    return ST_OK;
}

/* --- FMU state ----------------------------------------------------------------------- *
 * An FMU state is a heap blob in the serialized layout, so Get/Set and
 * Serialize/Deserialize share one writer and one validating reader. Layout (native byte
 * order, no padding, every field in this order; the same in both FMI versions):
 *   char     magic[8]     "ZNNFMUS\0"
 *   uint32   version      STATE_VERSION
 *   uint32   byte_order   0x01020304 (refuses a blob from an other-endian machine)
 *   uint32   guid_len     then guid_len bytes of MODEL_GUID (no terminator)
 *   uint32   n_vars       N_VARS
 *   uint32   n_state      MODEL_N_STATE
 *   uint32   mode         MODE_INIT or MODE_STEP (or MODE_INSTANTIATED)
 *   double   t            s
 *   uint64   step
 *   double   r[n_vars]
 *   int32    i[n_vars]
 *   per String variable, in value-reference order: uint32 len, then len bytes
 *   double   x[n_state]
 *   uint64   total        the blob's size in bytes, a last consistency check
 */
#define STATE_MAGIC "ZNNFMUS"
#define STATE_VERSION 1u
#define BYTE_ORDER_MARK 0x01020304u

typedef struct { unsigned char *p; size_t n, cap; } Writer;

static int put(Writer *w, const void *data, size_t n)
{
    if (w->n + n > w->cap) {
        size_t cap = w->cap ? w->cap * 2 : 256;
        while (cap < w->n + n) cap *= 2;
        unsigned char *p = (unsigned char *)realloc(w->p, cap);
        if (!p) return 1;
        w->p = p;
        w->cap = cap;
    }
    memcpy(w->p + w->n, data, n);
    w->n += n;
    return 0;
}

static int put_u32(Writer *w, uint32_t v) { return put(w, &v, sizeof v); }

static unsigned char *write_state(Slave *sl, size_t *size)
{
    Writer w = {NULL, 0, 0};
    uint32_t glen = (uint32_t)strlen(MODEL_GUID);
    uint64_t step = sl->m.step;
    int err = put(&w, STATE_MAGIC, 8) || put_u32(&w, STATE_VERSION) ||
              put_u32(&w, BYTE_ORDER_MARK) || put_u32(&w, glen) ||
              put(&w, MODEL_GUID, glen) || put_u32(&w, N_VARS) ||
              put_u32(&w, (uint32_t)MODEL_N_STATE) || put_u32(&w, (uint32_t)sl->mode) ||
              put(&w, &sl->m.t, sizeof(double)) || put(&w, &step, sizeof step) ||
              put(&w, sl->r, sizeof sl->r);
    for (int vr = 0; !err && vr < N_VARS; vr++) {
        int32_t v = sl->i[vr];
        err = put(&w, &v, sizeof v);
    }
    for (int vr = 0; !err && vr < N_VARS; vr++) {
        if (VAR_TYPE[vr] != TYPE_STRING) continue;
        uint32_t len = (uint32_t)strlen(sl->s[vr]);
        err = put_u32(&w, len) || put(&w, sl->s[vr], len);
    }
    if (!err && MODEL_N_STATE) err = put(&w, sl->m.x, MODEL_N_STATE * sizeof(double));
    uint64_t total = (uint64_t)w.n + sizeof(uint64_t);
    if (!err) err = put(&w, &total, sizeof total);
    if (err) {
        free(w.p);
        return NULL;
    }
    *size = w.n;
    return w.p;
}

typedef struct { const unsigned char *p; size_t n, at; } Reader;

static int take(Reader *rd, void *out, size_t n)
{
    if (n > rd->n - rd->at) return 1;
    memcpy(out, rd->p + rd->at, n);
    rd->at += n;
    return 0;
}

/* Validate a blob completely; when `apply` is set, load it into the instance. On a problem
 * logs the reason and returns 1 (the instance is untouched). */
static int read_state(Slave *sl, const unsigned char *data, size_t size, int apply,
                      const char *fn)
{
    Reader rd = {data, size, 0};
    char magic[8];
    uint32_t version, order, glen, n_vars, n_state, mode, len;
    uint64_t step, total;
    double t;
    const char *why = NULL;
    if (!data) why = "no data";
    else if (take(&rd, magic, 8) || memcmp(magic, STATE_MAGIC, 8) != 0)
        why = "not a znn-cosim FMU state (bad magic)";
    else if (take(&rd, &version, 4) || version != STATE_VERSION)
        why = "unsupported state layout version";
    else if (take(&rd, &order, 4) || order != BYTE_ORDER_MARK)
        why = "byte order differs from this machine's";
    else if (take(&rd, &glen, 4) || glen != strlen(MODEL_GUID) || glen > size - rd.at ||
             memcmp(data + rd.at, MODEL_GUID, glen) != 0)
        why = "the state belongs to another model (GUID differs)";
    else if ((rd.at += glen, take(&rd, &n_vars, 4)) || n_vars != (uint32_t)N_VARS ||
             take(&rd, &n_state, 4) || n_state != (uint32_t)MODEL_N_STATE)
        why = "variable or state count differs from this model's";
    else if (take(&rd, &mode, 4) ||
             (mode != MODE_INSTANTIATED && mode != MODE_INIT && mode != MODE_STEP))
        why = "invalid mode";
    else if (take(&rd, &t, 8) || take(&rd, &step, 8))
        why = "truncated";
    if (why) {
        log_error(sl, "%s: state refused (%zu bytes): %s", fn, size, why);
        return 1;
    }
    size_t values_at = rd.at;
    size_t fixed = sizeof(double) * N_VARS + sizeof(int32_t) * N_VARS;
    if (fixed > size - rd.at) {
        log_error(sl, "%s: state refused (%zu bytes): truncated values", fn, size);
        return 1;
    }
    rd.at += fixed;
    size_t strings_at = rd.at;
    for (int vr = 0; vr < N_VARS; vr++) {
        if (VAR_TYPE[vr] != TYPE_STRING) continue;
        if (take(&rd, &len, 4) || len > size - rd.at || memchr(data + rd.at, 0, len)) {
            log_error(sl, "%s: state refused (%zu bytes): bad string for value reference %d",
                      fn, size, vr);
            return 1;
        }
        rd.at += len;
    }
    size_t x_at = rd.at;
    if (MODEL_N_STATE * sizeof(double) > size - rd.at) {
        log_error(sl, "%s: state refused (%zu bytes): truncated model state", fn, size);
        return 1;
    }
    rd.at += MODEL_N_STATE * sizeof(double);
    if (take(&rd, &total, 8) || total != (uint64_t)size || rd.at != size) {
        log_error(sl, "%s: state refused (%zu bytes): size does not match its contents", fn,
                  size);
        return 1;
    }
    if (!apply) return 0;
    /* all checks passed: copy the strings first (the only step that can fail) */
    const char *strings[N_VARS > 0 ? N_VARS : 1] = {0};
    rd.at = strings_at;
    for (int vr = 0; vr < N_VARS; vr++) {
        if (VAR_TYPE[vr] != TYPE_STRING) continue;
        take(&rd, &len, 4);
        char *copy = (char *)malloc((size_t)len + 1);
        if (!copy) {
            for (int k = 0; k < vr; k++) free((void *)strings[k]);
            log_error(sl, "%s: out of memory", fn);
            return 1;
        }
        memcpy(copy, data + rd.at, len);
        copy[len] = '\0';
        strings[vr] = copy;
        rd.at += len;
    }
    free_strings(sl);
    for (int vr = 0; vr < N_VARS; vr++) sl->s[vr] = strings[vr];
    memcpy(sl->r, data + values_at, sizeof sl->r);
    for (int vr = 0; vr < N_VARS; vr++) {
        int32_t v;
        memcpy(&v, data + values_at + sizeof sl->r + sizeof v * (size_t)vr, sizeof v);
        sl->i[vr] = v;
    }
    if (MODEL_N_STATE) memcpy(sl->m.x, data + x_at, MODEL_N_STATE * sizeof(double));
    sl->m.t = t;
    sl->m.step = step;
    sl->m.terminate = 0;
    sl->mode = (int)mode;
    sl->dirty = 1;
    return 0;
}

typedef struct { size_t size; unsigned char data[]; } StateBlob;

static StateBlob *blob_of(Slave *sl)
{
    size_t size;
    unsigned char *data = write_state(sl, &size);
    StateBlob *b = data ? (StateBlob *)malloc(sizeof(StateBlob) + size) : NULL;
    if (b) {
        b->size = size;
        memcpy(b->data, data, size);
    }
    free(data);
    return b;
}

/* `*state` becomes the instance's current state; a state passed back in is overwritten */
static int core_get_state(Slave *sl, const char *fn, void **state)
{
    if (check_mode(sl, fn, ANY_LIVE)) return ST_ERROR;
    if (!state) {
        log_error(sl, "%s: NULL state pointer", fn);
        return ST_ERROR;
    }
    StateBlob *b = blob_of(sl);
    if (!b) {
        log_error(sl, "%s: out of memory", fn);
        return ST_ERROR;
    }
    free(*state);
    *state = b;
    return ST_OK;
}

static int core_set_state(Slave *sl, const char *fn, void *state)
{
    if (check_mode(sl, fn, ANY_LIVE)) return ST_ERROR;
    if (!state) {
        log_error(sl, "%s: NULL state", fn);
        return ST_ERROR;
    }
    StateBlob *b = (StateBlob *)state;
    return read_state(sl, b->data, b->size, 1, fn) ? ST_ERROR : ST_OK;
}

static int core_free_state(void **state)
{
    if (state) {
        free(*state);
        *state = NULL;
    }
    return ST_OK;
}

static int core_state_size(Slave *sl, const char *fn, void *state, size_t *size)
{
    if (!state || !size) {
        log_error(sl, "%s: NULL state or size pointer", fn);
        return ST_ERROR;
    }
    *size = ((StateBlob *)state)->size;
    return ST_OK;
}

static int core_serialize(Slave *sl, const char *fn, void *state, unsigned char *out,
                          size_t size)
{
    StateBlob *b = (StateBlob *)state;
    if (!b || !out) {
        log_error(sl, "%s: NULL state or buffer", fn);
        return ST_ERROR;
    }
    if (size < b->size) {
        log_error(sl, "%s: buffer of %zu bytes, the state needs %zu", fn, size, b->size);
        return ST_ERROR;
    }
    memcpy(out, b->data, b->size);
    return ST_OK;
}

static int core_deserialize(Slave *sl, const char *fn, const unsigned char *data,
                            size_t size, void **state)
{
    if (!state) {
        log_error(sl, "%s: NULL state pointer", fn);
        return ST_ERROR;
    }
    if (read_state(sl, data, data ? size : 0, 0, fn)) return ST_ERROR;
    StateBlob *b = (StateBlob *)malloc(sizeof(StateBlob) + size);
    if (!b) {
        log_error(sl, "%s: out of memory", fn);
        return ST_ERROR;
    }
    b->size = size;
    memcpy(b->data, data, size);
    *state = b;  /* a new state (on entry *state may be anything) */
    return ST_OK;
}

#endif
