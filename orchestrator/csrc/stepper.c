/* The master's base steps in C: the compiled twin of the loop in
 * orchestrator/master.py (Master._loop_python), which stays the readable reference.
 *
 * A schedule is the list of FMI calls of one base step (doStep, fmi2Get*, fmi2Set*)
 * and of loads of input-table values into the bus, compiled once in Python;
 * schedules link to the next one. This file runs them over
 * many steps with no Python in between: each call's status is checked, the Real
 * outputs are tested for NaN and inf after each step's exchange, and one row is
 * recorded per communication point. On anything but fmi2OK it returns to Python,
 * saying where, and Python reports it (and, for a warning, resumes after it).
 *
 * Times are those of master.py: t_k = (start_ticks + k step_ticks) / 1e9, integer
 * nanoseconds converted exactly and divided once, so every double is the same.
 * C99, no FMI header needed: the FMI 2.0 and 3.0 types are spelled out
 * (fmi2Component is a void pointer, fmi2ValueReference an unsigned int, fmi2Real a
 * double, fmi2Integer and fmi2Boolean an int, fmi2Status an int-sized enum; FMI 3.0
 * below). */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <string.h>

enum { STEP = 0, GET_REAL = 1, GET_INT = 2, SET_REAL = 3, SET_INT = 4, LOAD_REAL = 5,
       LOAD_INT = 6, STEP3 = 7, GET_REAL3 = 8, GET_INT3 = 9, SET_REAL3 = 10,
       SET_INT3 = 11 };
#define NON_FINITE (-1)
#define STEP_FLAGGED (-2)    /* fmi3DoStep returned fmi3OK with a flag set */

typedef int (*do_step_fn)(void *, double, double, int);
typedef int (*get_real_fn)(void *, const unsigned int *, size_t, double *);
typedef int (*set_real_fn)(void *, const unsigned int *, size_t, const double *);
typedef int (*get_int_fn)(void *, const unsigned int *, size_t, int *);
typedef int (*set_int_fn)(void *, const unsigned int *, size_t, const int *);
/* FMI 3.0: fmi3Instance a void pointer, fmi3ValueReference a uint32, fmi3Float64 a
 * double, fmi3Int32 an int32, fmi3Boolean a C bool; gets and sets take nValues */
typedef int (*do_step3_fn)(void *, double, double, bool, bool *, bool *, bool *, double *);
typedef int (*get_real3_fn)(void *, const unsigned int *, size_t, double *, size_t);
typedef int (*set_real3_fn)(void *, const unsigned int *, size_t, const double *, size_t);
typedef int (*get_int3_fn)(void *, const unsigned int *, size_t, int *, size_t);
typedef int (*set_int3_fn)(void *, const unsigned int *, size_t, const int *, size_t);

/* fmi3DoStep's out-arguments, kept by the Python Slave3 (same layout) */
typedef struct {
    bool event_handling_needed, terminate_simulation, early_return;
    double last_successful_time;
} step3_out;

typedef struct {
    int kind;
    void *function;           /* the FMU's fmi2DoStep, fmi2Get* or fmi2Set* */
    void *component;
    const unsigned int *refs;
    size_t n;
    void *values;             /* get: its slots in the bus; set: the values passed */
    const long *gather;       /* set: the source slot of each value; NULL: values is
                                 the bus itself (contiguous sources) */
    const double *factor;     /* set: value = factor * source + offset; NULL: 1, 0 */
    const double *offset;
    long multiple;            /* step: the component steps every `multiple` steps */
    const void *table;        /* load: rows of n values, one per grid point; after
                                 base step k, row k + 1 goes to `values` (the bus) */
} stepper_op;

typedef struct {
    const stepper_op *ops;
    int n_ops;
    int next;                 /* the schedule of the following base step */
} stepper_schedule;

typedef struct {
    long long start_ticks, step_ticks;
    const double *real_bus;
    long n_real;
    const int *int_bus;
    double *rows;
    long n_columns;
    const long *record_real, *record_real_column;
    long n_record_real;
    const long *record_int, *record_int_column;
    long n_record_int;
    long record_every;        /* a row after step k if k + 1 is a multiple of it */
    long n_steps;             /* ... or the last point, k + 1 == n_steps */
} stepper_run;

int stepper_abi_version(void) { return 4; }

static double grid_time(const stepper_run *r, long k)
{
    return (double)(r->start_ticks + (long long)k * r->step_ticks) / 1e9;
}

static void gather_real(const stepper_run *r, const stepper_op *o)
{
    size_t i;
    double *v = (double *)o->values;
    if (!o->gather) return;
    for (i = 0; i < o->n; i++)
        v[i] = o->factor ? o->factor[i] * r->real_bus[o->gather[i]] + o->offset[i]
                         : r->real_bus[o->gather[i]];
}

