/* CTypes: an FMI 2.0 co-simulation FMU in plain C, a direct feedthrough of every FMI 2.0 type.
 *
 * Inputs real_in, int_in, bool_in, enum_in (Enumeration Option, items 1..3) and string_in;
 * outputs real_out = gain * real_in, int_out, bool_out, enum_out, string_out equal to the
 * inputs at once (no step needed), plus the Real output count = completed doSteps.
 * Value references are numbered per base type (Integer and Enumeration share one range).
 * Strings are copied in and owned here; getters return these buffers. Every error is
 * logged with its reason through the logger callback.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define GUID "{5d0c2f7e-8a41-4d3b-9b6e-c0c0c0c00001}"
enum { VR_REAL_IN = 0, VR_REAL_OUT = 1, VR_GAIN = 2, VR_COUNT = 3 }; /* Real */
enum { VR_INT_IN = 0, VR_INT_OUT = 1, VR_ENUM_IN = 2, VR_ENUM_OUT = 3 }; /* Integer */
enum { VR_BOOL_IN = 0, VR_BOOL_OUT = 1 }; /* Boolean */
enum { VR_STRING_IN = 0, VR_STRING_OUT = 1 }; /* String */
enum { OPTION_FIRST = 1, OPTION_LAST = 3 }; /* items of the Enumeration Option */
typedef enum { INSTANTIATED, INIT_MODE, STEP_MODE, TERMINATED } Phase;

typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
    Phase phase;
    double time; /* s */
    double real_in, gain, count;
    fmi2Integer int_in, enum_in;
    fmi2Boolean bool_in;
    char *string_in; /* owned copy */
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

/* start values; fmi2False if the empty string cannot be allocated */
static fmi2Boolean set_defaults(Instance *m) {
    m->phase = INSTANTIATED;
    m->time = 0.0;
    m->real_in = 0.0;
    m->gain = 1.0;
    m->count = 0.0;
    m->int_in = 0;
    m->enum_in = OPTION_FIRST;
    m->bool_in = fmi2False;
    free(m->string_in);
    m->string_in = copy_string("");
    return m->string_in != NULL;
}

static fmi2Boolean inputs_settable(Instance *m, const char *fn) {
    if (m->phase == TERMINATED) {
        logf_(m, fmi2Error, "%s: inputs cannot be set after fmi2Terminate", fn);
        return fmi2False;
    }
    return fmi2True;
}

static fmi2Status not_settable(Instance *m, const char *fn, const char *name, unsigned vr) {
    logf_(m, fmi2Error, "%s: %s (vr %u) is an output and cannot be set", fn, name, vr);
    return fmi2Error;
}

