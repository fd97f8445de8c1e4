/* What the FMI 2.0 layer (fmu2.c) and the FMI 3.0 layer (fmu3.c) share, standard-neutral:
 * the start values, the communication step's snapping, the messages' number formatting
 * (Python's repr, so that messages match the PythonFMU build's) and the FMU state as one
 * flat block. A state block carries a checksum and its own size, and every length in it is
 * checked before it is used: a block that was corrupted, truncated or saved by another
 * model or build is refused with a reason, never read past its end. The model file includes
 * this file and its standard's layer (one translation unit: fmu_model.h).
 */
#include "fmu_model.h"
#include "fmu_log.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------------ messages */
static void vlog(Instance *inst, FmuStatus status, const char *prefix, const char *fmt,
                 va_list ap) {
    char msg[2048];
    size_t used = 0;
    if (!inst || !inst->logging_on || !inst->log_fn) return;
    if (!log_wanted(inst->log_categories, status)) return;
    if (prefix) {
        snprintf(msg, sizeof msg, "%s: ", prefix);
        used = strlen(msg);
    }
    vsnprintf(msg + used, sizeof msg - used, fmt, ap);
    fmu_emit(inst, status, category_name(status), msg);
}

void fmu_log(Instance *inst, FmuStatus status, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(inst, status, NULL, fmt, ap);
    va_end(ap);
}

