/* A minimal FMI 2.0 co-simulation host in C, with no Python in the process.
 *
 *   c_host <binary.so> <guid> <steps> <h> [vr ...]
 *
 * Loads the binary with dlopen, instantiates it, initialises it with the start values,
 * then steps `steps` times by `h` s, reading the Real value references given (outputs)
 * before each step. Prints the last values read and exits 0 when every call returned
 * fmi2OK and every value read was finite; 1 otherwise.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    (void)env;
    va_list ap;
    va_start(ap, message);
    fprintf(stderr, "[%s|%d|%s] ", name, (int)status, category);
    vfprintf(stderr, message, ap);
    fputc('\n', stderr);
    va_end(ap);
}

#define LOAD(T, name) T *name = (T *)dlsym(lib, #name); \
    if (!name) { fprintf(stderr, "missing %s\n", #name); return 1; }
#define CHECK(call) do { fmi2Status s_ = (call); if (s_ != fmi2OK) { \
    fprintf(stderr, "%s returned %d\n", #call, (int)s_); return 1; } } while (0)

int main(int argc, char **argv)
{
    if (argc < 5) {
        fprintf(stderr, "usage: c_host <binary> <guid> <steps> <h> [vr ...]\n");
        return 2;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen failed: %s\n", dlerror());
        return 1;
    }
    LOAD(fmi2InstantiateTYPE, fmi2Instantiate)
    LOAD(fmi2SetupExperimentTYPE, fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode)
    LOAD(fmi2GetRealTYPE, fmi2GetReal)
    LOAD(fmi2DoStepTYPE, fmi2DoStep)
    LOAD(fmi2TerminateTYPE, fmi2Terminate)
    LOAD(fmi2FreeInstanceTYPE, fmi2FreeInstance)
    long steps = atol(argv[3]);
    double h = atof(argv[4]);
    size_t n = (size_t)(argc - 5);
    fmi2ValueReference *vr = calloc(n ? n : 1, sizeof *vr);
    double *v = calloc(n ? n : 1, sizeof *v);
    for (size_t k = 0; k < n; k++) vr[k] = (fmi2ValueReference)atol(argv[5 + k]);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, argv[2], "", &cb, fmi2False,
                                      fmi2False);
    if (!c) {
        fprintf(stderr, "fmi2Instantiate returned NULL\n");
        return 1;
    }
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
    CHECK(fmi2EnterInitializationMode(c));
    CHECK(fmi2ExitInitializationMode(c));
    for (long k = 0; k < steps; k++) {
        if (n) CHECK(fmi2GetReal(c, vr, n, v));
        for (size_t j = 0; j < n; j++)
            if (!isfinite(v[j])) {
                fprintf(stderr, "value reference %u is not finite at step %ld\n", vr[j], k);
                return 1;
            }
        CHECK(fmi2DoStep(c, k * h, h, fmi2True));
    }
    if (n) CHECK(fmi2GetReal(c, vr, n, v));
    CHECK(fmi2Terminate(c));
    fmi2FreeInstance(c);
    for (size_t j = 0; j < n; j++) printf("%u %.17g\n", vr[j], v[j]);
    free(vr);
    free(v);
    dlclose(lib);
    return 0;
}
