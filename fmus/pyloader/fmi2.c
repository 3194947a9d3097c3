/* The FMI 2.0 layer of fmus/pyloader (pyloader.c): the functions that take no instance; every other
 * function pythonfmu's binary exports is forwarded by forwarded.h (fmus/pyloader/forwarding.py). */
#include <stdio.h>

#include "fmi2Functions.h"
#include "pyloader.h"
#include "forwarded.h"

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
    fmi2Component c = inner_fmi2Instantiate(name, type, guid, resources, functions, visible, logging);
    pyloader_instantiated();
    return c;
}
