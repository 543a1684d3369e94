/* An FMI 3.0 importer that misbehaves in its callbacks and hands the FMU a crafted FMU state:
 * the FMI 3.0 twin of fmu_hostile.c (tests/fmu/test_fmu_hostile.py runs it against the
 * sanitizer build, ci/memcheck.sh under valgrind). Each case prints "ok CASE" or
 * "FAILED CASE: ..."; the exit status is the number of failed cases.
 *
 *   intermediate_frees: the intermediateUpdate callback frees the instance inside fmi3DoStep:
 *                      the step ends with fmi3Error, no message follows, and the instance is
 *                      freed as fmi3DoStep returns (LeakSanitizer and valgrind see no leak).
 *   intermediate_frees_then_sets: the callback then sets an input on the freed instance:
 *                      refused with fmi3Error.
 *   logger_frees:      the logger frees the instance on the first error message (fmi3DoStep
 *                      before initialization): fmi3Error, nothing touched after.
 *   crafted_state:     a serialized state with m = -1 and its checksum recomputed is refused by
 *                      fmi3DeserializeFMUState; with m = 52 it is accepted.
 *
 * usage: fmu3_hostile BINARY.so
 *
 * Compile with -I <FMU>/sources (model_variables.h) and -I <fmpy>/c-code (the FMI 3.0
 * headers). */
#include <dlfcn.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3FunctionTypes.h"
#include "model_variables.h"

#define OUTPUT_VR(name, vr) VR_##name = vr,
#define INPUT_VR(name, vr, start) VR_##name = vr,
#define PARAMETER_VR(name, vr, start, check) VR_##name = vr,
enum { MODEL_OUTPUTS(OUTPUT_VR) MODEL_INPUTS(INPUT_VR) MODEL_PARAMETERS(PARAMETER_VR) };

#define FUNCTIONS(X) \
    X(fmi3InstantiateCoSimulation) X(fmi3FreeInstance) X(fmi3EnterInitializationMode) \
    X(fmi3ExitInitializationMode) X(fmi3SetFloat64) X(fmi3DoStep) X(fmi3GetFMUState) \
    X(fmi3SerializedFMUStateSize) X(fmi3SerializeFMUState) X(fmi3DeserializeFMUState)

#define DECLARE(name) static name##TYPE *name;
FUNCTIONS(DECLARE)

static int failed_cases = 0;

static struct {
    fmi3Instance instance;
    int free_in_logger, free_in_update, set_after_free;
    int freed, messages_after_free, set_status;
} importer;

static void log_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                        fmi3String message) {
    (void)env, (void)category, (void)message;
    if (importer.freed) importer.messages_after_free++;
    if (status != fmi3Error || !importer.free_in_logger || importer.freed) return;
    importer.freed = 1;
    fmi3FreeInstance(importer.instance);
}

static void update(fmi3InstanceEnvironment env, fmi3Float64 time, fmi3Boolean set_requested,
                   fmi3Boolean get_allowed, fmi3Boolean step_finished,
                   fmi3Boolean can_return_early, fmi3Boolean *early_return_requested,
                   fmi3Float64 *early_return_time) {
    const fmi3ValueReference f_d = VR_F_d;
    const double force = 100.0;
    (void)env, (void)time, (void)set_requested, (void)get_allowed, (void)step_finished,
        (void)can_return_early, (void)early_return_requested, (void)early_return_time;
    if (!importer.free_in_update || importer.freed) return;
    importer.freed = 1;
    fmi3FreeInstance(importer.instance);
    if (importer.set_after_free)
        importer.set_status = fmi3SetFloat64(importer.instance, &f_d, 1, &force, 1);
}

static void report(const char *name, int ok, const char *why) {
    if (ok) {
        printf("ok %s\n", name);
    } else {
        printf("FAILED %s: %s\n", name, why);
        failed_cases++;
    }
}

static fmi3Instance instantiate(void) {
    const fmi3ValueReference required = VR_F_d;
    memset(&importer, 0, sizeof importer);
    importer.set_status = -1;
    importer.instance = fmi3InstantiateCoSimulation("hostile", MODEL_GUID, NULL, fmi3False,
                                                    fmi3True, fmi3False, fmi3False, &required, 1,
                                                    NULL, log_message, update);
    return importer.instance;
}

