/* u = k_p e + k_i I (negated when reverse), with I += e h decimation once every decimation-th
 * communication step h (forward Euler, as a digital controller sums its samples, here at a
 * lower rate: the table's Integer and Boolean parameters). */
#include <math.h>

#include "model_interface.h"

static double command(const ModelVariables *v, const double memory[MEMORY_LENGTH]) {
    const double u = v->k_p * v->e + v->k_i * memory[MEMORY_INTEGRAL];
    return v->reverse ? -u : u;
}

void model_outputs(const ModelVariables *v, const double x[STATES_LENGTH],
                   const double memory[MEMORY_LENGTH], const double input_derivatives[INPUTS_LENGTH],
                   double out[OUTPUTS_LENGTH]) {
    (void)x, (void)input_derivatives;
    out[OUTPUT_u] = command(v, memory);
}

void model_update_discrete_state(const ModelVariables *v, double t, double step,
                                 const double x[STATES_LENGTH], double memory[MEMORY_LENGTH],
                                 ModelWarning warning, void *context) {
    (void)t, (void)x, (void)warning, (void)context;
    memory[MEMORY_STEPS] += 1.0;
    if (fmod(memory[MEMORY_STEPS], v->decimation) == 0.0)
        memory[MEMORY_INTEGRAL] += v->e * step * v->decimation;
}

void model_observe(const ModelVariables *v, double t, const double x[STATES_LENGTH],
                   double memory[MEMORY_LENGTH], ModelWarning warning, void *context) {
    const double u = command(v, memory);
    const int above = fabs(u) > v->u_limit;
    (void)x;
    if (above && memory[MEMORY_ABOVE_LIMIT] == 0.0)
        warning(context, "u = %g beyond u_limit = %g at t = %.9g s", u, v->u_limit, t);
    memory[MEMORY_ABOVE_LIMIT] = above ? 1.0 : 0.0;
}
