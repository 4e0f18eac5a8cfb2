/*
 * teardown_host.c - FMI 2.0 hosts that free their instances late, for the tests (compiled with
 * cc by tests/native/conftest.py).
 *
 *     teardown_host MODE LIBPYTHON DIR ID GUID [DIR ID GUID ...]
 *
 * Every FMU is instantiated, initialised and stepped 10 times by 1 ms; then, by MODE:
 *   embed     the host embeds Python (LIBPYTHON, initialised before the FMUs are loaded), and
 *             finalises it with the instances alive; then it calls fmi2DoStep (must return
 *             fmi2Error, not crash) and frees every instance;
 *   atexit    no Python in the host; the instances are freed from an atexit handler;
 *   embed-atexit  as embed, but fmi2FreeInstance runs in an atexit handler after Py_FinalizeEx.
 * LIBPYTHON is ignored in atexit mode ("-"). Exits 0 when every call returned what it should.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef int fmi2Status;
typedef void (*Logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
typedef struct {
    Logger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} Callbacks;

#define MAX_FMUS 16
static struct {
    fmi2Component c;
    void (*free_instance)(fmi2Component);
} fmus[MAX_FMUS];
static int n_fmus;

static void logger(void *env, const char *name, fmi2Status status, const char *category,
                   const char *message, ...)
{
    (void)env; (void)category;
    va_list args;
    va_start(args, message);
    fprintf(stderr, "[%s status %d] ", name ? name : "?", status);
    vfprintf(stderr, message, args);
    fprintf(stderr, "\n");
    va_end(args);
}

static const Callbacks callbacks = {logger, calloc, free, NULL, NULL};

static void *need(void *lib, const char *name)
{
    void *p = dlsym(lib, name);
    if (!p) {
        fprintf(stderr, "no %s: %s\n", name, dlerror());
        exit(3);
    }
    return p;
}

static void free_all(void)
{
    for (int k = 0; k < n_fmus; k++) fmus[k].free_instance(fmus[k].c);
    fprintf(stderr, "freed %d instances\n", n_fmus);
}

int main(int argc, char **argv)
{
    if (argc < 6 || (argc - 3) % 3 != 0) {
        fprintf(stderr, "usage: teardown_host MODE LIBPYTHON DIR ID GUID ...\n");
        return 3;
    }
    const char *mode = argv[1];
    int embed = strncmp(mode, "embed", 5) == 0;
    void *python = NULL;
    if (embed) {
        python = dlopen(argv[2], RTLD_NOW | RTLD_GLOBAL);
        if (!python) {
            fprintf(stderr, "cannot load %s: %s\n", argv[2], dlerror());
            return 3;
        }
        ((void (*)(int))need(python, "Py_InitializeEx"))(0);
        ((void *(*)(void))need(python, "PyEval_SaveThread"))();     /* the GIL released */
    }
    fmi2Status (*step[MAX_FMUS])(fmi2Component, double, double, int);
    for (int a = 3; a + 2 < argc && n_fmus < MAX_FMUS; a += 3) {
        char path[4096], uri[4200];
        snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[a], argv[a + 1]);
        void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        if (!lib) {
            fprintf(stderr, "cannot load %s: %s\n", path, dlerror());
            return 3;
        }
        snprintf(uri, sizeof uri, "file://%s/resources", argv[a]);
        fmi2Component (*inst)(const char *, int, const char *, const char *, const Callbacks *,
                              int, int) = need(lib, "fmi2Instantiate");
        fmi2Status (*setup)(fmi2Component, int, double, double, int, double) =
            need(lib, "fmi2SetupExperiment");
        fmi2Status (*enter)(fmi2Component) = need(lib, "fmi2EnterInitializationMode");
        fmi2Status (*leave)(fmi2Component) = need(lib, "fmi2ExitInitializationMode");
        step[n_fmus] = need(lib, "fmi2DoStep");
        fmus[n_fmus].free_instance = need(lib, "fmi2FreeInstance");
        fmi2Component c = inst(argv[a + 1], 1, argv[a + 2], uri, &callbacks, 0, 0);
        if (!c) {
            fprintf(stderr, "%s: fmi2Instantiate returned NULL\n", argv[a + 1]);
            return 2;
        }
        fmus[n_fmus].c = c;
        if (setup(c, 0, 0.0, 0.0, 0, 0.0) || enter(c) || leave(c)) {
            fprintf(stderr, "%s: initialisation failed\n", argv[a + 1]);
            return 2;
        }
        for (int k = 0; k < 10; k++)
            if (step[n_fmus](c, k * 0.001, 0.001, 1)) {
                fprintf(stderr, "%s: fmi2DoStep failed\n", argv[a + 1]);
                return 2;
            }
        n_fmus++;
    }
    if (embed) {
        ((int (*)(void))need(python, "PyGILState_Ensure"))();
        if (((int (*)(void))need(python, "Py_FinalizeEx"))() != 0)
            fprintf(stderr, "Py_FinalizeEx reported an error\n");
        for (int k = 0; k < n_fmus; k++) {
            fmi2Status s = step[k](fmus[k].c, 0.01, 0.001, 1);
            if (s != 3) {
                fprintf(stderr, "fmi2DoStep after Py_FinalizeEx returned %d, not fmi2Error\n",
                        s);
                return 1;
            }
        }
    }
    if (strcmp(mode, "embed") == 0) {
        free_all();
    } else if (atexit(free_all) != 0) {
        return 3;
    }
    fprintf(stderr, "done (%s)\n", mode);
    return 0;
}
