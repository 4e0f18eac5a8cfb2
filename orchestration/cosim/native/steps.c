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
 * With rec_every, after every step n with (n + 1) % rec_every == 0 it copies the recorded row
 * (the time t0 + (n + 1) * h, then each column from its slot of Y or U, what the master's
 * Algorithm.row() reads there at that moment) into p->rows, so that the master records a chunk's
 * rows after it (bp_failure BP_FULL: no room left for the row after step n - 1: the rows up to
 * it are recorded, that one not).
 *
 * It also writes the results file's lines (bp_format_row, bp_format_rows): each double as
 * Python's repr() writes it, the shortest digits that read back as the same double (the nearest
 * such, ties to even: what David Gay's dtoa mode 0 gives Python), found with Ryu (Ulf Adams,
 * "Ryu: fast float-to-string conversion", PLDI 2018; its 125-bit tables of powers of 5 computed
 * exactly by the Python side, native_steps.ryu_tables) and laid out as Python's 'r' format does
 * (no exponent for 1e-4 <= |x| < 1e16, then at least one digit after the point; else d.ddde+XX).
 * About 8 times cheaper than repr() per number. Checked against repr() once on 47 million
 * doubles (random bit patterns of every exponent, subnormals, powers of 2 and 10 and their
 * neighbours, integers, short decimals, binary fractions); tests/orchestration/
 * test_native_steps.py repeats that on a sample of each kind.
 *
 * Built on first use by orchestration/native_steps.py (library(), with orchestration/ccompile.py):
 *     cc -std=c99 -O2 -shared -fPIC -ffp-contract=off -o steps-<digest>.so steps.c
 */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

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
    int64_t rec_every;         /* record after each step n with (n + 1) % rec_every == 0 (0: no) */
    int64_t n_rec;             /* recorded columns (after the time) */
    const double *const *rec_src;  /* where each column's value is (a slot of Y or of U) */
    double *rows;              /* rows_cap rows of 1 + n_rec doubles: the time, the columns */
    int64_t rows_cap;
    int64_t rows_done;         /* rows recorded by the last bp_run */
} bp_plan;

/* Where a chunk stopped early. */
enum { BP_NONE = 0, BP_STOPPED = 1, BP_CALL_FAILED = 2, BP_NON_FINITE = 3, BP_FULL = 4 };
enum { BP_SET = 0, BP_DO = 1, BP_GET = 2, BP_ALL = 3 };

