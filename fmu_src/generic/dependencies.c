/* Which variables each output, start state and state derivative of the model depends on, read off
 * the equations by perturbation (a build tool, not part of the FMU; it knows the model only
 * through model_interface.h). `hydrocyl build-fmu` compiles it with the model, runs it and writes
 * the model description's ModelStructure from what it prints:
 *
 *   output NAME: DEPENDENCY ...       outputs on states, inputs, parameters (model_outputs)
 *   start STATE: PARAMETER ...        the start state on inputs and parameters (model_start_state)
 *   derivative STATE: DEPENDENCY ...  dx/dt on states, inputs, parameters (model_derivatives)
 *
 * At SAMPLES pseudo-random points (parameters and inputs around their defaults, states across
 * +-1.2 of their scale, so that every branch of the equations is visited, both signs of every
 * state included) each variable is moved by 1e-3 of its size; a
 * result depends on it when the result moves at any point where it is finite before and after.
 * A variable the equations do not read leaves every result bit for bit the same. The model's
 * memory (model_update_discrete_state) takes pseudo-random values in [-1, 1) of a stream of its
 * own at each point, so that an output reading it shows its other dependencies too. A discrete
 * parameter (Integer, Boolean, Enumeration) takes one of its PROBE_VALUES (model_variables.h),
 * drawn from a third stream, at each point, and is moved to the next of them, so that every
 * branch it chooses (every friction model, say) is visited. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>

#include "model_interface.h"

#define SAMPLES 4000
#define RELATIVE_MOVE 1e-3

#define KNOWN_INPUT(name, vr, start) vr,
#define KNOWN_PARAMETER(name, vr, start, check) vr,
#define COUNT_INPUT(name, vr, start) + 1
#define COUNT_PARAMETER(name, vr, start, check) + 1
#define STATE_NAME(index, name, vr, unit, derivative_vr) #name,

#define KNOWN_DISCRETE(name, vr, start, type) vr,
#define COUNT_DISCRETE(name, vr, start, type) + 1

enum { N_KNOWNS = 0 MODEL_INPUTS(COUNT_INPUT) MODEL_PARAMETERS(COUNT_PARAMETER),
       N_DISCRETE = 0 MODEL_DISCRETE_PARAMETERS(COUNT_DISCRETE) };
/* what a result may depend on: the states, then the Real knowns, then the discrete ones */
#define N_VARIABLES (N_STATES + N_KNOWNS + N_DISCRETE)
#define VARIABLES_LENGTH AT_LEAST_ONE(N_VARIABLES)

typedef struct {
    double outputs[OUTPUTS_LENGTH], start[STATES_LENGTH], derivatives[STATES_LENGTH];
} Results;

/* uniform in [0, 1) (xorshift64*: deterministic, the same on every platform) */
static double uniform(uint64_t *seed) {
    *seed ^= *seed >> 12;
    *seed ^= *seed << 25;
    *seed ^= *seed >> 27;
    return (double)((*seed * 2685821657736338717ULL) >> 11) / 9007199254740992.0;
}

static void evaluate(const ModelVariables *v, const double x[STATES_LENGTH],
                     const double memory[MEMORY_LENGTH], Results *r) {
    const double held[INPUTS_LENGTH] = { 0.0 };
    model_outputs(v, x, memory, held, r->outputs);
#if N_STATES > 0
    model_start_state(v, r->start);
    model_derivatives(v, x, r->derivatives);
#endif
}

static double moved(double value) {
    return value + RELATIVE_MOVE * (value != 0.0 ? fabs(value) : 1.0);
}

static int changed(double before, double after) {
    return isfinite(before) && isfinite(after) && before != after;
}

/* depends[result][variable] for the results (outputs, start, derivatives) and variables
   (states, then knowns) */
static void record(const Results *base, const Results *after, int variable,
                   unsigned char outputs[OUTPUTS_LENGTH][VARIABLES_LENGTH],
                   unsigned char start[STATES_LENGTH][VARIABLES_LENGTH],
                   unsigned char derivatives[STATES_LENGTH][VARIABLES_LENGTH]) {
    int i;
    for (i = 0; i < N_OUTPUTS; i++)
        outputs[i][variable] |= changed(base->outputs[i], after->outputs[i]);
    for (i = 0; i < N_STATES; i++) {
        start[i][variable] |= changed(base->start[i], after->start[i]);
        derivatives[i][variable] |= changed(base->derivatives[i], after->derivatives[i]);
    }
}