void fmu_error(Instance *inst, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    vlog(inst, FMU_ERROR, inst ? inst->name : NULL, fmt, ap);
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

/* ------------------------------------------------------------------ calls */
int fmu_allowed(Instance *inst, const char *fn, unsigned phases) {
    if (!inst) return 0;
    if (phases & (1u << inst->phase)) return 1;
    fmu_error(inst, "%s is not allowed in %s", fn, FMU_PHASE_NAMES[inst->phase]);
    return 0;
}

FmuStatus fmu_set_debug_logging(Instance *inst, const char *fn, int on, size_t n,
                                const char *const categories[]) {
    unsigned mask;
    int bad;
    if (!inst) return FMU_ERROR;
    if (n > 0 && !categories) {
        fmu_error(inst, "%s: no categories given for %zu", fn, n);
        return FMU_ERROR;
    }
    bad = log_mask(n, categories, &mask);
    if (bad >= 0) {
        fmu_error(inst, "%s: unknown log category '%s'", fn,
                  categories[bad] ? categories[bad] : "(null)");
        return FMU_ERROR;
    }
    inst->logging_on = on ? 1 : 0;
    inst->log_categories = mask;
    return FMU_OK;
}

Instance *fmu_instance_new(const char *name, void *log_env, void (*log_fn)(void),
                           int logging_on) {
    Instance *inst = (Instance *)calloc(1, sizeof *inst);
    if (!inst) return NULL;
    inst->log_env = log_env;
    inst->log_fn = log_fn;
    inst->logging_on = logging_on ? 1 : 0;
    inst->log_categories = LOG_EVERY_CATEGORY;
    inst->name = fmu_dup_string(name);
    if (!inst->name) { free(inst); return NULL; }
    return inst;
}

int fmu_instance_start(Instance *inst, const char *fn) {
    if (fmu_set_starts(inst) != 0 || model_new(inst) != 0) {
        fmu_error(inst, "%s: out of memory", fn);
        fmu_instance_free(inst);
        return 1;
    }
    return 0;
}

void fmu_instance_free(Instance *inst) {
    if (!inst) return;
    model_free(inst);
    fmu_free_strings(inst);
    free(inst->name);
    free(inst);
}

FmuStatus fmu_reset(Instance *inst, const char *fn) {
    if (!inst) return FMU_ERROR;
    model_free(inst);
    if (fmu_set_starts(inst) != 0 || model_new(inst) != 0) {
        fmu_error(inst, "%s: out of memory", fn);
        inst->phase = PHASE_ERROR;
        return FMU_ERROR;
    }
    return FMU_OK;
}

int fmu_check_refs(Instance *inst, const char *fn, const unsigned int *vr, size_t n, int type,
                   const char *const type_names[], long extra_real_vr, int *any_output) {
    size_t i;
    if (n > 0 && !vr) {
        fmu_error(inst, "%s: no value references given for %zu values", fn, n);
        return 0;
    }
    *any_output = 0;
    for (i = 0; i < n; i++) {
        /* compared as unsigned: (long)0xffffffff is -1 where long has 32 bits (win64) */
        if (type == T_REAL && extra_real_vr >= 0 && vr[i] == (unsigned long)extra_real_vr)
            continue;
        if (vr[i] >= (unsigned)N_VARS || VARS[vr[i]].type != type) {
            fmu_error(inst, "%s: value reference %u is not a%s %s variable of %s", fn,
                      vr[i], strchr("AEIOU", type_names[type][0]) ? "n" : "",
                      type_names[type], MODEL_IDENTIFIER);
            return 0;
        }
        if (VARS[vr[i]].causality == C_OUTPUT) *any_output = 1;
    }
    return 1;
}

int fmu_check_settable(Instance *inst, const char *fn, const unsigned int *vr, size_t n,
                       const char *exit_fn) {
    unsigned char seen[N_VARS > 0 ? N_VARS : 1];
    size_t i;
    /* a reference set twice in one call has no one value (and a caller's count past the
     * model's variables is one): refused, before anything is set */
    memset(seen, 0, sizeof seen);
    for (i = 0; i < n; i++) {
        if (seen[vr[i]]) {
            fmu_error(inst, "%s: value reference %u (%s) is given more than once", fn, vr[i],
                      VARS[vr[i]].name);
            return 0;
        }
        seen[vr[i]] = 1;
    }
    for (i = 0; i < n; i++) {  /* all checked before any is set */
        const VarInfo *var = &VARS[vr[i]];
        if (var->causality == C_OUTPUT) {
            fmu_error(inst, "%s: %s is an output; it cannot be set", fn, var->name);
            return 0;
        }
        if (var->causality == C_PARAMETER && inst->phase == PHASE_STEP) {
            fmu_error(inst, "%s: parameter %s is fixed; it can be set only before %s", fn,
                      var->name, exit_fn);
            return 0;
        }
    }
    return 1;
}

void fmu_changed(Instance *inst, const unsigned int *vr, size_t n) {
    int changed[3] = {0, 0, 0};
    size_t i;
    for (i = 0; i < n; i++) changed[VARS[vr[i]].causality] = 1;
    if (changed[C_PARAMETER]) model_changed(inst, C_PARAMETER);
    if (changed[C_INPUT]) model_changed(inst, C_INPUT);
}

FmuStatus fmu_set_strings(Instance *inst, const char *fn, const unsigned int *vr, size_t n,
                          const char *const values[]) {
    char **d;
    size_t i;
    if (n == 0) return FMU_OK;
    /* copies on the heap, all made before any is freed: the count is the caller's, and a
     * value may be the FMU's own string (a get's result passed back) */
    d = (char **)calloc(n, sizeof *d);
    if (!d) { fmu_error(inst, "%s: out of memory", fn); return FMU_ERROR; }
    for (i = 0; i < n; i++) {
        d[i] = fmu_dup_string(values[i]);
        if (!d[i]) {
            while (i > 0) free(d[--i]);
            free(d);
            fmu_error(inst, "%s: out of memory", fn);
            return FMU_ERROR;
        }
    }
    for (i = 0; i < n; i++) {
        free(inst->s[vr[i]]);
        inst->s[vr[i]] = d[i];
    }
    free(d);
    model_changed(inst, C_PARAMETER);
    return FMU_OK;
}

/* ------------------------------------------------------------------ start values */
char *fmu_dup_string(const char *x) {
    char *d = (char *)malloc(strlen(x ? x : "") + 1);
    if (d) strcpy(d, x ? x : "");
    return d;
}

void fmu_free_strings(Instance *inst) {
    int vr;
    for (vr = 0; vr < N_VARS; vr++) {
        free(inst->s[vr]);
        inst->s[vr] = NULL;
    }
}

int fmu_set_starts(Instance *inst) {
    int vr;
    fmu_free_strings(inst);
    for (vr = 0; vr < N_VARS; vr++) {
        inst->v[vr] = VARS[vr].start;
        if (VARS[vr].type == T_STRING) {
            inst->s[vr] = fmu_dup_string(VARS[vr].start_str);
            if (!inst->s[vr]) return 1;
        }
    }
    inst->time = 0.0;
    inst->init_error[0] = 0;
    inst->initialised = 0;
    inst->phase = PHASE_INSTANTIATED;
    return 0;
}

/* fmus/common/fmi_slave.py's snapped_step: the step size to the nearest picosecond, so that the
 * same step computed differently by two importers (libcosim's integer nanoseconds, cosim's
 * literal) is the same double for the model */
double fmu_snapped_step(double h) {
    double snapped;
    if (!(h > 0.0 && isfinite(h * 1e12))) return h;  /* (1e300 s: no picosecond count) */
    snapped = nearbyint(h * 1e12) / 1e12;  /* round half to even, as Python's round() */
    return snapped > 0.0 ? snapped : h;
}

/* ------------------------------------------------------------------ FMU state */
/* One flat block: header, the String values (for each, uint32 length and the bytes), the
 * model's blob. The checksum covers the whole block with its own field zero. */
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
    uint64_t checksum;  /* FNV-1a of the block, this field zero (last: the offsets above
                         * are those of the FMI 2.0 build's states before it) */
} StateHeader;

