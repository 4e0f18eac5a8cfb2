/*
 * steps.c - the master's native stepping loop (docs/performance.md, "The native stepping loop").
 *
 * It runs base steps n0 .. n1-1 of the master's plan (orchestration/algorithm.py, Plan) in C,
 * making exactly the FMI calls the Python loop makes (_gauss_seidel / _jacobi), in the same
 * order and with the same doubles, so that a run is bit-identical either way:
 *
 *   per base step n, t = t0 + n * h (as Python's t0 + n * h: the integer converted exactly,
 *   one product, one sum; built with -ffp-contract=off so that no FMA fuses them),
 *   the held time-table changes due at n written into Y, then for each due entry (n % ratio
 *   == 0, in stepping order: the plan's cycle[n % period]):
 *     Gauss-Seidel: in[i] = Y[take[i]], fmi2SetReal, fmi2DoStep(c, t, step, fmi2True),
 *                   fmi2GetReal into its slots of Y, its outputs checked finite;
 *     Jacobi:       every gather + fmi2SetReal, then every fmi2DoStep, then every
 *                   fmi2GetReal, then one finiteness check of all outputs Y[0 .. n_outputs).
 *
 * It stops at the first status > fmi2Warning or non-finite output and says where (bp_failure);
 * Python raises the same errors the Python loop would. It never calls Python and needs no
 * Python header: whether it runs with the GIL held is the caller's choice (ctypes.PyDLL or
 * ctypes.CDLL). It checks *stop (the master's signal flag, if given) before every base step.
 *
 * Built on first use by orchestration/native_steps.py (library(), with orchestration/ccompile.py):
 *     cc -std=c99 -O2 -shared -fPIC -ffp-contract=off -o steps-<digest>.so steps.c
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

typedef int (*bp_set_real)(void *c, const unsigned int *vr, size_t n, const double *v);
typedef int (*bp_do_step)(void *c, double t, double h, int no_set_prior_state);
typedef int (*bp_get_real)(void *c, const unsigned int *vr, size_t n, double *v);

/* One instance in stepping order (mirrors algorithm.Entry and its hot calls). */
typedef struct {
    void *component;
    bp_set_real set_real;
    bp_do_step do_step;
    bp_get_real get_real;
    const unsigned int *in_vr;
    int64_t n_in;              /* 0: no fmi2SetReal (no input connected) */
    const int64_t *take;       /* slots of Y gathered into in_buf */
    double *in_buf;
    const unsigned int *out_vr;
    int64_t n_out;             /* 0: no fmi2GetReal (no output read) */
    double *out;               /* its slots of Y */
    double step;               /* its communication step, s */
    int64_t ratio;             /* due at every n with n % ratio == 0 */
} bp_entry;

typedef struct {
    bp_entry *entries;
    int64_t n_entries;
    int64_t jacobi;            /* 0: Gauss-Seidel */
    double t0, h;              /* start time and base step, s */
    double *Y;
    int64_t n_outputs;         /* Y[0 .. n_outputs): every instance's outputs (Jacobi check) */
    const int64_t *change_step;    /* held time tables: at base step change_step[k] ... */
    const int64_t *change_slot;    /* ... Y[change_slot[k]] = change_value[k]; by step */
    const double *change_value;
    int64_t n_changes;
    const volatile int *stop;  /* nonzero: stop before the next base step (NULL: unchecked) */
} bp_plan;

/* Where a chunk stopped early. */
enum { BP_NONE = 0, BP_STOPPED = 1, BP_CALL_FAILED = 2, BP_NON_FINITE = 3 };
enum { BP_SET = 0, BP_DO = 1, BP_GET = 2, BP_ALL = 3 };

typedef struct {
    int64_t kind;      /* BP_NONE (n1 reached), BP_STOPPED, BP_CALL_FAILED, BP_NON_FINITE */
    int64_t n;         /* the base step it happened at */
    int64_t entry;     /* index into entries (-1: the Jacobi check of all outputs) */
    int64_t call;      /* BP_SET, BP_DO, BP_GET; BP_ALL for the Jacobi check */
    int64_t status;    /* the FMI status of a failed call */
} bp_failure;

#define EXPORT __attribute__((visibility("default")))

static int all_finite(const double *v, int64_t n)
{
    for (int64_t i = 0; i < n; i++)
        if (!isfinite(v[i])) return 0;
    return 1;
}

