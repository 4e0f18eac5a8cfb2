/*
 * biplane_fmu_loader.c - the Linux binary of every biplane FMU (binaries/linux64/<id>.so).
 *
 * pythonfmu's own binary (shipped beside this one as pythonfmu-export.so) does the real work:
 * it calls the Python slave in resources/. On its own it is fragile outside a Python host
 * (docs/fmu-loader.md has the measurements); this loader sits between the host and it and
 * forwards every fmi2 function, after fixing what the host cannot:
 *
 *  1. libpython. pythonfmu's binary is not linked to libpython. If no libpython is loaded in
 *     the process (a C, C++ or Java host), the loader loads one globally: the one recorded at
 *     build time in biplane_loader.cfg, or $BIPLANE_FMU_LIBPYTHON. It then initialises the
 *     interpreter itself (no signal handlers, GIL released), so pythonfmu never owns it and never
 *     finalises it inside the host's exit. A Python host's own interpreter is used as it is.
 *  2. The exit-time double release. pythonfmu keeps a global std::shared_ptr; at exit() its C++
 *     destructor frees it and then the library's ELF destructor resets it again. The loader
 *     registers pythonfmu's exported finalizePythonInterpreter() with __cxa_atexit after that
 *     library is loaded: exit handlers run last-in first-out, so the pointer is reset (and the
 *     block freed once) before the C++ destructor and the ELF destructor see it, both then no-ops.
 *  3. Reload. The first pythonfmu library in a process is never unloaded (it has
 *     STB_GNU_UNIQUE symbols), so a host that extracts the FMU again into the same folder would
 *     overwrite a mapped file. The loader maps a content-addressed copy in a cache folder instead
 *     (one per process and pythonfmu build, shared by all biplane FMUs), and stays unloadable
 *     itself.
 *  4. Paths. pythonfmu decodes only %20 of the resource URI. The loader decodes the URI fully
 *     and gives pythonfmu a plain path (an alias in the cache folder when the path holds text
 *     pythonfmu would still rewrite).
 *  5. Errors. pythonfmu forwards log messages only when the host asked for logging, and its
 *     Python slave cannot make a call return fmi2Error. The loader always has pythonfmu log,
 *     passes messages of status Warning and above to the host in any case (the rest only when
 *     logging is on, with '%' escaped since the message is a format string), returns fmi2Error
 *     from every call during which the slave logged a message of status Error or worse (the
 *     slave logs one line for every call it refuses: no extra call on the path that succeeds),
 *     and asks the slave for its error state through fmi2GetInteger of the undeclared value
 *     reference BIPLANE_STATUS_VR after initialisation and after a failed step. After fmi2Fatal
 *     the pythonfmu instance is gone: nothing is forwarded any more (not even fmi2FreeInstance).
 *  6. The GUID. pythonfmu ignores it. Right after instantiating (and after fmi2Reset) the loader
 *     passes the host's GUID to the slave with fmi2SetString of BIPLANE_STATUS_VR; a slave that
 *     refuses it (not its GUID) is freed and fmi2Instantiate returns NULL.
 *  7. Ctrl-C. pythonfmu turns a KeyboardInterrupt escaping the slave into fmi2Fatal, so the slave
 *     keeps it (fmus/biplane_fmu_support/interrupts.py) and logs a message of the category
 *     BIPLANE_INTERRUPT_CATEGORY; when the call has returned to the loader, the loader raises it
 *     again with PyErr_SetInterrupt(), so the host's Python sees it outside the FMU.
 *  8. Speed. pythonfmu's C++ costs 1.3-2.2 us per fmi2SetReal / fmi2GetReal / fmi2DoStep (a
 *     std::function, a Py_BuildValue per element, a method looked up by a C string). When the
 *     slave published itself at the GUID handshake (fmus/biplane_fmu_support/status.py
 *     take_published), the loader calls its set_real / get_real / do_step directly (taken once
 *     then, from its _fast_path_calls()), with the value-reference list kept while the host
 *     passes the same references,
 *     and forwards the slave's log queue through forward_log exactly as pythonfmu does; statuses
 *     are pythonfmu's (do_step False: fmi2Discard; a Python exception: fmi2Fatal with pythonfmu's
 *     message). BIPLANE_FMU_NO_FAST_PATH=1 at instantiation turns it off.
 *
 * Built by orchestration/build.py with the system's C compiler:
 *     cc -std=c11 -O2 -fPIC -shared -fvisibility=hidden -o <id>.so biplane_fmu_loader.c -ldl -lpthread
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* ---- FMI 2.0 types (as the standard's fmi2TypesPlatform.h and fmi2FunctionTypes.h) ---- */
typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime,
               fmi2Terminated } fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status,
                                   fmi2String, fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;
#define fmi2True 1

#define EXPORT __attribute__((visibility("default")))

/* Value reference of the private status channel (fmus/biplane_fmu_support/status.py STATUS_VR):
 * fmi2GetInteger of it returns the slave's worst status (0 OK, 3 Error). Not in the model
 * description; only this loader asks for it. */
#define BIPLANE_STATUS_VR 2147483647u
/* Log category of the slave's "a KeyboardInterrupt arrived during this call" (interrupts.py
 * INTERRUPT_CATEGORY). */
#define BIPLANE_INTERRUPT_CATEGORY "biplaneInterrupt"

