/* The FMI 3.0 co-simulation API of every native FMU of this project, on top of its
 * FMI 2.0 one (fmi2_model.c), so that the models' logic exists once.
 *
 * fmi2_model.c is compiled into the same binary with its functions prefixed
 * (fmi2_prefixed.c, fmi2_prefix.h): nm2_fmi2Instantiate and so on, which this file
 * calls through the usual names (fmi2_prefix.h maps them). Each FMI 3.0 instance
 * holds one FMI 2.0 instance; what changes here is the API only:
 *
 *   Float64 <- Real, Int32 <- Integer, Boolean <- Boolean (bool <- int), String <- String
 *   (the FMU's variables keep their value references; the table NM_MODEL, the same
 *   one the FMI 2.0 wrapper reads, gives each variable's type, so a call of the wrong
 *   type is refused here with FMI 3.0's names);
 *   the independent variable time (FMI 3.0 requires one), value reference
 *   NM_MODEL.n_variables (fmus/model_description.py to_fmi3 puts it after the last),
 *   is kept here: the start time, then each completed step's end;
 *   fmi3EnterInitializationMode = fmi2SetupExperiment + fmi2EnterInitializationMode;
 *   fmi3DoStep = fmi2DoStep, with lastSuccessfulTime the step's end (or its start when
 *   the step is discarded: the FMI 2.0 wrapper keeps the outputs of the start), no
 *   event handling, no early return, never a terminate request;
 *   the FMU state and its serialization are the FMI 2.0 instance's (a copy of its
 *   plain data) and the time;
 *   logging: FMI 3.0's logger takes a finished message, FMI 2.0's a format string, so
 *   a bridge formats it.
 *
 * Every other FMI 3.0 function (model exchange, scheduled execution, clocks, event
 * mode, the other types, derivatives, configuration mode) exists, as an importer
 * looks them all up, and is refused with a message saying so. No event mode: the
 * modelDescription.xml says hasEventMode="false", and an importer asking for it
 * (eventModeUsed) is refused at instantiation.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2_prefix.h"
#include "fmi3Functions.h"
#include "native_model.h"

#define MESSAGE_SIZE 2048

typedef struct {
    fmi2Component inner;                 /* the FMI 2.0 instance */
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log_message;
    int logging_on;
    char *name;
    double time;                         /* the independent variable */
} fmi3_instance;

/* An FMU state: the FMI 2.0 instance's, and the time. */
typedef struct {
    double time;
    fmi2FMUstate inner;
} fmi3_state;

#define TIME_VR ((fmi3ValueReference)NM_MODEL.n_variables)

/* nm_type -> its FMI 3.0 name; a type added to native_model.h without a mapping here
 * is named as such (and no FMI 3.0 call reaches its variables) */
static const char *const TYPE_NAMES[4] = {"Float64", "Int32", "Boolean", "String"};
#define TYPE_NAME(t) ((t) >= 0 && (t) < 4 ? TYPE_NAMES[t] : "type this wrapper does not map")

static fmi3Status status3(fmi2Status status)
{
    switch (status) {
    case fmi2OK: return fmi3OK;
    case fmi2Warning: return fmi3Warning;
    case fmi2Discard: return fmi3Discard;
    case fmi2Error: return fmi3Error;
    default: return fmi3Fatal;           /* fmi2Fatal; fmi2Pending never comes */
    }
}

/* The FMI 2.0 wrapper's messages (a format string with '%' doubled, and its
 * arguments) to FMI 3.0's logger. */
static void bridge_logger(fmi2ComponentEnvironment environment, fmi2String instance_name,
                          fmi2Status status, fmi2String category, fmi2String message, ...)
{
    fmi3_instance *c = (fmi3_instance *)environment;
    char text[MESSAGE_SIZE];
    va_list ap;
    (void)instance_name;
    if (!c || !c->log_message) return;
    va_start(ap, message);
    vsnprintf(text, sizeof text, message ? message : "", ap);
    va_end(ap);
    c->log_message(c->environment, status3(status), category, text);
}

/* A message of this layer, under the FMI 2.0 wrapper's log categories. */
static void say(fmi3_instance *c, fmi3Status status, const char *fmt, ...)
{
    char text[MESSAGE_SIZE];
    va_list ap;
    if (!c || !c->logging_on || !c->log_message) return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    c->log_message(c->environment, status, status == fmi3Error ? "logStatusError"
                   : "logAll", text);
}

/* 1 if every value reference names a scalar variable of ``type`` (nm_type; -1: a type
 * no model has), else 0 with the reason logged; time (a Float64) is not one of them. */
