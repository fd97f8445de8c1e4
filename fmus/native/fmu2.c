/* FMI 2.0 co-simulation functions of the native FMUs, over the model hooks of fmu2.h.
 *
 * Call sequence (FMI 2.0 section 4.2.4): instantiated -> (fmi2EnterInitializationMode)
 * initialisation -> (fmi2ExitInitializationMode) step -> (fmi2Terminate) terminated;
 * fmi2Reset returns to instantiated from anywhere. A call in a state where FMI does not
 * allow it is refused with fmi2Error and a message naming the call and the state; a
 * non-positive or non-finite communication step is refused the same way, without changing
 * anything. A non-finite input at fmi2DoStep, or a step whose outputs are not finite, is
 * an fmi2Error and the outputs keep their last valid values (as the PythonFMU build's
 * SlaveBase does). No step returns fmi2Discard: it invites a retry of the same step, which
 * cannot mend any of these, and some importers (fmusim) retry for ever.
 * fmi2GetReal reports x + 0.0, so that no output is -0 (IEEE -0 + 0 = +0).
 */
#include "fmu2.h"
#include "fmu_log.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const PHASE_NAMES[] = {
    "the instantiated state (before fmi2EnterInitializationMode)",
    "initialisation mode", "the step mode", "the terminated state", "the error state"};

/* ------------------------------------------------------------------ services */
static void vlog(Instance *inst, fmi2Status status, const char *prefix, const char *fmt,
                 va_list ap) {
    char msg[2048];
    size_t used = 0;
    if (!inst || !inst->logging_on || !inst->cb.logger) return;
    if (!log_wanted(inst->log_categories, status)) return;
    if (prefix) {
        snprintf(msg, sizeof msg, "%s: ", prefix);
        used = strlen(msg);
    }
    vsnprintf(msg + used, sizeof msg - used, fmt, ap);
    /* the message as an argument, never as the format: it may contain '%' */
    inst->cb.logger(inst->cb.componentEnvironment, inst->name, status,
                    category_name(status), "%s", msg);
}

void fmu_log(Instance *inst, fmi2Status status, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(inst, status, NULL, fmt, ap);
    va_end(ap);
}

void fmu_error(Instance *inst, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(inst, fmi2Error, inst ? inst->name : NULL, fmt, ap);
    va_end(ap);
}

const char *py_repr(double x, char *buf) {
    char tmp[40], digits[24];
    int p, exp10 = 0, nd = 0, i, pos = 0;
    const char *e;
    if (isnan(x)) { strcpy(buf, "nan"); return buf; }
    if (isinf(x)) { strcpy(buf, x > 0 ? "inf" : "-inf"); return buf; }
    /* shortest %e that reads back as x: the digits of Python's repr */
    for (p = 1; p <= 17; p++) {
        snprintf(tmp, sizeof tmp, "%.*e", p - 1, x);
        if (strtod(tmp, NULL) == x) break;
    }
    e = strchr(tmp, 'e');
    exp10 = atoi(e + 1);
    for (i = 0; tmp + i < e; i++)
        if (tmp[i] >= '0' && tmp[i] <= '9') digits[nd++] = tmp[i];
    while (nd > 1 && digits[nd - 1] == '0') nd--;
    digits[nd] = 0;
    if (signbit(x)) buf[pos++] = '-';
    if (exp10 >= -4 && exp10 < 16) {  /* fixed notation, as float_repr_style 'short' */
        if (exp10 >= 0) {
            for (i = 0; i <= exp10; i++) buf[pos++] = i < nd ? digits[i] : '0';
            buf[pos++] = '.';
            if (nd > exp10 + 1)
                for (i = exp10 + 1; i < nd; i++) buf[pos++] = digits[i];
            else
                buf[pos++] = '0';
        } else {
            buf[pos++] = '0';
            buf[pos++] = '.';
            for (i = 0; i < -exp10 - 1; i++) buf[pos++] = '0';
            for (i = 0; i < nd; i++) buf[pos++] = digits[i];
        }
        buf[pos] = 0;
    } else {
        buf[pos++] = digits[0];
        if (nd > 1) {
            buf[pos++] = '.';
            for (i = 1; i < nd; i++) buf[pos++] = digits[i];
        }
        snprintf(buf + pos, (size_t)(32 - pos), "e%c%02d", exp10 < 0 ? '-' : '+', abs(exp10));
    }
    return buf;
}