/* ---- the forwarded functions: name, parameters, arguments (c -> the pythonfmu instance) ---- */
#define VR const fmi2ValueReference vr[], size_t nvr
#define PLAIN_FUNCTIONS(X) \
    X(fmi2SetupExperiment, (fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, \
      fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop), \
      (i->real, tolDefined, tol, start, stopDefined, stop)) \
    X(fmi2Terminate, (fmi2Component c), (i->real)) \
    X(fmi2GetInteger, (fmi2Component c, VR, fmi2Integer v[]), (i->real, vr, nvr, v)) \
    X(fmi2GetBoolean, (fmi2Component c, VR, fmi2Boolean v[]), (i->real, vr, nvr, v)) \
    X(fmi2GetString, (fmi2Component c, VR, fmi2String v[]), (i->real, vr, nvr, v)) \
    X(fmi2SetInteger, (fmi2Component c, VR, const fmi2Integer v[]), (i->real, vr, nvr, v)) \
    X(fmi2SetBoolean, (fmi2Component c, VR, const fmi2Boolean v[]), (i->real, vr, nvr, v)) \
    X(fmi2SetString, (fmi2Component c, VR, const fmi2String v[]), (i->real, vr, nvr, v)) \
    X(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *s), (i->real, s)) \
    X(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate s), (i->real, s)) \
    X(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *s), (i->real, s)) \
    X(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate s, size_t *n), (i->real, s, n)) \
    X(fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n), \
      (i->real, s, b, n)) \
    X(fmi2GetDirectionalDerivative, (fmi2Component c, const fmi2ValueReference u[], size_t nu, \
      const fmi2ValueReference k[], size_t nk, const fmi2Real dk[], fmi2Real du[]), \
      (i->real, u, nu, k, nk, dk, du)) \
    X(fmi2SetRealInputDerivatives, (fmi2Component c, VR, const fmi2Integer order[], \
      const fmi2Real v[]), (i->real, vr, nvr, order, v)) \
    X(fmi2GetRealOutputDerivatives, (fmi2Component c, VR, const fmi2Integer order[], \
      fmi2Real v[]), (i->real, vr, nvr, order, v)) \
    X(fmi2CancelStep, (fmi2Component c), (i->real)) \
    X(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Status *v), (i->real, k, v)) \
    X(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind k, fmi2Integer *v), \
      (i->real, k, v)) \
    X(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind k, fmi2String *v), \
      (i->real, k, v))

/* ... and those this file wraps by hand. */
#define WRAPPED_FUNCTIONS(X) \
    X(fmi2Instantiate, fmi2Component, (fmi2String, fmi2Type, fmi2String, fmi2String, \
      const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean)) \
    X(fmi2FreeInstance, void, (fmi2Component)) \
    X(fmi2EnterInitializationMode, fmi2Status, (fmi2Component)) \
    X(fmi2ExitInitializationMode, fmi2Status, (fmi2Component)) \
    X(fmi2SetReal, fmi2Status, (fmi2Component, VR, const fmi2Real[])) \
    X(fmi2GetReal, fmi2Status, (fmi2Component, VR, fmi2Real[])) \
    X(fmi2GetRealStatus, fmi2Status, (fmi2Component, const fmi2StatusKind, fmi2Real *)) \
    X(fmi2GetBooleanStatus, fmi2Status, (fmi2Component, const fmi2StatusKind, fmi2Boolean *)) \
    X(fmi2DoStep, fmi2Status, (fmi2Component, fmi2Real, fmi2Real, fmi2Boolean)) \
    X(fmi2Reset, fmi2Status, (fmi2Component)) \
    X(fmi2DeSerializeFMUstate, fmi2Status, (fmi2Component, const fmi2Byte[], size_t, \
      fmi2FMUstate *))

/* pythonfmu's functions, resolved once per loading of this file. */
static struct {
#define POINTER(name, params, args) fmi2Status (*name) params;
    PLAIN_FUNCTIONS(POINTER)
#define WPOINTER(name, ret, params) ret (*name) params;
    WRAPPED_FUNCTIONS(WPOINTER)
    void (*set_interrupt)(void);    /* the process's PyErr_SetInterrupt */
    int ready;
} pf;

/* One instance as the host sees it. pythonfmu gets `callbacks`, whose logger is ours. */
typedef struct {
    fmi2Component real;
    fmi2CallbackFunctions callbacks;
    const fmi2CallbackFunctions *host;
    int host_logging;   /* the host's loggingOn */
    int dead;           /* pythonfmu returned fmi2Fatal: its instance is gone */
    int call_error;     /* the slave logged a message of status Error or worse during this call */
    int interrupt;      /* ... or said that a KeyboardInterrupt arrived during it */
    char *guid;         /* the host's GUID, passed to the slave again after fmi2Reset */
    char *name;         /* the instance name (pythonfmu's logger passes it with every message) */
    /* The fast path (item 8 above): the Python slave and its log queue (strong references,
     * NULL when pythonfmu does every call), and the value-reference lists last passed. */
    void *slave, *log_queue;
    /* ... and the functions its class holds for set_real, get_real, do_step (looked up once, at
     * the handshake; called with the slave as the first argument) */
    void *f_set_real, *f_get_real, *f_do_step;
    int no_fast_path;   /* BIPLANE_FMU_NO_FAST_PATH=1 at instantiation */
    struct VrList { void *list; fmi2ValueReference *vr; size_t n; } set_vrs, get_vrs;
    /* What pythonfmu's fmi2DoStep keeps for fmi2GetRealStatus / fmi2GetBooleanStatus, kept here
     * (the same way) once a step went the fast path. */
    int stepped_fast;
    fmi2Real last_successful_time;
    int wants_to_terminate;
} Instance;

/* The Python C API the fast path uses (item 8), resolved in the process once Python is there:
 * functions only (no macro of Python.h, whose object layout differs between versions). */
typedef void PyObj;
#define PY_FUNCTIONS(X) \
    X(int, PyGILState_Ensure, (void)) \
    X(void, PyGILState_Release, (int)) \
    X(int, Py_IsInitialized, (void)) \
    X(void, Py_IncRef, (PyObj *)) \
    X(void, Py_DecRef, (PyObj *)) \
    X(PyObj *, PyUnicode_InternFromString, (const char *)) \
    X(const char *, PyUnicode_AsUTF8, (PyObj *)) \
    X(PyObj *, PyImport_GetModule, (PyObj *)) \
    X(PyObj *, PyObject_GetAttr, (PyObj *, PyObj *)) \
    X(PyObj *, PyObject_CallObject, (PyObj *, PyObj *)) \
    X(PyObj *, PyObject_VectorcallMethod, (PyObj *, PyObj *const *, size_t, PyObj *)) \
    X(PyObj *, PyObject_VectorcallDict, (PyObj *, PyObj *const *, size_t, PyObj *)) \
    X(PyObj *, PyObject_Type, (PyObj *)) \
    X(PyObj *, PyObject_Repr, (PyObj *)) \
    X(int, PyObject_IsTrue, (PyObj *)) \
    X(PyObj *, PyList_New, (ssize_t)) \
    X(int, PyList_SetItem, (PyObj *, ssize_t, PyObj *)) \
    X(PyObj *, PyList_GetItem, (PyObj *, ssize_t)) \
    X(PyObj *, PyTuple_GetItem, (PyObj *, ssize_t)) \
    X(ssize_t, PyTuple_Size, (PyObj *)) \
    X(ssize_t, PyList_Size, (PyObj *)) \
    X(int, PyList_SetSlice, (PyObj *, ssize_t, ssize_t, PyObj *)) \
    X(PyObj *, PyFloat_FromDouble, (double)) \
    X(double, PyFloat_AsDouble, (PyObj *)) \
    X(PyObj *, PyLong_FromLong, (long)) \
    X(long, PyLong_AsLong, (PyObj *)) \
    X(PyObj *, PyErr_Occurred, (void)) \
    X(int, PyErr_ExceptionMatches, (PyObj *)) \
    X(void, PyErr_Fetch, (PyObj **, PyObj **, PyObj **)) \
    X(void, PyErr_Clear, (void))