typedef struct {
    int64_t kind;      /* BP_NONE (n1 reached), BP_STOPPED, BP_CALL_FAILED, BP_NON_FINITE,
                        * BP_FULL */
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
EXPORT int64_t bp_run(bp_plan *p, int64_t n0, int64_t n1, bp_failure *f)
{
    int64_t lo = 0, hi = p->n_changes;      /* the first change at or after n0 */
    while (lo < hi) {
        int64_t mid = lo + (hi - lo) / 2;
        if (p->change_step[mid] < n0) lo = mid + 1; else hi = mid;
    }
    int64_t k = lo;
    f->kind = BP_NONE;
    p->rows_done = 0;
    for (int64_t n = n0; n < n1; n++) {
        if (p->stop && *p->stop) return fail(f, BP_STOPPED, n, -1, -1, 0);
        double t = p->t0 + (double)n * p->h;
        for (; k < p->n_changes && p->change_step[k] == n; k++)
            p->Y[p->change_slot[k]] = p->change_value[k];
        if (p->jacobi ? jacobi(p, n, t, f) : gauss_seidel(p, n, t, f)) return n;
        if (p->rec_every && (n + 1) % p->rec_every == 0) {
            if (p->rows_done == p->rows_cap)          /* full: the caller records it */
                return fail(f, BP_FULL, n + 1, -1, -1, 0);
            double *row = p->rows + p->rows_done * (1 + p->n_rec);
            row[0] = p->t0 + (double)(n + 1) * p->h;   /* as Python's t0 + (n + 1) * h */
            for (int64_t j = 0; j < p->n_rec; j++) row[1 + j] = *p->rec_src[j];
            p->rows_done++;
        }
    }
    return n1;
}

/* ---- Recording: a row of doubles as CSV text, each number as Python's repr() writes it ---- */

/* 5^i and 2^k / 5^q to 125 bits (Ryu's DOUBLE_POW5_SPLIT and DOUBLE_POW5_INV_SPLIT, low word
 * first), computed exactly by the Python side (native_steps.ryu_tables) and given once. */
#define BP_POW5_BITS 125
#define BP_POW5_INV_BITS 125
#define BP_POW5_N 326
#define BP_POW5_INV_N 342
static const uint64_t (*bp_pow5)[2], (*bp_pow5_inv)[2];

EXPORT int64_t bp_tables(const uint64_t *pow5, const uint64_t *pow5_inv)
{
    bp_pow5 = (const uint64_t (*)[2])pow5;
    bp_pow5_inv = (const uint64_t (*)[2])pow5_inv;
    return BP_POW5_N * 1000 + BP_POW5_INV_N;
}

static inline uint32_t pow5bits(int32_t e) { return (uint32_t)(((e * 1217359) >> 19) + 1); }
static inline uint32_t log10pow2(int32_t e) { return (uint32_t)((e * 78913) >> 18); }
static inline uint32_t log10pow5(int32_t e) { return (uint32_t)((e * 732923) >> 20); }

static inline uint32_t pow5factor(uint64_t v)
{
    uint32_t count = 0;
    for (;;) {
        uint64_t q = v / 5;
        if (v - 5 * q != 0) break;
        v = q;
        count++;
    }
    return count;
}

static inline int multiple_of_pow5(uint64_t v, uint32_t p) { return pow5factor(v) >= p; }
static inline int multiple_of_pow2(uint64_t v, uint32_t p) { return (v & ((1ull << p) - 1)) == 0; }

static inline uint64_t mul_shift(uint64_t m, const uint64_t *mul, int32_t j)
{
    unsigned __int128 b0 = (unsigned __int128)m * mul[0];
    unsigned __int128 b2 = (unsigned __int128)m * mul[1];
    return (uint64_t)(((b0 >> 64) + b2) >> (j - 64));
}

/* The shortest decimal digits that read back as the double of mantissa/exponent bits (m, e),
 * the one nearest to it (ties to even): Ryu (Ulf Adams, PLDI 2018), as David Gay's dtoa mode 0
 * (Python's repr) chooses them. *exp10: the value is digits * 10^exp10. */
static uint64_t shortest(uint64_t ieee_m, uint32_t ieee_e, int32_t *exp10)
{
    int32_t e2;
    uint64_t m2;
    if (ieee_e == 0) {
        e2 = 1 - 1023 - 52 - 2;
        m2 = ieee_m;
    } else {
        e2 = (int32_t)ieee_e - 1023 - 52 - 2;
        m2 = (1ull << 52) | ieee_m;
    }
    const int accept_bounds = (m2 & 1) == 0;
    const uint64_t mv = 4 * m2;
    const uint32_t mm_shift = ieee_m != 0 || ieee_e <= 1;
    uint64_t vr, vp, vm;
    int32_t e10;
    int vm_tz = 0, vr_tz = 0;
    if (e2 >= 0) {
        const uint32_t q = log10pow2(e2) - (e2 > 3);
        e10 = (int32_t)q;
        const int32_t k = BP_POW5_INV_BITS + (int32_t)pow5bits((int32_t)q) - 1;
        const int32_t i = -e2 + (int32_t)q + k;
        const uint64_t *mul = bp_pow5_inv[q];
        vr = mul_shift(4 * m2, mul, i);
        vp = mul_shift(4 * m2 + 2, mul, i);
        vm = mul_shift(4 * m2 - 1 - mm_shift, mul, i);
        if (q <= 21) {
            if (mv % 5 == 0)
                vr_tz = multiple_of_pow5(mv, q);
            else if (accept_bounds)
                vm_tz = multiple_of_pow5(mv - 1 - mm_shift, q);
            else
                vp -= multiple_of_pow5(mv + 2, q);
        }
    } else {
        const uint32_t q = log10pow5(-e2) - (-e2 > 1);
        e10 = (int32_t)q + e2;
        const int32_t i = -e2 - (int32_t)q;
        const int32_t k = (int32_t)pow5bits(i) - BP_POW5_BITS;
        const int32_t j = (int32_t)q - k;
        const uint64_t *mul = bp_pow5[i];
        vr = mul_shift(4 * m2, mul, j);
        vp = mul_shift(4 * m2 + 2, mul, j);
        vm = mul_shift(4 * m2 - 1 - mm_shift, mul, j);
        if (q <= 1) {
            vr_tz = 1;
            if (accept_bounds)
                vm_tz = mm_shift == 1;
            else
                --vp;
        } else if (q < 63) {
            vr_tz = multiple_of_pow2(mv, q);
        }
    }
    int32_t removed = 0;
    uint32_t last = 0;
    uint64_t out;
    if (vm_tz || vr_tz) {
        for (;;) {
            if (vp / 10 <= vm / 10) break;
            uint32_t vm_mod = (uint32_t)(vm % 10);
            vm_tz &= vm_mod == 0;
            vr_tz &= last == 0;
            last = (uint32_t)(vr % 10);
            vr /= 10; vp /= 10; vm /= 10;
            ++removed;
        }
        if (vm_tz) {
            for (;;) {
                if (vm % 10 != 0) break;
                vr_tz &= last == 0;
                last = (uint32_t)(vr % 10);
                vr /= 10; vp /= 10; vm /= 10;
                ++removed;
            }
        }
        if (vr_tz && last == 5 && vr % 2 == 0) last = 4;      /* exactly ...50..0: to even */
        out = vr + ((vr == vm && (!accept_bounds || !vm_tz)) || last >= 5);
    } else {
        int round_up = 0;
        if (vp / 100 > vm / 100) {
            round_up = vr % 100 >= 50;
            vr /= 100; vp /= 100; vm /= 100;
            removed += 2;
        }
        for (;;) {
            if (vp / 10 <= vm / 10) break;
            round_up = vr % 10 >= 5;
            vr /= 10; vp /= 10; vm /= 10;
            ++removed;
        }
        out = vr + (vr == vm || round_up);
    }
    *exp10 = e10 + removed;
    return out;
}

/* repr(x) of a Python float into p (no terminator); returns the end. */
static char *repr_double(double x, char *p)
{
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    const int sign = (int)(bits >> 63);
    const uint64_t ieee_m = bits & ((1ull << 52) - 1);
    const uint32_t ieee_e = (uint32_t)((bits >> 52) & 0x7ff);
    if (ieee_e == 0x7ff) {
        if (ieee_m) { memcpy(p, "nan", 3); return p + 3; }
        if (sign) *p++ = '-';
        memcpy(p, "inf", 3);
        return p + 3;
    }
    if (sign) *p++ = '-';
    if (ieee_e == 0 && ieee_m == 0) { memcpy(p, "0.0", 3); return p + 3; }
    int32_t e10;
    uint64_t v = shortest(ieee_m, ieee_e, &e10);
    char digits[20] = {0};
    int n = 0;
    for (uint64_t w = v; w; w /= 10) n++;
    for (int i = n - 1; i >= 0; i--) { digits[i] = (char)('0' + v % 10); v /= 10; }
    const int32_t decpt = e10 + n;          /* the value is 0.digits * 10^decpt */
    if (decpt > -4 && decpt <= 16) {        /* Python's 'r' format: no exponent */
        if (decpt <= 0) {
            *p++ = '0'; *p++ = '.';
            for (int i = 0; i < -decpt; i++) *p++ = '0';
            memcpy(p, digits, (size_t)n); p += n;
        } else if (decpt < n) {
            memcpy(p, digits, (size_t)decpt); p += decpt;
            *p++ = '.';
            memcpy(p, digits + decpt, (size_t)(n - decpt)); p += n - decpt;
        } else {
            memcpy(p, digits, (size_t)n); p += n;
            for (int i = n; i < decpt; i++) *p++ = '0';
            *p++ = '.'; *p++ = '0';
        }
    } else {
        *p++ = digits[0];
        if (n > 1) {
            *p++ = '.';
            memcpy(p, digits + 1, (size_t)(n - 1)); p += n - 1;
        }
        int32_t e = decpt - 1;
        *p++ = 'e';
        *p++ = e < 0 ? '-' : '+';
        if (e < 0) e = -e;
        if (e >= 100) { *p++ = (char)('0' + e / 100); e %= 100; }
        *p++ = (char)('0' + e / 10);
        *p++ = (char)('0' + e % 10);
    }
    return p;
}

/* Rows of n_cols doubles as CSV lines ("repr,repr,...\n") into out (room for 25 bytes a
 * number: "-2.2250738585072014e-308,"); returns the bytes written. */
EXPORT int64_t bp_format_rows(const double *v, int64_t n_rows, int64_t n_cols, char *out)
{
    char *p = out;
    for (int64_t r = 0; r < n_rows; r++) {
        for (int64_t j = 0; j < n_cols; j++) {
            p = repr_double(v[r * n_cols + j], p);
            *p++ = ',';
        }
        p[-1] = '\n';
    }
    return (int64_t)(p - out);
}

/* One row "repr(t),repr(row[0]),...\n" (the results file's line at time t) into out (room for
 * 25 * (n + 1) bytes); returns the bytes written. */
EXPORT int64_t bp_format_row(double t, const double *row, int64_t n, char *out)
{
    char *p = repr_double(t, out);
    for (int64_t j = 0; j < n; j++) {
        *p++ = ',';
        p = repr_double(row[j], p);
    }
    *p++ = '\n';
    return (int64_t)(p - out);
}

/* The layout the Python side built its ctypes structures for (checked once at load). */
/* ---- FMI 3.0: the same entries, through three shims ----
 *
 * An FMI 3.0 instance's entry has a bp3_instance as its component and these shims as its calls
 * (orchestration/cosim/fmu_instance3.py binds them, for the Python loop too): each makes the
 * FMI 3.0 call of the FMI 2.0 one the loop makes (fmi3SetFloat64 / fmi3GetFloat64 with
 * nValues = nValueReferences, fmi3DoStep with noSetFMUStatePriorToCurrentPoint and its four
 * out-arguments), one more indirect call each; the loop itself is unchanged. An fmi3DoStep that
 * sets terminateSimulation is reported as Discard (or its own worse status), and the flag kept. */
typedef int (*bp3_set_float64)(void *i, const unsigned int *vr, size_t nvr, const double *v,
                               size_t nv);
typedef int (*bp3_get_float64)(void *i, const unsigned int *vr, size_t nvr, double *v,
                               size_t nv);
typedef int (*bp3_do_step)(void *i, double t, double h, bool no_set_prior_state,
                           bool *event_handling_needed, bool *terminate, bool *early_return,
                           double *last_successful_time);

typedef struct {
    void *instance;            /* the fmi3Instance */
    bp3_set_float64 set;
    bp3_do_step do_step;
    bp3_get_float64 get;
    int64_t terminate;         /* set once an fmi3DoStep set terminateSimulation */
} bp3_instance;

EXPORT int bp3_set(void *c, const unsigned int *vr, size_t n, const double *v)
{
    const bp3_instance *w = (const bp3_instance *)c;
    return w->set(w->instance, vr, n, v, n);
}

EXPORT int bp3_get(void *c, const unsigned int *vr, size_t n, double *v)
{
    const bp3_instance *w = (const bp3_instance *)c;
    return w->get(w->instance, vr, n, v, n);
}

EXPORT int bp3_do(void *c, double t, double h, int no_set_prior_state)
{
    bp3_instance *w = (bp3_instance *)c;
    bool event = false, terminate = false, early = false;
    double last = t;
    int s = w->do_step(w->instance, t, h, no_set_prior_state != 0, &event, &terminate, &early,
                       &last);
    if (terminate) {
        w->terminate = 1;
        if (s < 2) s = 2;
    }
    return s;
}

EXPORT int64_t bp_layout(int64_t which)
{
    switch (which) {
    case 0: return (int64_t)sizeof(bp_entry);
    case 1: return (int64_t)sizeof(bp_plan);
    case 2: return (int64_t)sizeof(bp_failure);
    case 3: return (int64_t)sizeof(bp3_instance);
    default: return -1;
    }
}
