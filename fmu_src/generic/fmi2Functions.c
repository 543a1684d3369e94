/* FMI 2.0 API for model exchange and co-simulation, generic as the Reference FMUs'
 * src/fmi2Functions.c: the FMI 2.0 layer over instance.c (the instance, logging, the check of a
 * call's allowed modes, the calls both FMI versions share) and fmu_state.c (FMU states and their
 * serialization). Its own: the state machines of the standard (sections 3.2.3 and 4.2.4) and
 * their names, instances in the importer's allocateMemory/freeMemory, the logger's message as a
 * printf format, get/set by value reference, doStep (through cosimulation.c), the model exchange
 * calls (states, derivatives, event indicators). It knows the model only through
 * model_interface.h. Every fmi2Error puts the instance into the error state, from which only the
 * calls the standard allows there (get values for debugging, restore a stored FMU state, reset,
 * free) are accepted. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_state.h"
#include "instance.h"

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

/* The instance: instance.h's part, then FMI 2.0's own. */
typedef struct {
    Instance base;
    fmi2CallbackFunctions callbacks;
} Fmi2Instance;

/* The logger's message argument is a printf format (FMI 2.0 section 2.1.5), and a message may
   quote the importer's text (an unknown log category, say): every '%' goes out as "%%". */
static void deliver(Instance *inst, int status, const char *category, const char *message) {
    const fmi2CallbackFunctions *callbacks = &((Fmi2Instance *)inst)->callbacks;
    char escaped[2 * INSTANCE_MESSAGE_SIZE];
    size_t i, j = 0;
    for (i = 0; message[i]; i++) {
        if (message[i] == '%') escaped[j++] = '%';
        escaped[j++] = message[i];
    }
    escaped[j] = '\0';
    callbacks->logger(callbacks->componentEnvironment, inst->name, (fmi2Status)status, category,
                      escaped);
}

static const InstanceVersion FMI2 = {
    .deliver = deliver,
    .mode_name = mode_name,
    .status_ok = fmi2OK,
    .status_warning = fmi2Warning,
    .status_discard = fmi2Discard,
    .status_error = fmi2Error,
    .mode_instantiated = MODE_INSTANTIATED,
    .mode_initialization = MODE_INITIALIZATION,
    .mode_error = MODE_ERROR,
    .model_exchange_modes = ME_MODES,
    .co_simulation_modes = CS_MODES,
    .log_all_enables_every_category = 1,
    .state_argument = "FMUstate",
    .serial_magic = "fmi2FMU",
    .foreign_state_note = "guid " MODEL_GUID ", format " FMU_STATE_TEXT(FMU_STATE_SERIAL_FORMAT),
    .type_names = { "Real", "Integer", "Boolean", "Enumeration" },
    .type_functions = { "fmi2GetReal and fmi2SetReal", "fmi2GetInteger and fmi2SetInteger",
                        "fmi2GetBoolean and fmi2SetBoolean", "fmi2GetInteger and fmi2SetInteger" },
};

/* fmi2GetInteger and fmi2SetInteger serve FMI 2.0's Integer and Enumeration variables. */
#define INTEGER_TYPES (TYPE_MASK(TYPE_INTEGER) | TYPE_MASK(TYPE_ENUMERATION))

/* Every FMI 2.0 call on an instance (instance.h, instance_enter): the public function counts the
   call around its body name##_call. */
#define FMI2_CALL(name, handle, parameters, arguments) \
    static fmi2Status name##_call parameters; \
    fmi2Status name parameters { \
        void *entered = instance_enter(handle); \
        return (fmi2Status)instance_leave(entered, name##_call arguments); \
    } \
    static fmi2Status name##_call parameters

#define BEGIN(allowed_modes, function) \
    Instance *inst = instance_begin(c, allowed_modes, function); \
    if (!inst) return fmi2Error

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
    (void)fmuResourceLocation;
    (void)visible;

    if (!functions) return NULL;
    if (!instanceName || !instanceName[0]) problem = "instanceName is NULL or empty";
    else if (fmuType != fmi2CoSimulation && fmuType != fmi2ModelExchange)
        problem = "fmuType must be fmi2ModelExchange or fmi2CoSimulation";
    else if (fmuType == fmi2ModelExchange && !MODEL_PROVIDES_MODEL_EXCHANGE)
        problem = "the model offers co-simulation only (its model description has no "
                  "ModelExchange)";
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

    inst = instance_new(&FMI2, sizeof(Fmi2Instance), functions->allocateMemory,
                        functions->freeMemory, instanceName, fmuType == fmi2ModelExchange,
                        functions->logger != NULL, loggingOn);
    if (inst) ((Fmi2Instance *)inst)->callbacks = *functions;
    return inst;
}

