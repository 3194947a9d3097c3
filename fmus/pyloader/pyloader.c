/* pyloader: the Linux binary of every pythonfmu FMU this project builds (fmus/toolchain.py puts it at
 * binaries/linux64/<modelIdentifier>.so and pythonfmu's own binary, unchanged, beside it as
 * libpythonfmu-export.so).
 *
 * pythonfmu's binary leaves the Python C API undefined, so a host that is not Python cannot load it;
 * started by itself, its interpreter looks for the standard library through PATH, is finalized at exit
 * in a way that can corrupt the heap, and each call from a thread without a Python thread state
 * creates and destroys one.  When this library is loaded, it
 *   1. takes the Python that is already in the process, if any (a libpython, or an interpreter linked
 *      into the program): a running interpreter is left as it is, and no second libpython is loaded;
 *   2. otherwise loads the CPython it was built for, from $FMU_PYTHONHOME or else the prefix of the
 *      Python that built it, with global symbols (the standard library's C extensions need them), and
 *      initializes it, isolated from the environment and without signal handlers; it owns that
 *      interpreter and never finalizes it;
 *   3. loads pythonfmu's binary.
 * It does this in its constructor, under the dynamic loader's lock, so that FMUs loaded at the same
 * time by several threads cannot initialize Python twice.  A failure is kept, and fmi2Instantiate
 * reports it through the host's logger and returns NULL.  Every FMI call is forwarded; a thread that
 * calls without a Python thread state is given one that lasts until the thread exits.
 */
#include <Python.h> /* types and version macros only: every Python function is looked up at run time */

#include <dlfcn.h>
#include <glob.h>
#include <link.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "fmi2Functions.h"
#include "pyloader_config.h" /* PYLOADER_HOME, PYLOADER_SONAME, PYLOADER_MULTIARCH: the building Python */

#define SETTING "FMU_PYTHONHOME"
#define INNER "libpythonfmu-export.so"
#define VERSION_PREFIX Py_STRINGIFY(PY_MAJOR_VERSION) "." Py_STRINGIFY(PY_MINOR_VERSION) "."
#define PYTHON_NAME "CPython " Py_STRINGIFY(PY_MAJOR_VERSION) "." Py_STRINGIFY(PY_MINOR_VERSION)
#define STDLIB "python" Py_STRINGIFY(PY_MAJOR_VERSION) "." Py_STRINGIFY(PY_MINOR_VERSION)

static char problem[4096]; /* why this FMU cannot run here; empty when it can */
static int ready;

static void fail(const char *format, ...) {
    va_list ap;
    va_start(ap, format);
    vsnprintf(problem, sizeof problem, format, ap);
    va_end(ap);
}

/* --- the Python C API, looked up in the process ------------------------------------------------ */
#define PY_CALLS(X) X(Py_IsInitialized) X(Py_GetVersion) X(PyGILState_GetThisThreadState) \
    X(PyGILState_Ensure) X(PyEval_SaveThread) X(PyEval_RestoreThread) X(PyThreadState_Clear) \
    X(PyThreadState_DeleteCurrent)
#define PY_STARTUP(X) X(PyPreConfig_InitIsolatedConfig) X(Py_PreInitialize) X(PyConfig_InitIsolatedConfig) \
    X(PyConfig_SetBytesString) X(Py_InitializeFromConfig) X(PyConfig_Clear) X(PyStatus_Exception)
#define DECLARE(name) static __typeof__(name) *py_##name;
PY_CALLS(DECLARE)
PY_STARTUP(DECLARE)
static int (*py_finalizing)(void); /* Py_IsFinalizing (3.13) or _Py_IsFinalizing */

static int look_up(void *where, const char *python) {
#define LOOK_UP(name) if (!(py_##name = (__typeof__(name) *)dlsym(where, #name))) missing = #name;
    const char *missing = NULL;
    PY_CALLS(LOOK_UP)
    if (missing) {
        fail("the Python in %s has no %s: it is not a usable CPython 3", python, missing);
        return 0;
    }
    if (!(py_finalizing = (int (*)(void))dlsym(where, "Py_IsFinalizing")))
        py_finalizing = (int (*)(void))dlsym(where, "_Py_IsFinalizing");
    return 1;
}

static int same_version(const char *python) {
    const char *version = py_Py_GetVersion();
    if (strncmp(version, VERSION_PREFIX, strlen(VERSION_PREFIX)) == 0) return 1;
    fail("the Python in %s is version %.20s; these FMUs were built for " PYTHON_NAME, python, version);
    return 0;
}

