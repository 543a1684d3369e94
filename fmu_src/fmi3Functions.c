/* FMI 3.0 API for model exchange and co-simulation, generic as the Reference FMUs'
 * src/fmi3Functions.c, over the same model interface (model_interface.h) and the same
 * co-simulation step (cosimulation.c) as fmi2Functions.c: instances (malloc'd: FMI 3.0 has no
 * memory callbacks), the state machine of the standard (section 4.1 and 3.1 of FMI 3.0),
 * fmi3GetFloat64/fmi3SetFloat64 for every variable (the model has Float64 variables only: the
 * other types know no value reference), fmi3DoStep with the embedded solver, the model exchange
 * calls (states, derivatives, event indicators, fmi3UpdateDiscreteStates applying the model's
 * state event), logging and FMU states with their serialization. Not offered (declared so in the
 * model description): co-simulation's event mode, input interpolation, output derivatives,
 * directional and adjoint derivatives, clocks, scheduled execution. Every fmi3Error puts the
 * instance into the error state, from which only getting values (for diagnostics), restoring an
 * FMU state, fmi3Reset and fmi3FreeInstance are accepted. */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cosimulation.h"
#include "fmi3Functions.h"

#if defined(__GNUC__)
#define PRINTF_LIKE(format_index, first_argument) \
    __attribute__((format(printf, format_index, first_argument)))
#else
#define PRINTF_LIKE(format_index, first_argument)
#endif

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

#define CATEGORY_ENUM(name) CATEGORY_##name,
typedef enum { LOG_CATEGORIES(CATEGORY_ENUM) N_CATEGORIES } LogCategory;
#define CATEGORY_STRING(name) #name,
static const char *const category_names[N_CATEGORIES] = { LOG_CATEGORIES(CATEGORY_STRING) };

/* Everything an FMU state holds: values only, so that it is copied and serialized as it is. */
typedef struct {
    int mode;
    Simulation sim;
    /* d/dt of each input at sim.time as the intermediate updates of the last step drew it
       (INPUT_<name>; 0 without them): the outputs that are time derivatives include it */
    double input_slopes[N_INPUTS];
} SimulationState;

/* An FMU state handed out by fmi3GetFMUState or fmi3DeserializeFMUState. The instance keeps a
   list of its states: a pointer the importer passes in is used only if it is on that list, and
   fmi3FreeInstance frees the states the importer did not free. */
typedef struct StoredState {
    struct StoredState *next;
    SimulationState s;
} StoredState;

typedef struct {
    fmi3LogMessageCallback log_message;
    fmi3InstanceEnvironment environment;
    char *name;
    int model_exchange;    /* instantiated for model exchange (else co-simulation) */
    StoredState *states;   /* this instance's live FMU states */
    int logging_on;
    int category_on[N_CATEGORIES];
    int warned;            /* a warning was logged during the current call */
    /* co-simulation with intermediate update: the importer's callback, and which inputs it
       sets there (its requiredIntermediateVariables) */
    fmi3IntermediateUpdateCallback intermediate_update;
    int intermediate_input[N_INPUTS];
    int n_intermediate_inputs;
    SimulationState s;
} Instance;

static void set_defaults(SimulationState *s) {
    memset(s, 0, sizeof *s);
    s->mode = MODE_INSTANTIATED;
    simulation_reset(&s->sim);
}

/* ---- logging ------------------------------------------------------------------------------- */

static void log_va(Instance *inst, LogCategory category, fmi3Status status, const char *format,
                   va_list args) {
    char message[1024];
    if (!inst->logging_on || !inst->category_on[category]) return;
    /* (FMI 3.0's message is plain text, not a printf format as in 2.0) */
    vsnprintf(message, sizeof message, format, args);
    inst->log_message(inst->environment, status, category_names[category], message);
}

static void log_message(Instance *inst, LogCategory category, fmi3Status status,
                        const char *format, ...) PRINTF_LIKE(4, 5);
static void log_message(Instance *inst, LogCategory category, fmi3Status status,
                        const char *format, ...) {
    va_list args;
    va_start(args, format);
    log_va(inst, category, status, format, args);
    va_end(args);
}

static fmi3Status fail(Instance *inst, const char *format, ...) PRINTF_LIKE(2, 3);
static fmi3Status fail(Instance *inst, const char *format, ...) {
    va_list args;
    va_start(args, format);
    log_va(inst, CATEGORY_logStatusError, fmi3Error, format, args);
    va_end(args);
    inst->s.mode = MODE_ERROR;
    return fmi3Error;
}

