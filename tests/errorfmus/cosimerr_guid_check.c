/* Test FMU in C: a clock y = time whose fmi2Instantiate checks the GUID, as FMUs exported by
 * C-code tools do (a pythonfmu binary does not).  Built by cosimerr_builder.build_c with the
 * FMI 2.0 headers that fmpy ships; its modelDescription.xml is cosimerr_guid_check.xml. */
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

#define GUID "{c0517e44-0000-4000-8000-c05e44000001}"

typedef struct {
    fmi2CallbackFunctions functions;
    fmi2String name;
    fmi2Real time;
} Instance;

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    Instance *c;
    if (!functions || !functions->logger) return NULL;
    if (!guid || strcmp(guid, GUID) != 0) {
        functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                          "wrong GUID %s: this binary is %s", guid ? guid : "(null)", GUID);
        return NULL;
    }
    c = calloc(1, sizeof(Instance));
    c->functions = *functions;
    c->name = name;
    return c;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    ((Instance *)c)->time = t + h;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != 0) return fmi2Error;
        value[i] = ((Instance *)c)->time;
    }
    return fmi2OK;
}

#include "fmi2_stubs.h"

NO(fmi2SetReal, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
