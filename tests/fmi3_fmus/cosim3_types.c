/* FMI 3.0 test FMU in C (co-simulation and model exchange): what the master must handle in FMI 3.0.
 *   n                   structural parameter (UInt64, settable in Configuration Mode only) sizing u, x, y
 *   x' = -a x + u       Float64 arrays of n elements; CS integrates exactly over each step, ME gives der(x)
 *   y = x + d u         Float64[n] output, unit m with display unit mm, feeds through from u
 *   M = K time          Float64[2,2] output from the Float64[2,2] parameter K (row-major)
 *   count               Int32: floor(time / 0.25); ME: time events at the multiples of 0.25 s
 *   positive            Boolean: count even, inverted by the Boolean input flag_in
 *   f32_out             Float32: 2 f32_in + time (in Float32)
 *   out_<T>             in_<T> + count in the type's own arithmetic, for Int8, UInt8, Int16, UInt16, UInt32,
 *                       Int64, UInt64 (wraps as C does)
 *   text, blob_out      String "<label>:<count>" and Binary (count, blob_in...)
 *   t_stop              from this time on the FMU asks to terminate (CS: doStep's terminateSimulation after
 *                       the step; ME: updateDiscreteStates at a time event)
 *   FMU state           get, set, free, serialize (a copy of the instance's values)
 *   instantiation token checked against the binary's (as exported C FMUs do)
 * Built by tests/fmi3/build.py with the FMI 3.0 headers that fmpy ships. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "fmi3Functions.h"

#define TOKEN "{c0517e44-0000-4000-8000-c05e44000301}"
#define MAXN 8
#define TEXT 64
#define BLOB 32

enum { V_TIME, V_N, V_U, V_X, V_DX, V_Y, V_A, V_D, V_K, V_M, V_COUNT, V_POSITIVE, V_F32IN, V_F32OUT, V_TSTOP,
       V_IN8, V_INU8, V_IN16, V_INU16, V_INU32, V_IN64, V_INU64,
       V_OUT8, V_OUTU8, V_OUT16, V_OUTU16, V_OUTU32, V_OUT64, V_OUTU64,
       V_LABEL, V_TEXT, V_BLOBIN, V_BLOBOUT, V_FLAG };

typedef struct {
    fmi3Float64 time, u[MAXN], x[MAXN], a, d, K[4], t_stop;
    fmi3UInt64 n;
    fmi3Int32 count;
    fmi3Float32 f32_in;
    fmi3Int8 in8; fmi3UInt8 inu8; fmi3Int16 in16; fmi3UInt16 inu16; fmi3UInt32 inu32; fmi3Int64 in64;
    fmi3UInt64 inu64;
    fmi3Boolean flag_in, terminate;
    char label[TEXT], text[TEXT + 16];
    fmi3Byte blob_in[BLOB], blob_out[BLOB + 1];
    size_t blob_size;
    int mode;                                   /* 0 instantiated, 1 configuration, 2 initialization, 3 running */
    fmi3Float64 y[MAXN], M[4], dx[MAXN];        /* computed on get */
    fmi3Float32 f32_out;
    fmi3Int8 out8; fmi3UInt8 outu8; fmi3Int16 out16; fmi3UInt16 outu16; fmi3UInt32 outu32; fmi3Int64 out64;
    fmi3UInt64 outu64;
    fmi3Boolean positive;
} Values;

typedef struct {
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    char name[TEXT];
    int me;
    Values v;
} Instance;

#define FAIL(c, ...) do { char m_[200]; snprintf(m_, sizeof m_, __VA_ARGS__); \
                          (c)->log((c)->env, fmi3Error, "logStatusError", m_); return fmi3Error; } while (0)

