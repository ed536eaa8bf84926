/*
 * FMI 3.0 Co-Simulation entry points of the controller FMU: they convert the FMI 3.0
 * types and statuses and call the version-independent part in cfmu.c. Every function
 * of the FMI 3.0 API is exported; what the FMU does not offer (Model Exchange, Scheduled
 * Execution, Event Mode, clocks, configuration mode, FMU state, derivatives) returns
 * fmi3Error with a log line saying so. The arithmetic is the controller's C core.
 */
#include "cfmu_config.h"

#if FMI_VERSION != 3
#error "fmi3Functions.c is the FMI 3.0 glue; cfmu_config.h says another FMI version"
#endif

#include <stdlib.h>
#include <string.h>

#include "cfmu.h"
#include "fmi3Functions.h"

/* The shared instance and the importer's logging callback; memory from calloc / free. */
typedef struct {
    CfmuInstance instance; /* first: an fmi3Instance is a pointer to both */
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log_message;
    char name[]; /* the instance name */
} Fmi3Instance;

static fmi3Status to_fmi3(CfmuStatus status) { return status == CFMU_OK ? fmi3OK : fmi3Error; }

static void host_log(const CfmuInstance *instance, CfmuStatus status, const char *category, const char *message)
{
    const Fmi3Instance *fmi3 = (const Fmi3Instance *)instance;
    if (fmi3->log_message != NULL) {
        fmi3->log_message(fmi3->environment, to_fmi3(status), category, message);
    }
}

#define INSTANCE(c) ((CfmuInstance *)(c))

static fmi3Status fail(fmi3Instance c, const char *function, const char *why)
{
    return to_fmi3(cfmu_fail(INSTANCE(c), function, "%s", why));
}

/* -------------------------------------------------------------------------------------- */
/* Version, logging, instantiation                                                         */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    return to_fmi3(cfmu_set_debug_logging(INSTANCE(c), "fmi3SetDebugLogging", loggingOn, nCategories, categories));
}

