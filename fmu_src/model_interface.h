/* What the generic FMI layers (fmi2Functions.c, fmi3Functions.c, instance.c, fmu_state.c,
 * cosimulation.c) know of a model, after the Modelica Association's Reference FMUs (their
 * include/model.h): its table model_variables.h (generated from models/plant.toml: variables,
 * value references, defaults, checks, states, relations), its model.h (the struct ModelVariables
 * of its parameters and inputs and MODEL_N_MEMORY) and the functions below. Nothing else of the
 * model is known on the FMI side.
 *
 * To host another model: write its table (outputs, inputs, parameters, states, relations),
 * regenerate model_variables.h, and write a model.h and a model.c that implement the functions
 * marked "model" below. variables.c, solver.c and the generic FMI layers stay as they are. */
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

/* ---- from the table (variables.c, the same for every model) ------------------------------ */

/* KIND_DERIVATIVE: der(x) of a state x, the model exchange interface's derivative variables */
typedef enum {
    KIND_UNKNOWN, KIND_OUTPUT, KIND_INPUT, KIND_PARAMETER, KIND_DERIVATIVE
} VariableKind;

VariableKind variable_kind(unsigned int vr);
const char *variable_name(unsigned int vr);  /* "?" for an unknown value reference */
int output_index(unsigned int vr);           /* index into model_outputs' array, -1 if none */
int derivative_index(unsigned int vr);       /* the state whose derivative vr is, -1 if none */
int input_index(unsigned int vr);            /* INPUT_<name> of an input, -1 if none */
double *settable_value(ModelVariables *v, unsigned int vr);  /* input or parameter, else NULL */
void set_default_variables(ModelVariables *v);

/* Nominal magnitude of each state (the table's state scales), the scale of the solver's absolute
   tolerance. */
void model_state_scales(const ModelVariables *v, double scale[N_STATES]);

/* Every parameter's own check and every relation of the table: 1 when all hold, else 0 with
   the first violation described in message ("parameter NAME = VALUE must ..."). */
int check_variables(const ModelVariables *v, char *message, size_t size);

/* ---- model (model.c) ------------------------------------------------------------------------ */

/* The state at initialization, from the parameters. */
void model_start_state(const ModelVariables *v, double x[N_STATES]);

/* dx/dt. A derivative that is NaN marks a state outside the model's range, which the solver
 * treats as a failed step. */
void model_derivatives(const ModelVariables *v, const double x[N_STATES], double dx[N_STATES]);

/* Every output at one instant, indexed by OUTPUT_<name>. input_derivatives: d/dt of each input
 * at that instant (INPUT_<name>; 0 while an input is held), for outputs that are time
 * derivatives themselves. */
void model_outputs(const ModelVariables *v, const double x[N_STATES],
                   const double input_derivatives[N_INPUTS], double out[N_OUTPUTS]);

/* The event indicators (N_EVENT_INDICATORS, named in the table): a sign change of one is an event
 * (model exchange: where the right-hand side switches between branches). */
void model_event_indicators(const ModelVariables *v, const double x[N_STATES],
                            double indicators[N_EVENT_INDICATORS]);

/* State events: discontinuities the embedded solver handles inside a communication step (a model
 * without them returns 0 from model_has_state_events). The indicator falls below zero where the
 * state must change (e.g. a stick friction model's stick condition); the solver ends its step at
 * the located crossing and calls model_apply_state_event, which changes the state there and
 * returns 1 if it did. It also looks for a sign change of x[MODEL_EVENT_WATCH_STATE] inside a
 * step (model.h). Model exchange reports the same indicator among model_event_indicators and
 * applies the change in fmi2NewDiscreteStates. */
int model_has_state_events(const ModelVariables *v);
double model_state_event_indicator(const ModelVariables *v, const double x[N_STATES]);
int model_apply_state_event(const ModelVariables *v, double x[N_STATES]);

/* Reports a warning (printf-style) to the FMI layer, which logs it and returns a warning status. */
typedef void (*ModelWarning)(void *context, const char *format, ...);

/* Called at initialization and after every accepted solver step with the new time and state:
 * watches for conditions the equations do not cover. memory (MODEL_N_MEMORY flags, all 0 at
 * instantiation) is the model's to keep between calls; it is part of the FMU state. */
void model_observe(const ModelVariables *v, double t, const double x[N_STATES],
                   int memory[MODEL_N_MEMORY], ModelWarning warning, void *context);

#endif
