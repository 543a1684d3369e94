/* Drives the FMI 3.0 plant FMU's binary the way an importer does, for the memory checker
 * (ci/memcheck.sh runs it under valgrind): dlopen, then repeatedly a co-simulation instance
 * (initialize, step, get, FMU states got, serialized, deserialized, set; some left for
 * fmi3FreeInstance to free; a call in the wrong state; reset) and a model exchange instance
 * (event iteration, continuous-time calls, event indicators, terminate), each freed.
 * Exits non-zero when any call returns an unexpected status.
 *
 * usage: fmu3_loop BINARY.so [LOOPS]   (default 3 loops)
 *
 * Compile with -I <FMU>/sources (model_variables.h: instantiation token, value references) and
 * -I <fmpy>/c-code (the FMI 3.0 headers). */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi3FunctionTypes.h"
#include "model_variables.h"

#define OUTPUT_VR(name, vr) VR_##name = vr,
#define INPUT_VR(name, vr, start) VR_##name = vr,
#define PARAMETER_VR(name, vr, start, check) VR_##name = vr,
enum { MODEL_OUTPUTS(OUTPUT_VR) MODEL_INPUTS(INPUT_VR) MODEL_PARAMETERS(PARAMETER_VR) };

#define FUNCTIONS(X) \
    X(fmi3InstantiateCoSimulation) X(fmi3InstantiateModelExchange) X(fmi3FreeInstance) \
    X(fmi3EnterInitializationMode) X(fmi3ExitInitializationMode) X(fmi3Terminate) X(fmi3Reset) \
    X(fmi3GetFloat64) X(fmi3SetFloat64) X(fmi3DoStep) X(fmi3GetFMUState) X(fmi3SetFMUState) \
    X(fmi3FreeFMUState) X(fmi3SerializedFMUStateSize) X(fmi3SerializeFMUState) \
    X(fmi3DeserializeFMUState) X(fmi3UpdateDiscreteStates) X(fmi3EnterContinuousTimeMode) \
    X(fmi3EnterEventMode) X(fmi3GetContinuousStates) X(fmi3SetContinuousStates) \
    X(fmi3GetContinuousStateDerivatives) X(fmi3GetEventIndicators) X(fmi3SetTime) \
    X(fmi3CompletedIntegratorStep)

#define DECLARE(name) static name##TYPE *name;
FUNCTIONS(DECLARE)

static int failures = 0;
static unsigned long messages = 0;

static void log_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                        fmi3String message) {
    (void)env, (void)status, (void)category, (void)message;
    messages++;
}

static void expect(fmi3Status got, fmi3Status wanted, const char *what, int line) {
    if (got != wanted) {
        fprintf(stderr, "line %d: %s returned %d, expected %d\n", line, what, got, wanted);
        failures++;
    }
}
#define EXPECT(call, wanted) expect(call, wanted, #call, __LINE__)

static void cosimulation(void) {
    const fmi3ValueReference inputs[2] = { VR_U, VR_F_d }, outputs[2] = { VR_y, VR_p_A };
    const fmi3ValueReference mass = VR_m;
    const double u[2] = { 0.5, 100.0 }, m = 60.0;
    double y[2], t = 0.0, last;
    fmi3Boolean event, terminate, early;
    fmi3FMUState kept = NULL, restored = NULL, left = NULL;
    size_t size = 0;
    unsigned char *bytes;
    int k;
    fmi3Instance c = fmi3InstantiateCoSimulation("cs", MODEL_GUID, NULL, fmi3False, fmi3True,
                                                 fmi3False, fmi3False, NULL, 0, NULL,
                                                 log_message, NULL);
    if (!c) {
        fprintf(stderr, "fmi3InstantiateCoSimulation returned NULL\n");
        failures++;
        return;
    }
    EXPECT(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0), fmi3OK);
    EXPECT(fmi3SetFloat64(c, &mass, 1, &m, 1), fmi3OK);
    EXPECT(fmi3ExitInitializationMode(c), fmi3OK);
    for (k = 0; k < 20; k++, t += 1e-3) {
        EXPECT(fmi3SetFloat64(c, inputs, 2, u, 2), fmi3OK);
        EXPECT(fmi3DoStep(c, t, 1e-3, fmi3True, &event, &terminate, &early, &last), fmi3OK);
        EXPECT(fmi3GetFloat64(c, outputs, 2, y, 2), fmi3OK);
    }
    EXPECT(fmi3GetFMUState(c, &kept), fmi3OK);
    EXPECT(fmi3GetFMUState(c, &left), fmi3OK);           /* freed by fmi3FreeInstance */
    EXPECT(fmi3SerializedFMUStateSize(c, kept, &size), fmi3OK);
    bytes = malloc(size);
    EXPECT(fmi3SerializeFMUState(c, kept, bytes, size), fmi3OK);
    EXPECT(fmi3DeserializeFMUState(c, bytes, size, &restored), fmi3OK);
    EXPECT(fmi3DeserializeFMUState(c, bytes, size - 1, &restored), fmi3Error);
    free(bytes);
    EXPECT(fmi3Reset(c), fmi3OK);
    EXPECT(fmi3SetFMUState(c, restored), fmi3OK);
    EXPECT(fmi3DoStep(c, t, 1e-3, fmi3True, &event, &terminate, &early, &last), fmi3OK);
    EXPECT(fmi3FreeFMUState(c, &kept), fmi3OK);
    EXPECT(fmi3FreeFMUState(c, &restored), fmi3OK);
    EXPECT(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0), fmi3Error);
    EXPECT(fmi3Reset(c), fmi3OK);
    EXPECT(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0), fmi3OK);
    EXPECT(fmi3ExitInitializationMode(c), fmi3OK);
    EXPECT(fmi3Terminate(c), fmi3OK);
    fmi3FreeInstance(c);
}