static void refuse_instantiation(fmi3InstanceEnvironment environment, fmi3LogMessageCallback logMessage,
                                 const char *message)
{
    if (logMessage) {
        logMessage(environment, fmi3Error, "logStatusError", message);
    }
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    refuse_instantiation(instanceEnvironment, logMessage,
                         "fmi3InstantiateModelExchange: this controller FMU offers Co-Simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)resourcePath; /* the FMU needs no resources: everything is compiled in */
    (void)visible;
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    char message[400] = "";
    if (!cfmu_check_instantiation("fmi3InstantiateCoSimulation", "instantiationToken", instanceName,
                                  instantiationToken, message, sizeof message)) {
        refuse_instantiation(instanceEnvironment, logMessage, message);
        return NULL;
    }
    if (eventModeUsed) {
        refuse_instantiation(instanceEnvironment, logMessage,
                             "fmi3InstantiateCoSimulation: eventModeUsed = true refused: the controller has no "
                             "events (hasEventMode = false)");
        return NULL;
    }
    const size_t length = strlen(instanceName);
    Fmi3Instance *fmi3 = (Fmi3Instance *)calloc(1, sizeof(Fmi3Instance) + length + 1);
    if (fmi3 == NULL) {
        return NULL;
    }
    memcpy(fmi3->name, instanceName, length + 1);
    fmi3->environment = instanceEnvironment;
    fmi3->log_message = logMessage;
    cfmu_init(&fmi3->instance, host_log, fmi3->name, "StepMode", loggingOn);
    cfmu_log(&fmi3->instance, CFMU_OK, "logEvents", "fmi3InstantiateCoSimulation: instance \"%s\"", instanceName);
    return fmi3;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    refuse_instantiation(instanceEnvironment, logMessage,
                         "fmi3InstantiateScheduledExecution: this controller FMU offers Co-Simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) { free(c); }

/* -------------------------------------------------------------------------------------- */
/* Initialisation, termination, reset                                                      */

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    if (cfmu_setup_experiment(INSTANCE(c), "fmi3EnterInitializationMode", startTime, stopTimeDefined, stopTime) !=
        CFMU_OK) {
        return fmi3Error;
    }
    return to_fmi3(
        cfmu_enter_state(INSTANCE(c), "fmi3EnterInitializationMode", CFMU_INSTANTIATED, CFMU_INITIALIZATION));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    return to_fmi3(cfmu_exit_initialization(INSTANCE(c), "fmi3ExitInitializationMode"));
}

fmi3Status fmi3EnterEventMode(fmi3Instance c)
{
    return fail(c, "fmi3EnterEventMode", "the controller has no events (hasEventMode = false)");
}

fmi3Status fmi3Terminate(fmi3Instance c)
{
    return to_fmi3(cfmu_enter_state(INSTANCE(c), "fmi3Terminate", CFMU_STEP, CFMU_TERMINATED));
}

fmi3Status fmi3Reset(fmi3Instance c) { return to_fmi3(cfmu_reset(INSTANCE(c), "fmi3Reset")); }

/* -------------------------------------------------------------------------------------- */
/* Getting and setting variable values                                                     */

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues)
{
    return to_fmi3(
        cfmu_get_float64(INSTANCE(c), "fmi3GetFloat64", valueReferences, nValueReferences, values, nValues));
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues)
{
    return to_fmi3(
        cfmu_set_float64(INSTANCE(c), "fmi3SetFloat64", valueReferences, nValueReferences, values, nValues));
}

/* The FMU has no variables of the remaining types: any value reference is unknown. */
#define NO_VARIABLES_OF_TYPE(function, type_name, value_type, states)                                          \
    fmi3Status function(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences, \
                        value_type values[], size_t nValues)                                                 \
    {                                                                                                        \
        (void)values;                                                                                        \
        (void)nValues;                                                                                       \
        return to_fmi3(cfmu_no_variables(INSTANCE(c), #function, states, type_name, valueReferences,         \
                                         nValueReferences));                                                 \
    }

NO_VARIABLES_OF_TYPE(fmi3GetFloat32, "Float32", fmi3Float32, CFMU_GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetInt8, "Int8", fmi3Int8, CFMU_GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetUInt8, "UInt8", fmi3UInt8, CFMU_GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetInt16, "Int16", fmi3Int16, CFMU_GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetUInt16, "UInt16", fmi3UInt16, CFMU_GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetInt32, "Int32", fmi3Int32, CFMU_GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetUInt32, "UInt32", fmi3UInt32, CFMU_GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetInt64, "Int64", fmi3Int64, CFMU_GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetUInt64, "UInt64", fmi3UInt64, CFMU_GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetBoolean, "Boolean", fmi3Boolean, CFMU_GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3GetString, "String", fmi3String, CFMU_GETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetFloat32, "Float32", const fmi3Float32, CFMU_SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetInt8, "Int8", const fmi3Int8, CFMU_SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetUInt8, "UInt8", const fmi3UInt8, CFMU_SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetInt16, "Int16", const fmi3Int16, CFMU_SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetUInt16, "UInt16", const fmi3UInt16, CFMU_SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetInt32, "Int32", const fmi3Int32, CFMU_SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetUInt32, "UInt32", const fmi3UInt32, CFMU_SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetInt64, "Int64", const fmi3Int64, CFMU_SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetUInt64, "UInt64", const fmi3UInt64, CFMU_SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetBoolean, "Boolean", const fmi3Boolean, CFMU_SETTER_STATES)
NO_VARIABLES_OF_TYPE(fmi3SetString, "String", const fmi3String, CFMU_SETTER_STATES)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return to_fmi3(cfmu_no_variables(INSTANCE(c), "fmi3GetBinary", CFMU_GETTER_STATES, "Binary", valueReferences,
                                     nValueReferences));
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return to_fmi3(cfmu_no_variables(INSTANCE(c), "fmi3SetBinary", CFMU_SETTER_STATES, "Binary", valueReferences,
                                     nValueReferences));
}

fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Clock values[])
{
    (void)values;
    return to_fmi3(cfmu_no_variables(INSTANCE(c), "fmi3GetClock", CFMU_GETTER_STATES, "Clock", valueReferences,
                                     nValueReferences));
}

fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Clock values[])
{
    (void)values;
    return to_fmi3(cfmu_no_variables(INSTANCE(c), "fmi3SetClock", CFMU_SETTER_STATES, "Clock", valueReferences,
                                     nValueReferences));
}

/* -------------------------------------------------------------------------------------- */
/* Dependencies, FMU state, derivatives: not offered                                       */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference;
    (void)nDependencies;
    return fail(c, "fmi3GetNumberOfVariableDependencies",
                "dependencies are declared in modelDescription.xml only (providesPerElementDependencies = false)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return fail(c, "fmi3GetVariableDependencies",
                "dependencies are declared in modelDescription.xml only (providesPerElementDependencies = false)");
}

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    (void)FMUState;
    return fail(c, "fmi3GetFMUState", "the FMU state cannot be saved (canGetAndSetFMUState = false)");
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState)
{
    (void)FMUState;
    return fail(c, "fmi3SetFMUState", "the FMU state cannot be restored (canGetAndSetFMUState = false)");
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState)
{
    (void)FMUState;
    return fail(c, "fmi3FreeFMUState", "the FMU state cannot be saved (canGetAndSetFMUState = false)");
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size)
{
    (void)FMUState;
    (void)size;
    return fail(c, "fmi3SerializedFMUStateSize", "serialisation is not supported");
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size)
{
    (void)FMUState;
    (void)serializedState;
    (void)size;
    return fail(c, "fmi3SerializeFMUState", "serialisation is not supported");
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    (void)serializedState;
    (void)size;
    (void)FMUState;
    return fail(c, "fmi3DeserializeFMUState", "serialisation is not supported");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return fail(c, "fmi3GetDirectionalDerivative",
                "directional derivatives are not provided (providesDirectionalDerivatives = false)");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return fail(c, "fmi3GetAdjointDerivative",
                "adjoint derivatives are not provided (providesAdjointDerivatives = false)");
}

