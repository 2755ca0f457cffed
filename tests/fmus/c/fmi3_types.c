/* An FMI 3.0 co-simulation FMU in C with a port of every FMI 3.0 scalar type (built
 * by the tests against the FMI 3.0 headers FMPy ships; its modelDescription.xml is
 * written by tests/test_fmi3_types.py), for testing that the orchestrator hosts each:
 *
 *   for each type T of Float32, Float64, Int8, UInt8, Int16, UInt16, Int32, UInt32,
 *   Int64, UInt64, Boolean, String, Binary, Enumeration (index t = 0 .. 13):
 *     value reference 1 + 4t      T input  x
 *                     2 + 4t      T output y = x passed through with the step count n:
 *                                   numbers x + n in T's own arithmetic (the integers
 *                                   wrap as C's fixed-width types do), Boolean x xor
 *                                   (n odd), String x "#" n, Binary x and one byte n,
 *                                   Enumeration x as it is
 *                     3 + 4t      T input  array of 3 (declared only by the FMU that
 *                     4 + 4t      T output array of 3   tests their refusal), element
 *                                   e as the scalar with n + e
 *   value reference 0: time. No event mode, no early return, no clocks. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi3Functions.h"

enum { F32, F64, I8, U8, I16, U16, I32, U32, I64, U64, BOOL, STR, BIN, ENUM, N_TYPES };
#define N_VR (1 + 4 * N_TYPES)
#define SIZE 64

typedef struct {
    float f; double d; int64_t i; uint64_t u; bool b;
    char s[SIZE]; uint8_t bin[SIZE]; size_t n_bin;
} Value;

typedef struct {
    Value v[N_VR][3];
    double time;
    long steps;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} Instance;

static int type_of(fmi3ValueReference vr) { return vr == 0 ? -1 : (int)((vr - 1) / 4); }
static int role(fmi3ValueReference vr) { return (int)((vr - 1) % 4); }   /* 0 x, 1 y, 2, 3 */
static int count(fmi3ValueReference vr) { return role(vr) >= 2 ? 3 : 1; }
static int settable(fmi3ValueReference vr) { return vr != 0 && role(vr) % 2 == 0; }

static void pass(int t, const Value *x, Value *y, long n)
{
    switch (t) {
    case F32: y->f = x->f + (float)n; break;
    case F64: y->d = x->d + (double)n; break;
    case I8: y->i = (int8_t)(uint8_t)((uint64_t)x->i + (uint64_t)n); break;
    case I16: y->i = (int16_t)(uint16_t)((uint64_t)x->i + (uint64_t)n); break;
    case I32: y->i = (int32_t)(uint32_t)((uint64_t)x->i + (uint64_t)n); break;
    case I64: y->i = (int64_t)((uint64_t)x->i + (uint64_t)n); break;
    case U8: y->u = (uint8_t)(x->u + (uint64_t)n); break;
    case U16: y->u = (uint16_t)(x->u + (uint64_t)n); break;
    case U32: y->u = (uint32_t)(x->u + (uint64_t)n); break;
    case U64: y->u = x->u + (uint64_t)n; break;
    case BOOL: y->b = x->b != (n % 2 == 1); break;
    case STR: snprintf(y->s, SIZE, "%.40s#%ld", x->s, n); break;
    case BIN:
        y->n_bin = x->n_bin < SIZE - 1 ? x->n_bin : SIZE - 1;
        memcpy(y->bin, x->bin, y->n_bin);
        y->bin[y->n_bin++] = (uint8_t)n;
        break;
    case ENUM: y->i = x->i; break;
    }
}

static void update(Instance *m)
{
    m->v[0][0].d = m->time;
    for (int t = 0; t < N_TYPES; t++) {
        pass(t, &m->v[1 + 4 * t][0], &m->v[2 + 4 * t][0], m->steps);
        for (int e = 0; e < 3; e++)
            pass(t, &m->v[3 + 4 * t][e], &m->v[4 + 4 * t][e], m->steps + e);
    }
}

