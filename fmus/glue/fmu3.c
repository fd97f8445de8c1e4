/* FMI 3.0 co-simulation functions of the native FMUs, over the model hooks of fmu_model.h
 * (the same models as fmu2.c's FMI 2.0 layer, and the same rules, with FMI 3.0's names).
 *
 * Call sequence (FMI 3.0 section 4.2.6, co-simulation without event mode): instantiated
 * -> (fmi3EnterInitializationMode) initialisation -> (fmi3ExitInitializationMode) step ->
 * (fmi3Terminate) terminated; fmi3Reset returns to instantiated from anywhere. A call in a
 * state where FMI does not allow it is refused with fmi3Error and a message naming the
 * call and the state; a communication step that is not a finite number > 0, or that would
 * end at an infinite time, is refused the same way, without changing anything, and so is
 * one too long for the model (the plant and the controller refuse a step of 1e300 s; an
 * environment takes it).
 * A non-finite input at fmi3DoStep, or a step whose outputs are not finite, is an
 * fmi3Error and the outputs keep their last valid values (as the PythonFMU build's
 * SlaveBase does). No step returns fmi3Discard or returns early: the model steps the
 * whole communication step or fails. fmi3GetFloat64 reports x + 0.0, so that no output
 * is -0. Only the fmi3 functions are visible: the model file includes this file and
 * fmu_core.c, one translation unit in which everything else is static. Event mode, model exchange, scheduled execution, clocks, binaries,
 * derivatives and the configuration mode are not provided: those calls are refused with
 * fmi3Error and a message saying so.
 */
#include "fmu_model.h"

/* FMI3_FUNCTION_PREFIX (FMI 3.0 section 2.2.1): fmi3Functions.h names every fmi3 function
 * with it, so that the sources of several FMUs compile and link into one program. The
 * default visibility around the header: the fmi3 functions are exported under
 * -fvisibility=hidden (everything else is static: fmu_model.h). */
FMU_EXPORTED_BEGIN
#include "fmi3Functions.h"
FMU_EXPORTED_END

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const FMU_PHASE_NAMES[PHASE_ERROR + 1] = {
    "the instantiated state (before fmi3EnterInitializationMode)",
    "initialisation mode", "the step mode", "the terminated state", "the error state"};

void fmu_emit(Instance *inst, FmuStatus status, const char *category, const char *msg) {
    ((fmi3LogMessageCallback)inst->log_fn)((fmi3InstanceEnvironment)inst->log_env,
                                           (fmi3Status)status, category, msg);
}

#define allowed fmu_allowed
#define IN FMU_IN
#define ANY_BUT_INSTANTIATED FMU_ANY_BUT_INSTANTIATED
#define SETTABLE FMU_SETTABLE

static fmi3Status not_provided(fmi3Instance c, const char *fn, const char *why) {
    fmu_error((Instance *)c, "%s: not provided (%s)", fn, why);
    return fmi3Error;
}

/* ------------------------------------------------------------------ basics */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t n,
                               const fmi3String categories[]) {
    return (fmi3Status)fmu_set_debug_logging((Instance *)c, "fmi3SetDebugLogging",
                                             loggingOn, n, categories);
}