/* Intermediate update: the callback ramps F_d; on its third call it sets a variable it did not
   require, which must end the step with fmi3Error. */
typedef struct {
    fmi3Instance instance;
    double start;        /* of the current step */
    int calls, misbehave;
} Ramp;

static void ramp_f_d(fmi3InstanceEnvironment env, fmi3Float64 time, fmi3Boolean set_requested,
                     fmi3Boolean get_allowed, fmi3Boolean step_finished,
                     fmi3Boolean can_return_early, fmi3Boolean *early_return_requested,
                     fmi3Float64 *early_return_time) {
    Ramp *ramp = (Ramp *)env;
    const fmi3ValueReference f_d = VR_F_d, u = VR_U;
    const double force = 100.0 + 2e4 * (time - ramp->start);
    (void)set_requested, (void)get_allowed, (void)step_finished, (void)can_return_early,
        (void)early_return_requested, (void)early_return_time;
    if (++ramp->calls == 3 && ramp->misbehave) {
        EXPECT(fmi3SetFloat64(ramp->instance, &u, 1, &force, 1), fmi3Error);
        return;
    }
    EXPECT(fmi3SetFloat64(ramp->instance, &f_d, 1, &force, 1), fmi3OK);
}

static void intermediate_update(int misbehave) {
    const fmi3ValueReference required = VR_F_d;
    double t = 0.0, last;
    fmi3Boolean event, terminate, early;
    int k;
    Ramp ramp = { NULL, 0.0, 0, 0 };
    ramp.misbehave = misbehave;
    ramp.instance = fmi3InstantiateCoSimulation("iu", MODEL_GUID, NULL, fmi3False, fmi3True,
                                                fmi3False, fmi3False, &required, 1, &ramp,
                                                log_message, ramp_f_d);
    if (!ramp.instance) {
        fprintf(stderr, "fmi3InstantiateCoSimulation with intermediate update returned NULL\n");
        failures++;
        return;
    }
    EXPECT(fmi3EnterInitializationMode(ramp.instance, fmi3False, 0.0, 0.0, fmi3False, 0.0),
           fmi3OK);
    EXPECT(fmi3ExitInitializationMode(ramp.instance), fmi3OK);
    for (k = 0; k < 5; k++, t += 1e-3) {
        ramp.start = t;
        EXPECT(fmi3DoStep(ramp.instance, t, 1e-3, fmi3True, &event, &terminate, &early, &last),
               misbehave ? fmi3Error : fmi3OK);
        if (misbehave) break;
    }
    EXPECT(fmi3Terminate(ramp.instance), misbehave ? fmi3Error : fmi3OK);
    fmi3FreeInstance(ramp.instance);
}

static void model_exchange(void) {
    fmi3Boolean update, terminate, nominals, values, time_defined, enter;
    double next_time, x[N_STATES], dx[N_STATES], z[N_EVENT_INDICATORS];
    fmi3Instance c = fmi3InstantiateModelExchange("me", MODEL_GUID, NULL, fmi3False, fmi3True,
                                                  NULL, log_message);
    if (!c) {
        fprintf(stderr, "fmi3InstantiateModelExchange returned NULL\n");
        failures++;
        return;
    }
    EXPECT(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0), fmi3OK);
    EXPECT(fmi3ExitInitializationMode(c), fmi3OK);
    EXPECT(fmi3UpdateDiscreteStates(c, &update, &terminate, &nominals, &values, &time_defined,
                                    &next_time), fmi3OK);
    EXPECT(fmi3EnterContinuousTimeMode(c), fmi3OK);
    EXPECT(fmi3GetContinuousStates(c, x, N_STATES), fmi3OK);
    EXPECT(fmi3SetTime(c, 1e-3), fmi3OK);
    EXPECT(fmi3SetContinuousStates(c, x, N_STATES), fmi3OK);
    EXPECT(fmi3GetContinuousStateDerivatives(c, dx, N_STATES), fmi3OK);
    EXPECT(fmi3GetEventIndicators(c, z, N_EVENT_INDICATORS), fmi3OK);
    EXPECT(fmi3CompletedIntegratorStep(c, fmi3True, &enter, &terminate), fmi3OK);
    EXPECT(fmi3EnterEventMode(c), fmi3OK);
    EXPECT(fmi3SetContinuousStates(c, x, N_STATES), fmi3Error);   /* not in Event Mode */
    EXPECT(fmi3Terminate(c), fmi3Error);                            /* in Error */
    fmi3FreeInstance(c);
}

int main(int argc, char **argv) {
    void *library;
    int loops = argc > 2 ? atoi(argv[2]) : 3, i;
    if (argc < 2) {
        fprintf(stderr, "usage: %s BINARY.so [LOOPS]\n", argv[0]);
        return 2;
    }
    library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        fprintf(stderr, "%s\n", dlerror());
        return 2;
    }
#define LOAD(name) \
    *(void **)(&name) = dlsym(library, #name); \
    if (!name) { fprintf(stderr, "no %s in %s\n", #name, argv[1]); return 2; }
    FUNCTIONS(LOAD)
    for (i = 0; i < loops; i++) {
        cosimulation();
        intermediate_update(0);
        intermediate_update(1);
        model_exchange();
    }
    dlclose(library);
    printf("%d loops, %lu log messages, %d unexpected statuses\n", loops, messages, failures);
    return failures ? 1 : 0;
}
