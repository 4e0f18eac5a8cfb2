/*
 * python_slave.c - the part of every biplane FMU binary that does not depend on the FMI version:
 * finding and starting a CPython, making the Python slave and calling it, passing its log queue
 * on, teardown. It is not compiled alone: each FMI front end includes it, once per binary
 * (biplane_fmu.c for FMI 2.0, biplane_fmu3.c for FMI 3.0), so the code is written once and each
 * FMU's library stays one translation unit with nothing exported but its FMI functions.
 * docs/fmu-loader.md has the design.
 *
 *  1. Python. In a Python host the host's interpreter is used. Otherwise
 *     $BIPLANE_FMU_LIBPYTHON when it is set (and nothing else then), else the first CPython
 *     3.10+ of: the one recorded at build time (biplane_loader.cfg); the python3 on PATH
 *     (asked for its library and prefix); libpython3.X.so.1.0 through the system loader, X
 *     from the newest. It is loaded globally and initialised without signal
 *     handlers, the GIL released; it is never finalised. One log line at instantiation says
 *     which was taken; when none works, the error names everything tried.
 *  2. Teardown. No function touches Python once the interpreter is finalised or finalising
 *     (hosts that free late: a C++ static destructor, an atexit handler after Py_Finalize);
 *     freeing an instance then frees the binary's own memory only. Nothing of this library is
 *     registered with Python or the C runtime, so a host may unload it at any time.
 *  3. Errors. Messages of status Warning and worse always reach the host's logger, the others
 *     only with logging on. A call during which the slave logged a message of status Error or
 *     worse returns Error; after the calls that can leave the slave in error without logging
 *     (entering and exiting initialisation, a step that did not return OK, reading a state's
 *     bytes) the slave's status is asked. A Python exception escaping a call is Fatal: the
 *     slave is dropped and every later call refused.
 *  4. Ctrl-C. The slave keeps a KeyboardInterrupt that arrives during a call and logs a
 *     message of the category biplaneInterrupt; when the call has returned, the binary raises
 *     it again with PyErr_SetInterrupt(), so the host's Python sees it outside the FMU.
 *
 * Python's C API is resolved with dlsym in the process (no Python.h at build time; functions
 * only, since object layouts differ between versions).
 *
 * What the front end defines before including this file:
 *   Status, with ST_OK, ST_WARNING, ST_DISCARD, ST_ERROR, ST_FATAL (0 .. 4 in both versions);
 *   ValueRef (the value-reference type); BoolValue (what a Boolean array holds: int in FMI 2.0,
 *   bool in FMI 3.0); struct Host (the host's logger as the instance keeps it); INSTANCE_EXTRA
 *   (its own fields of an instance, may be empty); FATAL_NAME ("fmi2Fatal"); BINDING_FUNCTION
 *   (the function of biplane_fmu_support.binding that makes a slave); and, after the include,
 *   host_log() (one message to the host's logger, as its FMI version passes it).
 */
#ifndef _GNU_SOURCE
#error "the front end defines _GNU_SOURCE before any #include (dladdr, dl_iterate_phdr)"
#endif
#include <dlfcn.h>
#include <errno.h>
#include <limits.h>
#include <link.h>
#include <math.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#define EXPORT __attribute__((visibility("default")))
#define VR const ValueRef vr[], size_t nvr

struct Host;
static void host_log(const struct Host *host, const char *name, Status status,
                     const char *category, const char *message);

/* Log category of the slave's "a KeyboardInterrupt arrived during this call"
 * (fmus/biplane_fmu_support/interrupts.py INTERRUPT_CATEGORY). */
#define INTERRUPT_CATEGORY "biplaneInterrupt"
#define MIN_MINOR 10            /* CPython 3.10 or newer */
#define NEWEST_MINOR 20         /* the standard names tried go down from 3.20 */

/* The callables binding.instantiate returns, in the order of binding.CALLS. */
enum { C_SETUP, C_ENTER, C_EXIT, C_TERMINATE, C_DO_STEP, C_SET_REAL, C_GET_REAL, C_SET_INTEGER,
       C_GET_INTEGER, C_SET_BOOLEAN, C_GET_BOOLEAN, C_SET_STRING, C_GET_STRING, C_GET_STATE,
       C_SET_STATE, C_TO_BYTES, C_FROM_BYTES, C_STATUS, N_CALLS };
/* What each is called in messages (pythonfmu's names, which hosts and tests know). */
static const char *const CALL_NAMES[N_CALLS] = {
    "[setupExperiment]", "[enterInitializationMode]", "[exitInitializationMode]",
    "[terminate]", "[doStep]", "[setReal]", "[getReal]", "[setInteger]", "[getInteger]",
    "[setBoolean]", "[getBoolean]", "[setString]", "[getString]", "[_get_fmu_state]",
    "[_set_fmu_state]", "[SerializeFMUstate]", "[DeSerializeFMUstate]", "[status]"};