/* an instance only to say why there is none (the importer's logger, if any) */
static void refuse_instance(const char *name, fmi3InstanceEnvironment env,
                            fmi3LogMessageCallback log, const char *msg) {
    Instance tmp;
    memset(&tmp, 0, sizeof tmp);
    tmp.name = (char *)(name ? name : "");
    tmp.log_env = env;
    tmp.log_fn = (void (*)(void))log;
    tmp.logging_on = 1;
    tmp.log_categories = ~0u;
    fmu_error(&tmp, "%s", msg);
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference required[], size_t nRequired, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback intermediateUpdate) {
    Instance *inst;
    char msg[600];
    (void)resources; (void)visible; (void)earlyReturnAllowed; (void)required;
    (void)intermediateUpdate;  /* providesIntermediateUpdate is false: never called */
    if (eventModeUsed) {  /* hasEventMode is false */
        snprintf(msg, sizeof msg, "fmi3InstantiateCoSimulation: %s has no event mode "
                 "(hasEventMode=\"false\"); eventModeUsed must be false", MODEL_IDENTIFIER);
        refuse_instance(name, env, log, msg);
        return NULL;
    }
    if (nRequired > 0) {
        snprintf(msg, sizeof msg, "fmi3InstantiateCoSimulation: %s provides no "
                 "intermediate update; %zu required intermediate variables asked",
                 MODEL_IDENTIFIER, nRequired);
        refuse_instance(name, env, log, msg);
        return NULL;
    }
    if (!token || strcmp(token, MODEL_GUID) != 0) {
        snprintf(msg, sizeof msg, "fmi3InstantiateCoSimulation: instantiation token '%s' "
                 "does not match the model description's '%s'", token ? token : "(null)",
                 MODEL_GUID);
        refuse_instance(name, env, log, msg);
        return NULL;
    }
    /* the logger may be NULL in FMI 3.0: then nothing is logged */
    inst = fmu_instance_new(name, env, (void (*)(void))log, loggingOn);
    if (!inst) return NULL;
    return fmu_instance_start(inst, "fmi3InstantiateCoSimulation") ? NULL : inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token,
                                          fmi3String resources, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback log) {
    char msg[200];
    (void)token; (void)resources; (void)visible; (void)loggingOn;
    snprintf(msg, sizeof msg, "fmi3InstantiateModelExchange: %s is a co-simulation FMU",
             MODEL_IDENTIFIER);
    refuse_instance(name, env, log, msg);
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
    fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lockPreemption,
    fmi3UnlockPreemptionCallback unlockPreemption) {
    char msg[200];
    (void)token; (void)resources; (void)visible; (void)loggingOn; (void)clockUpdate;
    (void)lockPreemption; (void)unlockPreemption;
    snprintf(msg, sizeof msg, "fmi3InstantiateScheduledExecution: %s is a co-simulation "
             "FMU", MODEL_IDENTIFIER);
    refuse_instance(name, env, log, msg);
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) { fmu_instance_free((Instance *)c); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Instance *inst = (Instance *)c;
    char buf[32];
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!allowed(inst, "fmi3EnterInitializationMode", IN(PHASE_INSTANTIATED))) return fmi3Error;
    if (!isfinite(startTime)) {
        fmu_error(inst, "fmi3EnterInitializationMode: startTime %s s is not a finite number",
                  py_repr(startTime, buf));
        return fmi3Error;
    }
    inst->time = startTime;
    inst->phase = PHASE_INITIALISATION;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi3ExitInitializationMode", IN(PHASE_INITIALISATION))) return fmi3Error;
    return (fmi3Status)fmu_exit_initialisation(inst);
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    return not_provided(c, "fmi3EnterEventMode", "hasEventMode is false");
}

fmi3Status fmi3Terminate(fmi3Instance c) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi3Terminate", IN(PHASE_STEP) | IN(PHASE_ERROR))) return fmi3Error;
    inst->phase = PHASE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c) { return (fmi3Status)fmu_reset((Instance *)c, "fmi3Reset"); }

/* ------------------------------------------------------------------ get / set */
static const char *const TYPE_NAMES[] = {"Float64", "Int32", "Boolean", "String"};
/* the independent variable time (cosim/builders/fmi3.py): the value reference after the
 * model's, read only */
#define TIME_VR ((fmi3ValueReference)N_VARS)

/* vr[] of n, of `type`; values[] of nValues (one per scalar variable) */
static int check_vrs(Instance *inst, const char *fn, const fmi3ValueReference vr[], size_t n,
                     int type, const void *values, size_t nValues, int *any_output) {
    if (nValues != n) {  /* every variable is a scalar: one value each */
        fmu_error(inst, "%s: %zu values for %zu value references of scalar variables", fn,
                  nValues, n);
        return 0;
    }
    if (!fmu_check_refs(inst, fn, vr, n, type, TYPE_NAMES, (long)TIME_VR, any_output))
        return 0;
    if (n > 0 && !values) { fmu_error(inst, "%s: no value array", fn); return 0; }
    return 1;
}

