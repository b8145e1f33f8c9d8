/* The FMI 3.0 co-simulation plumbing shared by every native model (see model.h).
 *
 * The FMI 3 twin of fmi2_slave.c, compiled with the same model file and ports header; what
 * both versions do alike lives in slave_core.h. The FMI 3 side:
 * - every port is ONE variable: a vector port is an array whose value reference is that of
 *   its first flat element (VR_<port> in the ports header), holding VAR_WIDTH elements;
 *   a get/set of vr[] moves the concatenation of their elements (nValues in total);
 * - the independent variable `time` has value reference VR_TIME (N_VARS) and can be read
 *   as a Float64;
 * - Real is Float64, Integer Int32, Boolean fmi3Boolean (bool), String fmi3String;
 *   other types, Binary and clocks: the model has none, a call naming one is an error;
 * - co-simulation only, without event mode, early return or intermediate update;
 *   fmi3DoStep reports terminateSimulation when the model asks to end (model.h);
 * - the functions of the other interface types and of unused features exist (the standard
 *   asks for every symbol) and return fmi3Error with the reason logged.
 */
#include "fmi3Functions.h"

#define SLAVE_FMI "fmi3"
#define SLAVE_LOGGER_FIELDS fmi3LogMessageCallback logger; fmi3InstanceEnvironment env;
#define SLAVE_TYPE_NAMES {"Float64", "Int32", "Boolean", "String"}
#include "slave_core.h"

static void slave_emit(Slave *sl, int status, const char *category, const char *text)
{
    if (sl->logger) sl->logger(sl->env, (fmi3Status)status, category, text);
}

static Slave *slave_of(fmi3Instance c) { return (Slave *)c; }

#define VR_TIME ((fmi3ValueReference)N_VARS)

static unsigned width_of(fmi3ValueReference vr)
{
    return vr == VR_TIME ? 1u : (unsigned)VAR_WIDTH[vr];
}

/* Check the variables vr[] for a get (set = 0) or set (set = 1) of `type`, and that
 * their elements number nValues in total. 0 when they may be accessed. */
static int check_vars(Slave *sl, const char *fn, const fmi3ValueReference vr[], size_t nvr,
                      const void *values, size_t nValues, int type, int set)
{
    if (check_access(sl, fn, vr, nvr, values, set)) return 1;
    size_t total = 0;
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] == VR_TIME && type == TYPE_REAL) {
            if (set) {
                log_error(sl, "%s: value reference %u is the independent variable time and "
                          "cannot be set", fn, (unsigned)vr[k]);
                return 1;
            }
            total += 1;
            continue;
        }
        if (vr[k] < (fmi3ValueReference)N_VARS && VAR_WIDTH[vr[k]] == 0) {
            log_error(sl, "%s: unknown value reference %u (an element inside an array "
                      "variable, not a variable)", fn, (unsigned)vr[k]);
            return 1;
        }
        if (check_vr(sl, fn, vr[k], vr[k], type, set)) return 1;
        total += (size_t)VAR_WIDTH[vr[k]];
    }
    if (total != nValues) {
        log_error(sl, "%s: nValues = %zu, but the %zu variable%s hold%s %zu value%s", fn,
                  nValues, nvr, nvr == 1 ? "" : "s", nvr == 1 ? "s" : "", total,
                  total == 1 ? "" : "s");
        return 1;
    }
    return 0;
}

static int needs_refresh(const fmi3ValueReference vr[], size_t nvr)
{
    for (size_t k = 0; k < nvr; k++)
        if (vr[k] != VR_TIME && VAR_KIND[vr[k]] == KIND_OUTPUT) return 1;
    return 0;
}

/* elements of the (checked) variables vr[], in order, for a copy loop */
#define FOR_ELEMENTS(vr, nvr, slot)                                               \
    for (size_t k_ = 0, j_ = 0; k_ < (nvr); k_++)                                 \
        for (unsigned slot = (vr)[k_]; slot < (vr)[k_] + width_of((vr)[k_]); slot++, j_++)

/* --- version, logging ---------------------------------------------------------------- */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    if (!c) return fmi3Error;
    Slave *sl = slave_of(c);
    if (check_categories(sl, "fmi3SetDebugLogging", nCategories, categories))
        return fmi3Error;
    sl->logging_on = loggingOn ? 1 : 0;
    return fmi3OK;
}

/* --- life cycle ---------------------------------------------------------------------- */
typedef struct { fmi3LogMessageCallback logger; fmi3InstanceEnvironment env; } Logger3;

