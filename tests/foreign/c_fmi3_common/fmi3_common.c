/* The FMI 3.0 co-simulation plumbing shared by the hand-written FMI 3 test FMUs
 * (c_fmi3_arrays, c_fmi3_types): instances, the log callback, typed get/set over a table
 * of variables (each a scalar or an array of `n` values, `n` fixed or read from a
 * structural parameter), FMU state as a copy of the model's data, and every other FMI 3
 * function refused with a logged error. The model file defines, before including this:
 *   INSTANTIATION_TOKEN and the struct Model (its data: plain values, no pointers); after
 *   it, the table VARS (N_VARS entries), model_reset, model_outputs and model_step. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fmi3_common.h"

typedef enum { T_F32, T_F64, T_I8, T_U8, T_I16, T_U16, T_I32, T_U32, T_I64, T_U64, T_BOOL,
               T_STR, T_BIN } VarType;
static const size_t TYPE_SIZE[] = {4, 8, 1, 1, 2, 2, 4, 4, 8, 8, sizeof(bool), 0, 0};
static const char *TYPE_NAME[] = {"Float32", "Float64", "Int8", "UInt8", "Int16", "UInt16",
                                  "Int32", "UInt32", "Int64", "UInt64", "Boolean", "String",
                                  "Binary"};
#define STR_LEN 64

typedef enum { INSTANTIATED, INIT_MODE, STEP_MODE, TERMINATED } Phase;

typedef struct {
    fmi3ValueReference vr;
    VarType type;
    size_t offset;        /* into Model */
    size_t n;             /* fixed number of values (1: scalar), unless size_vr is set */
    int size_vr;          /* -1, or the vr of the UInt64 structural parameter giving n */
    int settable;         /* inputs and parameters */
    int structural;       /* settable only while Instantiated */
} Var;

typedef struct Instance Instance;
static void model_reset(Model *m);
static void model_outputs(Model *m);
static int model_step(Instance *inst, double t, double h, bool *terminate);
static const Var *model_vars(size_t *n);

struct Instance {
    char name[128];
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    bool logging;
    Phase phase;
    double time; /* s */
    Model m;
};

static void logf_(Instance *inst, fmi3Status status, const char *fmt, ...) {
    char text[512];
    va_list args;
    if (!inst || !inst->log) return;
    va_start(args, fmt);
    vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    inst->log(inst->env, status, status > fmi3Warning ? "logStatusError" : "logEvents", text);
}

static const Var *find_var(fmi3ValueReference vr) {
    size_t n;
    const Var *vars = model_vars(&n);
    for (size_t i = 0; i < n; i++)
        if (vars[i].vr == vr) return &vars[i];
    return NULL;
}

static size_t count_of(const Instance *inst, const Var *v) {
    if (v->size_vr < 0) return v->n;
    const Var *s = find_var((fmi3ValueReference)v->size_vr);
    return (size_t)*(const uint64_t *)((const char *)&inst->m + s->offset);
}

