/* Values between the master and an isolated FMU's process through shared memory (Linux futexes).
 *
 * cosim/fmi/isolation/shared.py maps one block per isolated component (a memfd both processes map)
 * and drives this file through ctypes; the pipe protocol (cosim.fmi.isolation.protocol) stays for
 * everything else: loading, set-up calls, errors, log messages.  The block is a Head and then the
 * values of every buffer (slot) the master laid out once, each at an offset that only the master's
 * own table holds.  One hot request (inputs set, a step, outputs read) is:
 *   master: values of the slots set -> the block; the request (op, t, h, slot to read, slots set);
 *           the log area emptied; request = seq, a futex wake if the host sleeps; then wait until
 *           reply == seq, and copy the request's log out
 *   host:   wait until request != its last; set, step, read as asked (the FMU's own calls, FMI 2.0's
 *           or FMI 3.0's, or one Python callback for model exchange and partial FMI 3.0 arrays); the
 *           FMU's log messages into the log area as they come; status; reply = seq, a futex wake if
 *           the master sleeps
 * Under Jacobi (Proxy.at_once) a step whose outputs come with it returns once asked and its reply is
 * waited for when they are read: the master asks every FMU's process before it waits for any.
 * The master trusts nothing it reads from the block but numbers: the reply's sequence number must
 * be the last request's (or the one before it while the host works), the status OK or FAILED; the
 * values are copied out by the master's own offsets and counts, never by anything in the block, and
 * the log area is copied first, then checked record by record in the master's copy.
 * While it waits the master looks at the host's pidfd (its death) and at the clock (step and run
 * timeouts) every WAIT_SLICE; it never waits on anything the host process can hold.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <linux/futex.h>
#include <poll.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

typedef int (*set_real_fn)(void *, const unsigned int *, size_t, const double *);
typedef int (*get_real_fn)(void *, const unsigned int *, size_t, double *);
typedef int (*do_step_fn)(void *, double, double, int);
typedef int (*python_fn)(int op, int unused, double t, double h);
/* FMI 3.0: fmi3SetFloat64 / fmi3GetFloat64 (instance, vrs, nvr, values, nValues), fmi3DoStep with its flags */
typedef int (*set_float64_fn)(void *, const unsigned int *, size_t, const double *, size_t);
typedef int (*get_float64_fn)(void *, const unsigned int *, size_t, double *, size_t);
typedef int (*do_step3_fn)(void *, double, double, _Bool, _Bool *, _Bool *, _Bool *, double *);

#define MAX_SETS 64                    /* slots set in one request (more: a request of its own first) */
#define LOG_BYTES 65536                /* the log area of one request: records of a 4-byte length and UTF-8 */
#define WAIT_SLICE 0.01                /* [s] between looks at the process and the clock */
enum { OP_STEP = 1, OP_GET = 2, OP_PIPE = 3 };                 /* requests */
enum { REPLY_OK = 0, REPLY_FAILED = 1 };                               /* reply status */
enum { PUSH = 1, STEP = 2, PULL = 3 };                         /* phases of a request in the host */
/* Proxy.broken: why the last call failed */
enum { LIVE, DIED, TIMED_OUT, RUN_TIMED_OUT, PROTOCOL, FAILED_IN_HOST, INTERRUPTED, BAD_SLOT };
#define INTERRUPTED_STATUS 6           /* returned for INTERRUPTED: the call is still in flight (proxy_finish) */

typedef struct {
    uint32_t request;                  /* the master's last request (a futex word) */
    uint32_t reply;                    /* the host's last reply (a futex word) */
    uint32_t master_sleeps;            /* the master sleeps on reply: the host wakes it (else no syscall) */
    uint32_t host_sleeps;              /* the host sleeps on request: the master wakes it */
    int32_t op, read;                  /* what; the slot whose values the host writes after it (-1: none) */
    double t, h;
    int32_t status;                    /* of the reply */
    int32_t n_sets;                    /* slots set since the last request */
    int32_t sets[MAX_SETS];
    uint32_t log_used;                 /* bytes of log written for this request (the master zeroes it) */
    uint32_t log_dropped;              /* the host's earlier messages of this request that did not fit */
    char log[LOG_BYTES];               /* the messages the FMU logged in this request, in order */
} Head;