static struct {
#define PYPOINTER(ret, name, params) ret (*name) params;
    PY_FUNCTIONS(PYPOINTER)
    /* calls a function with positional arguments only: PyObject_Vectorcall (a function from
     * Python 3.11 on), else PyObject_VectorcallDict with no keywords */
    PyObj *(*call)(PyObj *, PyObj *const *, size_t, PyObj *);
    PyObj *none;
    PyObj **keyboard_interrupt;     /* &PyExc_KeyboardInterrupt */
    /* interned names, made once (under the GIL) */
    PyObj *set_real, *get_real, *do_step, *msg, *category, *status, *get_log_queue,
          *take_published, *status_module, *fast_path_calls;
    int resolved;       /* 1: every function found; -1: not (the fast path is off) */
    int named;
} py;

static pthread_mutex_t load_lock = PTHREAD_MUTEX_INITIALIZER;
static char load_error[2048];

#define ERROR(...) snprintf(load_error, sizeof load_error, __VA_ARGS__)

/* ---- small helpers ---- */

/* The folder of this library (.../binaries/linux64), without the trailing slash. */
static int own_dir(char *out, size_t size)
{
    Dl_info info;
    char real[PATH_MAX];
    if (!dladdr((void *)own_dir, &info) || !info.dli_fname || !realpath(info.dli_fname, real))
        return -1;
    char *slash = strrchr(real, '/');
    if (!slash) return -1;
    *slash = '\0';
    return snprintf(out, size, "%s", real) < (int)size ? 0 : -1;
}

/* Value of `key` in the build-time config "key=value" lines; "" if absent. */
static void config_value(const char *cfg, const char *key, char *out, size_t size)
{
    out[0] = '\0';
    size_t n = strlen(key);
    for (const char *line = cfg; line && *line; line = strchr(line, '\n'), line += !!line) {
        if (strncmp(line, key, n) == 0 && line[n] == '=') {
            const char *v = line + n + 1, *end = strchr(v, '\n');
            size_t len = end ? (size_t)(end - v) : strlen(v);
            if (len >= size) len = size - 1;
            memcpy(out, v, len);
            out[len] = '\0';
            return;
        }
    }
}

static int read_file(const char *path, char *out, size_t size)
{
    FILE *f = fopen(path, "rb");
    if (!f) return -1;
    size_t n = fread(out, 1, size - 1, f);
    out[n] = '\0';
    fclose(f);
    return 0;
}

static int mkdirs(const char *path)
{
    char tmp[PATH_MAX];
    snprintf(tmp, sizeof tmp, "%s", path);
    for (char *p = tmp + 1; *p; p++) {
        if (*p != '/') continue;
        *p = '\0';
        if (mkdir(tmp, 0700) != 0 && errno != EEXIST) return -1;
        *p = '/';
    }
    return (mkdir(tmp, 0700) == 0 || errno == EEXIST) ? 0 : -1;
}

/* The cache folder: $BIPLANE_FMU_CACHE, $XDG_CACHE_HOME/biplane-cosim, ~/.cache/biplane-cosim,
 * else /tmp/biplane-cosim-<uid>; created if needed. */
static int cache_dir(char *out, size_t size)
{
    const char *env;
    if ((env = getenv("BIPLANE_FMU_CACHE")) && *env)
        snprintf(out, size, "%s", env);
    else if ((env = getenv("XDG_CACHE_HOME")) && *env)
        snprintf(out, size, "%s/biplane-cosim", env);
    else if ((env = getenv("HOME")) && *env)
        snprintf(out, size, "%s/.cache/biplane-cosim", env);
    else
        snprintf(out, size, "/tmp/biplane-cosim-%u", (unsigned)getuid());
    if (mkdirs(out) == 0 && access(out, W_OK) == 0) return 0;
    snprintf(out, size, "/tmp/biplane-cosim-%u", (unsigned)getuid());
    return mkdirs(out) == 0 && access(out, W_OK) == 0 ? 0 : -1;
}

/* Copy `src` to `dst` through a temporary file and rename (a reader never sees half a file). */
static int copy_atomically(const char *src, const char *dst)
{
    char tmp[PATH_MAX + 16];
    snprintf(tmp, sizeof tmp, "%s.XXXXXX", dst);
    int out = mkstemp(tmp), in = open(src, O_RDONLY);
    int ok = out >= 0 && in >= 0;
    char buf[65536];
    ssize_t n;
    while (ok && (n = read(in, buf, sizeof buf)) > 0)
        ok = write(out, buf, (size_t)n) == n;
    if (in >= 0) close(in);
    if (out >= 0) ok = (fchmod(out, 0755) == 0) & (close(out) == 0) & ok;
    if (ok && rename(tmp, dst) == 0) return 0;
    if (out >= 0) unlink(tmp);
    return -1;
}

/* ---- loading: libpython, the interpreter, pythonfmu's library ---- */

/* The install prefix of a libpython path: the part before its last "/lib" folder. */
static void prefix_of(const char *lib, char *out, size_t size)
{
    snprintf(out, size, "%s", lib);
    char *cut = NULL;
    for (char *p = strstr(out, "/lib"); p; p = strstr(p + 1, "/lib"))
        if (p[4] == '/' || p[4] == '\0' || strncmp(p + 4, "64/", 3) == 0) cut = p;
    if (cut) *cut = '\0';
}

