/* The instance part, logging and call checks that the FMI 2.0 and 3.0 layers share
 * (instance.h). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmu_state.h"
#include "instance.h"

#define CATEGORY_STRING(name) #name,
static const char *const category_names[N_CATEGORIES] = { LOG_CATEGORIES(CATEGORY_STRING) };

Instance *instance_new(const InstanceVersion *version, size_t instance_size,
                       void *(*allocate)(size_t, size_t), void (*release)(void *),
                       const char *name, int model_exchange, int has_logger, int logging_on) {
    Instance *inst = (Instance *)allocate(1, instance_size);
    if (!inst) return NULL;
    inst->name = (char *)allocate(strlen(name) + 1, 1);
    if (!inst->name) {
        release(inst);
        return NULL;
    }
    strcpy(inst->name, name);
    inst->version = version;
    inst->allocate = allocate;
    inst->release = release;
    inst->model_exchange = model_exchange;
    inst->has_logger = has_logger;
    inst->logging_on = has_logger && logging_on;
    instance_switch_all_categories(inst, 1);
    instance_reset(inst);
    return inst;
}

static void instance_free(Instance *inst) {
    /* (a call or free by the memory callbacks below is refused or only marked) */
    inst->free_requested = 1;
    inst->active_calls++;
    fmu_states_free(inst);
    inst->release(inst->name);
    inst->release(inst);
}

void instance_request_free(void *handle) {
    Instance *inst = (Instance *)handle;
    if (!inst) return;
    if (inst->active_calls > 0) inst->free_requested = 1;
    else instance_free(inst);
}

void *instance_enter(void *handle) {
    if (handle) ((Instance *)handle)->active_calls++;
    return handle;
}

int instance_leave(void *handle, int status) {
    Instance *inst = (Instance *)handle;
    if (inst && --inst->active_calls == 0 && inst->free_requested) instance_free(inst);
    return status;
}

void instance_reset(Instance *inst) {
    size_t i;
    inst->mode = inst->version->mode_instantiated;
    simulation_reset(&inst->sim);
    for (i = 0; i < inst->n_layer_values; i++) inst->layer_values[i] = 0.0;
}

/* ---- logging ------------------------------------------------------------------------------- */

static int category_enabled(const Instance *inst, LogCategory category) {
    return inst->logging_on
           && (inst->category_on[category]
               || (inst->version->log_all_enables_every_category
                   && inst->category_on[CATEGORY_logAll]));
}

static void log_va(Instance *inst, LogCategory category, int status, const char *format,
                   va_list args) {
    char message[INSTANCE_MESSAGE_SIZE];
    /* (once the importer freed the instance from a callback, its logger is called no more) */
    if (inst->free_requested || !category_enabled(inst, category)) return;
    vsnprintf(message, sizeof message, format, args);
    inst->version->deliver(inst, status, category_names[category], message);
}

void log_message(Instance *inst, LogCategory category, int status, const char *format, ...) {
    va_list args;
    va_start(args, format);
    log_va(inst, category, status, format, args);
    va_end(args);
}

int fail(Instance *inst, const char *format, ...) {
    va_list args;
    va_start(args, format);
    log_va(inst, CATEGORY_logStatusError, inst->version->status_error, format, args);
    va_end(args);
    inst->mode = inst->version->mode_error;
    return inst->version->status_error;
}

static void warn_va(Instance *inst, const char *format, va_list args) {
    log_va(inst, CATEGORY_logStatusWarning, inst->version->status_warning, format, args);
    inst->warned = 1;
}

int warn(Instance *inst, const char *format, ...) {
    va_list args;
    va_start(args, format);
    warn_va(inst, format, args);
    va_end(args);
    return inst->version->status_warning;
}

void model_warning(void *context, const char *format, ...) {
    va_list args;
    va_start(args, format);
    warn_va((Instance *)context, format, args);
    va_end(args);
}

void instance_switch_all_categories(Instance *inst, int on) {
    int j;
    for (j = 0; j < N_CATEGORIES; j++) inst->category_on[j] = on;
}

/* The category called name, or N_CATEGORIES if there is none (or name is NULL). */
static int category_index(const char *name) {
    int j;
    for (j = 0; j < N_CATEGORIES; j++)
        if (name && strcmp(name, category_names[j]) == 0) return j;
    return N_CATEGORIES;
}

int instance_switch_categories(Instance *inst, size_t n, const char *const names[], int on,
                               const char *function) {
    int status = inst->version->status_ok;
    size_t i;
    for (i = 0; i < n; i++) {
        const int j = category_index(names[i]);
        if (j < N_CATEGORIES) inst->category_on[j] = on;
    }
    for (i = 0; i < n; i++)
        if (category_index(names[i]) == N_CATEGORIES)
            status = warn(inst, "%s: unknown log category %s", function,
                          names[i] ? names[i] : "NULL");
    return status;
}

/* ---- a call's checks ------------------------------------------------------------------------ */

Instance *instance_begin(void *handle, int allowed_modes, const char *function) {
    Instance *inst = (Instance *)handle;
    if (!inst || inst->free_requested) return NULL; /* (freed from a callback: refused) */
    inst->warned = 0;
    if (!(inst->mode & allowed_modes)) {
        fail(inst, "%s: not allowed in state %s", function, inst->version->mode_name(inst->mode));
        return NULL;
    }
    return inst;
}

