/*
 * ArrayGain: a minimal FMI 3.0 co-simulation FMU with array variables, for the master's tests
 * (tests/orchestration/test_fmi3_arrays.py compiles it and writes its modelDescription.xml).
 *
 *   vr 1  k     Float64 parameter, start 2
 *   vr 2  u[3]  Float64 input array, start 1 2 3
 *   vr 3  y[3]  Float64 output array, y = k u
 *   vr 4  s     Float64 output, the sum of u
 *   vr 5  w[2][2] Float64 parameter array, start 1 2 3 4
 *   vr 6  wsum  Float64 output, w[0][0] + 2 w[0][1] + 3 w[1][0] + 4 w[1][1] (row-major order)
 *   vr 7  steps Float64 output, the number of fmi3DoStep calls
 *
 * fmi3SetFloat64 / fmi3GetFloat64 take each value reference's values in turn, nValues in all
 * (an array's values row-major). fmpy loads every FMI 3.0 function, so the others are stubs that
 * return fmi3Error (never called by the tests).
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdlib.h>

typedef struct {
    double k, u[3], w[4], steps;
} model;

static size_t size_of(unsigned int vr)
{
    switch (vr) {
    case 2: case 3: return 3;
    case 5: return 4;
    case 1: case 4: case 6: case 7: return 1;
    default: return 0;
    }
}

static double *slot(model *m, unsigned int vr, double *out)
{
    switch (vr) {
    case 1: return &m->k;
    case 2: return m->u;
    case 5: return m->w;
    case 7: return &m->steps;
    case 3: for (int i = 0; i < 3; i++) out[i] = m->k * m->u[i]; return out;
    case 4: out[0] = m->u[0] + m->u[1] + m->u[2]; return out;
    case 6: out[0] = m->w[0] + 2 * m->w[1] + 3 * m->w[2] + 4 * m->w[3]; return out;
    default: return NULL;
    }
}

const char *fmi3GetVersion(void) { return "3.0"; }

void *fmi3InstantiateCoSimulation(const char *name, const char *token, const char *resources,
                                  bool visible, bool logging, bool event_mode, bool early,
                                  const unsigned int *req, size_t n_req, void *env,
                                  void *log, void *intermediate)
{
    (void)name; (void)token; (void)resources; (void)visible; (void)logging; (void)event_mode;
    (void)early; (void)req; (void)n_req; (void)env; (void)log; (void)intermediate;
    model *m = calloc(1, sizeof(model));
    if (!m) return NULL;
    m->k = 2;
    for (int i = 0; i < 3; i++) m->u[i] = i + 1;
    for (int i = 0; i < 4; i++) m->w[i] = i + 1;
    return m;
}

void fmi3FreeInstance(void *c) { free(c); }

int fmi3EnterInitializationMode(void *c, bool tol_defined, double tol, double start,
                                bool stop_defined, double stop)
{
    (void)c; (void)tol_defined; (void)tol; (void)start; (void)stop_defined; (void)stop;
    return 0;
}

int fmi3ExitInitializationMode(void *c) { (void)c; return 0; }
int fmi3Terminate(void *c) { (void)c; return 0; }

int fmi3SetFloat64(void *c, const unsigned int *vr, size_t nvr, const double *v, size_t nv)
{
    size_t at = 0;
    double scratch[4];
    for (size_t i = 0; i < nvr; i++) {
        size_t n = size_of(vr[i]);
        double *to = slot(c, vr[i], scratch);
        if (!n || to == scratch || at + n > nv || vr[i] == 7) return 3;
        for (size_t j = 0; j < n; j++) to[j] = v[at + j];
        at += n;
    }
    return at == nv ? 0 : 3;
}

int fmi3GetFloat64(void *c, const unsigned int *vr, size_t nvr, double *v, size_t nv)
{
    size_t at = 0;
    double scratch[4];
    for (size_t i = 0; i < nvr; i++) {
        size_t n = size_of(vr[i]);
        double *from = slot(c, vr[i], scratch);
        if (!n || !from || at + n > nv) return 3;
        for (size_t j = 0; j < n; j++) v[at + j] = from[j];
        at += n;
    }
    return at == nv ? 0 : 3;
}

int fmi3DoStep(void *c, double t, double h, bool no_set, bool *event, bool *terminate,
               bool *early, double *last)
{
    (void)no_set;
    ((model *)c)->steps += 1;
    *event = *terminate = *early = false;
    *last = t + h;
    return 0;
}

#define STUB(name) int name(void) { return 3; }
STUB(fmi3SetDebugLogging) STUB(fmi3InstantiateModelExchange)
STUB(fmi3InstantiateScheduledExecution) STUB(fmi3EnterEventMode) STUB(fmi3Reset)
STUB(fmi3GetFloat32) STUB(fmi3GetInt8) STUB(fmi3GetUInt8) STUB(fmi3GetInt16) STUB(fmi3GetUInt16)
STUB(fmi3GetInt32) STUB(fmi3GetUInt32) STUB(fmi3GetInt64) STUB(fmi3GetUInt64)
STUB(fmi3GetBoolean) STUB(fmi3GetString) STUB(fmi3GetBinary) STUB(fmi3GetClock)
STUB(fmi3SetFloat32) STUB(fmi3SetInt8) STUB(fmi3SetUInt8) STUB(fmi3SetInt16) STUB(fmi3SetUInt16)
STUB(fmi3SetInt32) STUB(fmi3SetUInt32) STUB(fmi3SetInt64) STUB(fmi3SetUInt64)
STUB(fmi3SetBoolean) STUB(fmi3SetString) STUB(fmi3SetBinary) STUB(fmi3SetClock)
STUB(fmi3GetNumberOfVariableDependencies) STUB(fmi3GetVariableDependencies)
STUB(fmi3GetFMUState) STUB(fmi3SetFMUState) STUB(fmi3FreeFMUState)
STUB(fmi3SerializedFMUStateSize) STUB(fmi3SerializeFMUState) STUB(fmi3DeserializeFMUState)
STUB(fmi3GetDirectionalDerivative) STUB(fmi3GetAdjointDerivative)
STUB(fmi3EnterConfigurationMode) STUB(fmi3ExitConfigurationMode) STUB(fmi3GetIntervalDecimal)
STUB(fmi3GetIntervalFraction) STUB(fmi3GetShiftDecimal) STUB(fmi3GetShiftFraction)
STUB(fmi3SetIntervalDecimal) STUB(fmi3SetIntervalFraction) STUB(fmi3SetShiftDecimal)
STUB(fmi3SetShiftFraction) STUB(fmi3EvaluateDiscreteStates) STUB(fmi3UpdateDiscreteStates)
STUB(fmi3EnterContinuousTimeMode) STUB(fmi3CompletedIntegratorStep) STUB(fmi3SetTime)
STUB(fmi3SetContinuousStates) STUB(fmi3GetContinuousStateDerivatives)
STUB(fmi3GetEventIndicators) STUB(fmi3GetContinuousStates)
STUB(fmi3GetNominalsOfContinuousStates) STUB(fmi3GetNumberOfEventIndicators)
STUB(fmi3GetNumberOfContinuousStates) STUB(fmi3EnterStepMode) STUB(fmi3GetOutputDerivatives)
STUB(fmi3ActivateModelPartition)
