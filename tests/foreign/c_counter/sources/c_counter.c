/* CCounter: an FMI 2.0 co-simulation FMU in plain C with no Real variables at all.
 *
 * Integer output count (start 0) grows by the Integer parameter increment (default 1)
 * on every successful fmi2DoStep. It tests a master with an FMU that has only
 * Integer ports. Every error is logged with its reason through the logger callback.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define GUID "{5d0c2f7e-8a41-4d3b-9b6e-c0c0c0c00003}"
enum { VR_COUNT = 0, VR_INCREMENT = 1 }; /* Integer value references */
typedef enum { INSTANTIATED, INIT_MODE, STEP_MODE, TERMINATED } Phase;

typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
    Phase phase;
    double time; /* s */
    fmi2Integer count, increment;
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

static void set_defaults(Instance *m) {
    m->phase = INSTANTIATED;
    m->time = 0.0;
    m->count = 0;
    m->increment = 1;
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
        logf_(&tmp, fmi2Error, "fmi2Instantiate: CCounter supports co-simulation only");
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

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stopDef, fmi2Real stop) {
    Instance *m = (Instance *)c;
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    if (m->phase != INSTANTIATED) {
        logf_(m, fmi2Error, "fmi2SetupExperiment: only allowed after fmi2Instantiate");
        return fmi2Error;
    }
    m->time = start;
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

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Instance *m = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_COUNT) v[i] = m->count;
        else if (vr[i] == VR_INCREMENT) v[i] = m->increment;
        else {
            logf_(m, fmi2Error, "fmi2GetInteger: unknown value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Instance *m = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_COUNT) {
            logf_(m, fmi2Error, "fmi2SetInteger: count (vr 0) is an output and cannot be set");
            return fmi2Error;
        }
        if (vr[i] != VR_INCREMENT) {
            logf_(m, fmi2Error, "fmi2SetInteger: unknown value reference %u", (unsigned)vr[i]);
            return fmi2Error;
        }
        if (m->phase != INSTANTIATED && m->phase != INIT_MODE) {
            logf_(m, fmi2Error, "fmi2SetInteger: increment is a fixed parameter, settable only before fmi2ExitInitializationMode");
            return fmi2Error;
        }
        m->increment = v[i];
    }
    return fmi2OK;
}

/* no Real, Boolean or String variables: any value reference is unknown */
static fmi2Status no_such(fmi2Component c, const char *fn, size_t n, const fmi2ValueReference vr[]) {
    if (n == 0) return fmi2OK;
    logf_((Instance *)c, fmi2Error, "%s: unknown value reference %u (CCounter has only Integers)", fn, (unsigned)vr[0]);
    return fmi2Error;
}
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) { (void)v; return no_such(c, "fmi2GetReal", n, vr); }
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) { (void)v; return no_such(c, "fmi2SetReal", n, vr); }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { (void)v; return no_such(c, "fmi2GetBoolean", n, vr); }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { (void)v; return no_such(c, "fmi2SetBoolean", n, vr); }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) { (void)v; return no_such(c, "fmi2GetString", n, vr); }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) { (void)v; return no_such(c, "fmi2SetString", n, vr); }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *m = (Instance *)c;
    double tol = 1e-9 * (1.0 + (t < 0 ? -t : t));
    (void)noSetPrior;
    if (m->phase != STEP_MODE) {
        logf_(m, fmi2Error, "fmi2DoStep: only allowed between fmi2ExitInitializationMode and fmi2Terminate");
        return fmi2Error;
    }
    if (h < 0) {
        logf_(m, fmi2Error, "fmi2DoStep: communication step size %g s is negative", h);
        return fmi2Error;
    }
    if (t - m->time > tol || m->time - t > tol) {
        logf_(m, fmi2Error, "fmi2DoStep: communication point %.17g s is not the FMU time %.17g s", t, m->time);
        return fmi2Error;
    }
    m->time = t + h;
    m->count += m->increment;
    return fmi2OK;
}

/* the status of a synchronous FMU that never terminates by itself */
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    if (s != fmi2Terminated) return fmi2Discard;
    (void)c;
    *v = fmi2False;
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
    logf_((Instance *)c, fmi2Error, "%s: not supported by CCounter", fn);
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
