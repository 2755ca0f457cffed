/* Small FMI 2.0 model-exchange FMUs in C, as other tools export them, for testing the
 * orchestrator's model-exchange components (their modelDescription.xml is written by
 * tests/me_fmus.py). One source, one model per -D flag:
 *   MODEL_BOUNCINGBALL  h' = v, v' = -g; state event at h = 0 (event indicator h):
 *                       v = -e v, bounces += 1, last_bounce = the event's time; with
 *                       v_min > 0 a bounce slower than v_min leaves the ball at rest
 *                       (v_min = 0: it bounces for ever, faster and faster: Zeno)
 *   MODEL_VANDERPOL     x0' = x1, x1' = mu (1 - x0^2) x1 - x0
 *   MODEL_DECAY         x' = -k x + u (u an input); also a co-simulation FMU, whose
 *                       doStep takes the exact step of a u held over it
 *   MODEL_STAIRCASE     y = height * n with n += 1 at the time events t = n period;
 *                       x' = y; a step event (fmi2CompletedIntegratorStep asks for
 *                       event mode) once x >= reset_at, at which x is set to 0 and
 *                       resets += 1; once n reaches stop_n the FMU asks to terminate
 *                       (fmi2NewDiscreteStates' terminateSimulation)
 * Value references: Reals from 0, Integers from 0, as tests/me_fmus.py lists them. */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

#if defined(MODEL_BOUNCINGBALL)
/* r: 0 h, 1 v, 2 der(h), 3 der(v), 4 g, 5 e, 6 v_min, 7 last_bounce; i: 0 bounces */
#define NX 2
#define NZ 1
static const int STATE[NX] = {0, 1}, DER[NX] = {2, 3};
typedef struct { int resting; } Extra;
static void start(double *r, int *i) { r[0] = 1.0; r[1] = 0.0; r[4] = 9.81; r[5] = 0.7;
    r[6] = 0.0; r[7] = -1.0; i[0] = 0; }
static void derivatives(double *r, const int *i, Extra *x) {
    (void)i; r[2] = r[1]; r[3] = x->resting ? 0.0 : -r[4];
}
static void indicators(const double *r, const Extra *x, double *z) {
    z[0] = x->resting ? 1.0 : r[0];
}
static int event(double *r, int *i, Extra *x, double t, int step_event) {
    (void)step_event;
    if (!x->resting && r[0] <= 0.0 && r[1] < 0.0) {
        r[0] = DBL_MIN;              /* just above the floor: the indicator is not 0 */
        r[1] = -r[5] * r[1];
        i[0] += 1;
        r[7] = t;
        if (r[1] < r[6]) { x->resting = 1; r[0] = 0.0; r[1] = 0.0; }
        return 1;
    }
    return 0;
}
static double next_event(const double *r, const int *i) { (void)r; (void)i; return -1.0; }
static int step_event(const double *r) { (void)r; return 0; }
static int terminate(const double *r, const int *i) { (void)r; (void)i; return 0; }
#elif defined(MODEL_VANDERPOL)
/* r: 0 x0, 1 x1, 2 der(x0), 3 der(x1), 4 mu */
#define NX 2
#define NZ 0
static const int STATE[NX] = {0, 1}, DER[NX] = {2, 3};
typedef struct { int unused; } Extra;
static void start(double *r, int *i) { (void)i; r[0] = 2.0; r[1] = 0.0; r[4] = 1.0; }
static void derivatives(double *r, const int *i, Extra *x) {
    (void)i; (void)x; r[2] = r[1]; r[3] = r[4] * (1.0 - r[0] * r[0]) * r[1] - r[0];
}
static void indicators(const double *r, const Extra *x, double *z) { (void)r; (void)x; (void)z; }
static int event(double *r, int *i, Extra *x, double t, int s) {
    (void)r; (void)i; (void)x; (void)t; (void)s; return 0;
}
static double next_event(const double *r, const int *i) { (void)r; (void)i; return -1.0; }
static int step_event(const double *r) { (void)r; return 0; }
static int terminate(const double *r, const int *i) { (void)r; (void)i; return 0; }
#elif defined(MODEL_DECAY)
/* r: 0 x, 1 der(x), 2 u, 3 k */
#define NX 1
#define NZ 0
#define COSIMULATION
static const int STATE[NX] = {0}, DER[NX] = {1};
typedef struct { int unused; } Extra;
static void start(double *r, int *i) { (void)i; r[0] = 1.0; r[2] = 0.0; r[3] = 2.0; }
static void derivatives(double *r, const int *i, Extra *x) {
    (void)i; (void)x; r[1] = -r[3] * r[0] + r[2];
}
static void indicators(const double *r, const Extra *x, double *z) { (void)r; (void)x; (void)z; }
static int event(double *r, int *i, Extra *x, double t, int s) {
    (void)r; (void)i; (void)x; (void)t; (void)s; return 0;
}
static double next_event(const double *r, const int *i) { (void)r; (void)i; return -1.0; }
static int step_event(const double *r) { (void)r; return 0; }
static int terminate(const double *r, const int *i) { (void)r; (void)i; return 0; }
#elif defined(MODEL_STAIRCASE)
/* r: 0 x, 1 der(x), 2 y, 3 period, 4 height, 5 reset_at; i: 0 n, 1 resets, 2 stop_n */
#define NX 1
#define NZ 0
static const int STATE[NX] = {0}, DER[NX] = {1};
typedef struct { int unused; } Extra;
static void start(double *r, int *i) { r[0] = 0.0; r[3] = 0.25; r[4] = 1.0; r[5] = 1e300;
    i[0] = 0; i[1] = 0; i[2] = 1 << 30; }
