/* A minimal FMI 2.0 co-simulation host in C, with no Python in the process unless asked for:
 * loads an extracted FMU's binary, runs it with a constant input and prints some outputs.
 * Used by tests/test_standalone_fmus.py to show what our FMUs need in a host that is not Python.
 *
 *   fmu_host UNZIP_DIR MODEL_IDENTIFIER GUID STEPS STEP INPUT_VR INPUT_VALUE OUTPUT_VR...
 *
 * Prints "t v1 v2 ..." after the last step; exits 2 when the binary cannot be loaded (with
 * dlerror()), 3 when an FMI call fails.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s %d %s] ", name, status, category);
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fprintf(stderr, "\n");
}

#define LOAD(type, name) type *name = (type *)dlsym(lib, #name); if (!name) { \
    fprintf(stderr, "missing %s\n", #name); return 2; }
#define CHECK(call) if ((call) > fmi2Warning) { fprintf(stderr, "%s failed\n", #call); return 3; }

int main(int argc, char **argv) {
    if (argc < 9) {
        fprintf(stderr, "usage: %s UNZIP_DIR MODEL_IDENTIFIER GUID STEPS STEP INPUT_VR INPUT_VALUE OUTPUT_VR...\n",
                argv[0]);
        return 1;
    }
    char path[4096], resources[4096];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(resources, sizeof resources, "file://%s/resources", argv[1]);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen failed: %s\n", dlerror());
        return 2;
    }
    LOAD(fmi2InstantiateTYPE, fmi2Instantiate)
    LOAD(fmi2SetupExperimentTYPE, fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode)
    LOAD(fmi2SetRealTYPE, fmi2SetReal)
    LOAD(fmi2GetRealTYPE, fmi2GetReal)
    LOAD(fmi2DoStepTYPE, fmi2DoStep)
    LOAD(fmi2TerminateTYPE, fmi2Terminate)
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("host", fmi2CoSimulation, argv[3], resources, &callbacks, fmi2False, fmi2False);
    if (!c) { fprintf(stderr, "fmi2Instantiate failed\n"); return 3; }
    int steps = atoi(argv[4]);
    double h = atof(argv[5]);
    fmi2ValueReference in = (fmi2ValueReference)atoi(argv[6]);
    double u = atof(argv[7]);
    int nout = argc - 8;
    fmi2ValueReference out[64];
    double y[64];
    for (int i = 0; i < nout && i < 64; i++) out[i] = (fmi2ValueReference)atoi(argv[8 + i]);
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0))
    CHECK(fmi2EnterInitializationMode(c))
    CHECK(fmi2ExitInitializationMode(c))
    for (int k = 0; k < steps; k++) {
        CHECK(fmi2SetReal(c, &in, 1, &u))
        CHECK(fmi2DoStep(c, k * h, h, fmi2True))
    }
    CHECK(fmi2GetReal(c, out, nout, y))
    printf("%.17g", steps * h);
    for (int i = 0; i < nout; i++) printf(" %.17g", y[i]);
    printf("\n");
    fmi2Terminate(c);
    return 0;   /* the instance is not freed: unloading a Python interpreter is not this test's subject */
}