static void start(Instance *m)
{
    memset(m->v, 0, sizeof m->v);
    for (int a = 0; a < 2; a++) {      /* the inputs' start values, as declared */
        for (int e = 0; e < (a ? 3 : 1); e++) {
            int o = a ? 3 : 1;
            m->v[o + 4 * F32][e].f = 0.1f;
            m->v[o + 4 * F64][e].d = 0.25;
            m->v[o + 4 * I8][e].i = 125;
            m->v[o + 4 * U8][e].u = 253;
            m->v[o + 4 * I16][e].i = 32765;
            m->v[o + 4 * U16][e].u = 65533;
            m->v[o + 4 * I32][e].i = 2147483645;
            m->v[o + 4 * U32][e].u = 4294967293u;
            m->v[o + 4 * I64][e].i = INT64_MAX - 2;
            m->v[o + 4 * U64][e].u = UINT64_MAX - 2;
            m->v[o + 4 * BOOL][e].b = false;
            strcpy(m->v[o + 4 * STR][e].s, "s");
            m->v[o + 4 * BIN][e].bin[0] = 0x0a;
            m->v[o + 4 * BIN][e].bin[1] = 0x0b;
            m->v[o + 4 * BIN][e].n_bin = 2;
            m->v[o + 4 * ENUM][e].i = 2;
        }
    }
    m->time = 0.0;
    m->steps = 0;
}

/* fmi3Get<T> / fmi3Set<T> of the variables of type index T (or T2) */
#define ACCESS(TYPE, NAME, T, T2, FIELD) \
fmi3Status fmi3Get##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, \
                         TYPE v[], size_t nv) { \
    Instance *m = c; size_t k = 0; update(m); \
    for (size_t r = 0; r < nvr; r++) { \
        if (vr[r] >= N_VR || (type_of(vr[r]) != T && type_of(vr[r]) != T2)) return fmi3Error; \
        for (int e = 0; e < count(vr[r]); e++) { \
            if (k == nv) return fmi3Error; \
            v[k++] = (TYPE)m->v[vr[r]][e].FIELD; } } \
    return k == nv ? fmi3OK : fmi3Error; } \
fmi3Status fmi3Set##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, \
                         const TYPE v[], size_t nv) { \
    Instance *m = c; size_t k = 0; \
    for (size_t r = 0; r < nvr; r++) { \
        if (vr[r] >= N_VR || !settable(vr[r]) || \
            (type_of(vr[r]) != T && type_of(vr[r]) != T2)) return fmi3Error; \
        for (int e = 0; e < count(vr[r]); e++) { \
            if (k == nv) return fmi3Error; \
            m->v[vr[r]][e].FIELD = v[k++]; } } \
    return k == nv ? fmi3OK : fmi3Error; }

ACCESS(fmi3Float32, Float32, F32, F32, f)
ACCESS(fmi3Int8, Int8, I8, I8, i)
ACCESS(fmi3UInt8, UInt8, U8, U8, u)
ACCESS(fmi3Int16, Int16, I16, I16, i)
ACCESS(fmi3UInt16, UInt16, U16, U16, u)
ACCESS(fmi3Int32, Int32, I32, I32, i)
ACCESS(fmi3UInt32, UInt32, U32, U32, u)
ACCESS(fmi3Int64, Int64, I64, ENUM, i)
ACCESS(fmi3UInt64, UInt64, U64, U64, u)
ACCESS(fmi3Boolean, Boolean, BOOL, BOOL, b)

