/*
 * fmi_host.c - a minimal FMI 2.0 co-simulation host in C, for the tests (compiled with cc by
 * tests/native/conftest.py). No libpython is linked or preloaded: the FMU has to find it.
 *
 *     fmi_host [--reload CMD] STOP STEP DIR ID GUID NVR [DIR ID GUID NVR ...]
 *
 * DIR is an extracted FMU, ID its model identifier, NVR the number of value references whose
 * Real values are printed at the end (0 .. NVR-1). All FMUs are instantiated first (resource
 * URIs percent-encoded as RFC 3986 asks), initialised, stepped together from 0 to STOP with
 * STEP, read, terminated, freed and unloaded. With --reload, CMD is then run (for example to
 * extract the FMUs again into the same folders) and everything is done a second time.
 * Prints "t=<time> <ID> <values...>" per FMU and run; exits 0 when every call returned OK.
 * FMI_HOST_LOGGING set in the environment: instantiated with loggingOn (every message shown).
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef int fmi2Status;
typedef void (*Logger)(void *, const char *, fmi2Status, const char *, const char *, ...);
typedef struct {
    Logger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(void *, fmi2Status);
    void *componentEnvironment;
} Callbacks;

typedef struct {
    void *lib;
    fmi2Component c;
    const char *dir, *id, *guid;
    int nvr;
    fmi2Component (*instantiate)(const char *, int, const char *, const char *,
                                 const Callbacks *, int, int);
    fmi2Status (*setup)(fmi2Component, int, double, double, int, double);
    fmi2Status (*enter)(fmi2Component);
    fmi2Status (*exit_init)(fmi2Component);
    fmi2Status (*step)(fmi2Component, double, double, int);
    fmi2Status (*get_real)(fmi2Component, const fmi2ValueReference *, size_t, double *);
    fmi2Status (*terminate)(fmi2Component);
    void (*free_instance)(fmi2Component);
} Fmu;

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

static void *symbol(Fmu *f, const char *name)
{
    void *p = dlsym(f->lib, name);
    if (!p) {
        fprintf(stderr, "%s: no %s\n", f->id, name);
        exit(3);
    }
    return p;
}

/* file:// URI of DIR/resources, every byte outside RFC 3986's unreserved set and '/' escaped */
static void resource_uri(const char *dir, char *out, size_t size)
{
    size_t k = (size_t)snprintf(out, size, "file://");
    char path[8192];
    snprintf(path, sizeof path, "%s/resources", dir);
    for (const unsigned char *p = (const unsigned char *)path; *p && k + 4 < size; p++) {
        if ((*p >= 'a' && *p <= 'z') || (*p >= 'A' && *p <= 'Z') || (*p >= '0' && *p <= '9')
            || strchr("-._~/", *p))
            out[k++] = (char)*p;
        else
            k += (size_t)snprintf(out + k, size - k, "%%%02X", *p);
    }
    out[k] = '\0';
}

static int run(Fmu *fmus, int n, double stop, double h)
{
    static const Callbacks callbacks = {logger, calloc, free, NULL, NULL};
    int failures = 0;
    for (int i = 0; i < n; i++) {
        Fmu *f = &fmus[i];
        char path[8192], uri[16384];
        snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", f->dir, f->id);
        f->lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
        if (!f->lib) {
            fprintf(stderr, "dlopen %s: %s\n", path, dlerror());
            return 2;
        }
        f->instantiate = symbol(f, "fmi2Instantiate");
        f->setup = symbol(f, "fmi2SetupExperiment");
        f->enter = symbol(f, "fmi2EnterInitializationMode");
        f->exit_init = symbol(f, "fmi2ExitInitializationMode");
        f->step = symbol(f, "fmi2DoStep");
        f->get_real = symbol(f, "fmi2GetReal");
        f->terminate = symbol(f, "fmi2Terminate");
        f->free_instance = symbol(f, "fmi2FreeInstance");
        resource_uri(f->dir, uri, sizeof uri);
        f->c = f->instantiate(f->id, 1, f->guid, uri, &callbacks, 0,
                              getenv("FMI_HOST_LOGGING") != NULL);
        if (!f->c) {
            fprintf(stderr, "%s: fmi2Instantiate returned NULL\n", f->id);
            return 2;
        }
        failures += f->setup(f->c, 0, 0.0, 0.0, 1, stop) != 0;
        failures += f->enter(f->c) != 0;
        failures += f->exit_init(f->c) != 0;
    }
    long steps = (long)(stop / h + 0.5);
    for (long k = 0; k < steps; k++)
        for (int i = 0; i < n; i++)
            failures += fmus[i].step(fmus[i].c, k * h, h, 1) != 0;
    for (int i = 0; i < n; i++) {
        Fmu *f = &fmus[i];
        printf("t=%.6f %s", steps * h, f->id);
        for (int r = 0; r < f->nvr; r++) {
            fmi2ValueReference vr = (fmi2ValueReference)r;
            double v = 0.0;
            failures += f->get_real(f->c, &vr, 1, &v) != 0;
            printf(" %.17g", v);
        }
        printf("\n");
        failures += f->terminate(f->c) != 0;
        f->free_instance(f->c);
        dlclose(f->lib);
    }
    fflush(stdout);
    return failures ? 1 : 0;
}

int main(int argc, char **argv)
{
    const char *reload = NULL;
    int a = 1;
    if (argc > 2 && strcmp(argv[1], "--reload") == 0) {
        reload = argv[2];
        a = 3;
    }
    if (argc - a < 6 || (argc - a - 2) % 4 != 0) {
        fprintf(stderr, "usage: fmi_host [--reload CMD] STOP STEP DIR ID GUID NVR [...]\n");
        return 64;
    }
    double stop = atof(argv[a]), h = atof(argv[a + 1]);
    int n = (argc - a - 2) / 4;
    Fmu *fmus = calloc((size_t)n, sizeof *fmus);
    for (int i = 0; i < n; i++) {
        char **p = argv + a + 2 + 4 * i;
        fmus[i].dir = p[0];
        fmus[i].id = p[1];
        fmus[i].guid = p[2];
        fmus[i].nvr = atoi(p[3]);
    }
    int rc = run(fmus, n, stop, h);
    if (rc == 0 && reload) {
        if (system(reload) != 0) {
            fprintf(stderr, "reload command failed: %s\n", reload);
            return 4;
        }
        rc = run(fmus, n, stop, h);
    }
    free(fmus);
    return rc;
}