static void compute(Values *v) {
    size_t i;
    for (i = 0; i < v->n; i++) {
        v->y[i] = v->x[i] + v->d * v->u[i];
        v->dx[i] = -v->a * v->x[i] + v->u[i];
    }
    for (i = 0; i < 4; i++) v->M[i] = v->K[i] * v->time;
    v->positive = ((v->count % 2) == 0) != (v->flag_in != 0);
    v->f32_out = 2.0f * v->f32_in + (fmi3Float32)v->time;
    v->out8 = (fmi3Int8)(v->in8 + v->count); v->outu8 = (fmi3UInt8)(v->inu8 + v->count);
    v->out16 = (fmi3Int16)(v->in16 + v->count); v->outu16 = (fmi3UInt16)(v->inu16 + v->count);
    v->outu32 = v->inu32 + (fmi3UInt32)v->count; v->out64 = v->in64 + v->count;
    v->outu64 = v->inu64 + (fmi3UInt64)v->count;
    snprintf(v->text, sizeof v->text, "%s:%d", v->label, (int)v->count);
    v->blob_out[0] = (fmi3Byte)v->count;
    memcpy(v->blob_out + 1, v->blob_in, v->blob_size);
}

/* The storage of variable vr as an array of elements of the given type, or NULL. */
enum { F64, F32, I8, U8, I16, U16, I32, U32, I64, U64, BOOL };
static void *address(Values *v, fmi3ValueReference vr, int type, size_t *count) {
    size_t n = (size_t)v->n;
    *count = 1;
    switch (vr) {
    case V_TIME: return type == F64 ? &v->time : NULL;
    case V_N: return type == U64 ? &v->n : NULL;
    case V_U: *count = n; return type == F64 ? v->u : NULL;
    case V_X: *count = n; return type == F64 ? v->x : NULL;
    case V_DX: *count = n; return type == F64 ? v->dx : NULL;
    case V_Y: *count = n; return type == F64 ? v->y : NULL;
    case V_A: return type == F64 ? &v->a : NULL;
    case V_D: return type == F64 ? &v->d : NULL;
    case V_K: *count = 4; return type == F64 ? v->K : NULL;
    case V_M: *count = 4; return type == F64 ? v->M : NULL;
    case V_TSTOP: return type == F64 ? &v->t_stop : NULL;
    case V_COUNT: return type == I32 ? &v->count : NULL;
    case V_POSITIVE: return type == BOOL ? &v->positive : NULL;
    case V_FLAG: return type == BOOL ? &v->flag_in : NULL;
    case V_F32IN: return type == F32 ? &v->f32_in : NULL;
    case V_F32OUT: return type == F32 ? &v->f32_out : NULL;
    case V_IN8: return type == I8 ? &v->in8 : NULL;
    case V_OUT8: return type == I8 ? &v->out8 : NULL;
    case V_INU8: return type == U8 ? &v->inu8 : NULL;
    case V_OUTU8: return type == U8 ? &v->outu8 : NULL;
    case V_IN16: return type == I16 ? &v->in16 : NULL;
    case V_OUT16: return type == I16 ? &v->out16 : NULL;
    case V_INU16: return type == U16 ? &v->inu16 : NULL;
    case V_OUTU16: return type == U16 ? &v->outu16 : NULL;
    case V_INU32: return type == U32 ? &v->inu32 : NULL;
    case V_OUTU32: return type == U32 ? &v->outu32 : NULL;
    case V_IN64: return type == I64 ? &v->in64 : NULL;
    case V_OUT64: return type == I64 ? &v->out64 : NULL;
    case V_INU64: return type == U64 ? &v->inu64 : NULL;
    case V_OUTU64: return type == U64 ? &v->outu64 : NULL;
    default: return NULL;
    }
}

