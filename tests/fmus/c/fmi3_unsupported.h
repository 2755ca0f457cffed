/* The FMI 3.0 functions a test FMU of tests/fmus/c/ does not support (other
 * types, binaries, clocks, dependencies, FMU state, derivatives, configuration mode,
 * intervals and shifts, scheduled execution): each refuses with fmi3Error. Included
 * once, after fmi3Functions.h, by me3.c, fmi3.c and fmi3_types.c. An FMU that has some
 * of them defines, before the include, FMI3_HAS_TYPES (every type but Float64, Int32,
 * Boolean and String, and Binary), FMI3_HAS_SCHEDULED (the scheduled-execution pair)
 * or FMI3_HAS_MODEL_EXCHANGE (the model-exchange functions: continuous states, event
 * indicators, discrete-state updates). */
#ifndef FMI3_HAS_TYPES
#define UNSUPPORTED_GET(TYPE, NAME) \
    fmi3Status fmi3Get##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, \
                             TYPE v[], size_t nv) { \
        (void)c; (void)vr; (void)nvr; (void)v; (void)nv; return fmi3Error; }
#define UNSUPPORTED_SET(TYPE, NAME) \
    fmi3Status fmi3Set##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, \
                             const TYPE v[], size_t nv) { \
        (void)c; (void)vr; (void)nvr; (void)v; (void)nv; return fmi3Error; }
UNSUPPORTED_GET(fmi3Float32, Float32) UNSUPPORTED_SET(fmi3Float32, Float32)
UNSUPPORTED_GET(fmi3Int8, Int8)       UNSUPPORTED_SET(fmi3Int8, Int8)
UNSUPPORTED_GET(fmi3UInt8, UInt8)     UNSUPPORTED_SET(fmi3UInt8, UInt8)
UNSUPPORTED_GET(fmi3Int16, Int16)     UNSUPPORTED_SET(fmi3Int16, Int16)
UNSUPPORTED_GET(fmi3UInt16, UInt16)   UNSUPPORTED_SET(fmi3UInt16, UInt16)
UNSUPPORTED_GET(fmi3UInt32, UInt32)   UNSUPPORTED_SET(fmi3UInt32, UInt32)
UNSUPPORTED_GET(fmi3Int64, Int64)     UNSUPPORTED_SET(fmi3Int64, Int64)
UNSUPPORTED_GET(fmi3UInt64, UInt64)   UNSUPPORTED_SET(fmi3UInt64, UInt64)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         size_t sizes[], fmi3Binary v[], size_t nv) {
    (void)c; (void)vr; (void)nvr; (void)sizes; (void)v; (void)nv; return fmi3Error;
}
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const size_t sizes[], const fmi3Binary v[], size_t nv) {
    (void)c; (void)vr; (void)nvr; (void)sizes; (void)v; (void)nv; return fmi3Error;
}
#endif
fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock v[]) {
    (void)c; (void)vr; (void)nvr; (void)v; return fmi3Error;
}
fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock v[]) {
    (void)c; (void)vr; (void)nvr; (void)v; return fmi3Error;
}
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr, size_t *n) {
    (void)c; (void)vr; (void)n; return fmi3Error;
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t e1[], fmi3ValueReference independents[],
                                       size_t e2[], fmi3DependencyKind kinds[], size_t n) {
    (void)c; (void)dependent; (void)e1; (void)independents; (void)e2; (void)kinds; (void)n;
    return fmi3Error;
}
fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *s) { (void)c; (void)s; return fmi3Error; }
fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState s) { (void)c; (void)s; return fmi3Error; }
fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *s) { (void)c; (void)s; return fmi3Error; }
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState s, size_t *n) {
    (void)c; (void)s; (void)n; return fmi3Error;
}
fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState s, fmi3Byte b[], size_t n) {
    (void)c; (void)s; (void)b; (void)n; return fmi3Error;
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte b[], size_t n, fmi3FMUState *s) {
    (void)c; (void)b; (void)n; (void)s; return fmi3Error;
}
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference u[], size_t nu,
                                        const fmi3ValueReference k[], size_t nk,
                                        const fmi3Float64 seed[], size_t ns,
                                        fmi3Float64 sens[], size_t nsens) {
    (void)c; (void)u; (void)nu; (void)k; (void)nk; (void)seed; (void)ns; (void)sens; (void)nsens;
    return fmi3Error;
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference u[], size_t nu,
                                    const fmi3ValueReference k[], size_t nk,
                                    const fmi3Float64 seed[], size_t ns,
                                    fmi3Float64 sens[], size_t nsens) {
    (void)c; (void)u; (void)nu; (void)k; (void)nk; (void)seed; (void)ns; (void)sens; (void)nsens;
    return fmi3Error;
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) { (void)c; return fmi3Error; }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) { (void)c; return fmi3Error; }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier q[]) {
    (void)c; (void)vr; (void)n; (void)intervals; (void)q; return fmi3Error;
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                   fmi3UInt64 counters[], fmi3UInt64 res[],
                                   fmi3IntervalQualifier q[]) {
    (void)c; (void)vr; (void)n; (void)counters; (void)res; (void)q; return fmi3Error;
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                               fmi3Float64 shifts[]) {
    (void)c; (void)vr; (void)n; (void)shifts; return fmi3Error;
}
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                fmi3UInt64 counters[], fmi3UInt64 res[]) {
    (void)c; (void)vr; (void)n; (void)counters; (void)res; return fmi3Error;
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                  const fmi3Float64 intervals[]) {
    (void)c; (void)vr; (void)n; (void)intervals; return fmi3Error;
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                   const fmi3UInt64 counters[], const fmi3UInt64 res[]) {
    (void)c; (void)vr; (void)n; (void)counters; (void)res; return fmi3Error;
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                               const fmi3Float64 shifts[]) {
    (void)c; (void)vr; (void)n; (void)shifts; return fmi3Error;
}
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                const fmi3UInt64 counters[], const fmi3UInt64 res[]) {
    (void)c; (void)vr; (void)n; (void)counters; (void)res; return fmi3Error;
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) { (void)c; return fmi3Error; }
#ifndef FMI3_HAS_SCHEDULED
fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clock, fmi3Float64 t) {
    (void)c; (void)clock; (void)t; return fmi3Error;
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
#endif
#ifndef FMI3_HAS_MODEL_EXCHANGE
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *a, fmi3Boolean *b,
                                    fmi3Boolean *d, fmi3Boolean *e, fmi3Boolean *f,
                                    fmi3Float64 *g) {
    (void)c; (void)a; (void)b; (void)d; (void)e; (void)f; (void)g; return fmi3Error;
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { (void)c; return fmi3Error; }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean nosp, fmi3Boolean *a,
                                       fmi3Boolean *b) {
    (void)c; (void)nosp; (void)a; (void)b; return fmi3Error;
}
fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 t) { (void)c; (void)t; return fmi3Error; }
fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t n) {
    (void)c; (void)x; (void)n; return fmi3Error;
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 d[], size_t n) {
    (void)c; (void)d; (void)n; return fmi3Error;
}
fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 e[], size_t n) {
    (void)c; (void)e; (void)n; return fmi3Error;
}
fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) {
    (void)c; (void)x; (void)n; return fmi3Error;
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) {
    (void)c; (void)x; (void)n; return fmi3Error;
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) {
    (void)c; *n = 0; return fmi3OK;
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) {
    (void)c; *n = 0; return fmi3OK;
}
#endif
