/* FMI 2.0 co-simulation functions of the native FMUs, over the model hooks of fmu2.h.
 *
 * Call sequence (FMI 2.0 section 4.2.4): instantiated -> (fmi2EnterInitializationMode)
 * initialisation -> (fmi2ExitInitializationMode) step -> (fmi2Terminate) terminated;
 * fmi2Reset returns to instantiated from anywhere. A call in a state where FMI does not
 * allow it is refused with fmi2Error and a message naming the call and the state; a
 * non-positive or non-finite communication step, or one that would end at an infinite
 * time, is refused the same way, without changing anything (fmu_core.c's fmu_step, shared
 * with the FMI 3.0 layer fmu3.c). A non-finite input at fmi2DoStep, or a step whose outputs are not finite, is
 * an fmi2Error and the outputs keep their last valid values (as the PythonFMU build's
 * SlaveBase does). No step returns fmi2Discard: it invites a retry of the same step, which
 * cannot mend any of these, and some importers (fmusim) retry for ever.
 * fmi2GetReal reports x + 0.0, so that no output is -0 (IEEE -0 + 0 = +0).
 */
#include "fmu2.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const FMU_PHASE_NAMES[PHASE_ERROR + 1] = {
    "the instantiated state (before fmi2EnterInitializationMode)",
    "initialisation mode", "the step mode", "the terminated state", "the error state"};

void fmu_emit(Instance *inst, FmuStatus status, const char *category, const char *msg) {
    /* the message as an argument, never as the format: it may contain '%' */
    ((fmi2CallbackLogger)inst->log_fn)((fmi2ComponentEnvironment)inst->log_env, inst->name,
                                       (fmi2Status)status, category, "%s", msg);
}

#define allowed fmu_allowed
#define IN FMU_IN
#define ANY_BUT_INSTANTIATED FMU_ANY_BUT_INSTANTIATED

/* ------------------------------------------------------------------ basics */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n,
                               const fmi2String categories[]) {
    return (fmi2Status)fmu_set_debug_logging((Instance *)c, "fmi2SetDebugLogging",
                                             loggingOn, n, categories);
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *inst;
    (void)resources;
    (void)visible;
    if (!cb || !cb->logger) return NULL;  /* FMI 2.0: the logger is mandatory */
    inst = fmu_instance_new(name, cb->componentEnvironment, (void (*)(void))cb->logger,
                            loggingOn);
    if (!inst) return NULL;
    if (type != fmi2CoSimulation) {
        fmu_error(inst, "fmi2Instantiate: %s is a co-simulation FMU (fmuType %d asked)",
                  MODEL_IDENTIFIER, (int)type);
        fmu_instance_free(inst);
        return NULL;
    }
    if (!guid || strcmp(guid, MODEL_GUID) != 0) {
        fmu_error(inst, "fmi2Instantiate: GUID '%s' does not match the model description's "
                  "'%s'", guid ? guid : "(null)", MODEL_GUID);
        fmu_instance_free(inst);
        return NULL;
    }
    return fmu_instance_start(inst, "fmi2Instantiate") ? NULL : inst;
}

void fmi2FreeInstance(fmi2Component c) { fmu_instance_free((Instance *)c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *inst = (Instance *)c;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!allowed(inst, "fmi2SetupExperiment", IN(PHASE_INSTANTIATED))) return fmi2Error;
    inst->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2EnterInitializationMode", IN(PHASE_INSTANTIATED))) return fmi2Error;
    inst->phase = PHASE_INITIALISATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2ExitInitializationMode", IN(PHASE_INITIALISATION))) return fmi2Error;
    return (fmi2Status)fmu_exit_initialisation(inst);
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2Terminate", IN(PHASE_STEP) | IN(PHASE_ERROR))) return fmi2Error;
    inst->phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) { return (fmi2Status)fmu_reset((Instance *)c, "fmi2Reset"); }

/* ------------------------------------------------------------------ get / set */
static const char *const TYPE_NAMES[] = {"Real", "Integer", "Boolean", "String"};

static int check_vrs(Instance *inst, const char *fn, const fmi2ValueReference vr[], size_t n,
                     int type, int *any_output) {
    return fmu_check_refs(inst, fn, vr, n, type, TYPE_NAMES, -1, any_output);
}