/* ---- Python's C API, resolved in the process ---- */
typedef void PyObj;
#define PY_FUNCTIONS(X) \
    X(int, PyGILState_Ensure, (void)) \
    X(void, PyGILState_Release, (int)) \
    X(int, Py_IsInitialized, (void)) \
    X(void, Py_IncRef, (PyObj *)) \
    X(void, Py_DecRef, (PyObj *)) \
    X(PyObj *, PyUnicode_FromString, (const char *)) \
    X(PyObj *, PyUnicode_InternFromString, (const char *)) \
    X(const char *, PyUnicode_AsUTF8, (PyObj *)) \
    X(PyObj *, PyImport_ImportModule, (const char *)) \
    X(PyObj *, PySys_GetObject, (const char *)) \
    X(PyObj *, PyObject_GetAttr, (PyObj *, PyObj *)) \
    X(PyObj *, PyObject_GetAttrString, (PyObj *, const char *)) \
    X(PyObj *, PyObject_VectorcallDict, (PyObj *, PyObj *const *, size_t, PyObj *)) \
    X(PyObj *, PyObject_Repr, (PyObj *)) \
    X(int, PyObject_IsTrue, (PyObj *)) \
    X(PyObj *, PyList_New, (ssize_t)) \
    X(int, PyList_SetItem, (PyObj *, ssize_t, PyObj *)) \
    X(PyObj *, PyList_GetItem, (PyObj *, ssize_t)) \
    X(int, PyList_Insert, (PyObj *, ssize_t, PyObj *)) \
    X(ssize_t, PyList_Size, (PyObj *)) \
    X(int, PyList_SetSlice, (PyObj *, ssize_t, ssize_t, PyObj *)) \
    X(PyObj *, PyTuple_GetItem, (PyObj *, ssize_t)) \
    X(ssize_t, PyTuple_Size, (PyObj *)) \
    X(PyObj *, PyFloat_FromDouble, (double)) \
    X(double, PyFloat_AsDouble, (PyObj *)) \
    X(PyObj *, PyLong_FromLong, (long)) \
    X(long, PyLong_AsLong, (PyObj *)) \
    X(PyObj *, PyBool_FromLong, (long)) \
    X(PyObj *, PyBytes_FromStringAndSize, (const char *, ssize_t)) \
    X(int, PyBytes_AsStringAndSize, (PyObj *, char **, ssize_t *)) \
    X(PyObj *, PyErr_Occurred, (void)) \
    X(int, PyErr_ExceptionMatches, (PyObj *)) \
    X(void, PyErr_Fetch, (PyObj **, PyObj **, PyObj **)) \
    X(void, PyErr_Clear, (void)) \
    X(void, PyErr_SetInterrupt, (void))

static struct {
#define PYPOINTER(ret, name, params) ret (*name) params;
    PY_FUNCTIONS(PYPOINTER)
    /* PyObject_Vectorcall (a function from 3.11 on), else PyObject_VectorcallDict */
    PyObj *(*call)(PyObj *, PyObj *const *, size_t, PyObj *);
    int (*finalizing)(void);        /* Py_IsFinalizing (3.13+) or _Py_IsFinalizing; may be NULL */
    PyObj *none;
    PyObj **keyboard_interrupt;     /* &PyExc_KeyboardInterrupt */
    PyObj *msg, *category, *status; /* interned names, made once (under the GIL) */
    int ready;
    char version[64];               /* "3.11.7", for the log line */
    char origin[PATH_MAX + 160];    /* which Python was taken, and where it was found */
} py;

/* PyTuple_Check is a macro: a tuple is what PyTuple_Size answers for without an error. */
static int is_tuple(PyObj *o)
{
    ssize_t n = py.PyTuple_Size(o);
    if (n < 0) py.PyErr_Clear();
    return n >= 0;
}

static pthread_mutex_t load_lock = PTHREAD_MUTEX_INITIALIZER;
static char load_error[8192];

/* ---- one instance as the host sees it ---- */
struct VrList { PyObj *list; ValueRef *vr; size_t n; };
typedef struct {
    struct Host host;       /* the host's logger (the front end's) */
    int host_logging;       /* the host's loggingOn */
    int dead;               /* a call returned ST_FATAL: the slave is gone */
    int call_error;         /* the slave logged a message of status Error or worse in this call */
    int interrupt;          /* ... or said that a KeyboardInterrupt arrived during it */
    char *name, *guid, *resources, *identifier;
    int visible;
    PyObj *slave, *log_queue, *calls[N_CALLS];   /* strong references; NULL when dropped */
    PyObj *strings;         /* the list of the last String getter (its texts are handed out) */
    struct VrList set_vrs, get_vrs;   /* value-reference lists of the Real setter / getter */
    double last_successful_time;      /* as pythonfmu's, until the first step: NaN */
    int wants_to_terminate;           /* a step was discarded */
    INSTANCE_EXTRA                    /* the front end's own fields */
} Instance;

/* ---- small helpers ---- */

