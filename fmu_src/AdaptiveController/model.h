/* The paper's adaptive controller (eqs. 1-5, 14-18) as a sampled-data model of the generic FMI
 * layer (model_interface.h): no continuous states, one control step per co-simulation step. A C
 * port of the Python reference hydrocyl.control.controller (modes none, fixed, varying) with its
 * rough model (eq. 16) and the seeded sensor noise of hydrocyl.control.noise; its variables are
 * those of models/controller.toml (docs/controller-fmu.md). SI units. */
#ifndef MODEL_H
#define MODEL_H

#include "model_variables.h"

/* The codes of the Integer parameters mode, dummy_scaling and jerk_source (controller.toml): the
   indices of hydrocyl.control.controller's ADAPTIVE_MODES, DUMMY_SCALINGS and JERK_SOURCES. */
enum { MODE_NONE = 0, MODE_FIXED = 1, MODE_VARYING = 2 };
enum { SCALING_WEIGHTS = 0, SCALING_CONSTANT = 1 };
enum { JERK_DIFFERENCE = 0, JERK_ANALYTIC = 1 };

/* The most jerks eqs. 17-18 sum (memory / delta), hydrocyl.models.ranges.MAX_MEMORY_STEPS. */
#define MAX_MEMORY_STEPS 1000

/* The model's memory (model_interface.h): the signals of the last step (the outputs), the
 * lock-up counts, the step counter k, the previous acceleration and commanded jerk, and the
 * histories of eqs. 17-18 as rings (newest at the head, which moves down by one per push), with
 * the weights of the last beta. */
enum {
    MEMORY_JERK_DESIRED, MEMORY_JERK_OBSERVED, MEMORY_JERK_COMMANDED, MEMORY_BETA,
    MEMORY_S_MINUS_I_NORM, MEMORY_U,
    MEMORY_LOCKUP_EPISODES, MEMORY_LOCKUP_LONGEST, MEMORY_LOCKUP_RUN,
    MEMORY_STEP,                /* k: control steps done */
    MEMORY_PREVIOUS_ACCELERATION, MEMORY_PREVIOUS_COMMANDED,
    MEMORY_SIGN_SUM,            /* sum of the signs of the last memory/delta observed jerks */
    MEMORY_HEAD,                /* head of the sign, desired and observed rings */
    MEMORY_COMMANDED_HEAD,      /* head of the commanded ring */
    MEMORY_WEIGHTS_KEY,         /* 1 + |sign sum| of the weights kept, 0 = none */
    MEMORY_WEIGHTS_BETA, MEMORY_WEIGHTS_TOTAL,
    MEMORY_WARNED,              /* 1 once a step size other than delta was warned about */
    MEMORY_SIGNS,
    MEMORY_DESIRED = MEMORY_SIGNS + MAX_MEMORY_STEPS,
    MEMORY_OBSERVED = MEMORY_DESIRED + MAX_MEMORY_STEPS,
    MEMORY_COMMANDED = MEMORY_OBSERVED + MAX_MEMORY_STEPS,
    MEMORY_WEIGHTS = MEMORY_COMMANDED + MAX_MEMORY_STEPS,
    MODEL_N_MEMORY = MEMORY_WEIGHTS + MAX_MEMORY_STEPS
};

#endif