static fmi2Status unknown_vr(Instance *m, const char *fn, unsigned vr) {
    logf_(m, fmi2Error, "%s: unknown value reference %u", fn, vr);
    return fmi2Error;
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
        logf_(&tmp, fmi2Error, "fmi2Instantiate: CTypes supports co-simulation only");
        return NULL;
    }
    if (!guid || strcmp(guid, GUID) != 0) {
        logf_(&tmp, fmi2Error, "fmi2Instantiate: GUID %s does not match %s", guid ? guid : "NULL", GUID);
        return NULL;
    }
    m = (Instance *)calloc(1, sizeof *m);
    if (!m || !(m->name = copy_string(name ? name : "")) || !set_defaults(m)) {
        if (m) free(m->name);
        free(m);
        logf_(&tmp, fmi2Error, "fmi2Instantiate: out of memory");
        return NULL;
    }
    m->cb = *cb;
    return m;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *m = (Instance *)c;
    if (!m) return;
    free(m->string_in);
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
    Instance *m = (Instance *)c;
    if (!set_defaults(m)) {
        logf_(m, fmi2Error, "fmi2Reset: out of memory");
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *m = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case VR_REAL_IN: v[i] = m->real_in; break;
        case VR_REAL_OUT: v[i] = m->gain * m->real_in; break;
        case VR_GAIN: v[i] = m->gain; break;
        case VR_COUNT: v[i] = m->count; break;
        default: return unknown_vr(m, "fmi2GetReal", vr[i]);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *m = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case VR_REAL_IN:
            if (!inputs_settable(m, "fmi2SetReal")) return fmi2Error;
            m->real_in = v[i];
            break;
        case VR_GAIN:
            if (m->phase != INSTANTIATED && m->phase != INIT_MODE) {
                logf_(m, fmi2Error, "fmi2SetReal: gain is a fixed parameter, settable only before fmi2ExitInitializationMode");
                return fmi2Error;
            }
            m->gain = v[i];
            break;
        case VR_REAL_OUT: return not_settable(m, "fmi2SetReal", "real_out", vr[i]);
        case VR_COUNT: return not_settable(m, "fmi2SetReal", "count", vr[i]);
        default: return unknown_vr(m, "fmi2SetReal", vr[i]);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Instance *m = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case VR_INT_IN: case VR_INT_OUT: v[i] = m->int_in; break;
        case VR_ENUM_IN: case VR_ENUM_OUT: v[i] = m->enum_in; break;
        default: return unknown_vr(m, "fmi2GetInteger", vr[i]);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Instance *m = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        switch (vr[i]) {
        case VR_INT_IN:
            if (!inputs_settable(m, "fmi2SetInteger")) return fmi2Error;
            m->int_in = v[i];
            break;
        case VR_ENUM_IN:
            if (!inputs_settable(m, "fmi2SetInteger")) return fmi2Error;
            if (v[i] < OPTION_FIRST || v[i] > OPTION_LAST) {
                logf_(m, fmi2Error, "fmi2SetInteger: enum_in = %d is no item of Option (%d..%d)",
                      (int)v[i], OPTION_FIRST, OPTION_LAST);
                return fmi2Error;
            }
            m->enum_in = v[i];
            break;
        case VR_INT_OUT: return not_settable(m, "fmi2SetInteger", "int_out", vr[i]);
        case VR_ENUM_OUT: return not_settable(m, "fmi2SetInteger", "enum_out", vr[i]);
        default: return unknown_vr(m, "fmi2SetInteger", vr[i]);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Instance *m = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_BOOL_IN && vr[i] != VR_BOOL_OUT) return unknown_vr(m, "fmi2GetBoolean", vr[i]);
        v[i] = m->bool_in;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Instance *m = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_BOOL_OUT) return not_settable(m, "fmi2SetBoolean", "bool_out", vr[i]);
        if (vr[i] != VR_BOOL_IN) return unknown_vr(m, "fmi2SetBoolean", vr[i]);
        if (!inputs_settable(m, "fmi2SetBoolean")) return fmi2Error;
        m->bool_in = v[i] ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    Instance *m = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_STRING_IN && vr[i] != VR_STRING_OUT) return unknown_vr(m, "fmi2GetString", vr[i]);
        v[i] = m->string_in; /* valid until the next fmi2SetString or fmi2FreeInstance */
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    Instance *m = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        char *copy;
        if (vr[i] == VR_STRING_OUT) return not_settable(m, "fmi2SetString", "string_out", vr[i]);
        if (vr[i] != VR_STRING_IN) return unknown_vr(m, "fmi2SetString", vr[i]);
        if (!inputs_settable(m, "fmi2SetString")) return fmi2Error;
        if (!v[i]) {
            logf_(m, fmi2Error, "fmi2SetString: string_in must not be NULL");
            return fmi2Error;
        }
        if (!(copy = copy_string(v[i]))) {
            logf_(m, fmi2Error, "fmi2SetString: out of memory for %lu bytes", (unsigned long)strlen(v[i]));
            return fmi2Error;
        }
        free(m->string_in);
        m->string_in = copy;
    }
    return fmi2OK;
}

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
    m->count += 1.0;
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
    logf_((Instance *)c, fmi2Error, "%s: not supported by CTypes", fn);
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
