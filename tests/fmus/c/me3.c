/* An FMI 3.0 model-exchange FMU in C: the bouncing ball of me.c (h' = v, v' = -g;
 * a state event at h = 0, event indicator h: v = -e v, bounces += 1, last_bounce =
 * the event's time; a bounce slower than v_min leaves it at rest). Its
 * modelDescription.xml is written by tests/me_fmus.py. Value references: 0 time,
 * 1 h, 2 der(h), 3 v, 4 der(v), 5 g, 6 e, 7 v_min, 8 last_bounce (Float64),
 * 9 bounces (Int32). */
#include <float.h>
#include <stdbool.h>
#include <stdlib.h>
#include <string.h>
#include "fmi3Functions.h"

enum { TIME, H, DER_H, V, DER_V, G, E, V_MIN, LAST_BOUNCE, BOUNCES, N_VR };

typedef struct {
    double r[N_VR];
    int bounces;
    int resting;
    double time;
} Instance;

static void start(Instance *m) {
    memset(m, 0, sizeof *m);
    m->r[H] = 1.0; m->r[G] = 9.81; m->r[E] = 0.7; m->r[LAST_BOUNCE] = -1.0;
}
static void update(Instance *m) {
    m->r[TIME] = m->time;
    m->r[DER_H] = m->r[V];
    m->r[DER_V] = m->resting ? 0.0 : -m->r[G];
}

const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean l, size_t n, const fmi3String x[]) {
    (void)c; (void)l; (void)n; (void)x; return fmi3OK;
}
fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String res,
                                          fmi3Boolean visible, fmi3Boolean logging,
                                          fmi3InstanceEnvironment env, fmi3LogMessageCallback log) {
    (void)name; (void)token; (void)res; (void)visible; (void)logging; (void)env; (void)log;
    Instance *m = (Instance *)calloc(1, sizeof(Instance));
    start(m);
    update(m);
    return m;
}
fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res,
                                         fmi3Boolean visible, fmi3Boolean logging,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference required[], size_t nRequired,
                                         fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
                                         fmi3IntermediateUpdateCallback update_cb) {
    (void)name; (void)token; (void)res; (void)visible; (void)logging; (void)eventModeUsed;
    (void)earlyReturnAllowed; (void)required; (void)nRequired; (void)env; (void)log;
    (void)update_cb;
    return NULL;                              /* model exchange only */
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
fmi3Status fmi3EnterEventMode(fmi3Instance c) { (void)c; return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance c) { (void)c; return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { start((Instance *)c); update((Instance *)c); return fmi3OK; }

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 v[], size_t nv) {
    Instance *m = c; update(m);
    if (nv != nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) { if (vr[k] >= BOUNCES) return fmi3Error; v[k] = m->r[vr[k]]; }
    return fmi3OK;
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 v[], size_t nv) {
    Instance *m = c;
    if (nv != nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) {
        if (vr[k] == TIME || vr[k] >= BOUNCES) return fmi3Error;
        m->r[vr[k]] = v[k];
    }
    return fmi3OK;
}
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 v[], size_t nv) {
    Instance *m = c;
    if (nv != nvr) return fmi3Error;
    for (size_t k = 0; k < nvr; k++) { if (vr[k] != BOUNCES) return fmi3Error; v[k] = m->bounces; }
    return fmi3OK;
}
fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 v[], size_t nv) {
    (void)c; (void)vr; (void)nvr; (void)v; (void)nv; return fmi3Error;
}
fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean v[], size_t nv) {
    (void)c; (void)vr; (void)nvr; (void)v; (void)nv; return fmi3Error;
}
fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean v[], size_t nv) {
    (void)c; (void)vr; (void)nvr; (void)v; (void)nv; return fmi3Error;
}
fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String v[], size_t nv) {
    (void)c; (void)vr; (void)nvr; (void)v; (void)nv; return fmi3Error;
}
fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String v[], size_t nv) {
    (void)c; (void)vr; (void)nvr; (void)v; (void)nv; return fmi3Error;
}
#define FMI3_HAS_MODEL_EXCHANGE   /* its own: it is a model-exchange FMU */
#include "fmi3_unsupported.h"

/* -- model exchange ----------------------------------------------------------------- */

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *needed, fmi3Boolean *terminate,
                                    fmi3Boolean *nominals, fmi3Boolean *values,
                                    fmi3Boolean *defined, fmi3Float64 *next) {
    Instance *m = c;
    *needed = false; *terminate = false; *nominals = false; *defined = false; *next = 0.0;
    *values = false;
    if (!m->resting && m->r[H] <= 0.0 && m->r[V] < 0.0) {
        m->r[H] = DBL_MIN;           /* just above the floor: the indicator is not 0 */
        m->r[V] = -m->r[E] * m->r[V];
        m->bounces += 1;
        m->r[LAST_BOUNCE] = m->time;
        if (m->r[V] < m->r[V_MIN]) { m->resting = 1; m->r[H] = 0.0; m->r[V] = 0.0; }
        *values = true;
    }
    update(m);
    return fmi3OK;
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { (void)c; return fmi3OK; }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean nosp, fmi3Boolean *enter,
                                       fmi3Boolean *terminate) {
    (void)c; (void)nosp; *enter = false; *terminate = false; return fmi3OK;
}
fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 t) { ((Instance *)c)->time = t; return fmi3OK; }
fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t n) {
    Instance *m = c;
    if (n != 2) return fmi3Error;
    m->r[H] = x[0]; m->r[V] = x[1];
    return fmi3OK;
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 d[], size_t n) {
    Instance *m = c; update(m);
    if (n != 2) return fmi3Error;
    d[0] = m->r[DER_H]; d[1] = m->r[DER_V];
    return fmi3OK;
}
fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 e[], size_t n) {
    Instance *m = c;
    if (n != 1) return fmi3Error;
    e[0] = m->resting ? 1.0 : m->r[H];
    return fmi3OK;
}
fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) {
    Instance *m = c;
    if (n != 2) return fmi3Error;
    x[0] = m->r[H]; x[1] = m->r[V];
    return fmi3OK;
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) {
    (void)c;
    for (size_t k = 0; k < n; k++) x[k] = 1.0;
    return fmi3OK;
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) { (void)c; *n = 1; return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) { (void)c; *n = 2; return fmi3OK; }

/* -- co-simulation: not offered ------------------------------------------------------ */

fmi3Status fmi3EnterStepMode(fmi3Instance c) { (void)c; return fmi3Error; }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 order[], fmi3Float64 v[], size_t nv) {
    (void)c; (void)vr; (void)nvr; (void)order; (void)v; (void)nv; return fmi3Error;
}
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean nosp,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)c; (void)t; (void)h; (void)nosp; (void)eventHandlingNeeded; (void)terminateSimulation;
    (void)earlyReturn; (void)lastSuccessfulTime; return fmi3Error;
}
