/* Benchmark FMU in C: does nothing.  Input u (vr 0) is stored, output y (vr 1) is 0.
 * Its FMI calls cost only what fmpy and ctypes add: the call floor of the master itself.
 * Built by benchmarks/bench_fmus/__init__.py with the FMI 2.0 headers that fmpy ships. */
#include <stdlib.h>
#include "fmi2Functions.h"

typedef struct { fmi2Real u, y; } Instance;

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    return calloc(1, sizeof(Instance));
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] > 1) return fmi2Error;
        value[i] = vr[i] == 0 ? ((Instance *)c)->u : ((Instance *)c)->y;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != 0) return fmi2Error;
        ((Instance *)c)->u = value[i];
    }
    return fmi2OK;
}

#define FMI2_STUBS_HAVE_SETUP   /* below: it has no time to set */
#include "fmi2_stubs.h"

OK(fmi2SetupExperiment, fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real start, fmi2Boolean sd, fmi2Real stop)
OK(fmi2DoStep, fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior)
