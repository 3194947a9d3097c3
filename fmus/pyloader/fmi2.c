/* The FMI 2.0 layer of fmus/pyloader (pyloader.c): the functions that take no instance, and those that
 * take the fast path of fastcalls.c (forwarding.LAYER); every other function pythonfmu's binary exports
 * is forwarded by forwarded.h (fmus/pyloader/forwarding.py). */
#include <stdio.h>

#include "fmi2Functions.h"
#include "pyloader.h"
#include "forwarded.h"
#include "fastcalls.h"

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    if (!pyloader_ready) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError", "%s",
                              pyloader_problem);
        else
            fprintf(stderr, "%s: %s\n", name ? name : "fmi2Instantiate", pyloader_problem);
        return NULL;
    }
    pyloader_instantiating();
    fastcalls_open();
    fmi2Component c = inner_fmi2Instantiate(name, type, guid, resources, functions, visible, logging);
    fastcalls_take(c);
    pyloader_instantiated();
    return c;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    if (!c || !pyloader_ready) return fmi2Error;
    PYLOADER_ATTACH();
    return fastcalls_get_real(c, vr, nvr, value) ? fmi2OK : inner_fmi2GetReal(c, vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    if (!c || !pyloader_ready) return fmi2Error;
    PYLOADER_ATTACH();
    return fastcalls_set_real(c, vr, nvr, value) ? fmi2OK : inner_fmi2SetReal(c, vr, nvr, value);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_set_state_before) {
    if (!c || !pyloader_ready) return fmi2Error;
    PYLOADER_ATTACH();
    int made = fastcalls_do_step(c, t, h);
    return made == 1 ? fmi2OK : made < 0 ? fmi2Error : inner_fmi2DoStep(c, t, h, no_set_state_before);
}

/* pythonfmu's reset makes a new slave */
fmi2Status fmi2Reset(fmi2Component c) {
    if (!c || !pyloader_ready) return fmi2Error;
    PYLOADER_ATTACH();
    fastcalls_forget(c);
    fastcalls_open();
    fmi2Status status = inner_fmi2Reset(c);
    fastcalls_take(c);
    return status;
}

void fmi2FreeInstance(fmi2Component c) {
    if (!c || !pyloader_ready) return;
    PYLOADER_ATTACH();
    fastcalls_forget(c);
    inner_fmi2FreeInstance(c);
}
