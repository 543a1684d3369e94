/* An FMI 2.0 importer that misbehaves in its callbacks and hands the FMU a crafted FMU state:
 * the regression cases of the FMU's memory safety (docs/errors.md, "The FMU under hostile
 * importers"). tests/fmu/test_fmu_hostile.py runs it against the AddressSanitizer and
 * UndefinedBehaviorSanitizer build (compiled with the same sanitizers), ci/memcheck.sh under
 * valgrind; a use after free aborts it there. Each case prints one line "ok CASE" or
 * "FAILED CASE: ..."; the exit status is the number of failed cases.
 *
 *   logger_frees:      the logger frees the instance on the first error message (fmi2DoStep
 *                      before initialization): the call returns fmi2Error and the FMU touches the
 *                      instance no more; it is freed as the call returns (every block of the
 *                      memory callbacks given back).
 *   logger_frees_then_calls: the same logger also calls the FMU again on the freed instance:
 *                      refused with fmi2Error, no message.
 *   free_memory_frees: freeMemory frees the instance while fmi2FreeFMUstate gives a state back.
 *   crafted_state:     a serialized state with m = -1 and its checksum recomputed: refused by
 *                      fmi2DeSerializeFMUstate, as initialization refuses m = -1; the same bytes
 *                      with m = 52 (checksum recomputed the same way) are accepted.
 *
 * usage: fmu_hostile BINARY.so
 *
 * Compile with -I <FMU>/sources (model_variables.h: GUID, value references) and -I <fmpy>/c-code
 * (the FMI headers). */
#include <dlfcn.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"
#include "model_variables.h"

#define OUTPUT_VR(name, vr) VR_##name = vr,
#define INPUT_VR(name, vr, start) VR_##name = vr,
#define PARAMETER_VR(name, vr, start, check) VR_##name = vr,
enum { MODEL_OUTPUTS(OUTPUT_VR) MODEL_INPUTS(INPUT_VR) MODEL_PARAMETERS(PARAMETER_VR) };

#define FUNCTIONS(X) \
    X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetupExperiment) \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2GetReal) X(fmi2SetReal) \
    X(fmi2DoStep) X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) \
    X(fmi2SerializedFMUstateSize) X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate)

#define DECLARE(name) static name##TYPE *name;
FUNCTIONS(DECLARE)

static int failed_cases = 0;

/* What the misbehaving callbacks do, and what they saw. */
static struct {
    fmi2Component instance;
    int free_in_logger, call_after_free, free_in_free_memory;
    int freed, messages_after_free, call_status;
    long live_blocks; /* blocks of calloc_counted not yet given back */
} importer;

static void *calloc_counted(size_t n, size_t size) {
    importer.live_blocks++;
    return calloc(n, size);
}

static void free_counted(void *pointer) {
    if (!pointer) return;
    importer.live_blocks--;
    if (importer.free_in_free_memory && !importer.freed) {
        importer.freed = 1;
        fmi2FreeInstance(importer.instance);
    }
    free(pointer);
}

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    const fmi2ValueReference y = VR_y;
    double value;
    (void)env, (void)name, (void)category, (void)message;
    if (importer.freed) importer.messages_after_free++;
    if (status != fmi2Error || !importer.free_in_logger || importer.freed) return;
    importer.freed = 1;
    fmi2FreeInstance(importer.instance);
    if (importer.call_after_free)
        importer.call_status = fmi2GetReal(importer.instance, &y, 1, &value);
}

static const fmi2CallbackFunctions callbacks = { logger, calloc_counted, free_counted, NULL,
                                                 NULL };

static void report(const char *name, int ok, const char *why) {
    if (ok) {
        printf("ok %s\n", name);
    } else {
        printf("FAILED %s: %s\n", name, why);
        failed_cases++;
    }
}

static fmi2Component instantiate(void) {
    memset(&importer, 0, sizeof importer);
    importer.instance = fmi2Instantiate("hostile", fmi2CoSimulation, MODEL_GUID, "", &callbacks,
                                        fmi2False, fmi2True);
    return importer.instance;
}

