/* What the FMI 2.0 and 3.0 layers (fmi2Functions.c, fmi3Functions.c) share, generic as the
 * Reference FMUs' src/cosimulation.c is: an instance (its name, interface, mode in the standard's
 * state machine, simulation), logging by category, the check that a call is allowed in the
 * current mode, the calls that differ only by their names (fmu_state.h: its FMU states). It knows
 * no FMI version: what differs (the logger's signature, the memory functions, the status codes,
 * the mode bits and their names) each layer hands in as an InstanceVersion and at instance_new.
 * It knows the model only through model_interface.h (cosimulation.h). */
#ifndef INSTANCE_H
#define INSTANCE_H

#include <stdarg.h>
#include <stddef.h>

#include "cosimulation.h"

#if defined(__GNUC__)
#define PRINTF_LIKE(format_index, first_argument) \
    __attribute__((format(printf, format_index, first_argument)))
#else
#define PRINTF_LIKE(format_index, first_argument)
#endif

/* The longest message logged, with its NUL (a longer one is cut). */
#define INSTANCE_MESSAGE_SIZE 1024

#define CATEGORY_ENUM(name) CATEGORY_##name,
typedef enum { LOG_CATEGORIES(CATEGORY_ENUM) N_CATEGORIES } LogCategory;

#define SERIAL_MAGIC_SIZE 8

typedef struct Instance Instance;
typedef struct StoredState StoredState;

/* What an FMI version's layer tells the generic code. Statuses are the version's own codes
   (fmi2Status, fmi3Status), modes its own bits (a call's allowed modes are a mask). */
typedef struct {
    /* hands a message (plain text) to the importer's logger */
    void (*deliver)(Instance *inst, int status, const char *category, const char *message);
    const char *(*mode_name)(int mode);
    int status_ok, status_warning, status_discard, status_error;
    int mode_instantiated, mode_initialization, mode_error;
    int model_exchange_modes, co_simulation_modes; /* the modes an FMU state may hold */
    int log_all_enables_every_category; /* FMI 2.0's layer: logAll switches on all the others */
    const char *state_argument;         /* the API's name of an FMU state argument, for messages */
    char serial_magic[SERIAL_MAGIC_SIZE]; /* the first bytes of a serialized FMU state */
    const char *foreign_state_note;     /* why a state is not this FMU's: what it names */
    const char *type_names[N_TYPES];     /* the version's name of each VariableType */
    const char *type_functions[N_TYPES]; /* the functions that get and set each, for messages */
} InstanceVersion;

/* The instance part that the layers share; each layer's own instance struct begins with it, so
   that a pointer to one is a pointer to the other. */
struct Instance {
    const InstanceVersion *version;
    void *(*allocate)(size_t count, size_t size); /* zeroed memory, as calloc */
    void (*release)(void *pointer);
    char *name;
    int model_exchange;  /* instantiated for model exchange (else co-simulation) */
    int has_logger;      /* the importer gave a logger */
    int logging_on;
    int category_on[N_CATEGORIES];
    int warned;          /* a warning was logged during the current call */
    /* The FMI calls on the instance now running (instance_enter): more than one when one of the
       FMU's callbacks (the logger, the memory functions, FMI 3.0's intermediate update) called
       the FMU again. A free asked for while one runs (from a callback: an instance is used by
       one thread at a time) waits until the outermost call returns (instance_request_free). */
    int active_calls;
    int free_requested;
    StoredState *states; /* this instance's live FMU states */
    /* What an FMU state holds, values only: the mode, the simulation and the layer's own values
       (n_layer_values doubles in the layer's struct, at layer_values). */
    int mode;
    Simulation sim;
    double *layer_values;
    size_t n_layer_values;
};

/* A new instance of instance_size bytes (the layer's struct, zeroed) from allocate, in the
   version's mode_instantiated with every log category on, its name a copy; NULL when out of
   memory. */
Instance *instance_new(const InstanceVersion *version, size_t instance_size,
                       void *(*allocate)(size_t, size_t), void (*release)(void *),
                       const char *name, int model_exchange, int has_logger, int logging_on);

/* fmi2FreeInstance, fmi3FreeInstance (handle NULL: nothing): frees the instance with its name and
   the FMU states the importer did not free; inside one of its calls (from a callback) only marks
   it, and the outermost call frees it as it returns, so that no code touches freed memory. */
void instance_request_free(void *handle);

/* At the start of every FMI call on an instance (handle, NULL for none): counts the call; returns
   handle. */
