/* A minimal FMI 3.0 co-simulation host in C, with no Python in the process.
 *
 *   c_host3 <binary.so> <instantiationToken> <steps> <h> [vr:n ...]
 *
 * Loads the binary with dlopen, instantiates it, initialises it with the start values,
 * then steps `steps` times by `h` s, reading the Float64 variables given (value reference
 * vr holding n values: an array variable is one vr) with one fmi3GetFloat64 call before
 * each step. Prints the last values read, one "vr index value" line per element, and
 * exits 0 when every call returned fmi3OK, no step asked to terminate and every value read
 * was finite; 1 otherwise.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi3Functions.h"

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message)
{
    (void)env;
    fprintf(stderr, "[%d|%s] %s\n", (int)status, category, message);
}

#define LOAD(T, name) T *name = (T *)dlsym(lib, #name); \
    if (!name) { fprintf(stderr, "missing %s\n", #name); return 1; }
#define CHECK(call) do { fmi3Status s_ = (call); if (s_ != fmi3OK) { \
    fprintf(stderr, "%s returned %d\n", #call, (int)s_); return 1; } } while (0)

int main(int argc, char **argv)
{
    if (argc < 5) {
        fprintf(stderr, "usage: c_host3 <binary> <token> <steps> <h> [vr:n ...]\n");
        return 2;
    }
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen failed: %s\n", dlerror());
        return 1;
    }
    LOAD(fmi3InstantiateCoSimulationTYPE, fmi3InstantiateCoSimulation)
    LOAD(fmi3EnterInitializationModeTYPE, fmi3EnterInitializationMode)
    LOAD(fmi3ExitInitializationModeTYPE, fmi3ExitInitializationMode)
    LOAD(fmi3GetFloat64TYPE, fmi3GetFloat64)
    LOAD(fmi3DoStepTYPE, fmi3DoStep)
    LOAD(fmi3TerminateTYPE, fmi3Terminate)
    LOAD(fmi3FreeInstanceTYPE, fmi3FreeInstance)
    long steps = atol(argv[3]);
    double h = atof(argv[4]);
    size_t nvr = (size_t)(argc - 5), nv = 0;
    fmi3ValueReference *vr = calloc(nvr ? nvr : 1, sizeof *vr);
    size_t *width = calloc(nvr ? nvr : 1, sizeof *width);
    for (size_t k = 0; k < nvr; k++) {
        unsigned v, n;
        if (sscanf(argv[5 + k], "%u:%u", &v, &n) != 2) {
            fprintf(stderr, "bad variable '%s' (expected vr:n)\n", argv[5 + k]);
            return 2;
        }
        vr[k] = v;
        width[k] = n;
        nv += n;
    }
    double *val = calloc(nv ? nv : 1, sizeof *val);
    fmi3Instance c = fmi3InstantiateCoSimulation("host", argv[2], "", fmi3False, fmi3False,
                                                 fmi3False, fmi3False, NULL, 0, NULL, logger,
                                                 NULL);
    if (!c) {
        fprintf(stderr, "fmi3InstantiateCoSimulation returned NULL\n");
        return 1;
    }
    CHECK(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0));
    CHECK(fmi3ExitInitializationMode(c));
    for (long k = 0; k < steps; k++) {
        if (nvr) CHECK(fmi3GetFloat64(c, vr, nvr, val, nv));
        for (size_t j = 0; j < nv; j++)
            if (!isfinite(val[j])) {
                fprintf(stderr, "value %zu is not finite at step %ld\n", j, k);
                return 1;
            }
        fmi3Boolean event, terminate, early;
        fmi3Float64 last;
        CHECK(fmi3DoStep(c, k * h, h, fmi3True, &event, &terminate, &early, &last));
        if (event || terminate || early || last != k * h + h) {
            fprintf(stderr, "step %ld: event %d, terminate %d, early return %d, last "
                    "successful time %.17g\n", k, event, terminate, early, last);
            return 1;
        }
    }
    if (nvr) CHECK(fmi3GetFloat64(c, vr, nvr, val, nv));
    CHECK(fmi3Terminate(c));
    fmi3FreeInstance(c);
    for (size_t k = 0, j = 0; k < nvr; k++)
        for (size_t e = 0; e < width[k]; e++, j++)
            printf("%u %zu %.17g\n", (unsigned)vr[k], e, val[j]);
    free(vr);
    free(width);
    free(val);
    dlclose(lib);
    return 0;
}