static fmi3Status access_values(Instance *c, const fmi3ValueReference vr[], size_t nvr, void *values, size_t nv,
                                int type, size_t size, int set) {
    size_t i, k = 0, count;
    if (!set) compute(&c->v);
    for (i = 0; i < nvr; i++) {
        char *p = address(&c->v, vr[i], type, &count);
        if (!p) FAIL(c, "value reference %u has another type", vr[i]);
        if (k + count > nv) FAIL(c, "nValues = %zu is too small", nv);
        if (set && vr[i] == V_N) {
            if (c->v.mode != 1) FAIL(c, "the structural parameter n can only be set in Configuration Mode");
            if (((fmi3UInt64 *)values)[k] > MAXN) FAIL(c, "n must not exceed %d", MAXN);
        }
        if (set) memcpy(p, (char *)values + k * size, count * size);
        else memcpy((char *)values + k * size, p, count * size);
        k += count;
    }
    if (k != nv) FAIL(c, "nValues = %zu, expected %zu", nv, k);
    return fmi3OK;
}

#define ACCESSORS(Name, ctype, tag) \
    fmi3Status fmi3Get##Name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, ctype values[], \
                             size_t nv) { return access_values(c, vr, nvr, values, nv, tag, sizeof(ctype), 0); } \
    fmi3Status fmi3Set##Name(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const ctype values[], \
                             size_t nv) { return access_values(c, vr, nvr, (void *)values, nv, tag, sizeof(ctype), 1); }
ACCESSORS(Float64, fmi3Float64, F64)
ACCESSORS(Float32, fmi3Float32, F32)
ACCESSORS(Int8, fmi3Int8, I8)
ACCESSORS(UInt8, fmi3UInt8, U8)
ACCESSORS(Int16, fmi3Int16, I16)
ACCESSORS(UInt16, fmi3UInt16, U16)
ACCESSORS(Int32, fmi3Int32, I32)
ACCESSORS(UInt32, fmi3UInt32, U32)
ACCESSORS(Int64, fmi3Int64, I64)
ACCESSORS(UInt64, fmi3UInt64, U64)
ACCESSORS(Boolean, fmi3Boolean, BOOL)

fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3String values[], size_t nv) {
    Instance *in = c;
    size_t i;
    compute(&in->v);
    for (i = 0; i < nvr; i++) {
        if (vr[i] == V_LABEL) values[i] = in->v.label;
        else if (vr[i] == V_TEXT) values[i] = in->v.text;
        else FAIL(in, "value reference %u is no String", vr[i]);
    }
    return fmi3OK;
}

fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3String values[],
                         size_t nv) {
    Instance *in = c;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != V_LABEL) FAIL(in, "value reference %u is no settable String", vr[i]);
        strncpy(in->v.label, values[i] ? values[i] : "", TEXT - 1);
    }
    return fmi3OK;
}

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t sizes[],
                         fmi3Binary values[], size_t nv) {
    Instance *in = c;
    size_t i;
    compute(&in->v);
    for (i = 0; i < nvr; i++) {
        if (vr[i] == V_BLOBIN) { values[i] = in->v.blob_in; sizes[i] = in->v.blob_size; }
        else if (vr[i] == V_BLOBOUT) { values[i] = in->v.blob_out; sizes[i] = in->v.blob_size + 1; }
        else FAIL(in, "value reference %u is no Binary", vr[i]);
    }
    return fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t sizes[],
                         const fmi3Binary values[], size_t nv) {
    Instance *in = c;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != V_BLOBIN || sizes[i] > BLOB) FAIL(in, "cannot set Binary value reference %u", vr[i]);
        memcpy(in->v.blob_in, values[i], sizes[i]);
        in->v.blob_size = sizes[i];
    }
    return fmi3OK;
}

