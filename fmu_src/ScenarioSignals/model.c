/* The nominal trajectory and the disturbance at t_k = k delta: hydrocyl.control.trajectory's
 * evaluate_array and hydrocyl.control.disturbance's force, written in the order of operations of
 * the Python, so that both give the same doubles wherever numpy's exp, sin and cos are libm's. */
#include <math.h>

#include "model_interface.h"

#define PI 3.141592653589793

/* x ** n as Python computes it: libm's pow (the compiler would otherwise multiply) */
static volatile double three = 3.0;
static double cube(double x) { return pow(x, three); }

void model_outputs(const ModelVariables *v, const double x[STATES_LENGTH],
                   const double memory[MEMORY_LENGTH], const double input_derivatives[INPUTS_LENGTH],
                   double out[OUTPUTS_LENGTH]) {
    const double t = memory[MEMORY_STEP] * v->delta;
    (void)x, (void)input_derivatives;
    if (v->trajectory == TRAJECTORY_PERIODIC) {
        const double w = 2.0 * PI * v->frequency, wt = w * t;
        const double c1 = cos(wt), s1 = sin(wt), c2 = cos(2.0 * wt), s2 = sin(2.0 * wt);
        const double q = 0.25 * v->amplitude;
        out[OUTPUT_y_nom] = v->y_start + q * (1.5 - 2.0 * c1 + 0.5 * c2);
        out[OUTPUT_v_nom] = q * w * (2.0 * s1 - s2);
        out[OUTPUT_a_nom] = q * w * w * 2.0 * (c1 - c2);
        out[OUTPUT_jerk_nom] = q * cube(w) * (4.0 * s2 - 2.0 * s1);
    } else {
        const double rate = 1.0 / v->time_constant, u = rate * t;
        const double scale = (v->y_start - v->y_end) * exp(-u), rate3 = cube(rate);
        out[OUTPUT_y_nom] = v->y_end + scale * (1.0 + u + 0.5 * u * u);
        out[OUTPUT_v_nom] = -scale * rate3 * 0.5 * t * t;
        out[OUTPUT_a_nom] = -scale * rate3 * t * (1.0 - 0.5 * u);
        out[OUTPUT_jerk_nom] = -scale * rate3 * (1.0 - 2.0 * u + 0.5 * u * u);
    }
    out[OUTPUT_F_d] = v->F_d_constant
                      + v->F_d_amplitude * sin(2.0 * PI * v->F_d_frequency * t + v->F_d_phase);
}

/* one more step done: the outputs after it are those of t_(k+1) */
void model_update_discrete_state(const ModelVariables *v, double t, double step,
                                 const double x[STATES_LENGTH], double memory[MEMORY_LENGTH],
                                 ModelWarning warning, void *context) {
    (void)v, (void)t, (void)step, (void)x, (void)warning, (void)context;
    memory[MEMORY_STEP] += 1.0;
}

void model_observe(const ModelVariables *v, double t, const double x[STATES_LENGTH],
                   double memory[MEMORY_LENGTH], ModelWarning warning, void *context) {
    (void)v, (void)t, (void)x, (void)memory, (void)warning, (void)context;
}
