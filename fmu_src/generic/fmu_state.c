/* The FMU states of an instance, for the FMI 2.0 and 3.0 layers alike (fmu_state.h). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "fmu_state.h"

/* An FMU state handed out by fmu_state_get or fmu_state_deserialize. The instance keeps a
   list of its states: a pointer the importer passes in is used only if it is on that list (a
   freed, foreign or other instance's pointer is never dereferenced), and fmu_states_free frees
   the states the importer did not free (at instance_free). */
struct StoredState {
    StoredState *next;
    int mode;
    Simulation sim;
    double layer_values[]; /* the instance's n_layer_values */
};

void fmu_states_free(Instance *inst) {
    while (inst->states) {
        StoredState *next = inst->states->next;
        inst->release(inst->states);
        inst->states = next;
    }
}

static StoredState *stored_state(Instance *inst, void *state, const char *function) {
    StoredState *stored;
    if (!state) {
        fail(inst, "%s: %s is NULL", function, inst->version->state_argument);
        return NULL;
    }
    for (stored = inst->states; stored; stored = stored->next)
        if ((void *)stored == state) return stored;
    fail(inst, "%s: %s is not a live state of this instance (freed, foreign or another "
         "instance's)", function, inst->version->state_argument);
    return NULL;
}

/* A new stored state, or *state itself to be overwritten. */
static StoredState *state_for_writing(Instance *inst, void **state, const char *function) {
    StoredState *stored;
    if (*state) return stored_state(inst, *state, function);
    stored = (StoredState *)inst->allocate(
        1, sizeof(StoredState) + inst->n_layer_values * sizeof(double));
    if (!stored) {
        fail(inst, "%s: out of memory", function);
        return NULL;
    }
    stored->next = inst->states;
    inst->states = stored;
    *state = stored;
    return stored;
}

/* (a loop, not memcpy: FMI 2.0's layer has no values, and memcpy takes no NULL pointer) */
static void copy_values(double *to, const double *from, size_t n) {
    size_t i;
    for (i = 0; i < n; i++) to[i] = from[i];
}

int fmu_state_get(Instance *inst, void **state, const char *function) {
    StoredState *stored = state_for_writing(inst, state, function);
    if (!stored) return inst->version->status_error;
    stored->mode = inst->mode;
    stored->sim = inst->sim;
    copy_values(stored->layer_values, inst->layer_values, inst->n_layer_values);
    return inst->version->status_ok;
}

int fmu_state_set(Instance *inst, void *state, const char *function) {
    StoredState *stored = stored_state(inst, state, function);
    if (!stored) return inst->version->status_error;
    inst->mode = stored->mode;
    inst->sim = stored->sim;
    copy_values(inst->layer_values, stored->layer_values, inst->n_layer_values);
    return inst->version->status_ok;
}

int fmu_state_free(Instance *inst, void **state, const char *function) {
    StoredState **link;
    if (!*state) return inst->version->status_ok;
    for (link = &inst->states; *link; link = &(*link)->next) {
        if ((void *)*link == *state) {
            StoredState *stored = *link;
            *link = stored->next;
            inst->release(stored);
            *state = NULL;
            return inst->version->status_ok;
        }
    }
    return fail(inst, "%s: %s is not a live state of this instance (freed, foreign or another "
                "instance's)", function, inst->version->state_argument);
}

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

