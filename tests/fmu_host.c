/* A minimal FMI 2.0 and 3.0 co-simulation master in C, with no Python of its own: it loads FMU binaries the
 * usual way (dlopen, RTLD_NOW | RTLD_LOCAL) and runs them with its own Gauss-Seidel loop, the way
 * tests/support/c_host.py describes.  It shows what our FMUs need in a host that is not Python.
 *
 *   fmu_host PLAN [--cycles N] [--thread main|worker] [--print all|last|none] [--time]
 *            [--preload LIBRARY] [--maps]
 *
 * PLAN is a text file, one directive per line:
 *   fmu NAME UNZIP_DIR BINARY GUID [3] an FMU instance (in this order: instantiation, columns); 3: FMI 3.0
 *   set NAME real|int VR VALUE         a start value, set in initialization mode
 *   out NAME VR LABEL                  an output of NAME: exchanged and recorded as column LABEL
 *   in NAME VR FROM FROM_VR [ELEMENT]  the input VR of NAME takes the output FROM_VR of FROM (its
 *                                      element ELEMENT, from 0, where FROM_VR is an FMI 3.0 array)
 * An FMI 3.0 array is one VR: its elements are consecutive lines with that VR (row-major), set, got and
 * connected element by element in that order, in one fmi3Set/GetFloat64 (Int32) call per FMU and list.
 *   order NAME...                      the Gauss-Seidel order
 *   run START STOP STEP                the grid t_k = START + k STEP
 * Each cycle loads, initializes, runs, frees and unloads every FMU.  Initialization is the master's
 * (cosim/run/algorithms.py): inputs at t_0 propagated in initialization mode and again after it; each step
 * fills, sets, steps and gets every FMU in order.  With --thread worker the steps run on a new thread.
 * Prints the rows ("t,v1,...", %.17g) of the first cycle; every later cycle must give the same rows.
 * --time prints the wall and CPU time of the step loop of the last cycle on stderr, and before it the time
 * from the first dlopen to the end of the first FMU's instantiate call and to all FMUs' start values set; --preload loads a
 * library (RTLD_LOCAL) before the FMUs, as a plugin of a host would; --maps prints the libpython
 * files mapped into the process at the end, on stderr.
 * Exit codes: 1 usage or plan error, 2 a binary cannot be loaded, 3 an FMI call failed, 4 a cycle differs.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fmi2Functions.h"
#include "fmi3Functions.h"

#define MAX 64

typedef struct {
    char name[64], dir[2048], binary[2048], guid[128];
    int fmi3;
    void *lib;
    void *c;
    fmi2InstantiateTYPE *instantiate;
    fmi2FreeInstanceTYPE *free_instance;
    fmi2SetupExperimentTYPE *setup;
    fmi2EnterInitializationModeTYPE *enter;
    fmi2ExitInitializationModeTYPE *exit_init;
    fmi2TerminateTYPE *terminate;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2SetIntegerTYPE *set_integer;
    fmi2DoStepTYPE *do_step;
    fmi3InstantiateCoSimulationTYPE *instantiate3;
    fmi3FreeInstanceTYPE *free_instance3;
    fmi3EnterInitializationModeTYPE *enter3;
    fmi3ExitInitializationModeTYPE *exit_init3;
    fmi3TerminateTYPE *terminate3;
    fmi3SetFloat64TYPE *set_float64;
    fmi3GetFloat64TYPE *get_float64;
    fmi3SetInt32TYPE *set_int32;
    fmi3DoStepTYPE *do_step3;
    int n_set, set_int[MAX];
    fmi2ValueReference set_vr[MAX];
    double set_value[MAX];
    int n_out, n_in, in_from[MAX], in_element[MAX], in_index[MAX];
    fmi2ValueReference out_vr[MAX], in_vr[MAX], in_from_vr[MAX];
    int n_out_vrs, n_in_vrs; /* the lists without repeats (FMI 3.0 arrays) */
    fmi2ValueReference out_vrs[MAX], in_vrs[MAX];
    char out_label[MAX][64];
    double out[MAX], in[MAX];
} Fmu;

