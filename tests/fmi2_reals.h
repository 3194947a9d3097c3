/* fmi2GetReal and fmi2SetReal of a C test FMU, from its own map of value references.  Before including
 * this header the FMU defines
 *   static fmi2Real *real_variable(Instance *x, fmi2ValueReference vr)   the variable, NULL: none such
 *   REAL_SETTABLE(vr)       true for the references fmi2SetReal may set (the others are outputs)
 * and may define REAL_GET_STATUS(x), fmi2GetReal's status when every reference is known (default fmi2OK).
 * An unknown reference, or setting one that is not settable, is fmi2Error. */
#ifndef FMI2_REALS_H
#define FMI2_REALS_H
#include <stddef.h>
#include "fmi2Functions.h"

#ifndef REAL_GET_STATUS
#define REAL_GET_STATUS(x) fmi2OK
#endif

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *x = c;
    size_t i;
    for (i = 0; i < nvr; i++) {
        fmi2Real *v = real_variable(x, vr[i]);
        if (v == NULL) return fmi2Error;
        value[i] = *v;
    }
    return REAL_GET_STATUS(x);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *x = c;
    size_t i;
    for (i = 0; i < nvr; i++) {
        fmi2Real *v = real_variable(x, vr[i]);
        if (v == NULL || !REAL_SETTABLE(vr[i])) return fmi2Error;
        *v = value[i];
    }
    return fmi2OK;
}
#endif
