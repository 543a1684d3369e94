/* The model's variables as its generated table model_variables.h lists them: kinds, names,
 * defaults, lookup by value reference, the checks of every parameter and the relations between
 * them. Table-driven, the same for every model (see model_interface.h). */
#include <math.h>
#include <stdio.h>

#include "model_interface.h"
#include "solver.h"

#define OUTPUT_VR(name, vr) VR_##name = vr,
#define INPUT_VR(name, vr, start) VR_##name = vr,
#define PARAMETER_VR(name, vr, start, check) VR_##name = vr,
#define DISCRETE_VR(name, vr, start, type) VR_##name = vr,
#define DERIVATIVE_VR(index, name, vr, unit, derivative_vr) VR_der_##name = derivative_vr,
enum { MODEL_OUTPUTS(OUTPUT_VR) MODEL_INPUTS(INPUT_VR) MODEL_PARAMETERS(PARAMETER_VR)
       MODEL_DISCRETE_PARAMETERS(DISCRETE_VR) MODEL_STATES(DERIVATIVE_VR) };

VariableKind variable_kind(unsigned int vr) {
#define OUTPUT_KIND(name, vr) case VR_##name: return KIND_OUTPUT;
#define INPUT_KIND(name, vr, start) case VR_##name: return KIND_INPUT;
#define PARAMETER_KIND(name, vr, start, check) case VR_##name: return KIND_PARAMETER;
#define DISCRETE_KIND(name, vr, start, type) case VR_##name: return KIND_PARAMETER;
#define DERIVATIVE_KIND(index, name, vr, unit, derivative_vr) case VR_der_##name: \
    return KIND_DERIVATIVE;
    switch (vr) {
    MODEL_OUTPUTS(OUTPUT_KIND)
    MODEL_INPUTS(INPUT_KIND)
    MODEL_PARAMETERS(PARAMETER_KIND)
    MODEL_DISCRETE_PARAMETERS(DISCRETE_KIND)
    MODEL_STATES(DERIVATIVE_KIND)
    default: return KIND_UNKNOWN;
    }
}

VariableType variable_type(unsigned int vr) {
#define DISCRETE_TYPE(name, vr, start, type) case VR_##name: return type;
    switch (vr) {
    MODEL_DISCRETE_PARAMETERS(DISCRETE_TYPE)
    default: return TYPE_REAL;
    }
}

const char *variable_allowed(unsigned int vr) {
#define DISCRETE_ALLOWED(name, vr, start, type) case VR_##name: return ALLOWED_##name##_TEXT;
    switch (vr) {
    MODEL_DISCRETE_PARAMETERS(DISCRETE_ALLOWED)
    default: return "a finite number";
    }
}

const char *variable_name(unsigned int vr) {
#define OUTPUT_NAME(name, vr) case VR_##name: return #name;
#define INPUT_NAME(name, vr, start) case VR_##name: return #name;
#define PARAMETER_NAME(name, vr, start, check) case VR_##name: return #name;
#define DISCRETE_NAME(name, vr, start, type) case VR_##name: return #name;
#define DERIVATIVE_NAME(index, name, vr, unit, derivative_vr) case VR_der_##name: \
    return "der(" #name ")";
    switch (vr) {
    MODEL_OUTPUTS(OUTPUT_NAME)
    MODEL_INPUTS(INPUT_NAME)
    MODEL_PARAMETERS(PARAMETER_NAME)
    MODEL_DISCRETE_PARAMETERS(DISCRETE_NAME)
    MODEL_STATES(DERIVATIVE_NAME)
    default: return "?";
    }
}

int output_index(unsigned int vr) {
#define OUTPUT_CASE(name, vr) case VR_##name: return OUTPUT_##name;
    switch (vr) {
    MODEL_OUTPUTS(OUTPUT_CASE)
    default: return -1;
    }
}

int derivative_index(unsigned int vr) {
#define DERIVATIVE_CASE(index, name, vr, unit, derivative_vr) case VR_der_##name: return index;
    switch (vr) {
    MODEL_STATES(DERIVATIVE_CASE)
    default: return -1;
    }
}