static void warn_va(Instance *inst, const char *format, va_list args) {
    log_va(inst, CATEGORY_logStatusWarning, fmi3Warning, format, args);
    inst->warned = 1;
}

static fmi3Status warn(Instance *inst, const char *format, ...) PRINTF_LIKE(2, 3);
static fmi3Status warn(Instance *inst, const char *format, ...) {
    va_list args;
    va_start(args, format);
    warn_va(inst, format, args);
    va_end(args);
    return fmi3Warning;
}

/* The model's observer warns through this (context: the instance). */
static void model_warning(void *context, const char *format, ...) {
    va_list args;
    va_start(args, format);
    warn_va((Instance *)context, format, args);
    va_end(args);
}

/* The instance if the call is allowed in its current state (else NULL, error logged). */
static Instance *begin(fmi3Instance instance, int allowed_modes, const char *function) {
    Instance *inst = (Instance *)instance;
    if (!inst) return NULL;
    inst->warned = 0;
    if (!(inst->s.mode & allowed_modes)) {
        fail(inst, "%s: not allowed in state %s", function, mode_name(inst->s.mode));
        return NULL;
    }
    return inst;
}

#define BEGIN(allowed_modes, function) \
    Instance *inst = begin(instance, allowed_modes, function); \
    if (!inst) return fmi3Error

#define REQUIRE_POINTER(pointer, function) \
    if (!(pointer)) return fail(inst, "%s: argument %s is NULL", function, #pointer)

/* One scalar value per value reference; the arrays may be NULL only when empty. */
#define REQUIRE_ARRAYS(vr, nvr, values, nvalues, function) \
    if ((nvr) != (nvalues)) \
        return fail(inst, "%s: %lu values for %lu value references (all variables are scalars)", \
                    function, (unsigned long)(nvalues), (unsigned long)(nvr)); \
    if ((nvr) > 0 && (!(vr) || !(values))) \
        return fail(inst, "%s: value reference or value array is NULL", function)

/* ---- common functions ---------------------------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

/* The index of a log category by name, -1 if there is none of that name. */
static int category_index(fmi3String name) {
    int j;
    for (j = 0; name && j < N_CATEGORIES; j++)
        if (strcmp(name, category_names[j]) == 0) return j;
    return -1;
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    fmi3Status status = fmi3OK;
    size_t i;
    int j;
    BEGIN(ALL_MODES, "fmi3SetDebugLogging");
    if (nCategories > 0 && !categories)
        return fail(inst, "fmi3SetDebugLogging: categories is NULL for %lu categories",
                    (unsigned long)nCategories);
    inst->logging_on = loggingOn && inst->log_message != NULL;
    /* no categories: all of them */
    for (j = 0; j < N_CATEGORIES; j++) inst->category_on[j] = nCategories == 0;
    for (i = 0; i < nCategories; i++)
        if ((j = category_index(categories[i])) >= 0) inst->category_on[j] = 1;
    /* unknown ones are reported once the new settings apply, so that a warning category named in
       the same call gets the warning */
    for (i = 0; i < nCategories; i++)
        if (category_index(categories[i]) < 0)
            status = warn(inst, "fmi3SetDebugLogging: unknown log category %s",
                          categories[i] ? categories[i] : "NULL");
    return status;
}

static fmi3Instance instantiate(fmi3String instanceName, fmi3String instantiationToken,
                                fmi3Boolean loggingOn, fmi3InstanceEnvironment environment,
                                fmi3LogMessageCallback logMessage, int model_exchange) {
    Instance *inst;
    int i;
    /* (no instance to log through yet: a bad call is reported to the logger directly) */
    if (!instanceName || !instantiationToken || strcmp(instantiationToken, MODEL_GUID) != 0) {
        if (logMessage)
            logMessage(environment, fmi3Error, "logStatusError",
                       "fmi3Instantiate: instanceName is NULL or instantiationToken does not match "
                       "the binary's " MODEL_GUID);
        return NULL;
    }
    inst = (Instance *)calloc(1, sizeof(Instance));
    if (!inst) return NULL;
    inst->name = (char *)malloc(strlen(instanceName) + 1);
    if (!inst->name) {
        free(inst);
        return NULL;
    }
    strcpy(inst->name, instanceName);
    inst->log_message = logMessage;
    inst->environment = environment;
    inst->model_exchange = model_exchange;
    inst->logging_on = logMessage != NULL && loggingOn;
    for (i = 0; i < N_CATEGORIES; i++) inst->category_on[i] = 1;
    set_defaults(&inst->s);
    return inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)resourcePath, (void)visible;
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
    Instance *inst;
    size_t i;
    (void)resourcePath, (void)visible, (void)earlyReturnAllowed;
    if (eventModeUsed) problem = "event mode is not supported (hasEventMode = false)";
    if (problem) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError", problem);
        return NULL;
    }
    inst = (Instance *)instantiate(instanceName, instantiationToken, loggingOn,
                                   instanceEnvironment, logMessage, 0);
    if (!inst || nRequiredIntermediateVariables == 0) return inst;
    inst->intermediate_update = intermediateUpdate;
    for (i = 0; i < nRequiredIntermediateVariables; i++)
        inst->intermediate_input[input_index(requiredIntermediateVariables[i])] = 1;
    for (i = 0; i < N_INPUTS; i++) inst->n_intermediate_inputs += inst->intermediate_input[i];
    return inst;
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

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *inst = (Instance *)instance;
    if (!inst) return;
    while (inst->states) {
        StoredState *next = inst->states->next;
        free(inst->states);
        inst->states = next;
    }
    free(inst->name);
    free(inst);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    BEGIN(MODE_INSTANTIATED, "fmi3EnterInitializationMode");
    if (!isfinite(startTime))
        return fail(inst, "fmi3EnterInitializationMode: startTime = %g is not finite", startTime);
    if (toleranceDefined && !(tolerance > 0.0 && isfinite(tolerance)))
        return fail(inst, "fmi3EnterInitializationMode: tolerance = %g must be positive and "
                    "finite", tolerance);
    if (stopTimeDefined && !(stopTime >= startTime))
        return fail(inst, "fmi3EnterInitializationMode: stopTime = %g is before startTime = %g",
                    stopTime, startTime);
    inst->s.sim.time = startTime;
    inst->s.sim.tolerance_defined = toleranceDefined != fmi3False;
    inst->s.sim.tolerance = toleranceDefined ? tolerance : 0.0;
    inst->s.mode = MODE_INITIALIZATION;
    simulation_load_start(&inst->s.sim);
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Simulation *sim;
    char problem[256];
    BEGIN(MODE_INITIALIZATION, "fmi3ExitInitializationMode");
    sim = &inst->s.sim;
    if (!check_variables(&sim->variables, problem, sizeof problem))
        return fail(inst, "fmi3ExitInitializationMode: %s", problem);
    simulation_load_start(sim);
    inst->s.mode = inst->model_exchange ? MODE_EVENT : MODE_STEP;
    model_observe(&sim->variables, sim->time, sim->x, sim->memory, model_warning, inst);
    log_message(inst, CATEGORY_logEvents, fmi3OK, "initialized at t = %g s", sim->time);
    return inst->warned ? fmi3Warning : fmi3OK;
}