static void gather_int(const stepper_run *r, const stepper_op *o)
{
    size_t i;
    int *v = (int *)o->values;
    if (!o->gather) return;
    for (i = 0; i < o->n; i++)
        v[i] = r->int_bus[o->gather[i]];
}

static int run_op(const stepper_run *r, const stepper_op *o, long k)
{
    switch (o->kind) {
    case STEP: {
        double t = grid_time(r, k + 1 - o->multiple);
        double h = grid_time(r, k + 1) - t;
        return ((do_step_fn)o->function)(o->component, t, h, 1);
    }
    case GET_REAL:
        return ((get_real_fn)o->function)(o->component, o->refs, o->n, (double *)o->values);
    case GET_INT:
        return ((get_int_fn)o->function)(o->component, o->refs, o->n, (int *)o->values);
    case SET_REAL:
        gather_real(r, o);
        return ((set_real_fn)o->function)(o->component, o->refs, o->n,
                                          (const double *)o->values);
    case SET_INT:
        gather_int(r, o);
        return ((set_int_fn)o->function)(o->component, o->refs, o->n,
                                         (const int *)o->values);
    case STEP3: {
        double t = grid_time(r, k + 1 - o->multiple);
        double h = grid_time(r, k + 1) - t;
        step3_out *out = (step3_out *)o->values;
        int status = ((do_step3_fn)o->function)(o->component, t, h, true,
                                                &out->event_handling_needed,
                                                &out->terminate_simulation,
                                                &out->early_return,
                                                &out->last_successful_time);
        if (status == 0 && (out->event_handling_needed || out->terminate_simulation ||
                            out->early_return))
            return STEP_FLAGGED;
        return status;
    }
    case GET_REAL3:
        return ((get_real3_fn)o->function)(o->component, o->refs, o->n,
                                           (double *)o->values, o->n);
    case GET_INT3:
        return ((get_int3_fn)o->function)(o->component, o->refs, o->n,
                                          (int *)o->values, o->n);
    case SET_REAL3:
        gather_real(r, o);
        return ((set_real3_fn)o->function)(o->component, o->refs, o->n,
                                           (const double *)o->values, o->n);
    case SET_INT3:
        gather_int(r, o);
        return ((set_int3_fn)o->function)(o->component, o->refs, o->n,
                                          (const int *)o->values, o->n);
    case LOAD_REAL:
        memcpy(o->values, (const double *)o->table + (size_t)(k + 1) * o->n,
               o->n * sizeof(double));
        return 0;
    case LOAD_INT:
        memcpy(o->values, (const int *)o->table + (size_t)(k + 1) * o->n,
               o->n * sizeof(int));
        return 0;
    }
    return 4;                 /* an operation we do not know: fmi2Fatal */
}

/* Base steps *k .. k_end - 1, from schedule *current and its operation *op (0 at a
 * step's start). Returns 0 once k_end is reached; else the status of the call that
 * did not return fmi2OK (*op is then that call: fmi2Warning means it ran),
 * STEP_FLAGGED when an fmi3DoStep returned fmi3OK with a flag set (the step ran;
 * Python reads the flags), or NON_FINITE when a Real output is NaN or infinite after
 * the exchange of step *k (before its row). *row counts the rows recorded (into
 * r->rows, which Python sizes: it passes a k_end that records no more rows than
 * the buffer has room for). */
int stepper_run_steps(const stepper_run *r, const stepper_schedule *schedules,
                      int *current, long *k, long k_end, int *op, long *row)
{
    while (*k < k_end) {
        const stepper_schedule *s = &schedules[*current];
        double *out, t, sum = 0.0;
        long i;
        for (; *op < s->n_ops; (*op)++) {
            int status = run_op(r, &s->ops[*op], *k);
            if (status != 0)
                return status;
        }
        for (i = 0; i < r->n_real; i++)
            sum += r->real_bus[i];
        if (sum - sum != 0.0) {             /* a NaN or an inf, or an overflow */
            for (i = 0; i < r->n_real; i++)
                if (!isfinite(r->real_bus[i]))
                    return NON_FINITE;
        }
        if ((*k + 1) % r->record_every == 0 || *k + 1 == r->n_steps) {
            t = grid_time(r, *k + 1);
            out = r->rows + (*row) * r->n_columns;
            out[0] = t;
            for (i = 0; i < r->n_record_real; i++)
                out[r->record_real_column[i]] = r->real_bus[r->record_real[i]];
            for (i = 0; i < r->n_record_int; i++)
                out[r->record_int_column[i]] = (double)r->int_bus[r->record_int[i]];
            (*row)++;
        }
        *op = 0;
        *current = s->next;
        (*k)++;
    }
    return 0;
}
