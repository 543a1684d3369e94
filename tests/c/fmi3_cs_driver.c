/* A generic FMI 3.0 co-simulation driver, tests/c/fmi2_cs_driver.c's twin for the FMI 3.0 API:
 * loads an FMU's binary (dlopen on Linux, LoadLibrary on Windows), instantiates it for
 * co-simulation with its instantiation token, initializes an experiment from 0 to
 * STEPS * STEP_SIZE, steps STEPS fixed communication steps with a deterministic input signal
 * and prints the outputs at every communication point, one line each: time, then each output,
 * all with %.17g (enough digits to read back the same double). Built with gcc for x86_64-linux
 * and with mingw-w64 for x86_64-windows (run under wine) so both binaries of one FMU can be
 * compared number by number (ci/wine.sh).
 *
 * usage: fmi3_cs_driver [--intermediate] LIBRARY TOKEN STEP_SIZE STEPS OUTPUT_VRS [INPUT...]
 *   OUTPUT_VRS  comma-separated value references of the Float64 outputs to print, e.g. 1,2,3
 *   INPUT       VR:OFFSET:AMPLITUDE:PERIOD_STEPS, a Float64 input driven by a triangle wave
 *               offset + amplitude * tri(k / PERIOD_STEPS), tri rising 0 -> 1 -> -1 -> 0, set
 *               before the doStep from communication point k
 *   --intermediate  also inside each step: the inputs are required intermediate variables and
 *               the intermediateUpdate callback sets them to the wave at the time t it is called
 *               for, tri(t / (STEP_SIZE PERIOD_STEPS))
 *
 * The input signal and the communication points use only + - * / on exactly representable step
 * counts, never libm, so both platforms feed the FMU bit-identical inputs: any difference in the
 * outputs comes from the FMU's binary (compiler, libm), not from the driver. The signal is
 * cs_driver.h's, shared with the 2.0 driver: on one platform both feed the same inputs.
 * Exits 1 on a bad argument, any FMI status other than fmi3OK, or a step that asks for event
 * handling, termination or returns early. */
/* the FMI 3.0 header, value reference type and functions, for cs_driver.h */
#define FMI_FUNCTION_TYPES "fmi3FunctionTypes.h"
#define DRIVER_VALUE_REFERENCE fmi3ValueReference
#define FUNCTIONS(X) \
    X(fmi3InstantiateCoSimulation) X(fmi3FreeInstance) X(fmi3EnterInitializationMode) \
    X(fmi3ExitInitializationMode) X(fmi3Terminate) X(fmi3GetFloat64) X(fmi3SetFloat64) \
    X(fmi3DoStep)

#include "cs_driver.h"

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    (void)env;
    fprintf(stderr, "[%s] (status %d): %s\n", category, status, message);
}

static int fail(const char *what) {
    fprintf(stderr, "fmi3_cs_driver: %s\n", what);
    return 1;
}

/* What the intermediateUpdate callback needs (its instance environment). */
typedef struct {
    fmi3Instance instance;
    const Input *inputs;
    const fmi3ValueReference *vrs;
    int n_inputs, failed;
    double step_size;
} Intermediate;

static void intermediate_update(fmi3InstanceEnvironment env, fmi3Float64 time,
                                fmi3Boolean set_requested, fmi3Boolean get_allowed,
                                fmi3Boolean step_finished, fmi3Boolean can_return_early,
                                fmi3Boolean *early_return_requested,
                                fmi3Float64 *early_return_time) {
    Intermediate *given = (Intermediate *)env;
    double values[MAX_VARIABLES];
    int i;
    (void)get_allowed, (void)step_finished, (void)can_return_early, (void)early_return_requested,
        (void)early_return_time;
    if (!set_requested) return;
    for (i = 0; i < given->n_inputs; i++)
        values[i] = given->inputs[i].offset + given->inputs[i].amplitude
                    * triangle(time / given->step_size / (double)given->inputs[i].period_steps);
    if (fmi3SetFloat64(given->instance, given->vrs, (size_t)given->n_inputs, values,
                       (size_t)given->n_inputs) != fmi3OK)
        given->failed = 1;
}

