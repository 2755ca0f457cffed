/* One mass of a spring-damper pair split over two FMI 2.0 co-simulation FMUs, for
 * step-control tests: m x'' = k (x_other - x) + c (v_other - v), the other mass's
 * position and velocity held over a step (inputs), integrated exactly over it (an
 * underdamped oscillator about x_other + (c / k) v_other). It can get and set its
 * FMU state (a copy of the instance).
 * Value references: 0 x_other, 1 v_other (inputs), 2 x, 3 v (outputs, states),
 * 4 m, 5 k, 6 c, 7 x0, 8 v0 (parameters). */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

typedef struct {
    double r[9];
    double time;
} Instance;

static void start(Instance *m) {
    memset(m, 0, sizeof *m);
    m->r[4] = 1.0; m->r[5] = 1.0; m->r[6] = 0.0;
}

/* over h with the inputs held: d = x - x_p, x_p = x_other + (c / k) v_other, v_p = 0 */
static void advance(Instance *m, double h) {
    double mass = m->r[4], k = m->r[5], c = m->r[6];
    double g = c / (2.0 * mass), w0 = sqrt(k / mass), wd = sqrt(w0 * w0 - g * g);
    double xp = m->r[0] + (c / k) * m->r[1];
    double d = m->r[2] - xp, v = m->r[3];
    double e = exp(-g * h), cs = cos(wd * h), sn = sin(wd * h);
    m->r[2] = xp + e * (d * cs + (v + g * d) / wd * sn);
    m->r[3] = e * (v * cs - (w0 * w0 * d + g * v) / wd * sn);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean l, size_t n, const fmi2String x[]) {
    (void)c; (void)l; (void)n; (void)x; return fmi2OK;
}
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String res, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean logging) {
    (void)name; (void)guid; (void)res; (void)cb; (void)visible; (void)logging;
    if (type != fmi2CoSimulation) return NULL;
    Instance *m = (Instance *)malloc(sizeof(Instance));
    start(m);
    return m;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean sd, fmi2Real t1) {
    (void)td; (void)tol; (void)sd; (void)t1;
    ((Instance *)c)->time = t0; return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *m = c; m->r[2] = m->r[7]; m->r[3] = m->r[8]; return fmi2OK;
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { start((Instance *)c); return fmi2OK; }
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] > 8) return fmi2Error;
        v[k] = m->r[vr[k]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] > 8 || vr[k] == 2 || vr[k] == 3) return fmi2Error;
        m->r[vr[k]] = v[k];
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    Instance *copy = (Instance *)malloc(sizeof(Instance));
    if (!copy) return fmi2Error;
    memcpy(copy, c, sizeof(Instance));
    *s = copy;
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    memcpy(c, s, sizeof(Instance)); return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)c; free(*s); *s = NULL; return fmi2OK;
}
#define FMI2_HAS_STATE       /* get, set and free the FMU state: above */
#include "fmi2_unsupported.h"
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean nosp) {
    Instance *m = c; (void)nosp;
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
    (void)c; (void)k; (void)v; return fmi2Discard;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    (void)c; (void)k; (void)v; return fmi2Discard;
}
