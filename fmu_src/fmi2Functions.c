/* FMI 2.0 API for model exchange and co-simulation, generic as the Reference FMUs'
 * src/fmi2Functions.c: instances, the state machines of the standard (sections 3.2.3 and 4.2.4),
 * get/set by value reference, doStep (through cosimulation.c), the model exchange calls (states,
 * derivatives, event indicators), logging, FMU states and their serialization. It knows the model only through
 * model_interface.h. Every fmi2Error puts the instance into the error state, from which only the
 * calls the standard allows there (get values for debugging, restore a stored FMU state, reset,
 * free) are accepted. */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "cosimulation.h"
#include "fmi2Functions.h"

#if defined(__GNUC__)
#define PRINTF_LIKE(format_index, first_argument) \
    __attribute__((format(printf, format_index, first_argument)))
#else
#define PRINTF_LIKE(format_index, first_argument)
#endif

/* ---- instance ------------------------------------------------------------------------------ */

/* The states of the standard's state machines this FMU can be in: co-simulation's stepComplete and
   stepFailed (doStep is synchronous, so it is never in stepInProgress or stepCanceled), model
   exchange's eventMode and continuousTimeMode, and the ones both share. Bits, so that a call's
   allowed states are a mask. */
typedef enum {
    MODE_INSTANTIATED = 1 << 0,
    MODE_INITIALIZATION = 1 << 1,
    MODE_STEP_COMPLETE = 1 << 2,
    MODE_STEP_FAILED = 1 << 3,
    MODE_TERMINATED = 1 << 4,
    MODE_ERROR = 1 << 5,
    MODE_EVENT = 1 << 6,
    MODE_CONTINUOUS_TIME = 1 << 7
} Mode;

#define SHARED_MODES (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_TERMINATED | MODE_ERROR)
#define CS_MODES (SHARED_MODES | MODE_STEP_COMPLETE | MODE_STEP_FAILED)
#define ME_MODES (SHARED_MODES | MODE_EVENT | MODE_CONTINUOUS_TIME)
#define ALL_MODES (CS_MODES | ME_MODES)
#define MASK_GET (MODE_INITIALIZATION | MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_EVENT \
                  | MODE_CONTINUOUS_TIME | MODE_TERMINATED | MODE_ERROR)
/* (model exchange sets inputs in both its modes: they are continuous) */
#define MASK_SET (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE | MODE_EVENT \
                  | MODE_CONTINUOUS_TIME)
#define MASK_SET_PARAMETER (MODE_INSTANTIATED | MODE_INITIALIZATION)
#define MASK_OUTPUT_DERIVATIVES (MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED \
                                 | MODE_ERROR)
#define MASK_STATUS (MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED)
#define MASK_NONE 0

static const char *mode_name(int mode) {
    switch (mode) {
    case MODE_INSTANTIATED: return "instantiated";
    case MODE_INITIALIZATION: return "initializationMode";
    case MODE_STEP_COMPLETE: return "stepComplete";
    case MODE_STEP_FAILED: return "stepFailed";
    case MODE_TERMINATED: return "terminated";
    case MODE_ERROR: return "error";
    case MODE_EVENT: return "eventMode";
    case MODE_CONTINUOUS_TIME: return "continuousTimeMode";
    }
    return "?";
}

#define CATEGORY_ENUM(name) CATEGORY_##name,
typedef enum { LOG_CATEGORIES(CATEGORY_ENUM) N_CATEGORIES } LogCategory;
#define CATEGORY_STRING(name) #name,
static const char *const category_names[N_CATEGORIES] = { LOG_CATEGORIES(CATEGORY_STRING) };

/* Everything an FMU state holds: values only, so that it serializes as it is. */
typedef struct {
    int mode;
    Simulation sim;
} SimulationState;

/* An FMU state handed out by fmi2GetFMUstate or fmi2DeSerializeFMUstate. The instance keeps a
   list of its states: a pointer the importer passes in is used only if it is on that list (a
   freed, foreign or other instance's pointer is never dereferenced), and fmi2FreeInstance frees
   the states the importer did not free. */
typedef struct StoredState {
    struct StoredState *next;
    SimulationState s;
} StoredState;

typedef struct {
    fmi2CallbackFunctions callbacks;
    char *name;
    int model_exchange;    /* instantiated for model exchange (else co-simulation) */
    StoredState *states;   /* this instance's live FMU states */
    int logging_on;
    int category_on[N_CATEGORIES];
    int warned;            /* a warning was logged during the current call */
    SimulationState s;
} Instance;

static void set_defaults(SimulationState *s) {
    s->mode = MODE_INSTANTIATED;
    simulation_reset(&s->sim);
}

/* ---- logging ----------------------------------------------------------------------------- */

