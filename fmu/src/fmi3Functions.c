/*
 * FMI 3.0 entry points of CartPendulum (Co-Simulation and Model Exchange in one binary):
 * they convert FMI 3.0 types and statuses and call the version-independent glue in
 * instance.c (state machine, checks, logging, values, step). What only FMI 3.0 has
 * (the instantiate variants, the types the model has no variables of, clocks,
 * configuration mode, Event Mode in Co-Simulation) is here. The physics is in model.c,
 * the Co-Simulation integrator in stepper.c / dopri5.c.
 */
#include "config.h"

#if FMI_VERSION != 3
#error "fmi3Functions.c is the FMI 3.0 glue; config.h says another FMI version"
#endif

#include <stdbool.h>
#include <stdlib.h>

#include "fmi3Functions.h"
#include "instance.h"

/* The shared instance and the importer's logging callback; memory comes from calloc / free. */
typedef struct {
    Instance instance;   /* first: an fmi3Instance is a pointer to both */
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log_message;
} Fmi3Instance;

static fmi3Status to_fmi3(InstanceStatus status) { return status == STATUS_OK ? fmi3OK : fmi3Error; }

static void host_log(const Instance *instance, InstanceStatus status, const char *category,
                     const char *message) {
    const Fmi3Instance *fmi3 = (const Fmi3Instance *)instance;
    if (fmi3->log_message == NULL) return;
    fmi3->log_message(fmi3->environment, to_fmi3(status), category, message);
}

static void *host_allocate(const Instance *instance, size_t count, size_t size) {
    (void)instance;
    return calloc(count, size);
}

static void host_release(const Instance *instance, void *pointer) {
    (void)instance;
    free(pointer);
}

static const InstanceHost HOST = {
    .log = host_log,
    .allocate = host_allocate,
    .release = host_release,
    .names = {
        .step_state = "StepMode",
        .float_type = "Float64",
        .value_references = "valueReferences",
        .values = "values",
        .states = "continuousStates",
        .n_states = "nContinuousStates",
        .nominals = "nominals",
        .n_event_indicators = "nEventIndicators",
        .fmu_state = "FMUState",
    },
};

#define INSTANCE(c) ((Instance *)(c))

/* -------------------------------------------------------------------------------------- */
/* Version, logging, instantiation                                                         */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    return to_fmi3(instance_set_debug_logging(INSTANCE(c), "fmi3SetDebugLogging", loggingOn, nCategories,
                                              categories));
}

static Fmi3Instance *instantiate(const char *function, InstanceType type, fmi3String instanceName,
                                 fmi3String instantiationToken, fmi3Boolean loggingOn,
                                 fmi3Boolean eventModeUsed, fmi3InstanceEnvironment environment,
                                 fmi3LogMessageCallback logMessage) {
    char message[400] = "";
    if (!instance_check_instantiation(function, "instantiationToken", instanceName, instantiationToken,
                                      message, sizeof message)) {
        if (logMessage) logMessage(environment, fmi3Error, "logStatusError", message);
        return NULL;
    }
    Fmi3Instance *fmi3 = (Fmi3Instance *)calloc(1, sizeof(Fmi3Instance));
    if (fmi3 == NULL) return NULL;
    fmi3->environment = environment;
    fmi3->log_message = logMessage;
    if (!instance_init(&fmi3->instance, &HOST, instanceName, type, loggingOn, eventModeUsed)) {
        free(fmi3);
        return NULL;
    }
    instance_log(&fmi3->instance, STATUS_OK, "logEvents", "%s: instance \"%s\"", function, instanceName);
    return fmi3;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath;
    (void)visible;
    return instantiate("fmi3InstantiateModelExchange", TYPE_MODEL_EXCHANGE, instanceName,
                       instantiationToken, loggingOn, false, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    return instantiate("fmi3InstantiateCoSimulation", TYPE_CO_SIMULATION, instanceName,
                       instantiationToken, loggingOn, eventModeUsed, instanceEnvironment, logMessage);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    if (logMessage) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU offers Co-Simulation and Model "
                   "Exchange only, not Scheduled Execution");
    }
    (void)instanceName;
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) {
    Fmi3Instance *fmi3 = (Fmi3Instance *)c;
    if (fmi3 == NULL) return;
    instance_destroy(&fmi3->instance);
    free(fmi3);
}