static fmi3Status get_values(fmi3Instance c, const char *fn, const fmi3ValueReference vr[],
                             size_t n, int type, void *out, size_t nValues) {
    Instance *inst = (Instance *)c;
    int any_output;
    size_t i;
    if (!allowed(inst, fn, ANY_BUT_INSTANTIATED)) return fmi3Error;
    if (!check_vrs(inst, fn, vr, n, type, out, nValues, &any_output)) return fmi3Error;
    if (any_output) model_outputs(inst);
    for (i = 0; i < n; i++) {
        double x = vr[i] == TIME_VR ? inst->time : inst->v[vr[i]];
        if (type == T_REAL) ((fmi3Float64 *)out)[i] = x + 0.0;  /* -0 -> +0 */
        else if (type == T_INTEGER) ((fmi3Int32 *)out)[i] = (fmi3Int32)x;
        else if (type == T_BOOLEAN) ((fmi3Boolean *)out)[i] = x != 0.0;
        else ((fmi3String *)out)[i] = inst->s[vr[i]];  /* valid until the next set */
    }
    return fmi3OK;
}

static fmi3Status set_values(fmi3Instance c, const char *fn, const fmi3ValueReference vr[],
                             size_t n, int type, const void *in, size_t nValues) {
    Instance *inst = (Instance *)c;
    int any_output;
    size_t i;
    if (!allowed(inst, fn, SETTABLE)) return fmi3Error;
    if (!check_vrs(inst, fn, vr, n, type, in, nValues, &any_output)) return fmi3Error;
    for (i = 0; i < n; i++)
        if (vr[i] == TIME_VR) {
            fmu_error(inst, "%s: time is the independent variable; it cannot be set", fn);
            return fmi3Error;
        }
    if (!fmu_check_settable(inst, fn, vr, n, "fmi3ExitInitializationMode")) return fmi3Error;
    if (type == T_STRING)
        return (fmi3Status)fmu_set_strings(inst, fn, vr, n, (const char *const *)in);
    for (i = 0; i < n; i++) {
        double x;
        if (type == T_REAL) x = ((const fmi3Float64 *)in)[i];
        else if (type == T_INTEGER) x = (double)((const fmi3Int32 *)in)[i];
        else x = ((const fmi3Boolean *)in)[i] ? 1.0 : 0.0;
        inst->v[vr[i]] = x;
    }
    fmu_changed(inst, vr, n);
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                          fmi3Float64 values[], size_t nValues) {
    return get_values(c, "fmi3GetFloat64", vr, n, T_REAL, values, nValues);
}
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                        fmi3Int32 values[], size_t nValues) {
    return get_values(c, "fmi3GetInt32", vr, n, T_INTEGER, values, nValues);
}
fmi3Status fmi3GetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                          fmi3Boolean values[], size_t nValues) {
    return get_values(c, "fmi3GetBoolean", vr, n, T_BOOLEAN, values, nValues);
}
fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                         fmi3String values[], size_t nValues) {
    return get_values(c, "fmi3GetString", vr, n, T_STRING, values, nValues);
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                          const fmi3Float64 values[], size_t nValues) {
    return set_values(c, "fmi3SetFloat64", vr, n, T_REAL, values, nValues);
}
fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                        const fmi3Int32 values[], size_t nValues) {
    return set_values(c, "fmi3SetInt32", vr, n, T_INTEGER, values, nValues);
}
fmi3Status fmi3SetBoolean(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                          const fmi3Boolean values[], size_t nValues) {
    return set_values(c, "fmi3SetBoolean", vr, n, T_BOOLEAN, values, nValues);
}
fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                         const fmi3String values[], size_t nValues) {
    return set_values(c, "fmi3SetString", vr, n, T_STRING, values, nValues);
}

