/* The FMI 2.0 co-simulation plumbing shared by every native model (see model.h).
 *
 * One copy of this file is compiled with each model's C file and its generated ports header
 * (ports.h includes <FmuName>_ports.h). It owns the variable arrays, the mode checks, the
 * logging and the FMU state; the model file only computes.
 *
 * - Values live in arrays indexed by value reference; strings are owned copies.
 * - Outputs are lazy: a set marks them dirty and the next get of an output recomputes
 *   them (model_outputs) for the current inputs at the current time.
 * - fmi2DoStep(t, h) advances the state (model_advance), then sets the time to t + h, as
 *   the Python adapter does (the master passes t = t0 + k h from integer ticks, so time
 *   never accumulates rounding), and counts the step (the noise counter).
 * - Every error is logged with its reason, also with debug logging off. Invalid parameters
 *   give fmi2Error (never fmi2Fatal) and one message per problem.
 * - FMU state: a plain binary layout (below), validated field by field when read back.
 */
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"
#include "py_check.h"  /* used by the generated parameters_check */
#include "ports.h"

enum { KIND_INPUT = 0, KIND_OUTPUT = 1, KIND_PARAMETER = 2 };
enum { TYPE_REAL = 0, TYPE_INTEGER = 1, TYPE_BOOLEAN = 2, TYPE_STRING = 3 };
enum Mode { MODE_INSTANTIATED = 1, MODE_INIT = 2, MODE_STEP = 3, MODE_TERMINATED = 4,
            MODE_FAILED = 5 };

static const char *const MODE_NAME[] = {"?", "instantiated", "initialization mode",
                                        "step mode", "terminated", "failed"};

typedef struct {
    ModelInstance m;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    char *name;
    int logging_on;
    int mode;
    int dirty;            /* outputs need model_outputs before a read */
    double r[N_VARS];
    int i[N_VARS];
    const char *s[N_VARS];
} Slave;

/* --- logging ------------------------------------------------------------------------- */
static void emit(Slave *sl, fmi2Status status, const char *category, const char *text)
{
    /* the logger takes a printf format: pass the text with every '%' doubled */
    char buf[2048];
    size_t j = 0;
    for (const char *p = text; *p && j + 2 < sizeof buf; p++) {
        if (*p == '%') buf[j++] = '%';
        buf[j++] = *p;
    }
    buf[j] = '\0';
    if (sl->logger) sl->logger(sl->env, sl->name ? sl->name : "", status, category, buf);
}

static void vlog(Slave *sl, fmi2Status status, const char *category, const char *fmt,
                 va_list ap)
{
    char text[1024];
    vsnprintf(text, sizeof text, fmt, ap);
    emit(sl, status, category, text);
}

/* errors always reach the logger, debug logging or not */
static void log_error(Slave *sl, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog(sl, fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
}

static void log_call(Slave *sl, const char *fmt, ...)
{
    if (!sl->logging_on) return;
    va_list ap;
    va_start(ap, fmt);
    vlog(sl, fmi2OK, "logCalls", fmt, ap);
    va_end(ap);
}

static void model_error(ModelInstance *m, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog((Slave *)m->plumbing, fmi2Error, "logStatusError", fmt, ap);
    va_end(ap);
}

/* --- helpers ------------------------------------------------------------------------- */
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
    sl->dirty = 1;
    return 0;
}

static Slave *slave_of(fmi2Component c) { return (Slave *)c; }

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
        if (parameters_check(&sl->m) != 0) {
            log_error(sl, "outputs not available: invalid parameters (see above)");
            return 1;
        }
        model_init(&sl->m);
    }
    model_outputs(&sl->m);
    sl->dirty = 0;
    return 0;
}