static void set_logger(Slave *sl, void *arg)
{
    sl->logger = ((Logger3 *)arg)->logger;
    sl->env = ((Logger3 *)arg)->env;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)resourcePath;
    (void)visible;
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    Logger3 lg = {logMessage, instanceEnvironment};
    const char *problem = NULL;
    if (!instantiationToken || strcmp(instantiationToken, MODEL_GUID) != 0)
        problem = "fmi3InstantiateCoSimulation: " MODEL_IDENTIFIER ": instantiationToken does "
                  "not match this binary (expected " MODEL_GUID ")";
    else if (eventModeUsed)
        problem = "fmi3InstantiateCoSimulation: " MODEL_IDENTIFIER " has no event mode "
                  "(hasEventMode = false): instantiate it with eventModeUsed = false";
    else if (nRequiredIntermediateVariables > 0)
        problem = "fmi3InstantiateCoSimulation: " MODEL_IDENTIFIER " provides no intermediate "
                  "update (providesIntermediateUpdate = false): "
                  "nRequiredIntermediateVariables must be 0";
    Slave *sl = problem ? NULL
                        : slave_new(instanceName ? instanceName : "", loggingOn ? 1 : 0,
                                    set_logger, &lg);
    if (!sl) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       problem ? problem : "fmi3InstantiateCoSimulation: out of memory");
        return NULL;
    }
    /* earlyReturnAllowed only permits an early return; this FMU never takes one */
    if (earlyReturnAllowed)
        log_call(sl, "fmi3InstantiateCoSimulation: earlyReturnAllowed: steps never return "
                 "early");
    return (fmi3Instance)sl;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: " MODEL_IDENTIFIER " is a co-simulation "
                   "FMU only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: " MODEL_IDENTIFIER " is a "
                   "co-simulation FMU only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) { slave_free(slave_of(c)); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    if (!c) return fmi3Error;
    Slave *sl = slave_of(c);
    const char *fn = "fmi3EnterInitializationMode";
    if (check_mode(sl, fn, M(MODE_INSTANTIATED))) return fmi3Error;
    if (core_setup(sl, fn, startTime, stopTimeDefined, stopTime) != ST_OK) return fmi3Error;
    sl->mode = MODE_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    return c ? (fmi3Status)core_exit_init(slave_of(c)) : fmi3Error;
}

fmi3Status fmi3Terminate(fmi3Instance c)
{
    return c ? (fmi3Status)core_terminate(slave_of(c)) : fmi3Error;
}

fmi3Status fmi3Reset(fmi3Instance c)
{
    return c ? (fmi3Status)core_reset(slave_of(c)) : fmi3Error;
}

/* --- get / set: Float64, Int32, Boolean, String --------------------------------------- */
fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues)
{
    if (!c) return fmi3Error;
    Slave *sl = slave_of(c);
    if (check_vars(sl, "fmi3GetFloat64", vr, nvr, values, nValues, TYPE_REAL, 0) ||
        (needs_refresh(vr, nvr) && refresh(sl)))
        return fmi3Error;
    FOR_ELEMENTS(vr, nvr, e) values[j_] = e == VR_TIME ? sl->m.t : sl->r[e];
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues)
{
    if (!c) return fmi3Error;
    Slave *sl = slave_of(c);
    if (check_vars(sl, "fmi3GetInt32", vr, nvr, values, nValues, TYPE_INTEGER, 0) ||
        (needs_refresh(vr, nvr) && refresh(sl)))
        return fmi3Error;
    FOR_ELEMENTS(vr, nvr, e) values[j_] = (fmi3Int32)sl->i[e];
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean values[], size_t nValues)
{
    if (!c) return fmi3Error;
    Slave *sl = slave_of(c);
    if (check_vars(sl, "fmi3GetBoolean", vr, nvr, values, nValues, TYPE_BOOLEAN, 0) ||
        (needs_refresh(vr, nvr) && refresh(sl)))
        return fmi3Error;
    FOR_ELEMENTS(vr, nvr, e) values[j_] = sl->i[e] != 0;
    return fmi3OK;
}

fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues)
{
    if (!c) return fmi3Error;
    Slave *sl = slave_of(c);
    if (check_vars(sl, "fmi3GetString", vr, nvr, values, nValues, TYPE_STRING, 0) ||
        (needs_refresh(vr, nvr) && refresh(sl)))
        return fmi3Error;
    FOR_ELEMENTS(vr, nvr, e) values[j_] = sl->s[e];
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues)
{
    if (!c) return fmi3Error;
    Slave *sl = slave_of(c);
    if (check_vars(sl, "fmi3SetFloat64", vr, nvr, values, nValues, TYPE_REAL, 1))
        return fmi3Error;
    FOR_ELEMENTS(vr, nvr, e) sl->r[e] = values[j_];
    sl->dirty = 1;
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues)
{
    if (!c) return fmi3Error;
    Slave *sl = slave_of(c);
    if (check_vars(sl, "fmi3SetInt32", vr, nvr, values, nValues, TYPE_INTEGER, 1))
        return fmi3Error;
    FOR_ELEMENTS(vr, nvr, e) sl->i[e] = (int)values[j_];
    sl->dirty = 1;
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues)
{
    if (!c) return fmi3Error;
    Slave *sl = slave_of(c);
    if (check_vars(sl, "fmi3SetBoolean", vr, nvr, values, nValues, TYPE_BOOLEAN, 1))
        return fmi3Error;
    FOR_ELEMENTS(vr, nvr, e) sl->i[e] = values[j_] ? 1 : 0;
    sl->dirty = 1;
    return fmi3OK;
}

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues)
{
    if (!c) return fmi3Error;
    Slave *sl = slave_of(c);
    const char *fn = "fmi3SetString";
    if (check_vars(sl, fn, vr, nvr, values, nValues, TYPE_STRING, 1)) return fmi3Error;
    for (size_t j = 0; j < nValues; j++) {
        if (!values[j]) {
            log_error(sl, "%s: NULL string at value %zu", fn, j);
            return fmi3Error;
        }
    }
    FOR_ELEMENTS(vr, nvr, e) if (store_string(sl, fn, e, values[j_])) return fmi3Error;
    sl->dirty = 1;
    return fmi3OK;
}

/* --- types the model has none of ------------------------------------------------------ */
/* OK for an empty request; else an error naming the variable's actual type */
static fmi3Status no_such_type(fmi3Instance c, const char *fn, const char *type,
                               const fmi3ValueReference vr[], size_t nvr)
{
    if (!c) return fmi3Error;
    Slave *sl = slave_of(c);
    if (check_mode(sl, fn, ANY_LIVE | M(MODE_TERMINATED))) return fmi3Error;
    if (nvr == 0) return fmi3OK;
    if (!vr) {
        log_error(sl, "%s: NULL value reference array", fn);
    } else if (vr[0] < (fmi3ValueReference)N_VARS && VAR_WIDTH[vr[0]] > 0) {
        log_error(sl, "%s: value reference %u is a %s variable, not %s (the model has no %s "
                  "variables)", fn, (unsigned)vr[0], TYPE_NAME[VAR_TYPE[vr[0]]], type, type);
    } else {
        log_error(sl, "%s: unknown value reference %u (the model has no %s variables)", fn,
                  (unsigned)vr[0], type);
    }
    return fmi3Error;
}

#define NO_SUCH_TYPE(T, CT)                                                                \
    fmi3Status fmi3Get##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,       \
                          CT values[], size_t nValues)                                     \
    {                                                                                      \
        (void)values; (void)nValues;                                                       \
        return no_such_type(c, "fmi3Get" #T, #T, vr, nvr);                                 \
    }                                                                                      \
    fmi3Status fmi3Set##T(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,       \
                          const CT values[], size_t nValues)                               \
    {                                                                                      \
        (void)values; (void)nValues;                                                       \
        return no_such_type(c, "fmi3Set" #T, #T, vr, nvr);                                 \
    }

NO_SUCH_TYPE(Float32, fmi3Float32)
NO_SUCH_TYPE(Int8, fmi3Int8)
NO_SUCH_TYPE(UInt8, fmi3UInt8)
NO_SUCH_TYPE(Int16, fmi3Int16)
NO_SUCH_TYPE(UInt16, fmi3UInt16)
NO_SUCH_TYPE(UInt32, fmi3UInt32)
NO_SUCH_TYPE(Int64, fmi3Int64)
NO_SUCH_TYPE(UInt64, fmi3UInt64)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueSizes; (void)values; (void)nValues;
    return no_such_type(c, "fmi3GetBinary", "Binary", vr, nvr);
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes; (void)values; (void)nValues;
    return no_such_type(c, "fmi3SetBinary", "Binary", vr, nvr);
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[])
{
    (void)values;
    return no_such_type(c, "fmi3GetClock", "Clock", vr, nvr);
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[])
{
    (void)values;
    return no_such_type(c, "fmi3SetClock", "Clock", vr, nvr);
}