/* The mode and the simulation's fields one by one (the layer's values follow them). */
static void transfer_state(Stream *st, int *mode, Simulation *s) {
    int i;
    transfer_int(st, mode);
    transfer_double(st, &s->time);
    for (i = 0; i < N_STATES; i++) transfer_double(st, &s->x[i]);
#define TRANSFER_INPUT(name, vr, start) transfer_double(st, &s->variables.name);
#define TRANSFER_PARAMETER(name, vr, start, check) transfer_double(st, &s->variables.name);
#define TRANSFER_DISCRETE(name, vr, start, type) transfer_int(st, &s->variables.name);
    MODEL_INPUTS(TRANSFER_INPUT)
    MODEL_PARAMETERS(TRANSFER_PARAMETER)
    MODEL_DISCRETE_PARAMETERS(TRANSFER_DISCRETE)
    transfer_int(st, &s->tolerance_defined);
    transfer_double(st, &s->tolerance);
    transfer_double(st, &s->solver.h);
    transfer_double(st, &s->solver.error_previous);
    transfer_double(st, &s->statistics.steps);
    transfer_double(st, &s->statistics.rejected);
    transfer_double(st, &s->statistics.rhs_evaluations);
    transfer_double(st, &s->do_steps);
    for (i = 0; i < MODEL_N_MEMORY; i++) transfer_double(st, &s->memory[i]);
    for (i = 0; i < N_INPUTS; i++) transfer_double(st, &s->input_derivatives[i]);
}

static uint64_t fnv1a(const unsigned char *bytes, size_t n) {
    uint64_t hash = 14695981039346656037ULL;
    size_t i;
    for (i = 0; i < n; i++) hash = (hash ^ bytes[i]) * 1099511628211ULL;
    return hash;
}

#define SERIAL_HEADER_SIZE (SERIAL_MAGIC_SIZE + 2 * sizeof(uint32_t) + sizeof(uint64_t))

static size_t serialized_size(const Instance *inst) {
    int mode = 0;
    Simulation sim;
    Stream st = { NULL, NULL, SERIAL_HEADER_SIZE };
    memset(&sim, 0, sizeof sim);
    transfer_state(&st, &mode, &sim);
    return st.position + inst->n_layer_values * sizeof(double) + sizeof(uint64_t);
}

static uint64_t guid_hash(void) {
    return fnv1a((const unsigned char *)MODEL_GUID, strlen(MODEL_GUID));
}

int fmu_state_serialized_size(Instance *inst, void *state, size_t *size, const char *function) {
    if (!stored_state(inst, state, function)) return inst->version->status_error;
    *size = serialized_size(inst);
    return inst->version->status_ok;
}

int fmu_state_serialize(Instance *inst, void *state, unsigned char *bytes, size_t size,
                        const char *function) {
    const size_t needed = serialized_size(inst);
    uint32_t format = FMU_STATE_SERIAL_FORMAT, total = (uint32_t)needed;
    uint64_t hash = guid_hash(), checksum;
    StoredState *stored = stored_state(inst, state, function);
    Stream st;
    size_t i;
    if (!stored) return inst->version->status_error;
    if (size < needed)
        return fail(inst, "%s: buffer of %lu bytes is too small (%lu needed)", function,
                    (unsigned long)size, (unsigned long)needed);
    st.out = bytes;
    st.in = NULL;
    st.position = 0;
    transfer(&st, (void *)inst->version->serial_magic, SERIAL_MAGIC_SIZE);
    transfer(&st, &format, sizeof format);
    transfer(&st, &total, sizeof total);
    transfer(&st, &hash, sizeof hash);
    transfer_state(&st, &stored->mode, &stored->sim);
    for (i = 0; i < inst->n_layer_values; i++) transfer_double(&st, &stored->layer_values[i]);
    checksum = fnv1a(bytes, st.position);
    transfer(&st, &checksum, sizeof checksum);
    return inst->version->status_ok;
}

/* What a deserialized state's values must be, as the FMU's own calls keep them: its time, states,
   inputs, input derivatives and solver memory finite, its tolerance positive where defined; and,
   in a mode past initialization but the error mode (from which it cannot step), its parameters
   as initialization demands them (check_variables). 1 when they are, else 0 with what is wrong
   in message. */
