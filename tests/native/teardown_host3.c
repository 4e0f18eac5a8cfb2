/*
 * teardown_host3.c - FMI 3.0 hosts that free their instances late, for the tests: the FMI 3.0
 * twin of teardown_host.c (compiled with cc by tests/native/test_teardown3.py).
 *
 *     teardown_host3 MODE LIBPYTHON DIR ID TOKEN [DIR ID TOKEN ...]
 *
 * Every FMU is instantiated, initialised and stepped 10 times by 1 ms; then, by MODE:
 *   embed     the host embeds Python (LIBPYTHON, initialised before the FMUs are loaded), and
 *             finalises it with the instances alive; then it calls fmi3DoStep (must return
 *             fmi3Error, not crash) and frees every instance;
 *   atexit    no Python in the host; the instances are freed from an atexit handler;
 *   embed-atexit  as embed, but fmi3FreeInstance runs in an atexit handler after Py_FinalizeEx.
 * LIBPYTHON is ignored in atexit mode ("-"). Exits 0 when every call returned what it should.
 */
#include <dlfcn.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi3Instance;
typedef int fmi3Status;
typedef void (*LogMessage)(void *, fmi3Status, const char *, const char *);
typedef fmi3Instance (*Instantiate)(const char *, const char *, const char *, bool, bool, bool,
                                    bool, const unsigned int *, size_t, void *, LogMessage,
                                    void *);
typedef fmi3Status (*DoStep)(fmi3Instance, double, double, bool, bool *, bool *, bool *,
                             double *);

#define MAX_FMUS 16
static struct {
    fmi3Instance c;
    void (*free_instance)(fmi3Instance);
} fmus[MAX_FMUS];
static int n_fmus;

static void log_message(void *env, fmi3Status status, const char *category, const char *message)
{
    (void)env; (void)category;
    fprintf(stderr, "[status %d] %s\n", status, message);
}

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
        fprintf(stderr, "usage: teardown_host3 MODE LIBPYTHON DIR ID TOKEN ...\n");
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
    DoStep step[MAX_FMUS];
    bool flag;
    double reached;
    for (int a = 3; a + 2 < argc && n_fmus < MAX_FMUS; a += 3) {
        char path[4096], resources[4200];
        snprintf(path, sizeof path, "%s/binaries/x86_64-linux/%s.so", argv[a], argv[a + 1]);
        void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        if (!lib) {
            fprintf(stderr, "cannot load %s: %s\n", path, dlerror());
            return 3;
        }
        snprintf(resources, sizeof resources, "%s/resources/", argv[a]);
        Instantiate inst = (Instantiate)need(lib, "fmi3InstantiateCoSimulation");
        fmi3Status (*enter)(fmi3Instance, bool, double, double, bool, double) =
            need(lib, "fmi3EnterInitializationMode");
        fmi3Status (*leave)(fmi3Instance) = need(lib, "fmi3ExitInitializationMode");
        step[n_fmus] = (DoStep)need(lib, "fmi3DoStep");
        fmus[n_fmus].free_instance = need(lib, "fmi3FreeInstance");
        fmi3Instance c = inst(argv[a + 1], argv[a + 2], resources, false, false, false, false,
                              NULL, 0, NULL, log_message, NULL);
        if (!c) {
            fprintf(stderr, "%s: fmi3InstantiateCoSimulation returned NULL\n", argv[a + 1]);
            return 2;
        }
        fmus[n_fmus].c = c;
        if (enter(c, false, 0.0, 0.0, false, 0.0) || leave(c)) {
            fprintf(stderr, "%s: initialisation failed\n", argv[a + 1]);
            return 2;
        }
        for (int k = 0; k < 10; k++)
            if (step[n_fmus](c, k * 0.001, 0.001, true, &flag, &flag, &flag, &reached)) {
                fprintf(stderr, "%s: fmi3DoStep failed\n", argv[a + 1]);
                return 2;
            }
        n_fmus++;
    }
    if (embed) {
        ((int (*)(void))need(python, "PyGILState_Ensure"))();
        if (((int (*)(void))need(python, "Py_FinalizeEx"))() != 0)
            fprintf(stderr, "Py_FinalizeEx reported an error\n");
        for (int k = 0; k < n_fmus; k++) {
            fmi3Status s = step[k](fmus[k].c, 0.01, 0.001, true, &flag, &flag, &flag, &reached);
            if (s != 3) {
                fprintf(stderr, "fmi3DoStep after Py_FinalizeEx returned %d, not fmi3Error\n",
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
