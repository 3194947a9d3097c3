/* Test FMU in C: a clock y = time whose fmi2DoStep misbehaves from t >= at on, as a native FMU can
 * (a crash or a hang that no Python code can catch).  mode: 0 none, 1 segfault, 2 abort(),
 * 3 exit(0), 4 busy loop, 5 sleep, 6 hang in fmi2Terminate instead, 7 log "100% done %s" as the
 * format (no argument: undefined behaviour in printf, what a careless FMU does), 8 sleep 0.3 s
 * in the step before at (a slow step) and segfault at at, 9 _exit(0) (no exit handler runs), 10 hang
 * in fmi2FreeInstance instead.  Built by cosimerr_builder.build_c. */
#include <signal.h>
#include <stdlib.h>
#include <unistd.h>
#include "fmi2Functions.h"

typedef struct {
    fmi2CallbackFunctions functions;
    fmi2String name;
    fmi2Real time, mode, at;
} Instance;

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    Instance *c = calloc(1, sizeof(Instance));
    c->functions = *functions;
    c->name = name;
    c->at = 0.5;
    return c;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *x = c;
    volatile int *nowhere = NULL;
    int mode = (int)x->mode;
    if (mode == 8 && t + h >= x->at - 1e-9 && t < x->at - 1e-9) usleep(300000);
    if (t >= x->at - 1e-9) {
        x->functions.logger(x->functions.componentEnvironment, x->name, fmi2OK, "logAll",
                            "cosimerr_crash: mode %d at t = %g", mode, t);
        switch (mode) {
        case 1: case 8: *nowhere = 1; break;
        case 2: abort();
        case 3: exit(0);
        case 9: _exit(0);
        case 4: for (;;) {}
        case 5: for (;;) sleep(1000);
        case 7: x->functions.logger(x->functions.componentEnvironment, x->name, fmi2OK, "logAll", "100% done %s");
        }
    }
    x->time = t + h;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    if ((int)((Instance *)c)->mode == 6) for (;;) sleep(1000);
    return fmi2OK;
}

/* value references: 0 y (the time), 1 mode, 2 at */
static fmi2Real *real_variable(Instance *x, fmi2ValueReference vr) {
    return vr == 0 ? &x->time : vr == 1 ? &x->mode : vr == 2 ? &x->at : NULL;
}
#define REAL_SETTABLE(vr) ((vr) >= 1)
#include "fmi2_reals.h"

void fmi2FreeInstance(fmi2Component c) {
    if ((int)((Instance *)c)->mode == 10) for (;;) sleep(1000);
    free(c);
}

#define FMI2_STUBS_HAVE_TERMINATE
#define FMI2_STUBS_HAVE_FREE
#include "fmi2_stubs.h"