/* --- stepping ------------------------------------------------------------------------ */
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi3Error;
    Slave *sl = slave_of(c);
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        log_error(sl, "fmi3DoStep: NULL output argument");
        return fmi3Error;
    }
    int st = core_do_step(sl, currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = st == ST_OK && sl->m.terminate ? fmi3True : fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = sl->m.t;
    return (fmi3Status)st;
}

/* --- FMU state (layout and checks in slave_core.h) ------------------------------------ */
fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state)
{
    return c ? (fmi3Status)core_get_state(slave_of(c), "fmi3GetFMUState", state) : fmi3Error;
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state)
{
    return c ? (fmi3Status)core_set_state(slave_of(c), "fmi3SetFMUState", state) : fmi3Error;
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state)
{
    return c ? (fmi3Status)core_free_state(state) : fmi3Error;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size)
{
    if (!c) return fmi3Error;
    return (fmi3Status)core_state_size(slave_of(c), "fmi3SerializedFMUStateSize", state, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte serialized[],
                                 size_t size)
{
    if (!c) return fmi3Error;
    return (fmi3Status)core_serialize(slave_of(c), "fmi3SerializeFMUState", state, serialized,
                                      size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serialized[], size_t size,
                                   fmi3FMUState *state)
{
    if (!c) return fmi3Error;
    return (fmi3Status)core_deserialize(slave_of(c), "fmi3DeserializeFMUState", serialized,
                                        size, state);
}

/* --- features this FMU does not have: fmi3Error with the reason ----------------------- */
static fmi3Status refuse(fmi3Instance c, const char *fn, const char *why)
{
    if (c) log_error(slave_of(c), "%s: %s (%s)", fn, why, MODEL_IDENTIFIER);
    return fmi3Error;
}

#define NO_EVENTS "no event mode (hasEventMode = false)"
#define NO_ME "a co-simulation FMU only (no model exchange)"
#define NO_CLOCKS "no clocks"

fmi3Status fmi3EnterEventMode(fmi3Instance c) { return refuse(c, "fmi3EnterEventMode", NO_EVENTS); }
fmi3Status fmi3EnterStepMode(fmi3Instance c) { return refuse(c, "fmi3EnterStepMode", NO_EVENTS); }
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c)
{
    return refuse(c, "fmi3EvaluateDiscreteStates", NO_EVENTS);
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate; (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged; (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined; (void)nextEventTime;
    return refuse(c, "fmi3UpdateDiscreteStates", NO_EVENTS);
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c)
{
    return refuse(c, "fmi3EnterConfigurationMode", "no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c)
{
    return refuse(c, "fmi3ExitConfigurationMode", "no structural parameters");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference; (void)nDependencies;
    return refuse(c, "fmi3GetNumberOfVariableDependencies",
                  "providesPerElementDependencies = false (see the ModelStructure)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return refuse(c, "fmi3GetVariableDependencies",
                  "providesPerElementDependencies = false (see the ModelStructure)");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return refuse(c, "fmi3GetDirectionalDerivative", "providesDirectionalDerivatives = false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return refuse(c, "fmi3GetAdjointDerivative", "providesAdjointDerivatives = false");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    return refuse(c, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    return refuse(c, "fmi3GetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    return refuse(c, "fmi3GetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    return refuse(c, "fmi3GetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return refuse(c, "fmi3GetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                  const fmi3Float64 intervals[])
{
    (void)vr; (void)nvr; (void)intervals;
    return refuse(c, "fmi3SetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return refuse(c, "fmi3SetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    return refuse(c, "fmi3SetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return refuse(c, "fmi3SetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference; (void)activationTime;
    return refuse(c, "fmi3ActivateModelPartition", "no scheduled execution");
}

/* model exchange */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c)
{
    return refuse(c, "fmi3EnterContinuousTimeMode", NO_ME);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return refuse(c, "fmi3CompletedIntegratorStep", NO_ME);
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time)
{
    (void)time;
    return refuse(c, "fmi3SetTime", NO_ME);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return refuse(c, "fmi3SetContinuousStates", NO_ME);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    (void)derivatives; (void)nContinuousStates;
    return refuse(c, "fmi3GetContinuousStateDerivatives", NO_ME);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators)
{
    (void)eventIndicators; (void)nEventIndicators;
    return refuse(c, "fmi3GetEventIndicators", NO_ME);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return refuse(c, "fmi3GetContinuousStates", NO_ME);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    (void)nominals; (void)nContinuousStates;
    return refuse(c, "fmi3GetNominalsOfContinuousStates", NO_ME);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    return refuse(c, "fmi3GetNumberOfEventIndicators", NO_ME);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    return refuse(c, "fmi3GetNumberOfContinuousStates", NO_ME);
}
