/* The closed loop stepped entirely in C (hydrocyl bench compiled, docs/controller-fmu.md#speed):
 * the plant, controller and scenario-signals FMUs' binaries dlopened and stepped every control
 * period in the order of hydrocyl run's master loop (delay 0):
 *
 *   t_k = k delta: the plant's F_d := the scenario's F_d(t_k) (U held); read the plant's outputs;
 *   the controller's inputs := the plant's measurements and the scenario's nominal trajectory;
 *   controller doStep; the plant's U := the controller's U; plant doStep; scenario doStep.
 *
 * usage: closed_loop PLAN OUT.csv [RUNS]
 *
 * PLAN (written by hydrocyl bench compiled) is whitespace-separated text: "steps delta", then
 * per component (scenario, plant, controller) "binary guid nparameters" and that many
 * "type value_reference value" triples (type R: fmi2SetReal, I: fmi2SetInteger), then the value
 * references of the connections: the scenario's
 * y_nom v_nom a_nom jerk_nom F_d, the plant's U F_d y v a jerk p_A p_B, the controller's y v a
 * p_A p_B jerk y_nom v_nom a_nom jerk_nom U. RUNS (default 1) whole runs, one after the other:
 * each reads the plan, instantiates and initializes the FMUs, steps them and frees them. OUT.csv
 * gets the last run's "y,y_nom" at every t_k; stdout the stepping loops' wall-clock seconds,
 * summed over the runs. Exits 1 on any FMI error. ci/memcheck.sh runs it under valgrind. */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2FunctionTypes.h"

typedef struct {
    void *library;
    fmi2Component c;
    fmi2InstantiateTYPE *instantiate;
    fmi2SetupExperimentTYPE *setup_experiment;
    fmi2EnterInitializationModeTYPE *enter_initialization;
    fmi2ExitInitializationModeTYPE *exit_initialization;
    fmi2TerminateTYPE *terminate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetRealTYPE *set_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
} Fmu;

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env, (void)category;
    if (status > fmi2OK) fprintf(stderr, "%s: %s\n", instance, message);
}

static const fmi2CallbackFunctions callbacks = { logger, calloc, free, NULL, NULL };

static void fail(const char *what) {
    fprintf(stderr, "closed_loop: %s\n", what);
    exit(1);
}

/* (through a void * lvalue: ISO C has no conversion of dlsym's object pointer to a function
   pointer) */
#define LOAD(fmu, field, name) \
    do { \
        *(void **)(&(fmu)->field) = dlsym((fmu)->library, name); \
        if (!(fmu)->field) fail(name); \
    } while (0)

static void check(fmi2Status status, const char *what) {
    if (status > fmi2Warning) fail(what);
}

/* reads one component of the plan, instantiates and initializes it */
static void open_fmu(FILE *plan, Fmu *fmu, const char *name) {
    char binary[4096], guid[128];
    int n, i;
    if (fscanf(plan, "%4095s %127s %d", binary, guid, &n) != 3) fail("a component of the plan");
    fmu->library = dlopen(binary, RTLD_NOW | RTLD_LOCAL);
    if (!fmu->library) fail(dlerror());
    LOAD(fmu, instantiate, "fmi2Instantiate");
    LOAD(fmu, setup_experiment, "fmi2SetupExperiment");
    LOAD(fmu, enter_initialization, "fmi2EnterInitializationMode");
    LOAD(fmu, exit_initialization, "fmi2ExitInitializationMode");
    LOAD(fmu, terminate, "fmi2Terminate");
    LOAD(fmu, free_instance, "fmi2FreeInstance");
    LOAD(fmu, set_real, "fmi2SetReal");
    LOAD(fmu, set_integer, "fmi2SetInteger");
    LOAD(fmu, get_real, "fmi2GetReal");
    LOAD(fmu, do_step, "fmi2DoStep");
    fmu->c = fmu->instantiate(name, fmi2CoSimulation, guid, "", &callbacks, fmi2False, fmi2False);
    if (!fmu->c) fail("fmi2Instantiate");
    check(fmu->setup_experiment(fmu->c, fmi2False, 0.0, 0.0, fmi2False, 0.0),
          "fmi2SetupExperiment");
    check(fmu->enter_initialization(fmu->c), "fmi2EnterInitializationMode");
    for (i = 0; i < n; i++) {
        unsigned int vr;
        char type;
        double value;
        fmi2Integer integer;
        if (fscanf(plan, " %c %u", &type, &vr) != 2) fail("a parameter of the plan");
        if (type == 'R' && fscanf(plan, "%lf", &value) == 1)
            check(fmu->set_real(fmu->c, &vr, 1, &value), "fmi2SetReal (parameter)");
        else if (type == 'I' && fscanf(plan, "%d", &integer) == 1)
            check(fmu->set_integer(fmu->c, &vr, 1, &integer), "fmi2SetInteger (parameter)");
        else
            fail("a parameter of the plan");
    }
    check(fmu->exit_initialization(fmu->c), "fmi2ExitInitializationMode");
}