/* The folder of this library (.../binaries/linux64) and its file name without ".so". */
static int own_path(char *dir, size_t size, char *stem, size_t stem_size)
{
    Dl_info info;
    char real[PATH_MAX];
    if (!dladdr((void *)own_path, &info) || !info.dli_fname || !realpath(info.dli_fname, real))
        return -1;
    char *slash = strrchr(real, '/');
    if (!slash) return -1;
    *slash = '\0';
    if (stem) {
        snprintf(stem, stem_size, "%s", slash + 1);
        char *dot = strstr(stem, ".so");
        if (dot) *dot = '\0';
    }
    return snprintf(dir, size, "%s", real) < (int)size ? 0 : -1;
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

static void read_file(const char *path, char *out, size_t size)
{
    out[0] = '\0';
    FILE *f = fopen(path, "rb");
    if (!f) return;
    size_t n = fread(out, 1, size - 1, f);
    out[n] = '\0';
    fclose(f);
}

/* Append one "what: result" entry to the list of what the Python search tried. */
static void tried(const char *fmt, ...)
{
    size_t n = strlen(load_error);
    if (n + 8 >= sizeof load_error) return;
    if (n) n += (size_t)snprintf(load_error + n, sizeof load_error - n, "; ");
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(load_error + n, sizeof load_error - n, fmt, ap);
    va_end(ap);
}

/* ---- 1. finding a Python ---- */

/* The install prefix of a libpython path: the part before its last "/lib" folder. */
static void prefix_of(const char *lib, char *out, size_t size)
{
    snprintf(out, size, "%s", lib);
    char *cut = NULL;
    for (char *p = strstr(out, "/lib"); p; p = strstr(p + 1, "/lib"))
        if (p[4] == '/' || p[4] == '\0' || strncmp(p + 4, "64/", 3) == 0) cut = p;
    if (cut) *cut = '\0';
}

/* "3.11.7 (main, ...)" -> major, minor and "3.11.7". */
static void parse_version(const char *text, int *major, int *minor, char *out, size_t size)
{
    *major = *minor = 0;
    sscanf(text, "%d.%d", major, minor);
    snprintf(out, size, "%s", text);
    char *space = strchr(out, ' ');
    if (space) *space = '\0';
}

/* Resolve the API from `handle` (RTLD_DEFAULT: the process); 0 when every function is there. */
static int resolve(void *handle)
{
#define PYRESOLVE(ret, name, params) *(void **)&py.name = dlsym(handle, #name);
    PY_FUNCTIONS(PYRESOLVE)
#define PYCHECK(ret, name, params) if (!py.name) return -1;
    PY_FUNCTIONS(PYCHECK)
    if (!(*(void **)&py.call = dlsym(handle, "PyObject_Vectorcall")))
        py.call = py.PyObject_VectorcallDict;
    if (!(*(void **)&py.finalizing = dlsym(handle, "Py_IsFinalizing")))
        *(void **)&py.finalizing = dlsym(handle, "_Py_IsFinalizing");
    py.none = dlsym(handle, "_Py_NoneStruct");
    py.keyboard_interrupt = dlsym(handle, "PyExc_KeyboardInterrupt");
    return py.none && py.keyboard_interrupt ? 0 : -1;
}

/* Initialise the interpreter if nobody has: no signal handlers (the host's stay), PYTHONHOME
 * set to `home` during the call unless the user set it, the GIL released afterwards. */
static void initialise(void *handle, const char *home)
{
    int (*is_initialized)(void) = (int (*)(void))dlsym(handle, "Py_IsInitialized");
    void (*initialize)(int) = (void (*)(int))dlsym(handle, "Py_InitializeEx");
    void *(*save_thread)(void) = (void *(*)(void))dlsym(handle, "PyEval_SaveThread");
    if (is_initialized()) return;
    const char *user_home = getenv("PYTHONHOME");
    int set_home = home && home[0] && (!user_home || !*user_home);
    if (set_home) setenv("PYTHONHOME", home, 1);
    initialize(0);
    if (set_home) unsetenv("PYTHONHOME");
    save_thread();
}

/* The libpython already in the process, if any: global (a Python host), or loaded locally by a
 * host (promoted to global, so that Python's extension modules find it). */
static int phdr_libpython(struct dl_phdr_info *info, size_t size, void *data)
{
    (void)size;
    const char *base = info->dlpi_name ? strrchr(info->dlpi_name, '/') : NULL;
    if (base && strncmp(base + 1, "libpython3.", 11) == 0) {
        snprintf(data, PATH_MAX, "%s", info->dlpi_name);
        return 1;
    }
    return 0;
}

static int host_python(void)
{
    void *handle = RTLD_DEFAULT;
    char path[PATH_MAX] = "";
    if (!dlsym(RTLD_DEFAULT, "Py_IsInitialized")) {
        dl_iterate_phdr(phdr_libpython, path);
        if (!path[0] || !(handle = dlopen(path, RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL))) {
            tried("the host process: no libpython loaded");
            return -1;
        }
    }
    const char *(*get_version)(void) = (const char *(*)(void))dlsym(handle, "Py_GetVersion");
    int major, minor;
    parse_version(get_version ? get_version() : "0.0", &major, &minor, py.version,
                  sizeof py.version);
    Dl_info info;
    const char *where = dladdr((void *)get_version, &info) && info.dli_fname ? info.dli_fname
                                                                              : "?";
    if (major != 3 || minor < MIN_MINOR) {
        tried("the host process: its Python %s (%s) is older than 3.%d", py.version, where,
              MIN_MINOR);
        return -2;           /* a process holds one Python: nothing else can be loaded */
    }
    if (resolve(handle) != 0) {
        tried("the host process: its Python %s (%s) lacks a function of the C API",
              py.version, where);
        return -2;
    }
    initialise(handle, NULL);
    const char *env = getenv("BIPLANE_FMU_LIBPYTHON");
    snprintf(py.origin, sizeof py.origin, "already loaded in the process (%s)%s", where,
             env && *env ? "; BIPLANE_FMU_LIBPYTHON is ignored: a process holds one Python" : "");
    return 0;
}

/* Try one libpython (`how` says where it came from): opened locally first, checked (a CPython
 * 3.10+, its standard library at `home` or its prefix), then made global and initialised. */
static int try_libpython(const char *lib, const char *home, const char *how)
{
    void *handle = dlopen(lib, RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
        const char *e = dlerror();
        tried("%s: cannot load '%s' (%s)", how, lib, e ? e : "?");
        return -1;
    }
    const char *(*get_version)(void) = (const char *(*)(void))dlsym(handle, "Py_GetVersion");
    if (!get_version || !dlsym(handle, "Py_InitializeEx")) {
        tried("%s: '%s' is not a libpython", how, lib);
        dlclose(handle);
        return -1;
    }
    Dl_info info;
    char real[PATH_MAX], prefix[PATH_MAX], version[64];
    snprintf(real, sizeof real, "%s", dladdr((void *)get_version, &info) && info.dli_fname
                                          ? info.dli_fname : lib);
    int major, minor;
    parse_version(get_version(), &major, &minor, version, sizeof version);
    if (major != 3 || minor < MIN_MINOR) {
        tried("%s: '%s' is Python %s, older than 3.%d", how, real, version, MIN_MINOR);
        dlclose(handle);
        return -1;
    }
    snprintf(prefix, sizeof prefix, "%s", home && home[0] ? home : "");
    if (!prefix[0]) prefix_of(real, prefix, sizeof prefix);
    const char *user_home = getenv("PYTHONHOME");
    char os_py[PATH_MAX + 64];
    snprintf(os_py, sizeof os_py, "%s/lib/python%d.%d/os.py", prefix, major, minor);
    if ((!user_home || !*user_home) && access(os_py, R_OK) != 0) {
        /* Python aborts the process when it cannot find its standard library */
        tried("%s: Python %s at '%s' has no standard library at '%s'", how, version, real,
              os_py);
        dlclose(handle);
        return -1;
    }
    void *global = dlopen(real, RTLD_NOW | RTLD_NOLOAD | RTLD_GLOBAL);
    dlclose(handle);
    if (!global || resolve(global) != 0) {
        tried("%s: '%s' lacks a function of Python's C API", how, real);
        return -1;
    }
    initialise(global, prefix);
    snprintf(py.version, sizeof py.version, "%s", version);
    snprintf(py.origin, sizeof py.origin, "%s (%s)", real, how);
    return 0;
}

/* The python3 on PATH: its shared library and prefix, as it says (isolated mode). */
static int path_python(void)
{
    static const char *ask =
        "python3 -I -c 'import sys, sysconfig as s; v = s.get_config_var; "
        "print(v(\"LIBDIR\") or \"\"); print(v(\"INSTSONAME\") or v(\"LDLIBRARY\") or \"\"); "
        "print(v(\"MULTIARCH\") or \"\"); print(sys.base_prefix); print(sys.executable)' "
        "2>/dev/null";
    char lines[5][PATH_MAX] = {{0}};
    FILE *p = popen(ask, "r");
    for (int k = 0; p && k < 5 && fgets(lines[k], PATH_MAX, p); k++)
        lines[k][strcspn(lines[k], "\n")] = '\0';
    if (p) pclose(p);
    if (!lines[4][0]) {
        tried("python3 on PATH: none answered");
        return -1;
    }
    if (!strstr(lines[1], ".so")) {
        tried("python3 on PATH (%s): has no shared libpython", lines[4]);
        return -1;
    }
    char how[PATH_MAX + 32], lib[2 * PATH_MAX + 8];
    snprintf(how, sizeof how, "python3 on PATH (%s)", lines[4]);
    const char *folders[3] = {lines[0], NULL, NULL};
    char multi[2][PATH_MAX + 16];
    snprintf(multi[0], sizeof multi[0], "%s/%s", lines[0], lines[2]);
    snprintf(multi[1], sizeof multi[1], "/usr/lib/%s", lines[2]);
    folders[1] = multi[0];
    folders[2] = multi[1];
    for (int k = 0; k < 3; k++) {
        snprintf(lib, sizeof lib, "%s/%s", folders[k], lines[1]);
        if (access(lib, R_OK) == 0) return try_libpython(lib, lines[3], how);
    }
    tried("%s: its library %s is not in %s", how, lines[1], lines[0]);
    return -1;
}

/* The error when no Python was taken: everything tried, and what to install. */
static int no_python(void)
{
    char found[sizeof load_error];
    snprintf(found, sizeof found, "%s", load_error);
    snprintf(load_error, sizeof load_error,
             "no usable CPython 3.%d or newer with a shared libpython was found; tried: %s. "
             "Install one (Debian and Ubuntu: apt install libpython3-dev, or libpython3.X for "
             "a version X >= %d; a Python built from source needs --enable-shared), or set "
             "BIPLANE_FMU_LIBPYTHON to its libpython3.X.so.1.0", MIN_MINOR, found, MIN_MINOR);
    return -1;
}

/* Section 1: a Python in the process, initialised, its API resolved (load_lock held). */
static int ensure_python(const char *dir)
{
    if (py.ready) return 0;
    load_error[0] = '\0';
    int host = host_python();
    if (host == 0) return py.ready = 1, 0;
    if (host == -2) return -1;
    const char *env = getenv("BIPLANE_FMU_LIBPYTHON");
    if (env && *env) {              /* the user's explicit choice: no other is taken instead */
        if (try_libpython(env, NULL, "BIPLANE_FMU_LIBPYTHON") == 0) return py.ready = 1, 0;
        return no_python();
    }
    tried("BIPLANE_FMU_LIBPYTHON: not set");
    char path[PATH_MAX + 32], cfg[8192], lib[PATH_MAX], home[PATH_MAX];
    snprintf(path, sizeof path, "%s/biplane_loader.cfg", dir);
    read_file(path, cfg, sizeof cfg);
    config_value(cfg, "libpython", lib, sizeof lib);
    config_value(cfg, "python_home", home, sizeof home);
    if (!lib[0]) tried("recorded at build time: none (%s)", path);
    else if (try_libpython(lib, home, "recorded at build time") == 0) return py.ready = 1, 0;
    if (path_python() == 0) return py.ready = 1, 0;
    char name[64];
    for (int minor = NEWEST_MINOR; minor >= MIN_MINOR; minor--) {
        snprintf(name, sizeof name, "libpython3.%d.so.1.0", minor);
        void *probe = dlopen(name, RTLD_LAZY | RTLD_LOCAL);
        if (!probe) continue;
        dlclose(probe);
        if (try_libpython(name, NULL, "the system loader") == 0) return py.ready = 1, 0;
    }
    tried("the system loader: no libpython3.%d.so.1.0 .. libpython3.%d.so.1.0", NEWEST_MINOR,
          MIN_MINOR);
    return no_python();
}

/* Section 2: may Python be called (the interpreter alive, not finalising)? */
static int python_alive(void)
{
    return py.ready && py.Py_IsInitialized() && !(py.finalizing && py.finalizing());
}

/* ---- section 3: logging ---- */

static void to_host(Instance *i, Status status, const char *category, const char *message)
{
    if (status >= ST_ERROR) i->call_error = 1;
    if (category && strcmp(category, INTERRUPT_CATEGORY) == 0) i->interrupt = 1;
    if (status < ST_WARNING && !i->host_logging) return;
    host_log(&i->host, i->name, status, category ? category : "", message);
}

/* A message of the binary itself, before or without an instance: stderr and the host's logger. */
static void report(const struct Host *host, const char *name, Status status,
                   const char *message)
{
    fprintf(stderr, "[biplane FMU] %s: %s\n", name ? name : "?", message);
    host_log(host, name, status, "", message);
}

static void decref(PyObj *o)
{
    if (o) py.Py_DecRef(o);
}

/* Every message in the slave's log queue, in order, to the host; the queue emptied (GIL). */
static void drain_log(Instance *i)
{
    if (!i->log_queue) return;
    ssize_t n = py.PyList_Size(i->log_queue);
    for (ssize_t k = 0; k < n; k++) {
        PyObj *item = py.PyList_GetItem(i->log_queue, k);
        PyObj *msg = item ? py.PyObject_GetAttr(item, py.msg) : NULL;
        PyObj *category = item ? py.PyObject_GetAttr(item, py.category) : NULL;
        PyObj *status = item ? py.PyObject_GetAttr(item, py.status) : NULL;
        long s = status ? py.PyLong_AsLong(status) : ST_ERROR;
        const char *text = msg ? py.PyUnicode_AsUTF8(msg) : NULL;
        const char *cat = category && category != py.none ? py.PyUnicode_AsUTF8(category) : NULL;
        if (py.PyErr_Occurred()) py.PyErr_Clear();
        to_host(i, (Status)s, cat && *cat ? cat : NULL,
                text ? text : "(a log message that is not text)");
        decref(msg);
        decref(category);
        decref(status);
    }
    if (n > 0) py.PyList_SetSlice(i->log_queue, 0, n, NULL);
    if (py.PyErr_Occurred()) py.PyErr_Clear();
}

/* ---- the slave ---- */

/* Forget the slave and everything of it (GIL held, or Python gone: then only the pointers). */
static void forget_slave(Instance *i, int gil)
{
    if (gil) {
        decref(i->slave);
        decref(i->log_queue);
        for (int k = 0; k < N_CALLS; k++) decref(i->calls[k]);
        decref(i->strings);
        decref(i->set_vrs.list);
        decref(i->get_vrs.list);
    }
    i->slave = i->log_queue = i->strings = NULL;
    memset(i->calls, 0, sizeof i->calls);
    i->set_vrs.list = i->get_vrs.list = NULL;
    i->set_vrs.n = i->get_vrs.n = 0;
}

/* A Python exception escaped call `what` (GIL held): the queued messages, then "Fatal py
 * exception encountered: <what>\n<repr>" with status ST_FATAL; the slave is forgotten. */
static Status fatal(Instance *i, const char *what, const char *no_exception)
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
    to_host(i, ST_FATAL, NULL, text ? text : what);
    free(text);
    forget_slave(i, 1);
    i->dead = 1;
    return ST_FATAL;
}

