/* pyloader: the shared part of the Linux binary of every pythonfmu (FMI 2.0) and pythonfmu3 (FMI 3.0)
 * FMU this project builds.  fmus/toolchain.py compiles it with the FMI layer of the FMU's version
 * (fmi2.c or fmi3.c, which forward the FMI calls), puts the result at binaries/<platform>/
 * <modelIdentifier>.so and pythonfmu's own binary, unchanged, beside it as libpythonfmu-export.so.
 *
 * pythonfmu's binary leaves the Python C API undefined, so a host that is not Python cannot load it;
 * started by itself, its interpreter looks for the standard library through PATH, is finalized at exit
 * in a way that can corrupt the heap, and each call from a thread without a Python thread state
 * creates and destroys one.  When this library is loaded, it
 *   1. takes the Python that is already in the process, if any (a libpython, or an interpreter linked
 *      into the program): a running interpreter is left as it is, and no second libpython is loaded;
 *      it must be the minor version these FMUs were built for, else the FMU refuses to instantiate;
 *   2. otherwise loads the CPython it was built for, from $FMU_PYTHONHOME, else from the FMU's own
 *      runtime (resources/python, a self-contained build: fmus/pyloader/runtime.py), else from the
 *      prefix of the Python that built it, with global symbols (the standard library's C extensions
 *      need them), and initializes it, isolated from the environment and without signal handlers (the
 *      FMU's runtime: with only that runtime's standard library zip and extension modules on sys.path,
 *      no site, no bytecode written); it owns that interpreter and never finalizes it.  An FMU with a
 *      runtime that finds the interpreter another FMU's runtime started (one libpython per process)
 *      adds its own zip and extension modules to the end of sys.path at its first instantiation, so
 *      that it finds what its code needs even where the first FMU's runtime lacks it;
 *   3. loads pythonfmu's binary and has the FMI layer look up its functions.
 * It does this in its constructor, under the dynamic loader's lock, so that FMUs loaded at the same
 * time by several threads cannot initialize Python twice.  A failure is kept, and the layer's
 * instantiate functions report it through the host's logger and return NULL.  A thread that calls
 * without a Python thread state is given one that lasts until the thread exits (pyloader_attach).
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

#include "pyloader.h"
#include "pyloader_config.h" /* PYLOADER_HOME, PYLOADER_SONAME, PYLOADER_MULTIARCH: the building Python */

#define SETTING "FMU_PYTHONHOME"
#define INNER "libpythonfmu-export.so"
#define VERSION_PREFIX Py_STRINGIFY(PY_MAJOR_VERSION) "." Py_STRINGIFY(PY_MINOR_VERSION) "."
#define PYTHON_NAME "CPython " Py_STRINGIFY(PY_MAJOR_VERSION) "." Py_STRINGIFY(PY_MINOR_VERSION)
#define STDLIB "python" Py_STRINGIFY(PY_MAJOR_VERSION) "." Py_STRINGIFY(PY_MINOR_VERSION)
#define STDLIB_ZIP "python" Py_STRINGIFY(PY_MAJOR_VERSION) Py_STRINGIFY(PY_MINOR_VERSION) ".zip"
/* An FMU's own runtime, relative to its binary (binaries/<platform>/): what fmus/pyloader/runtime.py writes */
#define RUNTIME "../../resources/python"
#define RUNTIME_SUFFIX "/resources/python"  /* the end of sys.prefix in an interpreter a runtime started */
#define DYNLOAD "lib/" STDLIB "/lib-dynload"
#define DEPENDENCIES "lib/deps" /* the shared libraries the extension modules need besides glibc's */

char pyloader_problem[4096];
int pyloader_ready;

static void fail(const char *format, ...) {
    va_list ap;
    va_start(ap, format);
    vsnprintf(pyloader_problem, sizeof pyloader_problem, format, ap);
    va_end(ap);
}

/* --- the Python C API, looked up in the process ------------------------------------------------ */
#define PY_CALLS(X) X(Py_IsInitialized) X(Py_GetVersion) X(PyGILState_GetThisThreadState) \
    X(PyGILState_Ensure) X(PyEval_SaveThread) X(PyEval_RestoreThread) X(PyThreadState_Clear) \
    X(PyThreadState_DeleteCurrent) X(PyGILState_Release) X(PySys_GetObject) X(PyUnicode_AsUTF8) \
    X(PyUnicode_DecodeFSDefault) X(PySequence_Contains) X(PyList_Append) X(Py_DecRef) X(PyErr_Clear)
#define PY_STARTUP(X) X(PyPreConfig_InitIsolatedConfig) X(Py_PreInitialize) X(PyConfig_InitIsolatedConfig) \
    X(PyConfig_SetBytesString) X(Py_InitializeFromConfig) X(PyConfig_Clear) X(PyStatus_Exception) \
    X(PyWideStringList_Append) X(Py_DecodeLocale) X(PyMem_RawFree)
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