/* One typed get or set: every value of each listed variable, in order. */
static fmi3Status xfer(Instance *inst, const char *fn, VarType type, int set,
                       const fmi3ValueReference vrs[], size_t nvr, void *vals,
                       size_t nValues, size_t *sizes) {
    size_t k = 0;
    if (!inst) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        const Var *v = find_var(vrs[i]);
        if (!v) {
            logf_(inst, fmi3Error, "%s: unknown value reference %u", fn, vrs[i]);
            return fmi3Error;
        }
        if (v->type != type) {
            logf_(inst, fmi3Error, "%s: value reference %u is a %s", fn, vrs[i],
                  TYPE_NAME[v->type]);
            return fmi3Error;
        }
        if (set && !v->settable) {
            logf_(inst, fmi3Error, "%s: value reference %u is not settable", fn, vrs[i]);
            return fmi3Error;
        }
        if (set && v->structural && inst->phase != INSTANTIATED) {
            logf_(inst, fmi3Error, "%s: structural parameter %u is set only while "
                  "instantiated", fn, vrs[i]);
            return fmi3Error;
        }
        size_t n = count_of(inst, v);
        if (k + n > nValues) {
            logf_(inst, fmi3Error, "%s: nValues = %zu is too small", fn, nValues);
            return fmi3Error;
        }
        char *data = (char *)&inst->m + v->offset;
        if (type == T_BIN) {
            for (size_t j = 0; j < n; j++) {
                Bin *b = (Bin *)(data + j * sizeof(Bin));
                if (set) {
                    if (sizes[k + j] > BIN_MAX) {
                        logf_(inst, fmi3Error, "%s: %zu bytes, at most %d", fn, sizes[k + j],
                              BIN_MAX);
                        return fmi3Error;
                    }
                    b->size = sizes[k + j];
                    memcpy(b->data, ((const fmi3Binary *)vals)[k + j], b->size);
                } else {
                    sizes[k + j] = b->size;
                    ((fmi3Binary *)vals)[k + j] = b->data;
                }
            }
        } else if (type == T_STR) {
            for (size_t j = 0; j < n; j++) {
                char *s = data + j * STR_LEN;
                if (set) {
                    const char *src = ((const fmi3String *)vals)[k + j];
                    snprintf(s, STR_LEN, "%s", src ? src : "");
                } else {
                    ((fmi3String *)vals)[k + j] = s;
                }
            }
        } else if (set) {
            memcpy(data, (const char *)vals + k * TYPE_SIZE[type], n * TYPE_SIZE[type]);
        } else {
            memcpy((char *)vals + k * TYPE_SIZE[type], data, n * TYPE_SIZE[type]);
        }
        k += n;
    }
    if (k != nValues) {
        logf_(inst, fmi3Error, "%s: nValues = %zu, the variables hold %zu", fn, nValues, k);
        return fmi3Error;
    }
    if (set) model_outputs(&inst->m);
    return fmi3OK;
}

#define GETSET(Name, T, CT)                                                               \
    fmi3Status fmi3Get##Name(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr,  \
                             CT values[], size_t nValues) {                               \
        return xfer((Instance *)i, "fmi3Get" #Name, T, 0, vr, nvr, (void *)values,      \
                    nValues, NULL);                                                       \
    }                                                                                     \
    fmi3Status fmi3Set##Name(fmi3Instance i, const fmi3ValueReference vr[], size_t nvr,  \
                             const CT values[], size_t nValues) {                         \
        return xfer((Instance *)i, "fmi3Set" #Name, T, 1, vr, nvr, (void *)values,      \
                    nValues, NULL);                                                       \
    }
GETSET(Float32, T_F32, fmi3Float32)
GETSET(Float64, T_F64, fmi3Float64)
GETSET(Int8, T_I8, fmi3Int8)
GETSET(UInt8, T_U8, fmi3UInt8)
GETSET(Int16, T_I16, fmi3Int16)
GETSET(UInt16, T_U16, fmi3UInt16)
GETSET(Int32, T_I32, fmi3Int32)
GETSET(UInt32, T_U32, fmi3UInt32)
GETSET(Int64, T_I64, fmi3Int64)
GETSET(UInt64, T_U64, fmi3UInt64)
GETSET(Boolean, T_BOOL, fmi3Boolean)
GETSET(String, T_STR, fmi3String)

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance i, fmi3Boolean on, size_t n,
                               const fmi3String categories[]) {
    (void)n; (void)categories;
    ((Instance *)i)->logging = on;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String token, fmi3String resourcePath, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference required[], size_t nRequired, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)required;
    (void)nRequired; (void)intermediateUpdate;
    Instance tmp = {0};
    tmp.env = env;
    tmp.log = logMessage;
    snprintf(tmp.name, sizeof tmp.name, "%s", instanceName ? instanceName : "?");
    if (!token || strcmp(token, INSTANTIATION_TOKEN) != 0) {
        logf_(&tmp, fmi3Error, "wrong instantiation token %s", token ? token : "(null)");
        return NULL;
    }
    if (eventModeUsed) {
        logf_(&tmp, fmi3Error, "event mode is not supported (hasEventMode = false)");
        return NULL;
    }
    Instance *inst = calloc(1, sizeof *inst);
    if (!inst) return NULL;
    *inst = tmp;
    inst->logging = loggingOn;
    inst->phase = INSTANTIATED;
    model_reset(&inst->m);
    model_outputs(&inst->m);
    return inst;
}

