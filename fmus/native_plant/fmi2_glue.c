/* FMI 2.0 interface of the native plant: co-simulation and model exchange in one binary.
 *
 * Compiled against the fmi2Functions.h that fmpy ships (fmpy/c-code).  The model itself is in
 * arm_plant.c; this file maps value references to model fields, checks the calling sequence
 * where a wrong call would silently give wrong results, logs through the environment's logger
 * and saves/restores the complete state (fmi2GetFMUstate, also serialized).  The value
 * references, parameters and their checks come from plant_interface.h (generated from the
 * Python plant's table, fmus/shared/plant_interface.py).
 *
 * Build-time macros (set by fmus/build_native.py):
 *   MODEL_GUID    the guid of the modelDescription.xml this binary belongs to
 *   ANGLE_SCALE   unit of the angle variables seen from outside: 1 (rad) or 180/pi (deg);
 *                 the model works in SI, only values crossing the interface are scaled.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_config.h"
#include "arm_plant.h"

#ifndef MODEL_GUID
#error "MODEL_GUID must be defined by the build"
#endif
#ifndef ANGLE_SCALE
#define ANGLE_SCALE 1.0
#endif

#define NX (2 * N_JOINTS)
#define IN(vr, base) ((fmi2ValueReference)((vr) - (base)) < N_JOINTS)   /* base <= vr < base + 2 */

typedef enum { INSTANTIATED, INITIALIZATION, STEPPING, EVENT, CONTINUOUS, TERMINATED, FAILED } Phase;

typedef struct {
    Plant plant;
    double time;
    Phase phase;
} Snapshot;                      /* everything an FMU state holds */

typedef struct {
    Snapshot s;
    fmi2Type type;
    fmi2CallbackFunctions cb;
    char name[128];
    int logging;
} Instance;

static void logf_(Instance *c, fmi2Status status, const char *category, const char *fmt, ...) {
    char text[1024];
    va_list ap;
    if (!c->cb.logger || (status == fmi2OK && !c->logging)) return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, "%s", text);
}

static fmi2Status fail(Instance *c, const char *fmt, const char *detail) {
    logf_(c, fmi2Error, "logStatusError", fmt, detail);
    return fmi2Error;
}

/* --- values by reference ------------------------------------------------------------------- */
/* The Real parameter with value reference vr (NULL if there is none), and the factor from the
 * model's SI value to the interface's unit. */
static double *param(Plant *p, fmi2ValueReference vr, double *scale) {
    int angle;
    double *field = params_real(&p->p, vr, &angle);
    *scale = angle ? ANGLE_SCALE : 1.0;
    return field;
}

static int get_real(Instance *c, fmi2ValueReference vr, double *value) {
    Plant *p = &c->s.plant;
    double scale, ddq[NX], f[N_JOINTS], *field;
    if (IN(vr, VR_TAU)) { *value = p->tau[vr - VR_TAU]; return 0; }
    if (IN(vr, VR_Q)) { *value = p->q[vr - VR_Q] * ANGLE_SCALE; return 0; }
    if (IN(vr, VR_DQ) || IN(vr, VR_DER_Q)) {
        *value = p->dq[vr < VR_DER_Q ? vr - VR_DQ : vr - VR_DER_Q] * ANGLE_SCALE;
        return 0;
    }
    if (IN(vr, VR_TAU_F)) {
        if (c->type == fmi2ModelExchange && c->s.phase != INSTANTIATED && c->s.phase != INITIALIZATION) {
            plant_friction(p, f);
            *value = f[vr - VR_TAU_F];
        } else {
            *value = p->tau_f[vr - VR_TAU_F];
        }
        return 0;
    }
    if (IN(vr, VR_DER_DQ)) {
        if (plant_derivatives(p, ddq) != 0) return -1;
        *value = ddq[N_JOINTS + vr - VR_DER_DQ] * ANGLE_SCALE;
        return 0;
    }
    if ((field = param(p, vr, &scale)) != NULL) { *value = *field * scale; return 0; }
    return -2;
}

