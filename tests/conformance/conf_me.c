/* Conformance test FMU in C (model exchange): a Van der Pol oscillator with the events exported FMUs have.
 *   x1' = x2, x2' = mu (1 - x1^2) x2 - x1 + u      states x1, x2 (outputs y = x1, y2 = x2); u a continuous input
 *   t_event                                         a time event (announced with nextEventTime) that counts `events`
 *   ud                                              a discrete Real input: settable only in initialization or event
 *                                                   mode (as FMI 2.0 says), sampled into yd at each event
 *   t_terminate                                     a time event at which fmi2NewDiscreteStates asks to terminate
 * Built by tests/conformance/build.py with the FMI 2.0 headers that fmpy ships. */
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

enum { MU, X1_0, X2_0, T_EVENT, T_TERM, U, UD, X1, DX1, X2, DX2, Y, YD, Y2, NR };
enum { INSTANTIATED, INIT, EVENT, CONTINUOUS };

typedef struct {
    fmi2CallbackFunctions cb;
    char name[64];
    int mode, events, fired, terminate_fired;
    fmi2Real r[NR], time;
} Instance;

#define ERROR(c, ...) ((c)->cb.logger((c)->cb.componentEnvironment, (c)->name, fmi2Error, "logStatusError", \
                                      __VA_ARGS__), fmi2Error)

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    Instance *c;
    if (!functions || !functions->logger || type != fmi2ModelExchange) return NULL;
    c = calloc(1, sizeof(Instance));
    c->cb = *functions;
    strncpy(c->name, name ? name : "", 63);
    c->r[MU] = 1.0;
    c->r[X1_0] = 2.0;
    c->r[T_EVENT] = -1.0;
    c->r[T_TERM] = -1.0;
    return c;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { ((Instance *)c)->mode = INIT; return fmi2OK; }

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *in = c;
    in->r[X1] = in->r[X1_0];
    in->r[X2] = in->r[X2_0];
    in->r[YD] = in->r[UD];
    in->mode = EVENT;
    return fmi2OK;
}

fmi2Status fmi2EnterEventMode(fmi2Component c) { ((Instance *)c)->mode = EVENT; return fmi2OK; }

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { ((Instance *)c)->mode = CONTINUOUS; return fmi2OK; }

static fmi2Real next_event(Instance *in) {
    fmi2Real next = -1.0;
    if (in->r[T_EVENT] >= 0.0 && !in->fired) next = in->r[T_EVENT];
    if (in->r[T_TERM] >= 0.0 && !in->terminate_fired && (next < 0.0 || in->r[T_TERM] < next)) next = in->r[T_TERM];
    return next;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    Instance *in = c;
    fmi2Real next;
    memset(info, 0, sizeof(*info));
    if (in->mode != EVENT) return ERROR(in, "fmi2NewDiscreteStates outside event mode");
    in->r[YD] = in->r[UD];
    if (in->r[T_EVENT] >= 0.0 && !in->fired && in->time >= in->r[T_EVENT]) {
        in->fired = 1;
        in->events += 1;
    }
    if (in->r[T_TERM] >= 0.0 && !in->terminate_fired && in->time >= in->r[T_TERM]) {
        in->terminate_fired = 1;
        info->terminateSimulation = fmi2True;
    }
    next = next_event(in);
    info->nextEventTimeDefined = next >= 0.0;
    info->nextEventTime = next;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetPrior, fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminate) {
    *enterEventMode = fmi2False;
    *terminate = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) {
    ((Instance *)c)->time = t;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Instance *in = c;
    in->r[X1] = x[0];
    in->r[X2] = x[1];
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Instance *in = c;
    x[0] = in->r[X1];
    x[1] = in->r[X2];
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    x[0] = x[1] = 1.0;
    return fmi2OK;
}

static void derivatives(Instance *in) {
    fmi2Real x1 = in->r[X1], x2 = in->r[X2];
    in->r[DX1] = x2;
    in->r[DX2] = in->r[MU] * (1.0 - x1 * x1) * x2 - x1 + in->r[U];
    in->r[Y] = x1;
    in->r[Y2] = x2;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    Instance *in = c;
    derivatives(in);
    dx[0] = in->r[DX1];
    dx[1] = in->r[DX2];
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) { return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *in = c;
    size_t k;
    derivatives(in);
    for (k = 0; k < nvr; k++) {
        if (vr[k] >= NR) return fmi2Error;
        value[k] = in->r[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *in = c;
    size_t k;
    for (k = 0; k < nvr; k++) {
        if (vr[k] >= NR) return fmi2Error;
        if (vr[k] == UD && in->mode == CONTINUOUS)
            return ERROR(in, "ud is a discrete input: it can be set only in initialization or event mode");
        in->r[vr[k]] = value[k];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    size_t k;
    for (k = 0; k < nvr; k++) {
        if (vr[k] != 0) return fmi2Error;
        value[k] = ((Instance *)c)->events;
    }
    return fmi2OK;
}

#define FMI2_STUBS_HAVE_INIT
#define FMI2_STUBS_HAVE_TYPED
#include "fmi2_stubs.h"

NO(fmi2SetInteger, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
NO(fmi2GetBoolean, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
NO(fmi2SetBoolean, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
NO(fmi2GetString, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
NO(fmi2SetString, fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