/* -------------------------------------------------------------------------------------- */
/* Initialisation, termination, reset                                                      */

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined,
                                       fmi3Float64 stopTime) {
    (void)toleranceDefined;
    (void)tolerance;
    if (instance_setup_experiment(INSTANCE(c), "fmi3EnterInitializationMode", startTime, stopTimeDefined,
                                  stopTime) != STATUS_OK) {
        return fmi3Error;
    }
    return to_fmi3(instance_enter_state(INSTANCE(c), "fmi3EnterInitializationMode", S_INSTANTIATED,
                                        TYPE_ANY, S_INITIALIZATION));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    return to_fmi3(instance_exit_initialization(INSTANCE(c), "fmi3ExitInitializationMode"));
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    return to_fmi3(instance_enter_state(INSTANCE(c), "fmi3EnterEventMode", S_CONTINUOUS_TIME | S_STEP,
                                        TYPE_ANY, S_EVENT));
}

fmi3Status fmi3Terminate(fmi3Instance c) {
    return to_fmi3(instance_enter_state(INSTANCE(c), "fmi3Terminate", S_RUNNING, TYPE_ANY, S_TERMINATED));
}

fmi3Status fmi3Reset(fmi3Instance c) { return to_fmi3(instance_reset(INSTANCE(c), "fmi3Reset")); }

/* -------------------------------------------------------------------------------------- */
/* Getting and setting variable values                                                     */

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues) {
    return to_fmi3(instance_get_float64(INSTANCE(c), "fmi3GetFloat64", valueReferences, nValueReferences,
                                        values, nValues));
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues) {
    return to_fmi3(instance_set_float64(INSTANCE(c), "fmi3SetFloat64", valueReferences, nValueReferences,
                                        values, nValues));
}

fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Boolean values[], size_t nValues) {
    Instance *instance = INSTANCE(c);
    if (!instance_begin_value_access(instance, "fmi3GetBoolean", GETTER_STATES, valueReferences,
                                     nValueReferences, values, nValues)) {
        return fmi3Error;
    }
    for (size_t i = 0; i < nValueReferences; i++) {
        if (instance_get_boolean(instance, "fmi3GetBoolean", valueReferences[i], &values[i]) != STATUS_OK) {
            return fmi3Error;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Boolean values[], size_t nValues) {
    Instance *instance = INSTANCE(c);
    if (!instance_begin_value_access(instance, "fmi3SetBoolean", SETTER_STATES, valueReferences,
                                     nValueReferences, values, nValues)) {
        return fmi3Error;
    }
    for (size_t i = 0; i < nValueReferences; i++) {
        if (instance_set_boolean(instance, "fmi3SetBoolean", valueReferences[i], values[i]) != STATUS_OK) {
            return fmi3Error;
        }
    }
    return fmi3OK;
}

/* The model has no variables of the remaining types: any value reference is unknown. */
#define NO_VARIABLES_OF_TYPE(function, type_name, value_type, states)                                  \
    fmi3Status function(fmi3Instance c, const fmi3ValueReference valueReferences[],                      \
                        size_t nValueReferences, value_type values[], size_t nValues) {                  \
        (void)values;                                                                                    \
        (void)nValues;                                                                                   \
        return to_fmi3(instance_no_variables(INSTANCE(c), #function, states, type_name, valueReferences, \
                                             nValueReferences));                                         \
    }

NO_VARIABLES_OF_TYPE(fmi3GetFloat32, "Float32", fmi3Float32, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetInt8, "Int8", fmi3Int8, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetUInt8, "UInt8", fmi3UInt8, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetInt16, "Int16", fmi3Int16, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetUInt16, "UInt16", fmi3UInt16, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetInt32, "Int32", fmi3Int32, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetUInt32, "UInt32", fmi3UInt32, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetInt64, "Int64", fmi3Int64, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetUInt64, "UInt64", fmi3UInt64, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetString, "String", fmi3String, GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetFloat32, "Float32", const fmi3Float32, SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetInt8, "Int8", const fmi3Int8, SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetUInt8, "UInt8", const fmi3UInt8, SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetInt16, "Int16", const fmi3Int16, SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetUInt16, "UInt16", const fmi3UInt16, SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetInt32, "Int32", const fmi3Int32, SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetUInt32, "UInt32", const fmi3UInt32, SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetInt64, "Int64", const fmi3Int64, SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetUInt64, "UInt64", const fmi3UInt64, SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetString, "String", const fmi3String, SETTER_STATES)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return to_fmi3(instance_no_variables(INSTANCE(c), "fmi3GetBinary", GETTER_STATES, "Binary",
                                         valueReferences, nValueReferences));
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return to_fmi3(instance_no_variables(INSTANCE(c), "fmi3SetBinary", SETTER_STATES, "Binary",
                                         valueReferences, nValueReferences));
}

/* Clocks: no state check, as before; an empty request is answered. */
fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[]) {
    (void)values;
    if (nValueReferences == 0) return fmi3OK;
    return to_fmi3(instance_fail(INSTANCE(c), "fmi3GetClock", "no Clock variable has value reference %u",
                                 valueReferences ? valueReferences[0] : 0u));
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[]) {
    (void)values;
    if (nValueReferences == 0) return fmi3OK;
    return to_fmi3(instance_fail(INSTANCE(c), "fmi3SetClock", "no Clock variable has value reference %u",
                                 valueReferences ? valueReferences[0] : 0u));
}

