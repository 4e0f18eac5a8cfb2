/*
 * biplane_fmu3.c - the FMI 3.0 co-simulation front end of the biplane FMUs' binary
 * (binaries/x86_64-linux/<id>.so, the FMU's only library).
 *
 * The same Python slave as the FMI 2.0 front end (biplane_fmu.c), through the same shared part,
 * python_slave.c, included below: finding Python, making and calling the slave, logging and
 * teardown are written once. This file maps the FMI 3.0 functions onto it:
 *
 *  - fmi3InstantiateCoSimulation: the slave made by biplane_fmu_support.binding.instantiate_fmi3
 *    (the same slave; its messages name the FMI 3.0 functions).
 *  - fmi3InstantiateModelExchange: the same slave, plus the Model Exchange callables of
 *    biplane_fmu_support.model_exchange (an FMU built for it only: BiplanePlant_me.fmu); the
 *    Model Exchange functions are in model_exchange3.c, included below. Scheduled Execution is
 *    not offered (NULL, with the reason).
 *  - fmi3EnterInitializationMode(tolerance, start, stop) is the slave's setup, then its
 *    initialisation; fmi3DoStep reports Discard as terminateSimulation and the time reached.
 *  - Float64 is the slave's Real, Int32 its Integer, Boolean and String as they are; the other
 *    types have no variables here (a call naming one is refused; none at all is fine).
 *  - The independent variable `time` has the value reference one past the slave's variables
 *    (the model description says so); the getter answers it from the slave's stepper.
 *  - Log messages go to logMessage as they are (FMI 3.0's message is not a format string).
 *
 * Built by orchestration/native_loader.py (model_exchange3.c is #included, not compiled apart):
 *     cc -std=c11 -O2 -fPIC -shared -fvisibility=hidden -o <id>.so biplane_fmu3.c -ldl -lpthread
 */
#define _GNU_SOURCE
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* ---- FMI 3.0 types (as the standard's fmi3PlatformTypes.h and fmi3FunctionTypes.h) ---- */
typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef void *fmi3FMUState;
typedef uint32_t fmi3ValueReference;
typedef float fmi3Float32;
typedef double fmi3Float64;
typedef int8_t fmi3Int8;
typedef uint8_t fmi3UInt8;
typedef int16_t fmi3Int16;
typedef uint16_t fmi3UInt16;
typedef int32_t fmi3Int32;
typedef uint32_t fmi3UInt32;
typedef int64_t fmi3Int64;
typedef uint64_t fmi3UInt64;
typedef bool fmi3Boolean;
typedef char fmi3Char;
typedef const fmi3Char *fmi3String;
typedef uint8_t fmi3Byte;
typedef const fmi3Byte *fmi3Binary;
typedef bool fmi3Clock;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef enum { fmi3Independent, fmi3Constant, fmi3Fixed, fmi3Tunable, fmi3Discrete,
               fmi3Dependent } fmi3DependencyKind;
typedef enum { fmi3IntervalNotYetKnown, fmi3IntervalUnchanged,
               fmi3IntervalChanged } fmi3IntervalQualifier;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, fmi3Status, fmi3String,
                                       fmi3String);
typedef void (*fmi3IntermediateUpdateCallback)(fmi3InstanceEnvironment, fmi3Float64, fmi3Boolean,
                                               fmi3Boolean, fmi3Boolean, fmi3Boolean,
                                               fmi3Boolean *, fmi3Float64 *);
typedef void (*fmi3ClockUpdateCallback)(fmi3InstanceEnvironment);
typedef void (*fmi3LockPreemptionCallback)(void);
typedef void (*fmi3UnlockPreemptionCallback)(void);