static Fmu fmus[16];
static int n_fmus, order[16], n_order;
static double start, stop, h;
static long n_steps;
static double *rows, *first;
static int n_columns;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s %d %s] ", name ? name : "?", status, category ? category : "");
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fprintf(stderr, "\n");
}

static void logger3(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    fprintf(stderr, "[%s %d %s] %s\n", env ? ((const char *)env) : "?", status, category ? category : "", message);
}

static int find(const char *name) {
    for (int i = 0; i < n_fmus; i++)
        if (strcmp(fmus[i].name, name) == 0) return i;
    fprintf(stderr, "plan: no fmu '%s'\n", name);
    exit(1);
}

static void read_plan(const char *path) {
    FILE *f = fopen(path, "r");
    char line[8192], kind[16];
    if (!f) { fprintf(stderr, "cannot open %s\n", path); exit(1); }
    while (fgets(line, sizeof line, f)) {
        char a[2048], b[2048], c[2048], d[128];
        unsigned vr, vr2;
        if (sscanf(line, "%15s", kind) != 1) continue;
        int fmi = 2, element = 0;
        if (strcmp(kind, "fmu") == 0 && sscanf(line, "fmu %63s %2047s %2047s %127s %d", a, b, c, d, &fmi) >= 4) {
            Fmu *m = &fmus[n_fmus++];
            m->fmi3 = fmi == 3;
            snprintf(m->name, sizeof m->name, "%.63s", a);
            snprintf(m->dir, sizeof m->dir, "%s", b);
            snprintf(m->binary, sizeof m->binary, "%s", c);
            snprintf(m->guid, sizeof m->guid, "%.127s", d);
        } else if (strcmp(kind, "set") == 0 && sscanf(line, "set %63s %15s %u %2047s", a, b, &vr, c) == 4) {
            Fmu *m = &fmus[find(a)];
            m->set_vr[m->n_set] = vr;
            m->set_int[m->n_set] = strcmp(b, "int") == 0;
            m->set_value[m->n_set++] = strtod(c, NULL);
        } else if (strcmp(kind, "out") == 0 && sscanf(line, "out %63s %u %63s", a, &vr, b) == 3) {
            Fmu *m = &fmus[find(a)];
            snprintf(m->out_label[m->n_out], 64, "%.63s", b);
            m->out_vr[m->n_out++] = vr;
            n_columns++;
        } else if (strcmp(kind, "in") == 0 && sscanf(line, "in %63s %u %63s %u %d", a, &vr, b, &vr2, &element) >= 4) {
            Fmu *m = &fmus[find(a)];
            m->in_element[m->n_in] = element;
            m->in_vr[m->n_in] = vr;
            m->in_from[m->n_in] = find(b);
            m->in_from_vr[m->n_in++] = vr2;
        } else if (strcmp(kind, "order") == 0) {
            char *save, *token = strtok_r(line + 5, " \t\n", &save);
            for (; token; token = strtok_r(NULL, " \t\n", &save)) order[n_order++] = find(token);
        } else if (strcmp(kind, "run") == 0 && sscanf(line, "run %lf %lf %lf", &start, &stop, &h) == 3) {
            n_steps = (long)((stop - start) / h + 0.5);
        } else {
            fprintf(stderr, "plan: cannot read '%s'\n", line);
            exit(1);
        }
    }
    fclose(f);
    for (int i = 0; i < n_fmus; i++)     /* each input's source: the index among its FMU's outputs */
        for (int j = 0; j < fmus[i].n_in; j++) {
            Fmu *src = &fmus[fmus[i].in_from[j]];
            int k = 0, element = fmus[i].in_element[j];
            while (k < src->n_out && (src->out_vr[k] != fmus[i].in_from_vr[j] || element-- > 0)) k++;
            if (k == src->n_out) { fprintf(stderr, "plan: %s has no output %u\n", src->name, fmus[i].in_from_vr[j]); exit(1); }
            fmus[i].in_index[j] = k;
        }
    for (int i = 0; i < n_fmus; i++) {
        Fmu *m = &fmus[i];
        for (int j = 0; j < m->n_out; j++)
            if (!j || m->out_vr[j] != m->out_vr[j - 1]) m->out_vrs[m->n_out_vrs++] = m->out_vr[j];
        for (int j = 0; j < m->n_in; j++)
            if (!j || m->in_vr[j] != m->in_vr[j - 1]) m->in_vrs[m->n_in_vrs++] = m->in_vr[j];
    }
}