/* Model exchange only: co-simulation has no event mode here (hasEventMode = false). */
fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    BEGIN(MODE_CONTINUOUS_TIME, "fmi3EnterEventMode");
    inst->s.mode = MODE_EVENT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    const Simulation *s;
    BEGIN(MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP, "fmi3Terminate");
    s = &inst->s.sim;
    inst->s.mode = MODE_TERMINATED;
    log_message(inst, CATEGORY_logEvents, fmi3OK,
                "terminated at t = %g s; solver: %.0f steps, %.0f rejected, %.0f right-hand-side "
                "evaluations in %.0f doStep calls", s->time, s->statistics.steps,
                s->statistics.rejected, s->statistics.rhs_evaluations, s->do_steps);
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    BEGIN(ALL_MODES, "fmi3Reset");
    set_defaults(&inst->s);
    return fmi3OK;
}

/* ---- get and set --------------------------------------------------------------------------- */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    Simulation *sim;
    double outputs[N_OUTPUTS], derivatives[N_STATES], indicators[N_EVENT_INDICATORS];
    int derivatives_known = 0, indicators_known = 0;
    size_t i;
    BEGIN(MASK_GET, "fmi3GetFloat64");
    REQUIRE_ARRAYS(valueReferences, nValueReferences, values, nValues, "fmi3GetFloat64");
    sim = &inst->s.sim;
    if (inst->s.mode == MODE_INITIALIZATION) simulation_load_start(sim);
    model_outputs(&sim->variables, sim->x, inst->s.input_slopes, outputs);
    for (i = 0; i < nValueReferences; i++) {
        const fmi3ValueReference vr = valueReferences[i];
        if (vr == TIME_VALUE_REFERENCE) {
            values[i] = sim->time;
            continue;
        }
        if (vr >= FIRST_EVENT_INDICATOR_VALUE_REFERENCE
            && vr < FIRST_EVENT_INDICATOR_VALUE_REFERENCE + N_EVENT_INDICATORS) {
            if (!indicators_known) model_event_indicators(&sim->variables, sim->x, indicators);
            indicators_known = 1;
            values[i] = indicators[vr - FIRST_EVENT_INDICATOR_VALUE_REFERENCE];
            continue;
        }
        switch (variable_kind(vr)) {
        case KIND_OUTPUT: values[i] = outputs[output_index(vr)]; break;
        case KIND_DERIVATIVE:
            if (!derivatives_known) model_derivatives(&sim->variables, sim->x, derivatives);
            derivatives_known = 1;
            values[i] = derivatives[derivative_index(vr)];
            break;
        case KIND_INPUT:
        case KIND_PARAMETER: values[i] = *settable_value(&sim->variables, vr); break;
        case KIND_UNKNOWN:
            return fail(inst, "fmi3GetFloat64: unknown value reference %u", (unsigned)vr);
        }
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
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
        if (inst->s.mode == MODE_INTERMEDIATE_UPDATE
            && !(kind == KIND_INPUT && inst->intermediate_input[input_index(vr)]))
            return fail(inst, "fmi3SetFloat64: %s is not among the requiredIntermediateVariables, "
                        "which alone can be set in Intermediate Update Mode", name);
        if (kind == KIND_PARAMETER && !(inst->s.mode & MASK_SET_PARAMETER))
            return fail(inst, "fmi3SetFloat64: parameter %s has variability fixed and can only be "
                        "set before fmi3ExitInitializationMode", name);
        if (!isfinite(values[i]))
            return fail(inst, "fmi3SetFloat64: %s = %g is not finite", name, values[i]);
    }
    for (i = 0; i < nValueReferences; i++)
        *settable_value(&inst->s.sim.variables, valueReferences[i]) = values[i];
    return fmi3OK;
}