/* Float64: time (value reference 0) too */
fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 v[], size_t nv) {
    Instance *m = c; size_t k = 0; update(m);
    for (size_t r = 0; r < nvr; r++) {
        if (vr[r] == 0) { if (k == nv) return fmi3Error; v[k++] = m->time; continue; }
        if (vr[r] >= N_VR || type_of(vr[r]) != F64) return fmi3Error;
        for (int e = 0; e < count(vr[r]); e++) {
            if (k == nv) return fmi3Error;
            v[k++] = m->v[vr[r]][e].d; } }
    return k == nv ? fmi3OK : fmi3Error;
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 v[], size_t nv) {
    Instance *m = c; size_t k = 0;
    for (size_t r = 0; r < nvr; r++) {
        if (vr[r] >= N_VR || !settable(vr[r]) || type_of(vr[r]) != F64) return fmi3Error;
        for (int e = 0; e < count(vr[r]); e++) {
            if (k == nv) return fmi3Error;
            m->v[vr[r]][e].d = v[k++]; } }
    return k == nv ? fmi3OK : fmi3Error;
}
fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String v[], size_t nv) {
    Instance *m = c; size_t k = 0; update(m);
    for (size_t r = 0; r < nvr; r++) {
        if (vr[r] >= N_VR || type_of(vr[r]) != STR) return fmi3Error;
        for (int e = 0; e < count(vr[r]); e++) {
            if (k == nv) return fmi3Error;
            v[k++] = m->v[vr[r]][e].s; } }
    return k == nv ? fmi3OK : fmi3Error;
}
fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String v[], size_t nv) {
    Instance *m = c; size_t k = 0;
    for (size_t r = 0; r < nvr; r++) {
        if (vr[r] >= N_VR || !settable(vr[r]) || type_of(vr[r]) != STR) return fmi3Error;
        for (int e = 0; e < count(vr[r]); e++) {
            if (k == nv || v[k] == NULL) return fmi3Error;
            snprintf(m->v[vr[r]][e].s, SIZE, "%s", v[k++]); } }
    return k == nv ? fmi3OK : fmi3Error;
}
fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         size_t sizes[], fmi3Binary v[], size_t nv) {
    Instance *m = c; size_t k = 0; update(m);
    for (size_t r = 0; r < nvr; r++) {
        if (vr[r] >= N_VR || type_of(vr[r]) != BIN) return fmi3Error;
        for (int e = 0; e < count(vr[r]); e++) {
            if (k == nv) return fmi3Error;
            sizes[k] = m->v[vr[r]][e].n_bin;
            v[k++] = m->v[vr[r]][e].bin; } }
    return k == nv ? fmi3OK : fmi3Error;
}
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const size_t sizes[], const fmi3Binary v[], size_t nv) {
    Instance *m = c; size_t k = 0;
    for (size_t r = 0; r < nvr; r++) {
        if (vr[r] >= N_VR || !settable(vr[r]) || type_of(vr[r]) != BIN) return fmi3Error;
        for (int e = 0; e < count(vr[r]); e++) {
            if (k == nv || sizes[k] > SIZE - 1 || (sizes[k] && v[k] == NULL)) return fmi3Error;
            memcpy(m->v[vr[r]][e].bin, v[k], sizes[k]);
            m->v[vr[r]][e].n_bin = sizes[k++]; } }
    return k == nv ? fmi3OK : fmi3Error;
}

const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean l, size_t n, const fmi3String x[]) {
    (void)c; (void)l; (void)n; (void)x; return fmi3OK;
}
fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String res,
                                          fmi3Boolean visible, fmi3Boolean logging,
                                          fmi3InstanceEnvironment env, fmi3LogMessageCallback log) {
    (void)name; (void)token; (void)res; (void)visible; (void)logging; (void)env; (void)log;
    return NULL;
}
fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res,
                                         fmi3Boolean visible, fmi3Boolean logging,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference required[], size_t nRequired,
                                         fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                         fmi3IntermediateUpdateCallback update_cb) {
    (void)name; (void)token; (void)res; (void)visible; (void)logging; (void)earlyReturnAllowed;
    (void)required; (void)nRequired; (void)update_cb;
    if (eventModeUsed) return NULL;            /* no event mode here */
    Instance *m = (Instance *)calloc(1, sizeof(Instance));
    m->env = env;
    m->log = log;
    start(m);
    update(m);
    return m;
}
fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String res,
                                               fmi3Boolean visible, fmi3Boolean logging,
                                               fmi3InstanceEnvironment env,
                                               fmi3LogMessageCallback log,
                                               fmi3ClockUpdateCallback clock,
                                               fmi3LockPreemptionCallback lock,
                                               fmi3UnlockPreemptionCallback unlock) {
    (void)name; (void)token; (void)res; (void)visible; (void)logging; (void)env; (void)log;
    (void)clock; (void)lock; (void)unlock;
    return NULL;
}
void fmi3FreeInstance(fmi3Instance c) { free(c); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    ((Instance *)c)->time = startTime;
    return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { update((Instance *)c); return fmi3OK; }
fmi3Status fmi3EnterEventMode(fmi3Instance c) { (void)c; return fmi3Error; }
fmi3Status fmi3Terminate(fmi3Instance c) { (void)c; return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { start((Instance *)c); return fmi3OK; }

#define FMI3_HAS_TYPES       /* every type: this file's own getters and setters */
#define FMI3_HAS_SCHEDULED
#include "fmi3_unsupported.h"
fmi3Status fmi3EnterStepMode(fmi3Instance c) { (void)c; return fmi3OK; }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 order[], fmi3Float64 v[], size_t nv) {
    (void)c; (void)vr; (void)nvr; (void)order; (void)v; (void)nv; return fmi3Error;
}
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean nosp,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Instance *m = c; (void)nosp;
    m->time = t + h;
    m->steps++;
    update(m);
    *eventHandlingNeeded = false;
    *earlyReturn = false;
    *terminateSimulation = false;
    *lastSuccessfulTime = m->time;
    return fmi3OK;
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clock, fmi3Float64 t) {
    (void)c; (void)clock; (void)t; return fmi3Error;
}