/* --- life cycle --------------------------------------------------------------------------------- */
static Instance *instantiate(fmi3String name, fmi3String token, fmi3InstanceEnvironment env,
                             fmi3LogMessageCallback log, int me) {
    Instance *c;
    char message[200];
    if (!log) return NULL;
    if (!token || strcmp(token, TOKEN)) {
        snprintf(message, sizeof message, "wrong instantiation token %s: this binary is %s", token ? token : "", TOKEN);
        log(env, fmi3Error, "logStatusError", message);
        return NULL;
    }
    c = calloc(1, sizeof(Instance));
    c->env = env;
    c->log = log;
    c->me = me;
    strncpy(c->name, name ? name : "", TEXT - 1);
    c->v.n = 3;
    c->v.u[0] = 1.0; c->v.u[1] = 2.0; c->v.u[2] = 3.0;
    c->v.a = 1.0; c->v.d = 0.5;
    c->v.K[0] = 1.0; c->v.K[1] = 2.0; c->v.K[2] = 3.0; c->v.K[3] = 4.0;
    c->v.t_stop = -1.0;
    c->v.f32_in = 0.25f;
    strcpy(c->v.label, "c");
    c->v.blob_in[0] = 1; c->v.blob_in[1] = 2; c->v.blob_size = 2;
    return c;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
                                         fmi3Boolean logging, fmi3Boolean eventMode, fmi3Boolean earlyReturn,
                                         const fmi3ValueReference required[], size_t nRequired,
                                         fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                         fmi3IntermediateUpdateCallback update) {
    return instantiate(name, token, env, log, 0);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources,
                                          fmi3Boolean visible, fmi3Boolean logging, fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback log) {
    return instantiate(name, token, env, log, 1);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String resources,
                                               fmi3Boolean visible, fmi3Boolean logging, fmi3InstanceEnvironment env,
                                               fmi3LogMessageCallback log, fmi3ClockUpdateCallback clock,
                                               fmi3LockPreemptionCallback lock,
                                               fmi3UnlockPreemptionCallback unlock) { return NULL; }

void fmi3FreeInstance(fmi3Instance c) { free(c); }
const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String categories[]) {
    return fmi3OK;
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) { ((Instance *)c)->v.mode = 1; return fmi3OK; }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) { ((Instance *)c)->v.mode = 0; return fmi3OK; }

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean td, fmi3Float64 tol, fmi3Float64 start,
                                       fmi3Boolean sd, fmi3Float64 stop) {
    Instance *in = c;
    in->v.time = start;
    in->v.mode = 2;
    return fmi3OK;
}

static void update_count(Values *v) { v->count = (fmi3Int32)floor(v->time / 0.25 + 1e-9); }

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    Instance *in = c;
    in->v.mode = 3;
    update_count(&in->v);
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { return fmi3OK; }

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noSetPrior, fmi3Boolean *event,
                      fmi3Boolean *terminate, fmi3Boolean *early, fmi3Float64 *last) {
    Instance *in = c;
    Values *v = &in->v;
    double decay = exp(-v->a * h);
    size_t i;
    if (fabs(t - v->time) > 1e-9 * (1.0 + fabs(t))) FAIL(in, "doStep at t = %.17g, but the FMU is at %.17g", t, v->time);
#ifdef COSIM3_CRASH     /* the crash test FMUs (build.fmu("crash1")): 1 segfault, 2 abort(), 9 _exit(0) from t = 0.5 s */
    if (t >= 0.5 - 1e-9) {
        volatile int *nowhere = NULL;
        if (COSIM3_CRASH == 1) *nowhere = 1;
        if (COSIM3_CRASH == 2) abort();
        if (COSIM3_CRASH == 9) _exit(0);
    }
#endif
    for (i = 0; i < v->n; i++)
        v->x[i] = v->a > 0 ? v->x[i] * decay + v->u[i] / v->a * (1.0 - decay) : v->x[i] + v->u[i] * h;
    v->time = t + h;
    update_count(v);
    *event = fmi3False;
    *early = fmi3False;
    *last = v->time;
    *terminate = v->t_stop > 0 && v->time >= v->t_stop - 1e-12;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3EnterEventMode(fmi3Instance c) { return fmi3OK; }
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { return fmi3OK; }

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *needed, fmi3Boolean *terminate,
                                    fmi3Boolean *nominalsChanged, fmi3Boolean *valuesChanged, fmi3Boolean *defined,
                                    fmi3Float64 *next) {
    Values *v = &((Instance *)c)->v;
    update_count(v);
    *needed = fmi3False;
    *nominalsChanged = fmi3False;
    *valuesChanged = fmi3False;
    *terminate = v->t_stop > 0 && v->time >= v->t_stop - 1e-12;
    *defined = fmi3True;
    *next = (v->count + 1) * 0.25;
    if (v->t_stop > v->time + 1e-12 && v->t_stop < *next) *next = v->t_stop;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetPrior, fmi3Boolean *enterEvent,
                                       fmi3Boolean *terminate) {
    *enterEvent = fmi3False;
    *terminate = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 t) { ((Instance *)c)->v.time = t; return fmi3OK; }

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx) {
    memcpy(((Instance *)c)->v.x, x, nx * sizeof(fmi3Float64));
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    memcpy(x, ((Instance *)c)->v.x, nx * sizeof(fmi3Float64));
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t nx) {
    Values *v = &((Instance *)c)->v;
    compute(v);
    memcpy(dx, v->dx, nx * sizeof(fmi3Float64));
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nx) {
    size_t i;
    for (i = 0; i < nx; i++) nominals[i] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t nz) { return fmi3OK; }
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *nz) { *nz = 0; return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *nx) {
    *nx = (size_t)((Instance *)c)->v.n;
    return fmi3OK;
}

