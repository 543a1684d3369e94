/* The sampled-data PI controller of sampled_pi.toml: a model of the generic FMI layer without
 * continuous states or event indicators (model_interface.h). */
#ifndef MODEL_H
#define MODEL_H

#include "model_variables.h"

/* The model's memory: the integral I of the error, whether the command was beyond +-u_limit (1)
   or not (0) at the last step, so that each excursion is warned once, and the number of steps
   taken (the integral's decimation). */
enum { MEMORY_INTEGRAL, MEMORY_ABOVE_LIMIT, MEMORY_STEPS, MODEL_N_MEMORY };

#endif