void *instance_enter(void *handle);

/* At the end of that call (handle: what instance_enter returned), with the call's status: frees
   the instance when a free was asked for inside it and this is the outermost call; returns
   status. */
int instance_leave(void *handle, int status);

/* Back to mode_instantiated with default variables (the layer's values 0). */
void instance_reset(Instance *inst);

/* ---- logging ------------------------------------------------------------------------------- */

void log_message(Instance *inst, LogCategory category, int status, const char *format, ...)
    PRINTF_LIKE(4, 5);

/* Logs an error (logStatusError), puts the instance into mode_error; returns status_error. */
int fail(Instance *inst, const char *format, ...) PRINTF_LIKE(2, 3);

/* Logs a warning (logStatusWarning) and marks the call as warned; returns status_warning. */
int warn(Instance *inst, const char *format, ...) PRINTF_LIKE(2, 3);

/* The model's observer warns through this (ModelWarning; context: the instance). */
void model_warning(void *context, const char *format, ...) PRINTF_LIKE(2, 3);

void instance_switch_all_categories(Instance *inst, int on);

/* Switches the n categories named to on, then warns about each name that is no category (so that
   the warning goes where the new settings say); status_warning if one was unknown. */
int instance_switch_categories(Instance *inst, size_t n, const char *const names[], int on,
                               const char *function);

/* ---- a call's checks ------------------------------------------------------------------------ */

/* The instance behind handle if the call is allowed in its current mode (else NULL, error
   logged), its warned flag cleared; NULL without a message once the importer freed it from a
   callback (instance_request_free). */
Instance *instance_begin(void *handle, int allowed_modes, const char *function);

/* instance_begin for the calls of the model exchange interface only */
Instance *instance_begin_model_exchange(void *handle, int allowed_modes, const char *function);

/* In a layer's function whose instance is inst (pointer: its own argument, named as in the
   API): */
#define REQUIRE_POINTER(pointer, function) \
    if (!(pointer)) return fail(inst, "%s: argument %s is NULL", function, #pointer)

/* (an array of no values may be NULL: a model may have no continuous states or indicators) */
#define REQUIRE_COUNT(pointer, n, expected, function) \
    if ((n) != (expected)) \
        return fail(inst, "%s: %lu values asked for, the model has %lu", function, \
                    (unsigned long)(n), (unsigned long)(expected)); \
    if ((n) > 0) REQUIRE_POINTER(pointer, function)

/* The types of a get or set function's values, a mask of bits 1 << VariableType (FMI 2.0's
   fmi2GetInteger: Integer and Enumeration). */
#define TYPE_MASK(type) (1 << (type))

/* 1 when vr is a variable of one of the types in the mask `types`; else 0 after failing (unknown
   value reference, or a variable of another type: the message names its type, the functions
   for it and what a discrete parameter may be). */
int instance_has_type(Instance *inst, unsigned int vr, int types, const char *function);

/* The checks of setting the discrete parameter vr to value (its type checked): status_ok, or a
   failure when not in a mode of allowed_modes (named by the call before which it may be set) or
   when value is none it may take. */
int instance_check_discrete_set(Instance *inst, unsigned int vr, long long value,
                                int allowed_modes, const char *before, const char *function);

/* The checks of the experiment's times and tolerance (fmi2SetupExperiment,
   fmi3EnterInitializationMode), which then set the simulation's; status_ok or a failure. */
int instance_setup_experiment(Instance *inst, int tolerance_defined, double tolerance,
                              double start_time, int stop_time_defined, double stop_time,
                              const char *function);

/* The checks of a co-simulation step's arguments against the instance's time. */
int instance_check_step(Instance *inst, double current_communication_point,
                        double communication_step_size, const char *function);

/* ---- the calls that are the same in both versions but for the function's name ------------- */

/* The model's observer looks at the current state: status_warning if it warned, else status_ok. */
int instance_observe(Instance *inst);

/* Checks the variables, loads the start state and goes into next_mode. */
int instance_exit_initialization(Instance *inst, int next_mode, const char *function);

int instance_set_time(Instance *inst, double time, const char *function);

/* x: N_STATES values (the layer checked the count) */
int instance_set_continuous_states(Instance *inst, const double x[], const char *function);

/* status_discard where the state is outside the model's range (the integrator should retry a
   smaller step) */
int instance_get_derivatives(Instance *inst, double dx[], const char *function);

#endif