/* ---- what python_slave.c needs of its front end ---- */
typedef fmi3Status Status;
#define ST_OK fmi3OK
#define ST_WARNING fmi3Warning
#define ST_DISCARD fmi3Discard
#define ST_ERROR fmi3Error
#define ST_FATAL fmi3Fatal
typedef fmi3ValueReference ValueRef;
typedef fmi3Boolean BoolValue;
struct Host { fmi3InstanceEnvironment env; fmi3LogMessageCallback log; };
/* The Model Exchange callables (biplane_fmu_support.model_exchange.CALLS, in this order). */
enum { ME_SET_TIME, ME_SET_STATES, ME_GET_STATES, ME_DERIVATIVES, ME_NOMINALS, ME_N_STATES,
       ME_ENTER_EVENT_MODE, ME_ENTER_CONTINUOUS, ME_UPDATE, ME_GET_REAL, N_ME };
#define INSTANCE_EXTRA \
    ValueRef time_vr;       /* the independent variable's value reference */ \
    int me;                 /* made by fmi3InstantiateModelExchange */ \
    PyObj *me_calls[N_ME];  /* its callables (strong references), model_exchange3.c */
#define FATAL_NAME "fmi3Fatal"
#define BINDING_FUNCTION "instantiate_fmi3"

#include "python_slave.c"

static void host_log(const struct Host *host, const char *name, Status status,
                     const char *category, const char *message)
{
    (void)name;                 /* FMI 3.0's callback has no instance name: the host knows it */
    if (host->log) host->log(host->env, status, category, message);
}

#include "model_exchange3.c"

/* ---- instances ---- */

EXPORT const char *fmi3GetVersion(void) { return "3.0"; }

/* The independent variable's value reference: the count of the slave's variables (GIL held). */
static ValueRef time_reference(Instance *i)
{
    PyObj *specs = py.PyObject_GetAttrString(i->slave, "_specs");
    ssize_t n = specs ? py.PyList_Size(specs) : -1;
    decref(specs);
    clear_error(i);
    return n >= 0 ? (ValueRef)n : (ValueRef)-1;
}

EXPORT fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference required[], size_t nRequired, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)earlyReturnAllowed; (void)required; (void)intermediateUpdate;
    struct Host host = {env, logMessage};
    if (eventModeUsed || nRequired) {
        report(&host, name, fmi3Error, "fmi3InstantiateCoSimulation refused: this FMU has no "
               "event mode and no intermediate variables (hasEventMode=\"false\")");
        return NULL;
    }
    Instance *i = new_instance(&host, name, token, resources, visible, loggingOn);
    if (i) {
        int g = py.PyGILState_Ensure();
        i->time_vr = time_reference(i);
        py.PyGILState_Release(g);
    }
    return i;
}

EXPORT fmi3Instance fmi3InstantiateModelExchange(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage)
{
    struct Host host = {env, logMessage};
    Instance *i = new_instance(&host, name, token, resources, visible, loggingOn);
    if (!i) return NULL;
    int g = py.PyGILState_Ensure();
    i->time_vr = time_reference(i);
    i->me = 1;
    int attached = me_attach(i) == 0;
    py.PyGILState_Release(g);
    if (!attached) {
        release_instance(i);
        return NULL;
    }
    return i;
}

EXPORT fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage,
    fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lock,
    fmi3UnlockPreemptionCallback unlock)
{
    (void)token; (void)resources; (void)visible; (void)loggingOn; (void)clockUpdate;
    (void)lock; (void)unlock;
    struct Host host = {env, logMessage};
    report(&host, name, fmi3Error, "this FMU supports co-simulation only");
    return NULL;
}

EXPORT void fmi3FreeInstance(fmi3Instance c)
{
    Instance *i = c;
    if (i && i->me) {
        if (python_alive()) {
            int g = py.PyGILState_Ensure();
            me_release(i, 1);
            py.PyGILState_Release(g);
        } else {
            me_release(i, 0);   /* the interpreter is gone: its objects with it */
        }
    }
    release_instance(i);
}

EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n,
                                      const fmi3String categories[])
{
    (void)n; (void)categories;      /* the FMUs declare no log categories of their own */
    Instance *i = c;
    if (!i) return fmi3Error;
    i->host_logging = on;
    return fmi3OK;
}

/* ---- the life cycle ---- */

EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolDefined,
                                              fmi3Float64 tol, fmi3Float64 start,
                                              fmi3Boolean stopDefined, fmi3Float64 stop)
{
    fmi3Status s = setup_experiment(c, __func__, tolDefined, tol, start, stopDefined, stop);
    return s > fmi3Warning ? s : no_arguments(c, C_ENTER, 1, __func__);
}

EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance c)
{
    return no_arguments(c, C_EXIT, 1, __func__);
}

EXPORT fmi3Status fmi3Terminate(fmi3Instance c)
{
    return no_arguments(c, C_TERMINATE, 0, __func__);
}

EXPORT fmi3Status fmi3Reset(fmi3Instance c)
{
    Instance *i = c;
    fmi3Status s = reset(i, __func__);
    if (s != fmi3OK || !i->me) return s;
    int g = py.PyGILState_Ensure();      /* the new slave's Model Exchange callables */
    me_release(i, 1);
    if (me_attach(i) != 0) i->dead = 1;
    py.PyGILState_Release(g);
    return i->dead ? fmi3Error : fmi3OK;
}

EXPORT fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean noPrior,
                             fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                             fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    (void)noPrior;
    Instance *i = c;
    if (i && i->me) return refused(i, __func__, "the instance was made by "
                                   "fmi3InstantiateModelExchange");
    fmi3Status s = do_step(i, __func__, t, h);
    if (eventHandlingNeeded) *eventHandlingNeeded = false;
    if (earlyReturn) *earlyReturn = false;
    if (terminateSimulation) *terminateSimulation = i && i->wants_to_terminate;
    if (lastSuccessfulTime) *lastSuccessfulTime = i ? i->last_successful_time : t;
    return s;
}

/* ---- variables ---- */

/* The slave's time, for the independent variable (GIL held); NaN when it cannot say. */
static double current_time(Instance *i)
{
    PyObj *stepper = py.PyObject_GetAttrString(i->slave, "_stepper");
    PyObj *t = stepper ? py.PyObject_GetAttrString(stepper, "t") : NULL;
    double v = t ? py.PyFloat_AsDouble(t) : NAN;
    decref(t);
    decref(stepper);
    clear_error(i);
    return v;
}

/* fmi3GetFloat64 of a list naming the independent variable: one value at a time (GIL held). */
static Status get_with_time(Instance *i, VR, double values[])
{
    Status s = ST_OK;
    for (size_t k = 0; k < nvr && s <= ST_ERROR && !i->dead; k++) {
        if (vr[k] == i->time_vr) {
            values[k] = current_time(i);
        } else {
            Status one = get_values(i, C_GET_REAL, REAL, &vr[k], 1, &values[k]);
            if (one > s) s = one;
        }
    }
    return s;
}

/* Arrays are not used (every variable is a scalar): one value per value reference. */
static int scalars(Instance *i, const char *function, size_t nvr, size_t n_values)
{
    if (n_values == nvr) return 1;
    char text[160];
    snprintf(text, sizeof text, "%zu values for %zu value references; this FMU's variables "
             "are scalars", n_values, nvr);
    refused(i, function, text);
    return 0;
}

EXPORT fmi3Status fmi3GetFloat64(fmi3Instance c, VR, fmi3Float64 values[], size_t nValues)
{
    Instance *i = c;
    ENTER(i);
    if (!scalars(i, __func__, nvr, nValues)) return fmi3Error;
    size_t k = 0;
    if (i->me)          /* time or a derivative: the Model Exchange getter */
        while (k < nvr && vr[k] < i->time_vr) k++;
    else
        while (k < nvr && vr[k] != i->time_vr) k++;
    GIL_TAKE();
    fmi3Status s = k == nvr ? get_values(i, C_GET_REAL, REAL, vr, nvr, values)
                 : i->me ? me_get_real(i, vr, nvr, values)
                         : get_with_time(i, vr, nvr, values);
    GIL_GIVE();
    return finish(i, s);
}

