/* fastcalls: fmi2GetReal, fmi2SetReal and fmi2DoStep of our FMI 2.0 FMUs without pythonfmu's per-call
 * path.
 *
 * pythonfmu's binary serves each of these calls by building a Python list of the value references (and
 * one of the values), or the arguments of do_step, calling the slave's get_real, set_real or do_step by
 * name, and then emptying the slave's log queue into the host's logger.  Our slaves
 * (fmus/shared/fmi_support.py, ArmSlave) make a plan for each list of value references; this file asks a
 * slave for that plan once per list (_fast_calls) and then calls it directly:
 *   get: ((reader, indices), ...): the values are reader()[i] for i in indices, part after part, each
 *        converted as pythonfmu converts them (PyFloat_AsDouble);
 *   set: (writer,): writer(values), with the values as a new list of floats, as pythonfmu passes them;
 *   step: (do_step, replay): do_step(t, h) with two floats, as pythonfmu calls it, true for fmi2OK.
 * A slave makes itself known while it is made: around pythonfmu's instantiate and reset (which makes a
 * new slave), sys.<REGISTRY>[the thread's ident] is a list that ArmSlave.__init__ appends itself to.  Any other slave, a
 * list of value references the slave declines (None), a Python API this file cannot find, or a call
 * that raises, logs anything or (a step) returns false, goes pythonfmu's way, which reports the error or
 * forwards the messages as it always does: a get or set is made again by pythonfmu's binary (the first
 * attempt's messages are taken back from the queue first; a get or set made twice leaves what it leaves
 * once); a step, which cannot be made twice, is replayed: replay(outcome) has the slave's next do_step
 * return that result or raise that exception once, and pythonfmu's binary then makes the call.
 * Every function here takes the GIL first: the list of known slaves is only touched under it.
 */
#include <Python.h> /* types and macros only: every Python function is looked up at run time */

#include <dlfcn.h>
#include <stdlib.h>
#include <string.h>

#include "fastcalls.h"

#define REGISTRY "_pyloader_fast_calls" /* fmus/shared/fmi_support.py FAST_CALLS */
#define PLANS 8                         /* plans kept per slave and kind; masters use one or two per step */

#define FAST_API(X) X(PyGILState_Ensure) X(PyGILState_Release) X(PySys_GetObject) X(PySys_SetObject) X(PyThread_get_thread_ident) \
    X(PyDict_New) X(PyDict_SetItem) X(PyDict_GetItemWithError) X(PyDict_DelItem) \
    X(PyList_New) X(PyList_Size) X(PyList_SetSlice) X(PyFloat_FromDouble) X(PyFloat_AsDouble) \
    X(PyObject_GetAttrString) X(PyObject_CallNoArgs) X(PyObject_CallOneArg) X(PyObject_CallFunction) \
    X(PyLong_FromUnsignedLong) X(PyLong_AsSsize_t) X(PyTuple_New) X(PyErr_Occurred) X(PyErr_Clear) X(Py_DecRef) \
    X(PyObject_Vectorcall) X(PyObject_IsTrue) X(PyErr_Fetch) X(PyErr_NormalizeException) X(PyException_SetTraceback)
#define DECLARE(name) static __typeof__(name) *py_##name;
FAST_API(DECLARE)
static int api = -1; /* 1 when every function above was found, 0 when one is missing, -1 before looking */

static int have_api(void) {
#define LOOK_UP(name) if (!(py_##name = (__typeof__(name) *)dlsym(RTLD_DEFAULT, #name))) ok = 0;
    if (api < 0) {
        int ok = 1;
        FAST_API(LOOK_UP)
        api = ok;
    }
    return api;
}

struct part { PyObject *reader; Py_ssize_t *indices; Py_ssize_t n; };
struct plan {
    size_t n;                 /* the value references of the call */
    fmi2ValueReference *vrs;
    int usable;               /* 0: pythonfmu's path serves this list */
    PyObject *writer;         /* set */
    struct part *parts;       /* get */
    Py_ssize_t n_parts;
};
struct slave {
    fmi2Component component;
    PyObject *calls, *queue;  /* the slave's _fast_calls and log_queue */
    int stepping;             /* -1 before asking, 1 with the step's plan below, 0 without */
    PyObject *step, *replay;
    struct plan plans[2][PLANS];
    int next[2];
    struct slave *older;
};
enum kind { GET, SET };
static struct slave *slaves;

