/* CStair: an FMI 2.0 co-simulation FMU in plain C that ends the simulation by itself.
 *
 * Integer output counter (start 1) grows by one each time the FMU time reaches a whole
 * second (counter = floor(t) + 1 from t = 0); Real output ramp = t (s). Once a doStep
 * would reach or pass the parameter stop_at (s, default 9), the FMU integrates only up to
 * stop_at and returns fmi2Discard; fmi2GetBooleanStatus(fmi2Terminated) is then true and
 * fmi2GetRealStatus(fmi2LastSuccessfulTime) is stop_at. Getters keep working; a further
 * doStep is an error. Every error is logged with its reason through the logger callback.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define GUID "{5d0c2f7e-8a41-4d3b-9b6e-c0c0c0c00002}"
enum { VR_RAMP = 0, VR_STOP_AT = 1 }; /* Real value references */
enum { VR_COUNTER = 0 };              /* Integer value references */
typedef enum { INSTANTIATED, INIT_MODE, STEP_MODE, TERMINATED } Phase;

typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
    Phase phase;
    double start, time, stop_at; /* s */
    fmi2Boolean terminated;      /* stop_at reached: the FMU asked to end the simulation */
} Instance;

static void logf_(Instance *m, fmi2Status status, const char *fmt, ...) {
    char text[512], escaped[1024];
    size_t j = 0;
    va_list args;
    if (!m || !m->cb.logger) return;
    va_start(args, fmt);
    vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    /* the logger takes a printf format: a literal '%' must be doubled */
    for (size_t i = 0; text[i] && j + 2 < sizeof escaped; i++) {
        if (text[i] == '%') escaped[j++] = '%';
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    m->cb.logger(m->cb.componentEnvironment, m->name ? m->name : "?", status,
                 status == fmi2Error ? "logStatusError" : "logStatusDiscard", escaped);
}

static char *copy_string(const char *s) {
    size_t n = strlen(s) + 1;
    char *copy = (char *)malloc(n);
    if (copy) memcpy(copy, s, n);
    return copy;
}

/* time comparisons forgive roundoff, so 8.8 + 0.2 reaches 9 */
static double tol(double t) { return 1e-9 * (1.0 + (t < 0 ? -t : t)); }

/* number of whole seconds up to t (floor without libm) */
static long whole_seconds(double t) {
    double x = t + tol(t);
    long k = (long)x;
    return ((double)k > x) ? k - 1 : k;
}

static fmi2Integer counter(const Instance *m) {
    return (fmi2Integer)(1 + whole_seconds(m->time) - whole_seconds(m->start));
}

static void set_defaults(Instance *m) {
    m->phase = INSTANTIATED;
    m->start = m->time = 0.0;
    m->stop_at = 9.0;
    m->terminated = fmi2False;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat; /* errors are always logged */
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String location, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean logging) {
    Instance tmp = {0};
    Instance *m;
    (void)location; (void)visible; (void)logging;
    if (!cb) return NULL;
    tmp.cb = *cb;
    tmp.name = (char *)name;
    if (type != fmi2CoSimulation) {
        logf_(&tmp, fmi2Error, "fmi2Instantiate: CStair supports co-simulation only");
        return NULL;
    }
    if (!guid || strcmp(guid, GUID) != 0) {
        logf_(&tmp, fmi2Error, "fmi2Instantiate: GUID %s does not match %s", guid ? guid : "NULL", GUID);
        return NULL;
    }
    m = (Instance *)calloc(1, sizeof *m);
    if (!m || !(m->name = copy_string(name ? name : ""))) {
        free(m);
        logf_(&tmp, fmi2Error, "fmi2Instantiate: out of memory");
        return NULL;
    }
    m->cb = *cb;
    set_defaults(m);
    return m;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *m = (Instance *)c;
    if (!m) return;
    free(m->name);
    free(m);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tolerance,
                               fmi2Real start, fmi2Boolean stopDef, fmi2Real stop) {
    Instance *m = (Instance *)c;
    (void)tolDef; (void)tolerance; (void)stopDef; (void)stop;
    if (m->phase != INSTANTIATED) {
        logf_(m, fmi2Error, "fmi2SetupExperiment: only allowed after fmi2Instantiate");
        return fmi2Error;
    }
    m->start = m->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *m = (Instance *)c;
    if (m->phase != INSTANTIATED) {
        logf_(m, fmi2Error, "fmi2EnterInitializationMode: only allowed after fmi2Instantiate");
        return fmi2Error;
    }
    m->phase = INIT_MODE;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *m = (Instance *)c;
    if (m->phase != INIT_MODE) {
        logf_(m, fmi2Error, "fmi2ExitInitializationMode: not in initialization mode");
        return fmi2Error;
    }
    if (m->stop_at <= m->start + tol(m->start)) {
        logf_(m, fmi2Error, "fmi2ExitInitializationMode: stop_at = %g s must be after the start time %g s",
              m->stop_at, m->start);
        return fmi2Error;
    }
    m->phase = STEP_MODE;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *m = (Instance *)c;
    if (m->phase != STEP_MODE) {
        logf_(m, fmi2Error, "fmi2Terminate: only allowed after initialization");
        return fmi2Error;
    }
    m->phase = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    set_defaults((Instance *)c);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *m = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_RAMP) v[i] = m->time;
        else if (vr[i] == VR_STOP_AT) v[i] = m->stop_at;
        else {
            logf_(m, fmi2Error, "fmi2GetReal: unknown value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *m = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_RAMP) {
            logf_(m, fmi2Error, "fmi2SetReal: ramp (vr 0) is an output and cannot be set");
            return fmi2Error;
        }
        if (vr[i] != VR_STOP_AT) {
            logf_(m, fmi2Error, "fmi2SetReal: unknown value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
        if (m->phase != INSTANTIATED && m->phase != INIT_MODE) {
            logf_(m, fmi2Error, "fmi2SetReal: stop_at is a fixed parameter, settable only before fmi2ExitInitializationMode");
            return fmi2Error;
        }
        m->stop_at = v[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Instance *m = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_COUNTER) {
            logf_(m, fmi2Error, "fmi2GetInteger: unknown value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
        v[i] = counter(m);
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)v;
    if (n == 0) return fmi2OK;
    if (vr[0] == VR_COUNTER)
        logf_((Instance *)c, fmi2Error, "fmi2SetInteger: counter (vr 0) is an output and cannot be set");
    else
        logf_((Instance *)c, fmi2Error, "fmi2SetInteger: unknown value reference %u", (unsigned)vr[0]);
    return fmi2Error;
}

/* no Boolean or String variables: any value reference is unknown */
static fmi2Status no_such(fmi2Component c, const char *fn, size_t n, const fmi2ValueReference vr[]) {
    if (n == 0) return fmi2OK;
    logf_((Instance *)c, fmi2Error, "%s: unknown value reference %u (CStair has no such variables)", fn, (unsigned)vr[0]);
    return fmi2Error;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { (void)v; return no_such(c, "fmi2GetBoolean", n, vr); }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { (void)v; return no_such(c, "fmi2SetBoolean", n, vr); }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { (void)v; return no_such(c, "fmi2GetString", n, vr); }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { (void)v; return no_such(c, "fmi2SetString", n, vr); }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *m = (Instance *)c;
    (void)noSetPrior;
    if (m->phase != STEP_MODE) {
        logf_(m, fmi2Error, "fmi2DoStep: only allowed between fmi2ExitInitializationMode and fmi2Terminate");
        return fmi2Error;
    }
    if (m->terminated) {
        logf_(m, fmi2Error, "fmi2DoStep: the simulation ended at stop_at = %g s (fmi2Terminated); no further steps", m->stop_at);
        return fmi2Error;
    }
    if (h < 0) {
        logf_(m, fmi2Error, "fmi2DoStep: communication step size %g s is negative", h);
        return fmi2Error;
    }
    if (t - m->time > tol(t) || m->time - t > tol(t)) {
        logf_(m, fmi2Error, "fmi2DoStep: communication point %.17g s is not the FMU time %.17g s", t, m->time);
        return fmi2Error;
    }
    if (t + h >= m->stop_at - tol(m->stop_at)) {
        m->time = m->stop_at; /* exactly: the last successful time */
        m->terminated = fmi2True;
        logf_(m, fmi2Discard, "fmi2DoStep: the step from %g s to %g s reaches stop_at = %g s: stepped to %g s and terminated",
              t, t + h, m->stop_at, m->stop_at);
        return fmi2Discard;
    }
    m->time = t + h;
    return fmi2OK;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    if (s != fmi2Terminated) return fmi2Discard;
    *v = ((Instance *)c)->terminated;
    return fmi2OK;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = ((Instance *)c)->time;
    return fmi2OK;
}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) { (void)c; (void)s; (void)v; return fmi2Discard; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) { (void)c; (void)s; (void)v; return fmi2Discard; }

/* optional capabilities this FMU does not declare */
static fmi2Status unsupported(fmi2Component c, const char *fn) {
    logf_((Instance *)c, fmi2Error, "%s: not supported by CStair", fn);
    return fmi2Error;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return unsupported(c, "fmi2CancelStep"); }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; return unsupported(c, "fmi2GetFMUstate"); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)s; return unsupported(c, "fmi2SetFMUstate"); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; return unsupported(c, "fmi2FreeFMUstate"); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { (void)s; (void)n; return unsupported(c, "fmi2SerializedFMUstateSize"); }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { (void)s; (void)b; (void)n; return unsupported(c, "fmi2SerializeFMUstate"); }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { (void)b; (void)n; (void)s; return unsupported(c, "fmi2DeSerializeFMUstate"); }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
    const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}