/* Python's PY_VECTORCALL_ARGUMENTS_OFFSET: the callee may use args[-1]. */
#define ARGUMENTS_OFFSET ((size_t)1 << (8 * sizeof(size_t) - 1))

/* Call the slave's callable `which` with `n` arguments (args[0] is free, the arguments follow;
 * GIL held); a new reference, or NULL with the exception set. */
static PyObj *invoke(Instance *i, int which, PyObj **args, size_t n)
{
    return py.call(i->calls[which], args + 1, n | ARGUMENTS_OFFSET, NULL);
}

/* Clear a Python error of the binary's own calls (GIL held); a KeyboardInterrupt among them is
 * noted, so that finish() passes it on to the host. */
static void clear_error(Instance *i)
{
    if (!py.PyErr_Occurred()) return;
    if (py.PyErr_ExceptionMatches(*py.keyboard_interrupt)) i->interrupt = 1;
    py.PyErr_Clear();
}

/* binding.instantiate for `i` (GIL held): the slave, its log queue and its calls kept; 0 on
 * success, else the reason reported. */
static int make_slave(Instance *i)
{
    PyObj *path = py.PySys_GetObject("path");          /* borrowed */
    PyObj *entry = py.PyUnicode_FromString(i->resources);
    int inserted = path && entry && py.PyList_Insert(path, 0, entry) == 0;
    PyObj *module = inserted ? py.PyImport_ImportModule("biplane_fmu_support.binding") : NULL;
    PyObj *make = module ? py.PyObject_GetAttrString(module, BINDING_FUNCTION) : NULL;
    PyObj *result = NULL;
    if (make) {
        PyObj *args[7] = {NULL, py.PyUnicode_FromString(i->resources),
                          py.PyUnicode_FromString(i->identifier),
                          py.PyUnicode_FromString(i->name), py.PyUnicode_FromString(i->guid),
                          py.PyBool_FromLong(i->visible), py.PyLong_FromLong((long)(intptr_t)i)};
        if (args[1] && args[2] && args[3] && args[4] && args[5] && args[6])
            result = py.call(make, args + 1, 6 | ARGUMENTS_OFFSET, NULL);
        for (int k = 1; k < 7; k++) decref(args[k]);
    }
    /* the resources folder leaves sys.path again (what the FMU needs is imported by now) */
    for (ssize_t k = 0; inserted && k < py.PyList_Size(path); k++)
        if (py.PyList_GetItem(path, k) == entry) {
            py.PyList_SetSlice(path, k, k + 1, NULL);
            break;
        }
    decref(entry);
    char reason[1024] = "";
    if (!result) {
        PyObj *type = NULL, *value = NULL, *tb = NULL;
        py.PyErr_Fetch(&type, &value, &tb);
        PyObj *repr = value ? py.PyObject_Repr(value) : NULL;
        const char *text = repr ? py.PyUnicode_AsUTF8(repr) : NULL;
        snprintf(reason, sizeof reason, "cannot import biplane_fmu_support.binding from '%s' "
                 "(%s)", i->resources, text ? text : "no Python exception");
        decref(repr);
        decref(type);
        decref(value);
        decref(tb);
    } else if (!is_tuple(result)) {
        const char *text = py.PyUnicode_AsUTF8(result);
        snprintf(reason, sizeof reason, "%s", text ? text : "binding.instantiate failed");
    } else if (py.PyTuple_Size(result) != 3
               || py.PyTuple_Size(py.PyTuple_GetItem(result, 2)) != N_CALLS) {
        snprintf(reason, sizeof reason, "biplane_fmu_support.binding in '%s' does not match "
                 "this binary (%d calls expected); rebuild the FMU", i->resources, N_CALLS);
    } else {
        i->slave = py.PyTuple_GetItem(result, 0);
        i->log_queue = py.PyTuple_GetItem(result, 1);
        PyObj *calls = py.PyTuple_GetItem(result, 2);
        py.Py_IncRef(i->slave);
        py.Py_IncRef(i->log_queue);
        for (int k = 0; k < N_CALLS; k++) {
            i->calls[k] = py.PyTuple_GetItem(calls, k);
            py.Py_IncRef(i->calls[k]);
        }
    }
    if (py.PyErr_Occurred()) clear_error(i);
    decref(result);
    decref(make);
    decref(module);
    if (!i->slave) {
        report(&i->host, i->name, ST_FATAL, reason);
        return -1;
    }
    drain_log(i);                 /* the GUID check and the stamp check log here */
    if (i->call_error) {
        forget_slave(i, 1);
        return -1;
    }
    return 0;
}

