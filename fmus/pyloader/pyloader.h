/* pyloader.h: what the FMI layers (fmi2.c, fmi3.c) use of the shared part (pyloader.c), which finds and
 * starts Python and loads pythonfmu's binary.  A layer defines pyloader_bind and the FMI functions that
 * do not take an instance (instantiation, version); fmus/pyloader/forwarding.py writes the rest into
 * forwarded.h, which the layer includes after this header. */
#ifndef PYLOADER_H
#define PYLOADER_H

/* Python was found and pythonfmu's binary loaded: FMI calls can be forwarded. */
extern int pyloader_ready;
/* Why this FMU cannot run here (empty when it can): what the instantiate functions log. */
extern char pyloader_problem[4096];

/* Look up the FMI functions of pythonfmu's binary ``inner``: NULL, or the name of one that is missing. */
const char *pyloader_bind(void *inner);

/* Give this thread a Python thread state that lasts until it exits, unless it has one. */
extern __thread int pyloader_attached;
void pyloader_attach(void);
#define PYLOADER_ATTACH() do { if (!pyloader_attached) pyloader_attach(); } while (0)

/* Around each instantiate call of pythonfmu's binary: one at a time, and its interpreter holder dropped. */
void pyloader_instantiating(void);
void pyloader_instantiated(void);

#endif