static uint64_t fnv1a(const unsigned char *p, size_t n, size_t skip_at) {
    uint64_t h = 1469598103934665603ull;
    size_t i;
    for (i = 0; i < n; i++) {
        unsigned char b = (i >= skip_at && i < skip_at + sizeof(uint64_t)) ? 0 : p[i];
        h = (h ^ b) * 1099511628211ull;
    }
    return h;
}
#define CHECKSUM_AT offsetof(StateHeader, checksum)

static size_t strings_bytes(const Instance *inst) {
    size_t n = 0;
    int vr;
    for (vr = 0; vr < N_VARS; vr++)
        if (VARS[vr].type == T_STRING) n += sizeof(uint32_t) + strlen(inst->s[vr]);
    return n;
}

size_t fmu_state_bytes(const Instance *inst) {
    return sizeof(StateHeader) + strings_bytes(inst) + model_state_size(inst);
}

void fmu_state_save(const Instance *inst, unsigned char *out) {
    StateHeader h;
    size_t pos = sizeof h;
    int vr;
    memset(&h, 0, sizeof h);
    h.magic = STATE_MAGIC;
    h.n_vars = N_VARS;
    h.size = fmu_state_bytes(inst);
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
    h.checksum = fnv1a(out, (size_t)h.size, CHECKSUM_AT);
    memcpy(out + CHECKSUM_AT, &h.checksum, sizeof h.checksum);
}

/* the offset of the model's blob, or 0 when the String values do not fit */
static size_t strings_end(const unsigned char *in, size_t n) {
    size_t pos = sizeof(StateHeader);
    int vr;
    for (vr = 0; vr < N_VARS; vr++) {
        uint32_t len;
        if (VARS[vr].type != T_STRING) continue;
        if (pos + sizeof len > n) return 0;
        memcpy(&len, in + pos, sizeof len);
        pos += sizeof len;
        if (len > n - pos) return 0;
        pos += len;
    }
    return pos;
}

int fmu_state_check(const unsigned char *in, size_t n, char *err, size_t en) {
    StateHeader h;
    if (!in || n < sizeof h) {
        snprintf(err, en, "the state is %zu bytes, too short for a %s state", in ? n : 0,
                 MODEL_IDENTIFIER);
        return 1;
    }
    memcpy(&h, in, sizeof h);
    if (h.magic != STATE_MAGIC || h.n_vars != N_VARS || h.size != n ||
        strncmp(h.identifier, MODEL_IDENTIFIER, sizeof h.identifier) != 0) {
        snprintf(err, en, "the state was not saved by a %s FMU of this build",
                 MODEL_IDENTIFIER);
        return 1;
    }
    if (h.checksum != fnv1a(in, n, CHECKSUM_AT)) {
        snprintf(err, en, "the state's checksum does not match its bytes (corrupted)");
        return 1;
    }
    if (h.phase < PHASE_INSTANTIATED || h.phase > PHASE_ERROR) {
        snprintf(err, en, "the state holds an unknown phase %d", (int)h.phase);
        return 1;
    }
    /* what no instance can have made: a set-up flag that is not 0 or 1, an instance set
     * up before initialisation ended, or one past it neither set up nor failed */
    h.init_error[sizeof h.init_error - 1] = 0;
    if ((h.initialised != 0 && h.initialised != 1) || !isfinite(h.time) ||
        (h.initialised && h.phase < PHASE_STEP) ||
        (!h.initialised && h.phase >= PHASE_STEP && !h.init_error[0] &&
         h.phase != PHASE_ERROR)) {
        snprintf(err, en, "the state is inconsistent (phase %d, initialised %d, time %g); "
                 "no %s instance makes such a state", (int)h.phase, (int)h.initialised,
                 h.time, MODEL_IDENTIFIER);
        return 1;
    }
    if (!strings_end(in, n)) {
        snprintf(err, en, "the state's String values do not fit its size");
        return 1;
    }
    return 0;
}