/* --- 1. a Python already in the process -------------------------------------------------------- */
struct loaded { char names[128][512]; int n; };

static int list_object(struct dl_phdr_info *info, size_t size, void *data) {
    struct loaded *l = data;
    (void)size;
    if (info->dlpi_name && info->dlpi_name[0] && l->n < 128)
        snprintf(l->names[l->n++], sizeof l->names[0], "%s", info->dlpi_name);
    return 0;
}

/* Whether the process has the Python C API: in the program or a global library (*python is then
 * RTLD_DEFAULT), or in a library loaded with local symbols, which is promoted to global ones. */
static int python_in_process(void **python, char *where, size_t size) {
    void *symbol = dlsym(RTLD_DEFAULT, "Py_IsInitialized");
    Dl_info info;
    if (symbol) {
        snprintf(where, size, "%s", dladdr(symbol, &info) && info.dli_fname && info.dli_fname[0]
                 ? info.dli_fname : "the program");
        *python = RTLD_DEFAULT;
        return 1;
    }
    static struct loaded l; /* e.g. a libpython loaded by a plugin of the host */
    l.n = 0;
    dl_iterate_phdr(list_object, &l);
    for (int i = 0; i < l.n; i++) {
        void *h = dlopen(l.names[i], RTLD_NOW | RTLD_NOLOAD);
        symbol = h ? dlsym(h, "Py_IsInitialized") : NULL;
        if (symbol && dladdr(symbol, &info) && info.dli_fname) {
            snprintf(where, size, "%s", info.dli_fname);
            *python = dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL);
            dlclose(h);
            return *python != NULL;
        }
        if (h) dlclose(h);
    }
    return 0;
}

