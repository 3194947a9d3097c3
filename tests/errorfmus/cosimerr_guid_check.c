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

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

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

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real start, fmi2Boolean sd,
                               fmi2Real stop) {
    ((Instance *)c)->time = start;
    return fmi2OK;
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

/* The rest of the FMI 2.0 co-simulation API: nothing to do, or not supported. */
#define OK(name, ...) fmi2Status name(__VA_ARGS__) { return fmi2OK; }
#define NO(name, ...) fmi2Status name(__VA_ARGS__) { return fmi2Error; }
OK(fmi2SetDebugLogging, fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[])
OK(fmi2EnterInitializationMode, fmi2Component c)
OK(fmi2ExitInitializationMode, fmi2Component c)
OK(fmi2Terminate, fmi2Component c)
OK(fmi2Reset, fmi2Component c)
NO(fmi2GetInteger, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
NO(fmi2GetBoolean, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
NO(fmi2GetString, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
NO(fmi2SetReal, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
NO(fmi2SetInteger, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
NO(fmi2SetBoolean, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
NO(fmi2SetString, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
NO(fmi2GetFMUstate, fmi2Component c, fmi2FMUstate *s)
NO(fmi2SetFMUstate, fmi2Component c, fmi2FMUstate s)
NO(fmi2FreeFMUstate, fmi2Component c, fmi2FMUstate *s)
NO(fmi2SerializedFMUstateSize, fmi2Component c, fmi2FMUstate s, size_t *size)
NO(fmi2SerializeFMUstate, fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size)
NO(fmi2DeSerializeFMUstate, fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s)
NO(fmi2GetDirectionalDerivative, fmi2Component c, const fmi2ValueReference u[], size_t nu,
   const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[])
NO(fmi2SetRealInputDerivatives, fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
   const fmi2Integer order[], const fmi2Real value[])
NO(fmi2GetRealOutputDerivatives, fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
   const fmi2Integer order[], fmi2Real value[])
NO(fmi2CancelStep, fmi2Component c)
NO(fmi2GetStatus, fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
NO(fmi2GetRealStatus, fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
NO(fmi2GetIntegerStatus, fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
NO(fmi2GetBooleanStatus, fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
NO(fmi2GetStringStatus, fmi2Component c, const fmi2StatusKind s, fmi2String *value)
