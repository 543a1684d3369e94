/* FMI 3.0 API for model exchange and co-simulation, generic as the Reference FMUs'
 * src/fmi3Functions.c, over the same model interface (model_interface.h), co-simulation step
 * (cosimulation.c), instance and logging (instance.c) and FMU states (fmu_state.c) as
 * fmi2Functions.c. Its own: the state machine of the standard (section 4.1 and 3.1 of FMI 3.0) and
 * its names, instances in calloc'd memory (FMI 3.0 has no memory callbacks), the logger's plain
 * text, fmi3GetFloat64/fmi3SetFloat64 for every variable (the model has Float64 variables only:
 * the other types know no value reference), fmi3DoStep with the embedded solver and intermediate
 * update, the model exchange calls (states, derivatives, event indicators,
 * fmi3UpdateDiscreteStates applying the model's state event). Not offered (declared so in the
 * model description): co-simulation's event mode, input interpolation, output derivatives,
 * directional and adjoint derivatives, clocks, scheduled execution. Every fmi3Error puts the
 * instance into the error state, from which only getting values (for diagnostics), restoring an
 * FMU state, fmi3Reset and fmi3FreeInstance are accepted. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fmu_state.h"
#include "instance.h"

/* The independent variable time: FMI 3.0's convention of value reference 0, which the variable
   table never hands out (its value references start at 1). orchestrator/fmu/fmi3.py reads this
   line for the model description. */
#define TIME_VALUE_REFERENCE 0
/* FMI 3.0 names the event indicators by variables: local Float64 variables with these value
   references, the model's indicators in order (the build checks that the table's value
   references stay below). */
#define FIRST_EVENT_INDICATOR_VALUE_REFERENCE 1000

/* ---- instance ------------------------------------------------------------------------------ */

/* The states of FMI 3.0's state machine this FMU can be in (bits, so that a call's allowed
   states are a mask). Co-simulation has no event mode here and the FMU has neither structural
   parameters nor clocks, so there is no reconfiguration or clock activation mode. Intermediate
   Update Mode lasts while the importer's intermediateUpdate callback runs inside fmi3DoStep. */
typedef enum {
    MODE_INSTANTIATED = 1 << 0,
    MODE_INITIALIZATION = 1 << 1,
    MODE_EVENT = 1 << 2,
    MODE_CONTINUOUS_TIME = 1 << 3,
    MODE_STEP = 1 << 4,
    MODE_TERMINATED = 1 << 5,
    MODE_ERROR = 1 << 6,
    MODE_INTERMEDIATE_UPDATE = 1 << 7
} Mode;

/* (every state but Intermediate Update Mode, in which only a few calls are allowed) */
#define ALL_MODES (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME \
                   | MODE_STEP | MODE_TERMINATED | MODE_ERROR)
#define ME_MODES (ALL_MODES & ~MODE_STEP)
#define CS_MODES (ALL_MODES & ~(MODE_EVENT | MODE_CONTINUOUS_TIME))
#define MASK_GET (MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP \
                  | MODE_TERMINATED | MODE_ERROR)
/* (the inputs are continuous: model exchange sets them in both its modes; in Intermediate Update
   Mode only the intermediate inputs the importer asked for at instantiation) */
#define MASK_SET (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME \
                  | MODE_STEP | MODE_INTERMEDIATE_UPDATE)
#define MASK_SET_PARAMETER (MODE_INSTANTIATED | MODE_INITIALIZATION)
#define MASK_ME_GET (MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED \
                     | MODE_ERROR)
#define MASK_NONE 0

static const char *mode_name(int mode) {
    switch (mode) {
    case MODE_INSTANTIATED: return "Instantiated";
    case MODE_INITIALIZATION: return "Initialization Mode";
    case MODE_EVENT: return "Event Mode";
    case MODE_CONTINUOUS_TIME: return "Continuous-Time Mode";
    case MODE_STEP: return "Step Mode";
    case MODE_TERMINATED: return "Terminated";
    case MODE_ERROR: return "Error";
    case MODE_INTERMEDIATE_UPDATE: return "Intermediate Update Mode";
    }
    return "?";
}

/* The instance: instance.h's part, then FMI 3.0's own. */
typedef struct {
    Instance base;
    fmi3LogMessageCallback logger;
    fmi3InstanceEnvironment environment;
    /* co-simulation with intermediate update: the importer's callback, and which inputs it
       sets there (its requiredIntermediateVariables) */
    fmi3IntermediateUpdateCallback intermediate_update;
    int intermediate_input[INPUTS_LENGTH];
    int n_intermediate_inputs;
    /* part of an FMU state (the base's layer_values): d/dt of each input at sim.time as the
       intermediate updates of the last step drew it (INPUT_<name>; 0 without them), which the
       outputs that are time derivatives include */
    double input_slopes[INPUTS_LENGTH];
} Fmi3Instance;

static Fmi3Instance *own(Instance *inst) { return (Fmi3Instance *)inst; }

/* (FMI 3.0's message is plain text, not a printf format as in 2.0) */
static void deliver(Instance *inst, int status, const char *category, const char *message) {
    own(inst)->logger(own(inst)->environment, (fmi3Status)status, category, message);
}

static const InstanceVersion FMI3 = {
    .deliver = deliver,
    .mode_name = mode_name,
    .status_ok = fmi3OK,
    .status_warning = fmi3Warning,
    .status_discard = fmi3Discard,
    .status_error = fmi3Error,
    .mode_instantiated = MODE_INSTANTIATED,
    .mode_initialization = MODE_INITIALIZATION,
    .mode_error = MODE_ERROR,
    .model_exchange_modes = ME_MODES,
    .co_simulation_modes = CS_MODES,
    .log_all_enables_every_category = 0,
    .state_argument = "FMUState",
    .serial_magic = "fmi3FMU",
    .foreign_state_note = "instantiationToken " MODEL_GUID,
    .type_names = { "Float64", "Int32", "Boolean", "Enumeration" },
    .type_functions = { "fmi3GetFloat64 and fmi3SetFloat64", "fmi3GetInt32 and fmi3SetInt32",
                        "fmi3GetBoolean and fmi3SetBoolean", "fmi3GetInt64 and fmi3SetInt64" },
};