/* --- FMI functions: common ------------------------------------------------------------------ */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    (void)nCategories; (void)categories;
    ((Instance *)c)->logging = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)fmuResourceLocation; (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    Instance *c = functions->allocateMemory(1, sizeof(Instance));
    if (!c) return NULL;
    c->cb = *functions;
    snprintf(c->name, sizeof c->name, "%s", instanceName ? instanceName : "plant");
    c->logging = loggingOn;
    c->type = fmuType;
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        logf_(c, fmi2Error, "logStatusError", "wrong GUID %s: this binary belongs to the model description "
              "with guid %s; rebuild the FMU", fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
        functions->freeMemory(c);
        return NULL;
    }
    plant_defaults(&c->s.plant);
    c->s.phase = INSTANTIATED;
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    if (c) ((Instance *)c)->cb.freeMemory(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    ((Instance *)c)->s.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    ((Instance *)c)->s.phase = INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = c;
    char problems[1024];
    if (params_check(&inst->s.plant.p, problems, sizeof problems)) {
        inst->s.phase = FAILED;
        return fail(inst, "invalid parameters: %s", problems);
    }
    plant_initialize(&inst->s.plant);
    inst->s.phase = inst->type == fmi2CoSimulation ? STEPPING : EVENT;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    ((Instance *)c)->s.phase = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = c;
    plant_defaults(&inst->s.plant);
    inst->s.phase = INSTANTIATED;
    inst->s.time = 0.0;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *inst = c;
    for (size_t i = 0; i < nvr; i++) {
        int status = get_real(inst, vr[i], &value[i]);
        if (status == -2) {
            char ref[32];
            snprintf(ref, sizeof ref, "%u", vr[i]);
            return fail(inst, "fmi2GetReal: no Real variable with value reference %s", ref);
        }
        if (status != 0) return fail(inst, "%s", "the inertia matrix is singular: check m1, m2, l1, l2, J1, J2");
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *inst = c;
    Plant *p = &inst->s.plant;
    for (size_t i = 0; i < nvr; i++) {
        double scale, *field;
        if (IN(vr[i], VR_TAU)) {
            p->tau[vr[i] - VR_TAU] = value[i];
        } else if ((field = param(p, vr[i], &scale)) != NULL) {
            if (inst->s.phase != INSTANTIATED && inst->s.phase != INITIALIZATION)
                return fail(inst, "%s", "fmi2SetReal: parameters are fixed after initialization");
            *field = value[i] / scale;
        } else {
            char ref[32];
            snprintf(ref, sizeof ref, "%u", vr[i]);
            return fail(inst, "fmi2SetReal: value reference %s is not an input or parameter", ref);
        }
    }
    if (inst->s.phase == INSTANTIATED || inst->s.phase == INITIALIZATION)
        plant_initialize(p);    /* outputs before the first step follow q0, dq0 (as the Python plant) */
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] != VR_N_SUBSTEPS) return fail(c, "%s", "fmi2GetInteger: the only Integer is n_substeps");
        value[i] = ((Instance *)c)->s.plant.p.n_substeps;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    Instance *inst = c;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] != VR_N_SUBSTEPS) return fail(inst, "%s", "fmi2SetInteger: the only Integer is n_substeps");
        if (inst->s.phase != INSTANTIATED && inst->s.phase != INITIALIZATION)
            return fail(inst, "%s", "fmi2SetInteger: n_substeps is fixed after initialization");
        inst->s.plant.p.n_substeps = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr; (void)value;
    return nvr ? fail(c, "%s", "the plant has no Boolean variables") : fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr; (void)value;
    return nvr ? fail(c, "%s", "the plant has no Boolean variables") : fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)value;
    return nvr ? fail(c, "%s", "the plant has no String variables") : fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr; (void)value;
    return nvr ? fail(c, "%s", "the plant has no String variables") : fmi2OK;
}