typedef struct {                       /* the master's own view of one block (never in the block) */
    Head *head;
    double *values;                    /* after the head */
    long n_values;
    const long *offsets, *counts;      /* per slot, the master's table */
    int n_slots;
    int pidfd;                         /* -1: none (then only the clock is watched) */
    double timeout;                    /* [s] per call; <= 0: none */
    double deadline;                   /* CLOCK_MONOTONIC [s] of the run's end; <= 0: none */
    int interruptible;                 /* a signal returns INTERRUPTED_STATUS (the Python path) */
    uint32_t seq;
    int after_step, cached, stepped;   /* as ProcessComponent's pipe path: the slot read with each step */
    int n_pending;
    int32_t pending[MAX_SETS];
    int broken;                        /* LIVE, or why the last call failed */
    int flight_op;                     /* the request in flight (OP_STEP / OP_GET), for proxy_finish */
    double *target;                    /* where an OP_GET's values go */
    long target_slot;
    uint32_t bad_reply;                /* a reply's sequence number that was not due (for the message) */
    int32_t bad_status;
    char *log;                         /* the master's own copy of the messages not yet read by Python */
    long log_room, log_len;            /* its size (at least LOG_BYTES), bytes used (whole checked records) */
    long log_dropped;                  /* messages dropped since Python last read (too many, or malformed) */
    int at_once;                       /* a step whose outputs are read with it returns once asked (Jacobi) */
    int in_flight;                     /* a request asked and its reply not yet taken */
    double flight_t;                   /* its time (the master's own copy: the block is the host's to scribble on) */
    int failed_op;                     /* the request the last failure was of (OP_STEP: its time failed_t) */
    double failed_t;
} Proxy;

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int futex_wait(uint32_t *word, uint32_t value, double seconds) {
    struct timespec ts;
    ts.tv_sec = (time_t)seconds;
    ts.tv_nsec = (long)((seconds - (double)ts.tv_sec) * 1e9);
    return (int)syscall(SYS_futex, word, FUTEX_WAIT, value, &ts, NULL, 0);
}

static void futex_wake(uint32_t *word) {
    syscall(SYS_futex, word, FUTEX_WAKE, 1, NULL, NULL, 0);
}

/* Sleep while *word == value (seconds at most) with *sleeps set meanwhile: the other side makes the
 * wake syscall only for a sleeper (wake_sleeper).  Both sides store, then load, sequentially
 * consistent: either the waker sees the flag or the sleeper sees the new word. */
static int sleep_on(uint32_t *word, uint32_t value, uint32_t *sleeps, double seconds) {
    int rc = 0, err = 0;
    __atomic_store_n(sleeps, 1, __ATOMIC_SEQ_CST);
    if (__atomic_load_n(word, __ATOMIC_SEQ_CST) == value) {
        rc = futex_wait(word, value, seconds);
        err = errno;
    }
    __atomic_store_n(sleeps, 0, __ATOMIC_RELAXED);
    errno = err;
    return rc;
}

static void wake_sleeper(uint32_t *word, uint32_t value, uint32_t *sleeps) {
    __atomic_store_n(word, value, __ATOMIC_SEQ_CST);
    if (__atomic_load_n(sleeps, __ATOMIC_SEQ_CST))
        futex_wake(word);
}

static int gone(int pidfd) {
    struct pollfd fd = {pidfd, POLLIN, 0};
    return pidfd >= 0 && poll(&fd, 1, 0) > 0;
}

static int broke(Proxy *p, int why) {
    p->broken = why;
    return 3;                          /* fmi2Error: the compiled loop ends its block, Python names why */
}

/* The log of the request in flight, copied out of the block (the host's messages, in order): the bytes
 * are copied first, then checked in the copy; a record that runs past what was written is dropped with
 * what follows it.  Where the copy has no room, its oldest records go. */
static void take_log(Proxy *p) {
    uint32_t used = __atomic_load_n(&p->head->log_used, __ATOMIC_ACQUIRE);
    uint32_t dropped = __atomic_load_n(&p->head->log_dropped, __ATOMIC_RELAXED);
    long at, end;
    if (!p->log || p->log_room < LOG_BYTES)
        return;
    if (dropped > LOG_BYTES)
        dropped = LOG_BYTES;
    p->log_dropped += dropped;
    if (used > LOG_BYTES)
        used = LOG_BYTES;
    if (!used)
        return;
    for (at = 0; p->log_len - at + (long)used > p->log_room;) {     /* room: drop the oldest records */
        uint32_t n;
        memcpy(&n, p->log + at, 4);
        at += 4 + (long)n;
        p->log_dropped++;
    }
    if (at) {
        memmove(p->log, p->log + at, (size_t)(p->log_len - at));
        p->log_len -= at;
    }
    memcpy(p->log + p->log_len, p->head->log, used);
    for (at = p->log_len, end = p->log_len + (long)used; at + 4 <= end;) {
        uint32_t n;
        memcpy(&n, p->log + at, 4);
        if ((long)n > end - at - 4) {
            p->log_dropped++;
            break;
        }
        at += 4 + (long)n;
    }
    p->log_len = at;                   /* whole records only */
}