#define SETTER(function, kind, type, which) \
    EXPORT fmi3Status function(fmi3Instance c, VR, const type v[], size_t nValues) \
    { \
        Instance *i = c; \
        ENTER(i); \
        if (!scalars(i, __func__, nvr, nValues)) return fmi3Error; \
        GIL_TAKE(); \
        fmi3Status s = set_values(i, which, kind, vr, nvr, v); \
        GIL_GIVE(); \
        return finish(i, s); \
    }
#define GETTER(function, kind, type, which) \
    EXPORT fmi3Status function(fmi3Instance c, VR, type v[], size_t nValues) \
    { \
        Instance *i = c; \
        ENTER(i); \
        if (!scalars(i, __func__, nvr, nValues)) return fmi3Error; \
        GIL_TAKE(); \
        fmi3Status s = get_values(i, which, kind, vr, nvr, v); \
        GIL_GIVE(); \
        return finish(i, s); \
    }
SETTER(fmi3SetFloat64, REAL, fmi3Float64, C_SET_REAL)
SETTER(fmi3SetInt32, INTEGER, fmi3Int32, C_SET_INTEGER)
SETTER(fmi3SetBoolean, BOOLEAN, fmi3Boolean, C_SET_BOOLEAN)
SETTER(fmi3SetString, STRING, fmi3String, C_SET_STRING)
GETTER(fmi3GetInt32, INTEGER, fmi3Int32, C_GET_INTEGER)
GETTER(fmi3GetBoolean, BOOLEAN, fmi3Boolean, C_GET_BOOLEAN)
GETTER(fmi3GetString, STRING, fmi3String, C_GET_STRING)

/* A type no variable of these FMUs has: nothing to do for no value references, else Error. */
static fmi3Status no_such_type(fmi3Instance c, const char *function, size_t nvr)
{
    Instance *i = c;
    if (!i) return fmi3Error;
    if (nvr == 0) return fmi3OK;
    return refused(i, function, "this FMU has no variable of this type");
}

#define NO_TYPE(type) \
    EXPORT fmi3Status fmi3Get##type(fmi3Instance c, VR, fmi3##type v[], size_t n) \
    { \
        (void)vr; (void)v; (void)n; \
        return no_such_type(c, __func__, nvr); \
    } \
    EXPORT fmi3Status fmi3Set##type(fmi3Instance c, VR, const fmi3##type v[], size_t n) \
    { \
        (void)vr; (void)v; (void)n; \
        return no_such_type(c, __func__, nvr); \
    }
NO_TYPE(Float32)
NO_TYPE(Int8)
NO_TYPE(UInt8)
NO_TYPE(Int16)
NO_TYPE(UInt16)
NO_TYPE(UInt32)
NO_TYPE(Int64)
NO_TYPE(UInt64)

EXPORT fmi3Status fmi3GetBinary(fmi3Instance c, VR, size_t sizes[], fmi3Binary v[], size_t n)
{
    (void)vr; (void)sizes; (void)v; (void)n;
    return no_such_type(c, __func__, nvr);
}

EXPORT fmi3Status fmi3SetBinary(fmi3Instance c, VR, const size_t sizes[], const fmi3Binary v[],
                                size_t n)
{
    (void)vr; (void)sizes; (void)v; (void)n;
    return no_such_type(c, __func__, nvr);
}

EXPORT fmi3Status fmi3GetClock(fmi3Instance c, VR, fmi3Clock v[])
{
    (void)vr; (void)v;
    return no_such_type(c, __func__, nvr);
}

