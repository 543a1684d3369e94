/* What the generic FMI layers (fmi2Functions.c, fmi3Functions.c, instance.c, fmu_state.c,
 * cosimulation.c) know of a model, after the Modelica Association's Reference FMUs (their
 * include/model.h): its table model_variables.h (generated from the model's table in models/:
 * variables, value references, defaults, checks, states, relations), its model.h (the struct
 * ModelVariables of its parameters and inputs and MODEL_N_MEMORY) and the functions below. Nothing
 * else of the model is known on the FMI side.
 *
 * To host another model: write its table, and a folder named after its model identifier beside
 * this one with its model.h and the C files that implement the functions marked "model" below
 * (docs/fmu.md, "Hosting another model"). The files of this folder stay as they are. */
#ifndef MODEL_INTERFACE_H
#define MODEL_INTERFACE_H

#include <stddef.h>

#include "model.h"

/* The outputs in table order: the index of each in model_outputs' array. */
#define MODEL_OUTPUT_INDEX(name, vr) OUTPUT_##name,
enum { MODEL_OUTPUTS(MODEL_OUTPUT_INDEX) N_OUTPUTS };
/* The inputs in table order: the index of each in the input-derivative array. */
#define MODEL_INPUT_INDEX(name, vr, start) INPUT_##name,
enum { MODEL_INPUTS(MODEL_INPUT_INDEX) N_INPUTS };

/* The lengths of the arrays of states, event indicators, inputs, outputs and memory: a model may
   have none of one (a sampled-data model has no continuous states), and C has no empty arrays.
   Loops run to the counts (N_STATES, ...). */
#define AT_LEAST_ONE(n) ((n) > 0 ? (n) : 1)
#define STATES_LENGTH AT_LEAST_ONE(N_STATES)
#define INDICATORS_LENGTH AT_LEAST_ONE(N_EVENT_INDICATORS)
#define INPUTS_LENGTH AT_LEAST_ONE(N_INPUTS)
#define OUTPUTS_LENGTH AT_LEAST_ONE(N_OUTPUTS)
#define MEMORY_LENGTH AT_LEAST_ONE(MODEL_N_MEMORY)

/* ---- from the table (variables.c, the same for every model) ------------------------------ */

/* KIND_DERIVATIVE: der(x) of a state x, the model exchange interface's derivative variables */
typedef enum {
    KIND_UNKNOWN, KIND_OUTPUT, KIND_INPUT, KIND_PARAMETER, KIND_DERIVATIVE
} VariableKind;

/* FMI's type of a variable: TYPE_REAL for every output, input and derivative; a parameter's as
   its table declares it (an Integer, Boolean or Enumeration parameter is an int in
   ModelVariables, MODEL_DISCRETE_PARAMETERS). */
typedef enum { TYPE_REAL, TYPE_INTEGER, TYPE_BOOLEAN, TYPE_ENUMERATION, N_TYPES } VariableType;

VariableKind variable_kind(unsigned int vr);
VariableType variable_type(unsigned int vr); /* TYPE_REAL for an unknown value reference too */
/* what a discrete parameter may be, in words (its table's items or bounds) */
const char *variable_allowed(unsigned int vr);
int variable_allows(unsigned int vr, int value); /* a value the discrete parameter vr may take */
const char *variable_name(unsigned int vr);  /* "?" for an unknown value reference */
int output_index(unsigned int vr);           /* index into model_outputs' array, -1 if none */
int derivative_index(unsigned int vr);       /* the state whose derivative vr is, -1 if none */
int input_index(unsigned int vr);            /* INPUT_<name> of an input, -1 if none */
double *settable_value(ModelVariables *v, unsigned int vr); /* input or Real parameter, else NULL */
int *settable_discrete(ModelVariables *v, unsigned int vr);  /* a discrete parameter, else NULL */
void set_default_variables(ModelVariables *v);

