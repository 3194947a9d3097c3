/* Test FMU in C: a clock y = time whose fmi2DoStep sleeps `sleep` seconds from t >= at on, the
 * machine that cannot keep up with a paced run (cosim.run.pacing).  Built by cosimerr_builder.build_c. */
#define _POSIX_C_SOURCE 200809L
#include <stdlib.h>
#include <time.h>
#include "fmi2Functions.h"

typedef struct {
    fmi2Real time, at, sleep;
} Instance;

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    Instance *c = calloc(1, sizeof(Instance));
    c->at = 0.0;
    return c;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *x = c;
    if (t >= x->at - 1e-9 && x->sleep > 0) {
        struct timespec d;
        d.tv_sec = (time_t)x->sleep;
        d.tv_nsec = (long)((x->sleep - (double)d.tv_sec) * 1e9);
        nanosleep(&d, NULL);
    }
    x->time = t + h;
    return fmi2OK;
}

/* value references: 0 y (the time), 1 at, 2 sleep */
static fmi2Real *real_variable(Instance *x, fmi2ValueReference vr) {
    return vr == 0 ? &x->time : vr == 1 ? &x->at : vr == 2 ? &x->sleep : NULL;
}
#define REAL_SETTABLE(vr) ((vr) >= 1)
#include "fmi2_reals.h"

#include "fmi2_stubs.h"
