/* Test FMU in C: a clock y = time whose calls return fmi2Warning without logging a message, as
 * exported FMUs do for "the result is usable, but look": fmi2DoStep from t >= at on, and every
 * fmi2GetReal once fmi2DoStep has warned (the master must show both, and go on).  Built by
 * cosimerr_builder.build_c. */
#include <stdlib.h>
#include "fmi2Functions.h"

typedef struct {
    fmi2Real time, at;
    int warned;
} Instance;

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    Instance *c = calloc(1, sizeof(Instance));
    c->at = 0.5;
    return c;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *x = c;
    x->time = t + h;
    if (t >= x->at - 1e-9) {
        x->warned = 1;
        return fmi2Warning;
    }
    return fmi2OK;
}

/* value references: 0 y (the time), 1 at */
static fmi2Real *real_variable(Instance *x, fmi2ValueReference vr) {
    return vr == 0 ? &x->time : vr == 1 ? &x->at : NULL;
}
#define REAL_SETTABLE(vr) ((vr) == 1)
#define REAL_GET_STATUS(x) ((x)->warned ? fmi2Warning : fmi2OK)
#include "fmi2_reals.h"

#include "fmi2_stubs.h"