/* the types no variable of these FMUs has: any value reference is refused */
static fmi3Status no_variable_of(fmi3Instance c, const char *fn, const char *type,
                                 const fmi3ValueReference vr[], size_t n, int set) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, fn, set ? SETTABLE : ANY_BUT_INSTANTIATED)) return fmi3Error;
    if (n == 0) return fmi3OK;
    fmu_error(inst, "%s: value reference %u is not a%s %s variable of %s (it has none)", fn,
              vr ? (unsigned)vr[0] : 0u, strchr("AEIOU", type[0]) ? "n" : "", type,
              MODEL_IDENTIFIER);
    return fmi3Error;
}
#define NO_VARIABLES_OF(TYPE, CTYPE)                                                      \
    fmi3Status fmi3Get##TYPE(fmi3Instance c, const fmi3ValueReference vr[], size_t n,     \
                             CTYPE values[], size_t nValues) {                            \
        (void)values; (void)nValues;                                                      \
        return no_variable_of(c, "fmi3Get" #TYPE, #TYPE, vr, n, 0);                       \
    }                                                                                     \
    fmi3Status fmi3Set##TYPE(fmi3Instance c, const fmi3ValueReference vr[], size_t n,     \
                             const CTYPE values[], size_t nValues) {                      \
        (void)values; (void)nValues;                                                      \
        return no_variable_of(c, "fmi3Set" #TYPE, #TYPE, vr, n, 1);                       \
    }
NO_VARIABLES_OF(Float32, fmi3Float32)
NO_VARIABLES_OF(Int8, fmi3Int8)
NO_VARIABLES_OF(UInt8, fmi3UInt8)
NO_VARIABLES_OF(Int16, fmi3Int16)
NO_VARIABLES_OF(UInt16, fmi3UInt16)
NO_VARIABLES_OF(UInt32, fmi3UInt32)
NO_VARIABLES_OF(Int64, fmi3Int64)
NO_VARIABLES_OF(UInt64, fmi3UInt64)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueSizes; (void)values; (void)nValues;
    return no_variable_of(c, "fmi3GetBinary", "Binary", vr, n, 0);
}
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                         const size_t valueSizes[], const fmi3Binary values[],
                         size_t nValues) {
    (void)valueSizes; (void)values; (void)nValues;
    return no_variable_of(c, "fmi3SetBinary", "Binary", vr, n, 1);
}
fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                        fmi3Clock values[]) {
    (void)values;
    return no_variable_of(c, "fmi3GetClock", "Clock", vr, n, 0);
}
fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                        const fmi3Clock values[]) {
    (void)values;
    return no_variable_of(c, "fmi3SetClock", "Clock", vr, n, 1);
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr,
                                               size_t *n) {
    (void)vr; (void)n;
    return not_provided(c, "fmi3GetNumberOfVariableDependencies",
                        "the model structure lists the dependencies");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t n) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)n;
    return not_provided(c, "fmi3GetVariableDependencies",
                        "the model structure lists the dependencies");
}

/* ------------------------------------------------------------------ step */
fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    /* only after fmi3ExitInitializationMode with event mode, which is never used here */
    Instance *inst = (Instance *)c;
    if (inst) fmu_error(inst, "fmi3EnterStepMode is not allowed in %s (hasEventMode is "
                        "false: fmi3ExitInitializationMode enters the step mode)",
                        FMU_PHASE_NAMES[inst->phase]);
    return fmi3Error;
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Instance *inst = (Instance *)c;
    fmi3Status status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(inst, "fmi3DoStep", IN(PHASE_STEP))) return fmi3Error;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime) {
        fmu_error(inst, "fmi3DoStep: eventHandlingNeeded, terminateSimulation, earlyReturn "
                  "and lastSuccessfulTime must all point to storage");
        return fmi3Error;
    }
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;  /* the whole step, or an error: never early */
    status = (fmi3Status)fmu_step(inst, "fmi3DoStep", t, h);
    *lastSuccessfulTime = inst->time;
    return status;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                    const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    (void)vr; (void)n; (void)orders; (void)values; (void)nValues;
    return not_provided(c, "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    return not_provided(c, "fmi3ActivateModelPartition", "a co-simulation FMU");
}