/* -------------------------------------------------------------------------------------- */
/* Configuration mode, clocks, discrete states: the controller has none of them            */

#define NO_CLOCKS "the controller has no clocks"

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c)
{
    return fail(c, "fmi3EnterConfigurationMode", "the controller has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance c)
{
    return fail(c, "fmi3ExitConfigurationMode", "the controller has no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    (void)qualifiers;
    return fail(c, "fmi3GetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    return fail(c, "fmi3GetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                               fmi3Float64 shifts[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return fail(c, "fmi3GetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return fail(c, "fmi3GetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)intervals;
    return fail(c, "fmi3SetIntervalDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return fail(c, "fmi3SetIntervalFraction", NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                               const fmi3Float64 shifts[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)shifts;
    return fail(c, "fmi3SetShiftDecimal", NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)counters;
    (void)resolutions;
    return fail(c, "fmi3SetShiftFraction", NO_CLOCKS);
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c)
{
    return fail(c, "fmi3EvaluateDiscreteStates", "the controller has no events (hasEventMode = false)");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate;
    (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined;
    (void)nextEventTime;
    return fail(c, "fmi3UpdateDiscreteStates", "the controller has no events (hasEventMode = false)");
}

/* -------------------------------------------------------------------------------------- */
/* Model Exchange: not offered                                                             */

#define NO_MODEL_EXCHANGE "this controller FMU offers Co-Simulation only"

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { return fail(c, "fmi3EnterContinuousTimeMode", NO_MODEL_EXCHANGE); }

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    return fail(c, "fmi3CompletedIntegratorStep", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time)
{
    (void)time;
    return fail(c, "fmi3SetTime", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates;
    (void)nContinuousStates;
    return fail(c, "fmi3SetContinuousStates", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[], size_t nContinuousStates)
{
    (void)derivatives;
    (void)nContinuousStates;
    return fail(c, "fmi3GetContinuousStateDerivatives", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    (void)eventIndicators;
    (void)nEventIndicators;
    return fail(c, "fmi3GetEventIndicators", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates;
    (void)nContinuousStates;
    return fail(c, "fmi3GetContinuousStates", NO_MODEL_EXCHANGE);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nContinuousStates)
{
    (void)nominals;
    (void)nContinuousStates;
    return fail(c, "fmi3GetNominalsOfContinuousStates", NO_MODEL_EXCHANGE);
}

/* The counts are those of a model without states and event indicators. */
static fmi3Status zero_count(fmi3Instance c, const char *function, size_t *count, const char *argument)
{
    CfmuInstance *instance = INSTANCE(c);
    if (!cfmu_allowed(instance, function, CFMU_ANY_ALIVE) ||
        !cfmu_require_pointer(instance, function, count, 1, argument)) {
        return fmi3Error;
    }
    *count = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nEventIndicators)
{
    return zero_count(c, "fmi3GetNumberOfEventIndicators", nEventIndicators, "nEventIndicators");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nContinuousStates)
{
    return zero_count(c, "fmi3GetNumberOfContinuousStates", nContinuousStates, "nContinuousStates");
}

/* -------------------------------------------------------------------------------------- */
/* Co-Simulation                                                                           */

fmi3Status fmi3EnterStepMode(fmi3Instance c)
{
    return fail(c, "fmi3EnterStepMode", "the controller has no events (hasEventMode = false): it is in Step Mode "
                                        "after fmi3ExitInitializationMode");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    (void)valueReferences;
    (void)nValueReferences;
    (void)orders;
    (void)values;
    (void)nValues;
    return fail(c, "fmi3GetOutputDerivatives", "output derivatives are not provided (maxOutputDerivativeOrder = 0)");
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    CfmuInstance *instance = INSTANCE(c);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!cfmu_require_pointer(instance, "fmi3DoStep", eventHandlingNeeded, 1, "eventHandlingNeeded") ||
        !cfmu_require_pointer(instance, "fmi3DoStep", terminateSimulation, 1, "terminateSimulation") ||
        !cfmu_require_pointer(instance, "fmi3DoStep", earlyReturn, 1, "earlyReturn") ||
        !cfmu_require_pointer(instance, "fmi3DoStep", lastSuccessfulTime, 1, "lastSuccessfulTime")) {
        return fmi3Error;
    }
    *eventHandlingNeeded = false;
    *terminateSimulation = false;
    *earlyReturn = false;
    /* the step's end on success, its start on failure */
    return to_fmi3(cfmu_do_step(instance, "fmi3DoStep", currentCommunicationPoint, communicationStepSize,
                                lastSuccessfulTime));
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference;
    (void)activationTime;
    return fail(c, "fmi3ActivateModelPartition", "Scheduled Execution is not supported");
}