/* ---- what the slave said during a call ---- */

static void begin(Instance *i)
{
    i->call_error = 0;
    i->interrupt = 0;
}

/* The status of a call that returned `s`: ST_ERROR if the slave logged an error during it;
 * a KeyboardInterrupt the slave kept is raised in the host's Python now (no GIL needed). */
static Status finish(Instance *i, Status s)
{
    if (i->call_error && s < ST_ERROR) s = ST_ERROR;
    i->call_error = 0;
    if (i->interrupt) {
        i->interrupt = 0;
        if (python_alive()) py.PyErr_SetInterrupt();
    }
    return s;
}

/* The slave's own status (0 OK .. 3 Error) when it is worse than `s` (GIL held). */
static Status with_slave_status(Instance *i, Status s)
{
    if (s >= ST_ERROR || i->dead) return s;
    PyObj *args[1] = {NULL};
    PyObj *r = invoke(i, C_STATUS, args, 0);
    if (!r) return fatal(i, CALL_NAMES[C_STATUS], NULL);
    long status = py.PyLong_AsLong(r);
    decref(r);
    clear_error(i);
    return status > (long)s && status <= ST_ERROR ? (Status)status : s;
}

static Status refused(Instance *i, const char *function, const char *why)
{
    char text[256];
    snprintf(text, sizeof text, "%s refused: %s", function, why);
    if (i) report(&i->host, i->name, ST_ERROR, text);
    return ST_ERROR;
}