/* (from inside one of the FMU's calls, i.e. from a callback: when that call returns) */
void fmi2FreeInstance(fmi2Component c) { instance_request_free(c); }

FMI2_CALL(fmi2SetDebugLogging, c,
          (fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
           const fmi2String categories[]),
          (c, loggingOn, nCategories, categories)) {
    BEGIN(ALL_MODES, "fmi2SetDebugLogging");
    if (nCategories > 0 && !categories)
        return fail(inst, "fmi2SetDebugLogging: categories is NULL for %lu categories",
                    (unsigned long)nCategories);
    if (nCategories == 0) {
        inst->logging_on = loggingOn && inst->has_logger;
        instance_switch_all_categories(inst, 1);
        return fmi2OK;
    }
    if (loggingOn) {
        inst->logging_on = inst->has_logger;
        instance_switch_all_categories(inst, 0);
    }
    return instance_switch_categories(inst, nCategories, categories, loggingOn != fmi2False,
                                      "fmi2SetDebugLogging");
}

FMI2_CALL(fmi2SetupExperiment, c,
          (fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
           fmi2Boolean stopTimeDefined, fmi2Real stopTime),
          (c, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime)) {
    BEGIN(MODE_INSTANTIATED, "fmi2SetupExperiment");
    return instance_setup_experiment(inst, toleranceDefined, tolerance, startTime,
                                     stopTimeDefined, stopTime, "fmi2SetupExperiment");
}

FMI2_CALL(fmi2EnterInitializationMode, c, (fmi2Component c), (c)) {
    BEGIN(MODE_INSTANTIATED, "fmi2EnterInitializationMode");
    inst->mode = MODE_INITIALIZATION;
    simulation_load_start(&inst->sim);
    return fmi2OK;
}

FMI2_CALL(fmi2ExitInitializationMode, c, (fmi2Component c), (c)) {
    BEGIN(MODE_INITIALIZATION, "fmi2ExitInitializationMode");
    return instance_exit_initialization(
        inst, inst->model_exchange ? MODE_EVENT : MODE_STEP_COMPLETE, "fmi2ExitInitializationMode");
}

FMI2_CALL(fmi2Terminate, c, (fmi2Component c), (c)) {
    const Simulation *s;
    BEGIN(MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_EVENT | MODE_CONTINUOUS_TIME,
          "fmi2Terminate");
    s = &inst->sim;
    inst->mode = MODE_TERMINATED;
    log_message(inst, CATEGORY_logEvents, fmi2OK,
                "terminated at t = %g s; solver: %.0f steps, %.0f rejected, %.0f right-hand-side "
                "evaluations in %.0f doStep calls (%.1f per call)", s->time, s->statistics.steps,
                s->statistics.rejected, s->statistics.rhs_evaluations, s->do_steps,
                s->do_steps > 0 ? s->statistics.rhs_evaluations / s->do_steps : 0.0);
    return fmi2OK;
}

FMI2_CALL(fmi2Reset, c, (fmi2Component c), (c)) {
    BEGIN(ALL_MODES, "fmi2Reset");
    instance_reset(inst);
    return fmi2OK;
}

/* ---- get and set ----------------------------------------------------------------------------- */