int input_index(unsigned int vr) {
#define INPUT_CASE(name, vr, start) case VR_##name: return INPUT_##name;
    switch (vr) {
    MODEL_INPUTS(INPUT_CASE)
    default: return -1;
    }
}

double *settable_value(ModelVariables *v, unsigned int vr) {
#define INPUT_POINTER(name, vr, start) case VR_##name: return &v->name;
#define PARAMETER_POINTER(name, vr, start, check) case VR_##name: return &v->name;
    switch (vr) {
    MODEL_INPUTS(INPUT_POINTER)
    MODEL_PARAMETERS(PARAMETER_POINTER)
    default: return NULL;
    }
}

int variable_allows(unsigned int vr, int value) {
#define DISCRETE_ALLOWS(name, vr, start, type) case VR_##name: return ALLOWED_##name(value);
    switch (vr) {
    MODEL_DISCRETE_PARAMETERS(DISCRETE_ALLOWS)
    default: (void)value; return 0;
    }
}

int *settable_discrete(ModelVariables *v, unsigned int vr) {
#define DISCRETE_POINTER(name, vr, start, type) case VR_##name: return &v->name;
    switch (vr) {
    MODEL_DISCRETE_PARAMETERS(DISCRETE_POINTER)
    default: (void)v; return NULL;
    }
}

void model_state_scales(const ModelVariables *v, double scale[STATES_LENGTH]) {
#define SET_SCALE(index, expression) scale[index] = expression;
    MODEL_STATE_SCALES(SET_SCALE)
#undef SET_SCALE
    (void)v, (void)scale; /* (a model without continuous states) */
}

void set_default_variables(ModelVariables *v) {
#define INPUT_DEFAULT(name, vr, start) v->name = start;
#define PARAMETER_DEFAULT(name, vr, start, check) v->name = start;
#define DISCRETE_DEFAULT(name, vr, start, type) v->name = start;
    MODEL_INPUTS(INPUT_DEFAULT)
    MODEL_PARAMETERS(PARAMETER_DEFAULT)
    MODEL_DISCRETE_PARAMETERS(DISCRETE_DEFAULT)
}

#define CHECK_positive(x) ((x) > 0.0)
#define CHECK_non_negative(x) ((x) >= 0.0)
#define CHECK_finite(x) isfinite(x)
#define CHECK_positive_TEXT "positive"
#define CHECK_non_negative_TEXT "non-negative"
#define CHECK_finite_TEXT "finite"

int check_variables(const ModelVariables *v, char *message, size_t size) {
#define CHECK_PARAMETER(name, vr, start, check) \
    if (!(isfinite(v->name) && check(v->name))) { \
        snprintf(message, size, "parameter " #name " = %g must be " check##_TEXT, v->name); \
        return 0; \
    }
#define CHECK_RELATION(left_name, left, operator, right_text, right, right_is_parameter, phrase) \
    if (!((left) operator (right))) { \
        if (right_is_parameter) \
            snprintf(message, size, "parameter " left_name " = %g " phrase " " right_text \
                     " = %g", left, right); \
        else \
            snprintf(message, size, "parameter " left_name " = %g " phrase " " right_text, left); \
        return 0; \
    }
#define CHECK_DISCRETE(name, vr, start, type) \
    if (!ALLOWED_##name(v->name)) { \
        snprintf(message, size, "parameter " #name " = %d must be " ALLOWED_##name##_TEXT, \
                 v->name); \
        return 0; \
    }
    MODEL_PARAMETERS(CHECK_PARAMETER)
    MODEL_DISCRETE_PARAMETERS(CHECK_DISCRETE)
    MODEL_RELATIONS(CHECK_RELATION)
#if N_STATES > 0
    if (v->solver == SOLVER_ROSENBROCK && model_has_state_events(v)) {
        snprintf(message, size, "parameter solver = 1 (Rosenbrock) does not locate state events, "
                 "which these parameters give the model: use solver = 0 (Dormand-Prince)");
        return 0;
    }
#endif
    (void)v, (void)message, (void)size; /* (a model without parameters) */
    return 1;
}