/* The model has Float64 variables only: any value reference of another type is unknown. */
static fmi3Status no_such_variables(fmi3Instance instance, int allowed_modes,
                                    const char *function, const fmi3ValueReference vr[],
                                    size_t nvr) {
    BEGIN(allowed_modes, function);
    if (nvr > 0 && !vr) return fail(inst, "%s: value reference array is NULL", function);
    if (nvr > 0)
        return fail(inst, "%s: unknown value reference %u (the FMU has Float64 variables only)",
                    function, (unsigned)vr[0]);
    return fmi3OK;
}

#define GET_NONE(type) \
    fmi3Status fmi3Get##type(fmi3Instance instance, const fmi3ValueReference valueReferences[], \
                             size_t nValueReferences, fmi3##type values[], size_t nValues) { \
        (void)values, (void)nValues; \
        return no_such_variables(instance, MASK_GET, "fmi3Get" #type, valueReferences, \
                                 nValueReferences); \
    }
#define SET_NONE(type) \
    fmi3Status fmi3Set##type(fmi3Instance instance, const fmi3ValueReference valueReferences[], \
                             size_t nValueReferences, const fmi3##type values[], \
                             size_t nValues) { \
        (void)values, (void)nValues; \
        return no_such_variables(instance, MASK_SET, "fmi3Set" #type, valueReferences, \
                                 nValueReferences); \
    }
#define OTHER_TYPES(X) \
    X(Float32) X(Int8) X(UInt8) X(Int16) X(UInt16) X(Int32) X(UInt32) X(Int64) X(UInt64) \
    X(Boolean) X(String)