/* check one value reference for a get (set = 0) or set (set = 1) of type `type` */
static int check_vr(Slave *sl, const char *fn, fmi2ValueReference vr, int type, int set)
{
    static const char *const TYPE_NAME[] = {"Real", "Integer", "Boolean", "String"};
    if (vr >= (fmi2ValueReference)N_VARS) {
        log_error(sl, "%s: unknown value reference %u (the model has %d)", fn,
                  (unsigned)vr, N_VARS);
        return 1;
    }
    if (VAR_TYPE[vr] != type) {
        log_error(sl, "%s: value reference %u is a %s variable, not %s", fn, (unsigned)vr,
                  TYPE_NAME[VAR_TYPE[vr]], TYPE_NAME[type]);
        return 1;
    }
    if (!set) return 0;
    if (VAR_KIND[vr] == KIND_OUTPUT) {
        log_error(sl, "%s: value reference %u is an output and cannot be set", fn,
                  (unsigned)vr);
        return 1;
    }
    if (VAR_KIND[vr] == KIND_PARAMETER && sl->mode == MODE_STEP) {
        log_error(sl, "%s: value reference %u is a fixed parameter; set it before "
                  "fmi2ExitInitializationMode", fn, (unsigned)vr);
        return 1;
    }
    return 0;
}

static int needs_refresh(const fmi2ValueReference vr[], size_t nvr)
{
    for (size_t k = 0; k < nvr; k++)
        if (vr[k] < (fmi2ValueReference)N_VARS && VAR_KIND[vr[k]] == KIND_OUTPUT) return 1;
    return 0;
}

/* common front of every get/set: instance, mode, array arguments */
static int check_access(Slave *sl, const char *fn, const fmi2ValueReference vr[], size_t nvr,
                        const void *value)
{
    if (check_mode(sl, fn, ANY_LIVE | M(MODE_TERMINATED))) return 1;
    if (nvr > 0 && (!vr || !value)) {
        log_error(sl, "%s: NULL value reference or value array", fn);
        return 1;
    }
    return 0;
}

/* --- version, platform, logging ------------------------------------------------------ */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    if (!c) return fmi2Error;
    Slave *sl = slave_of(c);
    for (size_t k = 0; k < nCategories; k++) {
        const char *cat = categories ? categories[k] : NULL;
        if (!cat || (strcmp(cat, "logCalls") && strcmp(cat, "logStatusError"))) {
            log_error(sl, "fmi2SetDebugLogging: unknown log category '%s' (known: logCalls, "
                      "logStatusError)", cat ? cat : "(null)");
            return fmi2Error;
        }
    }
    sl->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