int fmu_state_load(Instance *inst, const unsigned char *in, size_t n, char *err, size_t en) {
    StateHeader h;
    char *strs[N_VARS];
    double old_v[N_VARS];
    char *old_s[N_VARS];
    size_t pos;
    int vr, bad = 0, old_initialised = inst->initialised;
    if (fmu_state_check(in, n, err, en)) return 1;
    memcpy(&h, in, sizeof h);
    memset(strs, 0, sizeof strs);
    pos = sizeof h;
    for (vr = 0; vr < N_VARS; vr++) {
        uint32_t len;
        if (VARS[vr].type != T_STRING) continue;
        memcpy(&len, in + pos, sizeof len);
        pos += sizeof len;
        if (!(strs[vr] = (char *)malloc((size_t)len + 1))) { bad = 1; break; }
        memcpy(strs[vr], in + pos, len);
        strs[vr][len] = 0;
        pos += len;
    }
    if (bad) {
        for (vr = 0; vr < N_VARS; vr++) free(strs[vr]);
        snprintf(err, en, "out of memory for the state's String values");
        return 1;
    }
    /* the model rebuilds itself from the saved variables: put them in first */
    memcpy(old_v, inst->v, sizeof old_v);
    memcpy(old_s, inst->s, sizeof old_s);
    memcpy(inst->v, h.v, sizeof h.v);
    for (vr = 0; vr < N_VARS; vr++)
        if (VARS[vr].type == T_STRING) inst->s[vr] = strs[vr];
    inst->initialised = h.initialised;  /* the model checks its part against it */
    err[0] = 0;
    if (model_state_load(inst, in + pos, n - pos, err, en) != 0) {
        inst->initialised = old_initialised;
        memcpy(inst->v, old_v, sizeof old_v);
        memcpy(inst->s, old_s, sizeof old_s);
        for (vr = 0; vr < N_VARS; vr++) free(strs[vr]);
        if (!err[0]) snprintf(err, en, "the model state does not fit");
        return 1;
    }
    for (vr = 0; vr < N_VARS; vr++)
        if (VARS[vr].type == T_STRING) free(old_s[vr]);
    inst->phase = (Phase)h.phase;
    inst->initialised = h.initialised;
    inst->time = h.time;
    memcpy(inst->init_error, h.init_error, sizeof h.init_error);
    inst->init_error[sizeof inst->init_error - 1] = 0;
    return 0;
}

/* params_check(): the declared parameters' rules and messages, generated by
 * cosim/builders/native.py from the model's parameter declaration (fmus/<kind>/parameters.py) */
#include "params_check.h"

/* ------------------------------------------------------------------ the layers' bodies */
/* What fmi2/fmi3 ExitInitializationMode, DoStep and the FMU-state calls do once the layer
 * has checked the call's state; `fn` is the standard's name of the call, for messages. */
FmuStatus fmu_exit_initialisation(Instance *inst) {
    char buf[32], err[sizeof inst->init_error];
    int vr;
    inst->phase = PHASE_STEP;  /* terminate and free stay possible whatever follows */
    err[0] = 0;
    vr = first_nonfinite(inst, C_PARAMETER);
    if (vr >= 0) {
        snprintf(err, sizeof err, "parameter %s = %s is not finite; it must be a finite number",
                 VARS[vr].name, py_repr(inst->v[vr], buf));
    } else if (params_check(inst, err, sizeof err) != 0) {
        /* err: the declaration's message for the first bad parameter */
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
        return FMU_ERROR;
    }
    inst->initialised = 1;
    return FMU_OK;
}