EXPORT fmi3Status fmi3SetClock(fmi3Instance c, VR, const fmi3Clock v[])
{
    (void)vr; (void)v;
    return no_such_type(c, __func__, nvr);
}

/* ---- FMU states: the slave's state objects, held by the host as fmi3FMUState ---- */

EXPORT fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state)
{
    return get_state(c, __func__, state);
}

EXPORT fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state)
{
    return set_state(c, __func__, state);
}

EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state)
{
    return free_state(c, state);
}

EXPORT fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size)
{
    return serialized_size(c, __func__, state, size);
}

EXPORT fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte out[],
                                        size_t size)
{
    return serialize(c, __func__, state, out, size, "fmi3SerializedFMUStateSize");
}

EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte b[], size_t n,
                                          fmi3FMUState *state)
{
    return deserialize(c, __func__, b, n, state);
}

/* ---- what the FMUs do not support: Error, with the function's name ---- */

static fmi3Status unsupported(fmi3Instance c, const char *function)
{
    Instance *i = c;
    char text[128];
    snprintf(text, sizeof text, "FMI function not supported: %s", function);
    if (i) report(&i->host, i->name, fmi3Error, text);
    return fmi3Error;
}

#define UNSUPPORTED(function, ...) \
    EXPORT fmi3Status function(fmi3Instance c, __VA_ARGS__) \
    { \
        return unsupported(c, __func__); \
    }
#define UNSUPPORTED0(function) \
    EXPORT fmi3Status function(fmi3Instance c) \
    { \
        return unsupported(c, __func__); \
    }

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-parameter"
UNSUPPORTED0(fmi3EnterConfigurationMode)
UNSUPPORTED0(fmi3ExitConfigurationMode)
UNSUPPORTED0(fmi3EvaluateDiscreteStates)
UNSUPPORTED0(fmi3EnterStepMode)
UNSUPPORTED(fmi3GetNumberOfVariableDependencies, fmi3ValueReference vr, size_t *n)
UNSUPPORTED(fmi3GetVariableDependencies, fmi3ValueReference dependent,
            size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
            size_t elementIndicesOfIndependents[], fmi3DependencyKind kinds[], size_t n)
UNSUPPORTED(fmi3GetDirectionalDerivative, const fmi3ValueReference unknowns[], size_t nu,
            const fmi3ValueReference knowns[], size_t nk, const fmi3Float64 seed[],
            size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
UNSUPPORTED(fmi3GetAdjointDerivative, const fmi3ValueReference unknowns[], size_t nu,
            const fmi3ValueReference knowns[], size_t nk, const fmi3Float64 seed[],
            size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
UNSUPPORTED(fmi3GetOutputDerivatives, VR, const fmi3Int32 orders[], fmi3Float64 values[],
            size_t nValues)
UNSUPPORTED(fmi3GetIntervalDecimal, VR, fmi3Float64 intervals[],
            fmi3IntervalQualifier qualifiers[])
UNSUPPORTED(fmi3GetIntervalFraction, VR, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
            fmi3IntervalQualifier qualifiers[])
UNSUPPORTED(fmi3GetShiftDecimal, VR, fmi3Float64 shifts[])
UNSUPPORTED(fmi3GetShiftFraction, VR, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
UNSUPPORTED(fmi3SetIntervalDecimal, VR, const fmi3Float64 intervals[])
UNSUPPORTED(fmi3SetIntervalFraction, VR, const fmi3UInt64 counters[],
            const fmi3UInt64 resolutions[])
UNSUPPORTED(fmi3SetShiftDecimal, VR, const fmi3Float64 shifts[])
UNSUPPORTED(fmi3SetShiftFraction, VR, const fmi3UInt64 counters[],
            const fmi3UInt64 resolutions[])
UNSUPPORTED(fmi3ActivateModelPartition, fmi3ValueReference clockReference,
            fmi3Float64 activationTime)
#pragma GCC diagnostic pop