static void drop_plan(struct plan *p) {
    for (Py_ssize_t i = 0; i < p->n_parts; i++) {
        py_Py_DecRef(p->parts[i].reader);
        free(p->parts[i].indices);
    }
    if (p->writer) py_Py_DecRef(p->writer);
    free(p->parts);
    free(p->vrs);
    memset(p, 0, sizeof *p);
}

static void drop_slave(struct slave *s) {
    for (int k = 0; k < 2; k++)
        for (int i = 0; i < PLANS; i++) drop_plan(&s->plans[k][i]);
    py_Py_DecRef(s->calls);
    py_Py_DecRef(s->queue);
    if (s->step) py_Py_DecRef(s->step);
    if (s->replay) py_Py_DecRef(s->replay);
    free(s);
}

/* sys.<REGISTRY>[this thread's ident]: the list the slaves made on this thread now go to (one registry
 * for every FMU binary in the process, one list per thread, so that binaries instantiating at the same time
 * on several threads each take their own slave).  A new reference, or NULL. */
static PyObject *thread_key(void) { return py_PyLong_FromUnsignedLong(py_PyThread_get_thread_ident()); }

void fastcalls_open(void) {
    if (!have_api()) return;
    PyGILState_STATE g = py_PyGILState_Ensure();
    PyObject *registry = py_PySys_GetObject(REGISTRY), *made = NULL; /* borrowed */
    if (!registry || !PyDict_Check(registry)) {
        registry = made = py_PyDict_New();
        if (made && py_PySys_SetObject(REGISTRY, made) < 0) registry = NULL;
    }
    PyObject *key = thread_key(), *list = py_PyList_New(0);
    if (registry && key && list) py_PyDict_SetItem(registry, key, list);
    if (made) py_Py_DecRef(made);
    if (key) py_Py_DecRef(key);
    if (list) py_Py_DecRef(list);
    if (py_PyErr_Occurred()) py_PyErr_Clear();
    py_PyGILState_Release(g);
}

void fastcalls_take(fmi2Component c) {
    if (!have_api()) return;
    PyGILState_STATE g = py_PyGILState_Ensure();
    PyObject *registry = py_PySys_GetObject(REGISTRY), *key = thread_key(); /* borrowed, new */
    PyObject *list = registry && key && PyDict_Check(registry) ? py_PyDict_GetItemWithError(registry, key) : NULL;
    if (c && list && PyList_Check(list) && PyList_GET_SIZE(list) == 1) {
        PyObject *object = PyList_GET_ITEM(list, 0);
        PyObject *calls = py_PyObject_GetAttrString(object, "_fast_calls");
        PyObject *queue = py_PyObject_GetAttrString(object, "log_queue");
        struct slave *s = calls && queue && PyList_Check(queue) ? calloc(1, sizeof *s) : NULL;
        if (s) {
            s->component = c, s->calls = calls, s->queue = queue, s->older = slaves, s->stepping = -1;
            slaves = s;
        } else {
            if (calls) py_Py_DecRef(calls);
            if (queue) py_Py_DecRef(queue);
        }
    }
    if (py_PyErr_Occurred()) py_PyErr_Clear();
    if (list) py_PyDict_DelItem(registry, key);
    if (key) py_Py_DecRef(key);
    if (py_PyErr_Occurred()) py_PyErr_Clear();
    py_PyGILState_Release(g);
}

void fastcalls_forget(fmi2Component c) {
    if (!have_api() || !slaves) return;
    PyGILState_STATE g = py_PyGILState_Ensure();
    for (struct slave **s = &slaves; *s; s = &(*s)->older)
        if ((*s)->component == c) {
            struct slave *gone = *s;
            *s = gone->older;
            drop_slave(gone);
            break;
        }
    py_PyGILState_Release(g);
}

static struct slave *find(fmi2Component c) {
    for (struct slave *s = slaves; s; s = s->older)
        if (s->component == c) return s;
    return NULL;
}

