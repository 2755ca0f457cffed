/* A feedthrough FMI 2.0 co-simulation FMU for algebraic-loop tests:
 *   Real input u, Real output y = a u^2 + k u + c + s t (t: the FMU's time),
 *   parameters a, k, c, s. It implements fmi2GetDirectionalDerivative
 *   (dy = (2 a u + k) du); whether a master may use it is the model description's
 *   providesDirectionalDerivative, which the test writes.
 * Value references: 0 u, 1 y, 2 a, 3 k, 4 c, 5 s. */
#include <stdlib.h>
#include "fmi2Functions.h"

typedef struct {
    double r[6];
    double time;
} Instance;

static void update(Instance *m) {
    double u = m->r[0];
    m->r[1] = m->r[2] * u * u + m->r[3] * u + m->r[4] + m->r[5] * m->time;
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
    Instance *m = (Instance *)calloc(1, sizeof(Instance));
    m->r[3] = 1.0;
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
fmi2Status fmi2Reset(fmi2Component c) {
    Instance *m = c;
    for (int k = 0; k < 6; k++) m->r[k] = 0.0;
    m->r[3] = 1.0; m->time = 0.0; update(m);
    return fmi2OK;
}
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *m = c; update(m);
    for (size_t k = 0; k < n; k++) {
        if (vr[k] > 5) return fmi2Error;
        v[k] = m->r[vr[k]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] > 5) return fmi2Error;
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
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference z[], size_t nz,
                                        const fmi2ValueReference u[], size_t nu,
                                        const fmi2Real du[], fmi2Real dz[]) {
    Instance *m = c;
    for (size_t i = 0; i < nz; i++) {
        if (z[i] != 1) return fmi2Error;        /* only y is an unknown */
        dz[i] = 0.0;
        for (size_t j = 0; j < nu; j++) {
            if (u[j] != 0) return fmi2Error;    /* only u is a known */
            dz[i] += (2.0 * m->r[2] * m->r[0] + m->r[3]) * du[j];
        }
    }
    return fmi2OK;
}
#define FMI2_HAS_DIRECTIONAL /* fmi2GetDirectionalDerivative: above */
#include "fmi2_unsupported.h"
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean nosp) {
    Instance *m = c; (void)nosp;
    m->time = t + h; update(m);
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
