/* An FMI 3.0 co-simulation FMU in C (built by the tests against the FMI 3.0 headers
 * FMPy ships; its modelDescription.xml is written by tests/typed_fmus.py), for
 * testing the orchestrator with FMI 3.0 components:
 *
 *   Float64  u (input)     y = k u               output, direct feedthrough
 *                          integral += u h       output, state
 *            k (parameter, min -5, max 5), stop_at (parameter)
 *   Int32    n_in (input)  n += n_in             output, state
 *   Boolean  b_in (input)  b = not b_in          output, direct feedthrough
 *   String   label (parameter)  text = label     output
 *
 * At the step that reaches stop_at, doStep completes the step and sets
 * terminateSimulation; at the step that reaches event_at (parameter) it sets
 * eventHandlingNeeded, as an FMU that needs FMI 3.0's event mode would. Value references: 0 time, then the variables as listed. No
 * event mode, no early return, no clocks: the functions for them return fmi3Error. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi3Functions.h"

enum { TIME, U, Y, INTEGRAL, K, STOP_AT, N_IN, N, B_IN, B, LABEL, TEXT, EVENT_AT, N_VR };
#define TEXT_SIZE 256

typedef struct {
    double r[N_VR];
    int i[N_VR];
    bool b[N_VR];
    char s[N_VR][TEXT_SIZE];
    double time;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    char name[128];
} Instance;

static int is_real(fmi3ValueReference vr) { return vr <= STOP_AT || vr == EVENT_AT; }
static int is_int(fmi3ValueReference vr) { return vr == N_IN || vr == N; }
static int is_bool(fmi3ValueReference vr) { return vr == B_IN || vr == B; }
static int is_string(fmi3ValueReference vr) { return vr == LABEL || vr == TEXT; }

static void update(Instance *m)
{
    m->r[TIME] = m->time;
    m->r[Y] = m->r[K] * m->r[U];
    m->b[B] = !m->b[B_IN];
    snprintf(m->s[TEXT], TEXT_SIZE, "%s", m->s[LABEL]);
}

static void start(Instance *m)
{
    memset(m->r, 0, sizeof m->r);
    memset(m->i, 0, sizeof m->i);
    memset(m->b, 0, sizeof m->b);
    m->r[K] = 2.0;
    m->r[STOP_AT] = 1e300;
    m->r[EVENT_AT] = 1e300;
    m->i[N_IN] = 1;
    strcpy(m->s[LABEL], "three");
    m->time = 0.0;
}

static void say(Instance *m, fmi3Status status, const char *text)
{
    if (m->log) m->log(m->env, status, "log", text);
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
    (void)token; (void)res; (void)visible; (void)logging; (void)earlyReturnAllowed;
    (void)required; (void)nRequired; (void)update_cb;
    if (eventModeUsed) return NULL;            /* no event mode here */
    Instance *m = (Instance *)calloc(1, sizeof(Instance));
    m->env = env;
    m->log = log;
    snprintf(m->name, sizeof m->name, "%s", name);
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

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 v[], size_t nv) {
    Instance *m = c; update(m);
    if (nv != nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) { if (!is_real(vr[k])) return fmi3Error; v[k] = m->r[vr[k]]; }
    return fmi3OK;
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 v[], size_t nv) {
    Instance *m = c;
    if (nv != nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) {
        if (!is_real(vr[k]) || vr[k] == TIME) return fmi3Error;
        m->r[vr[k]] = v[k];
    }
    return fmi3OK;
}
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 v[], size_t nv) {
    Instance *m = c; update(m);
    if (nv != nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) { if (!is_int(vr[k])) return fmi3Error; v[k] = m->i[vr[k]]; }
    return fmi3OK;
}
fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 v[], size_t nv) {
    Instance *m = c;
    if (nv != nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) { if (!is_int(vr[k])) return fmi3Error; m->i[vr[k]] = v[k]; }
    return fmi3OK;
}
fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean v[], size_t nv) {
    Instance *m = c; update(m);
    if (nv != nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) { if (!is_bool(vr[k])) return fmi3Error; v[k] = m->b[vr[k]]; }
    return fmi3OK;
}
fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean v[], size_t nv) {
    Instance *m = c;
    if (nv != nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) { if (!is_bool(vr[k])) return fmi3Error; m->b[vr[k]] = v[k]; }
    return fmi3OK;
}
fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String v[], size_t nv) {
    Instance *m = c; update(m);
    if (nv != nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) { if (!is_string(vr[k])) return fmi3Error; v[k] = m->s[vr[k]]; }
    return fmi3OK;
}
fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String v[], size_t nv) {
    Instance *m = c;
    if (nv != nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) {
        if (!is_string(vr[k]) || v[k] == NULL) return fmi3Error;
        snprintf(m->s[vr[k]], TEXT_SIZE, "%s", v[k]);
    }
    return fmi3OK;
}

#define FMI3_HAS_SCHEDULED   /* fmi3InstantiateScheduledExecution and
                                fmi3ActivateModelPartition are this file's own */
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
    m->r[INTEGRAL] += m->r[U] * h;
    m->i[N] += m->i[N_IN];
    m->time = t + h;
    update(m);
    /* an FMU that wants event handling although the importer said it uses none */
    *eventHandlingNeeded = t + h >= m->r[EVENT_AT] - 1e-12;
    *earlyReturn = false;
    *lastSuccessfulTime = m->time;
    *terminateSimulation = t + h >= m->r[STOP_AT] - 1e-12;
    if (*terminateSimulation) say(m, fmi3OK, "stop_at reached: asking to terminate");
    return fmi3OK;
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clock, fmi3Float64 t) {
    (void)c; (void)clock; (void)t; return fmi3Error;
}
