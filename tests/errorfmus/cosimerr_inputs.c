/* Test FMU in C: the four kinds of input an input table feeds, copied to outputs, and the integral
 * of the continuous one.  u (Real, continuous), ud (Real, discrete), n (Integer) and b (Boolean)
 * appear as y_u, y_ud, y_n, y_b the moment they are set (direct feedthrough); x integrates u over
 * each step, x += h u with u as set before fmi2DoStep (so the value the master interpolates at each
 * communication point shows in x).  Built by cosimerr_builder.build_c. */
#include <stdlib.h>
#include "fmi2Functions.h"

typedef struct {
    fmi2Real time, u, ud, x;
    fmi2Integer n;
    fmi2Boolean b;
} Instance;

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    return calloc(1, sizeof(Instance));
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *x = c;
    x->x += h * x->u;
    x->time = t + h;
    return fmi2OK;
}

/* value references: 0 u, 1 ud, 2 y_u, 3 y_ud, 4 x; Integer 0 n, 1 y_n; Boolean 0 b, 1 y_b */
static fmi2Real *real_variable(Instance *x, fmi2ValueReference vr) {
    switch (vr) {
    case 0: case 2: return &x->u;
    case 1: case 3: return &x->ud;
    case 4: return &x->x;
    default: return NULL;
    }
}
#define REAL_SETTABLE(vr) ((vr) <= 1)
#include "fmi2_reals.h"

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] > 1) return fmi2Error;
        value[i] = ((Instance *)c)->n;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != 0) return fmi2Error;
        ((Instance *)c)->n = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] > 1) return fmi2Error;
        value[i] = ((Instance *)c)->b;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != 0) return fmi2Error;
        ((Instance *)c)->b = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    return fmi2Error;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    return fmi2Error;
}

#define FMI2_STUBS_HAVE_TYPED
#include "fmi2_stubs.h"