static int terminate(const double *r, const int *i) { (void)r; return i[0] >= i[2]; }
static void derivatives(double *r, const int *i, Extra *x) {
    (void)x; r[2] = r[4] * i[0]; r[1] = r[2];
}
static void indicators(const double *r, const Extra *x, double *z) { (void)r; (void)x; (void)z; }
static double next_event(const double *r, const int *i) { return (i[0] + 1) * r[3]; }
static int event(double *r, int *i, Extra *x, double t, int is_step_event) {
    (void)x;
    int changed = 0;
    if (t >= next_event(r, i) - 1e-12 * (1.0 + fabs(t))) { i[0] += 1; changed = 1; }
    if (is_step_event && r[0] >= r[5]) { r[0] = 0.0; i[1] += 1; changed = 1; }
    return changed;
}
static int step_event(const double *r) { return r[0] >= r[5]; }
#else
#error define MODEL_BOUNCINGBALL, MODEL_VANDERPOL, MODEL_DECAY or MODEL_STAIRCASE
#endif

typedef struct {
    double r[8];
    int i[4];
    double time;
    Extra extra;
    int step_event;                  /* completedIntegratorStep asked for event mode */
    const fmi2CallbackFunctions *cb;
    fmi2String name;
} Instance;

/* the derivatives, and the outputs computed from the states (the staircase's y) */
static void update(Instance *m) { derivatives(m->r, m->i, &m->extra); }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean l, size_t n, const fmi2String x[]) {
    (void)c; (void)l; (void)n; (void)x; return fmi2OK;
}
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String res, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean logging) {
    (void)guid; (void)res; (void)visible; (void)logging;
#ifndef COSIMULATION
    if (type != fmi2ModelExchange) return NULL;
#endif
    (void)type;
    Instance *m = (Instance *)calloc(1, sizeof(Instance));
    m->cb = cb;
    m->name = name;
    start(m->r, m->i);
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
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { update((Instance *)c); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) {
    Instance *m = c;
    memset(&m->extra, 0, sizeof m->extra);
    start(m->r, m->i); update(m); return fmi2OK;
}
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *m = c; update(m);
    for (size_t k = 0; k < n; k++) v[k] = m->r[vr[k]];
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) v[k] = m->i[vr[k]];
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)c; (void)vr; (void)n; (void)v; return fmi2Error;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)c; (void)vr; (void)n; (void)v; return fmi2Error;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) m->r[vr[k]] = v[k];
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) m->i[vr[k]] = v[k];
    return fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)c; (void)vr; (void)n; (void)v; return fmi2Error;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)c; (void)vr; (void)n; (void)v; return fmi2Error;
}
#include "fmi2_unsupported.h"

/* -- model exchange ----------------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    Instance *m = c;
    int changed = event(m->r, m->i, &m->extra, m->time, m->step_event);
    m->step_event = 0;
    update(m);
    double next = next_event(m->r, m->i);
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = terminate(m->r, m->i) ? fmi2True : fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = changed ? fmi2True : fmi2False;
    info->nextEventTimeDefined = next >= 0.0 ? fmi2True : fmi2False;
    info->nextEventTime = next;
    return fmi2OK;
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean nosp,
                                       fmi2Boolean *enter, fmi2Boolean *terminate) {
    Instance *m = c; (void)nosp;
    m->step_event = step_event(m->r);
    *enter = m->step_event ? fmi2True : fmi2False;
    *terminate = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { ((Instance *)c)->time = t; return fmi2OK; }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Instance *m = c;
    for (size_t k = 0; k < nx && k < NX; k++) m->r[STATE[k]] = x[k];
    return fmi2OK;
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    Instance *m = c; update(m);
    for (size_t k = 0; k < nx && k < NX; k++) dx[k] = m->r[DER[k]];
    return fmi2OK;
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    Instance *m = c;
    double all[NZ + 1];
    indicators(m->r, &m->extra, all);
    for (size_t k = 0; k < nz && k < NZ; k++) z[k] = all[k];
    return fmi2OK;
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Instance *m = c;
    for (size_t k = 0; k < nx && k < NX; k++) x[k] = m->r[STATE[k]];
    return fmi2OK;
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    (void)c;
    for (size_t k = 0; k < nx; k++) x[k] = 1.0;
    return fmi2OK;
}

/* -- co-simulation (MODEL_DECAY only: the others refuse to step) ------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean nosp) {
    Instance *m = c; (void)nosp;
#ifdef COSIMULATION
    double a = exp(-m->r[3] * h);
    m->r[0] = a * m->r[0] + m->r[2] * (1.0 - a) / m->r[3];
    m->time = t + h;
    return fmi2OK;
#else
    (void)m; (void)t; (void)h; return fmi2Error;
#endif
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
    (void)c; (void)k; (void)v; return fmi2Discard;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    (void)c; (void)k; (void)v; return fmi2Discard;
}