static int typed(fmi3_instance *c, const fmi3ValueReference vr[], size_t nvr, size_t nv,
                 int type, const char *type_name, const char *call)
{
    size_t i;
    if (nv == nvr)
        for (i = 0; i < nvr; i++)
            if (vr[i] == TIME_VR) {
                say(c, fmi3Error, "%s: %s: time (value reference %u) is %s", c->name,
                    call, (unsigned)vr[i], strcmp(type_name, "Float64") == 0
                    ? "the independent variable: it can be got, not set"
                    : "a Float64");
                return 0;
            }
    if (nv != nvr) {
        say(c, fmi3Error, "%s: %s: %u values for %u value references (every variable "
            "is a scalar)", c->name, call, (unsigned)nv, (unsigned)nvr);
        return 0;
    }
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= (fmi3ValueReference)NM_MODEL.n_variables) {
            say(c, fmi3Error, "%s: %s: no variable has value reference %u", c->name, call,
                (unsigned)vr[i]);
            return 0;
        }
        if (NM_MODEL.variables[vr[i]].type != type) {
            say(c, fmi3Error, "%s: %s: %s (value reference %u) is a %s, not a %s",
                c->name, call, NM_MODEL.variables[vr[i]].name, (unsigned)vr[i],
                TYPE_NAME(NM_MODEL.variables[vr[i]].type), type_name);
            return 0;
        }
    }
    return 1;
}

static fmi3Status refused(fmi3Instance instance, const char *call, const char *why)
{
    fmi3_instance *c = (fmi3_instance *)instance;
    if (c) say(c, fmi3Error, "%s: %s is not supported (%s)", c->name, call, why);
    return fmi3Error;
}

#define INNER(instance) (((fmi3_instance *)(instance))->inner)

/* -- instances ---------------------------------------------------------------------- */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                               size_t nCategories, const fmi3String categories[])
{
    fmi3_instance *c = (fmi3_instance *)instance;
    if (!c) return fmi3Error;
    c->logging_on = loggingOn ? 1 : 0;
    return status3(fmi2SetDebugLogging(c->inner, loggingOn ? fmi2True : fmi2False,
                                       nCategories, categories));
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    fmi3_instance *c;
    fmi2CallbackFunctions callbacks;
    const char *name = instanceName ? instanceName : "";
    (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    c = (fmi3_instance *)calloc(1, sizeof *c);
    if (!c) return NULL;
    c->environment = instanceEnvironment;
    c->log_message = logMessage;
    c->logging_on = loggingOn ? 1 : 0;
    c->name = (char *)malloc(strlen(name) + 1);
    if (!c->name) { free(c); return NULL; }
    strcpy(c->name, name);
    if (eventModeUsed) {
        c->logging_on = 1;
        say(c, fmi3Error, "%s: %s has no event mode (hasEventMode=\"false\"): "
            "instantiate it with eventModeUsed false", c->name, NM_MODEL.model_name);
        goto fail;
    }
    callbacks.logger = bridge_logger;
    callbacks.allocateMemory = calloc;
    callbacks.freeMemory = free;
    callbacks.stepFinished = NULL;
    callbacks.componentEnvironment = c;
    /* the FMI 2.0 wrapper checks the token as its GUID (the same string) */
    c->inner = fmi2Instantiate(name, fmi2CoSimulation, instantiationToken, resourcePath,
                               &callbacks, visible ? fmi2True : fmi2False,
                               loggingOn ? fmi2True : fmi2False);
    if (c->inner) return c;
fail:
    free(c->name);
    free(c);
    return NULL;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "this FMU is a co-simulation FMU only");
    (void)instanceName;
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    return fmi3InstantiateModelExchange(instanceName, instantiationToken, resourcePath,
                                        visible, loggingOn, instanceEnvironment,
                                        logMessage);
}

void fmi3FreeInstance(fmi3Instance instance)
{
    fmi3_instance *c = (fmi3_instance *)instance;
    if (!c) return;
    fmi2FreeInstance(c->inner);
    free(c->name);
    free(c);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    fmi2Status status;
    if (!instance) return fmi3Error;
    status = fmi2SetupExperiment(INNER(instance), toleranceDefined ? fmi2True : fmi2False,
                                 tolerance, startTime, stopTimeDefined ? fmi2True : fmi2False,
                                 stopTime);
    if (status > fmi2Warning) return status3(status);
    ((fmi3_instance *)instance)->time = startTime;
    return status3(fmi2EnterInitializationMode(INNER(instance)));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    return instance ? status3(fmi2ExitInitializationMode(INNER(instance))) : fmi3Error;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    return refused(instance, "fmi3EnterEventMode", "this FMU has no event mode");
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    return instance ? status3(fmi2Terminate(INNER(instance))) : fmi3Error;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    if (!instance) return fmi3Error;
    ((fmi3_instance *)instance)->time = 0.0;
    return status3(fmi2Reset(INNER(instance)));
}