static void after(Proxy *p) {          /* the request in flight was answered OK */
    if (p->flight_op == OP_STEP) {
        p->cached = p->after_step;
        p->stepped = 1;
    } else if (p->target) {
        memcpy(p->target, p->values + p->offsets[p->target_slot], sizeof(double) * (size_t)p->counts[p->target_slot]);
        p->cached = -1;
    }
    p->flight_op = 0;
    p->target = NULL;
}

static int finish(Proxy *p);

/* Wait for the reply to p->seq, if one is due: 0, or 3 with p->broken set, or INTERRUPTED_STATUS (then the
 * request is still in flight: called again). */
int proxy_finish(Proxy *p) {
    int status;
    if (!p->in_flight)
        return 0;
    status = finish(p);
    if (status != INTERRUPTED_STATUS)
        p->in_flight = 0;
    if (status && status != INTERRUPTED_STATUS) {
        p->failed_op = p->flight_op;
        p->failed_t = p->flight_t;
    }
    return status;
}

static int finish(Proxy *p) {
    double start = now(), limit = p->timeout > 0 ? start + p->timeout : 0;
    uint32_t seq = p->seq;
    int first;
    for (first = 1;; first = 0) {      /* the process is looked at from the second look on: one syscall less per step */
        uint32_t r = __atomic_load_n(&p->head->reply, __ATOMIC_ACQUIRE);
        double t;
        if (r == seq) {
            int32_t status = __atomic_load_n(&p->head->status, __ATOMIC_RELAXED);
            if (status == REPLY_OK || status == REPLY_FAILED)
                take_log(p);
            if (status == REPLY_OK) {
                after(p);
                return 0;
            }
            if (status == REPLY_FAILED)
                return broke(p, FAILED_IN_HOST);
            p->bad_reply = r;
            p->bad_status = status;
            return broke(p, PROTOCOL);
        }
        if (r != seq - 1) {
            p->bad_reply = r;
            p->bad_status = __atomic_load_n(&p->head->status, __ATOMIC_RELAXED);
            return broke(p, PROTOCOL);
        }
        if (!first && gone(p->pidfd))
            return take_log(p), broke(p, DIED);     /* what it logged in the call it died in */
        t = now();
        if (p->deadline > 0 && t >= p->deadline)
            return take_log(p), broke(p, RUN_TIMED_OUT);
        if (limit && t >= limit)
            return take_log(p), broke(p, TIMED_OUT);
        double slice = WAIT_SLICE;
        if (limit && limit - t < slice)
            slice = limit - t;
        if (p->deadline > 0 && p->deadline - t < slice)
            slice = p->deadline - t;
        if (sleep_on(&p->head->reply, r, &p->head->master_sleeps, slice) != 0 && errno == EINTR && p->interruptible) {
            p->broken = INTERRUPTED;
            return INTERRUPTED_STATUS;
        }
    }
}

/* Ask the host for one request and wait for its reply (unless `wait` is 0: proxy_finish then, before the
 * next request or anything that touches the block). */
static int request(Proxy *p, int op, int read, double t, double h, int wait) {
    Head *head = p->head;
    int status = proxy_finish(p);      /* the reply of a step asked at once, first */
    if (status)
        return status;
    if (p->broken != LIVE && p->broken != INTERRUPTED)
        return 3;
    p->broken = LIVE;
    head->op = op;
    head->read = read;
    head->t = t;
    head->h = h;
    head->n_sets = p->n_pending;
    head->log_used = 0;
    head->log_dropped = 0;
    memcpy(head->sets, p->pending, sizeof(int32_t) * (size_t)p->n_pending);
    p->n_pending = 0;
    p->flight_op = op;
    p->flight_t = t;
    p->failed_op = 0;
    p->seq += 1;
    wake_sleeper(&head->request, p->seq, &head->host_sleeps);
    if (op == OP_PIPE) {               /* the host goes back to the pipe: no reply in the block */
        p->flight_op = 0;
        return 0;
    }
    p->in_flight = 1;
    return wait ? proxy_finish(p) : 0;
}