/* Every FMI 3.0 call on an instance (instance.h, instance_enter): the public function counts the
   call around its body name##_call. */
#define FMI3_CALL(name, handle, parameters, arguments) \
    static fmi3Status name##_call parameters; \
    fmi3Status name parameters { \
        void *entered = instance_enter(handle); \
        return (fmi3Status)instance_leave(entered, name##_call arguments); \
    } \
    static fmi3Status name##_call parameters

#define BEGIN(allowed_modes, function) \
    Instance *inst = instance_begin(instance, allowed_modes, function); \
    if (!inst) return fmi3Error

/* One scalar value per value reference; the arrays may be NULL only when empty. */
#define REQUIRE_ARRAYS(vr, nvr, values, nvalues, function) \
    if ((nvr) != (nvalues)) \
        return fail(inst, "%s: %lu values for %lu value references (all variables are scalars)", \
                    function, (unsigned long)(nvalues), (unsigned long)(nvr)); \
    if ((nvr) > 0 && (!(vr) || !(values))) \
        return fail(inst, "%s: value reference or value array is NULL", function)

/* ---- common functions ---------------------------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

FMI3_CALL(fmi3SetDebugLogging, instance,
          (fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
           const fmi3String categories[]),
          (instance, loggingOn, nCategories, categories)) {
    BEGIN(ALL_MODES, "fmi3SetDebugLogging");
    if (nCategories > 0 && !categories)
        return fail(inst, "fmi3SetDebugLogging: categories is NULL for %lu categories",
                    (unsigned long)nCategories);
    inst->logging_on = loggingOn && inst->has_logger;
    /* no categories: all of them */
    instance_switch_all_categories(inst, nCategories == 0);
    /* (unknown names are reported once the new settings apply, so that a warning category named
       in the same call gets the warning) */
    return (fmi3Status)instance_switch_categories(inst, nCategories, categories, 1,
                                                  "fmi3SetDebugLogging");
}

static fmi3Instance instantiate(fmi3String instanceName, fmi3String instantiationToken,
                                fmi3Boolean loggingOn, fmi3InstanceEnvironment environment,
                                fmi3LogMessageCallback logMessage, int model_exchange) {
    Instance *inst;
    /* (no instance to log through yet: a bad call is reported to the logger directly) */
    if (!instanceName || !instantiationToken || strcmp(instantiationToken, MODEL_GUID) != 0) {
        if (logMessage)
            logMessage(environment, fmi3Error, "logStatusError",
                       "fmi3Instantiate: instanceName is NULL or instantiationToken does not match "
                       "the binary's " MODEL_GUID);
        return NULL;
    }
    inst = instance_new(&FMI3, sizeof(Fmi3Instance), calloc, free, instanceName, model_exchange,
                        logMessage != NULL, loggingOn);
    if (!inst) return NULL;
    own(inst)->logger = logMessage;
    own(inst)->environment = environment;
    inst->layer_values = own(inst)->input_slopes;
    inst->n_layer_values = N_INPUTS;
    return inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath, (void)visible;
    if (!MODEL_PROVIDES_MODEL_EXCHANGE) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateModelExchange: the model offers co-simulation only (its "
                       "model description has no ModelExchange)");
        return NULL;
    }
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage, 1);
}

/* Why requiredIntermediateVariables cannot be served, or NULL if they can: the intermediate
   variables are the inputs (intermediateUpdate = "true"), which the importer sets through the
   callback; no output is read in Intermediate Update Mode. */
static const char *intermediate_variables_problem(const fmi3ValueReference vrs[], size_t n,
                                                  fmi3IntermediateUpdateCallback callback) {
    size_t i;
    if (n == 0) return NULL;
    if (!callback) return "requiredIntermediateVariables are given without an intermediateUpdate "
                          "callback";
    if (!vrs) return "requiredIntermediateVariables is NULL";
    for (i = 0; i < n; i++)
        if (input_index(vrs[i]) < 0)
            return "requiredIntermediateVariables may name only the inputs (the variables with "
                   "intermediateUpdate = true)";
    return NULL;
}

/* hasEventMode = false: an importer that asks for event mode gets no instance, nor one that asks
   for intermediate variables this FMU does not have. */
fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    const char *problem = intermediate_variables_problem(
        requiredIntermediateVariables, nRequiredIntermediateVariables, intermediateUpdate);
    Fmi3Instance *self;
    size_t i;
    int input; /* an int, as N_INPUTS: a model without inputs loops zero times, warning-free */
    (void)resourcePath, (void)visible, (void)earlyReturnAllowed;
    if (eventModeUsed) problem = "event mode is not supported (hasEventMode = false)";
    if (problem) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError", problem);
        return NULL;
    }
    self = (Fmi3Instance *)instantiate(instanceName, instantiationToken, loggingOn,
                                       instanceEnvironment, logMessage, 0);
    if (!self || nRequiredIntermediateVariables == 0) return self;
    self->intermediate_update = intermediateUpdate;
    for (i = 0; i < nRequiredIntermediateVariables; i++)
        self->intermediate_input[input_index(requiredIntermediateVariables[i])] = 1;
    for (input = 0; input < N_INPUTS; input++)
        self->n_intermediate_inputs += self->intermediate_input[input];
    return self;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible,
        (void)loggingOn, (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: not supported (no ScheduledExecution "
                   "interface)");
    return NULL;
}