static void close_fmu(Fmu *fmu) {
    check(fmu->terminate(fmu->c), "fmi2Terminate");
    fmu->free_instance(fmu->c);
    dlclose(fmu->library);
}

static void read_references(FILE *plan, fmi2ValueReference *vr, int n) {
    int i;
    for (i = 0; i < n; i++)
        if (fscanf(plan, "%u", &vr[i]) != 1) fail("a value reference of the plan");
}

/* One whole run of the plan: set-up, the timed stepping, the FMUs freed. Fills y and y_nom
 * (allocated here, *steps long); returns the stepping's wall-clock seconds. */
static double run(const char *plan_path, long *steps, double **y, double **y_nom) {
    FILE *plan;
    Fmu scenario, plant, controller;
    fmi2ValueReference signals_vr[5], plant_inputs_vr[2], plant_outputs_vr[6], controller_vr[11];
    double signals[5], plant_inputs[2] = { 0.0, 0.0 }, plant_outputs[6], measured[10], U;
    double delta;
    long k;
    struct timespec start, end;
    plan = fopen(plan_path, "r");
    if (!plan) fail(plan_path);
    if (fscanf(plan, "%ld %lf", steps, &delta) != 2 || *steps < 1) fail("steps and delta");
    open_fmu(plan, &scenario, "scenario");
    open_fmu(plan, &plant, "plant");
    open_fmu(plan, &controller, "controller");
    read_references(plan, signals_vr, 5);
    read_references(plan, plant_inputs_vr, 2);
    read_references(plan, plant_outputs_vr, 6);
    read_references(plan, controller_vr, 11);
    fclose(plan);
    *y = malloc(*steps * sizeof **y);
    *y_nom = malloc(*steps * sizeof **y_nom);
    if (!*y || !*y_nom) fail("out of memory");

    clock_gettime(CLOCK_MONOTONIC, &start);
    for (k = 0; k < *steps; k++) {
        const double t = k * delta;
        int i;
        check(scenario.get_real(scenario.c, signals_vr, 5, signals), "fmi2GetReal (scenario)");
        plant_inputs[1] = signals[4];                       /* F_d(t_k), U held */
        check(plant.set_real(plant.c, plant_inputs_vr, 2, plant_inputs), "fmi2SetReal (plant)");
        check(plant.get_real(plant.c, plant_outputs_vr, 6, plant_outputs), "fmi2GetReal (plant)");
        /* the plant's outputs are y v a jerk p_A p_B; the controller takes y v a p_A p_B jerk */
        measured[0] = plant_outputs[0], measured[1] = plant_outputs[1];
        measured[2] = plant_outputs[2], measured[3] = plant_outputs[4];
        measured[4] = plant_outputs[5], measured[5] = plant_outputs[3];
        for (i = 0; i < 4; i++) measured[6 + i] = signals[i];
        check(controller.set_real(controller.c, controller_vr, 10, measured), "fmi2SetReal (controller)");
        check(controller.do_step(controller.c, t, delta, fmi2True), "fmi2DoStep (controller)");
        check(controller.get_real(controller.c, &controller_vr[10], 1, &U), "fmi2GetReal (controller)");
        plant_inputs[0] = U;
        check(plant.set_real(plant.c, plant_inputs_vr, 2, plant_inputs), "fmi2SetReal (plant)");
        check(plant.do_step(plant.c, t, delta, fmi2True), "fmi2DoStep (plant)");
        check(scenario.do_step(scenario.c, t, delta, fmi2True), "fmi2DoStep (scenario)");
        (*y)[k] = plant_outputs[0];
        (*y_nom)[k] = signals[0];
    }
    clock_gettime(CLOCK_MONOTONIC, &end);
    close_fmu(&scenario), close_fmu(&plant), close_fmu(&controller);
    return (double)(end.tv_sec - start.tv_sec) + 1e-9 * (double)(end.tv_nsec - start.tv_nsec);
}

int main(int argc, char **argv) {
    FILE *out;
    double *y = NULL, *y_nom = NULL, seconds = 0.0;
    long steps = 0, runs = 1, r, k;
    if (argc < 3 || argc > 4 || (argc == 4 && (runs = atol(argv[3])) < 1))
        fail("usage: closed_loop PLAN OUT.csv [RUNS]");
    for (r = 0; r < runs; r++) {
        free(y), free(y_nom);
        seconds += run(argv[1], &steps, &y, &y_nom);
    }
    out = fopen(argv[2], "w");
    if (!out) fail(argv[2]);
    fprintf(out, "y,y_nom\n");
    for (k = 0; k < steps; k++) fprintf(out, "%.17g,%.17g\n", y[k], y_nom[k]);
    fclose(out);
    printf("%.9f\n", seconds);
    free(y), free(y_nom);
    return 0;
}
