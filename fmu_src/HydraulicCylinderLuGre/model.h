/* The plant's equations (Tar, Rudas, Bito, Kosuge, eqs. 6-13, with end stops), SI units: the
 * model side of model_interface.h. States x = (y, v, p_A, p_B, z) (the STATE_ indices of the
 * generated table model_variables.h); parameters and inputs come from that table too, so their
 * names, order and defaults are those of models/plant.toml. The friction force is that of the
 * model the parameter friction_model chooses (docs/friction.md). */
#ifndef MODEL_H
#define MODEL_H

#include "model_variables.h"

/* The values of the Enumeration parameter friction_model, the items of plant.toml's
   enumeration FrictionModel (docs/friction.md). */
typedef enum {
    FRICTION_LUGRE = 0,    /* eqs. 12-13, bristle state z */
    FRICTION_STRIBECK = 1, /* static: g(v) tanh(v / v_reg) + F_v v (Broecker and Lemmen) */
    FRICTION_KARNOPP = 2   /* stick model: v = a = 0 held inside |v| < dv_stick until the net
                              force exceeds F_C + F_S, else g(v) sgn(v) + F_v v */
} FrictionModel;

/* Karnopp's piston may pass through the stick band and out within one solver step: the embedded
   solver also looks for a sign change of v inside each step (model_interface.h, state events). */
#define MODEL_EVENT_WATCH_STATE STATE_V

/* The model's memory (model_interface.h): whether p_A and p_B were below 0 Pa (1) or not (0) at
   the last accepted step, so that the observer warns once per excursion. */
#define MODEL_N_MEMORY 2

/* The outputs that are not states, at one instant. */
typedef struct {
    double a;    /* dv/dt, m/s2 (eq. 6) */
    double jerk; /* d(a)/dt with the inputs held constant, m/s3 */
    double F_f;  /* friction force of the chosen model, N (LuGre: eq. 13) */
} ModelAlgebraics;

void model_algebraics(const ModelVariables *p, const double x[N_STATES], ModelAlgebraics *out);

#endif