/* --- life cycle ---------------------------------------------------------------------- */
fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation;
    (void)visible;
    fmi2CallbackLogger logger = functions ? functions->logger : NULL;
    fmi2ComponentEnvironment env = functions ? functions->componentEnvironment : NULL;
    const char *name = instanceName ? instanceName : "";
    const char *problem = NULL;
    if (fmuType != fmi2CoSimulation)
        problem = "fmi2Instantiate: only fmi2CoSimulation is supported";
    else if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0)
        problem = "fmi2Instantiate: GUID does not match this binary (expected " MODEL_GUID ")";
    if (problem) {
        if (logger) logger(env, name, fmi2Error, "logStatusError", problem);
        return NULL;
    }
    Slave *sl = (Slave *)calloc(1, sizeof(Slave));
    double *x = (double *)calloc(MODEL_N_STATE ? MODEL_N_STATE : 1, sizeof(double));
    char *copy = copy_string(name);
    if (!sl || !x || !copy) {
        if (logger) logger(env, name, fmi2Error, "logStatusError",
                           "fmi2Instantiate: out of memory");
        free(sl);
        free(x);
        free(copy);
        return NULL;
    }
    sl->logger = logger;
    sl->env = env;
    sl->name = copy;
    sl->logging_on = loggingOn ? 1 : 0;
    sl->m.r = sl->r;
    sl->m.i = sl->i;
    sl->m.s = sl->s;
    sl->m.x = x;
    sl->m.error = model_error;
    sl->m.plumbing = sl;
    if (load_start(sl)) {
        log_error(sl, "fmi2Instantiate: out of memory");
        free_strings(sl);
        free(x);
        free(copy);
        free(sl);
        return NULL;
    }
    sl->mode = MODE_INSTANTIATED;
    log_call(sl, "fmi2Instantiate: %s (%s)", MODEL_IDENTIFIER, MODEL_GUID);
    return (fmi2Component)sl;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (!c) return;
    Slave *sl = slave_of(c);
    if (sl->m.release) sl->m.release(&sl->m);
    free_strings(sl);
    free(sl->m.x);
    free(sl->name);
    free(sl);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    if (!c) return fmi2Error;
    Slave *sl = slave_of(c);
    if (check_mode(sl, "fmi2SetupExperiment", M(MODE_INSTANTIATED))) return fmi2Error;
    if (stopTimeDefined && stopTime < startTime) {
        log_error(sl, "fmi2SetupExperiment: stop time %g s is before the start time %g s",
                  stopTime, startTime);
        return fmi2Error;
    }
    sl->m.t = startTime;
    sl->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    if (!c) return fmi2Error;
    Slave *sl = slave_of(c);
    if (check_mode(sl, "fmi2EnterInitializationMode", M(MODE_INSTANTIATED))) return fmi2Error;
    sl->mode = MODE_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    if (!c) return fmi2Error;
    Slave *sl = slave_of(c);
    if (check_mode(sl, "fmi2ExitInitializationMode", M(MODE_INIT))) return fmi2Error;
    int problems = parameters_check(&sl->m);
    if (problems) {
        log_error(sl, "fmi2ExitInitializationMode: %d invalid parameter value%s (see above)",
                  problems, problems == 1 ? "" : "s");
        return fmi2Error;  /* still in initialization mode: the host may correct them */
    }
    model_init(&sl->m);
    sl->m.step = 0;
    sl->dirty = 1;
    sl->mode = MODE_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    if (!c) return fmi2Error;
    Slave *sl = slave_of(c);
    if (check_mode(sl, "fmi2Terminate", M(MODE_STEP))) return fmi2Error;
    sl->mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    if (!c) return fmi2Error;
    Slave *sl = slave_of(c);
    if (load_start(sl)) {
        log_error(sl, "fmi2Reset: out of memory");
        sl->mode = MODE_FAILED;
        return fmi2Error;
    }
    sl->mode = MODE_INSTANTIATED;
    return fmi2OK;
}

/* --- get / set ----------------------------------------------------------------------- */
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    if (!c) return fmi2Error;
    Slave *sl = slave_of(c);
    if (check_access(sl, "fmi2GetReal", vr, nvr, value)) return fmi2Error;
    for (size_t k = 0; k < nvr; k++)
        if (check_vr(sl, "fmi2GetReal", vr[k], TYPE_REAL, 0)) return fmi2Error;
    if (needs_refresh(vr, nvr) && refresh(sl)) return fmi2Error;
    for (size_t k = 0; k < nvr; k++) value[k] = sl->r[vr[k]];
    return fmi2OK;
}