OTHER_TYPES(GET_NONE)
OTHER_TYPES(SET_NONE)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                         size_t nValues) {
    (void)valueSizes, (void)values, (void)nValues;
    return no_such_variables(instance, MASK_GET, "fmi3GetBinary", valueReferences,
                             nValueReferences);
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues) {
    (void)valueSizes, (void)values, (void)nValues;
    return no_such_variables(instance, MASK_SET, "fmi3SetBinary", valueReferences,
                             nValueReferences);
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[]) {
    (void)values;
    return no_such_variables(instance, MASK_GET, "fmi3GetClock", valueReferences,
                             nValueReferences);
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[]) {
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

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    (void)valueReference, (void)nDependencies;
    NOT_SUPPORTED(fmi3GetNumberOfVariableDependencies,
                  "providesPerElementDependencies = false: see the ModelStructure");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies) {
    (void)dependent, (void)elementIndicesOfDependent, (void)independents,
        (void)elementIndicesOfIndependents, (void)dependencyKinds, (void)nDependencies;
    NOT_SUPPORTED(fmi3GetVariableDependencies,
                  "providesPerElementDependencies = false: see the ModelStructure");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed,
        (void)sensitivity, (void)nSensitivity;
    NOT_SUPPORTED(fmi3GetDirectionalDerivative, "providesDirectionalDerivatives = false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed,
        (void)sensitivity, (void)nSensitivity;
    NOT_SUPPORTED(fmi3GetAdjointDerivative, "providesAdjointDerivatives = false");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    NOT_SUPPORTED(fmi3EnterConfigurationMode, "the FMU has no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    NOT_SUPPORTED(fmi3ExitConfigurationMode, "the FMU has no structural parameters");
}

#define NO_CLOCKS "the FMU has no clocks"

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences, (void)nValueReferences, (void)intervals, (void)qualifiers;
    NOT_SUPPORTED(fmi3GetIntervalDecimal, NO_CLOCKS);
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance,
                                   const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions,
        (void)qualifiers;
    NOT_SUPPORTED(fmi3GetIntervalFraction, NO_CLOCKS);
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)valueReferences, (void)nValueReferences, (void)shifts;
    NOT_SUPPORTED(fmi3GetShiftDecimal, NO_CLOCKS);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[],
                                fmi3UInt64 resolutions[]) {
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    NOT_SUPPORTED(fmi3GetShiftFraction, NO_CLOCKS);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)valueReferences, (void)nValueReferences, (void)intervals;
    NOT_SUPPORTED(fmi3SetIntervalDecimal, NO_CLOCKS);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance,
                                   const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    NOT_SUPPORTED(fmi3SetIntervalFraction, NO_CLOCKS);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)valueReferences, (void)nValueReferences, (void)shifts;
    NOT_SUPPORTED(fmi3SetShiftDecimal, NO_CLOCKS);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    NOT_SUPPORTED(fmi3SetShiftFraction, NO_CLOCKS);
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference, (void)activationTime;
    NOT_SUPPORTED(fmi3ActivateModelPartition, "no ScheduledExecution interface");
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    NOT_SUPPORTED(fmi3EnterStepMode, "co-simulation has no event mode: hasEventMode = false");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance,
                                    const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues) {
    (void)valueReferences, (void)nValueReferences, (void)orders, (void)values, (void)nValues;
    NOT_SUPPORTED(fmi3GetOutputDerivatives, "maxOutputDerivativeOrder = 0");
}

/* ---- model exchange ------------------------------------------------------------------------ */

/* begin() for the calls of the model exchange interface only */
static Instance *begin_model_exchange(fmi3Instance instance, int allowed_modes,
                                      const char *function) {
    Instance *inst = begin(instance, allowed_modes, function);
    if (inst && !inst->model_exchange) {
        fail(inst, "%s: a model exchange function, and this instance is for co-simulation",
             function);
        return NULL;
    }
    return inst;
}

#define BEGIN_ME(allowed_modes, function) \
    Instance *inst = begin_model_exchange(instance, allowed_modes, function); \
    if (!inst) return fmi3Error

#define REQUIRE_COUNT(pointer, n, expected, function) \
    if ((n) != (expected)) \
        return fail(inst, "%s: %lu values asked for, the model has %lu", function, \
                    (unsigned long)(n), (unsigned long)(expected)); \
    REQUIRE_POINTER(pointer, function)

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    /* no discrete states: nothing to evaluate */
    BEGIN_ME(MODE_EVENT, "fmi3EvaluateDiscreteStates");
    return fmi3OK;
}

/* No discrete states and no time events: an event changes the continuous state only where the
   model's state event says so (Karnopp's stick: v = 0), as the co-simulation solver applies it
   (and as fmi2NewDiscreteStates does). */
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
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
        model_apply_state_event(&inst->s.sim.variables, inst->s.sim.x) ? fmi3True : fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0.0;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    BEGIN_ME(MODE_EVENT, "fmi3EnterContinuousTimeMode");
    inst->s.mode = MODE_CONTINUOUS_TIME;
    return fmi3OK;
}