#define CHECK(call) do { if ((int)(call) > (int)fmi2Warning) { fprintf(stderr, "%s: %s failed\n", m->name, #call); exit(3); } } while (0)
#define LOAD(field, symbol) if (!(m->field = dlsym(m->lib, #symbol))) { \
    fprintf(stderr, "%s: missing %s\n", m->binary, #symbol); exit(2); }

static void load(Fmu *m) {
    m->lib = dlopen(m->binary, RTLD_NOW | RTLD_LOCAL);
    if (!m->lib) { fprintf(stderr, "dlopen failed: %s\n", dlerror()); exit(2); }
    if (m->fmi3) {
        LOAD(instantiate3, fmi3InstantiateCoSimulation) LOAD(free_instance3, fmi3FreeInstance)
        LOAD(enter3, fmi3EnterInitializationMode) LOAD(exit_init3, fmi3ExitInitializationMode)
        LOAD(terminate3, fmi3Terminate) LOAD(set_float64, fmi3SetFloat64) LOAD(get_float64, fmi3GetFloat64)
        LOAD(set_int32, fmi3SetInt32) LOAD(do_step3, fmi3DoStep)
        return;
    }
    LOAD(instantiate, fmi2Instantiate) LOAD(free_instance, fmi2FreeInstance) LOAD(setup, fmi2SetupExperiment)
    LOAD(enter, fmi2EnterInitializationMode) LOAD(exit_init, fmi2ExitInitializationMode)
    LOAD(terminate, fmi2Terminate) LOAD(set_real, fmi2SetReal) LOAD(get_real, fmi2GetReal)
    LOAD(set_integer, fmi2SetInteger) LOAD(do_step, fmi2DoStep)
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

/* The FMI calls of the loop, for either version: n_vrs value references (without repeats), n values. */
static int get_reals(Fmu *m, const fmi2ValueReference *vrs, int n_vrs, double *v, int n) {
    return m->fmi3 ? m->get_float64(m->c, vrs, (size_t)n_vrs, v, (size_t)n) : m->get_real(m->c, vrs, (size_t)n, v);
}

static int set_reals(Fmu *m, const fmi2ValueReference *vrs, int n_vrs, const double *v, int n) {
    return m->fmi3 ? m->set_float64(m->c, vrs, (size_t)n_vrs, v, (size_t)n) : m->set_real(m->c, vrs, (size_t)n, v);
}

static int set_ints(Fmu *m, fmi2ValueReference vr, const int *v, int n) {
    return m->fmi3 ? m->set_int32(m->c, &vr, 1, v, (size_t)n) : m->set_integer(m->c, &vr, (size_t)n, v);
}

static int do_step(Fmu *m, double t) {
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    return m->fmi3 ? m->do_step3(m->c, t, h, fmi3True, &event, &terminate, &early, &last)
                   : m->do_step(m->c, t, h, fmi2True);
}

static void pull(Fmu *m) { if (m->n_out) CHECK(get_reals(m, m->out_vrs, m->n_out_vrs, m->out, m->n_out)); }

static void fill_push(Fmu *m) {
    for (int j = 0; j < m->n_in; j++) m->in[j] = fmus[m->in_from[j]].out[m->in_index[j]];
    if (m->n_in) CHECK(set_reals(m, m->in_vrs, m->n_in_vrs, m->in, m->n_in));
}

/* The start values: one call per value reference (all elements of an FMI 3.0 array at once). */
static void set_starts(Fmu *m) {
    for (int j = 0, n; j < m->n_set; j += n) {
        int ints[MAX];
        for (n = 0; j + n < m->n_set && m->set_vr[j + n] == m->set_vr[j]; n++) ints[n] = (int)m->set_value[j + n];
        if (m->set_int[j]) CHECK(set_ints(m, m->set_vr[j], ints, n));
        else CHECK(set_reals(m, &m->set_vr[j], 1, &m->set_value[j], n));
    }
}

static void propagate(void) {   /* outputs consistent at t_0, in dependency order */
    for (int i = 0; i < n_fmus; i++) pull(&fmus[i]);
    for (int i = 0; i < n_order; i++) { Fmu *m = &fmus[order[i]]; fill_push(m); pull(m); }
}

static void record(long k, double t) {
    double *row = rows + k * (n_columns + 1);
    *row++ = t;
    for (int i = 0; i < n_fmus; i++)
        for (int j = 0; j < fmus[i].n_out; j++) *row++ = fmus[i].out[j];
}

static void *steps(void *unused) {
    (void)unused;
    for (long k = 1; k <= n_steps; k++) {
        double t = start + (double)(k - 1) * h;
        for (int i = 0; i < n_order; i++) {
            Fmu *m = &fmus[order[i]];
            fill_push(m);
            CHECK(do_step(m, t));
            pull(m);
        }
        record(k, start + (double)k * h);
    }
    return NULL;
}

static double seconds(clockid_t clock) {
    struct timespec ts;
    clock_gettime(clock, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void cycle(int worker, int timed) {
    char uri[2100];
    double wall0 = seconds(CLOCK_MONOTONIC), cpu0 = seconds(CLOCK_PROCESS_CPUTIME_ID), first[2] = {0, 0};
    for (int i = 0; i < n_fmus; i++) {
        Fmu *m = &fmus[i];
        load(m);
        if (m->fmi3) {   /* FMI 3.0: a resource path, not a URI */
            snprintf(uri, sizeof uri, "%s/resources/", m->dir);
            m->c = m->instantiate3(m->name, m->guid, uri, fmi3False, fmi3True, fmi3False, fmi3False, NULL, 0,
                                   m->name, logger3, NULL);
            if (!m->c) { fprintf(stderr, "%s: fmi3InstantiateCoSimulation failed\n", m->name); exit(3); }
            if (i == 0) { first[0] = seconds(CLOCK_MONOTONIC) - wall0; first[1] = seconds(CLOCK_PROCESS_CPUTIME_ID) - cpu0; }
            CHECK(m->enter3(m->c, fmi3False, 0.0, start, fmi3True, stop));
        } else {
            snprintf(uri, sizeof uri, "file://%s/resources", m->dir);
            m->c = m->instantiate(m->name, fmi2CoSimulation, m->guid, uri, &callbacks, fmi2False, fmi2True);
            if (!m->c) { fprintf(stderr, "%s: fmi2Instantiate failed\n", m->name); exit(3); }
            if (i == 0) { first[0] = seconds(CLOCK_MONOTONIC) - wall0; first[1] = seconds(CLOCK_PROCESS_CPUTIME_ID) - cpu0; }
            CHECK(m->setup(m->c, fmi2False, 0.0, start, fmi2True, stop));
            CHECK(m->enter(m->c));
        }
        set_starts(m);
    }
    if (timed)
        fprintf(stderr, "dlopen to instantiated: first FMU wall %.6f s, cpu %.6f s; all %d FMUs (and their start "
                "values) wall %.6f s, cpu %.6f s\n",
                first[0], first[1], n_fmus, seconds(CLOCK_MONOTONIC) - wall0, seconds(CLOCK_PROCESS_CPUTIME_ID) - cpu0);
    propagate();
    for (int i = 0; i < n_fmus; i++) { Fmu *m = &fmus[i]; CHECK(m->fmi3 ? m->exit_init3(m->c) : m->exit_init(m->c)); }
    propagate();
    record(0, start);
    double wall = seconds(CLOCK_MONOTONIC), cpu = seconds(CLOCK_PROCESS_CPUTIME_ID);
    if (worker) {
        pthread_t thread;
        if (pthread_create(&thread, NULL, steps, NULL) != 0 || pthread_join(thread, NULL) != 0) exit(1);
    } else {
        steps(NULL);
    }
    if (timed)
        fprintf(stderr, "step loop: %ld steps x %d FMUs, wall %.6f s, cpu %.6f s\n", n_steps, n_order,
                seconds(CLOCK_MONOTONIC) - wall, seconds(CLOCK_PROCESS_CPUTIME_ID) - cpu);
    for (int i = 0; i < n_fmus; i++) {
        Fmu *m = &fmus[i];
        if (m->fmi3) { m->terminate3(m->c); m->free_instance3(m->c); }
        else { m->terminate(m->c); m->free_instance(m->c); }
        dlclose(m->lib);
    }
}

int main(int argc, char **argv) {
    int cycles = 1, worker = 0, timed = 0, maps = 0;
    const char *print = "all";
    if (argc < 2) {
        fprintf(stderr, "usage: %s PLAN [--cycles N] [--thread main|worker] [--print all|last|none] [--time]\n", argv[0]);
        return 1;
    }
    for (int i = 2; i < argc; i++) {
        if (strcmp(argv[i], "--cycles") == 0 && i + 1 < argc) cycles = atoi(argv[++i]);
        else if (strcmp(argv[i], "--thread") == 0 && i + 1 < argc) worker = strcmp(argv[++i], "worker") == 0;
        else if (strcmp(argv[i], "--print") == 0 && i + 1 < argc) print = argv[++i];
        else if (strcmp(argv[i], "--time") == 0) timed = 1;
        else if (strcmp(argv[i], "--maps") == 0) maps = 1;
        else if (strcmp(argv[i], "--preload") == 0 && i + 1 < argc) {
            if (!dlopen(argv[++i], RTLD_NOW | RTLD_LOCAL)) { fprintf(stderr, "preload: %s\n", dlerror()); return 2; }
        }
        else { fprintf(stderr, "unknown option %s\n", argv[i]); return 1; }
    }
    read_plan(argv[1]);
    size_t size = (size_t)(n_steps + 1) * (size_t)(n_columns + 1);
    rows = malloc(size * sizeof *rows);
    first = malloc(size * sizeof *first);
    for (int k = 0; k < cycles; k++) {
        cycle(worker, timed && k == cycles - 1);
        if (k == 0) memcpy(first, rows, size * sizeof *rows);
        else if (memcmp(first, rows, size * sizeof *rows) != 0) { fprintf(stderr, "cycle %d differs\n", k + 1); return 4; }
    }
    printf("time");
    for (int i = 0; i < n_fmus; i++)
        for (int j = 0; j < fmus[i].n_out; j++) printf(",%s", fmus[i].out_label[j]);
    printf("\n");
    for (long k = strcmp(print, "last") == 0 ? n_steps : 0; strcmp(print, "none") != 0 && k <= n_steps; k++) {
        for (int j = 0; j <= n_columns; j++) printf(j ? ",%.17g" : "%.17g", first[k * (n_columns + 1) + j]);
        printf("\n");
    }
    free(rows);
    free(first);
    char line[4096], last[4096] = "";
    FILE *f = maps ? fopen("/proc/self/maps", "r") : NULL;
    while (f && fgets(line, sizeof line, f)) {
        char *path = strstr(line, "/libpython3");
        while (path && path > line && path[-1] != ' ') path--;
        if (path && strcmp(path, last) != 0) { fprintf(stderr, "mapped: %s", path); snprintf(last, sizeof last, "%s", path); }
    }
    if (f) fclose(f);
    return 0;
}