/* (from inside one of the FMU's calls, i.e. from a callback: when that call returns) */
void fmi3FreeInstance(fmi3Instance instance) { instance_request_free(instance); }

FMI3_CALL(fmi3EnterInitializationMode, instance,
          (fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
           fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime),
          (instance, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime)) {
    BEGIN(MODE_INSTANTIATED, "fmi3EnterInitializationMode");
    if (instance_setup_experiment(inst, toleranceDefined, tolerance, startTime, stopTimeDefined,
                                  stopTime, "fmi3EnterInitializationMode") != fmi3OK)
        return fmi3Error;
    inst->mode = MODE_INITIALIZATION;
    simulation_load_start(&inst->sim);
    return fmi3OK;
}

FMI3_CALL(fmi3ExitInitializationMode, instance, (fmi3Instance instance), (instance)) {
    BEGIN(MODE_INITIALIZATION, "fmi3ExitInitializationMode");
    return instance_exit_initialization(inst, inst->model_exchange ? MODE_EVENT : MODE_STEP,
                                        "fmi3ExitInitializationMode");
}

/* Model exchange only: co-simulation has no event mode here (hasEventMode = false). */
FMI3_CALL(fmi3EnterEventMode, instance, (fmi3Instance instance), (instance)) {
    BEGIN(MODE_CONTINUOUS_TIME, "fmi3EnterEventMode");
    inst->mode = MODE_EVENT;
    return fmi3OK;
}

FMI3_CALL(fmi3Terminate, instance, (fmi3Instance instance), (instance)) {
    const Simulation *s;
    BEGIN(MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP, "fmi3Terminate");
    s = &inst->sim;
    inst->mode = MODE_TERMINATED;
    log_message(inst, CATEGORY_logEvents, fmi3OK,
                "terminated at t = %g s; solver: %.0f steps, %.0f rejected, %.0f right-hand-side "
                "evaluations in %.0f doStep calls", s->time, s->statistics.steps,
                s->statistics.rejected, s->statistics.rhs_evaluations, s->do_steps);
    return fmi3OK;
}

FMI3_CALL(fmi3Reset, instance, (fmi3Instance instance), (instance)) {
    BEGIN(ALL_MODES, "fmi3Reset");
    instance_reset(inst);
    return fmi3OK;
}

/* ---- get and set --------------------------------------------------------------------------- */

FMI3_CALL(fmi3GetFloat64, instance,
          (fmi3Instance instance, const fmi3ValueReference valueReferences[],
           size_t nValueReferences, fmi3Float64 values[], size_t nValues),
          (instance, valueReferences, nValueReferences, values, nValues)) {
    Simulation *sim;
    double outputs[OUTPUTS_LENGTH], derivatives[STATES_LENGTH], indicators[INDICATORS_LENGTH];
    int derivatives_known = 0, indicators_known = 0;
    size_t i;
    BEGIN(MASK_GET, "fmi3GetFloat64");
    REQUIRE_ARRAYS(valueReferences, nValueReferences, values, nValues, "fmi3GetFloat64");
    sim = &inst->sim;
    if (inst->mode == MODE_INITIALIZATION) simulation_load_start(sim);
    simulation_outputs(sim, own(inst)->input_slopes, outputs);
    for (i = 0; i < nValueReferences; i++) {
        const fmi3ValueReference vr = valueReferences[i];
        if (vr == TIME_VALUE_REFERENCE) {
            values[i] = sim->time;
            continue;
        }
        if (vr >= FIRST_EVENT_INDICATOR_VALUE_REFERENCE
            && vr < FIRST_EVENT_INDICATOR_VALUE_REFERENCE + N_EVENT_INDICATORS) {
            if (!indicators_known) simulation_event_indicators(sim, indicators);
            indicators_known = 1;
            values[i] = indicators[vr - FIRST_EVENT_INDICATOR_VALUE_REFERENCE];
            continue;
        }
        switch (variable_kind(vr)) {
        case KIND_OUTPUT: values[i] = outputs[output_index(vr)]; break;
        case KIND_DERIVATIVE:
            if (!derivatives_known) simulation_derivatives(sim, derivatives);
            derivatives_known = 1;
            values[i] = derivatives[derivative_index(vr)];
            break;
        case KIND_PARAMETER:
            if (!instance_has_type(inst, vr, TYPE_MASK(TYPE_REAL), "fmi3GetFloat64"))
                return fmi3Error;
            values[i] = *settable_value(&sim->variables, vr);
            break;
        case KIND_INPUT: values[i] = *settable_value(&sim->variables, vr); break;
        case KIND_UNKNOWN:
            return fail(inst, "fmi3GetFloat64: unknown value reference %u", (unsigned)vr);
        }
    }
    return fmi3OK;
}