static fmi3Instance started(double m) {
    const fmi3ValueReference mass = VR_m;
    fmi3Instance c = instantiate();
    if (!c || fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) != fmi3OK
        || fmi3SetFloat64(c, &mass, 1, &m, 1) != fmi3OK || fmi3ExitInitializationMode(c) != fmi3OK)
        return NULL;
    return c;
}

static fmi3Status step(fmi3Instance c) {
    fmi3Boolean event, terminate, early;
    double last;
    return fmi3DoStep(c, 0.0, 1e-3, fmi3True, &event, &terminate, &early, &last);
}

static void intermediate_frees(int set_after_free) {
    fmi3Instance c = started(50.0);
    fmi3Status status;
    if (!c) {
        report("intermediate_frees", 0, "the instance did not start");
        return;
    }
    importer.free_in_update = 1;
    importer.set_after_free = set_after_free;
    status = step(c);
    if (!set_after_free)
        report("intermediate_frees", status == fmi3Error && importer.freed
               && importer.messages_after_free == 0,
               "expected fmi3Error and no message after the free");
    else
        report("intermediate_frees_then_sets", status == fmi3Error && importer.freed
               && importer.set_status == fmi3Error && importer.messages_after_free == 0,
               "expected the set on the freed instance refused without a message");
}

static void logger_frees(void) {
    fmi3Instance c = instantiate();
    fmi3Status status;
    importer.free_in_logger = 1;
    status = step(c); /* not allowed before initialization */
    report("logger_frees", status == fmi3Error && importer.freed
           && importer.messages_after_free == 0,
           "expected fmi3Error, the instance freed, no message after the free");
}

static uint64_t fnv1a(const unsigned char *bytes, size_t n) {
    uint64_t hash = 14695981039346656037ULL;
    size_t i;
    for (i = 0; i < n; i++) hash = (hash ^ bytes[i]) * 1099511628211ULL;
    return hash;
}

/* as in fmu_hostile.c */
static int rewritten(unsigned char *bytes, size_t size, double from, double to) {
    size_t i, found = 0, at = 0;
    uint64_t checksum;
    for (i = 0; i + sizeof from <= size - sizeof checksum; i++)
        if (memcmp(bytes + i, &from, sizeof from) == 0) found++, at = i;
    if (found != 1) return 0;
    memcpy(bytes + at, &to, sizeof to);
    checksum = fnv1a(bytes, size - sizeof checksum);
    memcpy(bytes + size - sizeof checksum, &checksum, sizeof checksum);
    return 1;
}

static void crafted_state(void) {
    const double marked = 51.234567891;
    fmi3Instance c = started(marked);
    fmi3FMUState state = NULL, copy = NULL;
    size_t size = 0;
    unsigned char *bytes, *good;
    if (!c || step(c) != fmi3OK || fmi3GetFMUState(c, &state) != fmi3OK
        || fmi3SerializedFMUStateSize(c, state, &size) != fmi3OK) {
        report("crafted_state", 0, "the instance did not start");
        return;
    }
    bytes = malloc(size);
    good = malloc(size);
    if (fmi3SerializeFMUState(c, state, bytes, size) != fmi3OK) {
        report("crafted_state", 0, "fmi3SerializeFMUState failed");
    } else {
        memcpy(good, bytes, size);
        if (!rewritten(bytes, size, marked, -1.0) || !rewritten(good, size, marked, 52.0))
            report("crafted_state", 0, "m not found once in the serialized state");
        else
            report("crafted_state",
                   fmi3DeserializeFMUState(c, good, size, &copy) == fmi3OK
                   && fmi3DeserializeFMUState(c, bytes, size, &copy) == fmi3Error,
                   "expected m = 52 accepted and m = -1 refused");
    }
    free(bytes);
    free(good);
    fmi3FreeInstance(c);
}

int main(int argc, char **argv) {
    void *library;
    if (argc != 2) {
        fprintf(stderr, "usage: %s BINARY.so\n", argv[0]);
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
    intermediate_frees(0);
    intermediate_frees(1);
    logger_frees();
    crafted_state();
    dlclose(library);
    return failed_cases;
}
