/* The compiled step loop of cosim: Gauss-Seidel or Jacobi macro steps over a block of steps.
 *
 * cosim/run/step_loop.py compiles this file with the system C compiler (-ffp-contract=off: a product and a
 * sum round separately, as in Python) and drives it through ctypes.  It makes the calls that
 * cosim.run.algorithms's Python path makes, in the same order and with the same arithmetic, so the
 * results are bit for bit the same:
 *   fill  in[i] = *source[i] * factor[i] + offset[i]
 *   push  fmi2SetReal of all inputs (when there are any)
 *   step  fmi2DoStep(t_k, h_k), t_k = t_0 + (k - 1) h exactly as Python computes it
 *   pull  fmi2GetReal of all outputs, then the non-finite check
 * A call that returns fmi2Warning goes on, as in Python; it is counted in the component's counter
 * and the first one of each phase is kept (its time) for Python to report.
 * A port without an FMU instance is stepped by Python (model exchange, algebraic loops, proxies,
 * typed signals): under Gauss-Seidel the callback steps its whole group, under Jacobi it does one
 * phase.  The first call that fails ends the block; ``where`` says which and Python raises the
 * error the Python path raises.  Every sampled step writes a row: time, then every column.
 * A paced run (cosim.run.pacing) waits after step k for the absolute deadline of t_k with
 * clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME) and records how late t_k was reached.
 */
#define _POSIX_C_SOURCE 200809L
#include <errno.h>
#include <math.h>
#include <stddef.h>
#include <time.h>

typedef int (*set_real_fn)(void *, const unsigned int *, size_t, const double *);
typedef int (*get_real_fn)(void *, const unsigned int *, size_t, double *);
typedef int (*do_step_fn)(void *, double, double, int);
typedef int (*python_fn)(int index, int phase, double t, double h);

enum { FILL, PUSH, STEP, PULL };                              /* phases; a failed call is one of them */
enum { NONE, FAILED_PUSH, FAILED_STEP, FAILED_PULL, NON_FINITE, FAILED_PYTHON, LATE };

typedef struct {
    void *instance;                    /* the FMU instance; NULL: this port is stepped by Python */
    set_real_fn set_real;
    do_step_fn do_step;
    get_real_fn get_real;
    const unsigned int *in_vrs;
    double *in_values;
    size_t n_in;
    const unsigned int *out_vrs;
    double *out_values;
    size_t n_out;
    const double *const *sources;      /* per input: the source value, its factor and offset */
    const double *factors;
    const double *offsets;
    const int *errors;                 /* error messages the component logged so far */
    double time;                       /* Component.time: t_k before a step, t_k + h_k after it */
    int *warnings;                     /* calls of the component that returned fmi2Warning */
    int warned;                        /* a phase warned for the first time (Python reports and clears it) */
    int warned_in[4];                  /* per phase (PUSH, STEP, PULL): it has warned */
    double warned_at[4];               /* the time of its first warning */
} Port;

typedef struct {
    volatile long step;                /* the step in progress (read by other threads) */
    volatile int port;                 /* the port in progress (index in the ports array) */
    volatile int phase;                /* its phase in progress: FILL, PUSH, STEP or PULL */
    int failed;                        /* NONE, or what failed */
    int status;                        /* the FMI status of the failed call */
    int errors_before;                 /* *errors just before the last fmi2DoStep of that port */
} Where;

typedef struct {
    double t0;                         /* CLOCK_MONOTONIC [s] when the first step started */
    double factor;                     /* the real-time factor */
    double limit;                      /* lateness [s] that ends the run; <= 0: none (catch-up) */
    double *lateness;                  /* per communication point k = 0 .. n: how late it was reached [s] */
    long overruns;                     /* points reached after their deadline */
} Pace;

static int fail(Where *w, int what, int status) {
    w->failed = what;
    w->status = status;
    return 1;
}

/* A call returned fmi2Warning: count it, keep the first of each phase. */
static void warned(Port *p, int phase) {
    ++*p->warnings;
    if (!p->warned_in[phase]) {
        p->warned_in[phase] = 1;
        p->warned_at[phase] = p->time;
        p->warned = 1;
    }
}

static void fill(Port *p) {
    size_t i;
    for (i = 0; i < p->n_in; i++)
        p->in_values[i] = *p->sources[i] * p->factors[i] + p->offsets[i];
}

static int push(Port *p, Where *w) {
    int status;
    w->phase = PUSH;
    if (!p->n_in)
        return 0;
    if ((status = p->set_real(p->instance, p->in_vrs, p->n_in, p->in_values)) > 1)
        return fail(w, FAILED_PUSH, status);
    if (status == 1)
        warned(p, PUSH);
    return 0;
}

static int step(Port *p, double t, double h, Where *w) {
    int status;
    p->time = t;
    w->phase = STEP;
    w->errors_before = *p->errors;
    if ((status = p->do_step(p->instance, t, h, 1)) > 1)
        return fail(w, FAILED_STEP, status);
    if (status == 1)
        warned(p, STEP);
    p->time = t + h;
    return 0;
}

static int pull(Port *p, Where *w) {
    size_t i;
    int status;
    if (!p->n_out)
        return 0;
    w->phase = PULL;
    if ((status = p->get_real(p->instance, p->out_vrs, p->n_out, p->out_values)) > 1)
        return fail(w, FAILED_PULL, status);
    if (status == 1)
        warned(p, PULL);
    for (i = 0; i < p->n_out; i++)
        if (!isfinite(p->out_values[i]))
            return fail(w, NON_FINITE, 0);
    return 0;
}