/* repr() of a str (ASCII rules; other bytes as they are) */
void py_str_repr(const char *s, char *out, size_t n) {
    int has_single = strchr(s, '\'') != NULL, has_double = strchr(s, '"') != NULL;
    char q = (has_single && !has_double) ? '"' : '\'';
    size_t pos = 0;
    if (n < 8) { if (n) out[0] = 0; return; }
    out[pos++] = q;
    for (; *s && pos + 6 < n; s++) {
        unsigned char c = (unsigned char)*s;
        if (c == (unsigned char)q || c == '\\') { out[pos++] = '\\'; out[pos++] = (char)c; }
        else if (c == '\n') { out[pos++] = '\\'; out[pos++] = 'n'; }
        else if (c == '\r') { out[pos++] = '\\'; out[pos++] = 'r'; }
        else if (c == '\t') { out[pos++] = '\\'; out[pos++] = 't'; }
        else if (c < 32 || c == 127) pos += (size_t)snprintf(out + pos, n - pos, "\\x%02x", c);
        else out[pos++] = (char)c;
    }
    out[pos++] = q;
    out[pos] = 0;
}

int first_nonfinite(const Instance *inst, int causality) {
    int vr;
    for (vr = 0; vr < N_VARS; vr++)
        if (VARS[vr].type == T_REAL && VARS[vr].causality == causality &&
            !isfinite(inst->v[vr]))
            return vr;
    return -1;
}

static int allowed(Instance *inst, const char *fn, unsigned phases) {
    if (!inst) return 0;
    if (phases & (1u << inst->phase)) return 1;
    fmu_error(inst, "%s is not allowed in %s", fn, PHASE_NAMES[inst->phase]);
    return 0;
}
#define IN(p) (1u << (p))
#define ANY_BUT_INSTANTIATED \
    (IN(PHASE_INITIALISATION) | IN(PHASE_STEP) | IN(PHASE_TERMINATED) | IN(PHASE_ERROR))

/* ------------------------------------------------------------------ basics */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n,
                               const fmi2String categories[]) {
    Instance *inst = (Instance *)c;
    unsigned mask;
    int bad;
    if (!inst) return fmi2Error;
    bad = log_mask(n, categories, &mask);
    if (bad >= 0) {
        fmu_error(inst, "fmi2SetDebugLogging: unknown log category '%s'",
                  categories[bad] ? categories[bad] : "(null)");
        return fmi2Error;
    }
    inst->logging_on = loggingOn ? 1 : 0;
    inst->log_categories = mask;
    return fmi2OK;
}

static char *dup_string(const char *x) {
    char *d = (char *)malloc(strlen(x ? x : "") + 1);
    if (d) strcpy(d, x ? x : "");
    return d;
}

static void free_strings(Instance *inst) {
    int vr;
    for (vr = 0; vr < N_VARS; vr++) {
        free(inst->s[vr]);
        inst->s[vr] = NULL;
    }
}

