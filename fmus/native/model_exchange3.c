/*
 * model_exchange3.c - the FMI 3.0 Model Exchange functions of the biplane FMUs' binary.
 *
 * Included by biplane_fmu3.c after python_slave.c (one translation unit, as the shared part is):
 * an instance made by fmi3InstantiateModelExchange is the same slave as a co-simulation one,
 * plus the callables of biplane_fmu_support.model_exchange.attach (its CALLS, in the order of
 * the ME_* enum of biplane_fmu3.c), kept in the instance's me_calls. Each function below is one
 * of them: the host sets the time, the states and the inputs, and gets the block's derivatives;
 * sample instants are time events (fmi3UpdateDiscreteStates' nextEventTime); there are no event
 * indicators and fmi3CompletedIntegratorStep asks for nothing.
 */

static const char *const ME_NAMES[N_ME] = {
    "[set_time]", "[set_states]", "[get_states]", "[derivatives]", "[nominals]", "[n_states]",
    "[enter_event_mode]", "[enter_continuous_time_mode]", "[update_discrete_states]",
    "[get_real]"};

/* The slave's Model Exchange callables (GIL held): 0, or -1 with the reason reported. */
static int me_attach(Instance *i)
{
    PyObj *module = py.PyImport_ImportModule("biplane_fmu_support.model_exchange");
    PyObj *attach = module ? py.PyObject_GetAttrString(module, "attach") : NULL;
    PyObj *args[2] = {NULL, i->slave};
    PyObj *r = attach && i->slave ? py.call(attach, args + 1, 1 | ARGUMENTS_OFFSET, NULL) : NULL;
    int ok = r && is_tuple(r) && py.PyTuple_Size(r) == N_ME;
    for (int k = 0; ok && k < N_ME; k++) {
        i->me_calls[k] = py.PyTuple_GetItem(r, k);
        py.Py_IncRef(i->me_calls[k]);
    }
    const char *text = r && !ok ? py.PyUnicode_AsUTF8(r) : NULL;
    clear_error(i);
    if (!ok) report(&i->host, i->name, ST_ERROR, text ? text : "fmi3InstantiateModelExchange "
                    "failed: biplane_fmu_support.model_exchange.attach gave no calls");
    decref(r);
    decref(attach);
    decref(module);
    drain_log(i);
    return ok ? 0 : -1;
}

/* Drop the Model Exchange callables (GIL held when `gil`; else the interpreter is gone). */
static void me_release(Instance *i, int gil)
{
    for (int k = 0; k < N_ME; k++) {
        if (gil) decref(i->me_calls[k]);
        i->me_calls[k] = NULL;
    }
}

/* Every Model Exchange call: a live instance made for Model Exchange. */
#define ME_ENTER(i) \
    do { \
        ENTER(i); \
        if (!(i)->me || !(i)->me_calls[0]) \
            return refused(i, __func__, "the instance was not made by " \
                           "fmi3InstantiateModelExchange"); \
    } while (0)

/* Call `which` with the argument `arg` (a new reference, stolen; NULL: none); GIL held. */
static Status me_plain(Instance *i, int which, PyObj *arg)
{
    PyObj *args[2] = {NULL, arg};
    PyObj *r = py.call(i->me_calls[which], args + 1, (arg ? 1 : 0) | ARGUMENTS_OFFSET, NULL);
    decref(arg);
    if (!r) return fatal(i, ME_NAMES[which], NULL);
    decref(r);
    drain_log(i);
    return ST_OK;
}

/* Call `which` (no argument), which returns `n` floats, into `out` (GIL held). */
static Status me_floats(Instance *i, const char *function, int which, double out[], size_t n)
{
    PyObj *args[1] = {NULL};
    PyObj *r = py.call(i->me_calls[which], args + 1, 0 | ARGUMENTS_OFFSET, NULL);
    if (!r) return fatal(i, ME_NAMES[which], NULL);
    ssize_t size = py.PyList_Size(r);
    int ok = size >= 0;
    for (size_t k = 0; ok && k < n && k < (size_t)size; k++)
        ok = store(REAL, py.PyList_GetItem(r, (ssize_t)k), out, k) == 0;
    decref(r);
    if (!ok) return fatal(i, ME_NAMES[which], "the slave did not return a list of floats");
    drain_log(i);
    if ((size_t)size != n) {
        char text[128];
        snprintf(text, sizeof text, "%zu values asked for; this FMU has %zd continuous states",
                 n, size);
        return refused(i, function, text);
    }
    return ST_OK;
}

/* fmi3GetFloat64 of a Model Exchange instance naming `time` or a derivative (GIL held). */
static Status me_get_real(Instance *i, VR, double values[])
{
    PyObj *vrs = vr_list(NULL, vr, nvr);
    PyObj *args[2] = {NULL, vrs};
    PyObj *r = vrs ? py.call(i->me_calls[ME_GET_REAL], args + 1, 1 | ARGUMENTS_OFFSET, NULL)
                   : NULL;
    decref(vrs);
    int ok = r && py.PyList_Size(r) >= (ssize_t)nvr;
    for (size_t k = 0; ok && k < nvr; k++)
        ok = store(REAL, py.PyList_GetItem(r, (ssize_t)k), values, k) == 0;
    decref(r);
    if (!ok) return fatal(i, ME_NAMES[ME_GET_REAL], "the slave did not return a list of values");
    drain_log(i);
    return ST_OK;
}