FMI3_CALL(fmi3SetFloat64, instance,
          (fmi3Instance instance, const fmi3ValueReference valueReferences[],
           size_t nValueReferences, const fmi3Float64 values[], size_t nValues),
          (instance, valueReferences, nValueReferences, values, nValues)) {
    size_t i;
    BEGIN(MASK_SET, "fmi3SetFloat64");
    REQUIRE_ARRAYS(valueReferences, nValueReferences, values, nValues, "fmi3SetFloat64");
    /* check every value first, so that a rejected call changes nothing */
    for (i = 0; i < nValueReferences; i++) {
        const fmi3ValueReference vr = valueReferences[i];
        const VariableKind kind = variable_kind(vr);
        const char *name = variable_name(vr);
        if (vr == TIME_VALUE_REFERENCE)
            return fail(inst, "fmi3SetFloat64: time is the independent variable and cannot be "
                        "set (fmi3SetTime, fmi3DoStep)");
        if (vr >= FIRST_EVENT_INDICATOR_VALUE_REFERENCE
            && vr < FIRST_EVENT_INDICATOR_VALUE_REFERENCE + N_EVENT_INDICATORS)
            return fail(inst, "fmi3SetFloat64: value reference %u is an event indicator and "
                        "cannot be set", (unsigned)vr);
        if (kind == KIND_UNKNOWN)
            return fail(inst, "fmi3SetFloat64: unknown value reference %u", (unsigned)vr);
        if (kind == KIND_OUTPUT)
            return fail(inst, "fmi3SetFloat64: %s is an output and cannot be set", name);
        if (kind == KIND_DERIVATIVE)
            return fail(inst, "fmi3SetFloat64: %s is a state derivative and cannot be set", name);
        if (!instance_has_type(inst, vr, TYPE_MASK(TYPE_REAL), "fmi3SetFloat64"))
            return fmi3Error;
        if (inst->mode == MODE_INTERMEDIATE_UPDATE
            && !(kind == KIND_INPUT && own(inst)->intermediate_input[input_index(vr)]))
            return fail(inst, "fmi3SetFloat64: %s is not among the requiredIntermediateVariables, "
                        "which alone can be set in Intermediate Update Mode", name);
        if (kind == KIND_PARAMETER && !(inst->mode & MASK_SET_PARAMETER))
            return fail(inst, "fmi3SetFloat64: parameter %s has variability fixed and can only be "
                        "set before fmi3ExitInitializationMode", name);
        if (!isfinite(values[i]))
            return fail(inst, "fmi3SetFloat64: %s = %g is not finite", name, values[i]);
    }
    for (i = 0; i < nValueReferences; i++)
        *settable_value(&inst->sim.variables, valueReferences[i]) = values[i];
    return fmi3OK;
}

/* The discrete parameters: Int32 (the table's Integer), Boolean, Enumeration (through Int64, as
   FMI 3.0 has it). Each type's get and set copy between the API's values and the int of
   ModelVariables. */
#define DISCRETE_FUNCTIONS(X) \
    X(Int32, TYPE_INTEGER) X(Int64, TYPE_ENUMERATION) X(Boolean, TYPE_BOOLEAN)

