/* Drives the plant FMU's binary the way an importer does, for the memory checker (ci/memcheck.sh
 * runs it under valgrind): dlopen, then repeatedly instantiate, set up, initialize, step, get,
 * get/set/serialize/deserialize FMU states, provoke errors, reset, terminate and free.
 * Exits non-zero when any call returns an unexpected status.
 *
 * usage: fmu_loop BINARY.so [LOOPS]        memory-check loop (default 3 loops)
 *        fmu_loop BINARY.so --time STEPS   time STEPS doSteps of 1 ms at the default parameters
 *
 * Compile with -I <FMU>/sources (the generated model_variables.h: GUID, value references) and
 * -I <fmpy>/c-code (the FMI headers). */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2FunctionTypes.h"
#include "model_variables.h"

#define OUTPUT_VR(name, vr) VR_##name = vr,
#define INPUT_VR(name, vr, start) VR_##name = vr,
#define PARAMETER_VR(name, vr, start, check) VR_##name = vr,
enum { MODEL_OUTPUTS(OUTPUT_VR) MODEL_INPUTS(INPUT_VR) MODEL_PARAMETERS(PARAMETER_VR) };

#define FUNCTIONS(X) \
    X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetupExperiment) \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) \
    X(fmi2GetReal) X(fmi2SetReal) X(fmi2DoStep) X(fmi2GetRealStatus) X(fmi2SetDebugLogging) \
    X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize) \
    X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate)

#define DECLARE(name) static name##TYPE *name;
FUNCTIONS(DECLARE)

static int failures = 0;
static unsigned long messages = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env, (void)instance, (void)status, (void)category, (void)message;
    messages++;
}

static void expect(fmi2Status got, fmi2Status wanted, const char *what, int line) {
    if (got != wanted) {
        fprintf(stderr, "line %d: %s returned %d, expected %d\n", line, what, got, wanted);
        failures++;
    }
}
#define EXPECT(call, wanted) expect(call, wanted, #call, __LINE__)

static const fmi2CallbackFunctions callbacks = { logger, calloc, free, NULL, NULL };

static void step_some(fmi2Component c, double *t, int steps) {
    const fmi2ValueReference inputs[2] = { VR_U, VR_F_d };
    int k;
    for (k = 0; k < steps; k++) {
        const double values[2] = { 0.8 * sin(20.0 * *t), 500.0 + 200.0 * cos(7.0 * *t) };
        EXPECT(fmi2SetReal(c, inputs, 2, values), fmi2OK);
        EXPECT(fmi2DoStep(c, *t, 1e-3, fmi2True), fmi2OK);
        *t += 1e-3;
    }
}

