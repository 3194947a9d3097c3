/* Conformance test FMU in C (co-simulation): the behaviours of exported FMUs the master must handle.
 *   y = gain u + bias + slope t  Real, direct feedthrough (algebraic loops; FMU state get/set)
 *   x' = -x, x(0) = 1           integrated with RK4 sub-steps dt = tol^(1/4), tol from fmi2SetupExperiment
 *                               (1e-4 when undefined): its error shows whether the tolerance reached it
 *   n, b, s                     Integer, Boolean and String outputs of a step counter (a state machine)
 *   ni, nb, ns                  Integer, Boolean and String inputs ui, ub, us fed through
 *   strict stop time            fmi2DoStep past the stop time given to fmi2SetupExperiment is an error
 *   t_terminate                 from this time on, fmi2DoStep answers fmi2Discard and sets fmi2Terminated
 *   logging                     with loggingOn, every call is logged (as some exporters do)
 * Built by tests/conformance/build.py with the FMI 2.0 headers that fmpy ships. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

enum { R_GAIN, R_BIAS, R_TTERM, R_U, R_Y, R_X, R_TIME, R_SLOPE, NR };
enum { I_COUNT, I_UI, I_N, I_NI, NI };
enum { B_ENABLED, B_UB, B_B, B_NB, NB };
enum { S_LABEL, S_US, S_S, S_NS, NS };
#define TEXT 64

typedef struct {
    fmi2Real r[NR];
    fmi2Integer i[NI];
    fmi2Boolean b[NB];
    char s[NS][TEXT];
    fmi2Real stop, tol, time;
    int stop_defined, steps, terminated;
} Values;

typedef struct {
    fmi2CallbackFunctions cb;
    char name[TEXT];
    int logging;
    Values v;
} Instance;

#define LOG(c, status, ...) (c)->cb.logger((c)->cb.componentEnvironment, (c)->name, status, \
                                           status == fmi2OK ? "logAll" : "logStatusError", __VA_ARGS__)
#define TRACE(c, call) do { if ((c)->logging) LOG(c, fmi2OK, "%s at t = %.17g", call, (c)->v.time); } while (0)

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    Instance *c;
    if (!functions || !functions->logger || type != fmi2CoSimulation) return NULL;
    c = calloc(1, sizeof(Instance));
    c->cb = *functions;
    strncpy(c->name, name ? name : "", TEXT - 1);
    c->logging = logging;
    c->v.r[R_GAIN] = 1.0;
    c->v.r[R_TTERM] = -1.0;
    c->v.r[R_X] = 1.0;
    c->v.i[I_COUNT] = 1;
    c->v.b[B_ENABLED] = fmi2True;
    strcpy(c->v.s[S_LABEL], "idle");
    TRACE(c, "fmi2Instantiate");
    return c;
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    ((Instance *)c)->logging = on;
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real start, fmi2Boolean sd,
                               fmi2Real stop) {
    Instance *in = c;
    in->v.time = start;
    in->v.tol = td ? tol : 1e-4;
    in->v.stop_defined = sd;
    in->v.stop = stop;
    TRACE(in, "fmi2SetupExperiment");
    return fmi2OK;
}

static void outputs(Values *v) {
    v->r[R_Y] = v->r[R_GAIN] * v->r[R_U] + v->r[R_BIAS] + v->r[R_SLOPE] * v->time;
    v->r[R_TIME] = v->time;
    v->i[I_N] = v->steps * v->i[I_COUNT];
    v->i[I_NI] = v->i[I_UI];
    v->b[B_B] = v->b[B_ENABLED] && v->steps % 2 == 1;
    v->b[B_NB] = v->b[B_UB];
    snprintf(v->s[S_S], TEXT, "%s:%s", v->s[S_LABEL], v->b[B_B] ? "on" : "off");
    memcpy(v->s[S_NS], v->s[S_US], TEXT);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *in = c;
    Values *v = &in->v;
    int k, n;
    fmi2Real dt, x;
    TRACE(in, "fmi2DoStep");
    if (v->stop_defined && t + h > v->stop) {
        LOG(in, fmi2Error, "fmi2DoStep: t + h = %.17g is past the stop time %.17g given to fmi2SetupExperiment",
            t + h, v->stop);
        return fmi2Error;
    }
    if (v->r[R_TTERM] >= 0.0 && t >= v->r[R_TTERM]) {
        LOG(in, fmi2OK, "terminating at t = %.17g as asked (t_terminate)", t);
        v->terminated = 1;
        return fmi2Discard;
    }
    n = (int)ceil(h / pow(v->tol, 0.25));
    dt = h / n;
    x = v->r[R_X];
    for (k = 0; k < n; k++) {   /* RK4 of x' = -x */
        fmi2Real k1 = -x, k2 = -(x + 0.5 * dt * k1), k3 = -(x + 0.5 * dt * k2), k4 = -(x + dt * k3);
        x += dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    v->r[R_X] = x;
    v->steps += 1;
    v->time = t + h;
    return fmi2OK;
}

#define GETTER(Fn, T, field, count)                                                          \
fmi2Status Fn(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, T value[]) {        \
    Instance *in = c;                                                                          \
    size_t k;                                                                                  \
    TRACE(in, #Fn);                                                                            \
    outputs(&in->v);                                                                           \
    for (k = 0; k < nvr; k++) {                                                                \
        if (vr[k] >= count) return fmi2Error;                                                  \
        value[k] = in->v.field[vr[k]];                                                         \
    }                                                                                          \
    return fmi2OK;                                                                             \
}
GETTER(fmi2GetReal, fmi2Real, r, NR)
GETTER(fmi2GetInteger, fmi2Integer, i, NI)
GETTER(fmi2GetBoolean, fmi2Boolean, b, NB)
GETTER(fmi2GetString, fmi2String, s, NS)

#define SETTER(Fn, T, field, count, assign)                                                  \
fmi2Status Fn(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const T value[]) {  \
    Instance *in = c;                                                                          \
    size_t k;                                                                                  \
    TRACE(in, #Fn);                                                                            \
    for (k = 0; k < nvr; k++) {                                                                \
        if (vr[k] >= count) return fmi2Error;                                                  \
        assign;                                                                                \
    }                                                                                          \
    return fmi2OK;                                                                             \
}
SETTER(fmi2SetReal, fmi2Real, r, NR, in->v.r[vr[k]] = value[k])
SETTER(fmi2SetInteger, fmi2Integer, i, NI, in->v.i[vr[k]] = value[k])
SETTER(fmi2SetBoolean, fmi2Boolean, b, NB, in->v.b[vr[k]] = value[k])
SETTER(fmi2SetString, fmi2String, s, NS, strncpy(in->v.s[vr[k]], value[k] ? value[k] : "", TEXT - 1))

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    Values *copy = *s ? (Values *)*s : malloc(sizeof(Values));
    *copy = ((Instance *)c)->v;
    *s = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    ((Instance *)c)->v = *(Values *)s;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    free(*s);
    *s = NULL;
    return fmi2OK;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (s != fmi2Terminated) return fmi2Discard;
    *value = ((Instance *)c)->v.terminated;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = ((Instance *)c)->v.time;
    return fmi2OK;
}

#define FMI2_STUBS_HAVE_SETUP
#define FMI2_STUBS_HAVE_TYPED
#define FMI2_STUBS_HAVE_STATE
#define FMI2_STUBS_HAVE_LOGGING
#define FMI2_STUBS_HAVE_TERMINATE_STATUS
#include "fmi2_stubs.h"