#define GET_DISCRETE(api_type, type) \
    FMI3_CALL(fmi3Get##api_type, instance, \
              (fmi3Instance instance, const fmi3ValueReference valueReferences[], \
               size_t nValueReferences, fmi3##api_type values[], size_t nValues), \
              (instance, valueReferences, nValueReferences, values, nValues)) { \
        size_t i; \
        BEGIN(MASK_GET, "fmi3Get" #api_type); \
        REQUIRE_ARRAYS(valueReferences, nValueReferences, values, nValues, "fmi3Get" #api_type); \
        for (i = 0; i < nValueReferences; i++) { \
            if (!instance_has_type(inst, valueReferences[i], TYPE_MASK(type), \
                                   "fmi3Get" #api_type)) \
                return fmi3Error; \
            values[i] = (fmi3##api_type)*settable_discrete(&inst->sim.variables, \
                                                           valueReferences[i]); \
        } \
        return fmi3OK; \
    }
#define SET_DISCRETE(api_type, type) \
    FMI3_CALL(fmi3Set##api_type, instance, \
              (fmi3Instance instance, const fmi3ValueReference valueReferences[], \
               size_t nValueReferences, const fmi3##api_type values[], size_t nValues), \
              (instance, valueReferences, nValueReferences, values, nValues)) { \
        size_t i; \
        BEGIN(MASK_SET, "fmi3Set" #api_type); \
        REQUIRE_ARRAYS(valueReferences, nValueReferences, values, nValues, "fmi3Set" #api_type); \
        /* check every value first, so that a rejected call changes nothing */ \
        for (i = 0; i < nValueReferences; i++) { \
            if (!instance_has_type(inst, valueReferences[i], TYPE_MASK(type), \
                                   "fmi3Set" #api_type)) \
                return fmi3Error; \
            if (instance_check_discrete_set(inst, valueReferences[i], (long long)values[i], \
                                            MASK_SET_PARAMETER, "fmi3ExitInitializationMode", \
                                            "fmi3Set" #api_type) != fmi3OK) \
                return fmi3Error; \
        } \
        for (i = 0; i < nValueReferences; i++) \
            *settable_discrete(&inst->sim.variables, valueReferences[i]) = (int)values[i]; \
        return fmi3OK; \
    }
DISCRETE_FUNCTIONS(GET_DISCRETE)
DISCRETE_FUNCTIONS(SET_DISCRETE)

/* The types the model has no variable of: any value reference is unknown or of another type. */
static fmi3Status no_such_variables(fmi3Instance instance, int allowed_modes,
                                    const char *function, const fmi3ValueReference vr[],
                                    size_t nvr) {
    BEGIN(allowed_modes, function);
    if (nvr > 0 && !vr) return fail(inst, "%s: value reference array is NULL", function);
    if (nvr > 0 && !instance_has_type(inst, vr[0], 0, function)) return fmi3Error;
    return fmi3OK;
}

#define GET_NONE(type) \
    FMI3_CALL(fmi3Get##type, instance, \
              (fmi3Instance instance, const fmi3ValueReference valueReferences[], \
               size_t nValueReferences, fmi3##type values[], size_t nValues), \
              (instance, valueReferences, nValueReferences, values, nValues)) { \
        (void)values, (void)nValues; \
        return no_such_variables(instance, MASK_GET, "fmi3Get" #type, valueReferences, \
                                 nValueReferences); \
    }
#define SET_NONE(type) \
    FMI3_CALL(fmi3Set##type, instance, \
              (fmi3Instance instance, const fmi3ValueReference valueReferences[], \
               size_t nValueReferences, const fmi3##type values[], size_t nValues), \
              (instance, valueReferences, nValueReferences, values, nValues)) { \
        (void)values, (void)nValues; \
        return no_such_variables(instance, MASK_SET, "fmi3Set" #type, valueReferences, \
                                 nValueReferences); \
    }
#define OTHER_TYPES(X) \
    X(Float32) X(Int8) X(UInt8) X(Int16) X(UInt16) X(UInt32) X(UInt64) X(String)
OTHER_TYPES(GET_NONE)
OTHER_TYPES(SET_NONE)

FMI3_CALL(fmi3GetBinary, instance,
          (fmi3Instance instance, const fmi3ValueReference valueReferences[],
           size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues),
          (instance, valueReferences, nValueReferences, valueSizes, values, nValues)) {
    (void)valueSizes, (void)values, (void)nValues;
    return no_such_variables(instance, MASK_GET, "fmi3GetBinary", valueReferences,
                             nValueReferences);
}

FMI3_CALL(fmi3SetBinary, instance,
          (fmi3Instance instance, const fmi3ValueReference valueReferences[],
           size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[],
           size_t nValues),
          (instance, valueReferences, nValueReferences, valueSizes, values, nValues)) {
    (void)valueSizes, (void)values, (void)nValues;
    return no_such_variables(instance, MASK_SET, "fmi3SetBinary", valueReferences,
                             nValueReferences);
}

FMI3_CALL(fmi3GetClock, instance,
          (fmi3Instance instance, const fmi3ValueReference valueReferences[],
           size_t nValueReferences, fmi3Clock values[]),
          (instance, valueReferences, nValueReferences, values)) {
    (void)values;
    return no_such_variables(instance, MASK_GET, "fmi3GetClock", valueReferences,
                             nValueReferences);
}

FMI3_CALL(fmi3SetClock, instance,
          (fmi3Instance instance, const fmi3ValueReference valueReferences[],
           size_t nValueReferences, const fmi3Clock values[]),
          (instance, valueReferences, nValueReferences, values)) {
    (void)values;
    return no_such_variables(instance, MASK_SET, "fmi3SetClock", valueReferences,
                             nValueReferences);
}

/* ---- not offered (declared so in the model description) ------------------------------------ */

static fmi3Status not_supported(fmi3Instance instance, const char *function, const char *why) {
    BEGIN(ALL_MODES, function);
    return fail(inst, "%s: not supported (%s)", function, why);
}

#define NOT_SUPPORTED(function, why) return not_supported(instance, #function, why)

FMI3_CALL(fmi3GetNumberOfVariableDependencies, instance,
          (fmi3Instance instance, fmi3ValueReference valueReference, size_t *nDependencies),
          (instance, valueReference, nDependencies)) {
    (void)valueReference, (void)nDependencies;
    NOT_SUPPORTED(fmi3GetNumberOfVariableDependencies,
                  "providesPerElementDependencies = false: see the ModelStructure");
}

FMI3_CALL(fmi3GetVariableDependencies, instance,
          (fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
           fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
           fmi3DependencyKind dependencyKinds[], size_t nDependencies),
          (instance, dependent, elementIndicesOfDependent, independents,
           elementIndicesOfIndependents, dependencyKinds, nDependencies)) {
    (void)dependent, (void)elementIndicesOfDependent, (void)independents,
        (void)elementIndicesOfIndependents, (void)dependencyKinds, (void)nDependencies;
    NOT_SUPPORTED(fmi3GetVariableDependencies,
                  "providesPerElementDependencies = false: see the ModelStructure");
}

FMI3_CALL(fmi3GetDirectionalDerivative, instance,
          (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
           const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
           size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity),
          (instance, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity,
           nSensitivity)) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed,
        (void)sensitivity, (void)nSensitivity;
    NOT_SUPPORTED(fmi3GetDirectionalDerivative, "providesDirectionalDerivatives = false");
}

FMI3_CALL(fmi3GetAdjointDerivative, instance,
          (fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
           const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
           size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity),
          (instance, unknowns, nUnknowns, knowns, nKnowns, seed, nSeed, sensitivity,
           nSensitivity)) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed,
        (void)sensitivity, (void)nSensitivity;
    NOT_SUPPORTED(fmi3GetAdjointDerivative, "providesAdjointDerivatives = false");
}

FMI3_CALL(fmi3EnterConfigurationMode, instance, (fmi3Instance instance), (instance)) {
    NOT_SUPPORTED(fmi3EnterConfigurationMode, "the FMU has no structural parameters");
}

FMI3_CALL(fmi3ExitConfigurationMode, instance, (fmi3Instance instance), (instance)) {
    NOT_SUPPORTED(fmi3ExitConfigurationMode, "the FMU has no structural parameters");
}

#define NO_CLOCKS "the FMU has no clocks"

FMI3_CALL(fmi3GetIntervalDecimal, instance,
          (fmi3Instance instance, const fmi3ValueReference valueReferences[],
           size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]),
          (instance, valueReferences, nValueReferences, intervals, qualifiers)) {
    (void)valueReferences, (void)nValueReferences, (void)intervals, (void)qualifiers;
    NOT_SUPPORTED(fmi3GetIntervalDecimal, NO_CLOCKS);
}

FMI3_CALL(fmi3GetIntervalFraction, instance,
          (fmi3Instance instance, const fmi3ValueReference valueReferences[],
           size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
           fmi3IntervalQualifier qualifiers[]),
          (instance, valueReferences, nValueReferences, counters, resolutions, qualifiers)) {
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions,
        (void)qualifiers;
    NOT_SUPPORTED(fmi3GetIntervalFraction, NO_CLOCKS);
}

FMI3_CALL(fmi3GetShiftDecimal, instance,
          (fmi3Instance instance, const fmi3ValueReference valueReferences[],
           size_t nValueReferences, fmi3Float64 shifts[]),
          (instance, valueReferences, nValueReferences, shifts)) {
    (void)valueReferences, (void)nValueReferences, (void)shifts;
    NOT_SUPPORTED(fmi3GetShiftDecimal, NO_CLOCKS);
}

FMI3_CALL(fmi3GetShiftFraction, instance,
          (fmi3Instance instance, const fmi3ValueReference valueReferences[],
           size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]),
          (instance, valueReferences, nValueReferences, counters, resolutions)) {
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    NOT_SUPPORTED(fmi3GetShiftFraction, NO_CLOCKS);
}

FMI3_CALL(fmi3SetIntervalDecimal, instance,
          (fmi3Instance instance, const fmi3ValueReference valueReferences[],
           size_t nValueReferences, const fmi3Float64 intervals[]),
          (instance, valueReferences, nValueReferences, intervals)) {
    (void)valueReferences, (void)nValueReferences, (void)intervals;
    NOT_SUPPORTED(fmi3SetIntervalDecimal, NO_CLOCKS);
}

FMI3_CALL(fmi3SetIntervalFraction, instance,
          (fmi3Instance instance, const fmi3ValueReference valueReferences[],
           size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]),
          (instance, valueReferences, nValueReferences, counters, resolutions)) {
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    NOT_SUPPORTED(fmi3SetIntervalFraction, NO_CLOCKS);
}

FMI3_CALL(fmi3SetShiftDecimal, instance,
          (fmi3Instance instance, const fmi3ValueReference valueReferences[],
           size_t nValueReferences, const fmi3Float64 shifts[]),
          (instance, valueReferences, nValueReferences, shifts)) {
    (void)valueReferences, (void)nValueReferences, (void)shifts;
    NOT_SUPPORTED(fmi3SetShiftDecimal, NO_CLOCKS);
}

FMI3_CALL(fmi3SetShiftFraction, instance,
          (fmi3Instance instance, const fmi3ValueReference valueReferences[],
           size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]),
          (instance, valueReferences, nValueReferences, counters, resolutions)) {
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    NOT_SUPPORTED(fmi3SetShiftFraction, NO_CLOCKS);
}

FMI3_CALL(fmi3ActivateModelPartition, instance,
          (fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime),
          (instance, clockReference, activationTime)) {
    (void)clockReference, (void)activationTime;
    NOT_SUPPORTED(fmi3ActivateModelPartition, "no ScheduledExecution interface");
}

FMI3_CALL(fmi3EnterStepMode, instance, (fmi3Instance instance), (instance)) {
    NOT_SUPPORTED(fmi3EnterStepMode, "co-simulation has no event mode: hasEventMode = false");
}

FMI3_CALL(fmi3GetOutputDerivatives, instance,
          (fmi3Instance instance, const fmi3ValueReference valueReferences[],
           size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
           size_t nValues),
          (instance, valueReferences, nValueReferences, orders, values, nValues)) {
    (void)valueReferences, (void)nValueReferences, (void)orders, (void)values, (void)nValues;
    NOT_SUPPORTED(fmi3GetOutputDerivatives, "maxOutputDerivativeOrder = 0");
}

/* ---- model exchange ------------------------------------------------------------------------ */

#define BEGIN_ME(allowed_modes, function) \
    Instance *inst = instance_begin_model_exchange(instance, allowed_modes, function); \
    if (!inst) return fmi3Error

FMI3_CALL(fmi3EvaluateDiscreteStates, instance, (fmi3Instance instance), (instance)) {
    /* no discrete states: nothing to evaluate */
    BEGIN_ME(MODE_EVENT, "fmi3EvaluateDiscreteStates");
    return fmi3OK;
}

/* No discrete states (a model that samples offers co-simulation only) and no time events: an
   event changes the continuous state only where the model's state event says so, as the
   co-simulation solver applies it (and as fmi2NewDiscreteStates does). */
FMI3_CALL(fmi3UpdateDiscreteStates, instance,
          (fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
           fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
           fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
           fmi3Float64 *nextEventTime),
          (instance, discreteStatesNeedUpdate, terminateSimulation,
           nominalsOfContinuousStatesChanged, valuesOfContinuousStatesChanged, nextEventTimeDefined,
           nextEventTime)) {
    BEGIN_ME(MODE_EVENT, "fmi3UpdateDiscreteStates");
    REQUIRE_POINTER(discreteStatesNeedUpdate, "fmi3UpdateDiscreteStates");
    REQUIRE_POINTER(terminateSimulation, "fmi3UpdateDiscreteStates");
    REQUIRE_POINTER(nominalsOfContinuousStatesChanged, "fmi3UpdateDiscreteStates");
    REQUIRE_POINTER(valuesOfContinuousStatesChanged, "fmi3UpdateDiscreteStates");
    REQUIRE_POINTER(nextEventTimeDefined, "fmi3UpdateDiscreteStates");
    REQUIRE_POINTER(nextEventTime, "fmi3UpdateDiscreteStates");
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged =
        simulation_apply_state_event(&inst->sim) ? fmi3True : fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return fmi3OK;
}

FMI3_CALL(fmi3EnterContinuousTimeMode, instance, (fmi3Instance instance), (instance)) {
    BEGIN_ME(MODE_EVENT, "fmi3EnterContinuousTimeMode");
    inst->mode = MODE_CONTINUOUS_TIME;
    return fmi3OK;
}

/* The model's per-step observer runs here, after each step the importer's integrator accepted. */
FMI3_CALL(fmi3CompletedIntegratorStep, instance,
          (fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
           fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation),
          (instance, noSetFMUStatePriorToCurrentPoint, enterEventMode, terminateSimulation)) {
    BEGIN_ME(MODE_CONTINUOUS_TIME, "fmi3CompletedIntegratorStep");
    REQUIRE_POINTER(enterEventMode, "fmi3CompletedIntegratorStep");
    REQUIRE_POINTER(terminateSimulation, "fmi3CompletedIntegratorStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return instance_observe(inst);
}

FMI3_CALL(fmi3SetTime, instance, (fmi3Instance instance, fmi3Float64 time), (instance, time)) {
    BEGIN_ME(MODE_EVENT | MODE_CONTINUOUS_TIME, "fmi3SetTime");
    return instance_set_time(inst, time, "fmi3SetTime");
}

FMI3_CALL(fmi3SetContinuousStates, instance,
          (fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates),
          (instance, continuousStates, nContinuousStates)) {
    BEGIN_ME(MODE_CONTINUOUS_TIME, "fmi3SetContinuousStates");
    REQUIRE_COUNT(continuousStates, nContinuousStates, N_STATES, "fmi3SetContinuousStates");
    return instance_set_continuous_states(inst, continuousStates, "fmi3SetContinuousStates");
}

FMI3_CALL(fmi3GetContinuousStateDerivatives, instance,
          (fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates),
          (instance, derivatives, nContinuousStates)) {
    BEGIN_ME(MASK_ME_GET, "fmi3GetContinuousStateDerivatives");
    REQUIRE_COUNT(derivatives, nContinuousStates, N_STATES, "fmi3GetContinuousStateDerivatives");
    if (inst->mode == MODE_INITIALIZATION) simulation_load_start(&inst->sim);
    return instance_get_derivatives(inst, derivatives, "fmi3GetContinuousStateDerivatives");
}

FMI3_CALL(fmi3GetEventIndicators, instance,
          (fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators),
          (instance, eventIndicators, nEventIndicators)) {
    BEGIN_ME(MASK_ME_GET, "fmi3GetEventIndicators");
    REQUIRE_COUNT(eventIndicators, nEventIndicators, N_EVENT_INDICATORS,
                  "fmi3GetEventIndicators");
    if (inst->mode == MODE_INITIALIZATION) simulation_load_start(&inst->sim);
    simulation_event_indicators(&inst->sim, eventIndicators);
    return fmi3OK;
}

FMI3_CALL(fmi3GetContinuousStates, instance,
          (fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates),
          (instance, continuousStates, nContinuousStates)) {
    size_t i;
    BEGIN_ME(MASK_ME_GET, "fmi3GetContinuousStates");
    REQUIRE_COUNT(continuousStates, nContinuousStates, N_STATES, "fmi3GetContinuousStates");
    if (inst->mode == MODE_INITIALIZATION) simulation_load_start(&inst->sim);
    for (i = 0; i < nContinuousStates; i++) continuousStates[i] = inst->sim.x[i];
    return fmi3OK;
}

FMI3_CALL(fmi3GetNominalsOfContinuousStates, instance,
          (fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates),
          (instance, nominals, nContinuousStates)) {
    BEGIN_ME(MASK_ME_GET, "fmi3GetNominalsOfContinuousStates");
    REQUIRE_COUNT(nominals, nContinuousStates, N_STATES, "fmi3GetNominalsOfContinuousStates");
    model_state_scales(&inst->sim.variables, nominals);
    return fmi3OK;
}

/* The numbers may be asked for in any state (FMI 3.0's tables, as the Reference FMUs read them). */
FMI3_CALL(fmi3GetNumberOfEventIndicators, instance,
          (fmi3Instance instance, size_t *nEventIndicators),
          (instance, nEventIndicators)) {
    BEGIN_ME(ALL_MODES, "fmi3GetNumberOfEventIndicators");
    REQUIRE_POINTER(nEventIndicators, "fmi3GetNumberOfEventIndicators");
    *nEventIndicators = N_EVENT_INDICATORS;
    return fmi3OK;
}

FMI3_CALL(fmi3GetNumberOfContinuousStates, instance,
          (fmi3Instance instance, size_t *nContinuousStates),
          (instance, nContinuousStates)) {
    BEGIN_ME(ALL_MODES, "fmi3GetNumberOfContinuousStates");
    REQUIRE_POINTER(nContinuousStates, "fmi3GetNumberOfContinuousStates");
    *nContinuousStates = N_STATES;
    return fmi3OK;
}

/* ---- co-simulation ------------------------------------------------------------------------- */

/* The importer's inputs inside a step (cosimulation.h's InputSource): its intermediateUpdate
   callback, which may set the required intermediate inputs; the last two distinct times asked
   for and the inputs there give the inputs' slopes at the end of the step. */
typedef struct {
    Fmi3Instance *self;
    double times[2];              /* [1] the latest */
    double inputs[2][INPUTS_LENGTH];
    int known;                    /* how many of the two are known */
} IntermediateInputs;

static int intermediate_inputs_at(void *context, double t) {
    IntermediateInputs *given = (IntermediateInputs *)context;
    Fmi3Instance *self = given->self;
    Instance *inst = &self->base;
    fmi3Boolean early_return_requested = fmi3False;
    fmi3Float64 early_return_time = t;
    inst->mode = MODE_INTERMEDIATE_UPDATE;
    /* the values may be set (set requested), no variable read (no output is an intermediate
       variable), the step tentative (a later one may start earlier), no early return */
    self->intermediate_update(self->environment, t, fmi3True, fmi3False, fmi3False, fmi3False,
                              &early_return_requested, &early_return_time);
    /* (freed inside the callback: the step ends, and the instance is freed as fmi3DoStep
       returns) */
    if (inst->free_requested) return 0;
    if (inst->mode != MODE_INTERMEDIATE_UPDATE) return 0; /* a call in it failed: Error */
    inst->mode = MODE_STEP;
    given->times[0] = given->times[1];
    memcpy(given->inputs[0], given->inputs[1], sizeof given->inputs[0]);
    given->times[1] = t;
#define RECORD_INPUT(name, vr, start) \
    given->inputs[1][INPUT_##name] = *settable_value(&inst->sim.variables, vr);
    MODEL_INPUTS(RECORD_INPUT)
    if (given->known < 2) given->known += 1;
    return 1;
}

/* The slopes of the inputs between the last two times the importer was asked for (exact for a
   first-order hold), 0 with fewer than two. */
static void store_input_slopes(const IntermediateInputs *given, double slopes[INPUTS_LENGTH]) {
    int i;
    for (i = 0; i < N_INPUTS; i++)
        slopes[i] = given->known < 2 ? 0.0
                    : (given->inputs[1][i] - given->inputs[0][i])
                          / (given->times[1] - given->times[0]);
}

/* fmi3Discard when the embedded solver fails: the state stays at *lastSuccessfulTime, from which
   the importer may step again (or terminate). fmi3Error when a call of the importer's inside its
   intermediateUpdate callback failed. */
FMI3_CALL(fmi3DoStep, instance,
          (fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
           fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
           fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
           fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime),
          (instance, currentCommunicationPoint, communicationStepSize,
           noSetFMUStatePriorToCurrentPoint, eventHandlingNeeded, terminateSimulation, earlyReturn,
           lastSuccessfulTime)) {
    SolverStatus status;
    Simulation *sim;
    double t_end;
    IntermediateInputs given;
    InputSource source;
    BEGIN(MODE_STEP, "fmi3DoStep");
    REQUIRE_POINTER(eventHandlingNeeded, "fmi3DoStep");
    REQUIRE_POINTER(terminateSimulation, "fmi3DoStep");
    REQUIRE_POINTER(earlyReturn, "fmi3DoStep");
    REQUIRE_POINTER(lastSuccessfulTime, "fmi3DoStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    sim = &inst->sim;
    if (instance_check_step(inst, currentCommunicationPoint, communicationStepSize, "fmi3DoStep")
        != fmi3OK)
        return fmi3Error;
    t_end = currentCommunicationPoint + communicationStepSize;
    memset(&given, 0, sizeof given);
    given.self = own(inst);
    source.at = intermediate_inputs_at;
    source.context = &given;
    status = simulation_do_step(sim, currentCommunicationPoint, t_end,
                                own(inst)->n_intermediate_inputs ? &source : NULL, model_warning,
                                inst);
    if (inst->free_requested) return fmi3Error; /* (the importer freed it inside the step) */
    if (inst->mode == MODE_ERROR)
        return fail(inst, "fmi3DoStep from t = %.17g s: a call inside the intermediateUpdate "
                    "callback failed at t = %.17g s (see the error before)",
                    currentCommunicationPoint, given.times[1]);
    store_input_slopes(&given, own(inst)->input_slopes);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = sim->time;
    if (status != SOLVER_OK) {
        log_message(inst, CATEGORY_logStatusDiscard, fmi3Discard,
                    "fmi3DoStep from t = %.17g s to %.17g s: %s at t = %.17g s (step size %g s); "
                    "the state stays at that time (lastSuccessfulTime)",
                    currentCommunicationPoint, t_end, solver_status_text(status), sim->time,
                    sim->solver.h);
        return fmi3Discard;
    }
    return inst->warned ? fmi3Warning : fmi3OK;
}

/* ---- FMU states ---------------------------------------------------------------------------- */

FMI3_CALL(fmi3GetFMUState, instance,
          (fmi3Instance instance, fmi3FMUState *FMUState),
          (instance, FMUState)) {
    BEGIN(ALL_MODES, "fmi3GetFMUState");
    REQUIRE_POINTER(FMUState, "fmi3GetFMUState");
    return fmu_state_get(inst, FMUState, "fmi3GetFMUState");
}

FMI3_CALL(fmi3SetFMUState, instance,
          (fmi3Instance instance, fmi3FMUState FMUState),
          (instance, FMUState)) {
    BEGIN(ALL_MODES, "fmi3SetFMUState");
    return fmu_state_set(inst, FMUState, "fmi3SetFMUState");
}

FMI3_CALL(fmi3FreeFMUState, instance,
          (fmi3Instance instance, fmi3FMUState *FMUState),
          (instance, FMUState)) {
    BEGIN(ALL_MODES, "fmi3FreeFMUState");
    REQUIRE_POINTER(FMUState, "fmi3FreeFMUState");
    return fmu_state_free(inst, FMUState, "fmi3FreeFMUState");
}

FMI3_CALL(fmi3SerializedFMUStateSize, instance,
          (fmi3Instance instance, fmi3FMUState FMUState, size_t *size),
          (instance, FMUState, size)) {
    BEGIN(ALL_MODES, "fmi3SerializedFMUStateSize");
    REQUIRE_POINTER(size, "fmi3SerializedFMUStateSize");
    return fmu_state_serialized_size(inst, FMUState, size, "fmi3SerializedFMUStateSize");
}

FMI3_CALL(fmi3SerializeFMUState, instance,
          (fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size),
          (instance, FMUState, serializedState, size)) {
    BEGIN(ALL_MODES, "fmi3SerializeFMUState");
    REQUIRE_POINTER(serializedState, "fmi3SerializeFMUState");
    return fmu_state_serialize(inst, FMUState, serializedState, size, "fmi3SerializeFMUState");
}

FMI3_CALL(fmi3DeserializeFMUState, instance,
          (fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
           fmi3FMUState *FMUState),
          (instance, serializedState, size, FMUState)) {
    BEGIN(ALL_MODES, "fmi3DeserializeFMUState");
    REQUIRE_POINTER(serializedState, "fmi3DeserializeFMUState");
    REQUIRE_POINTER(FMUState, "fmi3DeserializeFMUState");
    return fmu_state_deserialize(inst, serializedState, size, FMUState, "fmi3DeserializeFMUState");
}
