/* FMI 2.0 co-simulation glue of HydraulicCylinderLuGre: instances, the state machine of the
 * standard (section 4.2.4), get/set, doStep with the embedded solver, logging, FMU states.
 * Every fmi2Error puts the instance into the error state, from which only the calls the standard
 * allows there (get values for debugging, restore a stored FMU state, reset, free) are accepted. */
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model.h"
#include "solver.h"

#if defined(__GNUC__)
#define PRINTF_LIKE(format_index, first_argument) \
    __attribute__((format(printf, format_index, first_argument)))
#else
#define PRINTF_LIKE(format_index, first_argument)
#endif

/* An excursion this long is not a step-size problem but a diverging run: stop with fmi2Discard
   (about a second of work at the cost of one Dormand-Prince step). */
#define MAX_STEPS_PER_DO_STEP 1000000UL

/* ---- variables of the generated table ---------------------------------------------------- */

#define OUTPUT_VR(name, vr) VR_##name = vr,
#define INPUT_VR(name, vr, start) VR_##name = vr,
#define PARAMETER_VR(name, vr, start, check) VR_##name = vr,
enum { MODEL_OUTPUTS(OUTPUT_VR) MODEL_INPUTS(INPUT_VR) MODEL_PARAMETERS(PARAMETER_VR) };

typedef enum { KIND_UNKNOWN, KIND_OUTPUT, KIND_INPUT, KIND_PARAMETER } VariableKind;

static VariableKind variable_kind(fmi2ValueReference vr) {
#define OUTPUT_KIND(name, vr) case VR_##name: return KIND_OUTPUT;
#define INPUT_KIND(name, vr, start) case VR_##name: return KIND_INPUT;
#define PARAMETER_KIND(name, vr, start, check) case VR_##name: return KIND_PARAMETER;
    switch (vr) {
    MODEL_OUTPUTS(OUTPUT_KIND)
    MODEL_INPUTS(INPUT_KIND)
    MODEL_PARAMETERS(PARAMETER_KIND)
    default: return KIND_UNKNOWN;
    }
}

static const char *variable_name(fmi2ValueReference vr) {
#define OUTPUT_NAME(name, vr) case VR_##name: return #name;
#define INPUT_NAME(name, vr, start) case VR_##name: return #name;
#define PARAMETER_NAME(name, vr, start, check) case VR_##name: return #name;
    switch (vr) {
    MODEL_OUTPUTS(OUTPUT_NAME)
    MODEL_INPUTS(INPUT_NAME)
    MODEL_PARAMETERS(PARAMETER_NAME)
    default: return "?";
    }
}

/* The input or parameter with value reference vr (the caller has checked its kind). */
static double *settable_value(ModelVariables *v, fmi2ValueReference vr) {
#define INPUT_POINTER(name, vr, start) case VR_##name: return &v->name;
#define PARAMETER_POINTER(name, vr, start, check) case VR_##name: return &v->name;
    switch (vr) {
    MODEL_INPUTS(INPUT_POINTER)
    MODEL_PARAMETERS(PARAMETER_POINTER)
    default: return NULL;
    }
}

static void set_default_variables(ModelVariables *v) {
#define INPUT_DEFAULT(name, vr, start) v->name = start;
#define PARAMETER_DEFAULT(name, vr, start, check) v->name = start;
    MODEL_INPUTS(INPUT_DEFAULT)
    MODEL_PARAMETERS(PARAMETER_DEFAULT)
}

#define CHECK_positive(x) ((x) > 0.0)
#define CHECK_non_negative(x) ((x) >= 0.0)
#define CHECK_finite(x) isfinite(x)
#define CHECK_positive_TEXT "positive"
#define CHECK_non_negative_TEXT "non-negative"
#define CHECK_finite_TEXT "finite"

/* ---- instance ------------------------------------------------------------------------------ */

/* The states of the standard's state machine this FMU can be in (doStep is synchronous, so it is
   never in stepInProgress or stepCanceled). Bits, so that a call's allowed states are a mask. */
typedef enum {
    MODE_INSTANTIATED = 1 << 0,
    MODE_INITIALIZATION = 1 << 1,
    MODE_STEP_COMPLETE = 1 << 2,
    MODE_STEP_FAILED = 1 << 3,
    MODE_TERMINATED = 1 << 4,
    MODE_ERROR = 1 << 5
} Mode;

#define ALL_MODES (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE \
                   | MODE_STEP_FAILED | MODE_TERMINATED | MODE_ERROR)
#define MASK_GET (MODE_INITIALIZATION | MODE_STEP_COMPLETE | MODE_STEP_FAILED | MODE_TERMINATED \
                  | MODE_ERROR)
#define MASK_SET (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_STEP_COMPLETE)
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
    double time;
    double x[N_STATES];
    ModelVariables variables;
    int tolerance_defined;
    double tolerance;      /* fmi2SetupExperiment's, overrides the parameter rtol when defined */
    SolverMemory solver;
    SolverStatistics statistics;
    double do_steps;
    int below_zero[2];     /* p_A, p_B below 0 Pa at the last accepted step (cavitation) */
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
    StoredState *states;   /* this instance's live FMU states */
    int logging_on;
    int category_on[N_CATEGORIES];
    int warned;            /* a warning was logged during the current call */
    SimulationState s;
} Instance;