static fmi2Status get_values(fmi2Component c, const char *fn, const fmi2ValueReference vr[],
                             size_t n, int type, void *out) {
    Instance *inst = (Instance *)c;
    int any_output;
    size_t i;
    if (!allowed(inst, fn, ANY_BUT_INSTANTIATED)) return fmi2Error;
    if (!check_vrs(inst, fn, vr, n, type, &any_output)) return fmi2Error;
    if (n > 0 && !out) { fmu_error(inst, "%s: no value array", fn); return fmi2Error; }
    if (any_output) model_outputs(inst);
    for (i = 0; i < n; i++) {
        double x = inst->v[vr[i]];
        if (type == T_REAL) ((fmi2Real *)out)[i] = x + 0.0;  /* -0 -> +0 */
        else if (type == T_INTEGER) ((fmi2Integer *)out)[i] = (fmi2Integer)x;
        else ((fmi2Boolean *)out)[i] = x != 0.0 ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

static fmi2Status set_values(fmi2Component c, const char *fn, const fmi2ValueReference vr[],
                             size_t n, int type, const void *in) {
    Instance *inst = (Instance *)c;
    int any_output;
    size_t i;
    if (!allowed(inst, fn, FMU_SETTABLE)) return fmi2Error;
    if (!check_vrs(inst, fn, vr, n, type, &any_output)) return fmi2Error;
    if (n > 0 && !in) { fmu_error(inst, "%s: no value array", fn); return fmi2Error; }
    if (!fmu_check_settable(inst, fn, vr, n, "fmi2ExitInitializationMode")) return fmi2Error;
    for (i = 0; i < n; i++) {
        double x;
        if (type == T_REAL) x = ((const fmi2Real *)in)[i];
        else if (type == T_INTEGER) x = (double)((const fmi2Integer *)in)[i];
        else x = ((const fmi2Boolean *)in)[i] ? 1.0 : 0.0;
        inst->v[vr[i]] = x;
    }
    fmu_changed(inst, vr, n);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       fmi2Real value[]) {
    return get_values(c, "fmi2GetReal", vr, n, T_REAL, value);
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Integer value[]) {
    return get_values(c, "fmi2GetInteger", vr, n, T_INTEGER, value);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Boolean value[]) {
    return get_values(c, "fmi2GetBoolean", vr, n, T_BOOLEAN, value);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         fmi2String value[]) {
    Instance *inst = (Instance *)c;
    int any_output;
    size_t i;
    if (!allowed(inst, "fmi2GetString", ANY_BUT_INSTANTIATED)) return fmi2Error;
    if (!check_vrs(inst, "fmi2GetString", vr, n, T_STRING, &any_output)) return fmi2Error;
    if (n > 0 && !value) { fmu_error(inst, "fmi2GetString: no value array"); return fmi2Error; }
    for (i = 0; i < n; i++) value[i] = inst->s[vr[i]];  /* valid until the next set */
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real value[]) {
    return set_values(c, "fmi2SetReal", vr, n, T_REAL, value);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer value[]) {
    return set_values(c, "fmi2SetInteger", vr, n, T_INTEGER, value);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Boolean value[]) {
    return set_values(c, "fmi2SetBoolean", vr, n, T_BOOLEAN, value);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2String value[]) {
    Instance *inst = (Instance *)c;
    int any_output;
    size_t i;
    if (!allowed(inst, "fmi2SetString",
                 IN(PHASE_INSTANTIATED) | IN(PHASE_INITIALISATION) | IN(PHASE_STEP)))
        return fmi2Error;
    if (!check_vrs(inst, "fmi2SetString", vr, n, T_STRING, &any_output)) return fmi2Error;
    if (n > 0 && !value) { fmu_error(inst, "fmi2SetString: no value array"); return fmi2Error; }
    if (!fmu_check_settable(inst, "fmi2SetString", vr, n, "fmi2ExitInitializationMode"))
        return fmi2Error;
    for (i = 0; i < n; i++) {
        const VarInfo *var = &VARS[vr[i]];
        if (var->causality != C_PARAMETER) {  /* (no String output or input: parameters) */
            fmu_error(inst, "fmi2SetString: %s is not a parameter; it cannot be set",
                      var->name);
            return fmi2Error;
        }
    }
    return (fmi2Status)fmu_set_strings(inst, "fmi2SetString", vr, n, value);
}

/* ------------------------------------------------------------------ step */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *inst = (Instance *)c;
    (void)noSetPrior;
    if (!allowed(inst, "fmi2DoStep", IN(PHASE_STEP))) return fmi2Error;
    return (fmi2Status)fmu_step(inst, "fmi2DoStep", t, h);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    fmu_error((Instance *)c, "fmi2CancelStep: %s steps synchronously; there is nothing to "
              "cancel", MODEL_IDENTIFIER);
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    fmu_error((Instance *)c, "fmi2GetStatus: not provided (steps are synchronous)");
    return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *inst = (Instance *)c;
    if (inst && s == fmi2LastSuccessfulTime && value) { *value = inst->time; return fmi2OK; }
    return fmi2Discard;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)c;
    if (s == fmi2Terminated && value) { *value = fmi2False; return fmi2OK; }
    return fmi2Discard;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t n, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    fmu_error((Instance *)c, "fmi2SetRealInputDerivatives: canInterpolateInputs is false");
    return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t n, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    fmu_error((Instance *)c, "fmi2GetRealOutputDerivatives: maxOutputDerivativeOrder is 0");
    return fmi2Error;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                        size_t nu, const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    fmu_error((Instance *)c, "fmi2GetDirectionalDerivative: "
              "providesDirectionalDerivative is false");
    return fmi2Error;
}

/* ------------------------------------------------------------------ FMU state */
/* one flat block behind an opaque handle (fmu_core.c) */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2GetFMUstate", ANY_BUT_INSTANTIATED | IN(PHASE_INSTANTIATED)))
        return fmi2Error;
    return (fmi2Status)fmu_get_state(inst, "fmi2GetFMUstate", (void **)FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *inst = (Instance *)c;
    if (!inst) return fmi2Error;
    return (fmi2Status)fmu_set_state(inst, "fmi2SetFMUstate", FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    (void)c;
    fmu_free_state((void **)FMUstate);
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    return (fmi2Status)fmu_serialized_size((Instance *)c, "fmi2SerializedFMUstateSize", FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte out[], size_t size) {
    return (fmi2Status)fmu_serialize((Instance *)c, "fmi2SerializeFMUstate", FMUstate,
                                    (unsigned char *)out, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte in[], size_t size, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    if (!inst) return fmi2Error;
    return (fmi2Status)fmu_deserialize(inst, "fmi2DeSerializeFMUstate", (const unsigned char *)in, size,
                                      (void **)FMUstate);
}
