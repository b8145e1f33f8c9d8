/* The FMI 2.0 co-simulation plumbing shared by every native model (see model.h).
 *
 * One copy of this file is compiled with each model's C file and its generated ports header
 * (ports.h includes <FmuName>_ports.h). What FMI 2 and FMI 3 do alike (the instance, the
 * value arrays, modes, stepping, the FMU state) lives in slave_core.h; this file is the FMI
 * 2.0 calls on it: one value reference per element, fmi2Real/Integer/Boolean/String.
 */
#include "fmi2Functions.h"

#define SLAVE_FMI "fmi2"
#define SLAVE_LOGGER_FIELDS fmi2CallbackLogger logger; fmi2ComponentEnvironment env;
#define SLAVE_TYPE_NAMES {"Real", "Integer", "Boolean", "String"}
#include "slave_core.h"

static void slave_emit(Slave *sl, int status, const char *category, const char *text)
{
    /* the logger takes a printf format: pass the text with every '%' doubled */
    char buf[2048];
    size_t j = 0;
    for (const char *p = text; *p && j + 2 < sizeof buf; p++) {
        if (*p == '%') buf[j++] = '%';
        buf[j++] = *p;
    }
    buf[j] = '\0';
    if (sl->logger) sl->logger(sl->env, sl->name ? sl->name : "", (fmi2Status)status,
                               category, buf);
}

static Slave *slave_of(fmi2Component c) { return (Slave *)c; }

static int needs_refresh(const fmi2ValueReference vr[], size_t nvr)
{
    for (size_t k = 0; k < nvr; k++)
        if (vr[k] < (fmi2ValueReference)N_VARS && VAR_KIND[vr[k]] == KIND_OUTPUT) return 1;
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
    if (check_categories(sl, "fmi2SetDebugLogging", nCategories, categories))
        return fmi2Error;
    sl->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

/* --- life cycle ---------------------------------------------------------------------- */
typedef struct { fmi2CallbackLogger logger; fmi2ComponentEnvironment env; } Logger2;

static void set_logger(Slave *sl, void *arg)
{
    sl->logger = ((Logger2 *)arg)->logger;
    sl->env = ((Logger2 *)arg)->env;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation;
    (void)visible;
    Logger2 lg = {functions ? functions->logger : NULL,
                  functions ? functions->componentEnvironment : NULL};
    const char *name = instanceName ? instanceName : "";
    const char *problem = NULL;
    if (fmuType != fmi2CoSimulation)
        problem = "fmi2Instantiate: only fmi2CoSimulation is supported";
    else if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0)
        problem = "fmi2Instantiate: GUID does not match this binary (expected " MODEL_GUID ")";
    Slave *sl = problem ? NULL : slave_new(name, loggingOn ? 1 : 0, set_logger, &lg);
    if (!sl) {
        if (lg.logger) lg.logger(lg.env, name, fmi2Error, "logStatusError",
                                 problem ? problem : "fmi2Instantiate: out of memory");
        return NULL;
    }
    return (fmi2Component)sl;
}

void fmi2FreeInstance(fmi2Component c) { slave_free(slave_of(c)); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    if (!c) return fmi2Error;
    Slave *sl = slave_of(c);
    if (check_mode(sl, "fmi2SetupExperiment", M(MODE_INSTANTIATED))) return fmi2Error;
    return (fmi2Status)core_setup(sl, "fmi2SetupExperiment", startTime, stopTimeDefined,
                                  stopTime);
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
    return c ? (fmi2Status)core_exit_init(slave_of(c)) : fmi2Error;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    return c ? (fmi2Status)core_terminate(slave_of(c)) : fmi2Error;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    return c ? (fmi2Status)core_reset(slave_of(c)) : fmi2Error;
}

/* --- get / set ----------------------------------------------------------------------- */
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    if (!c) return fmi2Error;
    Slave *sl = slave_of(c);
    if (check_access(sl, "fmi2GetReal", vr, nvr, value, 0)) return fmi2Error;
    for (size_t k = 0; k < nvr; k++)
        if (check_vr(sl, "fmi2GetReal", vr[k], vr[k], TYPE_REAL, 0)) return fmi2Error;
    if (needs_refresh(vr, nvr) && refresh(sl)) return fmi2Error;
    for (size_t k = 0; k < nvr; k++) value[k] = sl->r[vr[k]];
    return fmi2OK;
}

static fmi2Status get_int(Slave *sl, const char *fn, int type, const fmi2ValueReference vr[],
                          size_t nvr, fmi2Integer value[])
{
    if (check_access(sl, fn, vr, nvr, value, 0)) return fmi2Error;
    for (size_t k = 0; k < nvr; k++)
        if (check_vr(sl, fn, vr[k], vr[k], type, 0)) return fmi2Error;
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
    if (check_access(sl, "fmi2GetString", vr, nvr, value, 0)) return fmi2Error;
    for (size_t k = 0; k < nvr; k++)
        if (check_vr(sl, "fmi2GetString", vr[k], vr[k], TYPE_STRING, 0)) return fmi2Error;
    if (needs_refresh(vr, nvr) && refresh(sl)) return fmi2Error;
    for (size_t k = 0; k < nvr; k++) value[k] = sl->s[vr[k]];
    return fmi2OK;
}

static int check_set(Slave *sl, const char *fn, int type, const fmi2ValueReference vr[],
                     size_t nvr, const void *value)
{
    if (check_access(sl, fn, vr, nvr, value, 1)) return 1;
    for (size_t k = 0; k < nvr; k++)
        if (check_vr(sl, fn, vr[k], vr[k], type, 1)) return 1;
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
    for (size_t k = 0; k < nvr; k++)
        if (store_string(sl, "fmi2SetString", vr[k], value[k])) return fmi2Error;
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
    int st = core_do_step(sl, currentCommunicationPoint, communicationStepSize);
    /* the model ended the simulation: fmi2Discard, and fmi2Terminated reads true */
    return st == ST_OK && sl->m.terminate ? fmi2Discard : (fmi2Status)st;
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
    *value = slave_of(c)->m.terminate ? fmi2True : fmi2False;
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

/* --- FMU state (layout and checks in slave_core.h) ------------------------------------ */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    return c ? (fmi2Status)core_get_state(slave_of(c), "fmi2GetFMUstate", state) : fmi2Error;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    return c ? (fmi2Status)core_set_state(slave_of(c), "fmi2SetFMUstate", state) : fmi2Error;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    return c ? (fmi2Status)core_free_state(state) : fmi2Error;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    if (!c) return fmi2Error;
    return (fmi2Status)core_state_size(slave_of(c), "fmi2SerializedFMUstateSize", state, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serialized[],
                                 size_t size)
{
    if (!c) return fmi2Error;
    return (fmi2Status)core_serialize(slave_of(c), "fmi2SerializeFMUstate", state,
                                      (unsigned char *)serialized, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serialized[], size_t size,
                                   fmi2FMUstate *state)
{
    if (!c) return fmi2Error;
    return (fmi2Status)core_deserialize(slave_of(c), "fmi2DeSerializeFMUstate",
                                        (const unsigned char *)serialized, size, state);
}
