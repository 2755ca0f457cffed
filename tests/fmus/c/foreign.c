/* Small FMI 2.0 co-simulation FMUs in C, as other tools export them, for testing the
 * orchestrator with FMUs that are not ours. One source, one model per -D flag:
 *   MODEL_GAIN     Real u -> Real y = k u + offset (direct feedthrough)
 *   MODEL_COUNTER  Integer input inc, Boolean input enable; Integer output n (sum of
 *                  inc over the steps taken while enable), Boolean output odd
 *   MODEL_STOPPER  Real output t (its time); asks to terminate (fmi2Discard with
 *                  fmi2Terminated) at the first step ending after stop_at
 * With -DREFUSE_RESET, fmi2Reset refuses (fmi2Error, with a logged message), as an FMU
 * that cannot be reset does.
 * Value references: Reals, Integers and Booleans each from 0, as listed in the test's
 * modelDescription.xml. */
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

typedef struct {
    double r[4];
    int i[4];
    int b[4];
    double time;
    int terminated;
    const fmi2CallbackFunctions *cb;
    fmi2String name;
} Instance;

#if defined(MODEL_GAIN)      /* r: 0 u, 1 y, 2 k, 3 offset */
static void update(Instance *m) { m->r[1] = m->r[2] * m->r[0] + m->r[3]; }
static void start(Instance *m) { m->r[2] = 2.0; m->r[3] = 0.0; }
static fmi2Status step(Instance *m, double t, double h) { (void)t; (void)h; return fmi2OK; }
#elif defined(MODEL_COUNTER) /* i: 0 inc, 1 n; b: 0 enable, 1 odd */
static void update(Instance *m) { m->b[1] = (m->i[1] % 2) != 0; }
static void start(Instance *m) { m->i[0] = 1; m->b[0] = 1; }
static fmi2Status step(Instance *m, double t, double h) {
    (void)t; (void)h;
    if (m->b[0]) m->i[1] += m->i[0];
    return fmi2OK;
}
#elif defined(MODEL_STOPPER) /* r: 0 t, 1 stop_at */
static void update(Instance *m) { m->r[0] = m->time; }
static void start(Instance *m) { m->r[1] = 0.5; }
static fmi2Status step(Instance *m, double t, double h) {
    if (t + h > m->r[1] + 1e-12) {
        m->terminated = 1;
        m->cb->logger(m->cb->componentEnvironment, m->name, fmi2Discard, "logStatusDiscard",
                      "stop_at=%g reached at t=%g: asking to terminate", m->r[1], t);
        return fmi2Discard;
    }
    return fmi2OK;
}
#else
#error define MODEL_GAIN, MODEL_COUNTER or MODEL_STOPPER
#endif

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
    m->name = name;
    start(m);
    update(m);
    return m;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean sd, fmi2Real t1) {
    (void)td; (void)tol; (void)sd; (void)t1;
    ((Instance *)c)->time = t0; update((Instance *)c); return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { update((Instance *)c); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
#ifdef REFUSE_RESET
fmi2Status fmi2Reset(fmi2Component c) {
    Instance *m = c;
    m->cb->logger(m->cb->componentEnvironment, m->name, fmi2Error, "logStatusError",
                  "fmi2Reset is not supported");
    return fmi2Error;
}
#else
fmi2Status fmi2Reset(fmi2Component c) { start((Instance *)c); return fmi2OK; }
#endif
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *m = c; update(m);
    for (size_t k = 0; k < n; k++) v[k] = m->r[vr[k]];
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Instance *m = c; update(m);
    for (size_t k = 0; k < n; k++) v[k] = m->i[vr[k]];
    return fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Instance *m = c; update(m);
    for (size_t k = 0; k < n; k++) v[k] = m->b[vr[k]];
    return fmi2OK;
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
    Instance *m = c;
    for (size_t k = 0; k < n; k++) m->b[vr[k]] = v[k];
    return fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)c; (void)vr; (void)n; (void)v; return fmi2Error;
}
#include "fmi2_unsupported.h"
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean nosp) {
    Instance *m = c; (void)nosp;
    fmi2Status s = step(m, t, h);
    if (s == fmi2OK) { m->time = t + h; update(m); }
    return s;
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