EXPORT fmi3Status fmi3EnterEventMode(fmi3Instance c)
{
    Instance *i = c;
    ME_ENTER(i);
    GIL_TAKE();
    fmi3Status s = me_plain(i, ME_ENTER_EVENT_MODE, NULL);
    GIL_GIVE();
    return finish(i, s);
}

EXPORT fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c)
{
    Instance *i = c;
    ME_ENTER(i);
    GIL_TAKE();
    fmi3Status s = me_plain(i, ME_ENTER_CONTINUOUS, NULL);
    GIL_GIVE();
    return finish(i, s);
}

EXPORT fmi3Status fmi3UpdateDiscreteStates(
    fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
    fmi3Boolean *nominalsChanged, fmi3Boolean *valuesChanged, fmi3Boolean *nextEventTimeDefined,
    fmi3Float64 *nextEventTime)
{
    Instance *i = c;
    ME_ENTER(i);
    GIL_TAKE();
    PyObj *args[1] = {NULL};
    PyObj *r = py.call(i->me_calls[ME_UPDATE], args + 1, 0 | ARGUMENTS_OFFSET, NULL);
    int changed = 0;
    double next = NAN;
    fmi3Status s = ST_OK;
    if (r && is_tuple(r) && py.PyTuple_Size(r) == 2) {
        changed = py.PyObject_IsTrue(py.PyTuple_GetItem(r, 0)) > 0;
        next = py.PyFloat_AsDouble(py.PyTuple_GetItem(r, 1));
        clear_error(i);
        drain_log(i);
    } else {
        s = fatal(i, ME_NAMES[ME_UPDATE], "the slave did not return (changed, next time)");
    }
    decref(r);
    GIL_GIVE();
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = false;
    if (terminateSimulation) *terminateSimulation = false;
    if (nominalsChanged) *nominalsChanged = false;
    if (valuesChanged) *valuesChanged = changed;
    if (nextEventTimeDefined) *nextEventTimeDefined = !isnan(next);
    if (nextEventTime) *nextEventTime = isnan(next) ? 0.0 : next;
    return finish(i, s);
}

EXPORT fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noPrior,
                                              fmi3Boolean *enterEventMode,
                                              fmi3Boolean *terminateSimulation)
{
    (void)noPrior;
    Instance *i = c;
    ME_ENTER(i);                    /* no state events, no step events: nothing to ask */
    if (enterEventMode) *enterEventMode = false;
    if (terminateSimulation) *terminateSimulation = false;
    return finish(i, fmi3OK);
}

EXPORT fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time)
{
    Instance *i = c;
    ME_ENTER(i);
    GIL_TAKE();
    PyObj *t = py.PyFloat_FromDouble(time);
    fmi3Status s = t ? me_plain(i, ME_SET_TIME, t) : fatal(i, ME_NAMES[ME_SET_TIME], "no memory");
    GIL_GIVE();
    return finish(i, s);
}

EXPORT fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t n)
{
    Instance *i = c;
    ME_ENTER(i);
    GIL_TAKE();
    PyObj *list = value_list(REAL, x, n);
    fmi3Status s = list ? me_plain(i, ME_SET_STATES, list)
                        : fatal(i, ME_NAMES[ME_SET_STATES], "no memory");
    GIL_GIVE();
    return finish(i, s);
}

#define ME_FLOATS(function, which) \
    EXPORT fmi3Status function(fmi3Instance c, fmi3Float64 out[], size_t n) \
    { \
        Instance *i = c; \
        ME_ENTER(i); \
        GIL_TAKE(); \
        fmi3Status s = me_floats(i, __func__, which, out, n); \
        GIL_GIVE(); \
        return finish(i, s); \
    }
ME_FLOATS(fmi3GetContinuousStates, ME_GET_STATES)
ME_FLOATS(fmi3GetContinuousStateDerivatives, ME_DERIVATIVES)
ME_FLOATS(fmi3GetNominalsOfContinuousStates, ME_NOMINALS)

EXPORT fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n)
{
    Instance *i = c;
    ME_ENTER(i);
    GIL_TAKE();
    PyObj *args[1] = {NULL};
    PyObj *r = py.call(i->me_calls[ME_N_STATES], args + 1, 0 | ARGUMENTS_OFFSET, NULL);
    long count = r ? py.PyLong_AsLong(r) : -1;
    decref(r);
    fmi3Status s = count >= 0 ? ST_OK : fatal(i, ME_NAMES[ME_N_STATES], "no count");
    if (s == ST_OK) drain_log(i);
    GIL_GIVE();
    if (n) *n = count >= 0 ? (size_t)count : 0;
    return finish(i, s);
}

EXPORT fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n)
{
    Instance *i = c;
    ME_ENTER(i);
    if (n) *n = 0;                  /* no state events */
    return finish(i, fmi3OK);
}

EXPORT fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 indicators[], size_t n)
{
    (void)indicators;
    Instance *i = c;
    ME_ENTER(i);
    if (n) return refused(i, __func__, "this FMU has no event indicators");
    return finish(i, fmi3OK);
}