/* Nominal magnitude of each state (the table's state scales), the scale of the solver's absolute
   tolerance. */
void model_state_scales(const ModelVariables *v, double scale[STATES_LENGTH]);

/* Every parameter's own check and every relation of the table: 1 when all hold, else 0 with
   the first violation described in message ("parameter NAME = VALUE must ..."). */
int check_variables(const ModelVariables *v, char *message, size_t size);

/* ---- model: every model ------------------------------------------------------------------- */

/* Every output at one instant, indexed by OUTPUT_<name>, from the state x, the model's memory
 * (model_update_discrete_state) and the inputs in v. input_derivatives: d/dt of each input at
 * that instant (INPUT_<name>; 0 while an input is held), for outputs that are time derivatives
 * themselves. */
void model_outputs(const ModelVariables *v, const double x[STATES_LENGTH],
                   const double memory[MEMORY_LENGTH],
                   const double input_derivatives[INPUTS_LENGTH],
                   double out[OUTPUTS_LENGTH]);

/* Reports a warning (printf-style) to the FMI layer, which logs it and returns a warning status. */
typedef void (*ModelWarning)(void *context, const char *format, ...);

/* The model's memory: MODEL_N_MEMORY values (model.h), all 0 at instantiation, the model's to
 * keep between calls and part of the FMU state; the two functions below may change it. */

/* Called at initialization and after every accepted solver step (a model without continuous
 * states: at the end of every co-simulation step) with the new time and state: watches for
 * conditions the equations do not cover. */
void model_observe(const ModelVariables *v, double t, const double x[STATES_LENGTH],
                   double memory[MEMORY_LENGTH], ModelWarning warning, void *context);

/* The discrete state of a sampled-data model: called once per co-simulation step, at its start
 * t (the inputs in v those set for t) before the continuous states are integrated over the
 * step's size step. Outputs read after the step see the memory it left (with the inputs of
 * t + step where they were given inside the step). A model that samples nothing leaves memory as
 * it is. Model exchange has no communication steps: a model that updates its memory here offers
 * co-simulation only (its table's [model] interfaces). */
void model_update_discrete_state(const ModelVariables *v, double t, double step,
                                 const double x[STATES_LENGTH],
                                 double memory[MEMORY_LENGTH], ModelWarning warning,
                                 void *context);

/* ---- model: a model with continuous states (N_STATES > 0) --------------------------------- */

/* The state at initialization, from the parameters. */
void model_start_state(const ModelVariables *v, double x[STATES_LENGTH]);

/* dx/dt. A derivative that is NaN marks a state outside the model's range, which the solver
 * treats as a failed step. */
void model_derivatives(const ModelVariables *v, const double x[STATES_LENGTH],
                       double dx[STATES_LENGTH]);

/* State events: discontinuities the embedded solver handles inside a communication step (a model
 * without them returns 0 from model_has_state_events). The indicator falls below zero where the
 * state must change (e.g. where a stick-slip model must stick); the solver ends its step at
 * the located crossing and calls model_apply_state_event, which changes the state there and
 * returns 1 if it did. It also looks for a sign change of x[MODEL_EVENT_WATCH_STATE] inside a
 * step (model.h; -1 for none). Model exchange reports the same indicator among
 * model_event_indicators and applies the change in fmi2NewDiscreteStates. */
int model_has_state_events(const ModelVariables *v);
double model_state_event_indicator(const ModelVariables *v, const double x[STATES_LENGTH]);
int model_apply_state_event(const ModelVariables *v, double x[STATES_LENGTH]);

/* ---- model: a model with event indicators (N_EVENT_INDICATORS > 0) ------------------------ */

/* The event indicators (N_EVENT_INDICATORS, named in the table): a sign change of one is an event
 * (model exchange: where the right-hand side switches between branches). */
void model_event_indicators(const ModelVariables *v, const double x[STATES_LENGTH],
                            double indicators[INDICATORS_LENGTH]);

#endif
