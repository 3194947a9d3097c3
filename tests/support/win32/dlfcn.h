/* The part of POSIX <dlfcn.h> that tests/fmu_host.c uses, over the Windows loader: with this folder on the
 * include path, mingw-w64 compiles the C host for Windows unchanged (tests/test_windows.py runs it under wine).
 * LoadLibraryA resolves every import at load time, as RTLD_NOW; each DLL has its own symbols, as RTLD_LOCAL. */
#ifndef FMU_HOST_WIN32_DLFCN_H
#define FMU_HOST_WIN32_DLFCN_H
#include <stdio.h>
#include <windows.h>

#define RTLD_NOW 2
#define RTLD_LOCAL 0

static char dl_message[64];

static void *dlopen(const char *path, int flags) {
    (void)flags;
    HMODULE lib = LoadLibraryA(path);
    if (!lib) snprintf(dl_message, sizeof dl_message, "LoadLibrary error %lu", (unsigned long)GetLastError());
    return (void *)lib;
}

static void *dlsym(void *lib, const char *name) { return (void *)GetProcAddress((HMODULE)lib, name); }

static int dlclose(void *lib) { return FreeLibrary((HMODULE)lib) ? 0 : -1; }

static const char *dlerror(void) { return dl_message; }
#endif