/* --- 2. the CPython these FMUs were built for -------------------------------------------------- */
static int exists(const char *path) {
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

static void *load_python(const char *home, const char *origin, char *where, size_t size) {
    char tried[3][1200], looked[3700], others[1200] = "";
    const char *folders[3] = {"lib", "lib/" PYLOADER_MULTIARCH, "lib64"};
    int found = -1;
    for (int i = 0; i < 3; i++) {
        snprintf(tried[i], sizeof tried[i], "%s/%s/%s", home, folders[i], PYLOADER_SONAME);
        if (found < 0 && exists(tried[i])) found = i;
    }
    if (found < 0) {
        snprintf(looked, sizeof looked, "%s, %s, %s", tried[0], tried[1], tried[2]);
        glob_t g;
        char pattern[1200];
        snprintf(pattern, sizeof pattern, "%s/lib*/libpython3*.so*", home);
        if (glob(pattern, 0, NULL, &g) == 0) {
            snprintf(others, sizeof others, "; it has %s, which is not " PYTHON_NAME, g.gl_pathv[0]);
            globfree(&g);
        }
        fail("no usable Python: %s is %s, and there is no %s there (looked for %s)%s; set " SETTING " to the "
             "prefix of a " PYTHON_NAME " with a shared libpython (python" Py_STRINGIFY(PY_MAJOR_VERSION) "."
             Py_STRINGIFY(PY_MINOR_VERSION) " -c 'import sys; print(sys.base_prefix)')",
             origin, home, PYLOADER_SONAME, looked, others);
        return NULL;
    }
    char stdlib[2][1200]; /* Python's own landmark, under lib or (platlibdir) lib64 */
    snprintf(stdlib[0], sizeof stdlib[0], "%s/lib/" STDLIB "/os.py", home);
    snprintf(stdlib[1], sizeof stdlib[1], "%s/lib64/" STDLIB "/os.py", home);
    if (!exists(stdlib[0]) && !exists(stdlib[1])) {
        fail("no usable Python: %s is %s, which has %s but no standard library (looked for %s and %s); set "
             SETTING " to the prefix of a complete " PYTHON_NAME, origin, home, tried[found], stdlib[0], stdlib[1]);
        return NULL;
    }
    snprintf(where, size, "%s", tried[found]);
    void *local = dlopen(tried[found], RTLD_NOW | RTLD_LOCAL);
    if (!local) {
        fail("cannot load %s (%s is %s): %s", tried[found], origin, home, dlerror());
        return NULL;
    }
    if (!look_up(local, where) || !same_version(where)) {
        dlclose(local);
        return NULL;
    }
    /* global symbols for pythonfmu's binary and the C extensions; never unloaded */
    void *global = dlopen(tried[found], RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL | RTLD_NODELETE);
    dlclose(local);
    return global;
}

static int check(PyStatus status, const char *where) {
    if (!py_PyStatus_Exception(status)) return 1;
    fail("starting the Python in %s failed: %s%s%s", where, status.func ? status.func : "",
         status.func ? ": " : "", status.err_msg ? status.err_msg : "exit requested");
    return 0;
}

/* Initialize the interpreter on this thread (the one that loads the FMU), which keeps its thread state. */
static int start_python(void *python, const char *home, const char *where) {
#define LOOK_UP_STARTUP(name) if (!(py_##name = (__typeof__(name) *)dlsym(python, #name))) { \
        fail("the Python in %s has no %s", where, #name); return 0; }
    PY_STARTUP(LOOK_UP_STARTUP)
    if (!same_version(where)) return 0;
    PyPreConfig pre;
    py_PyPreConfig_InitIsolatedConfig(&pre);
    pre.utf8_mode = 1; /* paths and names are UTF-8, whatever the host's locale (which is left as it is) */
    if (!check(py_Py_PreInitialize(&pre), where)) return 0;
    PyConfig config;
    py_PyConfig_InitIsolatedConfig(&config);
    int ok = (!home || check(py_PyConfig_SetBytesString(&config, &config.home, home), where))
             && check(py_Py_InitializeFromConfig(&config), where);
    py_PyConfig_Clear(&config);
    if (ok) py_PyEval_SaveThread(); /* release the GIL; this thread keeps its thread state */
    return ok;
}

static int find_python(void) {
    char where[1200];
    void *python = NULL;
    const char *home = NULL;
    if (!python_in_process(&python, where, sizeof where)) {
        const char *setting = getenv(SETTING);
        int set = setting && setting[0];
        home = set ? setting : PYLOADER_HOME;
        python = load_python(home, set ? SETTING : "the prefix of the Python that built these FMUs", where,
                             sizeof where);
        if (!python) return 0;
    } else if (!look_up(python, where)) {
        return 0;
    }
    return py_Py_IsInitialized() || start_python(python, home, where);
}

/* --- thread states ------------------------------------------------------------------------------ */
static pthread_key_t thread_key;
static int have_key;
static __thread int attached;

/* At thread exit.  Not PyGILState_Release: Python's own thread-local slot may be cleared already. */
static void release_thread_state(void *state) {
    if (!py_Py_IsInitialized() || (py_finalizing && py_finalizing())) return;
    py_PyEval_RestoreThread(state);
    py_PyThreadState_Clear(state);
    py_PyThreadState_DeleteCurrent();
}

/* Give this thread a Python thread state that outlives the call, unless it has one: pythonfmu's
 * PyGILState_Ensure then only takes the GIL instead of creating and destroying a thread state. */
static void attach(void) {
    attached = 1;
    if (py_PyGILState_GetThisThreadState()) return;
    py_PyGILState_Ensure();
    PyThreadState *state = py_PyEval_SaveThread();
    if (have_key) pthread_setspecific(thread_key, state);
}

#define ATTACH() do { if (!attached) attach(); } while (0)

/* --- 3. pythonfmu's binary, and the forwarded FMI functions ------------------------------------- */
#define FMI_CALLS(X) X(fmi2Instantiate) X(fmi2FreeInstance) X(fmi2SetDebugLogging) X(fmi2SetupExperiment) \
    X(fmi2EnterInitializationMode) X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) \
    X(fmi2GetReal) X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString) X(fmi2SetReal) X(fmi2SetInteger) \
    X(fmi2SetBoolean) X(fmi2SetString) X(fmi2GetFMUstate) X(fmi2SetFMUstate) X(fmi2FreeFMUstate) \
    X(fmi2SerializedFMUstateSize) X(fmi2SerializeFMUstate) X(fmi2DeSerializeFMUstate) \
    X(fmi2GetDirectionalDerivative) X(fmi2SetRealInputDerivatives) X(fmi2GetRealOutputDerivatives) \
    X(fmi2DoStep) X(fmi2CancelStep) X(fmi2GetStatus) X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) \
    X(fmi2GetBooleanStatus) X(fmi2GetStringStatus)
#define DECLARE_INNER(name) static name##TYPE *inner_##name;
FMI_CALLS(DECLARE_INNER)
static void (*drop_holder)(void); /* pythonfmu's finalizePythonInterpreter */
static pthread_mutex_t instantiating = PTHREAD_MUTEX_INITIALIZER;