FMI2_CALL(fmi2GetReal, c,
          (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]),
          (c, vr, nvr, value)) {
    double outputs[OUTPUTS_LENGTH], derivatives[STATES_LENGTH];
    int derivatives_known = 0;
    size_t i;
    BEGIN(MASK_GET, "fmi2GetReal");
    REQUIRE_ARRAYS(vr, nvr, value, "fmi2GetReal");
    if (inst->mode == MODE_INITIALIZATION) simulation_load_start(&inst->sim);
    simulation_outputs(&inst->sim, inst->sim.input_derivatives, outputs);
    for (i = 0; i < nvr; i++) {
        switch (variable_kind(vr[i])) {
        case KIND_OUTPUT: value[i] = outputs[output_index(vr[i])]; break;
        case KIND_DERIVATIVE:
            if (!derivatives_known) simulation_derivatives(&inst->sim, derivatives);
            derivatives_known = 1;
            value[i] = derivatives[derivative_index(vr[i])];
            break;
        case KIND_PARAMETER:
            if (!instance_has_type(inst, vr[i], TYPE_MASK(TYPE_REAL), "fmi2GetReal"))
                return fmi2Error;
            value[i] = *settable_value(&inst->sim.variables, vr[i]);
            break;
        case KIND_INPUT: value[i] = *settable_value(&inst->sim.variables, vr[i]); break;
        case KIND_UNKNOWN:
            return fail(inst, "fmi2GetReal: unknown value reference %u", (unsigned)vr[i]);
        }
    }
    return fmi2OK;
}

FMI2_CALL(fmi2SetReal, c,
          (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]),
          (c, vr, nvr, value)) {
    size_t i;
    BEGIN(MASK_SET, "fmi2SetReal");
    REQUIRE_ARRAYS(vr, nvr, value, "fmi2SetReal");
    /* check every value first, so that a rejected call changes nothing */
    for (i = 0; i < nvr; i++) {
        const VariableKind kind = variable_kind(vr[i]);
        if (kind == KIND_UNKNOWN)
            return fail(inst, "fmi2SetReal: unknown value reference %u", (unsigned)vr[i]);
        if (kind == KIND_OUTPUT)
            return fail(inst, "fmi2SetReal: %s is an output and cannot be set",
                        variable_name(vr[i]));
        if (kind == KIND_DERIVATIVE)
            return fail(inst, "fmi2SetReal: %s is a state derivative and cannot be set",
                        variable_name(vr[i]));
        /* (a known variable: instance_has_type refuses it, with its message, when not Real) */
        if (variable_type(vr[i]) != TYPE_REAL
            && !instance_has_type(inst, vr[i], TYPE_MASK(TYPE_REAL), "fmi2SetReal"))
            return fmi2Error;
        if (kind == KIND_PARAMETER && !(inst->mode & MASK_SET_PARAMETER))
            return fail(inst, "fmi2SetReal: parameter %s has variability fixed and can only be "
                        "set before fmi2ExitInitializationMode", variable_name(vr[i]));
        if (!isfinite(value[i]))
            return fail(inst, "fmi2SetReal: %s = %g is not finite", variable_name(vr[i]),
                        value[i]);
    }
    for (i = 0; i < nvr; i++) *settable_value(&inst->sim.variables, vr[i]) = value[i];
    return fmi2OK;
}

/* The discrete parameters (the model's Integer, Boolean and Enumeration variables). */
static fmi2Status get_discrete(fmi2Component c, int types, const char *function,
                               const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    size_t i;
    BEGIN(MASK_GET, function);
    REQUIRE_ARRAYS(vr, nvr, value, function);
    for (i = 0; i < nvr; i++) {
        if (!instance_has_type(inst, vr[i], types, function)) return fmi2Error;
        value[i] = *settable_discrete(&inst->sim.variables, vr[i]);
    }
    return fmi2OK;
}

/* (fmi2Boolean is an fmi2Integer; a Boolean is stored as 0 or 1, anything but fmi2False true) */
static fmi2Status set_discrete(fmi2Component c, int types, const char *function,
                               const fmi2ValueReference vr[], size_t nvr,
                               const fmi2Integer value[]) {
    size_t i;
    BEGIN(MASK_SET, function);
    REQUIRE_ARRAYS(vr, nvr, value, function);
    /* check every value first, so that a rejected call changes nothing */
    for (i = 0; i < nvr; i++) {
        const long long given = types == TYPE_MASK(TYPE_BOOLEAN) ? value[i] != fmi2False
                                                                  : value[i];
        if (!instance_has_type(inst, vr[i], types, function)) return fmi2Error;
        if (instance_check_discrete_set(inst, vr[i], given, MASK_SET_PARAMETER,
                                        "fmi2ExitInitializationMode", function) != fmi2OK)
            return fmi2Error;
    }
    for (i = 0; i < nvr; i++)
        *settable_discrete(&inst->sim.variables, vr[i])
            = types == TYPE_MASK(TYPE_BOOLEAN) ? value[i] != fmi2False : value[i];
    return fmi2OK;
}