/* The host's own interpreter serves only at the minor version these FMUs were built for: the bundled
 * bytecode (.pyc) and pythonfmu's binary (compiled against that version's headers, whose macros and
 * struct layouts change between minor versions) are not compatible with another one, and a second
 * libpython cannot be loaded beside a running one. */
static int host_version(const char *python) {
    const char *version = py_Py_GetVersion();
    if (strncmp(version, VERSION_PREFIX, strlen(VERSION_PREFIX)) == 0) return 1;
    int length = (int)strcspn(version, " ");
    fail("the host process already runs Python %.*s (%s); this FMU's compiled code and pythonfmu's binary are "
         "for " PYTHON_NAME " only: run it in a host on " PYTHON_NAME ", or in a host without Python",
         length < 20 ? length : 20, version, python);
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
    char stdlib[3][1200]; /* Python's own landmarks, under lib or (platlibdir) lib64, or its zip */
    snprintf(stdlib[0], sizeof stdlib[0], "%s/lib/" STDLIB "/os.py", home);
    snprintf(stdlib[1], sizeof stdlib[1], "%s/lib64/" STDLIB "/os.py", home);
    snprintf(stdlib[2], sizeof stdlib[2], "%s/lib/" STDLIB_ZIP, home);
    if (!exists(stdlib[0]) && !exists(stdlib[1]) && !exists(stdlib[2])) {
        fail("no usable Python: %s is %s, which has %s but no standard library (looked for %s, %s and %s); set "
             SETTING " to the prefix of a complete " PYTHON_NAME, origin, home, tried[found], stdlib[0], stdlib[1],
             stdlib[2]);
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

/* --- 2b. the FMU's own runtime (a self-contained build) ------------------------------------------ */
static int check(PyStatus status, const char *where);
static char runtime[4096]; /* the FMU's resources/python, resolved, where it has a libpython; else empty */
static int joining;        /* it has one, and found an interpreter running: add its paths at instantiation */

static void find_runtime(void) {
    Dl_info self;
    char folder[4096], lib[4200];
    if (!dladdr((void *)find_runtime, &self) || !self.dli_fname) return;
    const char *slash = strrchr(self.dli_fname, '/');
    snprintf(folder, sizeof folder, "%.*s" RUNTIME, slash ? (int)(slash - self.dli_fname + 1) : 0, self.dli_fname);
    snprintf(lib, sizeof lib, "%s/lib/%s", folder, PYLOADER_SONAME);
    if (!exists(lib) || !realpath(folder, runtime)) runtime[0] = 0;
}

/* The runtime's copies of the libraries its extension modules need besides glibc (libffi, libz, ...):
 * loaded first, they satisfy those modules' dependencies by their names, whatever the machine has. */
static void load_dependencies(void) {
    char pattern[4200];
    glob_t g;
    snprintf(pattern, sizeof pattern, "%s/" DEPENDENCIES "/*.so*", runtime);
    if (glob(pattern, 0, NULL, &g) != 0) return;
    for (size_t i = 0; i < g.gl_pathc; i++) dlopen(g.gl_pathv[i], RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE);
    globfree(&g);
}

/* This FMU's standard library zip and extension modules at the end of sys.path, where the running
 * interpreter is one that another FMU's runtime started (its sys.prefix ends in resources/python). */
static void join_runtime(void) {
    PyGILState_STATE gil = py_PyGILState_Ensure();
    PyObject *prefix = py_PySys_GetObject("prefix"), *path = py_PySys_GetObject("path"); /* borrowed */
    const char *text = prefix ? py_PyUnicode_AsUTF8(prefix) : NULL;
    size_t n = text ? strlen(text) : 0, m = strlen(RUNTIME_SUFFIX);
    if (path && n >= m && strcmp(text + n - m, RUNTIME_SUFFIX) == 0) {
        load_dependencies();
        char entry[2][4200];
        snprintf(entry[0], sizeof entry[0], "%s/lib/" STDLIB_ZIP, runtime);
        snprintf(entry[1], sizeof entry[1], "%s/" DYNLOAD, runtime);
        for (int i = 0; i < 2; i++) {
            PyObject *item = py_PyUnicode_DecodeFSDefault(entry[i]);
            if (item && py_PySequence_Contains(path, item) == 0) py_PyList_Append(path, item);
            if (item) py_Py_DecRef(item);
        }
    }
    py_PyErr_Clear();
    py_PyGILState_Release(gil);
}

static int search_path(PyConfig *config, const char *entry, const char *where) {
    wchar_t *wide = py_Py_DecodeLocale(entry, NULL);
    if (!wide) {
        fail("starting the Python in %s failed: cannot decode the path %s", where, entry);
        return 0;
    }
    PyStatus status = py_PyWideStringList_Append(&config->module_search_paths, wide);
    py_PyMem_RawFree(wide);
    return check(status, where);
}

/* The runtime's interpreter reads nothing outside the FMU: its home, its zip and extension modules only. */
static int runtime_config(PyConfig *config, const char *where) {
    char zip[4200], dynload[4200];
    snprintf(zip, sizeof zip, "%s/lib/" STDLIB_ZIP, runtime);
    snprintf(dynload, sizeof dynload, "%s/" DYNLOAD, runtime);
    config->site_import = 0;
    config->write_bytecode = 0;
    config->module_search_paths_set = 1;
    return check(py_PyConfig_SetBytesString(config, &config->home, runtime), where)
           && search_path(config, zip, where) && search_path(config, dynload, where);
}

static int check(PyStatus status, const char *where) {
    if (!py_PyStatus_Exception(status)) return 1;
    fail("starting the Python in %s failed: %s%s%s", where, status.func ? status.func : "",
         status.func ? ": " : "", status.err_msg ? status.err_msg : "exit requested");
    return 0;
}

/* Initialize the interpreter on this thread (the one that loads the FMU), which keeps its thread state. */
static int start_python(void *python, const char *home, int own, const char *where) {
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
    int ok = (own ? runtime_config(&config, where)
                  : !home || check(py_PyConfig_SetBytesString(&config, &config.home, home), where))
             && check(py_Py_InitializeFromConfig(&config), where);
    py_PyConfig_Clear(&config);
    if (ok) py_PyEval_SaveThread(); /* release the GIL; this thread keeps its thread state */
    return ok;
}

static int find_python(void) {
    char where[1200];
    void *python = NULL;
    const char *home = NULL;
    int own = 0;
    find_runtime();
    if (!python_in_process(&python, where, sizeof where)) {
        const char *setting = getenv(SETTING);
        int set = setting && setting[0];
        own = !set && runtime[0];
        home = set ? setting : own ? runtime : PYLOADER_HOME;
        if (own) load_dependencies();
        python = load_python(home, set ? SETTING : own ? "this FMU's own Python runtime"
                             : "the prefix of the Python that built these FMUs", where, sizeof where);
        if (!python) return 0;
    } else if (!look_up(python, where) || !host_version(where)) {
        return 0;
    }
    if (py_Py_IsInitialized()) {
        joining = runtime[0] != 0;
        return 1;
    }
    return start_python(python, home, own, where);
}

/* --- thread states ------------------------------------------------------------------------------ */
static pthread_key_t thread_key;
static int have_key;
__thread int pyloader_attached;

/* At thread exit.  Not PyGILState_Release: Python's own thread-local slot may be cleared already. */
static void release_thread_state(void *state) {
    if (!py_Py_IsInitialized() || (py_finalizing && py_finalizing())) return;
    py_PyEval_RestoreThread(state);
    py_PyThreadState_Clear(state);
    py_PyThreadState_DeleteCurrent();
}

/* Give this thread a Python thread state that outlives the call, unless it has one: pythonfmu's
 * PyGILState_Ensure then only takes the GIL instead of creating and destroying a thread state. */
void pyloader_attach(void) {
    pyloader_attached = 1;
    if (py_PyGILState_GetThisThreadState()) return;
    py_PyGILState_Ensure();
    PyThreadState *state = py_PyEval_SaveThread();
    if (have_key) pthread_setspecific(thread_key, state);
}

/* --- 3. pythonfmu's binary ---------------------------------------------------------------------- */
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
    const char *missing = pyloader_bind(inner);
    if (missing) {
        fail("%s has no %s", path, missing);
        return 0;
    }
    drop_holder = (void (*)(void))dlsym(inner, "finalizePythonInterpreter");
    return 1;
}

void pyloader_instantiating(void) {
    PYLOADER_ATTACH();
    pthread_mutex_lock(&instantiating);
    if (joining) {
        joining = 0;
        join_runtime();
    }
}

/* pythonfmu's interpreter holder found Python running, so it holds nothing; destroyed now, it is not
 * destroyed twice at exit (static destructor, then its unload hook), which corrupted the heap */
void pyloader_instantiated(void) {
    if (drop_holder) drop_holder();
    pthread_mutex_unlock(&instantiating);
}

__attribute__((constructor)) static void pyloader_load(void) {
    have_key = pthread_key_create(&thread_key, release_thread_state) == 0;
    pyloader_ready = find_python() && load_inner();
}

__attribute__((destructor)) static void pyloader_unload(void) {
    if (have_key) pthread_key_delete(thread_key); /* pythonfmu's binary and Python stay loaded */
}