static int load_inner(void) {
    Dl_info self;
    char path[4096];
    if (!dladdr((void *)load_inner, &self) || !self.dli_fname) {
        fail("cannot find where this FMU's binary was loaded from");
        return 0;
    }
    const char *slash = strrchr(self.dli_fname, '/');
    snprintf(path, sizeof path, "%.*s" INNER, slash ? (int)(slash - self.dli_fname + 1) : 0, self.dli_fname);
    void *inner = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!inner) {
        fail("cannot load pythonfmu's binary %s: %s", path, dlerror());
        return 0;
    }
#define LOOK_UP_INNER(name) if (!(inner_##name = (name##TYPE *)dlsym(inner, #name))) { \
        fail("%s has no %s", path, #name); return 0; }
    FMI_CALLS(LOOK_UP_INNER)
    drop_holder = (void (*)(void))dlsym(inner, "finalizePythonInterpreter");
    return 1;
}

__attribute__((constructor)) static void pyloader_load(void) {
    have_key = pthread_key_create(&thread_key, release_thread_state) == 0;
    ready = find_python() && load_inner();
}

__attribute__((destructor)) static void pyloader_unload(void) {
    if (have_key) pthread_key_delete(thread_key); /* pythonfmu's binary and Python stay loaded */
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    if (!ready) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError", "%s", problem);
        else
            fprintf(stderr, "%s: %s\n", name ? name : "fmi2Instantiate", problem);
        return NULL;
    }
    ATTACH();
    pthread_mutex_lock(&instantiating);
    fmi2Component c = inner_fmi2Instantiate(name, type, guid, resources, functions, visible, logging);
    /* pythonfmu's interpreter holder found Python running, so it holds nothing; destroyed now, it is
     * not destroyed twice at exit (static destructor, then its unload hook), which corrupted the heap */
    if (drop_holder) drop_holder();
    pthread_mutex_unlock(&instantiating);
    return c;
}

void fmi2FreeInstance(fmi2Component c) {
    if (!c || !ready) return;
    ATTACH();
    inner_fmi2FreeInstance(c);
}

#define FORWARD(name, params, args) \
    fmi2Status name params { \
        if (!c || !ready) return fmi2Error; \
        ATTACH(); \
        return inner_##name args; \
    }
FORWARD(fmi2SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]), (c, on, n, cats))
FORWARD(fmi2SetupExperiment, (fmi2Component c, fmi2Boolean has_tol, fmi2Real tol, fmi2Real start,
                              fmi2Boolean has_stop, fmi2Real stop), (c, has_tol, tol, start, has_stop, stop))
FORWARD(fmi2EnterInitializationMode, (fmi2Component c), (c))
FORWARD(fmi2ExitInitializationMode, (fmi2Component c), (c))
FORWARD(fmi2Terminate, (fmi2Component c), (c))
FORWARD(fmi2Reset, (fmi2Component c), (c))
FORWARD(fmi2GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]), (c, vr, n, v))
FORWARD(fmi2GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]), (c, vr, n, v))
FORWARD(fmi2GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]), (c, vr, n, v))
FORWARD(fmi2GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]), (c, vr, n, v))
FORWARD(fmi2SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]), (c, vr, n, v))
FORWARD(fmi2SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]),
        (c, vr, n, v))
FORWARD(fmi2SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]),
        (c, vr, n, v))
FORWARD(fmi2SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]),
        (c, vr, n, v))
FORWARD(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
FORWARD(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s), (c, s))
FORWARD(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *s), (c, s))
FORWARD(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *size), (c, s, size))
FORWARD(fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size), (c, s, b, size))
FORWARD(fmi2DeSerializeFMUstate, (fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s),
        (c, b, size, s))
FORWARD(fmi2GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                       const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]),
        (c, u, nu, z, nz, dv, dz))
FORWARD(fmi2SetRealInputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Integer order[], const fmi2Real v[]), (c, vr, n, order, v))
FORWARD(fmi2GetRealOutputDerivatives, (fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], fmi2Real v[]), (c, vr, n, order, v))
FORWARD(fmi2DoStep, (fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior), (c, t, h, no_prior))
FORWARD(fmi2CancelStep, (fmi2Component c), (c))
FORWARD(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Status *v), (c, s, v))
FORWARD(fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Real *v), (c, s, v))
FORWARD(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Integer *v), (c, s, v))
FORWARD(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v), (c, s, v))
FORWARD(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind s, fmi2String *v), (c, s, v))