int main(int argc, char **argv) {
    fmi3ValueReference outputs[MAX_VARIABLES], input_vrs[MAX_VARIABLES];
    double values[MAX_VARIABLES], input_values[MAX_VARIABLES], step_size;
    Input inputs[MAX_VARIABLES];
    int n_outputs, n_inputs = argc - 6, i;
    long steps, k;
    char *end;
    fmi3Boolean event_handling_needed, terminate, early_return;
    fmi3Float64 last_successful_time;
    fmi3Instance c;
    Intermediate given = { NULL, NULL, NULL, 0, 0, 0.0 };
    const int intermediate = argc > 1 && strcmp(argv[1], "--intermediate") == 0;

    if (intermediate) argc--, argv++, n_inputs--;
    if (argc < 6 || n_inputs > MAX_VARIABLES)
        return fail("usage: fmi3_cs_driver [--intermediate] LIBRARY TOKEN STEP_SIZE STEPS "
                    "OUTPUT_VRS [VR:OFFSET:AMPLITUDE:PERIOD_STEPS...]");
    step_size = strtod(argv[3], &end);
    if (*end || !(step_size > 0.0)) return fail("STEP_SIZE must be a positive number");
    steps = strtol(argv[4], &end, 10);
    if (*end || steps < 1) return fail("STEPS must be a positive integer");
    n_outputs = parse_value_references(argv[5], outputs);
    if (n_outputs < 1) return fail("OUTPUT_VRS must be 1 to 64 comma-separated integers");
    for (i = 0; i < n_inputs; i++) {
        if (!parse_input(argv[6 + i], &inputs[i]))
            return fail("an INPUT must be VR:OFFSET:AMPLITUDE:PERIOD_STEPS");
        input_vrs[i] = inputs[i].vr;
    }
#if defined(_WIN32)
    _setmode(_fileno(stdout), _O_BINARY);  /* "\n", not "\r\n": the same bytes as on Linux */
#endif
    if (!load(argv[1])) return fail("cannot load the library or one of its FMI functions");

    given.inputs = inputs;
    given.vrs = input_vrs;
    given.n_inputs = n_inputs;
    given.step_size = step_size;
    c = fmi3InstantiateCoSimulation("driver", argv[2], NULL, fmi3False, fmi3False, fmi3False,
                                    fmi3False, input_vrs, intermediate ? (size_t)n_inputs : 0,
                                    &given, logger, intermediate ? intermediate_update : NULL);
    if (!c) return fail("fmi3InstantiateCoSimulation failed");
    given.instance = c;
#define CHECK(call) if ((call) != fmi3OK) return fail(#call " did not return fmi3OK")
    CHECK(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3True,
                                      (double)steps * step_size));
    CHECK(fmi3ExitInitializationMode(c));
    CHECK(fmi3GetFloat64(c, outputs, (size_t)n_outputs, values, (size_t)n_outputs));
    print_point(0.0, values, n_outputs);
    for (k = 0; k < steps; k++) {
        const double time = (double)k * step_size;
        for (i = 0; i < n_inputs; i++)
            input_values[i] = inputs[i].offset + inputs[i].amplitude
                              * triangle((double)k / (double)inputs[i].period_steps);
        if (n_inputs > 0)
            CHECK(fmi3SetFloat64(c, input_vrs, (size_t)n_inputs, input_values,
                                 (size_t)n_inputs));
        CHECK(fmi3DoStep(c, time, step_size, fmi3True, &event_handling_needed, &terminate,
                         &early_return, &last_successful_time));
        if (given.failed) return fail("fmi3SetFloat64 in the intermediateUpdate callback failed");
        if (event_handling_needed || terminate || early_return)
            return fail("fmi3DoStep asked for event handling, termination or returned early");
        CHECK(fmi3GetFloat64(c, outputs, (size_t)n_outputs, values, (size_t)n_outputs));
        print_point((double)(k + 1) * step_size, values, n_outputs);
    }
    CHECK(fmi3Terminate(c));
    fmi3FreeInstance(c);
    return 0;
}