/* --- FMU state: a copy of the values ----------------------------------------------------------- */
fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state) {
    if (!*state) *state = malloc(sizeof(Values));
    memcpy(*state, &((Instance *)c)->v, sizeof(Values));
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state) {
    memcpy(&((Instance *)c)->v, state, sizeof(Values));
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state) { free(*state); *state = NULL; return fmi3OK; }
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size) {
    *size = sizeof(Values);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte bytes[], size_t size) {
    memcpy(bytes, state, sizeof(Values));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte bytes[], size_t size, fmi3FMUState *state) {
    if (size != sizeof(Values)) FAIL((Instance *)c, "serialized state of %zu bytes, expected %zu", size, sizeof(Values));
    if (!*state) *state = malloc(sizeof(Values));
    memcpy(*state, bytes, size);
    return fmi3OK;
}

/* --- what this FMU does not do ------------------------------------------------------------------ */
#define NOT_SUPPORTED(c) FAIL((Instance *)(c), "not supported by this test FMU")
fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    NOT_SUPPORTED(c);
}
fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    NOT_SUPPORTED(c);
}
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr, size_t *n) { NOT_SUPPORTED(c); }
fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent, size_t e1[],
                                       fmi3ValueReference independents[], size_t e2[], fmi3DependencyKind kinds[],
                                       size_t n) { NOT_SUPPORTED(c); }
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nu,
                                        const fmi3ValueReference knowns[], size_t nk, const fmi3Float64 seed[],
                                        size_t ns, fmi3Float64 sensitivity[], size_t nsens) { NOT_SUPPORTED(c); }
fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nu,
                                    const fmi3ValueReference knowns[], size_t nk, const fmi3Float64 seed[], size_t ns,
                                    fmi3Float64 sensitivity[], size_t nsens) { NOT_SUPPORTED(c); }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 i[],
                                  fmi3IntervalQualifier q[]) { NOT_SUPPORTED(c); }
fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3UInt64 i[],
                                   fmi3UInt64 r[], fmi3IntervalQualifier q[]) { NOT_SUPPORTED(c); }
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 s[]) {
    NOT_SUPPORTED(c);
}
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3UInt64 s[],
                                fmi3UInt64 r[]) { NOT_SUPPORTED(c); }
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 i[]) {
    NOT_SUPPORTED(c);
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 i[],
                                   const fmi3UInt64 r[]) { NOT_SUPPORTED(c); }
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 s[]) {
    NOT_SUPPORTED(c);
}
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 s[],
                                const fmi3UInt64 r[]) { NOT_SUPPORTED(c); }
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) { NOT_SUPPORTED(c); }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Int32 o[],
                                    fmi3Float64 values[], size_t nv) { NOT_SUPPORTED(c); }
fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clock, fmi3Float64 t) { NOT_SUPPORTED(c); }