static void one_life(int stiff) {
    const fmi2ValueReference outputs[8] = { VR_y, VR_v, VR_a, VR_jerk, VR_p_A, VR_p_B, VR_F_f,
                                            VR_z };
    const fmi2ValueReference stiff_vr[3] = { VR_E_oil, VR_sigma_0, VR_sigma_1 };
    const double stiff_values[3] = { 1.8e9, 1e6, 100.0 };
    const fmi2ValueReference u = VR_U;
    const double nan_value = NAN;
    double values[8], after_first[8], after_second[8], t = 0.0, t_saved, last = -1.0;
    fmi2FMUstate saved = NULL, restored = NULL;
    fmi2Byte *buffer;
    size_t size = 0;
    fmi2Component c = fmi2Instantiate("loop", fmi2CoSimulation, MODEL_GUID, "", &callbacks,
                                      fmi2False, fmi2True);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate failed\n");
        failures++;
        return;
    }
    EXPECT(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2True, 10.0), fmi2OK);
    if (stiff) EXPECT(fmi2SetReal(c, stiff_vr, 3, stiff_values), fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2ExitInitializationMode(c), fmi2OK);
    step_some(c, &t, 100);
    EXPECT(fmi2GetReal(c, outputs, 8, values), fmi2OK);

    EXPECT(fmi2GetFMUstate(c, &saved), fmi2OK);
    t_saved = t;
    EXPECT(fmi2SerializedFMUstateSize(c, saved, &size), fmi2OK);
    buffer = (fmi2Byte *)malloc(size);
    EXPECT(fmi2SerializeFMUstate(c, saved, buffer, size), fmi2OK);
    step_some(c, &t, 100);
    EXPECT(fmi2GetReal(c, outputs, 8, after_first), fmi2OK);
    EXPECT(fmi2DeSerializeFMUstate(c, buffer, size, &restored), fmi2OK);
    EXPECT(fmi2SetFMUstate(c, restored), fmi2OK);
    t = t_saved;
    step_some(c, &t, 100);
    EXPECT(fmi2GetReal(c, outputs, 8, after_second), fmi2OK);
    if (memcmp(after_first, after_second, sizeof after_first) != 0) {
        fprintf(stderr, "restored state did not reproduce the run\n");
        failures++;
    }
    EXPECT(fmi2GetFMUstate(c, &saved), fmi2OK); /* overwrite the stored state in place */
    EXPECT(fmi2DeSerializeFMUstate(c, buffer, size - 1, &restored), fmi2Error);
    EXPECT(fmi2Reset(c), fmi2OK);

    /* errors and the error state, then back via the stored state */
    EXPECT(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2ExitInitializationMode(c), fmi2OK);
    EXPECT(fmi2SetReal(c, &u, 1, &nan_value), fmi2Error);
    EXPECT(fmi2DoStep(c, 0.0, 1e-3, fmi2True), fmi2Error);
    EXPECT(fmi2GetReal(c, outputs, 8, values), fmi2OK);
    EXPECT(fmi2SetFMUstate(c, saved), fmi2OK);
    EXPECT(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &last), fmi2OK);
    EXPECT(fmi2DoStep(c, last, 1e-3, fmi2True), fmi2OK);
    EXPECT(fmi2DoStep(c, last + 1e-3, -1e-3, fmi2True), fmi2Error);
    EXPECT(fmi2GetReal(c, NULL, 1, NULL), fmi2Error);
    EXPECT(fmi2SetDebugLogging(c, fmi2True, 0, NULL), fmi2OK);
    EXPECT(fmi2Reset(c), fmi2OK);
    EXPECT(fmi2SetupExperiment(c, fmi2True, 1e-8, 0.0, fmi2False, 0.0), fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2ExitInitializationMode(c), fmi2OK);
    t = 0.0;
    step_some(c, &t, 50);
    EXPECT(fmi2Terminate(c), fmi2OK);

    EXPECT(fmi2FreeFMUstate(c, &saved), fmi2OK);
    EXPECT(fmi2FreeFMUstate(c, &restored), fmi2OK);
    free(buffer);
    fmi2FreeInstance(c);
}

static double seconds(void) {
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return now.tv_sec + 1e-9 * now.tv_nsec;
}

static void time_steps(long steps) {
    double t = 0.0, start;
    long k;
    fmi2Component c = fmi2Instantiate("timing", fmi2CoSimulation, MODEL_GUID, "", &callbacks,
                                      fmi2False, fmi2False);
    EXPECT(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0), fmi2OK);
    EXPECT(fmi2EnterInitializationMode(c), fmi2OK);
    EXPECT(fmi2ExitInitializationMode(c), fmi2OK);
    start = seconds();
    for (k = 0; k < steps / 100; k++) step_some(c, &t, 100);
    printf("%.2f microseconds per doStep (1 ms steps, default parameters, inputs set before "
           "each step; %ld steps)\n", 1e6 * (seconds() - start) / (100 * (steps / 100)), steps);
    fmi2FreeInstance(c);
}

int main(int argc, char **argv) {
    void *library;
    int loops = 3, i;
    if (argc < 2) {
        fprintf(stderr, "usage: %s BINARY.so [LOOPS | --time STEPS]\n", argv[0]);
        return 2;
    }
    library = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!library) {
        fprintf(stderr, "%s\n", dlerror());
        return 2;
    }
#define LOAD(name) \
    *(void **)(&name) = dlsym(library, #name); \
    if (!name) { fprintf(stderr, "missing symbol " #name "\n"); return 2; }
    FUNCTIONS(LOAD)
    if (argc > 3 && strcmp(argv[2], "--time") == 0) {
        time_steps(atol(argv[3]));
    } else {
        if (argc > 2) loops = atoi(argv[2]);
        if (fmi2Instantiate("x", fmi2CoSimulation, "{wrong}", "", &callbacks, fmi2False,
                            fmi2True) != NULL) {
            fprintf(stderr, "instantiated with a wrong GUID\n");
            failures++;
        }
        for (i = 0; i < loops; i++) one_life(i % 2);
        printf("%d loops, %lu log messages, %d failures\n", loops, messages, failures);
    }
    dlclose(library);
    return failures ? 1 : 0;
}