/* Every FMI call on an instance (named `function` in messages): a live instance, a live
 * interpreter; the GIL is then taken. */
#define ENTER_AS(i, function) \
    do { \
        if (!(i)) return ST_ERROR; \
        if ((i)->dead) \
            return refused(i, function, "the instance returned " FATAL_NAME " before"); \
        if (!python_alive()) \
            return refused(i, function, "the Python interpreter is finalised"); \
        begin(i); \
    } while (0)
#define ENTER(i) ENTER_AS(i, __func__)
#define GIL_TAKE() int gil_ = py.PyGILState_Ensure()
#define GIL_GIVE() py.PyGILState_Release(gil_)

/* A call whose result only says it worked (None): 0 arguments or more. */
static Status plain_call(Instance *i, int which, PyObj **args, size_t n, int ask_status)
{
    PyObj *r = invoke(i, which, args, n);
    Status s = ST_OK;
    if (r) {
        decref(r);
        drain_log(i);
        if (ask_status) s = with_slave_status(i, s);
    } else {
        s = fatal(i, CALL_NAMES[which], NULL);
    }
    return s;
}

/* ---- the value-reference and value lists ---- */

/* The list of value references for the slave (GIL held; borrowed, kept in `c` while the host
 * passes the same references, or NULL when `c` is NULL: then a new reference). */
static PyObj *vr_list(struct VrList *c, const ValueRef vr[], size_t n)
{
    if (c && c->list && c->n == n && (n == 0 || memcmp(c->vr, vr, n * sizeof *vr) == 0))
        return c->list;
    PyObj *list = py.PyList_New((ssize_t)n);
    for (size_t k = 0; list && k < n; k++) {
        PyObj *x = py.PyLong_FromLong((int)vr[k]);
        if (!x) {
            py.Py_DecRef(list);
            list = NULL;
        } else {
            py.PyList_SetItem(list, (ssize_t)k, x);
        }
    }
    if (!list || !c) return list;
    ValueRef *copy = realloc(c->vr, n ? n * sizeof *vr : 1);
    if (!copy) return list;                /* not kept: the caller keeps it for this call */
    if (n) memcpy(copy, vr, n * sizeof *vr);
    decref(c->list);
    c->list = list;
    c->vr = copy;
    c->n = n;
    return list;
}

enum Kind { REAL, INTEGER, BOOLEAN, STRING };

/* A list of new Python values of `kind` from the host's array (GIL held). */
static PyObj *value_list(enum Kind kind, const void *values, size_t n)
{
    PyObj *list = py.PyList_New((ssize_t)n);
    for (size_t k = 0; list && k < n; k++) {
        PyObj *x = kind == REAL ? py.PyFloat_FromDouble(((const double *)values)[k])
                 : kind == INTEGER ? py.PyLong_FromLong(((const int *)values)[k])
                 : kind == BOOLEAN ? py.PyBool_FromLong(((const BoolValue *)values)[k])
                 : py.PyUnicode_FromString(((const char *const *)values)[k]
                                           ? ((const char *const *)values)[k] : "");
        if (!x) {
            py.Py_DecRef(list);
            list = NULL;
        } else {
            py.PyList_SetItem(list, (ssize_t)k, x);
        }
    }
    return list;
}

/* Store one returned Python value into the host's array (GIL held); 0 when it was one. */
static int store(enum Kind kind, PyObj *x, void *out, size_t k)
{
    if (!x) return -1;
    switch (kind) {
    case REAL: {
        double v = py.PyFloat_AsDouble(x);
        ((double *)out)[k] = v;
        return v == -1.0 && py.PyErr_Occurred() ? -1 : 0;
    }
    case INTEGER: {
        long v = py.PyLong_AsLong(x);
        ((int *)out)[k] = (int)v;
        return v == -1 && py.PyErr_Occurred() ? -1 : 0;
    }
    case BOOLEAN: {
        int v = py.PyObject_IsTrue(x);
        ((BoolValue *)out)[k] = v > 0 ? 1 : 0;
        return v < 0 ? -1 : 0;
    }
    default: {
        const char *v = py.PyUnicode_AsUTF8(x);
        ((const char **)out)[k] = v;
        return v ? 0 : -1;
    }
    }
}