/* --- FMU state ------------------------------------------------------------------------------ */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *inst = c;
    if (!*state) *state = inst->cb.allocateMemory(1, sizeof(Snapshot));
    if (!*state) return fail(inst, "%s", "out of memory saving the FMU state");
    memcpy(*state, &inst->s, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    if (!state) return fail(c, "%s", "fmi2SetFMUstate: no state given");
    memcpy(&((Instance *)c)->s, state, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    if (state && *state) {
        ((Instance *)c)->cb.freeMemory(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)c; (void)state;
    *size = sizeof(Snapshot);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    if (size < sizeof(Snapshot)) return fail(c, "%s", "fmi2SerializeFMUstate: buffer too small");
    memcpy(bytes, state, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    if (size != sizeof(Snapshot)) return fail(c, "%s", "fmi2DeSerializeFMUstate: not a state of this FMU");
    if (!*state) *state = ((Instance *)c)->cb.allocateMemory(1, sizeof(Snapshot));
    if (!*state) return fail(c, "%s", "out of memory restoring the FMU state");
    memcpy(*state, bytes, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return fail(c, "%s", "directional derivatives are not provided (providesDirectionalDerivative=false)");
}

/* --- co-simulation -------------------------------------------------------------------------- */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail(c, "%s", "input derivatives are not supported (canInterpolateInputs=false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail(c, "%s", "output derivatives are not provided (maxOutputDerivativeOrder=0)");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *inst = c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (inst->s.phase != STEPPING) return fail(inst, "%s", "fmi2DoStep called before fmi2ExitInitializationMode");
    if (!(communicationStepSize > 0.0)) return fail(inst, "%s", "fmi2DoStep: the step size must be > 0");
    if (plant_step(&inst->s.plant, communicationStepSize) != 0) {
        inst->s.phase = FAILED;
        return fail(inst, "%s", "the inertia matrix became singular: check m1, m2, l1, l2, J1, J2");
    }
    inst->s.time = currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return fail(c, "%s", "fmi2DoStep always completes synchronously; there is nothing to cancel");
}

static fmi2Status no_status(fmi2Component c) {
    return fail(c, "%s", "fmi2Get*Status: fmi2DoStep never returns fmi2Pending");
}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value; return no_status(c);
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (s == fmi2LastSuccessfulTime) { *value = ((Instance *)c)->s.time; return fmi2OK; }
    return no_status(c);
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value; return no_status(c);
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (s == fmi2Terminated) { *value = fmi2False; return fmi2OK; }
    return no_status(c);
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value; return no_status(c);
}

/* --- model exchange ------------------------------------------------------------------------- */
fmi2Status fmi2EnterEventMode(fmi2Component c) {
    ((Instance *)c)->s.phase = EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    Instance *inst = c;
    int changed = plant_event_update(&inst->s.plant);
    if (changed < 0) return fail(inst, "%s", "the inertia matrix is singular: check m1, m2, l1, l2, J1, J2");
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = changed ? fmi2True : fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    ((Instance *)c)->s.phase = CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)c; (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    ((Instance *)c)->s.time = time;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Plant *p = &((Instance *)c)->s.plant;
    if (nx != NX) return fail(c, "%s", "fmi2SetContinuousStates: the plant has 4 states (q1, q2, dq1, dq2)");
    for (int i = 0; i < N_JOINTS; i++) {
        p->q[i] = x[i] / ANGLE_SCALE;
        p->dq[i] = x[N_JOINTS + i] / ANGLE_SCALE;
    }
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Plant *p = &((Instance *)c)->s.plant;
    if (nx != NX) return fail(c, "%s", "fmi2GetContinuousStates: the plant has 4 states (q1, q2, dq1, dq2)");
    for (int i = 0; i < N_JOINTS; i++) {
        x[i] = p->q[i] * ANGLE_SCALE;
        x[N_JOINTS + i] = p->dq[i] * ANGLE_SCALE;
    }
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    if (nx != NX) return fail(c, "%s", "fmi2GetDerivatives: the plant has 4 states (q1, q2, dq1, dq2)");
    if (plant_derivatives(&((Instance *)c)->s.plant, dx) != 0)
        return fail(c, "%s", "the inertia matrix is singular: check m1, m2, l1, l2, J1, J2");
    for (size_t i = 0; i < nx; i++) dx[i] *= ANGLE_SCALE;
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    if (nz != N_JOINTS) return fail(c, "%s", "fmi2GetEventIndicators: the plant has 2 event indicators");
    if (plant_event_indicators(&((Instance *)c)->s.plant, z) != 0)
        return fail(c, "%s", "the inertia matrix is singular: check m1, m2, l1, l2, J1, J2");
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    (void)c;
    for (size_t i = 0; i < nx; i++) x_nominal[i] = ANGLE_SCALE;
    return fmi2OK;
}
