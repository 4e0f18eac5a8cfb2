/*
 * biplane_fmu.c - the FMI 2.0 co-simulation front end of the biplane FMUs' binary
 * (binaries/linux64/<id>.so, the FMU's only library).
 *
 * It implements the FMI 2.0 co-simulation API over the FMU's Python slave in resources/: at
 * fmi2Instantiate it finds a CPython 3.10+ and asks biplane_fmu_support.binding for a slave and
 * the callables of its FMI calls; every FMI function then takes the GIL, calls one of them and
 * passes the slave's log queue on to the host's logger. Everything but the FMI 2.0 functions
 * (finding Python, calling the slave, logging, teardown) is python_slave.c, included below and
 * shared with the FMI 3.0 front end (biplane_fmu3.c). docs/fmu-loader.md has the design.
 *
 * FMI 2.0 specifics: the logger's message is a format string ('%' is doubled).
 *
 * Built by orchestration/native_loader.py:
 *     cc -std=c11 -O2 -fPIC -shared -fvisibility=hidden -o <id>.so biplane_fmu.c -ldl -lpthread
 */
#define _GNU_SOURCE
#include <stddef.h>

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
#define fmi2False 0

/* ---- what python_slave.c needs of its front end ---- */
typedef fmi2Status Status;
#define ST_OK fmi2OK
#define ST_WARNING fmi2Warning
#define ST_DISCARD fmi2Discard
#define ST_ERROR fmi2Error
#define ST_FATAL fmi2Fatal
typedef fmi2ValueReference ValueRef;
typedef fmi2Boolean BoolValue;
struct Host { const fmi2CallbackFunctions *f; };
#define INSTANCE_EXTRA
#define FATAL_NAME "fmi2Fatal"
#define BINDING_FUNCTION "instantiate"

#include "python_slave.c"

/* `message` with '%' doubled (the FMI 2.0 logger's message is a format string); malloc'ed. */
static char *escaped(const char *message)
{
    size_t n = strlen(message ? message : ""), k = 0;
    char *text = malloc(2 * n + 1);
    if (!text) return NULL;
    for (const char *p = message ? message : ""; *p; p++) {
        if (*p == '%') text[k++] = '%';
        text[k++] = *p;
    }
    text[k] = '\0';
    return text;
}

static void host_log(const struct Host *host, const char *name, Status status,
                     const char *category, const char *message)
{
    const fmi2CallbackFunctions *f = host->f;
    if (!f || !f->logger) return;
    char *text = escaped(message);
    if (!text) return;
    f->logger(f->componentEnvironment, name, status, category, text);
    free(text);
}

/* ---- the FMI functions ---- */

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                     fmi2String location, const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    struct Host host = {functions};
    if (type != fmi2CoSimulation) {
        report(&host, name, fmi2Error, "this FMU supports co-simulation only");
        return NULL;
    }
    return new_instance(&host, name, guid, location, visible, loggingOn);
}

EXPORT void fmi2FreeInstance(fmi2Component c)
{
    release_instance(c);
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                      const fmi2String categories[])
{
    (void)n; (void)categories;      /* the FMUs declare no log categories of their own */
    Instance *i = c;
    if (!i) return fmi2Error;
    i->host_logging = on;
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol,
                                      fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop)
{
    return setup_experiment(c, __func__, tolDefined, tol, start, stopDefined, stop);
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return no_arguments(c, C_ENTER, 1, __func__);
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return no_arguments(c, C_EXIT, 1, __func__);
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c)
{
    return no_arguments(c, C_TERMINATE, 0, __func__);
}

EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    return reset(c, __func__);
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noPrior)
{
    (void)noPrior;
    return do_step(c, __func__, t, h);
}

#define SETTER(function, kind, type, which) \
    EXPORT fmi2Status function(fmi2Component c, VR, const type v[]) \
    { \
        Instance *i = c; \
        ENTER(i); \
        GIL_TAKE(); \
        fmi2Status s = set_values(i, which, kind, vr, nvr, v); \
        GIL_GIVE(); \
        return finish(i, s); \
    }