static int slot_of(Proxy *p, const unsigned int *vrs, size_t n) {
    long slot = (long)vrs[0];          /* ProcessComponent.real_buffer: at least one element, the slot */
    return slot >= 0 && slot < p->n_slots && p->counts[slot] == (long)n ? (int)slot : -1;
}

int proxy_set_real(Proxy *p, const unsigned int *vrs, size_t n, const double *values) {
    int slot = slot_of(p, vrs, n), i, status;
    if (slot < 0)
        return broke(p, BAD_SLOT);
    if ((status = proxy_finish(p)) != 0)   /* the host may still read the values of a step asked at once */
        return status;
    if (p->broken != LIVE)
        return 3;
    memcpy(p->values + p->offsets[slot], values, sizeof(double) * n);
    for (i = 0; i < p->n_pending && p->pending[i] != slot; i++)
        ;
    if (i == p->n_pending) {
        if (p->n_pending == MAX_SETS) {
            if ((status = request(p, OP_GET, -1, 0, 0, 1)) != 0)
                return status;
        }
        p->pending[p->n_pending++] = slot;
    }
    p->cached = -1;
    p->stepped = 0;
    return 0;
}

/* With at_once (the compiled loop's Jacobi steps, where every FMU steps before any output is read) a step
 * whose outputs come with it returns once it is asked: the master asks every host before it waits for
 * any (one core: N + 1 context switches per macro step instead of 2N); the reply is waited for by the
 * read of those outputs (or whatever call comes first), which then fails for the step if it did. */
int proxy_do_step(Proxy *p, double t, double h, int no_prior_state) {
    (void)no_prior_state;
    return request(p, OP_STEP, p->after_step, t, h, !(p->at_once && p->after_step >= 0));
}

int proxy_get_real(Proxy *p, const unsigned int *vrs, size_t n, double *values) {
    int slot = slot_of(p, vrs, n), status;
    if (slot < 0)
        return broke(p, BAD_SLOT);
    if ((status = proxy_finish(p)) != 0)
        return status;
    if (p->stepped && p->after_step != slot)
        p->after_step = slot;          /* read with every later step's reply */
    p->stepped = 0;
    if (p->cached == slot && !p->n_pending) {
        memcpy(values, p->values + p->offsets[slot], sizeof(double) * n);
        p->cached = -1;
        return 0;
    }
    p->target = values;
    p->target_slot = slot;
    return request(p, OP_GET, slot, 0, 0, 1);
}

/* The inputs set so far reach the FMU (a request of their own when there are any), then the host
 * goes back to reading the pipe. */
int proxy_to_pipe(Proxy *p) {
    int status = proxy_finish(p);
    if (!status && p->n_pending)
        status = request(p, OP_GET, -1, 0, 0, 1);
    return status ? status : request(p, OP_PIPE, -1, 0, 0, 1);
}

/* ---------------------------------------------------------------------------------------------
 * The host's side.  Returns to Python (in the FMU's process) for OP_PIPE (0), after a call that
 * failed (1: failed_phase, status) or warned (2: warned_phase) before the reply is published
 * (host_publish; warned_phase: a bit 1 << phase for each phase that warned), after an FMI 3.0 step
 * that asked to terminate (3: Python ends the request), and -1 when the master is gone. */
typedef struct {
    Head *head;
    double *values;
    long n_values;
    const long *offsets, *counts;      /* per slot */
    const unsigned int *const *vrs;    /* per slot: the component's value references */
    int n_slots;
    void *instance;                    /* NULL: the Python callback makes the calls */
    set_real_fn set_real;
    do_step_fn do_step;
    get_real_fn get_real;
    unsigned char *call_byte;          /* the call in progress, for the master's messages */
    int mark_set, mark_step, mark_get;
    int *errors;                       /* the component's error count (its log) */
    int *warnings;                     /* its warning count */
    uint32_t seq;                      /* the last request handled */
    int parent;                        /* the master's pid */
    double time;                       /* the component's time: t before a step, t + h after it */
    int failed_phase, status, warned_phase, errors_before;
    int fmi3;                          /* the calls are FMI 3.0's (set_real etc. hold fmi3 functions) */
    const size_t *nvrs;                /* FMI 3.0, per slot: the number of variables (arrays) behind it */
    _Bool *event, *terminate, *early;  /* FMI 3.0: fmi3DoStep's flags (the component's own) */
    double *last;
    int refuse_step;                   /* FMI 3.0: the FMU asked to terminate: Python fails the next step */
} Host;