/* -------------------------------------------------------------------------------------- */
/* Dependencies, FMU state, derivatives                                                    */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference;
    (void)nDependencies;
    return to_fmi3(instance_fail(INSTANCE(c), "fmi3GetNumberOfVariableDependencies", "dependencies are "
                                 "declared in modelDescription.xml only (providesPerElementDependencies "
                                 "= false)"));
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return to_fmi3(instance_fail(INSTANCE(c), "fmi3GetVariableDependencies", "dependencies are "
                                 "declared in modelDescription.xml only (providesPerElementDependencies "
                                 "= false)"));
}

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    return to_fmi3(instance_get_fmu_state(INSTANCE(c), "fmi3GetFMUState", FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState) {
    return to_fmi3(instance_set_fmu_state(INSTANCE(c), "fmi3SetFMUState", FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    return to_fmi3(instance_free_fmu_state(INSTANCE(c), "fmi3FreeFMUState", FMUState));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size) {
    (void)FMUState;
    (void)size;
    return to_fmi3(instance_fail(INSTANCE(c), "fmi3SerializedFMUStateSize", "serialisation is not "
                                 "supported (canSerializeFMUState = false)"));
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size) {
    (void)FMUState;
    (void)serializedState;
    (void)size;
    return to_fmi3(instance_fail(INSTANCE(c), "fmi3SerializeFMUState", "serialisation is not "
                                 "supported (canSerializeFMUState = false)"));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    (void)serializedState;
    (void)size;
    (void)FMUState;
    return to_fmi3(instance_fail(INSTANCE(c), "fmi3DeserializeFMUState", "serialisation is not "
                                 "supported (canSerializeFMUState = false)"));
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns;
    (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    return to_fmi3(instance_fail(INSTANCE(c), "fmi3GetDirectionalDerivative", "directional derivatives "
                                 "are not provided (providesDirectionalDerivatives = false)"));
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns,
                                    const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns;
    (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    return to_fmi3(instance_fail(INSTANCE(c), "fmi3GetAdjointDerivative", "adjoint derivatives are "
                                 "not provided (providesAdjointDerivatives = false)"));
}

/* -------------------------------------------------------------------------------------- */
/* Configuration mode and clocks: the model has no structural parameters and no clocks     */

static fmi3Status no_structural_parameters(fmi3Instance c, const char *function) {
    return to_fmi3(instance_fail(INSTANCE(c), function, "the model has no structural parameters"));
}

static fmi3Status no_clocks(fmi3Instance c, const char *function) {
    return to_fmi3(instance_fail(INSTANCE(c), function, "the model has no clocks"));
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    return no_structural_parameters(c, "fmi3EnterConfigurationMode");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    return no_structural_parameters(c, "fmi3ExitConfigurationMode");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers;
    return no_clocks(c, "fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers;
    return no_clocks(c, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return no_clocks(c, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return no_clocks(c, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)valueReferences; (void)nValueReferences; (void)intervals;
    return no_clocks(c, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return no_clocks(c, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return no_clocks(c, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return no_clocks(c, "fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) {
    return instance_allowed(INSTANCE(c), "fmi3EvaluateDiscreteStates", S_EVENT) ? fmi3OK : fmi3Error;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime) {
    if (!instance_allowed(INSTANCE(c), "fmi3UpdateDiscreteStates", S_EVENT)) return fmi3Error;
    /* The model has no discrete states and no events. */
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = false;
    if (terminateSimulation) *terminateSimulation = false;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = false;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = false;
    if (nextEventTimeDefined) *nextEventTimeDefined = false;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

/* -------------------------------------------------------------------------------------- */
/* Model Exchange                                                                          */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    return to_fmi3(instance_enter_state(INSTANCE(c), "fmi3EnterContinuousTimeMode", S_EVENT,
                                        TYPE_MODEL_EXCHANGE, S_CONTINUOUS_TIME));
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint;
    if (instance_completed_integrator_step(INSTANCE(c), "fmi3CompletedIntegratorStep", enterEventMode,
                                           terminateSimulation) != STATUS_OK) {
        return fmi3Error;
    }
    *enterEventMode = false;
    *terminateSimulation = false;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    return to_fmi3(instance_set_time(INSTANCE(c), "fmi3SetTime", time));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[], size_t nContinuousStates) {
    return to_fmi3(instance_set_continuous_states(INSTANCE(c), "fmi3SetContinuousStates", continuousStates,
                                                  nContinuousStates));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[], size_t nContinuousStates) {
    return to_fmi3(instance_get_derivatives(INSTANCE(c), "fmi3GetContinuousStateDerivatives", derivatives,
                                            nContinuousStates));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    (void)eventIndicators;
    return to_fmi3(instance_get_event_indicators(INSTANCE(c), "fmi3GetEventIndicators", nEventIndicators));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    return to_fmi3(instance_get_continuous_states(INSTANCE(c), "fmi3GetContinuousStates", continuousStates,
                                                  nContinuousStates));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nContinuousStates) {
    return to_fmi3(instance_get_nominals(INSTANCE(c), "fmi3GetNominalsOfContinuousStates", nominals,
                                         nContinuousStates));
}

/* A count the model fixes: the pointer must be valid in any state. */
static fmi3Status get_count(fmi3Instance c, const char *function, size_t *count, const char *argument,
                            size_t value) {
    Instance *instance = INSTANCE(c);
    if (!instance_allowed(instance, function, S_ANY_ALIVE) ||
        !instance_require_pointer(instance, function, count, 1, argument)) {
        return fmi3Error;
    }
    *count = value;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators) {
    return get_count(c, "fmi3GetNumberOfEventIndicators", nEventIndicators, "nEventIndicators", 0);
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates) {
    return get_count(c, "fmi3GetNumberOfContinuousStates", nContinuousStates, "nContinuousStates", N_STATES);
}

/* -------------------------------------------------------------------------------------- */
/* Co-Simulation                                                                           */

fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    return to_fmi3(instance_enter_state(INSTANCE(c), "fmi3EnterStepMode", S_EVENT, TYPE_CO_SIMULATION,
                                        S_STEP));
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues) {
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    return to_fmi3(instance_fail(INSTANCE(c), "fmi3GetOutputDerivatives", "output derivatives are not "
                                 "provided (maxOutputDerivativeOrder = 0)"));
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime) {
    Instance *instance = INSTANCE(c);
    (void)noSetFMUStatePriorToCurrentPoint;
    /* The state and the output pointers are checked before the step's arguments. */
    if (!instance_can_step(instance, "fmi3DoStep") ||
        !instance_require_pointer(instance, "fmi3DoStep", eventHandlingNeeded, 1, "eventHandlingNeeded") ||
        !instance_require_pointer(instance, "fmi3DoStep", terminateSimulation, 1, "terminateSimulation") ||
        !instance_require_pointer(instance, "fmi3DoStep", earlyReturn, 1, "earlyReturn") ||
        !instance_require_pointer(instance, "fmi3DoStep", lastSuccessfulTime, 1, "lastSuccessfulTime")) {
        return fmi3Error;
    }
    *eventHandlingNeeded = false;
    *terminateSimulation = false;
    *earlyReturn = false;
    const InstanceStatus status = instance_do_step(instance, "fmi3DoStep", currentCommunicationPoint,
                                                   communicationStepSize);
    /* The step's end on success, its start on failure. */
    *lastSuccessfulTime = instance->time;
    return to_fmi3(status);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference;
    (void)activationTime;
    return to_fmi3(instance_fail(INSTANCE(c), "fmi3ActivateModelPartition", "Scheduled Execution is not "
                                 "supported"));
}