/* ------------------------------------------------------------------ FMU state */
/* one flat block behind an opaque handle (fmu_core.c) */
fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    Instance *inst = (Instance *)c;
    if (!inst) return fmi3Error;
    return (fmi3Status)fmu_get_state(inst, "fmi3GetFMUState", (void **)FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState FMUState) {
    Instance *inst = (Instance *)c;
    if (!inst) return fmi3Error;
    return (fmi3Status)fmu_set_state(inst, "fmi3SetFMUState", FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *FMUState) {
    (void)c;
    fmu_free_state((void **)FMUState);
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState FMUState, size_t *size) {
    return (fmi3Status)fmu_serialized_size((Instance *)c, "fmi3SerializedFMUStateSize", FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState FMUState, fmi3Byte out[], size_t size) {
    return (fmi3Status)fmu_serialize((Instance *)c, "fmi3SerializeFMUState", FMUState,
                                    (unsigned char *)out, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte in[], size_t size, fmi3FMUState *FMUState) {
    Instance *inst = (Instance *)c;
    if (!inst) return fmi3Error;
    return (fmi3Status)fmu_deserialize(inst, "fmi3DeserializeFMUState", (const unsigned char *)in, size,
                                      (void **)FMUState);
}

/* ------------------------------------------------------------------ not provided */
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return not_provided(c, "fmi3GetDirectionalDerivative",
                        "providesDirectionalDerivatives is false");
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return not_provided(c, "fmi3GetAdjointDerivative", "providesAdjointDerivatives is false");
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    return not_provided(c, "fmi3EnterConfigurationMode", "there are no structural parameters");
}
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    return not_provided(c, "fmi3ExitConfigurationMode", "there are no structural parameters");
}
#define NO_CLOCKS "there are no clocks"
fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier q[]) {
    (void)vr; (void)n; (void)intervals; (void)q;
    return not_provided(c, "fmi3GetIntervalDecimal", NO_CLOCKS);
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier q[]) {
    (void)vr; (void)n; (void)counters; (void)resolutions; (void)q;
    return not_provided(c, "fmi3GetIntervalFraction", NO_CLOCKS);
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                               fmi3Float64 shifts[]) {
    (void)vr; (void)n; (void)shifts;
    return not_provided(c, "fmi3GetShiftDecimal", NO_CLOCKS);
}
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr; (void)n; (void)counters; (void)resolutions;
    return not_provided(c, "fmi3GetShiftFraction", NO_CLOCKS);
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                  const fmi3Float64 intervals[]) {
    (void)vr; (void)n; (void)intervals;
    return not_provided(c, "fmi3SetIntervalDecimal", NO_CLOCKS);
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                   const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    (void)vr; (void)n; (void)counters; (void)resolutions;
    return not_provided(c, "fmi3SetIntervalFraction", NO_CLOCKS);
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                               const fmi3Float64 shifts[]) {
    (void)vr; (void)n; (void)shifts;
    return not_provided(c, "fmi3SetShiftDecimal", NO_CLOCKS);
}
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t n,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)n; (void)counters; (void)resolutions;
    return not_provided(c, "fmi3SetShiftFraction", NO_CLOCKS);
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) {
    return not_provided(c, "fmi3EvaluateDiscreteStates", "hasEventMode is false");
}
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate; (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged; (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined; (void)nextEventTime;
    return not_provided(c, "fmi3UpdateDiscreteStates", "hasEventMode is false");
}

/* model exchange */
#define NOT_ME "a co-simulation FMU"
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    return not_provided(c, "fmi3EnterContinuousTimeMode", NOT_ME);
}
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetPrior,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation) {
    (void)noSetPrior; (void)enterEventMode; (void)terminateSimulation;
    return not_provided(c, "fmi3CompletedIntegratorStep", NOT_ME);
}
fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    (void)time;
    return not_provided(c, "fmi3SetTime", NOT_ME);
}
fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t n) {
    (void)x; (void)n;
    return not_provided(c, "fmi3SetContinuousStates", NOT_ME);
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t n) {
    (void)dx; (void)n;
    return not_provided(c, "fmi3GetContinuousStateDerivatives", NOT_ME);
}
fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t n) {
    (void)z; (void)n;
    return not_provided(c, "fmi3GetEventIndicators", NOT_ME);
}
fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t n) {
    (void)x; (void)n;
    return not_provided(c, "fmi3GetContinuousStates", NOT_ME);
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[],
                                             size_t n) {
    (void)nominals; (void)n;
    return not_provided(c, "fmi3GetNominalsOfContinuousStates", NOT_ME);
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) {
    (void)n;
    return not_provided(c, "fmi3GetNumberOfEventIndicators", NOT_ME);
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) {
    (void)n;
    return not_provided(c, "fmi3GetNumberOfContinuousStates", NOT_ME);
}