/* The slave's plan of one list, as described at the top; 0 (an unusable plan) on anything unexpected. */
static int make_plan(struct slave *s, enum kind kind, struct plan *p) {
    PyObject *vrs = py_PyTuple_New((Py_ssize_t)p->n), *plan = NULL;
    int ok = vrs != NULL;
    for (size_t i = 0; ok && i < p->n; i++) {
        PyObject *vr = py_PyLong_FromUnsignedLong(p->vrs[i]);
        if (vr) PyTuple_SET_ITEM(vrs, i, vr);
        else ok = 0;
    }
    if (ok) plan = py_PyObject_CallFunction(s->calls, "(sO)", kind == GET ? "get" : "set", vrs);
    ok = plan && PyTuple_Check(plan);
    if (ok && kind == SET) {
        ok = PyTuple_GET_SIZE(plan) == 1;
        if (ok) {
            p->writer = PyTuple_GET_ITEM(plan, 0);
            Py_INCREF(p->writer);
        }
    } else if (ok) {
        Py_ssize_t n = PyTuple_GET_SIZE(plan), total = 0;
        p->parts = calloc((size_t)n + 1, sizeof *p->parts);
        ok = p->parts != NULL;
        for (Py_ssize_t i = 0; ok && i < n; i++) {
            PyObject *part = PyTuple_GET_ITEM(plan, i), *indices;
            ok = PyTuple_Check(part) && PyTuple_GET_SIZE(part) == 2
                 && PyTuple_Check(indices = PyTuple_GET_ITEM(part, 1));
            if (!ok) break;
            struct part *q = &p->parts[p->n_parts++];
            q->reader = PyTuple_GET_ITEM(part, 0);
            Py_INCREF(q->reader);
            q->n = PyTuple_GET_SIZE(indices);
            q->indices = malloc(sizeof *q->indices * (size_t)(q->n + 1));
            ok = q->indices != NULL;
            for (Py_ssize_t j = 0; ok && j < q->n; j++)
                ok = (q->indices[j] = py_PyLong_AsSsize_t(PyTuple_GET_ITEM(indices, j))) >= 0;
            total += q->n;
        }
        ok = ok && total == (Py_ssize_t)p->n;
    }
    if (vrs) py_Py_DecRef(vrs);
    if (plan) py_Py_DecRef(plan);
    if (py_PyErr_Occurred()) py_PyErr_Clear();
    return ok;
}

static struct plan *plan_of(struct slave *s, enum kind kind, const fmi2ValueReference vr[], size_t nvr) {
    struct plan *plans = s->plans[kind];
    for (int i = 0; i < PLANS; i++)
        if (plans[i].vrs && plans[i].n == nvr && memcmp(plans[i].vrs, vr, nvr * sizeof *vr) == 0)
            return &plans[i];
    struct plan *p = &plans[s->next[kind]];
    s->next[kind] = (s->next[kind] + 1) % PLANS;
    drop_plan(p);
    p->vrs = malloc(nvr * sizeof *vr + 1);
    if (!p->vrs) return NULL;
    memcpy(p->vrs, vr, nvr * sizeof *vr);
    p->n = nvr;
    p->usable = make_plan(s, kind, p);
    if (!p->usable) {   /* keep the list, known unusable; nothing else */
        fmi2ValueReference *vrs = p->vrs;
        p->vrs = NULL;
        drop_plan(p);
        p->vrs = vrs, p->n = nvr;
    }
    return p;
}

static int get(const struct plan *p, fmi2Real value[]) {
    size_t k = 0;
    for (Py_ssize_t i = 0; i < p->n_parts; i++) {
        const struct part *q = &p->parts[i];
        PyObject *values = py_PyObject_CallNoArgs(q->reader);
        if (!values) return 0;
        int ok = PyList_Check(values) || PyTuple_Check(values);
        Py_ssize_t size = ok ? Py_SIZE(values) : 0;
        PyObject **items = ok ? (PyList_Check(values) ? ((PyListObject *)values)->ob_item
                                                      : ((PyTupleObject *)values)->ob_item) : NULL;
        for (Py_ssize_t j = 0; ok && j < q->n; j++) {
            ok = q->indices[j] < size;
            if (ok) {
                double v = py_PyFloat_AsDouble(items[q->indices[j]]);
                ok = !(v == -1.0 && py_PyErr_Occurred());
                value[k++] = v;
            }
        }
        py_Py_DecRef(values);
        if (!ok) return 0;
    }
    return 1;
}