static void load_start_state(SimulationState *s) {
    s->x[STATE_Y] = s->variables.y_start;
    s->x[STATE_V] = s->variables.v_start;
    s->x[STATE_P_A] = s->variables.p_A_start;
    s->x[STATE_P_B] = s->variables.p_B_start;
    s->x[STATE_Z] = s->variables.z_start;
}

static void set_defaults(SimulationState *s) {
    memset(s, 0, sizeof *s);
    s->mode = MODE_INSTANTIATED;
    set_default_variables(&s->variables);
    load_start_state(s);
    s->solver.error_previous = 1e-4;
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

static fmi2Status warn(Instance *inst, const char *format, ...) PRINTF_LIKE(2, 3);
static fmi2Status warn(Instance *inst, const char *format, ...) {
    va_list args;
    va_start(args, format);
    log_va(inst, CATEGORY_logStatusWarning, fmi2Warning, format, args);
    va_end(args);
    inst->warned = 1;
    return fmi2Warning;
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
    else if (fmuType != fmi2CoSimulation)
        problem = "this FMU supports co-simulation only (fmuType must be fmi2CoSimulation)";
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
    inst->s.time = startTime;
    inst->s.tolerance_defined = toleranceDefined != fmi2False;
    inst->s.tolerance = toleranceDefined ? tolerance : 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    BEGIN(MODE_INSTANTIATED, "fmi2EnterInitializationMode");
    inst->s.mode = MODE_INITIALIZATION;
    load_start_state(&inst->s);
    return fmi2OK;
}

static void watch_pressures(void *context, double t, const double x[N_STATES]);

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    const ModelVariables *p;
    BEGIN(MODE_INITIALIZATION, "fmi2ExitInitializationMode");
    p = &inst->s.variables;
#define VALIDATE_PARAMETER(name, vr, start, check) \
    if (!(isfinite(p->name) && check(p->name))) \
        return fail(inst, "fmi2ExitInitializationMode: parameter " #name " = %g must be " \
                    check##_TEXT, p->name);
    MODEL_PARAMETERS(VALIDATE_PARAMETER)
    if (!(p->p_0 > p->p_r))
        return fail(inst, "fmi2ExitInitializationMode: parameter p_0 = %g must exceed p_r = %g",
                    p->p_0, p->p_r);
    if (!(p->y_start >= 0.0 && p->y_start <= p->H))
        return fail(inst, "fmi2ExitInitializationMode: parameter y_start = %g must lie within "
                    "[0, H] = [0, %g]", p->y_start, p->H);
    load_start_state(&inst->s);
    inst->s.mode = MODE_STEP_COMPLETE;
    watch_pressures(inst, inst->s.time, inst->s.x);
    log_message(inst, CATEGORY_logEvents, fmi2OK, "initialized at t = %g s", inst->s.time);
    return inst->warned ? fmi2Warning : fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    const SimulationState *s;
    BEGIN(MODE_STEP_COMPLETE | MODE_STEP_FAILED, "fmi2Terminate");
    s = &inst->s;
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
    ModelAlgebraics algebraics;
    size_t i;
    BEGIN(MASK_GET, "fmi2GetReal");
    REQUIRE_ARRAYS(vr, nvr, value, "fmi2GetReal");
    if (inst->s.mode == MODE_INITIALIZATION) load_start_state(&inst->s);
    model_algebraics(&inst->s.variables, inst->s.x, &algebraics);
    for (i = 0; i < nvr; i++) {
        switch (vr[i]) {
        case VR_y: value[i] = inst->s.x[STATE_Y]; break;
        case VR_v: value[i] = inst->s.x[STATE_V]; break;
        case VR_p_A: value[i] = inst->s.x[STATE_P_A]; break;
        case VR_p_B: value[i] = inst->s.x[STATE_P_B]; break;
        case VR_z: value[i] = inst->s.x[STATE_Z]; break;
        case VR_a: value[i] = algebraics.a; break;
        case VR_jerk: value[i] = algebraics.jerk; break;
        case VR_F_f: value[i] = algebraics.F_f; break;
        default:
            if (variable_kind(vr[i]) == KIND_UNKNOWN)
                return fail(inst, "fmi2GetReal: unknown value reference %u", (unsigned)vr[i]);
            value[i] = *settable_value(&inst->s.variables, vr[i]);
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
        if (kind == KIND_PARAMETER && !(inst->s.mode & MASK_SET_PARAMETER))
            return fail(inst, "fmi2SetReal: parameter %s has variability fixed and can only be "
                        "set before fmi2ExitInitializationMode", name);
        if (!isfinite(value[i]))
            return fail(inst, "fmi2SetReal: %s = %g is not finite", name, value[i]);
    }
    for (i = 0; i < nvr; i++) *settable_value(&inst->s.variables, vr[i]) = value[i];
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

static void rhs(const void *context, const double x[N_STATES], double dx[N_STATES]) {
    model_derivatives((const ModelVariables *)context, x, dx);
}

/* Warn once per excursion of a chamber pressure below 0 Pa: the model (constant E_oil, eq. 7-8)
   does not know cavitation, so the run has left its range. */
static void watch_pressures(void *context, double t, const double x[N_STATES]) {
    static const char *const names[2] = { "p_A", "p_B" };
    Instance *inst = (Instance *)context;
    int i;
    for (i = 0; i < 2; i++) {
        const double pressure = x[i == 0 ? STATE_P_A : STATE_P_B];
        const int below = pressure < 0.0;
        if (below && !inst->s.below_zero[i])
            warn(inst, "%s = %g Pa < 0 Pa at t = %.9g s: cavitation, the run has left the "
                 "model's range (pressures are not clipped)", names[i], pressure, t);
        inst->s.below_zero[i] = below;
    }
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    SolverProblem problem;
    SolverStatus status;
    double scale[N_STATES], t, t_end;
    int i;
    BEGIN(MODE_STEP_COMPLETE, "fmi2DoStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!isfinite(currentCommunicationPoint) || !isfinite(communicationStepSize))
        return fail(inst, "fmi2DoStep: currentCommunicationPoint = %g and communicationStepSize "
                    "= %g must be finite", currentCommunicationPoint, communicationStepSize);
    if (!(communicationStepSize > 0.0))
        return fail(inst, "fmi2DoStep: communicationStepSize = %g must be positive",
                    communicationStepSize);
    /* the master's clock may differ from ours by rounding (it may add up steps differently) */
    if (fabs(currentCommunicationPoint - inst->s.time) > 1e-9 * fmax(1.0, fabs(inst->s.time)))
        return fail(inst, "fmi2DoStep: currentCommunicationPoint = %.17g does not match the "
                    "FMU's time %.17g", currentCommunicationPoint, inst->s.time);

    problem.rhs = rhs;
    problem.rhs_context = &inst->s.variables;
    problem.observer = watch_pressures;
    problem.observer_context = inst;
    problem.rtol = inst->s.tolerance_defined ? inst->s.tolerance : inst->s.variables.rtol;
    model_state_scales(&inst->s.variables, scale);
    for (i = 0; i < N_STATES; i++) problem.atol[i] = inst->s.variables.atol * scale[i];
    problem.max_steps = MAX_STEPS_PER_DO_STEP;

    t = currentCommunicationPoint;
    t_end = currentCommunicationPoint + communicationStepSize;
    inst->s.do_steps += 1.0;
    status = solver_integrate(&problem, &inst->s.solver, &inst->s.statistics, &t, t_end,
                              inst->s.x);
    inst->s.time = t;
    if (status != SOLVER_OK) {
        inst->s.mode = MODE_STEP_FAILED;
        log_message(inst, CATEGORY_logStatusDiscard, fmi2Discard,
                    "fmi2DoStep from t = %.17g s to %.17g s: %s at t = %.17g s (step size %g s, "
                    "y = %g m, v = %g m/s, p_A = %g Pa, p_B = %g Pa, z = %g m); the state stays "
                    "at that time, see fmi2GetRealStatus(fmi2LastSuccessfulTime)",
                    currentCommunicationPoint, t_end, solver_status_text(status), t,
                    inst->s.solver.h, inst->s.x[STATE_Y], inst->s.x[STATE_V],
                    inst->s.x[STATE_P_A], inst->s.x[STATE_P_B], inst->s.x[STATE_Z]);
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
    *value = inst->s.time;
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

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    BEGIN(MASK_SET, "fmi2SetRealInputDerivatives");
    (void)vr, (void)nvr, (void)order, (void)value;
    return fail(inst, "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs = "
                "false: inputs are held constant over a communication step)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    BEGIN(MASK_OUTPUT_DERIVATIVES, "fmi2GetRealOutputDerivatives");
    (void)vr, (void)nvr, (void)order, (void)value;
    return fail(inst, "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder "
                "= 0; the outputs a and jerk are the derivatives of v)");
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
   size, hash of the GUID, the fields of SimulationState one by one, FNV-1a checksum of all the
   bytes before it. Values only, no pointers: it restores in another process. */
static const char SERIAL_MAGIC[8] = "HCLuGre";
#define SERIAL_VERSION 1u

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

static void transfer_state(Stream *st, SimulationState *s) {
    int i;
    transfer_int(st, &s->mode);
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
    transfer_int(st, &s->below_zero[0]);
    transfer_int(st, &s->below_zero[1]);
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
    if (!(s.mode & ALL_MODES) || (s.mode & (s.mode - 1)))
        return fail(inst, "fmi2DeSerializeFMUstate: invalid state-machine state %d", s.mode);
    stored = state_for_writing(inst, FMUstate, "fmi2DeSerializeFMUstate");
    if (!stored) return fmi2Error;
    stored->s = s;
    return fmi2OK;
}