/* The FMU has no String variables: any value reference is unknown or of another type. */
static fmi2Status no_such_variables(fmi2Component c, int allowed_modes, const char *function,
                                    const fmi2ValueReference vr[], size_t nvr,
                                    const void *values) {
    BEGIN(allowed_modes, function);
    REQUIRE_ARRAYS(vr, nvr, values, function);
    if (nvr > 0 && !instance_has_type(inst, vr[0], 0, function)) return fmi2Error;
    return fmi2OK;
}

FMI2_CALL(fmi2GetInteger, c,
          (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]),
          (c, vr, nvr, value)) {
    return get_discrete(c, INTEGER_TYPES, "fmi2GetInteger", vr, nvr, value);
}

FMI2_CALL(fmi2GetBoolean, c,
          (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]),
          (c, vr, nvr, value)) {
    return get_discrete(c, TYPE_MASK(TYPE_BOOLEAN), "fmi2GetBoolean", vr, nvr, value);
}

FMI2_CALL(fmi2GetString, c,
          (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]),
          (c, vr, nvr, value)) {
    return no_such_variables(c, MASK_GET, "fmi2GetString", vr, nvr, value);
}

FMI2_CALL(fmi2SetInteger, c,
          (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]),
          (c, vr, nvr, value)) {
    return set_discrete(c, INTEGER_TYPES, "fmi2SetInteger", vr, nvr, value);
}

FMI2_CALL(fmi2SetBoolean, c,
          (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]),
          (c, vr, nvr, value)) {
    return set_discrete(c, TYPE_MASK(TYPE_BOOLEAN), "fmi2SetBoolean", vr, nvr, value);
}

FMI2_CALL(fmi2SetString, c,
          (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]),
          (c, vr, nvr, value)) {
    return no_such_variables(c, MASK_SET, "fmi2SetString", vr, nvr, value);
}

/* ---- stepping -------------------------------------------------------------------------------- */