static int ensure_python(const char *cfg)
{
    if (dlsym(RTLD_DEFAULT, "Py_IsInitialized") == NULL) {
        char lib[PATH_MAX], home[PATH_MAX];
        const char *env = getenv("BIPLANE_FMU_LIBPYTHON");
        if (env && *env) {
            snprintf(lib, sizeof lib, "%s", env);
            prefix_of(lib, home, sizeof home);
        } else {
            config_value(cfg, "libpython", lib, sizeof lib);
            config_value(cfg, "python_home", home, sizeof home);
        }
        if (!lib[0]) {
            ERROR("no libpython is loaded and none is recorded; set BIPLANE_FMU_LIBPYTHON to a "
                  "libpython3.X.so (CPython 3.10 or newer)");
            return -1;
        }
        if (!dlopen(lib, RTLD_NOW | RTLD_GLOBAL)) {
            ERROR("cannot load libpython '%s' (%s)%s; set BIPLANE_FMU_LIBPYTHON to a "
                  "libpython3.X.so of CPython 3.10 or newer", lib, dlerror(),
                  env && *env ? " named by BIPLANE_FMU_LIBPYTHON" : " recorded at build time");
            return -1;
        }
        int (*is_initialized)(void) = (int (*)(void))dlsym(RTLD_DEFAULT, "Py_IsInitialized");
        const char *(*get_version)(void) = (const char *(*)(void))dlsym(RTLD_DEFAULT,
                                                                      "Py_GetVersion");
        void (*initialize)(int) = (void (*)(int))dlsym(RTLD_DEFAULT, "Py_InitializeEx");
        void *(*save_thread)(void) = (void *(*)(void))dlsym(RTLD_DEFAULT, "PyEval_SaveThread");
        if (!is_initialized || !get_version || !initialize || !save_thread) {
            ERROR("'%s' is not a libpython (no Py_InitializeEx)", lib);
            return -1;
        }
        if (!is_initialized()) {
            int major = 0, minor = 0;
            sscanf(get_version(), "%d.%d", &major, &minor);
            if (major != 3 || minor < 10) {
                ERROR("'%s' is Python %d.%d; the FMU needs CPython 3.10 or newer", lib, major,
                      minor);
                return -1;
            }
            /* Python aborts the process when it cannot find its standard library: check
             * first (a PYTHONHOME set by the user is trusted as it is) */
            const char *old_home = getenv("PYTHONHOME");
            int set_home = !old_home || !*old_home;
            char os_py[PATH_MAX + 64];
            snprintf(os_py, sizeof os_py, "%s/lib/python%d.%d/os.py", home, major, minor);
            if (set_home && access(os_py, R_OK) != 0) {
                ERROR("the standard library of '%s' is not at '%s' (set PYTHONHOME to that "
                      "Python's prefix)", lib, os_py);
                return -1;
            }
            if (set_home) setenv("PYTHONHOME", home, 1);
            initialize(0);            /* 0: leave the host's signal handlers alone */
            if (set_home) unsetenv("PYTHONHOME");
            save_thread();            /* release the GIL: pythonfmu takes it per call */
        }
    }
    return 0;
}