FmuStatus fmu_step(Instance *inst, const char *fn, double t, double h) {
    char buf[32];
    int vr;
    FmuStatus status;
    if (inst->init_error[0]) {
        fmu_error(inst, "cannot step, initialisation failed: %s", inst->init_error);
        return FMU_ERROR;
    }
    if (!(h > 0.0) || !isfinite(h) || !isfinite(t)) {
        fmu_error(inst, "%s at t=%g s: the communication step size %s s is not a finite "
                  "number > 0", fn, t, py_repr(h, buf));
        return FMU_ERROR;
    }
    if (!isfinite(t + h)) {  /* it would end at inf */
        fmu_error(inst, "%s at t=%g s: the communication step size %s s overflows the time "
                  "(t + h is not finite)", fn, t, py_repr(h, buf));
        return FMU_ERROR;
    }
    vr = first_nonfinite(inst, C_INPUT);
    if (vr >= 0) {
        fmu_error(inst, "input %s = %s is not finite; it must be a finite number",
                  VARS[vr].name, py_repr(inst->v[vr], buf));
        return FMU_ERROR;
    }
    status = model_step(inst, t, fmu_snapped_step(h));
    if (status == FMU_OK) inst->time = t + h;
    return status;
}

/* an FMU state handle: one flat block behind the importer's opaque pointer */
typedef struct {
    size_t size;
    unsigned char *data;
} State;

/* *slot resized to n bytes (a new State when *slot is NULL); NULL when out of memory */
static State *state_slot(void **slot, size_t n) {
    State *s = (State *)*slot;
    if (!s) {
        s = (State *)calloc(1, sizeof *s);
        if (!s) return NULL;
    }
    if (s->size != n) {
        unsigned char *d = (unsigned char *)realloc(s->data, n);
        if (!d) {
            if (!*slot) free(s);
            return NULL;
        }
        s->data = d;
        s->size = n;
    }
    *slot = s;
    return s;
}

FmuStatus fmu_get_state(Instance *inst, const char *fn, void **slot) {
    State *s;
    if (!slot) { fmu_error(inst, "%s: no state pointer", fn); return FMU_ERROR; }
    s = state_slot(slot, fmu_state_bytes(inst));
    if (!s) { fmu_error(inst, "%s: out of memory", fn); return FMU_ERROR; }
    fmu_state_save(inst, s->data);
    return FMU_OK;
}

FmuStatus fmu_set_state(Instance *inst, const char *fn, void *handle) {
    State *s = (State *)handle;
    char err[512];
    if (!s) { fmu_error(inst, "%s: no state", fn); return FMU_ERROR; }
    if (fmu_state_load(inst, s->data, s->size, err, sizeof err) != 0) {
        fmu_error(inst, "%s: %s", fn, err);
        return FMU_ERROR;
    }
    return FMU_OK;
}

void fmu_free_state(void **slot) {
    if (slot && *slot) {
        State *s = (State *)*slot;
        free(s->data);
        free(s);
        *slot = NULL;
    }
}

FmuStatus fmu_serialized_size(Instance *inst, const char *fn, void *handle, size_t *size) {
    State *s = (State *)handle;
    if (!s || !size) { fmu_error(inst, "%s: no state", fn); return FMU_ERROR; }
    *size = s->size;
    return FMU_OK;
}

FmuStatus fmu_serialize(Instance *inst, const char *fn, void *handle, unsigned char *out,
                        size_t size) {
    State *s = (State *)handle;
    if (!s || !out || size < s->size) {
        fmu_error(inst, "%s: no state, or a buffer of %zu bytes for %zu", fn, size,
                  s ? s->size : (size_t)0);
        return FMU_ERROR;
    }
    memcpy(out, s->data, s->size);
    return FMU_OK;
}

FmuStatus fmu_deserialize(Instance *inst, const char *fn, const unsigned char *in,
                          size_t size, void **slot) {
    State *s;
    char err[512];
    if (!slot) { fmu_error(inst, "%s: no state pointer", fn); return FMU_ERROR; }
    if (fmu_state_check(in, size, err, sizeof err) != 0) {  /* the whole block, first */
        fmu_error(inst, "%s: %s", fn, err);
        return FMU_ERROR;
    }
    s = state_slot(slot, size);
    if (!s) { fmu_error(inst, "%s: out of memory", fn); return FMU_ERROR; }
    memcpy(s->data, in, size);
    return FMU_OK;
}