FMI2_CALL(fmi2DoStep, c,
          (fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
           fmi2Boolean noSetFMUStatePriorToCurrentPoint),
          (c, currentCommunicationPoint, communicationStepSize, noSetFMUStatePriorToCurrentPoint)) {
    SolverStatus status;
    const Simulation *sim;
    char state[64 * STATES_LENGTH];
    size_t length = 0;
    double t_end;
    BEGIN(MODE_STEP_COMPLETE, "fmi2DoStep");
    sim = &inst->sim;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (instance_check_step(inst, currentCommunicationPoint, communicationStepSize, "fmi2DoStep")
        != fmi2OK)
        return fmi2Error;
    t_end = currentCommunicationPoint + communicationStepSize;
    status = simulation_do_step(&inst->sim, currentCommunicationPoint, t_end, NULL, model_warning,
                                inst);
    if (status != SOLVER_OK) {
        inst->mode = MODE_STEP_FAILED;
        state[0] = '\0';
#define DESCRIBE_STATE(index, name, vr, unit, derivative_vr) \
        length += (size_t)snprintf(state + length, sizeof state - length, \
                                   ", " #name " = %g " unit, sim->x[index]);
        MODEL_STATES(DESCRIBE_STATE)
        (void)length; /* (a model without continuous states) */
        log_message(inst, CATEGORY_logStatusDiscard, fmi2Discard,
                    "fmi2DoStep from t = %.17g s to %.17g s: %s at t = %.17g s (step size %g s%s); "
                    "the state stays at that time, see fmi2GetRealStatus(fmi2LastSuccessfulTime)",
                    currentCommunicationPoint, t_end, solver_status_text(status), sim->time,
                    sim->solver.h, state);
        return fmi2Discard;
    }
    return inst->warned ? fmi2Warning : fmi2OK;
}

FMI2_CALL(fmi2CancelStep, c, (fmi2Component c), (c)) {
    /* doStep is synchronous: there is never a step in progress to cancel */
    BEGIN(MASK_NONE, "fmi2CancelStep");
    return fmi2Error;
}

static fmi2Status status_not_available(Instance *inst, const char *function, int kind) {
    log_message(inst, CATEGORY_logStatusDiscard, fmi2Discard,
                "%s: status kind %d is not provided (doStep is synchronous)", function, kind);
    return fmi2Discard;
}

FMI2_CALL(fmi2GetStatus, c,
          (fmi2Component c, const fmi2StatusKind s, fmi2Status *value),
          (c, s, value)) {
    BEGIN(MASK_STATUS, "fmi2GetStatus");
    REQUIRE_POINTER(value, "fmi2GetStatus");
    return status_not_available(inst, "fmi2GetStatus", (int)s);
}

FMI2_CALL(fmi2GetRealStatus, c,
          (fmi2Component c, const fmi2StatusKind s, fmi2Real *value),
          (c, s, value)) {
    BEGIN(MASK_STATUS, "fmi2GetRealStatus");
    REQUIRE_POINTER(value, "fmi2GetRealStatus");
    if (s != fmi2LastSuccessfulTime) return status_not_available(inst, "fmi2GetRealStatus", s);
    *value = inst->sim.time;
    return fmi2OK;
}

FMI2_CALL(fmi2GetIntegerStatus, c,
          (fmi2Component c, const fmi2StatusKind s, fmi2Integer *value),
          (c, s, value)) {
    BEGIN(MASK_STATUS, "fmi2GetIntegerStatus");
    REQUIRE_POINTER(value, "fmi2GetIntegerStatus");
    return status_not_available(inst, "fmi2GetIntegerStatus", (int)s);
}

FMI2_CALL(fmi2GetBooleanStatus, c,
          (fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value),
          (c, s, value)) {
    BEGIN(MASK_STATUS, "fmi2GetBooleanStatus");
    REQUIRE_POINTER(value, "fmi2GetBooleanStatus");
    if (s != fmi2Terminated) return status_not_available(inst, "fmi2GetBooleanStatus", s);
    *value = fmi2False; /* the FMU never asks to end the simulation */
    return fmi2OK;
}

FMI2_CALL(fmi2GetStringStatus, c,
          (fmi2Component c, const fmi2StatusKind s, fmi2String *value),
          (c, s, value)) {
    BEGIN(MASK_STATUS, "fmi2GetStringStatus");
    REQUIRE_POINTER(value, "fmi2GetStringStatus");
    return status_not_available(inst, "fmi2GetStringStatus", (int)s);
}

/* ---- unsupported capabilities (declared false in the model description) --------------------- */

FMI2_CALL(fmi2GetDirectionalDerivative, c,
          (fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
           const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real dvKnown[],
           fmi2Real dvUnknown[]),
          (c, vUnknown_ref, nUnknown, vKnown_ref, nKnown, dvKnown, dvUnknown)) {
    BEGIN(MASK_GET, "fmi2GetDirectionalDerivative");
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown,
        (void)dvUnknown;
    return fail(inst, "fmi2GetDirectionalDerivative: not supported "
                "(providesDirectionalDerivative = false)");
}

/* canInterpolateInputs = true: first derivatives of the inputs, a first-order hold over the
   following doSteps until set again (0 holds the input). Co-simulation only. */
FMI2_CALL(fmi2SetRealInputDerivatives, c,
          (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[],
           const fmi2Real value[]),
          (c, vr, nvr, order, value)) {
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
    for (i = 0; i < nvr; i++) inst->sim.input_derivatives[input_index(vr[i])] = value[i];
    return fmi2OK;
}

FMI2_CALL(fmi2GetRealOutputDerivatives, c,
          (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[],
           fmi2Real value[]),
          (c, vr, nvr, order, value)) {
    BEGIN(MASK_OUTPUT_DERIVATIVES, "fmi2GetRealOutputDerivatives");
    (void)vr, (void)nvr, (void)order, (void)value;
    return fail(inst, "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder "
                "= 0)");
}

/* ---- model exchange ------------------------------------------------------------------------ */

#define BEGIN_ME(allowed_modes, function) \
    Instance *inst = instance_begin_model_exchange(c, allowed_modes, function); \
    if (!inst) return fmi2Error

FMI2_CALL(fmi2EnterEventMode, c, (fmi2Component c), (c)) {
    BEGIN_ME(MODE_EVENT | MODE_CONTINUOUS_TIME, "fmi2EnterEventMode");
    inst->mode = MODE_EVENT;
    return fmi2OK;
}

/* Model exchange has no discrete states (a model that samples offers co-simulation only) and no
   time events: an event changes the continuous state only where the model's state event says so;
   otherwise the integrator restarts at the switch of the right-hand side that an event indicator
   found. */
FMI2_CALL(fmi2NewDiscreteStates, c,
          (fmi2Component c, fmi2EventInfo *fmi2eventInfo),
          (c, fmi2eventInfo)) {
    BEGIN_ME(MODE_EVENT, "fmi2NewDiscreteStates");
    REQUIRE_POINTER(fmi2eventInfo, "fmi2NewDiscreteStates");
    fmi2eventInfo->newDiscreteStatesNeeded = fmi2False;
    fmi2eventInfo->terminateSimulation = fmi2False;
    fmi2eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    /* the model's state event, as the co-simulation solver applies it */
    fmi2eventInfo->valuesOfContinuousStatesChanged =
        simulation_apply_state_event(&inst->sim) ? fmi2True : fmi2False;
    fmi2eventInfo->nextEventTimeDefined = fmi2False;
    fmi2eventInfo->nextEventTime = 0.0;
    return fmi2OK;
}

FMI2_CALL(fmi2EnterContinuousTimeMode, c, (fmi2Component c), (c)) {
    BEGIN_ME(MODE_EVENT, "fmi2EnterContinuousTimeMode");
    inst->mode = MODE_CONTINUOUS_TIME;
    return fmi2OK;
}

/* The model's per-step observer runs here, after each step the importer's integrator accepted. */
FMI2_CALL(fmi2CompletedIntegratorStep, c,
          (fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
           fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation),
          (c, noSetFMUStatePriorToCurrentPoint, enterEventMode, terminateSimulation)) {
    BEGIN_ME(MODE_CONTINUOUS_TIME, "fmi2CompletedIntegratorStep");
    REQUIRE_POINTER(enterEventMode, "fmi2CompletedIntegratorStep");
    REQUIRE_POINTER(terminateSimulation, "fmi2CompletedIntegratorStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return instance_observe(inst);
}

FMI2_CALL(fmi2SetTime, c, (fmi2Component c, fmi2Real time), (c, time)) {
    BEGIN_ME(MODE_EVENT | MODE_CONTINUOUS_TIME, "fmi2SetTime");
    return instance_set_time(inst, time, "fmi2SetTime");
}

FMI2_CALL(fmi2SetContinuousStates, c,
          (fmi2Component c, const fmi2Real x[], size_t nx),
          (c, x, nx)) {
    BEGIN_ME(MODE_CONTINUOUS_TIME, "fmi2SetContinuousStates");
    REQUIRE_COUNT(x, nx, N_STATES, "fmi2SetContinuousStates");
    return instance_set_continuous_states(inst, x, "fmi2SetContinuousStates");
}

#define MASK_ME_GET (MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED \
                     | MODE_ERROR)

FMI2_CALL(fmi2GetDerivatives, c,
          (fmi2Component c, fmi2Real derivatives[], size_t nx),
          (c, derivatives, nx)) {
    BEGIN_ME(MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED | MODE_ERROR,
             "fmi2GetDerivatives");
    REQUIRE_COUNT(derivatives, nx, N_STATES, "fmi2GetDerivatives");
    return instance_get_derivatives(inst, derivatives, "fmi2GetDerivatives");
}

FMI2_CALL(fmi2GetEventIndicators, c,
          (fmi2Component c, fmi2Real eventIndicators[], size_t ni),
          (c, eventIndicators, ni)) {
    BEGIN_ME(MASK_ME_GET, "fmi2GetEventIndicators");
    REQUIRE_COUNT(eventIndicators, ni, N_EVENT_INDICATORS, "fmi2GetEventIndicators");
    if (inst->mode == MODE_INITIALIZATION) simulation_load_start(&inst->sim);
    simulation_event_indicators(&inst->sim, eventIndicators);
    return fmi2OK;
}

FMI2_CALL(fmi2GetContinuousStates, c, (fmi2Component c, fmi2Real x[], size_t nx), (c, x, nx)) {
    size_t i;
    BEGIN_ME(MASK_ME_GET, "fmi2GetContinuousStates");
    REQUIRE_COUNT(x, nx, N_STATES, "fmi2GetContinuousStates");
    if (inst->mode == MODE_INITIALIZATION) simulation_load_start(&inst->sim);
    for (i = 0; i < nx; i++) x[i] = inst->sim.x[i];
    return fmi2OK;
}

FMI2_CALL(fmi2GetNominalsOfContinuousStates, c,
          (fmi2Component c, fmi2Real x_nominal[], size_t nx),
          (c, x_nominal, nx)) {
    BEGIN_ME(MODE_INSTANTIATED | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED | MODE_ERROR,
             "fmi2GetNominalsOfContinuousStates");
    REQUIRE_COUNT(x_nominal, nx, N_STATES, "fmi2GetNominalsOfContinuousStates");
    model_state_scales(&inst->sim.variables, x_nominal);
    return fmi2OK;
}

/* ---- FMU states ---------------------------------------------------------------------------- */

FMI2_CALL(fmi2GetFMUstate, c, (fmi2Component c, fmi2FMUstate *FMUstate), (c, FMUstate)) {
    BEGIN(ALL_MODES, "fmi2GetFMUstate");
    REQUIRE_POINTER(FMUstate, "fmi2GetFMUstate");
    return fmu_state_get(inst, FMUstate, "fmi2GetFMUstate");
}

FMI2_CALL(fmi2SetFMUstate, c, (fmi2Component c, fmi2FMUstate FMUstate), (c, FMUstate)) {
    BEGIN(ALL_MODES, "fmi2SetFMUstate");
    return fmu_state_set(inst, FMUstate, "fmi2SetFMUstate");
}

FMI2_CALL(fmi2FreeFMUstate, c, (fmi2Component c, fmi2FMUstate *FMUstate), (c, FMUstate)) {
    BEGIN(ALL_MODES, "fmi2FreeFMUstate");
    REQUIRE_POINTER(FMUstate, "fmi2FreeFMUstate");
    return fmu_state_free(inst, FMUstate, "fmi2FreeFMUstate");
}

FMI2_CALL(fmi2SerializedFMUstateSize, c,
          (fmi2Component c, fmi2FMUstate FMUstate, size_t *size),
          (c, FMUstate, size)) {
    BEGIN(ALL_MODES, "fmi2SerializedFMUstateSize");
    REQUIRE_POINTER(size, "fmi2SerializedFMUstateSize");
    return fmu_state_serialized_size(inst, FMUstate, size, "fmi2SerializedFMUstateSize");
}

FMI2_CALL(fmi2SerializeFMUstate, c,
          (fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size),
          (c, FMUstate, serializedState, size)) {
    BEGIN(ALL_MODES, "fmi2SerializeFMUstate");
    REQUIRE_POINTER(serializedState, "fmi2SerializeFMUstate");
    return fmu_state_serialize(inst, FMUstate, (unsigned char *)serializedState, size,
                              "fmi2SerializeFMUstate");
}

FMI2_CALL(fmi2DeSerializeFMUstate, c,
          (fmi2Component c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate *FMUstate),
          (c, serializedState, size, FMUstate)) {
    BEGIN(ALL_MODES, "fmi2DeSerializeFMUstate");
    REQUIRE_POINTER(serializedState, "fmi2DeSerializeFMUstate");
    REQUIRE_POINTER(FMUstate, "fmi2DeSerializeFMUstate");
    return fmu_state_deserialize(inst, (const unsigned char *)serializedState, size, FMUstate,
                                "fmi2DeSerializeFMUstate");
}