/* -- get and set ---------------------------------------------------------------------- */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues)
{
    fmi3_instance *c = (fmi3_instance *)instance;
    size_t i, k;
    if (!c) return fmi3Error;
    for (i = 0; i < nvr && nValues == nvr; i++)
        if (vr[i] == TIME_VR) {      /* time among the others: one at a time */
            for (k = 0; k < nvr; k++) {
                fmi3Status status = vr[k] == TIME_VR ? fmi3OK
                    : fmi3GetFloat64(instance, &vr[k], 1, &values[k], 1);
                if (status != fmi3OK) return status;
                if (vr[k] == TIME_VR) values[k] = c->time;
            }
            return fmi3OK;
        }
    if (!typed(c, vr, nvr, nValues, NM_REAL, "Float64", "fmi3GetFloat64"))
        return fmi3Error;
    return status3(fmi2GetReal(c->inner, vr, nvr, values));
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues)
{
    if (!instance) return fmi3Error;
    if (!typed(instance, vr, nvr, nValues, NM_REAL, "Float64", "fmi3SetFloat64"))
        return fmi3Error;
    return status3(fmi2SetReal(INNER(instance), vr, nvr, values));
}

/* Int32, Boolean: one value at a time, as the FMI 2.0 types may differ in width */
fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues)
{
    size_t i;
    if (!instance) return fmi3Error;
    if (!typed(instance, vr, nvr, nValues, NM_INTEGER, "Int32", "fmi3GetInt32"))
        return fmi3Error;
    for (i = 0; i < nvr; i++) {
        fmi2Integer value;
        fmi2Status status = fmi2GetInteger(INNER(instance), &vr[i], 1, &value);
        if (status > fmi2Warning) return status3(status);
        values[i] = (fmi3Int32)value;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues)
{
    size_t i;
    if (!instance) return fmi3Error;
    if (!typed(instance, vr, nvr, nValues, NM_INTEGER, "Int32", "fmi3SetInt32"))
        return fmi3Error;
    for (i = 0; i < nvr; i++) {
        fmi2Integer value = (fmi2Integer)values[i];
        fmi2Status status = fmi2SetInteger(INNER(instance), &vr[i], 1, &value);
        if (status > fmi2Warning) return status3(status);
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean values[], size_t nValues)
{
    size_t i;
    if (!instance) return fmi3Error;
    if (!typed(instance, vr, nvr, nValues, NM_BOOLEAN, "Boolean", "fmi3GetBoolean"))
        return fmi3Error;
    for (i = 0; i < nvr; i++) {
        fmi2Boolean value;
        fmi2Status status = fmi2GetBoolean(INNER(instance), &vr[i], 1, &value);
        if (status > fmi2Warning) return status3(status);
        values[i] = value ? fmi3True : fmi3False;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues)
{
    size_t i;
    if (!instance) return fmi3Error;
    if (!typed(instance, vr, nvr, nValues, NM_BOOLEAN, "Boolean", "fmi3SetBoolean"))
        return fmi3Error;
    for (i = 0; i < nvr; i++) {
        fmi2Boolean value = values[i] ? fmi2True : fmi2False;
        fmi2Status status = fmi2SetBoolean(INNER(instance), &vr[i], 1, &value);
        if (status > fmi2Warning) return status3(status);
    }
    return fmi3OK;
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues)
{
    if (!instance) return fmi3Error;
    if (!typed(instance, vr, nvr, nValues, NM_STRING, "String", "fmi3GetString"))
        return fmi3Error;
    return status3(fmi2GetString(INNER(instance), vr, nvr, values));
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues)
{
    if (!instance) return fmi3Error;
    if (!typed(instance, vr, nvr, nValues, NM_STRING, "String", "fmi3SetString"))
        return fmi3Error;
    return status3(fmi2SetString(INNER(instance), vr, nvr, values));
}

/* The types no model of ours has: any value reference is of another type. */
#define ABSENT_TYPE(TYPE, NAME) \
    fmi3Status fmi3Get##NAME(fmi3Instance instance, const fmi3ValueReference vr[], \
                             size_t nvr, TYPE values[], size_t nValues) \
    { \
        (void)values; \
        if (instance) typed(instance, vr, nvr, nValues, -1, #NAME, "fmi3Get" #NAME); \
        return fmi3Error; \
    } \
    fmi3Status fmi3Set##NAME(fmi3Instance instance, const fmi3ValueReference vr[], \
                             size_t nvr, const TYPE values[], size_t nValues) \
    { \
        (void)values; \
        if (instance) typed(instance, vr, nvr, nValues, -1, #NAME, "fmi3Set" #NAME); \
        return fmi3Error; \
    }
ABSENT_TYPE(fmi3Float32, Float32)
ABSENT_TYPE(fmi3Int8, Int8)
ABSENT_TYPE(fmi3UInt8, UInt8)
ABSENT_TYPE(fmi3Int16, Int16)
ABSENT_TYPE(fmi3UInt16, UInt16)
ABSENT_TYPE(fmi3UInt32, UInt32)
ABSENT_TYPE(fmi3Int64, Int64)
ABSENT_TYPE(fmi3UInt64, UInt64)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueSizes; (void)values;
    if (instance) typed(instance, vr, nvr, nValues, -1, "Binary", "fmi3GetBinary");
    return fmi3Error;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[],
                         size_t nValues)
{
    (void)valueSizes; (void)values;
    if (instance) typed(instance, vr, nvr, nValues, -1, "Binary", "fmi3SetBinary");
    return fmi3Error;
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[])
{
    (void)vr; (void)nvr; (void)values;
    return refused(instance, "fmi3GetClock", "this FMU has no clocks");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[])
{
    (void)vr; (void)nvr; (void)values;
    return refused(instance, "fmi3SetClock", "this FMU has no clocks");
}

/* -- stepping ------------------------------------------------------------------------ */

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    /* exitInitializationMode already entered step mode: without event mode there is
     * no other way in (FMI 3.0, 4.2.1), so this call changes nothing */
    return instance ? fmi3OK : fmi3Error;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    fmi2Status status;
    if (!instance) return fmi3Error;
    status = fmi2DoStep(INNER(instance), currentCommunicationPoint, communicationStepSize,
                        noSetFMUStatePriorToCurrentPoint ? fmi2True : fmi2False);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (status <= fmi2Warning)
        ((fmi3_instance *)instance)->time = currentCommunicationPoint + communicationStepSize;
    if (lastSuccessfulTime)
        *lastSuccessfulTime = status <= fmi2Warning
            ? currentCommunicationPoint + communicationStepSize : currentCommunicationPoint;
    return status3(status);
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Int32 order[],
                                    fmi3Float64 values[], size_t nValues)
{
    (void)vr; (void)nvr; (void)order; (void)values; (void)nValues;
    return refused(instance, "fmi3GetOutputDerivatives",
                   "providesIntermediateUpdate and output derivatives are not declared");
}

/* -- FMU state: the FMI 2.0 instance's, and the time --------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state)
{
    fmi3_instance *c = (fmi3_instance *)instance;
    fmi3_state *s;
    fmi2Status status;
    if (!c || !state) return fmi3Error;
    s = (fmi3_state *)(*state ? *state : calloc(1, sizeof *s));
    if (!s) {
        say(c, fmi3Error, "%s: fmi3GetFMUState: out of memory", c->name);
        return fmi3Error;
    }
    status = fmi2GetFMUstate(c->inner, &s->inner);
    if (status > fmi2Warning) {
        if (!*state) free(s);
        return status3(status);
    }
    s->time = c->time;
    *state = s;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state)
{
    fmi3_instance *c = (fmi3_instance *)instance;
    fmi3_state *s = (fmi3_state *)state;
    fmi2Status status;
    if (!c || !s) return fmi3Error;
    status = fmi2SetFMUstate(c->inner, s->inner);
    if (status <= fmi2Warning) c->time = s->time;
    return status3(status);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state)
{
    fmi3_state *s;
    if (!instance || !state) return fmi3Error;
    s = (fmi3_state *)*state;
    if (s) {
        fmi2FreeFMUstate(INNER(instance), &s->inner);
        free(s);
    }
    *state = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState state,
                                      size_t *size)
{
    fmi3_state *s = (fmi3_state *)state;
    fmi2Status status;
    if (!instance || !s || !size) return fmi3Error;
    status = fmi2SerializedFMUstateSize(INNER(instance), s->inner, size);
    *size += sizeof(double);
    return status3(status);
}

/* The time's bytes, then the FMI 2.0 instance's serialized state. */
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state,
                                 fmi3Byte serializedState[], size_t size)
{
    fmi3_state *s = (fmi3_state *)state;
    if (!instance || !s) return fmi3Error;
    if (size < sizeof(double)) {
        say((fmi3_instance *)instance, fmi3Error, "%s: fmi3SerializeFMUState: %u bytes "
            "are too few", ((fmi3_instance *)instance)->name, (unsigned)size);
        return fmi3Error;
    }
    memcpy(serializedState, &s->time, sizeof(double));
    return status3(fmi2SerializeFMUstate(INNER(instance), s->inner,
                                         (fmi2Byte *)serializedState + sizeof(double),
                                         size - sizeof(double)));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *state)
{
    fmi3_instance *c = (fmi3_instance *)instance;
    fmi3_state *s;
    fmi2Status status;
    if (!c || !state) return fmi3Error;
    if (size < sizeof(double)) {
        say(c, fmi3Error, "%s: fmi3DeserializeFMUState: not a state of this FMU (%s)",
            c->name, NM_MODEL.guid);
        return fmi3Error;
    }
    s = (fmi3_state *)(*state ? *state : calloc(1, sizeof *s));
    if (!s) return fmi3Error;
    status = fmi2DeSerializeFMUstate(c->inner, (const fmi2Byte *)serializedState
                                     + sizeof(double), size - sizeof(double), &s->inner);
    if (status > fmi2Warning) {
        if (!*state) free(s);
        return status3(status);
    }
    memcpy(&s->time, serializedState, sizeof(double));
    *state = s;
    return fmi3OK;
}