/* 0 ok, 1 out of memory */
static int set_starts(Instance *inst) {
    int vr;
    free_strings(inst);
    for (vr = 0; vr < N_VARS; vr++) {
        inst->v[vr] = VARS[vr].start;
        if (VARS[vr].type == T_STRING) {
            inst->s[vr] = dup_string(VARS[vr].start_str);
            if (!inst->s[vr]) return 1;
        }
    }
    inst->time = 0.0;
    inst->init_error[0] = 0;
    inst->initialised = 0;
    inst->phase = PHASE_INSTANTIATED;
    return 0;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *inst;
    (void)resources;
    (void)visible;
    if (!cb || !cb->logger) return NULL;  /* FMI 2.0: the logger is mandatory */
    inst = (Instance *)calloc(1, sizeof *inst);
    if (!inst) return NULL;
    inst->cb = *cb;
    inst->logging_on = loggingOn ? 1 : 0;
    inst->log_categories = LOG_EVERY_CATEGORY;
    inst->name = (char *)malloc(strlen(name ? name : "") + 1);
    if (!inst->name) { free(inst); return NULL; }
    strcpy(inst->name, name ? name : "");
    if (type != fmi2CoSimulation) {
        fmu_error(inst, "fmi2Instantiate: %s is a co-simulation FMU (fmuType %d asked)",
                  MODEL_IDENTIFIER, (int)type);
        free(inst->name); free(inst);
        return NULL;
    }
    if (!guid || strcmp(guid, MODEL_GUID) != 0) {
        fmu_error(inst, "fmi2Instantiate: GUID '%s' does not match the model description's "
                  "'%s'", guid ? guid : "(null)", MODEL_GUID);
        free(inst->name); free(inst);
        return NULL;
    }
    if (set_starts(inst) != 0 || model_new(inst) != 0) {
        fmu_error(inst, "fmi2Instantiate: out of memory");
        free_strings(inst);
        free(inst->name); free(inst);
        return NULL;
    }
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst) return;
    model_free(inst);
    free_strings(inst);
    free(inst->name);
    free(inst);
}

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
    char buf[32], err[sizeof inst->init_error];
    int vr;
    if (!allowed(inst, "fmi2ExitInitializationMode", IN(PHASE_INITIALISATION))) return fmi2Error;
    inst->phase = PHASE_STEP;  /* terminate and free stay possible whatever follows */
    err[0] = 0;
    vr = first_nonfinite(inst, C_PARAMETER);
    if (vr >= 0) {
        snprintf(err, sizeof err, "parameter %s = %s is not finite; it must be a finite number",
                 VARS[vr].name, py_repr(inst->v[vr], buf));
    } else if (model_setup(inst, err, sizeof err) == 0) {
        model_outputs(inst);
        vr = first_nonfinite(inst, C_OUTPUT);
        if (vr >= 0)
            snprintf(err, sizeof err, "initial output %s = %s is not finite; it must be a "
                     "finite number", VARS[vr].name, py_repr(inst->v[vr], buf));
    } else if (!err[0]) {
        snprintf(err, sizeof err, "setup failed");
    }
    if (err[0]) {
        fmu_error(inst, "%s", err);
        strcpy(inst->init_error, err);
        return fmi2Error;
    }
    inst->initialised = 1;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!allowed(inst, "fmi2Terminate", IN(PHASE_STEP) | IN(PHASE_ERROR))) return fmi2Error;
    inst->phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = (Instance *)c;
    if (!inst) return fmi2Error;
    model_free(inst);
    if (set_starts(inst) != 0 || model_new(inst) != 0) {
        fmu_error(inst, "fmi2Reset: out of memory");
        inst->phase = PHASE_ERROR;
        return fmi2Error;
    }
    return fmi2OK;
}

/* ------------------------------------------------------------------ get / set */
static const char *const TYPE_NAMES[] = {"Real", "Integer", "Boolean", "String"};

static int check_vrs(Instance *inst, const char *fn, const fmi2ValueReference vr[], size_t n,
                     int type, int *any_output) {
    size_t i;
    if (n > 0 && !vr) {
        fmu_error(inst, "%s: no value references given for %zu values", fn, n);
        return 0;
    }
    *any_output = 0;
    for (i = 0; i < n; i++) {
        if (vr[i] >= (fmi2ValueReference)N_VARS || VARS[vr[i]].type != type) {
            fmu_error(inst, "%s: value reference %u is not a%s %s variable of %s", fn,
                      (unsigned)vr[i], type == T_INTEGER ? "n" : "", TYPE_NAMES[type],
                      MODEL_IDENTIFIER);
            return 0;
        }
        if (VARS[vr[i]].causality == C_OUTPUT) *any_output = 1;
    }
    return 1;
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
    int any_output, changed[3] = {0, 0, 0};
    size_t i;
    if (!allowed(inst, fn, IN(PHASE_INSTANTIATED) | IN(PHASE_INITIALISATION) | IN(PHASE_STEP)))
        return fmi2Error;
    if (!check_vrs(inst, fn, vr, n, type, &any_output)) return fmi2Error;
    if (n > 0 && !in) { fmu_error(inst, "%s: no value array", fn); return fmi2Error; }
    for (i = 0; i < n; i++) {  /* all checked before any is set */
        const VarInfo *var = &VARS[vr[i]];
        if (var->causality == C_OUTPUT) {
            fmu_error(inst, "%s: %s is an output; it cannot be set", fn, var->name);
            return fmi2Error;
        }
        if (var->causality == C_PARAMETER && inst->phase == PHASE_STEP) {
            fmu_error(inst, "%s: parameter %s is fixed; it can be set only before "
                      "fmi2ExitInitializationMode", fn, var->name);
            return fmi2Error;
        }
    }
    for (i = 0; i < n; i++) {
        double x;
        if (type == T_REAL) x = ((const fmi2Real *)in)[i];
        else if (type == T_INTEGER) x = (double)((const fmi2Integer *)in)[i];
        else x = ((const fmi2Boolean *)in)[i] ? 1.0 : 0.0;
        inst->v[vr[i]] = x;
        changed[VARS[vr[i]].causality] = 1;
    }
    if (changed[C_PARAMETER]) model_changed(inst, C_PARAMETER);
    if (changed[C_INPUT]) model_changed(inst, C_INPUT);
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
    for (i = 0; i < n; i++) {
        const VarInfo *var = &VARS[vr[i]];
        if (var->causality != C_PARAMETER || inst->phase == PHASE_STEP) {
            fmu_error(inst, "fmi2SetString: parameter %s is fixed; it can be set only "
                      "before fmi2ExitInitializationMode", var->name);
            return fmi2Error;
        }
    }
    for (i = 0; i < n; i++) {
        char *d = dup_string(value[i]);
        if (!d) { fmu_error(inst, "fmi2SetString: out of memory"); return fmi2Error; }
        free(inst->s[vr[i]]);
        inst->s[vr[i]] = d;
    }
    if (n > 0) model_changed(inst, C_PARAMETER);
    return fmi2OK;
}