/* The model's per-step observer runs here, after each step the importer's integrator accepted. */
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    Simulation *sim;
    BEGIN_ME(MODE_CONTINUOUS_TIME, "fmi3CompletedIntegratorStep");
    REQUIRE_POINTER(enterEventMode, "fmi3CompletedIntegratorStep");
    REQUIRE_POINTER(terminateSimulation, "fmi3CompletedIntegratorStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    sim = &inst->s.sim;
    model_observe(&sim->variables, sim->time, sim->x, sim->memory, model_warning, inst);
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return inst->warned ? fmi3Warning : fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    BEGIN_ME(MODE_EVENT | MODE_CONTINUOUS_TIME, "fmi3SetTime");
    if (!isfinite(time)) return fail(inst, "fmi3SetTime: time = %g is not finite", time);
    inst->s.sim.time = time;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    size_t i;
    BEGIN_ME(MODE_CONTINUOUS_TIME, "fmi3SetContinuousStates");
    REQUIRE_COUNT(continuousStates, nContinuousStates, N_STATES, "fmi3SetContinuousStates");
    for (i = 0; i < nContinuousStates; i++)
        if (!isfinite(continuousStates[i]))
            return fail(inst, "fmi3SetContinuousStates: state %lu = %g is not finite",
                        (unsigned long)i, continuousStates[i]);
    for (i = 0; i < nContinuousStates; i++) inst->s.sim.x[i] = continuousStates[i];
    return fmi3OK;
}

/* fmi3Discard where the state is outside the model's range (the integrator should retry a
   smaller step). */
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates) {
    size_t i;
    BEGIN_ME(MASK_ME_GET, "fmi3GetContinuousStateDerivatives");
    REQUIRE_COUNT(derivatives, nContinuousStates, N_STATES, "fmi3GetContinuousStateDerivatives");
    if (inst->s.mode == MODE_INITIALIZATION) simulation_load_start(&inst->s.sim);
    model_derivatives(&inst->s.sim.variables, inst->s.sim.x, derivatives);
    for (i = 0; i < nContinuousStates; i++) {
        if (!isfinite(derivatives[i])) {
            log_message(inst, CATEGORY_logStatusDiscard, fmi3Discard,
                        "fmi3GetContinuousStateDerivatives at t = %.17g s: the state is outside "
                        "the model's range (a derivative is not finite)", inst->s.sim.time);
            return fmi3Discard;
        }
    }
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators) {
    BEGIN_ME(MASK_ME_GET, "fmi3GetEventIndicators");
    REQUIRE_COUNT(eventIndicators, nEventIndicators, N_EVENT_INDICATORS,
                  "fmi3GetEventIndicators");
    if (inst->s.mode == MODE_INITIALIZATION) simulation_load_start(&inst->s.sim);
    model_event_indicators(&inst->s.sim.variables, inst->s.sim.x, eventIndicators);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    size_t i;
    BEGIN_ME(MASK_ME_GET, "fmi3GetContinuousStates");
    REQUIRE_COUNT(continuousStates, nContinuousStates, N_STATES, "fmi3GetContinuousStates");
    if (inst->s.mode == MODE_INITIALIZATION) simulation_load_start(&inst->s.sim);
    for (i = 0; i < nContinuousStates; i++) continuousStates[i] = inst->s.sim.x[i];
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates) {
    BEGIN_ME(MASK_ME_GET, "fmi3GetNominalsOfContinuousStates");
    REQUIRE_COUNT(nominals, nContinuousStates, N_STATES, "fmi3GetNominalsOfContinuousStates");
    model_state_scales(&inst->s.sim.variables, nominals);
    return fmi3OK;
}

/* The numbers may be asked for in any state (FMI 3.0's tables, as the Reference FMUs read them). */
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    BEGIN_ME(ALL_MODES, "fmi3GetNumberOfEventIndicators");
    REQUIRE_POINTER(nEventIndicators, "fmi3GetNumberOfEventIndicators");
    *nEventIndicators = N_EVENT_INDICATORS;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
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
    Instance *inst;
    double times[2];              /* [1] the latest */
    double inputs[2][N_INPUTS];
    int known;                    /* how many of the two are known */
} IntermediateInputs;

