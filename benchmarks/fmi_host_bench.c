/* Per-step cost of an FMI 2.0 co-simulation FMU seen from a C host (no Python in the host).
 *
 * Built and run by benchmarks/bench_fmus.py (gcc -O2 fmi_host_bench.c -ldl):
 *
 *   fmi_host_bench LIBPYTHON FMU_SO RESOURCE_URI GUID H_S STEPS REPEATS
 *                  NIN vr_1 value_1 ... vr_NIN value_NIN NOUT vr_1 ... vr_NOUT
 *
 * LIBPYTHON is loaded first with RTLD_GLOBAL: the FMUs' library leaves the Python C-API
 * symbols unresolved (docs/fmus.md).  The FMU is instantiated, initialized with its start
 * values, given the NIN inputs, and its state saved; then REPEATS times: restore the state and
 * time STEPS x (fmi2SetReal of the inputs + fmi2DoStep(t, H_S) + fmi2GetReal of the NOUT
 * outputs) with arrays built once.  Prints "best_us_per_step <value>" (the least disturbed
 * loop) and "last_output <vr> <value>" of every output, flushed before the teardown.  Exit
 * status 1 on a bad argument or a failed FMI call (the call and its status on stderr), else 0
 * (PythonFMU's own library ran Py_Finalize at exit here and crashed, -6 or -11; the project's
 * FMI library never finalizes the interpreter it started).
 *
 * The FMI 2.0 types and prototypes below are the standard's ABI (fmi2TypesPlatform.h,
 * fmi2FunctionTypes.h), declared here to keep the harness a single file.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef void* fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Boolean;
typedef const char* fmi2String;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;

typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
    void* (*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void*);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                     const fmi2CallbackFunctions*, fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean,
                                      fmi2Real);
typedef fmi2Status (*NoArg)(fmi2Component);
typedef void (*FreeInstance)(fmi2Component);
typedef fmi2Status (*Reals)(fmi2Component, const fmi2ValueReference*, size_t, fmi2Real*);
typedef fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef fmi2Status (*GetState)(fmi2Component, fmi2FMUstate*);
typedef fmi2Status (*SetState)(fmi2Component, fmi2FMUstate);
typedef fmi2Status (*FreeState)(fmi2Component, fmi2FMUstate*);

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    fprintf(stderr, "[%s] %s (status %d): %s\n", category, name, (int)status, message);
}

static void* symbol(void* lib, const char* name)
{
    void* f = dlsym(lib, name);
    if (f == NULL) {
        fprintf(stderr, "fmi_host_bench: %s not found in the FMU library: %s\n", name, dlerror());
        exit(1);
    }
    return f;
}

static void check(fmi2Status status, const char* call)
{
    if (status != fmi2OK) {
        fprintf(stderr, "fmi_host_bench: %s returned status %d\n", call, (int)status);
        exit(1);
    }
}

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static long count_arg(const char* text, const char* what)
{
    char* end = NULL;
    long n = strtol(text, &end, 10);
    if (end == text || *end != '\0' || n < 0) {
        fprintf(stderr, "fmi_host_bench: %s=%s must be an integer >= 0\n", what, text);
        exit(1);
    }
    return n;
}

int main(int argc, char** argv)
{
    if (argc < 10) {
        fprintf(stderr, "usage: fmi_host_bench LIBPYTHON FMU_SO RESOURCE_URI GUID H_S STEPS REPEATS"
                        " NIN vr value ... NOUT vr ...\n");
        return 1;
    }
    const double h_s = atof(argv[5]);
    const long steps = count_arg(argv[6], "STEPS");
    const long repeats = count_arg(argv[7], "REPEATS");
    int a = 8;
    const long n_in = count_arg(argv[a++], "NIN");
    if (!(h_s > 0.0) || steps < 1 || repeats < 1 || argc < a + 2 * n_in + 1) {
        fprintf(stderr, "fmi_host_bench: H_S=%s must be > 0, STEPS and REPEATS >= 1, and NIN"
                        " pairs must follow\n", argv[5]);
        return 1;
    }
    fmi2ValueReference* vr_in = calloc((size_t)n_in + 1, sizeof *vr_in);
    fmi2Real* val_in = calloc((size_t)n_in + 1, sizeof *val_in);
    for (long i = 0; i < n_in; i++) {
        vr_in[i] = (fmi2ValueReference)count_arg(argv[a++], "input vr");
        val_in[i] = atof(argv[a++]);
    }
    const long n_out = count_arg(argv[a++], "NOUT");
    if (argc != a + n_out) {
        fprintf(stderr, "fmi_host_bench: NOUT=%ld but %d value references follow\n", n_out, argc - a);
        return 1;
    }
    fmi2ValueReference* vr_out = calloc((size_t)n_out + 1, sizeof *vr_out);
    fmi2Real* val_out = calloc((size_t)n_out + 1, sizeof *val_out);
    for (long i = 0; i < n_out; i++) vr_out[i] = (fmi2ValueReference)count_arg(argv[a++], "output vr");

    if (dlopen(argv[1], RTLD_NOW | RTLD_GLOBAL) == NULL) {
        fprintf(stderr, "fmi_host_bench: cannot load LIBPYTHON %s: %s\n", argv[1], dlerror());
        return 1;
    }
    void* lib = dlopen(argv[2], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "fmi_host_bench: cannot load the FMU library %s: %s\n", argv[2], dlerror());
        return 1;
    }
    Instantiate instantiate = (Instantiate)symbol(lib, "fmi2Instantiate");
    SetupExperiment setup = (SetupExperiment)symbol(lib, "fmi2SetupExperiment");
    NoArg enter_init = (NoArg)symbol(lib, "fmi2EnterInitializationMode");
    NoArg exit_init = (NoArg)symbol(lib, "fmi2ExitInitializationMode");
    NoArg terminate = (NoArg)symbol(lib, "fmi2Terminate");
    FreeInstance free_instance = (FreeInstance)symbol(lib, "fmi2FreeInstance");
    Reals set_real = (Reals)symbol(lib, "fmi2SetReal");
    Reals get_real = (Reals)symbol(lib, "fmi2GetReal");
    DoStep do_step = (DoStep)symbol(lib, "fmi2DoStep");
    GetState get_state = (GetState)symbol(lib, "fmi2GetFMUstate");
    SetState set_state = (SetState)symbol(lib, "fmi2SetFMUstate");
    FreeState free_state = (FreeState)symbol(lib, "fmi2FreeFMUstate");

    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("bench", fmi2CoSimulation, argv[4], argv[3], &callbacks, 0, 0);
    if (c == NULL) {
        fprintf(stderr, "fmi_host_bench: fmi2Instantiate failed\n");
        return 1;
    }
    check(setup(c, 0, 0.0, 0.0, 0, 0.0), "fmi2SetupExperiment");
    check(enter_init(c), "fmi2EnterInitializationMode");
    check(exit_init(c), "fmi2ExitInitializationMode");
    check(set_real(c, vr_in, (size_t)n_in, val_in), "fmi2SetReal");
    fmi2FMUstate state0 = NULL;
    check(get_state(c, &state0), "fmi2GetFMUstate");

    double best_s = 1e300;
    for (long r = 0; r < repeats; r++) {
        check(set_state(c, state0), "fmi2SetFMUstate");
        double t = 0.0;
        const double t0 = now_s();
        for (long k = 0; k < steps; k++) {
            if (set_real(c, vr_in, (size_t)n_in, val_in) != fmi2OK
                || do_step(c, t, h_s, 1) != fmi2OK
                || get_real(c, vr_out, (size_t)n_out, val_out) != fmi2OK) {
                fprintf(stderr, "fmi_host_bench: an FMI call failed at t = %.17g s\n", t);
                return 1;
            }
            t = (double)(k + 1) * h_s;
        }
        const double dt = (now_s() - t0) / (double)steps;
        if (dt < best_s) best_s = dt;
    }
    printf("best_us_per_step %.3f\n", best_s * 1e6);
    for (long i = 0; i < n_out; i++) printf("last_output %u %.17g\n", vr_out[i], val_out[i]);
    fflush(stdout); /* the figures first, whatever the teardown does */
    check(free_state(c, &state0), "fmi2FreeFMUstate");
    check(terminate(c), "fmi2Terminate");
    free_instance(c);
    return 0;
}