static void logger_frees(int call_after_free) {
    fmi2Component c = instantiate();
    fmi2Status status;
    importer.free_in_logger = 1;
    importer.call_after_free = call_after_free;
    importer.call_status = -1;
    status = fmi2DoStep(c, 0.0, 1e-3, fmi2True); /* not allowed before initialization */
    if (!call_after_free)
        report("logger_frees", status == fmi2Error && importer.freed
               && importer.messages_after_free == 0 && importer.live_blocks == 0,
               "expected fmi2Error, the instance freed, no message after the free");
    else
        report("logger_frees_then_calls", status == fmi2Error && importer.freed
               && importer.call_status == fmi2Error && importer.messages_after_free == 0
               && importer.live_blocks == 0,
               "expected the call on the freed instance refused without a message");
}

static fmi2Component started(double m) {
    const fmi2ValueReference mass = VR_m;
    fmi2Component c = instantiate();
    if (!c || fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK
        || fmi2SetReal(c, &mass, 1, &m) != fmi2OK || fmi2EnterInitializationMode(c) != fmi2OK
        || fmi2ExitInitializationMode(c) != fmi2OK || fmi2DoStep(c, 0.0, 1e-3, fmi2True) != fmi2OK)
        return NULL;
    return c;
}

static void free_memory_frees(void) {
    fmi2Component c = started(50.0);
    fmi2FMUstate state = NULL;
    fmi2Status status;
    if (!c || fmi2GetFMUstate(c, &state) != fmi2OK) {
        report("free_memory_frees", 0, "the instance did not start");
        return;
    }
    importer.free_in_free_memory = 1;
    status = fmi2FreeFMUstate(c, &state);
    report("free_memory_frees", status == fmi2OK && importer.freed && importer.live_blocks == 0,
           "expected fmi2OK, then the instance freed as the call returned");
}

/* FNV-1a over n bytes, as fmu_state.c checksums a serialized state */
static uint64_t fnv1a(const unsigned char *bytes, size_t n) {
    uint64_t hash = 14695981039346656037ULL;
    size_t i;
    for (i = 0; i < n; i++) hash = (hash ^ bytes[i]) * 1099511628211ULL;
    return hash;
}

/* The serialized state with the double `from` (once in it) replaced by `to` and the checksum (its
   last 8 bytes) recomputed; 0 when `from` is not found once. */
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
    const double marked = 51.234567891; /* m, a value that occurs nowhere else in the state */
    fmi2Component c = started(marked);
    fmi2FMUstate state = NULL, copy = NULL;
    size_t size = 0;
    unsigned char *bytes, *good;
    fmi2Status bad_status, good_status;
    if (!c || fmi2GetFMUstate(c, &state) != fmi2OK
        || fmi2SerializedFMUstateSize(c, state, &size) != fmi2OK) {
        report("crafted_state", 0, "the instance did not start");
        return;
    }
    bytes = malloc(size);
    good = malloc(size);
    if (fmi2SerializeFMUstate(c, state, (fmi2Byte *)bytes, size) != fmi2OK) {
        report("crafted_state", 0, "fmi2SerializeFMUstate failed");
    } else {
        memcpy(good, bytes, size);
        if (!rewritten(bytes, size, marked, -1.0) || !rewritten(good, size, marked, 52.0)) {
            report("crafted_state", 0, "m not found once in the serialized state");
        } else {
            good_status = fmi2DeSerializeFMUstate(c, (fmi2Byte *)good, size, &copy);
            bad_status = fmi2DeSerializeFMUstate(c, (fmi2Byte *)bytes, size, &copy);
            report("crafted_state", good_status == fmi2OK && bad_status == fmi2Error,
                   "expected m = 52 accepted and m = -1 refused");
        }
    }
    free(bytes);
    free(good);
    fmi2FreeInstance(c);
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
    logger_frees(0);
    logger_frees(1);
    free_memory_frees();
    crafted_state();
    dlclose(library);
    return failed_cases;
}