static int intermediate_inputs_at(void *context, double t) {
    IntermediateInputs *given = (IntermediateInputs *)context;
    Instance *inst = given->inst;
    fmi3Boolean early_return_requested = fmi3False;
    fmi3Float64 early_return_time = t;
    inst->s.mode = MODE_INTERMEDIATE_UPDATE;
    /* the values may be set (set requested), no variable read (no output is an intermediate
       variable), the step tentative (a later one may start earlier), no early return */
    inst->intermediate_update(inst->environment, t, fmi3True, fmi3False, fmi3False, fmi3False,
                              &early_return_requested, &early_return_time);
    if (inst->s.mode != MODE_INTERMEDIATE_UPDATE) return 0; /* a call in it failed: Error */
    inst->s.mode = MODE_STEP;
    given->times[0] = given->times[1];
    memcpy(given->inputs[0], given->inputs[1], sizeof given->inputs[0]);
    given->times[1] = t;
#define RECORD_INPUT(name, vr, start) \
    given->inputs[1][INPUT_##name] = *settable_value(&inst->s.sim.variables, vr);
    MODEL_INPUTS(RECORD_INPUT)
    if (given->known < 2) given->known += 1;
    return 1;
}

/* The slopes of the inputs between the last two times the importer was asked for (exact for a
   first-order hold), 0 with fewer than two. */
static void store_input_slopes(const IntermediateInputs *given, double slopes[N_INPUTS]) {
    int i;
    for (i = 0; i < N_INPUTS; i++)
        slopes[i] = given->known < 2 ? 0.0
                    : (given->inputs[1][i] - given->inputs[0][i])
                          / (given->times[1] - given->times[0]);
}

/* fmi3Discard when the embedded solver fails: the state stays at *lastSuccessfulTime, from which
   the importer may step again (or terminate). fmi3Error when a call of the importer's inside its
   intermediateUpdate callback failed. */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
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
    sim = &inst->s.sim;
    if (!isfinite(currentCommunicationPoint) || !isfinite(communicationStepSize))
        return fail(inst, "fmi3DoStep: currentCommunicationPoint = %g and communicationStepSize "
                    "= %g must be finite", currentCommunicationPoint, communicationStepSize);
    if (!(communicationStepSize > 0.0))
        return fail(inst, "fmi3DoStep: communicationStepSize = %g must be positive",
                    communicationStepSize);
    /* the importer's clock may differ from ours by rounding (it may add up steps differently) */
    if (fabs(currentCommunicationPoint - sim->time) > 1e-9 * fmax(1.0, fabs(sim->time)))
        return fail(inst, "fmi3DoStep: currentCommunicationPoint = %.17g does not match the "
                    "FMU's time %.17g", currentCommunicationPoint, sim->time);
    t_end = currentCommunicationPoint + communicationStepSize;
    memset(&given, 0, sizeof given);
    given.inst = inst;
    source.at = intermediate_inputs_at;
    source.context = &given;
    status = simulation_do_step(sim, currentCommunicationPoint, t_end,
                                inst->n_intermediate_inputs ? &source : NULL, model_warning, inst);
    if (inst->s.mode == MODE_ERROR)
        return fail(inst, "fmi3DoStep from t = %.17g s: a call inside the intermediateUpdate "
                    "callback failed at t = %.17g s (see the error before)",
                    currentCommunicationPoint, given.times[1]);
    store_input_slopes(&given, inst->s.input_slopes);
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

static StoredState *stored_state(Instance *inst, fmi3FMUState state, const char *function) {
    StoredState *stored;
    if (!state) {
        fail(inst, "%s: FMUState is NULL", function);
        return NULL;
    }
    for (stored = inst->states; stored; stored = stored->next)
        if ((fmi3FMUState)stored == state) return stored;
    fail(inst, "%s: FMUState is not a live state of this instance (freed, foreign or another "
         "instance's)", function);
    return NULL;
}

/* A new stored state, or *state itself to be overwritten. */
static StoredState *state_for_writing(Instance *inst, fmi3FMUState *state, const char *function) {
    StoredState *stored;
    if (*state) return stored_state(inst, *state, function);
    stored = (StoredState *)calloc(1, sizeof(StoredState));
    if (!stored) {
        fail(inst, "%s: out of memory", function);
        return NULL;
    }
    stored->next = inst->states;
    inst->states = stored;
    *state = stored;
    return stored;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    StoredState *stored;
    BEGIN(ALL_MODES, "fmi3GetFMUState");
    REQUIRE_POINTER(FMUState, "fmi3GetFMUState");
    stored = state_for_writing(inst, FMUState, "fmi3GetFMUState");
    if (!stored) return fmi3Error;
    memcpy(&stored->s, &inst->s, sizeof stored->s);
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    StoredState *stored;
    BEGIN(ALL_MODES, "fmi3SetFMUState");
    stored = stored_state(inst, FMUState, "fmi3SetFMUState");
    if (!stored) return fmi3Error;
    memcpy(&inst->s, &stored->s, sizeof inst->s);
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    StoredState **link;
    BEGIN(ALL_MODES, "fmi3FreeFMUState");
    REQUIRE_POINTER(FMUState, "fmi3FreeFMUState");
    if (!*FMUState) return fmi3OK;
    for (link = &inst->states; *link; link = &(*link)->next) {
        if ((fmi3FMUState)*link == *FMUState) {
            StoredState *stored = *link;
            *link = stored->next;
            free(stored);
            *FMUState = NULL;
            return fmi3OK;
        }
    }
    return fail(inst, "fmi3FreeFMUState: FMUState is not a live state of this instance (freed, "
                "foreign or another instance's)");
}

/* Serialized layout (native byte order and struct layout, so for the same platform and build):
   magic, total size, hash of the instantiation token (which names the model), the
   SimulationState's bytes as they are (values only, no pointers), FNV-1a checksum of all the
   bytes before it. */
static const char SERIAL_MAGIC[8] = "fmi3FMU";

typedef struct {
    char magic[sizeof SERIAL_MAGIC];
    uint64_t total;
    uint64_t token_hash;
    SimulationState s;
} SerialBody;

#define SERIAL_SIZE (sizeof(SerialBody) + sizeof(uint64_t))

static uint64_t fnv1a(const unsigned char *bytes, size_t n) {
    uint64_t hash = 14695981039346656037ULL;
    size_t i;
    for (i = 0; i < n; i++) hash = (hash ^ bytes[i]) * 1099511628211ULL;
    return hash;
}

static uint64_t token_hash(void) {
    return fnv1a((const unsigned char *)MODEL_GUID, strlen(MODEL_GUID));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    BEGIN(ALL_MODES, "fmi3SerializedFMUStateSize");
    REQUIRE_POINTER(size, "fmi3SerializedFMUStateSize");
    if (!stored_state(inst, FMUState, "fmi3SerializedFMUStateSize")) return fmi3Error;
    *size = SERIAL_SIZE;
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    StoredState *stored;
    SerialBody body;
    uint64_t checksum;
    BEGIN(ALL_MODES, "fmi3SerializeFMUState");
    REQUIRE_POINTER(serializedState, "fmi3SerializeFMUState");
    stored = stored_state(inst, FMUState, "fmi3SerializeFMUState");
    if (!stored) return fmi3Error;
    if (size < SERIAL_SIZE)
        return fail(inst, "fmi3SerializeFMUState: buffer of %lu bytes is too small (%lu needed)",
                    (unsigned long)size, (unsigned long)SERIAL_SIZE);
    memset(&body, 0, sizeof body); /* (the padding too: the checksum covers every byte) */
    memcpy(body.magic, SERIAL_MAGIC, sizeof SERIAL_MAGIC);
    body.total = SERIAL_SIZE;
    body.token_hash = token_hash();
    memcpy(&body.s, &stored->s, sizeof body.s);
    checksum = fnv1a((const unsigned char *)&body, sizeof body);
    memcpy(serializedState, &body, sizeof body);
    memcpy(serializedState + sizeof body, &checksum, sizeof checksum);
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    SerialBody body;
    uint64_t checksum;
    StoredState *stored;
    int mode;
    BEGIN(ALL_MODES, "fmi3DeserializeFMUState");
    REQUIRE_POINTER(serializedState, "fmi3DeserializeFMUState");
    REQUIRE_POINTER(FMUState, "fmi3DeserializeFMUState");
    if (size != SERIAL_SIZE)
        return fail(inst, "fmi3DeserializeFMUState: %lu bytes given, a serialized state of this "
                    "FMU has %lu (truncated or foreign)", (unsigned long)size,
                    (unsigned long)SERIAL_SIZE);
    memcpy(&body, serializedState, sizeof body);
    memcpy(&checksum, serializedState + sizeof body, sizeof checksum);
    if (memcmp(body.magic, SERIAL_MAGIC, sizeof SERIAL_MAGIC) != 0 || body.total != SERIAL_SIZE
        || body.token_hash != token_hash())
        return fail(inst, "fmi3DeserializeFMUState: not a serialized state of this FMU "
                    "(instantiationToken " MODEL_GUID ")");
    if (checksum != fnv1a(serializedState, sizeof body))
        return fail(inst, "fmi3DeserializeFMUState: checksum mismatch (corrupted state)");
    mode = body.s.mode;
    if (!(mode & (inst->model_exchange ? ME_MODES : CS_MODES)) || (mode & (mode - 1)))
        return fail(inst, "fmi3DeserializeFMUState: invalid state-machine state %d for %s", mode,
                    inst->model_exchange ? "model exchange" : "co-simulation");
    stored = state_for_writing(inst, FMUState, "fmi3DeserializeFMUState");
    if (!stored) return fmi3Error;
    memcpy(&stored->s, &body.s, sizeof stored->s);
    return fmi3OK;
}