/* -- what these FMUs do not provide --------------------------------------------------- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference; (void)nDependencies;
    return refused(instance, "fmi3GetNumberOfVariableDependencies",
                   "the dependencies are in modelDescription.xml");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return refused(instance, "fmi3GetVariableDependencies",
                   "the dependencies are in modelDescription.xml");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance,
                                        const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return refused(instance, "fmi3GetDirectionalDerivative",
                   "providesDirectionalDerivatives is false");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance,
                                    const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns,
                                    const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return refused(instance, "fmi3GetAdjointDerivative",
                   "providesAdjointDerivatives is false");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return refused(instance, "fmi3EnterConfigurationMode", "no structural parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return refused(instance, "fmi3ExitConfigurationMode", "no structural parameters");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    return refused(instance, "fmi3GetIntervalDecimal", "this FMU has no clocks");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, fmi3UInt64 counters[],
                                   fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    return refused(instance, "fmi3GetIntervalFraction", "this FMU has no clocks");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                               size_t nvr, fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    return refused(instance, "fmi3GetShiftDecimal", "this FMU has no clocks");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return refused(instance, "fmi3GetShiftFraction", "this FMU has no clocks");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, const fmi3Float64 intervals[])
{
    (void)vr; (void)nvr; (void)intervals;
    return refused(instance, "fmi3SetIntervalDecimal", "this FMU has no clocks");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return refused(instance, "fmi3SetIntervalFraction", "this FMU has no clocks");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                               size_t nvr, const fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    return refused(instance, "fmi3SetShiftDecimal", "this FMU has no clocks");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                size_t nvr, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return refused(instance, "fmi3SetShiftFraction", "this FMU has no clocks");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    return refused(instance, "fmi3EvaluateDiscreteStates", "this FMU has no event mode");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance,
                                    fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate; (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged; (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined; (void)nextEventTime;
    return refused(instance, "fmi3UpdateDiscreteStates", "this FMU has no event mode");
}

#define MODEL_EXCHANGE_ONLY "this FMU is a co-simulation FMU only"

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    return refused(instance, "fmi3EnterContinuousTimeMode", MODEL_EXCHANGE_ONLY);
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return refused(instance, "fmi3CompletedIntegratorStep", MODEL_EXCHANGE_ONLY);
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    return refused(instance, "fmi3SetTime", MODEL_EXCHANGE_ONLY);
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance,
                                   const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return refused(instance, "fmi3SetContinuousStates", MODEL_EXCHANGE_ONLY);
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    (void)derivatives; (void)nContinuousStates;
    return refused(instance, "fmi3GetContinuousStateDerivatives", MODEL_EXCHANGE_ONLY);
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators)
{
    (void)eventIndicators; (void)nEventIndicators;
    return refused(instance, "fmi3GetEventIndicators", MODEL_EXCHANGE_ONLY);
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    return refused(instance, "fmi3GetContinuousStates", MODEL_EXCHANGE_ONLY);
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    (void)nominals; (void)nContinuousStates;
    return refused(instance, "fmi3GetNominalsOfContinuousStates", MODEL_EXCHANGE_ONLY);
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    if (!instance || !nEventIndicators) return fmi3Error;
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    if (!instance || !nContinuousStates) return fmi3Error;
    *nContinuousStates = 0;
    return fmi3OK;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference; (void)activationTime;
    return refused(instance, "fmi3ActivateModelPartition", "no scheduled execution");
}