#define GETTER(function, kind, type, which) \
    EXPORT fmi2Status function(fmi2Component c, VR, type v[]) \
    { \
        Instance *i = c; \
        ENTER(i); \
        GIL_TAKE(); \
        fmi2Status s = get_values(i, which, kind, vr, nvr, v); \
        GIL_GIVE(); \
        return finish(i, s); \
    }
SETTER(fmi2SetReal, REAL, fmi2Real, C_SET_REAL)
SETTER(fmi2SetInteger, INTEGER, fmi2Integer, C_SET_INTEGER)
SETTER(fmi2SetBoolean, BOOLEAN, fmi2Boolean, C_SET_BOOLEAN)
SETTER(fmi2SetString, STRING, fmi2String, C_SET_STRING)
GETTER(fmi2GetReal, REAL, fmi2Real, C_GET_REAL)
GETTER(fmi2GetInteger, INTEGER, fmi2Integer, C_GET_INTEGER)
GETTER(fmi2GetBoolean, BOOLEAN, fmi2Boolean, C_GET_BOOLEAN)
GETTER(fmi2GetString, STRING, fmi2String, C_GET_STRING)

/* ---- FMU states: the slave's state objects, held by the host as fmi2FMUstate ---- */

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    return get_state(c, __func__, state);
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    return set_state(c, __func__, state);
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    return free_state(c, state);
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    return serialized_size(c, __func__, state, size);
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte out[],
                                        size_t size)
{
    return serialize(c, __func__, state, out, size, "fmi2SerializedFMUstateSize");
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                          fmi2FMUstate *state)
{
    return deserialize(c, __func__, b, n, state);
}

/* ---- status inquiries and what the FMUs do not support ---- */

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
{
    Instance *i = c;
    if (!i) return fmi2Error;
    if (k == fmi2LastSuccessfulTime) {
        *v = i->last_successful_time;
        return fmi2OK;
    }
    report(&i->host, i->name, fmi2Discard, "Invalid status inquiry for fmi2GetRealStatus");
    return fmi2Discard;
}

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v)
{
    Instance *i = c;
    if (!i) return fmi2Error;
    if (k == fmi2Terminated) {
        *v = i->wants_to_terminate ? fmi2True : fmi2False;
        return fmi2OK;
    }
    report(&i->host, i->name, fmi2Discard, "FMI function not supported: fmi2GetBooleanStatus");
    return fmi2Discard;
}

static fmi2Status unsupported(fmi2Component c, const char *function, fmi2Status s)
{
    Instance *i = c;
    char text[128];
    snprintf(text, sizeof text, "FMI function not supported: %s", function);
    if (i) report(&i->host, i->name, s, text);
    return s;
}

EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v)
{
    (void)k; (void)v;
    return unsupported(c, __func__, fmi2Error);
}

EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v)
{
    (void)k; (void)v;
    return unsupported(c, __func__, fmi2Discard);
}

EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v)
{
    (void)k; (void)v;
    return unsupported(c, __func__, fmi2Discard);
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c)
{
    return unsupported(c, __func__, fmi2Error);
}

EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                               size_t nu, const fmi2ValueReference k[],
                                               size_t nk, const fmi2Real dk[], fmi2Real du[])
{
    (void)u; (void)nu; (void)k; (void)nk; (void)dk; (void)du;
    return unsupported(c, __func__, fmi2Error);
}

EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, VR, const fmi2Integer order[],
                                              const fmi2Real v[])
{
    (void)vr; (void)nvr; (void)order; (void)v;
    return unsupported(c, __func__, fmi2Error);
}

EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, VR, const fmi2Integer order[],
                                               fmi2Real v[])
{
    (void)vr; (void)nvr; (void)order; (void)v;
    return unsupported(c, __func__, fmi2Error);
}
