/* What every C test FMU has in common, and the FMI 2.0 co-simulation functions a minimal test FMU
 * does not need: OK where there is nothing to do, fmi2Error where the feature is not supported.
 * Included at the end of each C test FMU, which defines fmi2Instantiate (a calloc'ed Instance),
 * fmi2DoStep, fmi2GetReal and fmi2SetReal; fmi2FreeInstance frees the Instance, and
 * fmi2SetupExperiment sets its ``time`` member to the start time.  An FMU that implements a group
 * itself defines its FMI2_STUBS_HAVE_* macro before including this header (FMI2_STUBS_HAVE_SETUP:
 * fmi2SetupExperiment; FMI2_STUBS_HAVE_TERMINATE: fmi2Terminate; FMI2_STUBS_HAVE_FREE:
 * fmi2FreeInstance; ...). */
#ifndef FMI2_STUBS_H
#define FMI2_STUBS_H
#include <stdlib.h>
#include "fmi2Functions.h"

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
#ifndef FMI2_STUBS_HAVE_FREE
void fmi2FreeInstance(fmi2Component c) { free(c); }
#endif
#ifndef FMI2_STUBS_HAVE_SETUP
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real start, fmi2Boolean sd,
                               fmi2Real stop) {
    ((Instance *)c)->time = start;
    return fmi2OK;
}
#endif

#define OK(name, ...) fmi2Status name(__VA_ARGS__) { return fmi2OK; }
#define NO(name, ...) fmi2Status name(__VA_ARGS__) { return fmi2Error; }
#ifndef FMI2_STUBS_HAVE_LOGGING
OK(fmi2SetDebugLogging, fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[])
#endif
#ifndef FMI2_STUBS_HAVE_INIT
OK(fmi2EnterInitializationMode, fmi2Component c)
OK(fmi2ExitInitializationMode, fmi2Component c)
#endif
#ifndef FMI2_STUBS_HAVE_TERMINATE
OK(fmi2Terminate, fmi2Component c)
#endif
OK(fmi2Reset, fmi2Component c)
#ifndef FMI2_STUBS_HAVE_TYPED
NO(fmi2GetInteger, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
NO(fmi2GetBoolean, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
NO(fmi2GetString, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
NO(fmi2SetInteger, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
NO(fmi2SetBoolean, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
NO(fmi2SetString, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
#endif
#ifndef FMI2_STUBS_HAVE_STATE
NO(fmi2GetFMUstate, fmi2Component c, fmi2FMUstate *s)
NO(fmi2SetFMUstate, fmi2Component c, fmi2FMUstate s)
NO(fmi2FreeFMUstate, fmi2Component c, fmi2FMUstate *s)
#endif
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
NO(fmi2GetIntegerStatus, fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
#ifndef FMI2_STUBS_HAVE_TERMINATE_STATUS
NO(fmi2GetRealStatus, fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
NO(fmi2GetBooleanStatus, fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
#endif
NO(fmi2GetStringStatus, fmi2Component c, const fmi2StatusKind s, fmi2String *value)

#endif