static Status set_values(Instance *i, int which, enum Kind kind, VR, const void *values)
{
    struct VrList *cache = which == C_SET_REAL ? &i->set_vrs : NULL;
    PyObj *vrs = vr_list(cache, vr, nvr);
    PyObj *list = vrs ? value_list(kind, values, nvr) : NULL;
    Status s;
    if (!list) {
        s = fatal(i, CALL_NAMES[which], "out of memory");
    } else {
        PyObj *args[3] = {NULL, vrs, list};
        s = plain_call(i, which, args, 2, 0);
    }
    decref(list);
    if (vrs && (!cache || cache->list != vrs)) decref(vrs);
    return s;
}

static Status get_values(Instance *i, int which, enum Kind kind, VR, void *out)
{
    struct VrList *cache = which == C_GET_REAL ? &i->get_vrs : NULL;
    PyObj *vrs = vr_list(cache, vr, nvr);
    PyObj *args[2] = {NULL, vrs};
    PyObj *r = vrs ? invoke(i, which, args, 1) : NULL;
    int ok = r && py.PyList_Size(r) >= (ssize_t)nvr;
    for (size_t k = 0; ok && k < nvr; k++)
        ok = store(kind, py.PyList_GetItem(r, (ssize_t)k), out, k) == 0;
    if (vrs && (!cache || cache->list != vrs)) decref(vrs);
    if (!ok) {
        decref(r);
        return fatal(i, CALL_NAMES[which], "the slave did not return a list of values, one "
                     "per value reference");
    }
    if (kind == STRING) {          /* the texts stay valid until the next get */
        decref(i->strings);
        i->strings = r;
    } else {
        decref(r);
    }
    drain_log(i);
    return ST_OK;
}


/* ---- the calls both FMI versions make the same way (each front end names them) ---- */

/* A plain path from the host's resource location (file:///p, file:/p, file://localhost/p, or a
 * path), fully percent-decoded; else the resources folder beside this binary. */
static int hex(char c)
{
    return c >= '0' && c <= '9' ? c - '0' : c >= 'a' && c <= 'f' ? c - 'a' + 10
         : c >= 'A' && c <= 'F' ? c - 'A' + 10 : -1;
}

static void resources_path(const char *location, const char *dir, char *out, size_t size)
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
    snprintf(out, size, "%s/../../resources", dir);
}

static void free_instance(Instance *i)
{
    free(i->set_vrs.vr);
    free(i->get_vrs.vr);
    free(i->name);
    free(i->guid);
    free(i->resources);
    free(i->identifier);
    free(i);
}

/* A new instance with its slave, or NULL with the reason reported to the host. */
static Instance *new_instance(const struct Host *host, const char *name, const char *guid,
                              const char *location, int visible, int logging_on)
{
    char dir[PATH_MAX], stem[256], resources[PATH_MAX];
    if (own_path(dir, sizeof dir, stem, sizeof stem) != 0) {
        report(host, name, ST_FATAL, "cannot find the folder of the FMU's binary");
        return NULL;
    }
    pthread_mutex_lock(&load_lock);
    int found = ensure_python(dir);
    pthread_mutex_unlock(&load_lock);
    if (found != 0) {
        report(host, name, ST_FATAL, load_error);
        return NULL;
    }
    Instance *i = calloc(1, sizeof *i);
    if (!i) return NULL;
    resources_path(location, dir, resources, sizeof resources);
    i->host = *host;
    i->host_logging = logging_on;
    i->visible = visible;
    i->last_successful_time = NAN;     /* as pythonfmu's, until the first step */
    i->name = strdup(name ? name : "");
    i->guid = strdup(guid ? guid : "");
    i->resources = strdup(resources);
    i->identifier = strdup(stem);
    if (!i->name || !i->guid || !i->resources || !i->identifier || !python_alive()) {
        if (i->name && !python_alive())
            report(host, name, ST_FATAL, "the Python interpreter is finalised");
        free_instance(i);
        return NULL;
    }
    char line[sizeof py.origin + 128];
    snprintf(line, sizeof line, "CPython %s: %s", py.version, py.origin);
    to_host(i, ST_OK, "", line);
    int g = py.PyGILState_Ensure();
    if (!py.msg) {
        py.msg = py.PyUnicode_InternFromString("msg");
        py.category = py.PyUnicode_InternFromString("category");
        py.status = py.PyUnicode_InternFromString("status");
    }
    int made = py.msg && py.category && py.status ? make_slave(i) : -1;
    py.PyGILState_Release(g);
    Status s = finish(i, made == 0 ? ST_OK : ST_ERROR);
    if (s > ST_WARNING) {
        free_instance(i);
        return NULL;
    }
    return i;
}

static void release_instance(Instance *i)
{
    if (!i) return;
    if (python_alive()) {
        int g = py.PyGILState_Ensure();
        forget_slave(i, 1);
        py.PyGILState_Release(g);
    } else {
        forget_slave(i, 0);     /* the interpreter is gone: its objects with it */
    }
    free_instance(i);
}

static Status setup_experiment(Instance *i, const char *function, int tol_defined, double tol,
                               double start, int stop_defined, double stop)
{
    ENTER_AS(i, function);
    GIL_TAKE();
    PyObj *args[4] = {NULL, py.PyFloat_FromDouble(start),
                      stop_defined ? py.PyFloat_FromDouble(stop) : py.none,
                      tol_defined ? py.PyFloat_FromDouble(tol) : py.none};
    if (!stop_defined) py.Py_IncRef(py.none);
    if (!tol_defined) py.Py_IncRef(py.none);
    Status s = args[1] && args[2] && args[3] ? plain_call(i, C_SETUP, args, 3, 0)
                                             : fatal(i, CALL_NAMES[C_SETUP], "no memory");
    for (int k = 1; k < 4; k++) decref(args[k]);
    GIL_GIVE();
    return finish(i, s);
}

static Status no_arguments(Instance *i, int which, int ask_status, const char *function)
{
    if (!i) return ST_ERROR;
    if (i->dead) return refused(i, function, "the instance returned " FATAL_NAME " before");
    if (!python_alive()) return refused(i, function, "the Python interpreter is finalised");
    begin(i);
    GIL_TAKE();
    PyObj *args[1] = {NULL};
    Status s = plain_call(i, which, args, 0, ask_status);
    GIL_GIVE();
    return finish(i, s);
}