static int ensure_loaded(void)
{
    if (pf.ready) return 0;
    char dir[PATH_MAX], path[PATH_MAX + 64], cfg[8192] = "", name[256], digest[128];
    if (own_dir(dir, sizeof dir) != 0) {
        ERROR("cannot find the folder of the FMU's binary");
        return -1;
    }
    snprintf(path, sizeof path, "%s/biplane_loader.cfg", dir);
    if (read_file(path, cfg, sizeof cfg) != 0) {
        ERROR("cannot read '%s' (%s); rebuild the FMU", path, strerror(errno));
        return -1;
    }
    if (ensure_python(cfg) != 0) return -1;

    config_value(cfg, "pythonfmu", name, sizeof name);
    config_value(cfg, "pythonfmu_digest", digest, sizeof digest);
    char shipped[PATH_MAX + 300], cached[PATH_MAX + 300], cache[PATH_MAX];
    snprintf(shipped, sizeof shipped, "%s/%s", dir, name);
    const char *load = shipped;
    if (digest[0] && cache_dir(cache, sizeof cache) == 0) {
        snprintf(cached, sizeof cached, "%s/pythonfmu-export-%s.so", cache, digest);
        struct stat a, b;
        int have = stat(cached, &a) == 0 && stat(shipped, &b) == 0 && a.st_size == b.st_size;
        if (have || copy_atomically(shipped, cached) == 0) load = cached;
    }
    /* One pythonfmu library per process and build: the first loading registers the exit hook. */
    void *lib = dlopen(load, RTLD_NOW | RTLD_NOLOAD);
    int first = lib == NULL;
    if (first) lib = dlopen(load, RTLD_NOW | RTLD_LOCAL | RTLD_NODELETE);
    if (!lib) {
        ERROR("cannot load pythonfmu's library '%s': %s", load, dlerror());
        return -1;
    }
    void (*finalize)(void) = (void (*)(void))dlsym(lib, "finalizePythonInterpreter");
#define RESOLVE(name, params, args) pf.name = dlsym(lib, #name); if (!pf.name) goto missing;
    PLAIN_FUNCTIONS(RESOLVE)
#define WRESOLVE(name, ret, params) pf.name = dlsym(lib, #name); if (!pf.name) goto missing;
    WRAPPED_FUNCTIONS(WRESOLVE)
    pf.set_interrupt = (void (*)(void))dlsym(RTLD_DEFAULT, "PyErr_SetInterrupt");
    py.resolved = 1;
#define PYRESOLVE(ret, name, params) \
    if (!(*(void **)&py.name = dlsym(RTLD_DEFAULT, #name))) py.resolved = -1;
    PY_FUNCTIONS(PYRESOLVE)
    if (!(py.none = dlsym(RTLD_DEFAULT, "_Py_NoneStruct"))) py.resolved = -1;
    if (!(py.keyboard_interrupt = dlsym(RTLD_DEFAULT, "PyExc_KeyboardInterrupt")))
        py.resolved = -1;
    if (!(*(void **)&py.call = dlsym(RTLD_DEFAULT, "PyObject_Vectorcall")))
        py.call = py.PyObject_VectorcallDict;
    if (first && finalize) {
        extern int __cxa_atexit(void (*)(void *), void *, void *);
        /* no DSO handle: runs at exit only, never when this loader is unloaded */
        __cxa_atexit((void (*)(void *))finalize, NULL, NULL);
    }
    pf.ready = 1;
    return 0;
missing:
    ERROR("'%s' is not pythonfmu's FMI 2.0 library (a function is missing)", load);
    return -1;
}

/* ---- logging ---- */

static void forward_log(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String message, ...)
{
    Instance *i = env;
    if (!i) return;
    if (status >= fmi2Error) i->call_error = 1;
    if (category && strcmp(category, BIPLANE_INTERRUPT_CATEGORY) == 0) i->interrupt = 1;
    if (!i->host || !i->host->logger) return;
    if (status < fmi2Warning && !i->host_logging) return;
    size_t n = strlen(message ? message : ""), k = 0;
    char *text = malloc(2 * n + 1);
    if (!text) return;
    for (const char *p = message ? message : ""; *p; p++) {   /* a format string: % -> %% */
        if (*p == '%') text[k++] = '%';
        text[k++] = *p;
    }
    text[k] = '\0';
    i->host->logger(i->host->componentEnvironment, name, status, category ? category : "",
                    text);
    free(text);
}

static void report(const fmi2CallbackFunctions *f, fmi2String name, fmi2Status status,
                   const char *message)
{
    fprintf(stderr, "[biplane FMU loader] %s: %s\n", name ? name : "?", message);
    if (f && f->logger)
        f->logger(f->componentEnvironment, name, status, "", "%s", message);
}

/* ---- resource location ---- */

static int hex(char c)
{
    return c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10
         : c >= 'A' && c <= 'F' ? c - 'A' + 10 : -1;
}

/* A plain path from the host's resource location (file:///p, file:/p, file://localhost/p, or a
 * path), fully percent-decoded; else the resources folder beside this binary. */
static void resources_path(fmi2String location, char *out, size_t size)
{
    const char *p = location ? location : "";
    if (strncmp(p, "file:", 5) == 0) {
        p += 5;
        if (strncmp(p, "//localhost/", 12) == 0) p += 11;
        else if (strncmp(p, "///", 3) == 0) p += 2;
        else if (strncmp(p, "//", 2) == 0) p = "";     /* another host: not a local file */
    }
    size_t k = 0;
    for (; *p && k + 1 < size; p++) {
        if (*p == '%' && hex(p[1]) >= 0 && hex(p[2]) >= 0) {
            out[k++] = (char)(hex(p[1]) * 16 + hex(p[2]));
            p += 2;
        } else {
            out[k++] = *p;
        }
    }
    while (k > 1 && out[k - 1] == '/') k--;
    out[k] = '\0';
    struct stat st;
    if (out[0] == '/' && stat(out, &st) == 0 && S_ISDIR(st.st_mode)) return;
    char dir[PATH_MAX];
    if (own_dir(dir, sizeof dir) == 0) snprintf(out, size, "%s/../../resources", dir);
}

/* pythonfmu rewrites "%20" to a space and drops "file://" in what it is given: a path holding
 * either is replaced by a symbolic link in the cache folder, named by a hash of the path. */
static void pythonfmu_safe(char *path, size_t size)
{
    if (!strstr(path, "%20") && !strstr(path, "file://")) return;
    char cache[PATH_MAX], link[PATH_MAX + 64], tmp[PATH_MAX + 80];
    if (cache_dir(cache, sizeof cache) != 0) return;
    unsigned long long h = 1469598103934665603ull;        /* FNV-1a */
    for (const char *p = path; *p; p++) h = (h ^ (unsigned char)*p) * 1099511628211ull;
    snprintf(link, sizeof link, "%s/resources-%016llx", cache, h);
    snprintf(tmp, sizeof tmp, "%s.%d", link, (int)getpid());
    unlink(tmp);
    if (symlink(path, tmp) == 0 && rename(tmp, link) == 0 && !strstr(link, "%20"))
        snprintf(path, size, "%s", link);
}

/* ---- what the slave said during a call ---- */

static void begin(Instance *i)
{
    i->call_error = 0;
    i->interrupt = 0;
}

/* The status of the call that returned `s`: fmi2Error if the slave logged an error during it.
 * A KeyboardInterrupt the slave kept is raised again in the host's Python, now that the call is
 * over (PyErr_SetInterrupt needs no GIL). */
static fmi2Status finish(Instance *i, fmi2Status s)
{
    if (s == fmi2Fatal) i->dead = 1;
    if (i->call_error && s < fmi2Error) s = fmi2Error;
    i->call_error = 0;
    if (i->interrupt) {
        i->interrupt = 0;
        if (pf.set_interrupt) pf.set_interrupt();
    }
    return s;
}

/* ---- the fast path: the slave's own methods, called without pythonfmu (item 8) ---- */

static int python_usable(void)
{
    return py.resolved == 1 && py.Py_IsInitialized();
}

/* The interned names (GIL held); 0 when made. */
static int make_names(void)
{
    if (py.named) return 0;
#define NAME(field, text) if (!(py.field = py.PyUnicode_InternFromString(text))) return -1;
    NAME(set_real, "set_real") NAME(get_real, "get_real") NAME(do_step, "do_step")
    NAME(msg, "msg") NAME(category, "category") NAME(status, "status")
    NAME(get_log_queue, "_get_log_queue") NAME(take_published, "take_published")
    NAME(status_module, "biplane_fmu_support.status")
    NAME(fast_path_calls, "_fast_path_calls")
    py.named = 1;
    return 0;
}

static void decref(PyObj *o)
{
    if (o) py.Py_DecRef(o);
}

/* Forget the slave and its log queue (GIL held). */
static void release_slave(Instance *i)
{
    decref(i->slave);
    decref(i->log_queue);
    decref(i->f_set_real);
    decref(i->f_get_real);
    decref(i->f_do_step);
    i->slave = i->log_queue = i->f_set_real = i->f_get_real = i->f_do_step = NULL;
}

/* ... taking the GIL; with the cached value-reference lists too if `all`. */
static void drop_slave(Instance *i, int all)
{
    int lists = all && (i->set_vrs.list || i->get_vrs.list);
    if ((i->slave || lists) && python_usable()) {
        int g = py.PyGILState_Ensure();
        release_slave(i);
        if (lists) {
            decref(i->set_vrs.list);
            decref(i->get_vrs.list);
        }
        py.PyGILState_Release(g);
    }
    i->slave = i->log_queue = i->f_set_real = i->f_get_real = i->f_do_step = NULL;
    if (all) {
        free(i->set_vrs.vr);
        free(i->get_vrs.vr);
        memset(&i->set_vrs, 0, sizeof i->set_vrs);
        memset(&i->get_vrs, 0, sizeof i->get_vrs);
    }
}

/* Clear a Python error of the loader's own calls into Python (GIL held). They run Python code
 * (take_published, _fast_path_calls), where a SIGINT that arrives meanwhile, or the one finish()
 * is about to raise again, can go off as a KeyboardInterrupt: that one is noted, so that
 * finish() passes it on to the host, not lost. */
static void clear_error(Instance *i)
{
    if (!py.PyErr_Occurred()) return;
    if (py.PyErr_ExceptionMatches(*py.keyboard_interrupt)) i->interrupt = 1;
    py.PyErr_Clear();
}

/* The callables of the fast path (GIL held; new references, 0 when all three are there): the
 * slave's _fast_path_calls() (set_real, get_real, do_step bound to it), else its bound methods
 * of those names. */
static int slave_calls(Instance *i, PyObj *slave, PyObj **set, PyObj **get, PyObj **step)
{
    PyObj *calls = py.PyObject_VectorcallMethod(py.fast_path_calls, &slave, 1, NULL);
    if (calls && py.PyTuple_Size(calls) == 3) {
        *set = py.PyTuple_GetItem(calls, 0);
        *get = py.PyTuple_GetItem(calls, 1);
        *step = py.PyTuple_GetItem(calls, 2);
        py.Py_IncRef(*set);
        py.Py_IncRef(*get);
        py.Py_IncRef(*step);
    } else {
        clear_error(i);
        *set = py.PyObject_GetAttr(slave, py.set_real);
        *get = *set ? py.PyObject_GetAttr(slave, py.get_real) : NULL;
        *step = *get ? py.PyObject_GetAttr(slave, py.do_step) : NULL;
    }
    decref(calls);
    return *set && *get && *step ? 0 : -1;
}

/* Right after the announcement: the slave that made it (biplane_fmu_support.status
 * take_published, which forgets it there), kept if `keep`. An FMU whose support package does not
 * publish (or any failure here) leaves the fast path off: pythonfmu does every call. */
static void take_slave(Instance *i, int keep)
{
    if (!python_usable()) return;
    int g = py.PyGILState_Ensure();
    PyObj *module = NULL, *take = NULL, *slave = NULL, *queue = NULL, *set = NULL, *get = NULL,
          *step = NULL;
    if (make_names() == 0 && (module = py.PyImport_GetModule(py.status_module))
        && (take = py.PyObject_GetAttr(module, py.take_published))
        && (slave = py.PyObject_CallObject(take, NULL)) && slave != py.none && keep
        && (queue = py.PyObject_VectorcallMethod(py.get_log_queue, &slave, 1, NULL))
        && py.PyList_Size(queue) >= 0 && slave_calls(i, slave, &set, &get, &step) == 0) {
        i->slave = slave;
        i->log_queue = queue;
        i->f_set_real = set;
        i->f_get_real = get;
        i->f_do_step = step;
        slave = queue = set = get = step = NULL;
    }
    clear_error(i);
    decref(set);
    decref(get);
    decref(step);
    decref(queue);
    decref(slave);
    decref(take);
    decref(module);
    py.PyGILState_Release(g);
}

/* pythonfmu's clearLogBuffer (GIL held): every message in the slave's log queue, in order, to
 * forward_log with the instance name, its status and its category (None or "": none); the
 * queue emptied. */
static void drain_log(Instance *i)
{
    ssize_t n = py.PyList_Size(i->log_queue);
    for (ssize_t k = 0; k < n; k++) {
        PyObj *item = py.PyList_GetItem(i->log_queue, k);
        PyObj *msg = item ? py.PyObject_GetAttr(item, py.msg) : NULL;
        PyObj *category = item ? py.PyObject_GetAttr(item, py.category) : NULL;
        PyObj *status = item ? py.PyObject_GetAttr(item, py.status) : NULL;
        long s = status ? py.PyLong_AsLong(status) : fmi2Error;
        const char *text = msg ? py.PyUnicode_AsUTF8(msg) : NULL;
        const char *cat = category && category != py.none ? py.PyUnicode_AsUTF8(category) : NULL;
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        forward_log(i, i->name, (fmi2Status)s, cat && *cat ? cat : NULL,
                    text ? text : "(a log message that is not text)");
        decref(msg);
        decref(category);
        decref(status);
    }
    if (n > 0) py.PyList_SetSlice(i->log_queue, 0, n, NULL);
    if (py.PyErr_Occurred()) py.PyErr_Clear();
}

/* A Python exception from the slave's method `what` (GIL held): as pythonfmu, the messages
 * queued are passed on, then "Fatal py exception encountered: <what>\n<repr>" with status
 * fmi2Fatal; the exception is cleared and the slave forgotten. The caller frees pythonfmu's
 * instance (its Python objects go, as pythonfmu's own handling does) and returns fmi2Fatal. */
static void fast_fatal(Instance *i, const char *what, const char *no_exception)
{
    PyObj *type = NULL, *value = NULL, *tb = NULL;
    int raised = py.PyErr_Occurred() != NULL;
    py.PyErr_Fetch(&type, &value, &tb);
    PyObj *repr = value ? py.PyObject_Repr(value) : NULL;
    const char *detail = repr ? py.PyUnicode_AsUTF8(repr) : NULL;
    if (!detail) detail = raised || !no_exception ? "unknown error" : no_exception;
    size_t size = strlen(what) + strlen(detail) + 64;
    char *text = malloc(size);
    if (text) snprintf(text, size, "Fatal py exception encountered: %s\n%s", what, detail);
    decref(repr);
    decref(type);
    decref(value);
    decref(tb);
    if (py.PyErr_Occurred()) py.PyErr_Clear();
    drain_log(i);
    forward_log(i, i->name, fmi2Fatal, NULL, text ? text : what);
    free(text);
    release_slave(i);
}

/* The list of value references `vr` for the slave (GIL held; borrowed, kept in `c` while the
 * host passes the same references): ints as pythonfmu makes them (Py_BuildValue("i"): the
 * reference as a C int). NULL on failure (pythonfmu then does the call). */
static PyObj *vr_list(struct VrList *c, const fmi2ValueReference vr[], size_t n)
{
    if (c->list && c->n == n && (n == 0 || memcmp(c->vr, vr, n * sizeof *vr) == 0))
        return c->list;
    fmi2ValueReference *copy = malloc(n ? n * sizeof *vr : 1);
    PyObj *list = copy ? py.PyList_New((ssize_t)n) : NULL;
    for (size_t k = 0; list && k < n; k++) {
        PyObj *x = py.PyLong_FromLong((int)vr[k]);
        if (!x) {
            py.Py_DecRef(list);
            list = NULL;
        } else {
            py.PyList_SetItem(list, (ssize_t)k, x);
        }
    }
    if (!list) {
        free(copy);
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        return NULL;
    }
    if (n) memcpy(copy, vr, n * sizeof *vr);
    decref(c->list);
    free(c->vr);
    c->list = list;
    c->vr = copy;
    c->n = n;
    return list;
}

/* A list of new floats, as pythonfmu's Py_BuildValue("d") per element (GIL held). */
static PyObj *float_list(const fmi2Real v[], size_t n)
{
    PyObj *list = py.PyList_New((ssize_t)n);
    for (size_t k = 0; list && k < n; k++) {
        PyObj *x = py.PyFloat_FromDouble(v[k]);
        if (!x) {
            py.Py_DecRef(list);
            list = NULL;
        } else {
            py.PyList_SetItem(list, (ssize_t)k, x);
        }
    }
    if (!list && py.PyErr_Occurred()) py.PyErr_Clear();
    return list;
}

/* After a fast call that ended in fmi2Fatal (GIL released): pythonfmu's instance goes too. */
static fmi2Status fast_done(Instance *i, fmi2Status s)
{
    if (s == fmi2Fatal) pf.fmi2FreeInstance(i->real);
    return s;
}

/* Python's PY_VECTORCALL_ARGUMENTS_OFFSET: the callee may use args[-1] (a bound method puts its
 * self there instead of copying the arguments). */
#define ARGUMENTS_OFFSET ((size_t)1 << (8 * sizeof(size_t) - 1))

/* The three calls; each returns 0 when it could not even start (pythonfmu then does it). */
static int fast_set_real(Instance *i, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2Real v[], fmi2Status *out)
{
    int g = py.PyGILState_Ensure();
    PyObj *vrs = vr_list(&i->set_vrs, vr, nvr), *values = vrs ? float_list(v, nvr) : NULL;
    if (!values) {
        py.PyGILState_Release(g);
        return 0;
    }
    PyObj *args[3] = {NULL, vrs, values};      /* args[0]: free for the bound method's self */
    PyObj *r = py.call(i->f_set_real, args + 1, 2 | ARGUMENTS_OFFSET, NULL);
    py.Py_DecRef(values);
    fmi2Status s = fmi2OK;
    if (r) {
        py.Py_DecRef(r);
        drain_log(i);
    } else {
        fast_fatal(i, "[setReal] PyObject_CallMethod", NULL);
        s = fmi2Fatal;
    }
    py.PyGILState_Release(g);
    *out = fast_done(i, s);
    return 1;
}

static int fast_get_real(Instance *i, const fmi2ValueReference vr[], size_t nvr, fmi2Real v[],
                         fmi2Status *out)
{
    int g = py.PyGILState_Ensure();
    PyObj *vrs = vr_list(&i->get_vrs, vr, nvr);
    if (!vrs) {
        py.PyGILState_Release(g);
        return 0;
    }
    PyObj *args[2] = {NULL, vrs};
    PyObj *r = py.call(i->f_get_real, args + 1, 1 | ARGUMENTS_OFFSET, NULL);
    int ok = r && py.PyList_Size(r) >= (ssize_t)nvr;
    for (size_t k = 0; ok && k < nvr; k++) {
        v[k] = py.PyFloat_AsDouble(py.PyList_GetItem(r, (ssize_t)k));
        if (v[k] == -1.0 && py.PyErr_Occurred()) ok = 0;
    }
    decref(r);
    fmi2Status s = fmi2OK;
    if (ok) {
        drain_log(i);
    } else {
        fast_fatal(i, "[getReal] PyObject_CallMethod", "get_real did not return a list of "
                   "numbers, one per value reference");
        s = fmi2Fatal;
    }
    py.PyGILState_Release(g);
    *out = fast_done(i, s);
    return 1;
}

static int fast_do_step(Instance *i, fmi2Real t, fmi2Real h, fmi2Status *out)
{
    int g = py.PyGILState_Ensure();
    PyObj *args[3] = {NULL, py.PyFloat_FromDouble(t), py.PyFloat_FromDouble(h)};
    if (!args[1] || !args[2]) {
        decref(args[1]);
        decref(args[2]);
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        py.PyGILState_Release(g);
        return 0;
    }
    PyObj *r = py.call(i->f_do_step, args + 1, 2 | ARGUMENTS_OFFSET, NULL);
    py.Py_DecRef(args[1]);
    py.Py_DecRef(args[2]);
    fmi2Status s;
    if (r) {
        /* pythonfmu: static_cast<bool>(PyObject_IsTrue(f)), so a failing truth test is true */
        int ok = py.PyObject_IsTrue(r);
        if (ok < 0) py.PyErr_Clear();
        py.Py_DecRef(r);
        drain_log(i);
        s = ok ? fmi2OK : fmi2Discard;       /* pythonfmu's fmi2DoStep: false is Discard */
    } else {
        fast_fatal(i, "[doStep] PyObject_CallMethod", NULL);
        s = fmi2Fatal;
    }
    py.PyGILState_Release(g);
    *out = fast_done(i, s);
    return 1;
}

/* The loader's first call to a new slave: the host's GUID (the slave refuses another FMU's).
 * The slave then publishes itself for the fast path; it is taken before finish(), which raises
 * a KeyboardInterrupt the slave passed on again in the host: raised first, the interrupt would
 * go off inside take_published (Python) and be cleared there with the call's error. */
static fmi2Status announce(Instance *i)
{
    fmi2ValueReference vr = BIPLANE_STATUS_VR;
    fmi2String guid = i->guid;
    begin(i);
    fmi2Status s = pf.fmi2SetString(i->real, &vr, 1, &guid);
    if (s != fmi2Fatal && !i->dead)
        take_slave(i, s <= fmi2Warning && !i->call_error && !i->no_fast_path);
    return finish(i, s);
}

/* ---- the FMI functions ---- */

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String location, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    if (type != fmi2CoSimulation) {
        report(functions, name, fmi2Error, "this FMU supports co-simulation only");
        return NULL;
    }
    pthread_mutex_lock(&load_lock);
    int loaded = ensure_loaded();
    pthread_mutex_unlock(&load_lock);
    if (loaded != 0) {
        report(functions, name, fmi2Fatal, load_error);
        return NULL;
    }
    Instance *i = calloc(1, sizeof *i);
    if (!i) return NULL;
    i->host = functions;
    i->host_logging = loggingOn;
    if (functions) i->callbacks = *functions;
    i->callbacks.logger = forward_log;
    i->callbacks.componentEnvironment = i;
    char resources[PATH_MAX];
    resources_path(location, resources, sizeof resources);
    pythonfmu_safe(resources, sizeof resources);
    i->guid = strdup(guid ? guid : "");
    i->name = strdup(name ? name : "");
    const char *off = getenv("BIPLANE_FMU_NO_FAST_PATH");
    i->no_fast_path = off && *off && strcmp(off, "0") != 0;
    i->last_successful_time = NAN;     /* as pythonfmu's, until the first step */
    i->real = i->guid && i->name ? pf.fmi2Instantiate(name, type, guid, resources, &i->callbacks, visible,
                                           fmi2True) : NULL;
    if (!i->real || announce(i) > fmi2Warning) {
        drop_slave(i, 1);
        if (i->real && !i->dead) pf.fmi2FreeInstance(i->real);
        free(i->guid);
        free(i->name);
        free(i);
        return NULL;
    }
    return i;
}

EXPORT void fmi2FreeInstance(fmi2Component c)
{
    Instance *i = c;
    if (!i) return;
    drop_slave(i, 1);        /* first: the slave then goes with pythonfmu's instance, as before */
    if (!i->dead) pf.fmi2FreeInstance(i->real);
    free(i->guid);
    free(i->name);
    free(i);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                      const fmi2String categories[])
{
    (void)n; (void)categories;      /* the FMUs declare no log categories */
    Instance *i = c;
    if (!i) return fmi2Error;
    i->host_logging = on;
    return fmi2OK;
}

static fmi2Status refused(Instance *i, const char *function)
{
    char text[160];
    snprintf(text, sizeof text, "%s refused: the instance returned fmi2Fatal before", function);
    if (i) report(i->host, "", fmi2Error, text);
    return fmi2Error;
}

/* The slave's own status (0 OK .. 3 Error) when it is worse than `s`. */
static fmi2Status with_slave_status(Instance *i, fmi2Status s)
{
    if (s >= fmi2Error) return s;
    fmi2ValueReference vr = BIPLANE_STATUS_VR;
    fmi2Integer status = 0;
    if (pf.fmi2GetInteger(i->real, &vr, 1, &status) == fmi2OK && status > (int)s
        && status <= fmi2Error)
        return (fmi2Status)status;
    return s;
}

#define GUARD(i) do { if (!(i) || (i)->dead) return refused(i, __func__); } while (0)

#define FORWARD(name, params, args) \
    EXPORT fmi2Status name params \
    { Instance *i = c; GUARD(i); begin(i); return finish(i, pf.name args); }
PLAIN_FUNCTIONS(FORWARD)

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Instance *i = c;
    GUARD(i);
    begin(i);
    return finish(i, with_slave_status(i, pf.fmi2EnterInitializationMode(i->real)));
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *i = c;
    GUARD(i);
    begin(i);
    return finish(i, with_slave_status(i, pf.fmi2ExitInitializationMode(i->real)));
}

EXPORT fmi2Status fmi2SetReal(fmi2Component c, VR, const fmi2Real v[])
{
    Instance *i = c;
    GUARD(i);
    begin(i);
    fmi2Status s;
    if (!i->slave || !fast_set_real(i, vr, nvr, v, &s)) s = pf.fmi2SetReal(i->real, vr, nvr, v);
    return finish(i, s == fmi2OK ? s : with_slave_status(i, s));
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, VR, fmi2Real v[])
{
    Instance *i = c;
    GUARD(i);
    begin(i);
    fmi2Status s;
    if (!i->slave || !fast_get_real(i, vr, nvr, v, &s)) s = pf.fmi2GetReal(i->real, vr, nvr, v);
    return finish(i, s);
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior)
{
    Instance *i = c;
    GUARD(i);
    begin(i);
    fmi2Status s;
    if (i->slave && fast_do_step(i, t, h, &s)) i->stepped_fast = 1;
    else s = pf.fmi2DoStep(i->real, t, h, noPrior);
    /* what pythonfmu's fmi2DoStep keeps for the status inquiries below */
    if (s == fmi2OK) {
        i->last_successful_time = t + h;
    } else if (s == fmi2Discard) {
        i->last_successful_time = t;
        i->wants_to_terminate = 1;
    }
    return finish(i, s == fmi2OK ? s : with_slave_status(i, s));
}

/* pythonfmu answers these two from what its fmi2DoStep kept: after a step of the fast path,
 * the loader does, the same way. */
EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
{
    Instance *i = c;
    GUARD(i);
    begin(i);
    if (i->stepped_fast && k == fmi2LastSuccessfulTime) {
        *v = i->last_successful_time;
        return finish(i, fmi2OK);
    }
    return finish(i, pf.fmi2GetRealStatus(i->real, k, v));
}

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v)
{
    Instance *i = c;
    GUARD(i);
    begin(i);
    if (i->stepped_fast && k == fmi2Terminated) {
        *v = i->wants_to_terminate ? fmi2True : 0;
        return finish(i, fmi2OK);
    }
    return finish(i, pf.fmi2GetBooleanStatus(i->real, k, v));
}

/* pythonfmu makes a new Python instance: it gets the GUID again. */
EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *i = c;
    GUARD(i);
    drop_slave(i, 0);        /* the old Python instance goes inside pythonfmu's reset, as before */
    begin(i);
    fmi2Status s = finish(i, pf.fmi2Reset(i->real));
    return s > fmi2Warning || i->dead ? s : announce(i);
}

/* The slave cannot refuse the bytes itself (pythonfmu calls a class method): it reports a
 * rejection when asked for its status next. A rejected state is freed, the host gets none. */
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                          fmi2FMUstate *s)
{
    Instance *i = c;
    GUARD(i);
    begin(i);
    fmi2Status st = pf.fmi2DeSerializeFMUstate(i->real, b, n, s);
    if (st <= fmi2Warning) {
        fmi2ValueReference vr = BIPLANE_STATUS_VR;
        fmi2Integer status = 0;
        if (pf.fmi2GetInteger(i->real, &vr, 1, &status) > fmi2Warning || i->call_error) {
            pf.fmi2FreeFMUstate(i->real, s);
            *s = NULL;
            st = fmi2Error;
        }
    }
    return finish(i, st);
}