void fmi3FreeInstance(fmi3Instance i) { free(i); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance i, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    Instance *inst = i;
    if (inst->phase != INSTANTIATED) {
        logf_(inst, fmi3Error, "fmi3EnterInitializationMode: not instantiated");
        return fmi3Error;
    }
    inst->time = startTime;
    inst->phase = INIT_MODE;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance i) {
    Instance *inst = i;
    inst->phase = STEP_MODE;
    model_outputs(&inst->m);
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance i, fmi3Float64 t, fmi3Float64 h,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance *inst = i;
    *eventHandlingNeeded = *terminateSimulation = *earlyReturn = false;
    *lastSuccessfulTime = t;
    if (inst->phase != STEP_MODE) {
        logf_(inst, fmi3Error, "fmi3DoStep: not in step mode");
        return fmi3Error;
    }
    int early = model_step(inst, t, h, terminateSimulation);
    if (early < 0) return fmi3Error;
    inst->time = t + h;
    *lastSuccessfulTime = inst->time;
    if (early) *earlyReturn = true;
    if (*terminateSimulation) logf_(inst, fmi3OK, "terminates the simulation at t = %g s",
                                    inst->time);
    model_outputs(&inst->m);
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance i) { ((Instance *)i)->phase = TERMINATED; return fmi3OK; }

fmi3Status fmi3Reset(fmi3Instance i) {
    Instance *inst = i;
    inst->phase = INSTANTIATED;
    model_reset(&inst->m);
    model_outputs(&inst->m);
    return fmi3OK;
}

/* FMU state: a copy of the model's data and time */
typedef struct { Model m; double time; Phase phase; } State;

fmi3Status fmi3GetFMUState(fmi3Instance i, fmi3FMUState *state) {
    Instance *inst = i;
    State *s = *state ? (State *)*state : malloc(sizeof *s);
    if (!s) return fmi3Error;
    s->m = inst->m;
    s->time = inst->time;
    s->phase = inst->phase;
    *state = s;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance i, fmi3FMUState state) {
    Instance *inst = i;
    const State *s = state;
    if (!s) return fmi3Error;
    inst->m = s->m;
    inst->time = s->time;
    inst->phase = s->phase;
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance i, fmi3FMUState *state) {
    (void)i;
    free(*state);
    *state = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance i, fmi3FMUState state, size_t *size) {
    (void)i; (void)state;
    *size = sizeof(State);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance i, fmi3FMUState state, fmi3Byte bytes[],
                                 size_t size) {
    if (size != sizeof(State)) {
        logf_(i, fmi3Error, "fmi3SerializeFMUState: size %zu", size);
        return fmi3Error;
    }
    memcpy(bytes, state, sizeof(State));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance i, const fmi3Byte bytes[], size_t size,
                                   fmi3FMUState *state) {
    if (size != sizeof(State)) {
        logf_(i, fmi3Error, "fmi3DeserializeFMUState: size %zu", size);
        return fmi3Error;
    }
    State *s = *state ? (State *)*state : malloc(sizeof *s);
    if (!s) return fmi3Error;
    memcpy(s, bytes, sizeof(State));
    *state = s;
    return fmi3OK;
}

/* Everything else: not provided (the modelDescription says so); refused with a message */
#define REFUSE(inst, fn)                                                                   \
    do {                                                                                   \
        logf_((Instance *)(inst), fmi3Error, "%s is not supported", fn);                  \
        return fmi3Error;                                                                  \
    } while (0)

