/* The FMI 3.0 layer of fmus/pyloader (pyloader.c): the functions that take no instance; every other
 * function pythonfmu3's binary exports is forwarded by forwarded.h (fmus/pyloader/forwarding.py). */
#include <stdio.h>

#include "fmi3Functions.h"
#include "pyloader.h"
#include "forwarded.h"

const char *fmi3GetVersion(void) { return fmi3Version; }

/* Whether an instance can be made; if not, the reason goes to the host's log callback (or stderr). */
static int can_instantiate(fmi3String name, fmi3InstanceEnvironment environment, fmi3LogMessageCallback log) {
    if (pyloader_ready) return 1;
    if (log)
        log(environment, fmi3Error, "logStatusError", pyloader_problem);
    else
        fprintf(stderr, "%s: %s\n", name ? name : "fmi3Instantiate", pyloader_problem);
    return 0;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String resources,
                                         fmi3Boolean visible, fmi3Boolean logging, fmi3Boolean event_mode,
                                         fmi3Boolean early_return, const fmi3ValueReference required[],
                                         size_t n_required, fmi3InstanceEnvironment environment,
                                         fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback update) {
    if (!can_instantiate(name, environment, log)) return NULL;
    pyloader_instantiating();
    fmi3Instance instance = inner_fmi3InstantiateCoSimulation(name, token, resources, visible, logging, event_mode,
                                                              early_return, required, n_required, environment, log,
                                                              update);
    pyloader_instantiated();
    return instance;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources,
                                          fmi3Boolean visible, fmi3Boolean logging,
                                          fmi3InstanceEnvironment environment, fmi3LogMessageCallback log) {
    if (!can_instantiate(name, environment, log)) return NULL;
    pyloader_instantiating();
    fmi3Instance instance = inner_fmi3InstantiateModelExchange(name, token, resources, visible, logging,
                                                               environment, log);
    pyloader_instantiated();
    return instance;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String resources,
                                               fmi3Boolean visible, fmi3Boolean logging,
                                               fmi3InstanceEnvironment environment, fmi3LogMessageCallback log,
                                               fmi3ClockUpdateCallback clock_update,
                                               fmi3LockPreemptionCallback lock, fmi3UnlockPreemptionCallback unlock) {
    if (!can_instantiate(name, environment, log)) return NULL;
    pyloader_instantiating();
    fmi3Instance instance = inner_fmi3InstantiateScheduledExecution(name, token, resources, visible, logging,
                                                                    environment, log, clock_update, lock, unlock);
    pyloader_instantiated();
    return instance;
}
