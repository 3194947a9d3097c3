/* fastcalls.h: the fast path of fmi2GetReal, fmi2SetReal and fmi2DoStep (fastcalls.c) that the FMI 2.0 layer (fmi2.c)
 * takes before pythonfmu's. */
#ifndef FASTCALLS_H
#define FASTCALLS_H

#include <stddef.h>

#include "fmi2Functions.h"

/* Around each pythonfmu call that makes a slave (instantiate, reset): open before, take after, on the
 * same thread (the slave made then, if it is one of ours, serves the instance ``c`` from now on). */
void fastcalls_open(void);
void fastcalls_take(fmi2Component c);
/* Before the slave of ``c`` goes (free, reset). */
void fastcalls_forget(fmi2Component c);
/* 1 when the call was served (every value got or set), 0 when pythonfmu's binary must make it. */
int fastcalls_get_real(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]);
int fastcalls_set_real(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]);
/* 1 when the step was made and is fmi2OK; 0 when pythonfmu's binary must make the call (it then makes the
 * step, or replays the outcome of the one made here); -1 when the step was made and its outcome could not
 * be handed on (an error). */
int fastcalls_do_step(fmi2Component c, fmi2Real t, fmi2Real h);

#endif