static Status reset(Instance *i, const char *function)
{
    ENTER_AS(i, function);
    GIL_TAKE();
    forget_slave(i, 1);              /* pythonfmu's reset: a new Python instance */
    i->last_successful_time = NAN;
    i->wants_to_terminate = 0;
    Status s = make_slave(i) == 0 ? ST_OK : ST_ERROR;
    if (s != ST_OK) i->dead = 1;     /* no slave any more: nothing can be called */
    GIL_GIVE();
    return finish(i, s);
}

static Status do_step(Instance *i, const char *function, double t, double h)
{
    ENTER_AS(i, function);
    GIL_TAKE();
    PyObj *args[3] = {NULL, py.PyFloat_FromDouble(t), py.PyFloat_FromDouble(h)};
    PyObj *r = args[1] && args[2] ? invoke(i, C_DO_STEP, args, 2) : NULL;
    decref(args[1]);
    decref(args[2]);
    Status s;
    if (r) {
        int ok = py.PyObject_IsTrue(r);     /* as pythonfmu: a failing truth test is true */
        if (ok < 0) py.PyErr_Clear();
        decref(r);
        drain_log(i);
        s = ok ? ST_OK : ST_DISCARD;        /* pythonfmu: do_step False is Discard */
    } else {
        s = fatal(i, CALL_NAMES[C_DO_STEP], NULL);
    }
    if (s == ST_OK) {
        i->last_successful_time = t + h;
    } else if (s == ST_DISCARD) {
        i->last_successful_time = t;
        i->wants_to_terminate = 1;
    }
    if (s != ST_OK) s = with_slave_status(i, s);
    GIL_GIVE();
    return finish(i, s);
}

/* ---- FMU states: the slave's state objects, held by the host as its FMU state ---- */

static Status get_state(Instance *i, const char *function, void **state)
{
    ENTER_AS(i, function);
    if (!state) return refused(i, function, "no place for the state (NULL)");
    GIL_TAKE();
    PyObj *args[1] = {NULL};
    PyObj *r = invoke(i, C_GET_STATE, args, 0);
    Status s = ST_OK;
    if (r) {
        decref(*state);              /* a state given again is updated: the new one replaces it */
        *state = r;
        drain_log(i);
    } else {
        s = fatal(i, CALL_NAMES[C_GET_STATE], NULL);
    }
    GIL_GIVE();
    return finish(i, s);
}

static Status set_state(Instance *i, const char *function, void *state)
{
    ENTER_AS(i, function);
    GIL_TAKE();
    PyObj *args[2] = {NULL, state ? state : py.none};
    Status s = plain_call(i, C_SET_STATE, args, 1, 0);
    GIL_GIVE();
    return finish(i, s);
}

static Status free_state(Instance *i, void **state)
{
    if (!i || !state || !*state) return i ? ST_OK : ST_ERROR;
    if (python_alive()) {
        GIL_TAKE();
        decref(*state);
        GIL_GIVE();
    }
    *state = NULL;
    return ST_OK;
}

/* The bytes of `state` (GIL held): a new bytes object, or NULL after fatal(). */
static PyObj *state_bytes(Instance *i, void *state, char **data, ssize_t *n)
{
    PyObj *args[2] = {NULL, state ? state : py.none};
    PyObj *r = invoke(i, C_TO_BYTES, args, 1);
    if (!r || py.PyBytes_AsStringAndSize(r, data, n) != 0) {
        decref(r);
        fatal(i, CALL_NAMES[C_TO_BYTES], "the state's bytes are not bytes");
        return NULL;
    }
    drain_log(i);
    return r;
}

static Status serialized_size(Instance *i, const char *function, void *state, size_t *size)
{
    ENTER_AS(i, function);
    GIL_TAKE();
    char *data;
    ssize_t n;
    PyObj *r = state_bytes(i, state, &data, &n);
    if (r) *size = (size_t)n;
    decref(r);
    GIL_GIVE();
    return finish(i, r ? ST_OK : ST_FATAL);
}

static Status serialize(Instance *i, const char *function, void *state, void *out, size_t size,
                        const char *size_function)
{
    ENTER_AS(i, function);
    GIL_TAKE();
    char *data;
    ssize_t n;
    PyObj *r = state_bytes(i, state, &data, &n);
    Status s = r ? ST_OK : ST_FATAL;
    if (r && (size_t)n > size) {
        char text[256];
        snprintf(text, sizeof text, "%s refused: the buffer is smaller than %s said", function,
                 size_function);
        to_host(i, ST_ERROR, NULL, text);
        s = ST_ERROR;
    } else if (r) {
        memcpy(out, data, (size_t)n);
    }
    decref(r);
    GIL_GIVE();
    return finish(i, s);
}

/* The slave reads the bytes in a class method, which has no instance to report a rejection
 * through: it reports it (a log line of status Error) when asked for its status next, whatever
 * state the instance is in. A rejected state is freed, the host gets none. */
static Status deserialize(Instance *i, const char *function, const void *b, size_t n,
                          void **state)
{
    ENTER_AS(i, function);
    if (!state) return refused(i, function, "no place for the state (NULL)");
    GIL_TAKE();
    PyObj *args[2] = {NULL, py.PyBytes_FromStringAndSize(b, (ssize_t)n)};
    PyObj *r = args[1] ? invoke(i, C_FROM_BYTES, args, 1) : NULL;
    decref(args[1]);
    Status s = ST_OK;
    PyObj *none[1] = {NULL}, *asked = r ? invoke(i, C_STATUS, none, 0) : NULL;
    if (!r || !asked) s = fatal(i, CALL_NAMES[r ? C_STATUS : C_FROM_BYTES], NULL);
    decref(asked);
    if (s == ST_OK) drain_log(i);        /* the status call logs the rejection, if any */
    if (r && (s > ST_WARNING || i->call_error)) {
        decref(r);
        r = NULL;
        s = ST_ERROR;
    }
    *state = r;
    GIL_GIVE();
    return finish(i, s);
}
