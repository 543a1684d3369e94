/* Embedded error-controlled integrator: Dormand-Prince 5(4) with a PI step-size controller
 * (Hairer, Norsett, Wanner, Solving ODEs I, section II.4 and the DOPRI5 code). The right-hand
 * side gets the time too: inputs interpolated over a communication step depend on it. Optional
 * state events: where the problem's event indicator changes sign, the step ends at the crossing,
 * located on DOPRI5's continuous extension, and the problem's state change is applied there. */
#ifndef SOLVER_H
#define SOLVER_H

#include "model_interface.h"

typedef void (*SolverRhs)(const void *context, double t, const double x[STATES_LENGTH],
                          double dx[STATES_LENGTH]);
/* Called after every accepted step with the new time and state. */
typedef void (*SolverObserver)(void *context, double t, const double x[STATES_LENGTH]);

typedef struct {
    SolverRhs rhs;
    const void *rhs_context;
    SolverObserver observer;
    void *observer_context;
    /* state events, all NULL/-1 for none: event_indicator(event_context, t, x) < 0 where the state
       must change, apply_event changes it (returns 1 if it did); a sign change of
       x[event_watch_state] inside a step is searched for a crossing too (the indicator may dip
       below zero and back within one step) */
    double (*event_indicator)(const void *context, double t, const double x[STATES_LENGTH]);
    int (*apply_event)(const void *context, double t, double x[STATES_LENGTH]);
    const void *event_context;
    int event_watch_state;
    int time_dependent;      /* rhs depends on t itself (interpolated inputs), not only on x */
    double rtol;
    double atol[STATES_LENGTH];   /* absolute, in each state's unit */
    unsigned long max_steps; /* per solver_integrate call */
} SolverProblem;

/* What carries over from one call to the next (part of the FMU state). */
typedef struct {
    double h;              /* proposed next step size, s; 0 = choose one */
    double error_previous; /* last accepted error norm, for the PI controller */
} SolverMemory;

typedef struct {
    double steps, rejected, rhs_evaluations; /* counters, doubles so they never wrap */
} SolverStatistics;

typedef enum {
    SOLVER_OK,
    SOLVER_STEP_SIZE_UNDERFLOW,
    SOLVER_NON_FINITE,
    SOLVER_TOO_MANY_STEPS,
    SOLVER_EVENTS_UNSUPPORTED, /* the method cannot locate the problem's state events */
    SOLVER_INPUTS_FAILED       /* the importer failed to give the inputs inside the step */
} SolverStatus;

/* The values of the Enumeration parameter solver, which every hosted model with continuous
   states has (like rtol, atol; an enumeration of the model's table): which embedded method
   integrates a communication step. */
typedef enum {
    SOLVER_DORMAND_PRINCE = 0, /* explicit, order 5(4): solver_integrate (this file) */
    SOLVER_ROSENBROCK = 1      /* linearly implicit ROS2, order 2(3): rosenbrock.h */
} SolverMethod;

/* Integrate x from *t to t_end. On failure *t and x hold the last accepted time and state. */
SolverStatus solver_integrate(const SolverProblem *problem, SolverMemory *memory,
                              SolverStatistics *statistics, double *t, double t_end,
                              double x[STATES_LENGTH]);

const char *solver_status_text(SolverStatus status);

#endif