int shared_scratch;                    /* the error and warning counts of a component the callback calls */

static int host_call(Host *s, int phase, int slot) {
    Head *head = s->head;
    int status;
    if (phase != STEP && (slot < 0 || slot >= s->n_slots))
        return 3;
    *s->call_byte = (unsigned char)(phase == PUSH ? s->mark_set : phase == STEP ? s->mark_step : s->mark_get);
    if (s->fmi3 && phase == PUSH)
        status = ((set_float64_fn)s->set_real)(s->instance, s->vrs[slot], s->nvrs[slot],
                                               s->values + s->offsets[slot], (size_t)s->counts[slot]);
    else if (s->fmi3 && phase == STEP)
        status = ((do_step3_fn)s->do_step)(s->instance, head->t, head->h, 1, s->event, s->terminate, s->early,
                                           s->last);
    else if (s->fmi3)
        status = ((get_float64_fn)s->get_real)(s->instance, s->vrs[slot], s->nvrs[slot],
                                               s->values + s->offsets[slot], (size_t)s->counts[slot]);
    else if (phase == PUSH)
        status = s->set_real(s->instance, s->vrs[slot], (size_t)s->counts[slot], s->values + s->offsets[slot]);
    else if (phase == STEP)
        status = s->do_step(s->instance, head->t, head->h, 1);
    else
        status = s->get_real(s->instance, s->vrs[slot], (size_t)s->counts[slot], s->values + s->offsets[slot]);
    if (status == 1) {
        ++*s->warnings;
        s->warned_phase |= 1 << phase;
    }
    return status;
}

void host_publish(Host *s, int status) {
    __atomic_store_n(&s->head->status, status, __ATOMIC_RELAXED);
    wake_sleeper(&s->head->reply, s->seq, &s->head->master_sleeps);
}

int host_serve(Host *s, python_fn python) {
    Head *head = s->head;
    for (;;) {
        uint32_t r = __atomic_load_n(&head->request, __ATOMIC_ACQUIRE);
        int i, n, failed = 0, status;
        if (r == s->seq) {
            if (sleep_on(&head->request, r, &head->host_sleeps, 1.0) != 0 && errno == ETIMEDOUT
                && getppid() != s->parent)
                return -1;
            continue;
        }
        s->seq = r;
        s->warned_phase = 0;
        if (head->op == OP_PIPE) {
            host_publish(s, REPLY_OK);
            return 0;
        }
        n = head->n_sets < 0 || head->n_sets > MAX_SETS ? 0 : head->n_sets;
        if (!s->instance) {            /* the whole request in Python: one callback */
            if (head->op == OP_STEP)
                s->time = head->t;
            if (python(head->op, 0, head->t, head->h)) {
                s->failed_phase = STEP;
                return 1;
            }
            host_publish(s, REPLY_OK);
            continue;
        }
        for (i = 0; i < n && !failed; i++)
            if ((status = host_call(s, PUSH, head->sets[i])) > 1)
                failed = PUSH;
        if (!failed && head->op == OP_STEP) {
            s->time = head->t;
            s->errors_before = *s->errors;
            if (s->refuse_step) {      /* Python raises the terminate request the last step made */
                s->failed_phase = STEP;
                s->status = 0;
                return 1;
            }
            if ((status = host_call(s, STEP, 0)) > 1)
                failed = STEP;
            else if (s->fmi3 && *s->terminate)
                return 3;              /* Python ends the step (cosim.fmi.fmi3: stepped), then reads */
            else
                s->time = head->t + head->h;
        }
        if (!failed && head->read >= 0 && (status = host_call(s, PULL, head->read)) > 1)
            failed = PULL;
        if (failed) {
            s->failed_phase = failed;
            s->status = status;
            return 1;
        }
        if (s->warned_phase)
            return 2;
        host_publish(s, REPLY_OK);
    }
}

/* The layout shared.py declares (checked when it loads the library). */
long shared_layout(int what) {
    switch (what) {
    case 0: return (long)sizeof(Head);
    case 1: return (long)sizeof(Proxy);
    case 2: return (long)sizeof(Host);
    case 3: return (long)offsetof(Proxy, failed_t);
    case 4: return (long)offsetof(Host, refuse_step);
    case 5: return (long)offsetof(Head, log);
    case 6: return LOG_BYTES;
    default: return -1;
    }
}