static fmi2Status get_int(Slave *sl, const char *fn, int type, const fmi2ValueReference vr[],
                          size_t nvr, fmi2Integer value[])
{
    if (check_access(sl, fn, vr, nvr, value)) return fmi2Error;
    for (size_t k = 0; k < nvr; k++)
        if (check_vr(sl, fn, vr[k], type, 0)) return fmi2Error;
    if (needs_refresh(vr, nvr) && refresh(sl)) return fmi2Error;
    for (size_t k = 0; k < nvr; k++) value[k] = sl->i[vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    if (!c) return fmi2Error;
    return get_int(slave_of(c), "fmi2GetInteger", TYPE_INTEGER, vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    if (!c) return fmi2Error;
    return get_int(slave_of(c), "fmi2GetBoolean", TYPE_BOOLEAN, vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    if (!c) return fmi2Error;
    Slave *sl = slave_of(c);
    if (check_access(sl, "fmi2GetString", vr, nvr, value)) return fmi2Error;
    for (size_t k = 0; k < nvr; k++)
        if (check_vr(sl, "fmi2GetString", vr[k], TYPE_STRING, 0)) return fmi2Error;
    if (needs_refresh(vr, nvr) && refresh(sl)) return fmi2Error;
    for (size_t k = 0; k < nvr; k++) value[k] = sl->s[vr[k]];
    return fmi2OK;
}

static int check_set(Slave *sl, const char *fn, int type, const fmi2ValueReference vr[],
                     size_t nvr, const void *value)
{
    if (check_mode(sl, fn, ANY_LIVE)) return 1;
    if (nvr > 0 && (!vr || !value)) {
        log_error(sl, "%s: NULL value reference or value array", fn);
        return 1;
    }
    for (size_t k = 0; k < nvr; k++)
        if (check_vr(sl, fn, vr[k], type, 1)) return 1;
    return 0;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    if (!c) return fmi2Error;
    Slave *sl = slave_of(c);
    if (check_set(sl, "fmi2SetReal", TYPE_REAL, vr, nvr, value)) return fmi2Error;
    for (size_t k = 0; k < nvr; k++) sl->r[vr[k]] = value[k];
    sl->dirty = 1;
    return fmi2OK;
}

static fmi2Status set_int(fmi2Component c, const char *fn, int type,
                          const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    if (!c) return fmi2Error;
    Slave *sl = slave_of(c);
    if (check_set(sl, fn, type, vr, nvr, value)) return fmi2Error;
    for (size_t k = 0; k < nvr; k++)
        sl->i[vr[k]] = type == TYPE_BOOLEAN ? (value[k] ? 1 : 0) : value[k];
    sl->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    return set_int(c, "fmi2SetInteger", TYPE_INTEGER, vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    return set_int(c, "fmi2SetBoolean", TYPE_BOOLEAN, vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    if (!c) return fmi2Error;
    Slave *sl = slave_of(c);
    if (check_set(sl, "fmi2SetString", TYPE_STRING, vr, nvr, value)) return fmi2Error;
    for (size_t k = 0; k < nvr; k++) {
        if (!value[k]) {
            log_error(sl, "fmi2SetString: NULL string for value reference %u",
                      (unsigned)vr[k]);
            return fmi2Error;
        }
    }
    for (size_t k = 0; k < nvr; k++) {
        char *copy = copy_string(value[k]);
        if (!copy) {
            log_error(sl, "fmi2SetString: out of memory");
            return fmi2Error;
        }
        free((void *)sl->s[vr[k]]);
        sl->s[vr[k]] = copy;
    }
    sl->dirty = 1;
    return fmi2OK;
}

/* --- stepping ------------------------------------------------------------------------ */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    Slave *sl = slave_of(c);
    if (check_mode(sl, "fmi2DoStep", M(MODE_STEP))) return fmi2Error;
    double t = currentCommunicationPoint, h = communicationStepSize;
    if (!(h > 0.0)) {
        log_error(sl, "fmi2DoStep: step size %g s must be > 0", h);
        return fmi2Error;
    }
    double tol = 1e-9 * (1.0 + (sl->m.t < 0 ? -sl->m.t : sl->m.t));
    if (t - sl->m.t > tol || sl->m.t - t > tol) {
        log_error(sl, "fmi2DoStep: communication point %.17g s differs from the FMU's time "
                  "%.17g s", t, sl->m.t);
        return fmi2Error;
    }
    sl->m.t = t;
    if (model_advance(&sl->m, h) != 0) {
        log_error(sl, "fmi2DoStep: the step from t = %.17g s by h = %g s failed (see above); "
                  "only fmi2Reset or fmi2FreeInstance from here", t, h);
        sl->mode = MODE_FAILED;
        return fmi2Error;
    }
    sl->m.t = t + h;
    sl->m.step++;
    sl->dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    if (!c) return fmi2Error;
    log_error(slave_of(c), "fmi2CancelStep: steps are synchronous; nothing to cancel");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    if (!c) return fmi2Error;
    return fmi2Discard;  /* no asynchronous step: no pending status */
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    if (!c || !value) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = slave_of(c)->m.t;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return c ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    if (!c || !value) return fmi2Error;
    if (s != fmi2Terminated) return fmi2Discard;
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return c ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    if (!c) return fmi2Error;
    log_error(slave_of(c), "fmi2SetRealInputDerivatives: canInterpolateInputs is false");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[])
{
    (void)vr; (void)nvr; (void)order; (void)value;
    if (!c) return fmi2Error;
    log_error(slave_of(c), "fmi2GetRealOutputDerivatives: maxOutputDerivativeOrder is 0");
    return fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    (void)vUnknown; (void)nUnknown; (void)vKnown; (void)nKnown; (void)dvKnown;
    (void)dvUnknown;
    if (!c) return fmi2Error;
    log_error(slave_of(c), "fmi2GetDirectionalDerivative: providesDirectionalDerivative is "
              "false");
    return fmi2Error;
}

/* --- FMU state ----------------------------------------------------------------------- *
 * An fmi2FMUstate is a heap blob in the serialized layout, so Get/Set and
 * Serialize/DeSerialize share one writer and one validating reader. Layout (native byte
 * order, no padding, every field in this order):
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

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    if (!c) return fmi2Error;
    Slave *sl = slave_of(c);
    if (check_mode(sl, "fmi2GetFMUstate", ANY_LIVE)) return fmi2Error;
    if (!state) {
        log_error(sl, "fmi2GetFMUstate: NULL state pointer");
        return fmi2Error;
    }
    StateBlob *b = blob_of(sl);
    if (!b) {
        log_error(sl, "fmi2GetFMUstate: out of memory");
        return fmi2Error;
    }
    free(*state);  /* a state passed back in is overwritten (FMI 2.0, 2.1.8) */
    *state = b;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    if (!c) return fmi2Error;
    Slave *sl = slave_of(c);
    if (check_mode(sl, "fmi2SetFMUstate", ANY_LIVE)) return fmi2Error;
    if (!state) {
        log_error(sl, "fmi2SetFMUstate: NULL state");
        return fmi2Error;
    }
    StateBlob *b = (StateBlob *)state;
    return read_state(sl, b->data, b->size, 1, "fmi2SetFMUstate") ? fmi2Error : fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    if (!c) return fmi2Error;
    if (state) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    if (!c) return fmi2Error;
    if (!state || !size) {
        log_error(slave_of(c), "fmi2SerializedFMUstateSize: NULL state or size pointer");
        return fmi2Error;
    }
    *size = ((StateBlob *)state)->size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serialized[],
                                 size_t size)
{
    if (!c) return fmi2Error;
    Slave *sl = slave_of(c);
    StateBlob *b = (StateBlob *)state;
    if (!b || !serialized) {
        log_error(sl, "fmi2SerializeFMUstate: NULL state or buffer");
        return fmi2Error;
    }
    if (size < b->size) {
        log_error(sl, "fmi2SerializeFMUstate: buffer of %zu bytes, the state needs %zu", size,
                  b->size);
        return fmi2Error;
    }
    memcpy(serialized, b->data, b->size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serialized[], size_t size,
                                   fmi2FMUstate *state)
{
    if (!c) return fmi2Error;
    Slave *sl = slave_of(c);
    if (!state) {
        log_error(sl, "fmi2DeSerializeFMUstate: NULL state pointer");
        return fmi2Error;
    }
    if (read_state(sl, (const unsigned char *)serialized, serialized ? size : 0, 0,
                   "fmi2DeSerializeFMUstate"))
        return fmi2Error;
    StateBlob *b = (StateBlob *)malloc(sizeof(StateBlob) + size);
    if (!b) {
        log_error(sl, "fmi2DeSerializeFMUstate: out of memory");
        return fmi2Error;
    }
    b->size = size;
    memcpy(b->data, serialized, size);
    *state = b;  /* a new state (on entry *state may be anything) */
    return fmi2OK;
}