static int gauss_seidel(Port *ports, int n, python_fn python, double t, double h, Where *w) {
    int i;
    for (i = 0; i < n; i++) {
        Port *p = ports + i;
        w->port = i;
        if (!p->instance) {
            if (python(i, STEP, t, h))
                return fail(w, FAILED_PYTHON, 0);
            continue;
        }
        fill(p);
        if (push(p, w) || step(p, t, h, w) || pull(p, w))
            return 1;
    }
    return 0;
}

static int jacobi(Port *ports, int n, python_fn python, double t, double h, Where *w) {
    int phase, i, failed;
    for (phase = FILL; phase <= PULL; phase++)
        for (i = 0; i < n; i++) {
            Port *p = ports + i;
            w->port = i;
            if (!p->instance)
                failed = python(i, phase, t, h) ? fail(w, FAILED_PYTHON, 0) : 0;
            else if (phase == FILL) {
                fill(p);
                failed = 0;
            } else
                failed = phase == PUSH ? push(p, w) : phase == STEP ? step(p, t, h, w) : pull(p, w);
            if (failed)
                return 1;
        }
    return 0;
}

/* The layout the ctypes declarations of step_loop.py must have: it reads this table when it loads the
 * library and runs the Python loop instead where one entry differs. */
typedef struct {
    const char *name;
    long value;
} Fact;

#define SIZE(T) {"sizeof(" #T ")", (long)sizeof(T)}
#define FIELD(T, f) {"offsetof(" #T ", " #f ")", (long)offsetof(T, f)}, \
                    {"sizeof(" #T "." #f ")", (long)sizeof(((T *)0)->f)}
#define VALUE(e) {#e, (long)(e)}

static const Fact LAYOUT[] = {
    SIZE(Port), FIELD(Port, instance), FIELD(Port, set_real), FIELD(Port, do_step), FIELD(Port, get_real),
    FIELD(Port, in_vrs), FIELD(Port, in_values), FIELD(Port, n_in), FIELD(Port, out_vrs), FIELD(Port, out_values),
    FIELD(Port, n_out), FIELD(Port, sources), FIELD(Port, factors), FIELD(Port, offsets), FIELD(Port, errors),
    FIELD(Port, time), FIELD(Port, warnings), FIELD(Port, warned), FIELD(Port, warned_in), FIELD(Port, warned_at),
    SIZE(Pace), FIELD(Pace, t0), FIELD(Pace, factor), FIELD(Pace, limit), FIELD(Pace, lateness),
    FIELD(Pace, overruns),
    SIZE(Where), FIELD(Where, step), FIELD(Where, port), FIELD(Where, phase), FIELD(Where, failed),
    FIELD(Where, status), FIELD(Where, errors_before),
    VALUE(FILL), VALUE(PUSH), VALUE(STEP), VALUE(PULL),
    VALUE(NONE), VALUE(FAILED_PUSH), VALUE(FAILED_STEP), VALUE(FAILED_PULL), VALUE(NON_FINITE), VALUE(FAILED_PYTHON),
    VALUE(LATE),
};

/* The table above: *facts points to it; returns its length. */
int cosim_layout(const Fact **facts) {
    *facts = LAYOUT;
    return (int)(sizeof LAYOUT / sizeof LAYOUT[0]);
}

static double seconds(void) {
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);     /* time.monotonic() of Python on Linux */
    return (double)now.tv_sec + 1e-9 * (double)now.tv_nsec;
}

/* After step k: wait for the deadline of t_k, record its lateness; 1 when the run must end (w->failed:
 * LATE, the lateness is past the limit; NONE, a signal interrupted the wait: Python looks at it). */
static int pace_to(Pace *p, double tk, double start, long k, Where *w) {
    double deadline = p->t0 + (tk - start) / p->factor, now = seconds();
    if (now >= deadline)
        p->overruns++;
    else {
        struct timespec at;
        double whole = (double)(long)deadline;
        at.tv_sec = (time_t)whole;
        at.tv_nsec = (long)((deadline - whole) * 1e9);
        if (at.tv_nsec > 999999999L)
            at.tv_nsec = 999999999L;
        if (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &at, NULL) == EINTR) {
            p->lateness[k] = 0.0;
            return 1;
        }
        now = seconds();
    }
    p->lateness[k] = now > deadline ? now - deadline : 0.0;
    return p->limit > 0 && p->lateness[k] > p->limit ? fail(w, LATE, 0) : 0;
}

/* Steps k = k0 + 1 .. k1 of n, and no more once ``budget`` seconds have passed; returns the last
 * step completed.  A step k with k % decimation == 0 writes one row of 1 + n_columns values to
 * ``rows`` (rows may be NULL: nothing is sampled) before w->step moves on, so that another
 * thread may read the rows of the steps before w->step.  ``pace`` (NULL: run free) paces the steps. */
long cosim_steps(Port *ports, int n_ports, int use_jacobi, python_fn python, double start, double h,
                 double last, double stop, long n, long k0, long k1, long decimation,
                 const double *const *columns, int n_columns, double *rows, double budget, Where *w,
                 Pace *pace) {
    long k;
    int j;
    double end = seconds() + budget;
    w->failed = NONE;
    for (k = k0 + 1; k <= k1; k++) {
        double t = start + (double)(k - 1) * h, hk = k != n ? h : last;
        w->step = k;
        if (use_jacobi ? jacobi(ports, n_ports, python, t, hk, w) : gauss_seidel(ports, n_ports, python, t, hk, w))
            return k - 1;
        if (rows && k % decimation == 0) {
            *rows++ = k != n ? start + (double)k * h : stop;
            for (j = 0; j < n_columns; j++)
                *rows++ = *columns[j];
        }
        if (pace && pace_to(pace, k != n ? start + (double)k * h : stop, start, k, w))
            return k;
        if (seconds() > end)
            return k;
    }
    return k1;
}