/* (knowns: the Real ones, then the discrete ones) */
static void print(const char *kind, const char *name, const unsigned char depends[],
                  const char *const state_names[], const unsigned int knowns[]) {
    int j;
    printf("%s %s:", kind, name);
    for (j = 0; j < N_VARIABLES; j++)
        if (depends[j])
            printf(" %s", j < N_STATES ? state_names[j] : variable_name(knowns[j - N_STATES]));
    printf("\n");
}

/* The probe values of each discrete parameter (each list ends with an entry of no meaning). */
#define DISCRETE_VALUES(name, vr, start, type) \
    static const int values_##name[] = PROBE_VALUES_##name;
MODEL_DISCRETE_PARAMETERS(DISCRETE_VALUES)
#define DISCRETE_LIST(name, vr, start, type) values_##name,
#define DISCRETE_COUNT(name, vr, start, type) (int)(sizeof values_##name / sizeof(int)),
static const int *const discrete_values[N_DISCRETE + 1] = {
    MODEL_DISCRETE_PARAMETERS(DISCRETE_LIST) NULL };
static const int discrete_counts[N_DISCRETE + 1] = { MODEL_DISCRETE_PARAMETERS(DISCRETE_COUNT) 0 };

int main(void) {
    /* (each list ends with an entry of no meaning: C has no empty initializer) */
    const unsigned int knowns[N_KNOWNS + N_DISCRETE + 1] = {
        MODEL_INPUTS(KNOWN_INPUT) MODEL_PARAMETERS(KNOWN_PARAMETER)
        MODEL_DISCRETE_PARAMETERS(KNOWN_DISCRETE) 0 };
    int chosen[N_DISCRETE + 1];
    const char *const state_names[N_STATES + 1] = { MODEL_STATES(STATE_NAME) NULL };
    static unsigned char outputs[OUTPUTS_LENGTH][VARIABLES_LENGTH],
        start[STATES_LENGTH][VARIABLES_LENGTH], derivatives[STATES_LENGTH][VARIABLES_LENGTH];
    uint64_t seed = 0x9E3779B97F4A7C15ULL, memory_seed = 0xD1B54A32D192ED03ULL,
             discrete_seed = 0x94D049BB133111EBULL;
    int sample, i, j;

    for (sample = 0; sample < SAMPLES; sample++) {
        ModelVariables v, w;
        double x[STATES_LENGTH], y[STATES_LENGTH], scale[STATES_LENGTH], memory[MEMORY_LENGTH];
        Results base, after;
        set_default_variables(&v);
        for (j = 0; j < N_KNOWNS; j++) {
            double *value = settable_value(&v, knowns[j]);
            *value = *value != 0.0 ? *value * (0.5 + uniform(&seed)) : 2.0 * uniform(&seed) - 1.0;
        }
        for (j = 0; j < N_DISCRETE; j++) {
            chosen[j] = (int)(uniform(&discrete_seed) * discrete_counts[j]);
            *settable_discrete(&v, knowns[N_KNOWNS + j]) = discrete_values[j][chosen[j]];
        }
        model_state_scales(&v, scale);
        for (i = 0; i < N_STATES; i++) x[i] = scale[i] * (2.4 * uniform(&seed) - 1.2);
        for (i = 0; i < MODEL_N_MEMORY; i++) memory[i] = 2.0 * uniform(&memory_seed) - 1.0;
        evaluate(&v, x, memory, &base);
        for (i = 0; i < N_STATES; i++) {
            for (j = 0; j < N_STATES; j++) y[j] = x[j];
            y[i] = moved(x[i]);
            evaluate(&v, y, memory, &after);
            record(&base, &after, i, outputs, start, derivatives);
        }
        for (j = 0; j < N_KNOWNS; j++) {
            double *value;
            w = v;
            value = settable_value(&w, knowns[j]);
            *value = moved(*value);
            evaluate(&w, x, memory, &after);
            record(&base, &after, N_STATES + j, outputs, start, derivatives);
        }
        for (j = 0; j < N_DISCRETE; j++) {
            if (discrete_counts[j] < 2) continue;
            w = v;
            *settable_discrete(&w, knowns[N_KNOWNS + j])
                = discrete_values[j][(chosen[j] + 1) % discrete_counts[j]];
            evaluate(&w, x, memory, &after);
            record(&base, &after, N_STATES + N_KNOWNS + j, outputs, start, derivatives);
        }
    }
#define PRINT_OUTPUT(name, vr) print("output", #name, outputs[OUTPUT_##name], state_names, knowns);
    MODEL_OUTPUTS(PRINT_OUTPUT)
#if N_STATES > 0
    for (i = 0; i < N_STATES; i++) print("start", state_names[i], start[i], state_names, knowns);
    for (i = 0; i < N_STATES; i++)
        print("derivative", state_names[i], derivatives[i], state_names, knowns);
#endif
    return 0;
}