/* ------------------------------------------------------------------ step */
/* fmus/common/fmi.py's snapped_step: the step size to the nearest picosecond, so that the
 * same step computed differently by two importers (libcosim's integer nanoseconds, cosim's
 * literal) is the same double for the model */
static double snapped_step(double h) {
    double snapped;
    if (!(h > 0.0 && isfinite(h * 1e12))) return h;  /* (1e300 s: no picosecond count) */
    snapped = nearbyint(h * 1e12) / 1e12;  /* round half to even, as Python's round() */
    return snapped > 0.0 ? snapped : h;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Instance *inst = (Instance *)c;
    char buf[32];
    int vr;
    fmi2Status status;
    (void)noSetPrior;
    if (!allowed(inst, "fmi2DoStep", IN(PHASE_STEP))) return fmi2Error;
    if (inst->init_error[0]) {
        fmu_error(inst, "cannot step, initialisation failed: %s", inst->init_error);
        return fmi2Error;
    }
    if (!(h > 0.0) || !isfinite(h) || !isfinite(t)) {
        fmu_error(inst, "fmi2DoStep at t=%g s: the communication step size %s s is not a "
                  "finite number > 0", t, py_repr(h, buf));
        return fmi2Error;
    }
    if (!isfinite(t + h)) {  /* it would end at inf */
        fmu_error(inst, "fmi2DoStep at t=%g s: the communication step size %s s overflows "
                  "the time (t + h is not finite)", t, py_repr(h, buf));
        return fmi2Error;
    }
    vr = first_nonfinite(inst, C_INPUT);
    if (vr >= 0) {
        fmu_error(inst, "input %s = %s is not finite; it must be a finite number",
                  VARS[vr].name, py_repr(inst->v[vr], buf));
        return fmi2Error;
    }
    status = model_step(inst, t, snapped_step(h));
    if (status == fmi2OK) inst->time = t + h;
    return status;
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
/* One flat block: header, the wrapper's part of the instance, the model's blob. */
#define STATE_MAGIC 0x464c5850u /* "FLXP" */
typedef struct {
    uint32_t magic;
    uint32_t n_vars;
    uint64_t size;      /* of the whole block */
    char identifier[32];
    int32_t phase;
    int32_t initialised;
    double time;
    char init_error[512];
    double v[N_VARS];
} StateHeader;

typedef struct {
    size_t size;
    unsigned char *data;
} State;

/* the String variables after the header: for each, uint32 length and the bytes */
static size_t strings_bytes(const Instance *inst) {
    size_t n = 0;
    int vr;
    for (vr = 0; vr < N_VARS; vr++)
        if (VARS[vr].type == T_STRING) n += sizeof(uint32_t) + strlen(inst->s[vr]);
    return n;
}

static size_t state_bytes(const Instance *inst) {
    return sizeof(StateHeader) + strings_bytes(inst) + model_state_size(inst);
}

static void save(const Instance *inst, unsigned char *out) {
    StateHeader h;
    size_t pos = sizeof h;
    int vr;
    memset(&h, 0, sizeof h);
    h.magic = STATE_MAGIC;
    h.n_vars = N_VARS;
    h.size = state_bytes(inst);
    strncpy(h.identifier, MODEL_IDENTIFIER, sizeof h.identifier - 1);
    h.phase = (int32_t)inst->phase;
    h.initialised = inst->initialised;
    h.time = inst->time;
    memcpy(h.init_error, inst->init_error, sizeof h.init_error);
    memcpy(h.v, inst->v, sizeof h.v);
    memcpy(out, &h, sizeof h);
    for (vr = 0; vr < N_VARS; vr++) {
        if (VARS[vr].type == T_STRING) {
            uint32_t len = (uint32_t)strlen(inst->s[vr]);
            memcpy(out + pos, &len, sizeof len);
            memcpy(out + pos + sizeof len, inst->s[vr], len);
            pos += sizeof len + len;
        }
    }
    model_state_save(inst, out + pos);
}

static fmi2Status load(Instance *inst, const char *fn, const unsigned char *in, size_t n) {
    StateHeader h;
    char err[512];
    char *strs[N_VARS];
    size_t pos = sizeof h;
    int vr;
    if (!in || n < sizeof h) {
        fmu_error(inst, "%s: the state is %zu bytes, too short for a %s state", fn, n,
                  MODEL_IDENTIFIER);
        return fmi2Error;
    }
    memcpy(&h, in, sizeof h);
    if (h.magic != STATE_MAGIC || h.n_vars != N_VARS || h.size != n ||
        strncmp(h.identifier, MODEL_IDENTIFIER, sizeof h.identifier) != 0) {
        fmu_error(inst, "%s: the state was not saved by a %s FMU of this build", fn,
                  MODEL_IDENTIFIER);
        return fmi2Error;
    }
    if (h.phase < PHASE_INSTANTIATED || h.phase > PHASE_ERROR) {
        fmu_error(inst, "%s: the state holds an unknown phase %d", fn, (int)h.phase);
        return fmi2Error;
    }
    /* what no instance can have made: a set-up flag that is not 0 or 1, an instance set
     * up before initialisation ended, or one past it neither set up nor failed */
    h.init_error[sizeof h.init_error - 1] = 0;
    if ((h.initialised != 0 && h.initialised != 1) || !isfinite(h.time) ||
        (h.initialised && h.phase < PHASE_STEP) ||
        (!h.initialised && h.phase >= PHASE_STEP && !h.init_error[0] &&
         h.phase != PHASE_ERROR)) {
        fmu_error(inst, "%s: the state is inconsistent (phase %d, initialised %d, time %g); "
                  "no %s instance makes such a state", fn, (int)h.phase, (int)h.initialised,
                  h.time, MODEL_IDENTIFIER);
        return fmi2Error;
    }
    memset(strs, 0, sizeof strs);
    for (vr = 0; vr < N_VARS; vr++) {
        uint32_t len;
        if (VARS[vr].type != T_STRING) continue;
        if (pos + sizeof len > n) break;
        memcpy(&len, in + pos, sizeof len);
        pos += sizeof len;
        if (len > n - pos || !(strs[vr] = (char *)malloc((size_t)len + 1))) break;
        memcpy(strs[vr], in + pos, len);
        strs[vr][len] = 0;
        pos += len;
    }
    if (vr < N_VARS) {
        for (vr = 0; vr < N_VARS; vr++) free(strs[vr]);
        fmu_error(inst, "%s: the state's String values do not fit its size", fn);
        return fmi2Error;
    }
    {
        /* the model rebuilds itself from the saved variables: put them in first */
        double old_v[N_VARS];
        char *old_s[N_VARS];
        int old_initialised = inst->initialised;
        memcpy(old_v, inst->v, sizeof old_v);
        memcpy(old_s, inst->s, sizeof old_s);
        memcpy(inst->v, h.v, sizeof h.v);
        for (vr = 0; vr < N_VARS; vr++)
            if (VARS[vr].type == T_STRING) inst->s[vr] = strs[vr];
        inst->initialised = h.initialised;  /* the model checks its part against it */
        err[0] = 0;
        if (model_state_load(inst, in + pos, n - pos, err, sizeof err) != 0) {
            inst->initialised = old_initialised;
            memcpy(inst->v, old_v, sizeof old_v);
            memcpy(inst->s, old_s, sizeof old_s);
            for (vr = 0; vr < N_VARS; vr++) free(strs[vr]);
            fmu_error(inst, "%s: %s", fn, err[0] ? err : "the model state does not fit");
            return fmi2Error;
        }
        for (vr = 0; vr < N_VARS; vr++)
            if (VARS[vr].type == T_STRING) free(old_s[vr]);
    }
    inst->phase = (Phase)h.phase;
    inst->initialised = h.initialised;
    inst->time = h.time;
    memcpy(inst->init_error, h.init_error, sizeof h.init_error);
    inst->init_error[sizeof inst->init_error - 1] = 0;
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    State *s;
    size_t n;
    if (!allowed(inst, "fmi2GetFMUstate", ANY_BUT_INSTANTIATED | IN(PHASE_INSTANTIATED)))
        return fmi2Error;
    if (!FMUstate) { fmu_error(inst, "fmi2GetFMUstate: no state pointer"); return fmi2Error; }
    n = state_bytes(inst);
    s = (State *)*FMUstate;
    if (!s) {
        s = (State *)calloc(1, sizeof *s);
        if (!s) { fmu_error(inst, "fmi2GetFMUstate: out of memory"); return fmi2Error; }
    }
    if (s->size != n) {
        unsigned char *d = (unsigned char *)realloc(s->data, n);
        if (!d) {
            if (!*FMUstate) free(s);
            fmu_error(inst, "fmi2GetFMUstate: out of memory");
            return fmi2Error;
        }
        s->data = d;
        s->size = n;
    }
    save(inst, s->data);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    Instance *inst = (Instance *)c;
    State *s = (State *)FMUstate;
    if (!inst) return fmi2Error;
    if (!s) { fmu_error(inst, "fmi2SetFMUstate: no state"); return fmi2Error; }
    return load(inst, "fmi2SetFMUstate", s->data, s->size);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    (void)c;
    if (FMUstate && *FMUstate) {
        State *s = (State *)*FMUstate;
        free(s->data);
        free(s);
        *FMUstate = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    State *s = (State *)FMUstate;
    if (!s || !size) {
        fmu_error((Instance *)c, "fmi2SerializedFMUstateSize: no state");
        return fmi2Error;
    }
    *size = s->size;
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte out[],
                                 size_t size) {
    State *s = (State *)FMUstate;
    if (!s || !out || size < s->size) {
        fmu_error((Instance *)c, "fmi2SerializeFMUstate: no state, or a buffer of %zu bytes "
                  "for %zu", size, s ? s->size : (size_t)0);
        return fmi2Error;
    }
    memcpy(out, s->data, s->size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte in[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    Instance *inst = (Instance *)c;
    StateHeader h;
    State *s;
    if (!inst || !FMUstate) return fmi2Error;
    if (!in || size < sizeof h) {
        fmu_error(inst, "fmi2DeSerializeFMUstate: %zu bytes are too few for a %s state", size,
                  MODEL_IDENTIFIER);
        return fmi2Error;
    }
    memcpy(&h, in, sizeof h);
    if (h.magic != STATE_MAGIC || h.size != size || h.n_vars != N_VARS ||
        strncmp(h.identifier, MODEL_IDENTIFIER, sizeof h.identifier) != 0) {
        fmu_error(inst, "fmi2DeSerializeFMUstate: the %zu bytes are not a serialised %s state "
                  "of this build (or are cut short or extended)", size, MODEL_IDENTIFIER);
        return fmi2Error;
    }
    s = (State *)*FMUstate;
    if (!s) {
        s = (State *)calloc(1, sizeof *s);
        if (!s) return fmi2Error;
    }
    if (s->size != size) {
        unsigned char *d = (unsigned char *)realloc(s->data, size);
        if (!d) { if (!*FMUstate) free(s); return fmi2Error; }
        s->data = d;
        s->size = size;
    }
    memcpy(s->data, in, size);
    *FMUstate = s;
    return fmi2OK;
}
