/* Test FMU in C for how a binary loads and what tolerance it is given (issue 27): y = time, and
 * tol = the tolerance fmi2SetupExperiment received (-1 when toleranceDefined is false).  Compiled
 * by tests/test_errors_binary.py with one of:
 *   COSIMERR_DEPENDENCY  the binary needs libcosimerr_dep.so (built beside it, then removed);
 *   COSIMERR_NO_DOSTEP   the binary lacks fmi2DoStep;
 *   COSIMERR_CONSTRUCTOR the library's constructor crashes while it is loaded. */
#include <signal.h>
#include <stdlib.h>
#include "fmi2Functions.h"

typedef struct {
    fmi2Real time;
    fmi2Real tolerance;
} Instance;

#ifdef COSIMERR_DEPENDENCY
extern int cosimerr_dep_value(void);
#endif
#ifdef COSIMERR_CONSTRUCTOR
__attribute__((constructor)) static void crash_on_load(void) { raise(SIGSEGV); }
#endif

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    Instance *c = calloc(1, sizeof(Instance));
#ifdef COSIMERR_DEPENDENCY
    c->time = cosimerr_dep_value() - 42;
#endif
    c->tolerance = -2;   /* fmi2SetupExperiment was not called */
    return c;
}

#define FMI2_STUBS_HAVE_SETUP
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    ((Instance *)c)->time = startTime;
    ((Instance *)c)->tolerance = toleranceDefined ? tolerance : -1;
    return fmi2OK;
}

#ifndef COSIMERR_NO_DOSTEP
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    ((Instance *)c)->time = t + h;
    return fmi2OK;
}
#endif

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] > 1) return fmi2Error;
        value[i] = vr[i] == 0 ? ((Instance *)c)->time : ((Instance *)c)->tolerance;
    }
    return fmi2OK;
}

#include "fmi2_stubs.h"

NO(fmi2SetReal, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