static int set(const struct plan *p, const fmi2Real value[]) {
    PyObject *values = py_PyList_New((Py_ssize_t)p->n);
    if (!values) return 0;
    for (size_t i = 0; i < p->n; i++) {
        PyObject *v = py_PyFloat_FromDouble(value[i]);
        if (!v) {
            py_Py_DecRef(values);
            return 0;
        }
        PyList_SET_ITEM(values, i, v);
    }
    PyObject *result = py_PyObject_CallOneArg(p->writer, values);
    py_Py_DecRef(values);
    if (!result) return 0;
    py_Py_DecRef(result);
    return 1;
}

static int call(fmi2Component c, enum kind kind, const fmi2ValueReference vr[], size_t nvr, fmi2Real *value) {
    if (api != 1 || !slaves || (nvr && (!vr || !value))) return 0;
    PyGILState_STATE g = py_PyGILState_Ensure();
    struct slave *s = find(c);
    struct plan *p = s ? plan_of(s, kind, vr, nvr) : NULL;
    int done = 0;
    if (p && p->usable) {
        Py_ssize_t logged = py_PyList_Size(s->queue);
        done = kind == GET ? get(p, value) : set(p, value);
        if (!done || py_PyList_Size(s->queue) != logged) {   /* pythonfmu makes the call again, and reports */
            done = 0;
            if (py_PyErr_Occurred()) py_PyErr_Clear();
            if (py_PyList_SetSlice(s->queue, logged, PY_SSIZE_T_MAX, NULL) < 0) py_PyErr_Clear();
        }
    }
    py_PyGILState_Release(g);
    return done;
}

int fastcalls_get_real(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return call(c, GET, vr, nvr, value);
}

int fastcalls_set_real(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return call(c, SET, vr, nvr, (fmi2Real *)value);
}

/* The step's plan: (do_step, replay), asked for once. */
static int step_plan(struct slave *s) {
    if (s->stepping < 0) {
        PyObject *vrs = py_PyTuple_New(0);
        PyObject *plan = vrs ? py_PyObject_CallFunction(s->calls, "(sO)", "step", vrs) : NULL;
        s->stepping = plan && PyTuple_Check(plan) && PyTuple_GET_SIZE(plan) == 2;
        if (s->stepping) {
            s->step = PyTuple_GET_ITEM(plan, 0), s->replay = PyTuple_GET_ITEM(plan, 1);
            Py_INCREF(s->step);
            Py_INCREF(s->replay);
        }
        if (vrs) py_Py_DecRef(vrs);
        if (plan) py_Py_DecRef(plan);
        if (py_PyErr_Occurred()) py_PyErr_Clear();
    }
    return s->stepping;
}

int fastcalls_do_step(fmi2Component c, fmi2Real t, fmi2Real h) {
    if (api != 1 || !slaves) return 0;
    PyGILState_STATE g = py_PyGILState_Ensure();
    struct slave *s = find(c);
    int done = 0;
    if (s && step_plan(s)) {
        Py_ssize_t logged = py_PyList_Size(s->queue);
        PyObject *args[2] = {py_PyFloat_FromDouble(t), py_PyFloat_FromDouble(h)}, *outcome = NULL;
        if (args[0] && args[1]) {
            outcome = py_PyObject_Vectorcall(s->step, args, 2, NULL);
            done = outcome && py_PyObject_IsTrue(outcome) == 1 && py_PyList_Size(s->queue) == logged;
        }
        for (int i = 0; i < 2; i++)
            if (args[i]) py_Py_DecRef(args[i]);
        if (!done) {   /* hand the outcome to pythonfmu: its next call of do_step returns or raises it */
            PyObject *type = NULL, *traceback = NULL;
            if (!outcome) {
                py_PyErr_Fetch(&type, &outcome, &traceback);
                py_PyErr_NormalizeException(&type, &outcome, &traceback);
                if (outcome && traceback) py_PyException_SetTraceback(outcome, traceback);
            }
            if (py_PyErr_Occurred()) py_PyErr_Clear();
            PyObject *replayed = outcome ? py_PyObject_CallOneArg(s->replay, outcome) : NULL;
            done = replayed ? 0 : -1;   /* -1: made, and its outcome lost (not seen) */
            if (replayed) py_Py_DecRef(replayed);
            if (type) py_Py_DecRef(type);
            if (traceback) py_Py_DecRef(traceback);
            if (py_PyErr_Occurred()) py_PyErr_Clear();
        }
        if (outcome) py_Py_DecRef(outcome);
    }
    py_PyGILState_Release(g);
    return done;
}