static int category_enabled(const Instance *inst, LogCategory category) {
    return inst->logging_on && (inst->category_on[category] || inst->category_on[CATEGORY_logAll]);
}

static void log_va(Instance *inst, LogCategory category, fmi2Status status, const char *format,
                   va_list args) {
    char message[1024], escaped[2 * sizeof message];
    size_t i, j = 0;
    if (!category_enabled(inst, category)) return;
    vsnprintf(message, sizeof message, format, args);
    /* The logger's message argument is a printf format (FMI 2.0 section 2.1.5), and a message may
       quote the importer's text (an unknown log category, say): every '%' goes out as "%%". */
    for (i = 0; message[i]; i++) {
        if (message[i] == '%') escaped[j++] = '%';
        escaped[j++] = message[i];
    }
    escaped[j] = '\0';
    inst->callbacks.logger(inst->callbacks.componentEnvironment, inst->name, status,
                           category_names[category], escaped);
}

static void log_message(Instance *inst, LogCategory category, fmi2Status status,
                        const char *format, ...) PRINTF_LIKE(4, 5);
static void log_message(Instance *inst, LogCategory category, fmi2Status status,
                        const char *format, ...) {
    va_list args;
    va_start(args, format);
    log_va(inst, category, status, format, args);
    va_end(args);
}

static fmi2Status fail(Instance *inst, const char *format, ...) PRINTF_LIKE(2, 3);
static fmi2Status fail(Instance *inst, const char *format, ...) {
    va_list args;
    va_start(args, format);
    log_va(inst, CATEGORY_logStatusError, fmi2Error, format, args);
    va_end(args);
    inst->s.mode = MODE_ERROR;
    return fmi2Error;
}

static void warn_va(Instance *inst, const char *format, va_list args) {
    log_va(inst, CATEGORY_logStatusWarning, fmi2Warning, format, args);
    inst->warned = 1;
}

static fmi2Status warn(Instance *inst, const char *format, ...) PRINTF_LIKE(2, 3);
static fmi2Status warn(Instance *inst, const char *format, ...) {
    va_list args;
    va_start(args, format);
    warn_va(inst, format, args);
    va_end(args);
    return fmi2Warning;
}

/* The model's observer warns through this (context: the instance). */
static void model_warning(void *context, const char *format, ...) {
    va_list args;
    va_start(args, format);
    warn_va((Instance *)context, format, args);
    va_end(args);
}

/* The instance behind c if the call is allowed in its current state (else NULL, error logged). */
static Instance *begin(fmi2Component c, int allowed_modes, const char *function) {
    Instance *inst = (Instance *)c;
    if (!inst) return NULL;
    inst->warned = 0;
    if (!(inst->s.mode & allowed_modes)) {
        fail(inst, "%s: not allowed in state %s", function, mode_name(inst->s.mode));
        return NULL;
    }
    return inst;
}

#define BEGIN(allowed_modes, function) \
    Instance *inst = begin(c, allowed_modes, function); \
    if (!inst) return fmi2Error

