/* The benchmark's native chain: the smallest FMI 2.0 co-simulation FMUs, so that a
 * co-simulation of them costs what the master costs. One source, one model per -D flag:
 *   MODEL_SOURCE  Real output y = amplitude sin(omega t), t the FMU's time (a state:
 *                 no same-instant dependency)
 *   MODEL_GAIN    Real input u -> Real output y = k u (direct feedthrough)
 * Value references (Reals only), as bench/chains.py writes modelDescription.xml:
 *   source: 0 y, 1 amplitude, 2 omega;   gain: 0 u, 1 y, 2 k */
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

typedef struct {
    double r[3];
    double time;
} Instance;

#if defined(MODEL_SOURCE)
static void start(Instance *m) { m->r[1] = 1.0; m->r[2] = 1.0; }
static void update(Instance *m) { m->r[0] = m->r[1] * sin(m->r[2] * m->time); }
#elif defined(MODEL_GAIN)
static void start(Instance *m) { m->r[2] = 2.0; }
static void update(Instance *m) { m->r[1] = m->r[2] * m->r[0]; }
#else
#error define MODEL_SOURCE or MODEL_GAIN
#endif

#define UNUSED(x) (void)(x)
#define NREALS 3

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean l, size_t n, const fmi2String x[]) {
    UNUSED(c); UNUSED(l); UNUSED(n); UNUSED(x); return fmi2OK;
}
fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String res, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean logging) {
    UNUSED(name); UNUSED(guid); UNUSED(res); UNUSED(cb); UNUSED(visible); UNUSED(logging);
    if (type != fmi2CoSimulation) return NULL;
    Instance *m = (Instance *)calloc(1, sizeof(Instance));
    if (m == NULL) return NULL;
    start(m);
    update(m);
    return m;
}
void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean sd, fmi2Real t1) {
    UNUSED(td); UNUSED(tol); UNUSED(sd); UNUSED(t1);
    ((Instance *)c)->time = t0; update((Instance *)c); return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { UNUSED(c); return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { update((Instance *)c); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { UNUSED(c); return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) {
    Instance *m = c; m->time = 0.0; start(m); update(m); return fmi2OK;
}
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Instance *m = c;
    update(m);
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NREALS) return fmi2Error;
        v[k] = m->r[vr[k]];
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Instance *m = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NREALS) return fmi2Error;
        m->r[vr[k]] = v[k];
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    UNUSED(c); UNUSED(vr); UNUSED(v); return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    UNUSED(c); UNUSED(vr); UNUSED(v); return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    UNUSED(c); UNUSED(vr); UNUSED(v); return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    UNUSED(c); UNUSED(vr); UNUSED(v); return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    UNUSED(c); UNUSED(vr); UNUSED(v); return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    UNUSED(c); UNUSED(vr); UNUSED(v); return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { UNUSED(c); UNUSED(s); return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { UNUSED(c); UNUSED(s); return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { UNUSED(c); UNUSED(s); return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    UNUSED(c); UNUSED(s); UNUSED(n); return fmi2Error;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    UNUSED(c); UNUSED(s); UNUSED(b); UNUSED(n); return fmi2Error;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    UNUSED(c); UNUSED(b); UNUSED(n); UNUSED(s); return fmi2Error;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    UNUSED(c); UNUSED(u); UNUSED(nu); UNUSED(z); UNUSED(nz); UNUSED(dv); UNUSED(dz);
    return fmi2Error;
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer o[], const fmi2Real v[]) {
    UNUSED(c); UNUSED(vr); UNUSED(n); UNUSED(o); UNUSED(v); return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer o[], fmi2Real v[]) {
    UNUSED(c); UNUSED(vr); UNUSED(n); UNUSED(o); UNUSED(v); return fmi2Error;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean nosp) {
    Instance *m = c; UNUSED(nosp);
    m->time = t + h;
    update(m);
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { UNUSED(c); return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    UNUSED(c); UNUSED(k); UNUSED(v); return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    if (k != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = ((Instance *)c)->time; return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) {
    UNUSED(c); UNUSED(k); UNUSED(v); return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    UNUSED(c);
    if (k != fmi2Terminated) return fmi2Discard;
    *v = fmi2False; return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    UNUSED(c); UNUSED(k); UNUSED(v); return fmi2Discard;
}