fmi3Instance fmi3InstantiateModelExchange(fmi3String a, fmi3String b, fmi3String c,
                                          fmi3Boolean d, fmi3Boolean e,
                                          fmi3InstanceEnvironment f,
                                          fmi3LogMessageCallback g) {
    (void)a; (void)b; (void)c; (void)d; (void)e; (void)f; (void)g;
    return NULL;
}
fmi3Instance fmi3InstantiateScheduledExecution(fmi3String a, fmi3String b, fmi3String c,
                                               fmi3Boolean d, fmi3Boolean e,
                                               fmi3InstanceEnvironment f,
                                               fmi3LogMessageCallback g,
                                               fmi3ClockUpdateCallback h,
                                               fmi3LockPreemptionCallback k,
                                               fmi3UnlockPreemptionCallback l) {
    (void)a; (void)b; (void)c; (void)d; (void)e; (void)f; (void)g; (void)h; (void)k; (void)l;
    return NULL;
}
fmi3Status fmi3EnterEventMode(fmi3Instance i) { REFUSE(i, "fmi3EnterEventMode"); }
fmi3Status fmi3GetBinary(fmi3Instance i, const fmi3ValueReference v[], size_t n,
                         size_t s[], fmi3Binary b[], size_t m) {
    return xfer((Instance *)i, "fmi3GetBinary", T_BIN, 0, v, n, (void *)b, m, s);
}
fmi3Status fmi3SetBinary(fmi3Instance i, const fmi3ValueReference v[], size_t n,
                         const size_t s[], const fmi3Binary b[], size_t m) {
    return xfer((Instance *)i, "fmi3SetBinary", T_BIN, 1, v, n, (void *)b, m, (size_t *)s);
}
fmi3Status fmi3GetClock(fmi3Instance i, const fmi3ValueReference v[], size_t n,
                        fmi3Clock c[]) {
    (void)v; (void)n; (void)c; REFUSE(i, "fmi3GetClock");
}
fmi3Status fmi3SetClock(fmi3Instance i, const fmi3ValueReference v[], size_t n,
                        const fmi3Clock c[]) {
    (void)v; (void)n; (void)c; REFUSE(i, "fmi3SetClock");
}
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance i, fmi3ValueReference v,
                                               size_t *n) {
    (void)v; (void)n; REFUSE(i, "fmi3GetNumberOfVariableDependencies");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance i, fmi3ValueReference d, size_t a[],
                                       fmi3ValueReference b[], size_t c[],
                                       fmi3DependencyKind k[], size_t n) {
    (void)d; (void)a; (void)b; (void)c; (void)k; (void)n;
    REFUSE(i, "fmi3GetVariableDependencies");
}
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance i, const fmi3ValueReference a[],
                                        size_t b, const fmi3ValueReference c[], size_t d,
                                        const fmi3Float64 e[], size_t f, fmi3Float64 g[],
                                        size_t h) {
    (void)a; (void)b; (void)c; (void)d; (void)e; (void)f; (void)g; (void)h;
    REFUSE(i, "fmi3GetDirectionalDerivative");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance i, const fmi3ValueReference a[], size_t b,
                                    const fmi3ValueReference c[], size_t d,
                                    const fmi3Float64 e[], size_t f, fmi3Float64 g[],
                                    size_t h) {
    (void)a; (void)b; (void)c; (void)d; (void)e; (void)f; (void)g; (void)h;
    REFUSE(i, "fmi3GetAdjointDerivative");
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance i) {
    REFUSE(i, "fmi3EnterConfigurationMode");
}
fmi3Status fmi3ExitConfigurationMode(fmi3Instance i) { REFUSE(i, "fmi3ExitConfigurationMode"); }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance i, const fmi3ValueReference v[], size_t n,
                                  fmi3Float64 a[], fmi3IntervalQualifier q[]) {
    (void)v; (void)n; (void)a; (void)q; REFUSE(i, "fmi3GetIntervalDecimal");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance i, const fmi3ValueReference v[], size_t n,
                                   fmi3UInt64 a[], fmi3UInt64 b[],
                                   fmi3IntervalQualifier q[]) {
    (void)v; (void)n; (void)a; (void)b; (void)q; REFUSE(i, "fmi3GetIntervalFraction");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance i, const fmi3ValueReference v[], size_t n,
                               fmi3Float64 a[]) {
    (void)v; (void)n; (void)a; REFUSE(i, "fmi3GetShiftDecimal");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance i, const fmi3ValueReference v[], size_t n,
                                fmi3UInt64 a[], fmi3UInt64 b[]) {
    (void)v; (void)n; (void)a; (void)b; REFUSE(i, "fmi3GetShiftFraction");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance i, const fmi3ValueReference v[], size_t n,
                                  const fmi3Float64 a[]) {
    (void)v; (void)n; (void)a; REFUSE(i, "fmi3SetIntervalDecimal");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance i, const fmi3ValueReference v[], size_t n,
                                   const fmi3UInt64 a[], const fmi3UInt64 b[]) {
    (void)v; (void)n; (void)a; (void)b; REFUSE(i, "fmi3SetIntervalFraction");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance i, const fmi3ValueReference v[], size_t n,
                               const fmi3Float64 a[]) {
    (void)v; (void)n; (void)a; REFUSE(i, "fmi3SetShiftDecimal");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance i, const fmi3ValueReference v[], size_t n,
                                const fmi3UInt64 a[], const fmi3UInt64 b[]) {
    (void)v; (void)n; (void)a; (void)b; REFUSE(i, "fmi3SetShiftFraction");
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance i) {
    REFUSE(i, "fmi3EvaluateDiscreteStates");
}
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance i, fmi3Boolean *a, fmi3Boolean *b,
                                    fmi3Boolean *c, fmi3Boolean *d, fmi3Boolean *e,
                                    fmi3Float64 *f) {
    (void)a; (void)b; (void)c; (void)d; (void)e; (void)f;
    REFUSE(i, "fmi3UpdateDiscreteStates");
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance i) {
    REFUSE(i, "fmi3EnterContinuousTimeMode");
}
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance i, fmi3Boolean a, fmi3Boolean *b,
                                       fmi3Boolean *c) {
    (void)a; (void)b; (void)c; REFUSE(i, "fmi3CompletedIntegratorStep");
}
fmi3Status fmi3SetTime(fmi3Instance i, fmi3Float64 t) { (void)t; REFUSE(i, "fmi3SetTime"); }
fmi3Status fmi3SetContinuousStates(fmi3Instance i, const fmi3Float64 x[], size_t n) {
    (void)x; (void)n; REFUSE(i, "fmi3SetContinuousStates");
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance i, fmi3Float64 x[], size_t n) {
    (void)x; (void)n; REFUSE(i, "fmi3GetContinuousStateDerivatives");
}
fmi3Status fmi3GetEventIndicators(fmi3Instance i, fmi3Float64 x[], size_t n) {
    (void)x; (void)n; REFUSE(i, "fmi3GetEventIndicators");
}
fmi3Status fmi3GetContinuousStates(fmi3Instance i, fmi3Float64 x[], size_t n) {
    (void)x; (void)n; REFUSE(i, "fmi3GetContinuousStates");
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance i, fmi3Float64 x[], size_t n) {
    (void)x; (void)n; REFUSE(i, "fmi3GetNominalsOfContinuousStates");
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance i, size_t *n) {
    (void)n; REFUSE(i, "fmi3GetNumberOfEventIndicators");
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance i, size_t *n) {
    (void)n; REFUSE(i, "fmi3GetNumberOfContinuousStates");
}
fmi3Status fmi3EnterStepMode(fmi3Instance i) { REFUSE(i, "fmi3EnterStepMode"); }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance i, const fmi3ValueReference v[], size_t n,
                                    const fmi3Int32 o[], fmi3Float64 x[], size_t m) {
    (void)v; (void)n; (void)o; (void)x; (void)m; REFUSE(i, "fmi3GetOutputDerivatives");
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance i, fmi3ValueReference v, fmi3Float64 t) {
    (void)v; (void)t; REFUSE(i, "fmi3ActivateModelPartition");
}