#define REQUIRE_POINTER(pointer, function) \
    if (!(pointer)) return fail(inst, "%s: argument %s is NULL", function, #pointer)

/* The value-reference and value arrays may be NULL only when empty. */
#define REQUIRE_ARRAYS(vr, n, values, function) \
    if ((n) > 0 && (!(vr) || !(values))) \
        return fail(inst, "%s: NULL value-reference or value array for %lu variables", \
                    function, (unsigned long)(n))

/* ---- instantiation, initialization, termination ------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    Instance *inst;
    const char *problem = NULL;
    int i;
    (void)fmuResourceLocation;
    (void)visible;

    if (!functions) return NULL;
    if (!instanceName || !instanceName[0]) problem = "instanceName is NULL or empty";
    else if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange)
        problem = "fmuType must be fmi2ModelExchange or fmi2CoSimulation";
    else if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0)
        problem = "fmuGUID does not match the model description's guid " MODEL_GUID;
    else if (!functions->allocateMemory || !functions->freeMemory)
        problem = "the callbacks allocateMemory and freeMemory are required";
    if (problem) {
        if (loggingOn && functions->logger)
            functions->logger(functions->componentEnvironment, instanceName ? instanceName : "?",
                              fmi2Error, "logStatusError", problem);
        return NULL;
    }

    inst = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (!inst) return NULL;
    inst->name = (char *)functions->allocateMemory(strlen(instanceName) + 1, 1);
    if (!inst->name) {
        functions->freeMemory(inst);
        return NULL;
    }
    strcpy(inst->name, instanceName);
    inst->callbacks = *functions;
    inst->model_exchange = fmuType == fmi2ModelExchange;
    inst->logging_on = functions->logger != NULL && loggingOn;
    for (i = 0; i < N_CATEGORIES; i++) inst->category_on[i] = 1;
    set_defaults(&inst->s);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    fmi2CallbackFreeMemory free_memory;
    if (!inst) return;
    free_memory = inst->callbacks.freeMemory;
    while (inst->states) {
        StoredState *next = inst->states->next;
        free_memory(inst->states);
        inst->states = next;
    }
    free_memory(inst->name);
    free_memory(inst);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    fmi2Status status = fmi2OK;
    size_t i;
    int j;
    BEGIN(ALL_MODES, "fmi2SetDebugLogging");
    if (nCategories > 0 && !categories)
        return fail(inst, "fmi2SetDebugLogging: categories is NULL for %lu categories",
                    (unsigned long)nCategories);
    if (nCategories == 0) {
        inst->logging_on = loggingOn && inst->callbacks.logger != NULL;
        for (j = 0; j < N_CATEGORIES; j++) inst->category_on[j] = 1;
        return fmi2OK;
    }
    if (loggingOn) {
        inst->logging_on = inst->callbacks.logger != NULL;
        for (j = 0; j < N_CATEGORIES; j++) inst->category_on[j] = 0;
    }
    for (i = 0; i < nCategories; i++)
        for (j = 0; j < N_CATEGORIES; j++)
            if (categories[i] && strcmp(categories[i], category_names[j]) == 0)
                inst->category_on[j] = loggingOn != fmi2False;
    /* (after the settings took effect, so that the warning goes where they say) */
    for (i = 0; i < nCategories; i++) {
        int found = 0;
        for (j = 0; j < N_CATEGORIES; j++)
            found |= categories[i] && strcmp(categories[i], category_names[j]) == 0;
        if (!found)
            status = warn(inst, "fmi2SetDebugLogging: unknown log category %s",
                          categories[i] ? categories[i] : "NULL");
    }
    return status;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
    BEGIN(MODE_INSTANTIATED, "fmi2SetupExperiment");
    if (!isfinite(startTime))
        return fail(inst, "fmi2SetupExperiment: startTime = %g is not finite", startTime);
    if (toleranceDefined && !(tolerance > 0.0 && isfinite(tolerance)))
        return fail(inst, "fmi2SetupExperiment: tolerance = %g must be positive and finite",
                    tolerance);
    if (stopTimeDefined && !(stopTime >= startTime))
        return fail(inst, "fmi2SetupExperiment: stopTime = %g is before startTime = %g",
                    stopTime, startTime);
    inst->s.sim.time = startTime;
    inst->s.sim.tolerance_defined = toleranceDefined != fmi2False;
    inst->s.sim.tolerance = toleranceDefined ? tolerance : 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    BEGIN(MODE_INSTANTIATED, "fmi2EnterInitializationMode");
    inst->s.mode = MODE_INITIALIZATION;
    simulation_load_start(&inst->s.sim);
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Simulation *sim;
    char problem[256];
    BEGIN(MODE_INITIALIZATION, "fmi2ExitInitializationMode");
    sim = &inst->s.sim;
    if (!check_variables(&sim->variables, problem, sizeof problem))
        return fail(inst, "fmi2ExitInitializationMode: %s", problem);
    simulation_load_start(sim);
    inst->s.mode = inst->model_exchange ? MODE_EVENT : MODE_STEP_COMPLETE;
    model_observe(&sim->variables, sim->time, sim->x, sim->memory, model_warning, inst);
    log_message(inst, CATEGORY_logEvents, fmi2OK, "initialized at t = %g s", sim->time);
    return inst->warned ? fmi2Warning : fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    const Simulation *s;
    BEGIN(MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_EVENT | MODE_CONTINUOUS_TIME,
          "fmi2Terminate");
    s = &inst->s.sim;
    inst->s.mode = MODE_TERMINATED;
    log_message(inst, CATEGORY_logEvents, fmi2OK,
                "terminated at t = %g s; solver: %.0f steps, %.0f rejected, %.0f right-hand-side "
                "evaluations in %.0f doStep calls (%.1f per call)", s->time, s->statistics.steps,
                s->statistics.rejected, s->statistics.rhs_evaluations, s->do_steps,
                s->do_steps > 0 ? s->statistics.rhs_evaluations / s->do_steps : 0.0);
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    BEGIN(ALL_MODES, "fmi2Reset");
    set_defaults(&inst->s);
    return fmi2OK;
}