static int64_t fail(bp_failure *f, int64_t kind, int64_t n, int64_t entry, int64_t call,
                    int64_t status)
{
    f->kind = kind;
    f->n = n;
    f->entry = entry;
    f->call = call;
    f->status = status;
    return n;
}

static void gather(const bp_entry *e, const double *Y)
{
    for (int64_t i = 0; i < e->n_in; i++) e->in_buf[i] = Y[e->take[i]];
}

/* One base step, Gauss-Seidel: each due instance in turn. Returns 0, or 1 with f filled. */
static int gauss_seidel(const bp_plan *p, int64_t n, double t, bp_failure *f)
{
    for (int64_t k = 0; k < p->n_entries; k++) {
        const bp_entry *e = &p->entries[k];
        if (n % e->ratio != 0) continue;
        int s;
        if (e->n_in) {
            gather(e, p->Y);
            if ((s = e->set_real(e->component, e->in_vr, (size_t)e->n_in, e->in_buf)) > 1)
                return fail(f, BP_CALL_FAILED, n, k, BP_SET, s), 1;
        }
        if ((s = e->do_step(e->component, t, e->step, 1)) > 1)
            return fail(f, BP_CALL_FAILED, n, k, BP_DO, s), 1;
        if (e->n_out) {
            if ((s = e->get_real(e->component, e->out_vr, (size_t)e->n_out, e->out)) > 1)
                return fail(f, BP_CALL_FAILED, n, k, BP_GET, s), 1;
            if (!all_finite(e->out, e->n_out))
                return fail(f, BP_NON_FINITE, n, k, BP_GET, 0), 1;
        }
    }
    return 0;
}

/* One base step, Jacobi: every set, every step, every get, one check of all outputs. */
static int jacobi(const bp_plan *p, int64_t n, double t, bp_failure *f)
{
    int s;
    for (int64_t k = 0; k < p->n_entries; k++) {
        const bp_entry *e = &p->entries[k];
        if (n % e->ratio != 0 || !e->n_in) continue;
        gather(e, p->Y);
        if ((s = e->set_real(e->component, e->in_vr, (size_t)e->n_in, e->in_buf)) > 1)
            return fail(f, BP_CALL_FAILED, n, k, BP_SET, s), 1;
    }
    for (int64_t k = 0; k < p->n_entries; k++) {
        const bp_entry *e = &p->entries[k];
        if (n % e->ratio != 0) continue;
        if ((s = e->do_step(e->component, t, e->step, 1)) > 1)
            return fail(f, BP_CALL_FAILED, n, k, BP_DO, s), 1;
    }
    for (int64_t k = 0; k < p->n_entries; k++) {
        const bp_entry *e = &p->entries[k];
        if (n % e->ratio != 0 || !e->n_out) continue;
        if ((s = e->get_real(e->component, e->out_vr, (size_t)e->n_out, e->out)) > 1)
            return fail(f, BP_CALL_FAILED, n, k, BP_GET, s), 1;
    }
    if (!all_finite(p->Y, p->n_outputs))
        return fail(f, BP_NON_FINITE, n, -1, BP_ALL, 0), 1;
    return 0;
}

/* Base steps n0 .. n1-1; returns the step reached: n1, or the step at which it stopped early
 * (f->kind says why; a failed step is not done). */
EXPORT int64_t bp_run(const bp_plan *p, int64_t n0, int64_t n1, bp_failure *f)
{
    int64_t lo = 0, hi = p->n_changes;      /* the first change at or after n0 */
    while (lo < hi) {
        int64_t mid = lo + (hi - lo) / 2;
        if (p->change_step[mid] < n0) lo = mid + 1; else hi = mid;
    }
    int64_t k = lo;
    f->kind = BP_NONE;
    for (int64_t n = n0; n < n1; n++) {
        if (p->stop && *p->stop) return fail(f, BP_STOPPED, n, -1, -1, 0);
        double t = p->t0 + (double)n * p->h;
        for (; k < p->n_changes && p->change_step[k] == n; k++)
            p->Y[p->change_slot[k]] = p->change_value[k];
        if (p->jacobi ? jacobi(p, n, t, f) : gauss_seidel(p, n, t, f)) return n;
    }
    return n1;
}

/* The layout the Python side built its ctypes structures for (checked once at load). */
EXPORT int64_t bp_layout(int64_t which)
{
    switch (which) {
    case 0: return (int64_t)sizeof(bp_entry);
    case 1: return (int64_t)sizeof(bp_plan);
    case 2: return (int64_t)sizeof(bp_failure);
    default: return -1;
    }
}
