/* A foreign FMI 2.0 co-simulation FMU in plain C: the paper's circle path.
 *
 * Same ports as our Path FMU (Pd[1..5], Pd_dot[1..5]; parameters size, duration, tilt,
 * start[1..3], orientation[1..2], shape = "circle" only) plus fail_at (s): doStep returns fmi2Error once the
 * communication point reaches it (< 0: never), to test the master's error handling with
 * an FMU that is not ours. Units: m, rad, s.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define N_VARS 21
enum { PD = 0, PD_DOT = 5, SIZE = 10, DURATION, TILT, START, ORIENT = 16, FAIL_AT = 18,
       TIME_OUT = 19, N_REAL = 20 };

typedef struct {
    double r[N_REAL];
    double time;
    fmi2CallbackFunctions cb;
    fmi2String name;
} Instance;

static void logmsg(Instance *c, fmi2Status s, const char *msg) {
    if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, c->name, s, "error", msg);
}

static void evaluate(Instance *c) {
    const double pi = 3.14159265358979323846;
    double k = c->r[SIZE], td = c->r[DURATION], tilt = c->r[TILT], t = c->time;
    double a = 0.5 * pi * t / td, s = sin(a) * sin(a);
    double ds = 2 * sin(a) * cos(a) * 0.5 * pi / td;
    double u = 2 * pi * s, du = 2 * pi * ds;
    double pos[3] = {k * cos(u) - k, k * cos(tilt) * sin(u), k * sin(tilt) * sin(u)};
    double vel[3] = {-k * sin(u) * du, k * cos(tilt) * cos(u) * du, k * sin(tilt) * cos(u) * du};
    for (int i = 0; i < 3; i++) {
        c->r[PD + i] = pos[i] + c->r[START + i];
        c->r[PD_DOT + i] = vel[i];
    }
    c->r[PD + 3] = c->r[ORIENT];
    c->r[PD + 4] = c->r[ORIENT + 1];
    c->r[PD_DOT + 3] = 0.0;
    c->r[PD_DOT + 4] = 0.0;
    c->r[TIME_OUT] = t;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String location, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean logging) {
    if (type != fmi2CoSimulation) return NULL;
    Instance *c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->cb = *cb;
    c->name = name;
    c->r[SIZE] = 0.05;
    c->r[DURATION] = 20.0;
    c->r[TILT] = 0.52359877559829882;
    c->r[START] = 0.0875;
    c->r[START + 2] = 0.4362;
    c->r[ORIENT + 1] = 1.11;
    c->r[FAIL_AT] = -1.0;
    evaluate(c);
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stopDef, fmi2Real stop) {
    ((Instance *)c)->time = start;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (inst->r[DURATION] <= 0) {
        logmsg(inst, fmi2Error, "duration must be > 0 s");
        return fmi2Error;
    }
    evaluate(inst);
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { return fmi2Error; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *inst = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_REAL) return fmi2Error;
        v[i] = inst->r[vr[i]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real v[]) {
    Instance *inst = (Instance *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] < SIZE || vr[i] > FAIL_AT) return fmi2Error; /* parameters only */
        inst->r[vr[i]] = v[i];
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != 0) return fmi2Error;
        v[i] = "circle";
    }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) { return n ? fmi2Error : fmi2OK; }
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    for (size_t i = 0; i < n; i++) { /* shape: only the circle is implemented in C */
        if (vr[i] != 0 || strcmp(v[i], "circle") != 0) {
            logmsg((Instance *)c, fmi2Error, "shape: only \"circle\" is implemented");
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *copy = (Instance *)malloc(sizeof(Instance));
    if (!copy) return fmi2Error;
    memcpy(copy, c, sizeof(Instance));
    *state = copy;
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    memcpy(c, state, sizeof(Instance));
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    free(*state);
    *state = NULL;
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) { return fmi2Error; }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { return fmi2Error; }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { return fmi2Error; }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
    const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) { return fmi2Error; }

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2Integer order[], const fmi2Real value[]) { return fmi2Error; }
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
    const fmi2Integer order[], fmi2Real value[]) { return fmi2Error; }

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *inst = (Instance *)c;
    if (inst->r[FAIL_AT] >= 0 && t >= inst->r[FAIL_AT]) {
        char msg[128];
        snprintf(msg, sizeof msg, "planted failure: fail_at = %g s reached at t = %g s",
                 inst->r[FAIL_AT], t);
        logmsg(inst, fmi2Error, msg);
        return fmi2Error;
    }
    inst->time = t + h;
    evaluate(inst);
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) { return fmi2Error; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) { return fmi2Error; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) { return fmi2Error; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) { return fmi2Error; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) { return fmi2Error; }