/* ---- get and set ----------------------------------------------------------------------------- */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    double outputs[N_OUTPUTS], derivatives[N_STATES];
    int derivatives_known = 0;
    size_t i;
    BEGIN(MASK_GET, "fmi2GetReal");
    REQUIRE_ARRAYS(vr, nvr, value, "fmi2GetReal");
    if (inst->s.mode == MODE_INITIALIZATION) simulation_load_start(&inst->s.sim);
    model_outputs(&inst->s.sim.variables, inst->s.sim.x, inst->s.sim.input_derivatives, outputs);
    for (i = 0; i < nvr; i++) {
        switch (variable_kind(vr[i])) {
        case KIND_OUTPUT: value[i] = outputs[output_index(vr[i])]; break;
        case KIND_DERIVATIVE:
            if (!derivatives_known)
                model_derivatives(&inst->s.sim.variables, inst->s.sim.x, derivatives);
            derivatives_known = 1;
            value[i] = derivatives[derivative_index(vr[i])];
            break;
        case KIND_INPUT:
        case KIND_PARAMETER: value[i] = *settable_value(&inst->s.sim.variables, vr[i]); break;
        case KIND_UNKNOWN:
            return fail(inst, "fmi2GetReal: unknown value reference %u", (unsigned)vr[i]);
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    size_t i;
    BEGIN(MASK_SET, "fmi2SetReal");
    REQUIRE_ARRAYS(vr, nvr, value, "fmi2SetReal");
    /* check every value first, so that a rejected call changes nothing */
    for (i = 0; i < nvr; i++) {
        const VariableKind kind = variable_kind(vr[i]);
        const char *name = variable_name(vr[i]);
        if (kind == KIND_UNKNOWN)
            return fail(inst, "fmi2SetReal: unknown value reference %u", (unsigned)vr[i]);
        if (kind == KIND_OUTPUT)
            return fail(inst, "fmi2SetReal: %s is an output and cannot be set", name);
        if (kind == KIND_DERIVATIVE)
            return fail(inst, "fmi2SetReal: %s is a state derivative and cannot be set", name);
        if (kind == KIND_PARAMETER && !(inst->s.mode & MASK_SET_PARAMETER))
            return fail(inst, "fmi2SetReal: parameter %s has variability fixed and can only be "
                        "set before fmi2ExitInitializationMode", name);
        if (!isfinite(value[i]))
            return fail(inst, "fmi2SetReal: %s = %g is not finite", name, value[i]);
    }
    for (i = 0; i < nvr; i++) *settable_value(&inst->s.sim.variables, vr[i]) = value[i];
    return fmi2OK;
}

/* This FMU has Real variables only. */
static fmi2Status no_such_variables(fmi2Component c, int allowed_modes, const char *function,
                                    const fmi2ValueReference vr[], size_t nvr,
                                    const void *values) {
    BEGIN(allowed_modes, function);
    REQUIRE_ARRAYS(vr, nvr, values, function);
    if (nvr > 0)
        return fail(inst, "%s: unknown value reference %u (the FMU has Real variables only)",
                    function, (unsigned)vr[0]);
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    return no_such_variables(c, MASK_GET, "fmi2GetInteger", vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    return no_such_variables(c, MASK_GET, "fmi2GetBoolean", vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    return no_such_variables(c, MASK_GET, "fmi2GetString", vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    return no_such_variables(c, MASK_SET, "fmi2SetInteger", vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    return no_such_variables(c, MASK_SET, "fmi2SetBoolean", vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    return no_such_variables(c, MASK_SET, "fmi2SetString", vr, nvr, value);
}

/* ---- stepping -------------------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    SolverStatus status;
    const Simulation *sim;
    char state[64 * N_STATES];
    size_t length = 0;
    double t_end;
    BEGIN(MODE_STEP_COMPLETE, "fmi2DoStep");
    sim = &inst->s.sim;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!isfinite(currentCommunicationPoint) || !isfinite(communicationStepSize))
        return fail(inst, "fmi2DoStep: currentCommunicationPoint = %g and communicationStepSize "
                    "= %g must be finite", currentCommunicationPoint, communicationStepSize);
    if (!(communicationStepSize > 0.0))
        return fail(inst, "fmi2DoStep: communicationStepSize = %g must be positive",
                    communicationStepSize);
    /* the master's clock may differ from ours by rounding (it may add up steps differently) */
    if (fabs(currentCommunicationPoint - sim->time) > 1e-9 * fmax(1.0, fabs(sim->time)))
        return fail(inst, "fmi2DoStep: currentCommunicationPoint = %.17g does not match the "
                    "FMU's time %.17g", currentCommunicationPoint, sim->time);

    t_end = currentCommunicationPoint + communicationStepSize;
    status = simulation_do_step(&inst->s.sim, currentCommunicationPoint, t_end, NULL, model_warning,
                                inst);
    if (status != SOLVER_OK) {
        inst->s.mode = MODE_STEP_FAILED;
#define DESCRIBE_STATE(index, name, vr, unit, derivative_vr) \
        length += (size_t)snprintf(state + length, sizeof state - length, ", " #name " = %g " unit, \
                                   sim->x[index]);
        MODEL_STATES(DESCRIBE_STATE)
        log_message(inst, CATEGORY_logStatusDiscard, fmi2Discard,
                    "fmi2DoStep from t = %.17g s to %.17g s: %s at t = %.17g s (step size %g s%s); "
                    "the state stays at that time, see fmi2GetRealStatus(fmi2LastSuccessfulTime)",
                    currentCommunicationPoint, t_end, solver_status_text(status), sim->time,
                    sim->solver.h, state);
        return fmi2Discard;
    }
    return inst->warned ? fmi2Warning : fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    /* doStep is synchronous: there is never a step in progress to cancel */
    BEGIN(MASK_NONE, "fmi2CancelStep");
    return fmi2Error;
}

static fmi2Status status_not_available(Instance *inst, const char *function, int kind) {
    log_message(inst, CATEGORY_logStatusDiscard, fmi2Discard,
                "%s: status kind %d is not provided (doStep is synchronous)", function, kind);
    return fmi2Discard;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    BEGIN(MASK_STATUS, "fmi2GetStatus");
    REQUIRE_POINTER(value, "fmi2GetStatus");
    return status_not_available(inst, "fmi2GetStatus", (int)s);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    BEGIN(MASK_STATUS, "fmi2GetRealStatus");
    REQUIRE_POINTER(value, "fmi2GetRealStatus");
    if (s != fmi2LastSuccessfulTime) return status_not_available(inst, "fmi2GetRealStatus", s);
    *value = inst->s.sim.time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    BEGIN(MASK_STATUS, "fmi2GetIntegerStatus");
    REQUIRE_POINTER(value, "fmi2GetIntegerStatus");
    return status_not_available(inst, "fmi2GetIntegerStatus", (int)s);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    BEGIN(MASK_STATUS, "fmi2GetBooleanStatus");
    REQUIRE_POINTER(value, "fmi2GetBooleanStatus");
    if (s != fmi2Terminated) return status_not_available(inst, "fmi2GetBooleanStatus", s);
    *value = fmi2False; /* the FMU never asks to end the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    BEGIN(MASK_STATUS, "fmi2GetStringStatus");
    REQUIRE_POINTER(value, "fmi2GetStringStatus");
    return status_not_available(inst, "fmi2GetStringStatus", (int)s);
}

/* ---- unsupported capabilities (declared false in the model description) --------------------- */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    BEGIN(MASK_GET, "fmi2GetDirectionalDerivative");
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown,
        (void)dvUnknown;
    return fail(inst, "fmi2GetDirectionalDerivative: not supported "
                "(providesDirectionalDerivative = false)");
}

/* canInterpolateInputs = true: first derivatives of the inputs, a first-order hold over the
   following doSteps until set again (0 holds the input). Co-simulation only. */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    size_t i;
    BEGIN(MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE,
          "fmi2SetRealInputDerivatives");
    if (inst->model_exchange)
        return fail(inst, "fmi2SetRealInputDerivatives: a co-simulation function, and this "
                    "instance is for model exchange");
    REQUIRE_ARRAYS(vr, nvr, value, "fmi2SetRealInputDerivatives");
    if (nvr > 0 && !order)
        return fail(inst, "fmi2SetRealInputDerivatives: argument order is NULL");
    /* check every value first, so that a rejected call changes nothing */
    for (i = 0; i < nvr; i++) {
        if (input_index(vr[i]) < 0)
            return fail(inst, "fmi2SetRealInputDerivatives: not supported for %s (value "
                        "reference %u): only inputs have derivatives", variable_name(vr[i]),
                        (unsigned)vr[i]);
        if (order[i] != 1)
            return fail(inst, "fmi2SetRealInputDerivatives: order %d of %s not supported (first "
                        "derivatives only)", (int)order[i], variable_name(vr[i]));
        if (!isfinite(value[i]))
            return fail(inst, "fmi2SetRealInputDerivatives: d%s/dt = %g is not finite",
                        variable_name(vr[i]), value[i]);
    }
    for (i = 0; i < nvr; i++) inst->s.sim.input_derivatives[input_index(vr[i])] = value[i];
    return fmi2OK;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    BEGIN(MASK_OUTPUT_DERIVATIVES, "fmi2GetRealOutputDerivatives");
    (void)vr, (void)nvr, (void)order, (void)value;
    return fail(inst, "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder "
                "= 0)");
}

/* ---- model exchange ------------------------------------------------------------------------ */

/* begin() for the calls of the model exchange interface only */
static Instance *begin_model_exchange(fmi2Component c, int allowed_modes, const char *function) {
    Instance *inst = begin(c, allowed_modes, function);
    if (inst && !inst->model_exchange) {
        fail(inst, "%s: a model exchange function, and this instance is for co-simulation",
             function);
        return NULL;
    }
    return inst;
}

#define BEGIN_ME(allowed_modes, function) \
    Instance *inst = begin_model_exchange(c, allowed_modes, function); \
    if (!inst) return fmi2Error

#define REQUIRE_COUNT(pointer, n, expected, function) \
    if ((n) != (expected)) \
        return fail(inst, "%s: %lu values asked for, the model has %lu", function, \
                    (unsigned long)(n), (unsigned long)(expected)); \
    REQUIRE_POINTER(pointer, function)

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    BEGIN_ME(MODE_EVENT | MODE_CONTINUOUS_TIME, "fmi2EnterEventMode");
    inst->s.mode = MODE_EVENT;
    return fmi2OK;
}

/* The model has no discrete states and no time events: an event changes nothing (the integrator
   restarts at the switch of the right-hand side that an event indicator found). */
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *fmi2eventInfo) {
    BEGIN_ME(MODE_EVENT, "fmi2NewDiscreteStates");
    REQUIRE_POINTER(fmi2eventInfo, "fmi2NewDiscreteStates");
    fmi2eventInfo->newDiscreteStatesNeeded = fmi2False;
    fmi2eventInfo->terminateSimulation = fmi2False;
    fmi2eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    /* the model's state event (Karnopp's stick: v = 0), as the co-simulation solver applies it */
    fmi2eventInfo->valuesOfContinuousStatesChanged =
        model_apply_state_event(&inst->s.sim.variables, inst->s.sim.x) ? fmi2True : fmi2False;
    fmi2eventInfo->nextEventTimeDefined = fmi2False;
    fmi2eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    BEGIN_ME(MODE_EVENT, "fmi2EnterContinuousTimeMode");
    inst->s.mode = MODE_CONTINUOUS_TIME;
    return fmi2OK;
}

/* The model's per-step observer runs here, after each step the importer's integrator accepted. */
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c,
                                       fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation) {
    Simulation *sim;
    BEGIN_ME(MODE_CONTINUOUS_TIME, "fmi2CompletedIntegratorStep");
    REQUIRE_POINTER(enterEventMode, "fmi2CompletedIntegratorStep");
    REQUIRE_POINTER(terminateSimulation, "fmi2CompletedIntegratorStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    sim = &inst->s.sim;
    model_observe(&sim->variables, sim->time, sim->x, sim->memory, model_warning, inst);
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return inst->warned ? fmi2Warning : fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    BEGIN_ME(MODE_EVENT | MODE_CONTINUOUS_TIME, "fmi2SetTime");
    if (!isfinite(time)) return fail(inst, "fmi2SetTime: time = %g is not finite", time);
    inst->s.sim.time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    size_t i;
    BEGIN_ME(MODE_CONTINUOUS_TIME, "fmi2SetContinuousStates");
    REQUIRE_COUNT(x, nx, N_STATES, "fmi2SetContinuousStates");
    for (i = 0; i < nx; i++)
        if (!isfinite(x[i]))
            return fail(inst, "fmi2SetContinuousStates: state %lu = %g is not finite",
                        (unsigned long)i, x[i]);
    for (i = 0; i < nx; i++) inst->s.sim.x[i] = x[i];
    return fmi2OK;
}

#define MASK_ME_GET (MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED \
                     | MODE_ERROR)

/* fmi2Discard where the state is outside the model's range (the integrator should retry a
   smaller step). */
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    size_t i;
    BEGIN_ME(MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED | MODE_ERROR,
             "fmi2GetDerivatives");
    REQUIRE_COUNT(derivatives, nx, N_STATES, "fmi2GetDerivatives");
    model_derivatives(&inst->s.sim.variables, inst->s.sim.x, derivatives);
    for (i = 0; i < nx; i++) {
        if (!isfinite(derivatives[i])) {
            log_message(inst, CATEGORY_logStatusDiscard, fmi2Discard,
                        "fmi2GetDerivatives at t = %.17g s: the state is outside the model's "
                        "range (a derivative is not finite)", inst->s.sim.time);
            return fmi2Discard;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    BEGIN_ME(MASK_ME_GET, "fmi2GetEventIndicators");
    REQUIRE_COUNT(eventIndicators, ni, N_EVENT_INDICATORS, "fmi2GetEventIndicators");
    if (inst->s.mode == MODE_INITIALIZATION) simulation_load_start(&inst->s.sim);
    model_event_indicators(&inst->s.sim.variables, inst->s.sim.x, eventIndicators);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    size_t i;
    BEGIN_ME(MASK_ME_GET, "fmi2GetContinuousStates");
    REQUIRE_COUNT(x, nx, N_STATES, "fmi2GetContinuousStates");
    if (inst->s.mode == MODE_INITIALIZATION) simulation_load_start(&inst->s.sim);
    for (i = 0; i < nx; i++) x[i] = inst->s.sim.x[i];
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    BEGIN_ME(MODE_INSTANTIATED | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED | MODE_ERROR,
             "fmi2GetNominalsOfContinuousStates");
    REQUIRE_COUNT(x_nominal, nx, N_STATES, "fmi2GetNominalsOfContinuousStates");
    model_state_scales(&inst->s.sim.variables, x_nominal);
    return fmi2OK;
}

/* ---- FMU states ---------------------------------------------------------------------------- */

static StoredState *stored_state(Instance *inst, fmi2FMUstate state, const char *function) {
    StoredState *stored;
    if (!state) {
        fail(inst, "%s: FMUstate is NULL", function);
        return NULL;
    }
    for (stored = inst->states; stored; stored = stored->next)
        if ((fmi2FMUstate)stored == state) return stored;
    fail(inst, "%s: FMUstate is not a live state of this instance (freed, foreign or another "
         "instance's)", function);
    return NULL;
}

/* A new stored state, or *state itself to be overwritten. */
static StoredState *state_for_writing(Instance *inst, fmi2FMUstate *state, const char *function) {
    StoredState *stored;
    if (*state) return stored_state(inst, *state, function);
    stored = (StoredState *)inst->callbacks.allocateMemory(1, sizeof(StoredState));
    if (!stored) {
        fail(inst, "%s: out of memory", function);
        return NULL;
    }
    stored->next = inst->states;
    inst->states = stored;
    *state = stored;
    return stored;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    StoredState *stored;
    BEGIN(ALL_MODES, "fmi2GetFMUstate");
    REQUIRE_POINTER(FMUstate, "fmi2GetFMUstate");
    stored = state_for_writing(inst, FMUstate, "fmi2GetFMUstate");
    if (!stored) return fmi2Error;
    stored->s = inst->s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    StoredState *stored;
    BEGIN(ALL_MODES, "fmi2SetFMUstate");
    stored = stored_state(inst, FMUstate, "fmi2SetFMUstate");
    if (!stored) return fmi2Error;
    inst->s = stored->s;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    StoredState **link;
    BEGIN(ALL_MODES, "fmi2FreeFMUstate");
    REQUIRE_POINTER(FMUstate, "fmi2FreeFMUstate");
    if (!*FMUstate) return fmi2OK;
    for (link = &inst->states; *link; link = &(*link)->next) {
        if ((fmi2FMUstate)*link == *FMUstate) {
            StoredState *stored = *link;
            *link = stored->next;
            inst->callbacks.freeMemory(stored);
            *FMUstate = NULL;
            return fmi2OK;
        }
    }
    return fail(inst, "fmi2FreeFMUstate: FMUstate is not a live state of this instance (freed, "
                "foreign or another instance's)");
}

/* Serialized layout (native byte order, so for the same platform): magic, format version, total
   size, hash of the GUID (which names the model), the fields of SimulationState one by one,
   FNV-1a checksum of all the bytes before it. Values only, no pointers: it restores in another
   process. */
static const char SERIAL_MAGIC[8] = "fmi2FMU";
#define SERIAL_VERSION 2u

typedef struct {
    unsigned char *out;      /* NULL: only count the bytes */
    const unsigned char *in; /* non-NULL: read instead of write */
    size_t position;
} Stream;

static void transfer(Stream *st, void *value, size_t n) {
    if (st->in) memcpy(value, st->in + st->position, n);
    else if (st->out) memcpy(st->out + st->position, value, n);
    st->position += n;
}

static void transfer_double(Stream *st, double *value) { transfer(st, value, sizeof *value); }

static void transfer_int(Stream *st, int *value) {
    int32_t v = (int32_t)*value;
    transfer(st, &v, sizeof v);
    *value = (int)v;
}

static void transfer_state(Stream *st, SimulationState *state) {
    Simulation *s = &state->sim;
    int i;
    transfer_int(st, &state->mode);
    transfer_double(st, &s->time);
    for (i = 0; i < N_STATES; i++) transfer_double(st, &s->x[i]);
#define TRANSFER_INPUT(name, vr, start) transfer_double(st, &s->variables.name);
#define TRANSFER_PARAMETER(name, vr, start, check) transfer_double(st, &s->variables.name);
    MODEL_INPUTS(TRANSFER_INPUT)
    MODEL_PARAMETERS(TRANSFER_PARAMETER)
    transfer_int(st, &s->tolerance_defined);
    transfer_double(st, &s->tolerance);
    transfer_double(st, &s->solver.h);
    transfer_double(st, &s->solver.error_previous);
    transfer_double(st, &s->statistics.steps);
    transfer_double(st, &s->statistics.rejected);
    transfer_double(st, &s->statistics.rhs_evaluations);
    transfer_double(st, &s->do_steps);
    for (i = 0; i < MODEL_N_MEMORY; i++) transfer_int(st, &s->memory[i]);
    for (i = 0; i < N_INPUTS; i++) transfer_double(st, &s->input_derivatives[i]);
}

static uint64_t fnv1a(const unsigned char *bytes, size_t n) {
    uint64_t hash = 14695981039346656037ULL;
    size_t i;
    for (i = 0; i < n; i++) hash = (hash ^ bytes[i]) * 1099511628211ULL;
    return hash;
}

#define SERIAL_HEADER_SIZE (sizeof SERIAL_MAGIC + 2 * sizeof(uint32_t) + sizeof(uint64_t))

static size_t serialized_size(void) {
    SimulationState dummy;
    Stream st = { NULL, NULL, SERIAL_HEADER_SIZE };
    memset(&dummy, 0, sizeof dummy);
    transfer_state(&st, &dummy);
    return st.position + sizeof(uint64_t);
}

static uint64_t guid_hash(void) {
    return fnv1a((const unsigned char *)MODEL_GUID, strlen(MODEL_GUID));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    BEGIN(ALL_MODES, "fmi2SerializedFMUstateSize");
    REQUIRE_POINTER(size, "fmi2SerializedFMUstateSize");
    if (!stored_state(inst, FMUstate, "fmi2SerializedFMUstateSize")) return fmi2Error;
    *size = serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
    const size_t needed = serialized_size();
    StoredState *stored;
    unsigned char *out = (unsigned char *)serializedState;
    uint32_t version = SERIAL_VERSION, total = (uint32_t)needed;
    uint64_t hash = guid_hash(), checksum;
    Stream st;
    BEGIN(ALL_MODES, "fmi2SerializeFMUstate");
    REQUIRE_POINTER(serializedState, "fmi2SerializeFMUstate");
    stored = stored_state(inst, FMUstate, "fmi2SerializeFMUstate");
    if (!stored) return fmi2Error;
    if (size < needed)
        return fail(inst, "fmi2SerializeFMUstate: buffer of %lu bytes is too small (%lu needed)",
                    (unsigned long)size, (unsigned long)needed);
    st.out = out;
    st.in = NULL;
    st.position = 0;
    transfer(&st, (void *)SERIAL_MAGIC, sizeof SERIAL_MAGIC);
    transfer(&st, &version, sizeof version);
    transfer(&st, &total, sizeof total);
    transfer(&st, &hash, sizeof hash);
    transfer_state(&st, &stored->s);
    checksum = fnv1a(out, st.position);
    transfer(&st, &checksum, sizeof checksum);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    const size_t needed = serialized_size();
    const unsigned char *in = (const unsigned char *)serializedState;
    char magic[sizeof SERIAL_MAGIC];
    uint32_t version, total;
    uint64_t hash, checksum;
    SimulationState s;
    StoredState *stored;
    Stream st;
    BEGIN(ALL_MODES, "fmi2DeSerializeFMUstate");
    REQUIRE_POINTER(serializedState, "fmi2DeSerializeFMUstate");
    REQUIRE_POINTER(FMUstate, "fmi2DeSerializeFMUstate");
    if (size != needed)
        return fail(inst, "fmi2DeSerializeFMUstate: %lu bytes given, a serialized state of this "
                    "FMU has %lu (truncated or foreign)", (unsigned long)size,
                    (unsigned long)needed);
    st.out = NULL;
    st.in = in;
    st.position = 0;
    transfer(&st, magic, sizeof magic);
    transfer(&st, &version, sizeof version);
    transfer(&st, &total, sizeof total);
    transfer(&st, &hash, sizeof hash);
    if (memcmp(magic, SERIAL_MAGIC, sizeof magic) != 0 || version != SERIAL_VERSION
        || total != needed || hash != guid_hash())
        return fail(inst, "fmi2DeSerializeFMUstate: not a serialized state of this FMU "
                    "(guid " MODEL_GUID ", format %u)", SERIAL_VERSION);
    memset(&s, 0, sizeof s);
    transfer_state(&st, &s);
    memcpy(&checksum, in + st.position, sizeof checksum);
    if (checksum != fnv1a(in, st.position))
        return fail(inst, "fmi2DeSerializeFMUstate: checksum mismatch (corrupted state)");
    if (!(s.mode & (inst->model_exchange ? ME_MODES : CS_MODES)) || (s.mode & (s.mode - 1)))
        return fail(inst, "fmi2DeSerializeFMUstate: invalid state-machine state %d for %s", s.mode,
                    inst->model_exchange ? "model exchange" : "co-simulation");
    stored = state_for_writing(inst, FMUstate, "fmi2DeSerializeFMUstate");
    if (!stored) return fmi2Error;
    stored->s = s;
    return fmi2OK;
}