static int state_values_valid(const Instance *inst, int mode, const Simulation *s, char *message,
                              size_t size) {
    int i;
    if (!isfinite(s->time)) {
        snprintf(message, size, "time = %g is not finite", s->time);
        return 0;
    }
    for (i = 0; i < N_STATES; i++)
        if (!isfinite(s->x[i])) {
            snprintf(message, size, "state %d = %g is not finite", i, s->x[i]);
            return 0;
        }
#define INPUT_FINITE(name, vr, start) \
    if (!isfinite(s->variables.name)) { \
        snprintf(message, size, "input " #name " = %g is not finite", s->variables.name); \
        return 0; \
    }
    MODEL_INPUTS(INPUT_FINITE)
    for (i = 0; i < N_INPUTS; i++)
        if (!isfinite(s->input_derivatives[i])) {
            snprintf(message, size, "input derivative %d = %g is not finite", i,
                     s->input_derivatives[i]);
            return 0;
        }
    if (s->tolerance_defined && !(s->tolerance > 0.0 && isfinite(s->tolerance))) {
        snprintf(message, size, "tolerance = %g is not positive and finite", s->tolerance);
        return 0;
    }
    if (!(isfinite(s->solver.h) && s->solver.h >= 0.0 && isfinite(s->solver.error_previous)
          && s->solver.error_previous > 0.0)) {
        snprintf(message, size, "the solver's step size %g or error %g is out of range",
                 s->solver.h, s->solver.error_previous);
        return 0;
    }
    if (mode == inst->version->mode_instantiated || mode == inst->version->mode_initialization
        || mode == inst->version->mode_error)
        return 1; /* (initialization checks the parameters) */
    return check_variables(&s->variables, message, size);
}

int fmu_state_deserialize(Instance *inst, const unsigned char *bytes, size_t size, void **state,
                          const char *function) {
    const InstanceVersion *version = inst->version;
    const size_t needed = serialized_size(inst);
    char magic[SERIAL_MAGIC_SIZE] = { 0 };
    uint32_t format = 0, total = 0;
    uint64_t hash = 0, checksum;
    int mode = 0;
    char problem[256];
    Simulation sim;
    size_t layer_values_position, i;
    StoredState *stored;
    Stream st;
    if (size != needed)
        return fail(inst, "%s: %lu bytes given, a serialized state of this FMU has %lu "
                    "(truncated or foreign)", function, (unsigned long)size,
                    (unsigned long)needed);
    st.out = NULL;
    st.in = bytes;
    st.position = 0;
    transfer(&st, magic, sizeof magic);
    transfer(&st, &format, sizeof format);
    transfer(&st, &total, sizeof total);
    transfer(&st, &hash, sizeof hash);
    if (memcmp(magic, version->serial_magic, sizeof magic) != 0
        || format != FMU_STATE_SERIAL_FORMAT || total != needed || hash != guid_hash())
        return fail(inst, "%s: not a serialized state of this FMU (%s)", function,
                    version->foreign_state_note);
    memset(&sim, 0, sizeof sim);
    transfer_state(&st, &mode, &sim);
    /* (the layer's values are read once the state is known to be good) */
    layer_values_position = st.position;
    st.position += inst->n_layer_values * sizeof(double);
    memcpy(&checksum, bytes + st.position, sizeof checksum);
    if (checksum != fnv1a(bytes, st.position))
        return fail(inst, "%s: checksum mismatch (corrupted state)", function);
    if (!(mode & (inst->model_exchange ? version->model_exchange_modes
                                       : version->co_simulation_modes))
        || (mode & (mode - 1)))
        return fail(inst, "%s: invalid state-machine state %d for %s", function, mode,
                    inst->model_exchange ? "model exchange" : "co-simulation");
    if (!state_values_valid(inst, mode, &sim, problem, sizeof problem))
        return fail(inst, "%s: the serialized state's %s", function, problem);
    stored = state_for_writing(inst, state, function);
    if (!stored) return version->status_error;
    stored->mode = mode;
    stored->sim = sim;
    st.position = layer_values_position;
    for (i = 0; i < inst->n_layer_values; i++) transfer_double(&st, &stored->layer_values[i]);
    return version->status_ok;
}
