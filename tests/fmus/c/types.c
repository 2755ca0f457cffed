/* An FMI 2.0 co-simulation FMU in C with one port of every FMI 2.0 type, for testing
 * the orchestrator's handling of Real, Integer, Boolean, Enumeration and String
 * variables (its modelDescription.xml is written by tests/typed_fmus.py):
 *
 *   Real     x (input)        y = gain x + offset        output, direct feedthrough
 *                             integral += x h            output, state
 *            gain (parameter, min -10, max 10), offset, stop_at (parameter)
 *   Integer  count_in (input) count += count_in, at most limit   output, state
 *            limit (parameter, min 0, max 1000)
 *   Enum     mode_in (input)  mode = (mode - 1 + mode_in - 1) % 3 + 1   output, state
 *            (Mode: Off = 1, Slow = 2, Fast = 3)   initial_mode (parameter): mode's start
 *   Boolean  flag_in (input)  flag = flag_in xor (count is odd)  output, feedthrough
 *            stop_completes (parameter)
 *   String   text_in (input)  text = label "|" text_in            output, feedthrough
 *            label (parameter, start "Set me!")
 *
 * A terminate request at stop_at: the step that reaches stop_at (t + h >= stop_at)
 * either completes (stop_completes: states advanced, time t + h) or does not (time
 * stays t), and returns fmi2Discard with fmi2Terminated true; fmi2LastSuccessfulTime
 * is the time reached. Value references: each type from 0 (Enumerations with the
 * Integers), as listed above. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

enum { X, Y, INTEGRAL, GAIN, OFFSET, STOP_AT, N_REAL };
enum { COUNT_IN, COUNT, LIMIT, MODE_IN, MODE, INITIAL_MODE, N_INT };
enum { FLAG_IN, FLAG, STOP_COMPLETES, N_BOOL };
enum { TEXT_IN, TEXT, LABEL, N_STRING };
#define TEXT_SIZE 256

typedef struct {
    double r[N_REAL];
    int i[N_INT];
    int b[N_BOOL];
    char s[N_STRING][TEXT_SIZE];
    double time;
    int terminated;
    const fmi2CallbackFunctions *cb;
    char name[128];
} Instance;

static void update(Instance *m)
{
    m->r[Y] = m->r[GAIN] * m->r[X] + m->r[OFFSET];
    m->b[FLAG] = (m->b[FLAG_IN] != 0) ^ ((m->i[COUNT] % 2) != 0);
    snprintf(m->s[TEXT], TEXT_SIZE, "%s|%s", m->s[LABEL], m->s[TEXT_IN]);
}

static void start(Instance *m)
{
    memset(m->r, 0, sizeof m->r);
    memset(m->i, 0, sizeof m->i);
    memset(m->b, 0, sizeof m->b);
    m->r[GAIN] = 2.0;
    m->r[STOP_AT] = 1e300;
    m->i[COUNT_IN] = 1;
    m->i[LIMIT] = 100;
    m->i[MODE_IN] = 2;
    m->i[INITIAL_MODE] = 1;
    m->i[MODE] = 1;
    m->b[STOP_COMPLETES] = 1;
    strcpy(m->s[TEXT_IN], "");
    strcpy(m->s[LABEL], "Set me!");
    m->time = 0.0;
    m->terminated = 0;
}

static void advance(Instance *m, double h)
{
    m->r[INTEGRAL] += m->r[X] * h;
    m->i[COUNT] += m->i[COUNT_IN];
    if (m->i[COUNT] > m->i[LIMIT]) m->i[COUNT] = m->i[LIMIT];
    m->i[MODE] = (m->i[MODE] - 1 + m->i[MODE_IN] - 1) % 3 + 1;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean l, size_t n, const fmi2String x[]) {
    (void)c; (void)l; (void)n; (void)x; return fmi2OK;
}
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String res, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean logging) {
    (void)guid; (void)res; (void)visible; (void)logging;
    if (type != fmi2CoSimulation) return NULL;
    Instance *m = (Instance *)calloc(1, sizeof(Instance));
    m->cb = cb;
    snprintf(m->name, sizeof m->name, "%s", name);
    start(m);
    update(m);
    return m;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean sd, fmi2Real t1) {
    (void)td; (void)tol; (void)sd; (void)t1;
    ((Instance *)c)->time = t0; return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *m = c;
    if (m->i[INITIAL_MODE] < 1 || m->i[INITIAL_MODE] > 3) {
        m->cb->logger(m->cb->componentEnvironment, m->name, fmi2Error, "logStatusError",
                      "initial_mode=%d is not a Mode", m->i[INITIAL_MODE]);
        return fmi2Error;
    }
    m->i[MODE] = m->i[INITIAL_MODE];
    return fmi2OK;
}
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { start((Instance *)c); return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *m = c; update(m);
    for (size_t k = 0; k < n; k++) { if (vr[k] >= N_REAL) return fmi2Error; v[k] = m->r[vr[k]]; }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Instance *m = c; update(m);
    for (size_t k = 0; k < n; k++) { if (vr[k] >= N_INT) return fmi2Error; v[k] = m->i[vr[k]]; }
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Instance *m = c; update(m);
    for (size_t k = 0; k < n; k++) { if (vr[k] >= N_BOOL) return fmi2Error; v[k] = m->b[vr[k]]; }
    return fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    Instance *m = c; update(m);
    for (size_t k = 0; k < n; k++) { if (vr[k] >= N_STRING) return fmi2Error; v[k] = m->s[vr[k]]; }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) { if (vr[k] >= N_REAL) return fmi2Error; m->r[vr[k]] = v[k]; }
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) { if (vr[k] >= N_INT) return fmi2Error; m->i[vr[k]] = v[k]; }
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) { if (vr[k] >= N_BOOL) return fmi2Error; m->b[vr[k]] = v[k] != 0; }
    return fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= N_STRING || v[k] == NULL) return fmi2Error;
        snprintf(m->s[vr[k]], TEXT_SIZE, "%s", v[k]);
    }
    return fmi2OK;
}
#include "fmi2_unsupported.h"
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean nosp) {
    Instance *m = c; (void)nosp;
    if (m->terminated) return fmi2Error;
    if (t + h >= m->r[STOP_AT] - 1e-12) {
        m->terminated = 1;
        if (m->b[STOP_COMPLETES]) {
            advance(m, h);
            m->time = t + h;
        }
        m->cb->logger(m->cb->componentEnvironment, m->name, fmi2Discard, "logStatusDiscard",
                      "stop_at=%g reached: asking to terminate at t=%g", m->r[STOP_AT],
                      m->time);
        return fmi2Discard;
    }
    advance(m, h);
    m->time = t + h;
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    (void)c; (void)k; (void)v; return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    if (k != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = ((Instance *)c)->time; return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) {
    (void)c; (void)k; (void)v; return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    if (k != fmi2Terminated) return fmi2Discard;
    *v = ((Instance *)c)->terminated; return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    (void)c; (void)k; (void)v; return fmi2Discard;
}
