/* A scenario's signals as a sampled-data model of the generic FMI layer (model_interface.h): the
 * nominal trajectory with its derivatives up to the jerk (hydrocyl.control.trajectory) and the
 * disturbance force (hydrocyl.control.disturbance) at t_k = k delta, k the communication steps
 * done, so that a closed loop of plant, controller and scenario needs nothing from Python
 * (docs/controller-fmu.md). Its variables are those of models/scenario_signals.toml. */
#ifndef MODEL_H
#define MODEL_H

#include "model_variables.h"

/* The codes of the Integer parameter trajectory (scenario_signals.toml): the indices of
   hydrocyl.control.trajectory's TRAJECTORY_KINDS. */
enum { TRAJECTORY_ASYMPTOTIC = 0, TRAJECTORY_PERIODIC = 1 };

/* The model's memory: the steps done k (the outputs are those of t_k, in initialization mode
   too, where k = 0). */
enum { MEMORY_STEP, MODEL_N_MEMORY };

#endif