Instance *instance_begin_model_exchange(void *handle, int allowed_modes, const char *function) {
    Instance *inst = instance_begin(handle, allowed_modes, function);
    if (inst && !inst->model_exchange) {
        fail(inst, "%s: a model exchange function, and this instance is for co-simulation",
             function);
        return NULL;
    }
    return inst;
}

int instance_has_type(Instance *inst, unsigned int vr, int types, const char *function) {
    const VariableType type = variable_type(vr);
    if (variable_kind(vr) == KIND_UNKNOWN) {
        fail(inst, "%s: unknown value reference %u", function, vr);
        return 0;
    }
    if (types & TYPE_MASK(type)) return 1;
    if (type == TYPE_REAL)
        fail(inst, "%s: %s is a %s variable: use %s", function, variable_name(vr),
             inst->version->type_names[type], inst->version->type_functions[type]);
    else
        fail(inst, "%s: %s is a%s %s variable: use %s (its values: %s)", function,
             variable_name(vr), type == TYPE_INTEGER || type == TYPE_ENUMERATION ? "n" : "",
             inst->version->type_names[type], inst->version->type_functions[type],
             variable_allowed(vr));
    return 0;
}

int instance_check_discrete_set(Instance *inst, unsigned int vr, long long value,
                                int allowed_modes, const char *before, const char *function) {
    if (!(inst->mode & allowed_modes))
        return fail(inst, "%s: parameter %s has variability fixed and can only be set before %s",
                    function, variable_name(vr), before);
    if (value < -2147483647LL - 1 || value > 2147483647LL || !variable_allows(vr, (int)value))
        return fail(inst, "%s: %s = %lld must be %s", function, variable_name(vr), value,
                    variable_allowed(vr));
    return inst->version->status_ok;
}

int instance_setup_experiment(Instance *inst, int tolerance_defined, double tolerance,
                              double start_time, int stop_time_defined, double stop_time,
                              const char *function) {
    if (!isfinite(start_time))
        return fail(inst, "%s: startTime = %g is not finite", function, start_time);
    if (tolerance_defined && !(tolerance > 0.0 && isfinite(tolerance)))
        return fail(inst, "%s: tolerance = %g must be positive and finite", function, tolerance);
    if (stop_time_defined && !(stop_time >= start_time))
        return fail(inst, "%s: stopTime = %g is before startTime = %g", function, stop_time,
                    start_time);
    inst->sim.time = start_time;
    inst->sim.tolerance_defined = tolerance_defined != 0;
    inst->sim.tolerance = tolerance_defined ? tolerance : 0.0;
    return inst->version->status_ok;
}

int instance_check_step(Instance *inst, double current_communication_point,
                        double communication_step_size, const char *function) {
    const double time = inst->sim.time;
    if (!isfinite(current_communication_point) || !isfinite(communication_step_size))
        return fail(inst, "%s: currentCommunicationPoint = %g and communicationStepSize = %g "
                    "must be finite", function, current_communication_point,
                    communication_step_size);
    if (!(communication_step_size > 0.0))
        return fail(inst, "%s: communicationStepSize = %g must be positive", function,
                    communication_step_size);
    /* the importer's clock may differ from ours by rounding (it may add up steps differently) */
    if (fabs(current_communication_point - time) > 1e-9 * fmax(1.0, fabs(time)))
        return fail(inst, "%s: currentCommunicationPoint = %.17g does not match the FMU's time "
                    "%.17g", function, current_communication_point, time);
    return inst->version->status_ok;
}

int instance_observe(Instance *inst) {
    simulation_observe(&inst->sim, model_warning, inst);
    return inst->warned ? inst->version->status_warning : inst->version->status_ok;
}

int instance_exit_initialization(Instance *inst, int next_mode, const char *function) {
    Simulation *sim = &inst->sim;
    char problem[256];
    int status;
    if (!check_variables(&sim->variables, problem, sizeof problem))
        return fail(inst, "%s: %s", function, problem);
    simulation_load_start(sim);
    inst->mode = next_mode;
    status = instance_observe(inst);
    log_message(inst, CATEGORY_logEvents, inst->version->status_ok, "initialized at t = %g s",
                sim->time);
    return status;
}

int instance_set_time(Instance *inst, double time, const char *function) {
    if (!isfinite(time)) return fail(inst, "%s: time = %g is not finite", function, time);
    inst->sim.time = time;
    return inst->version->status_ok;
}

int instance_set_continuous_states(Instance *inst, const double x[], const char *function) {
    int i;
    for (i = 0; i < N_STATES; i++)
        if (!isfinite(x[i]))
            return fail(inst, "%s: state %lu = %g is not finite", function, (unsigned long)i, x[i]);
    for (i = 0; i < N_STATES; i++) inst->sim.x[i] = x[i];
    return inst->version->status_ok;
}

int instance_get_derivatives(Instance *inst, double dx[], const char *function) {
    int i;
    simulation_derivatives(&inst->sim, dx);
    for (i = 0; i < N_STATES; i++) {
        if (!isfinite(dx[i])) {
            log_message(inst, CATEGORY_logStatusDiscard, inst->version->status_discard,
                        "%s at t = %.17g s: the state is outside the model's range (a derivative "
                        "is not finite)", function, inst->sim.time);
            return inst->version->status_discard;
        }
    }
    return inst->version->status_ok;
}
