/* The FMI 2.0 front of a PythonFMU build: the call-sequence, GUID and status rules of the
 * native builds (fmu2.c) around pythonfmu's own binary, which it loads beside itself.
 *
 * Why: pythonfmu's C++ side cannot say fmi2Error. A slave's do_step that returns False is
 * fmi2Discard (an invitation to retry the same step, which fmusim takes for ever), any
 * exception is fmi2Fatal (the instance is dead), the result of exit_initialization_mode
 * is ignored (fmi2OK whatever happened), and it checks neither the GUID nor the order of
 * calls. SlaveBase logs every failure with the error status; this front sees those
 * messages (it instantiates the inner FMU with logging on and passes on only what the
 * importer asked for, as fmu2.c filters its own) and turns a call that logged an error
 * into fmi2Error. The states and their messages are fmu2.c's.
 *
 * pythonfmu's binary checks no call's arguments either: an unknown or wrong-type value
 * reference is an exception (fmi2Fatal, after which the next valid call can crash), a
 * resource location that is not its FMU's folder aborts the host (std::logic_error) or
 * crashes it. So every get and set is checked here against the model's variable table
 * (VAR_TABLE) before pythonfmu sees it, as fmu2.c checks its own, and pythonfmu always gets
 * the resources folder beside this binary (binaries/linux64/../../resources), whatever the
 * importer passed: the FMU's resources are there in every unzipped FMU.
 *
 * Compiled by cosim/builders/pyfmu.py with MODEL_IDENTIFIER, MODEL_GUID, INNER_LIBRARY
 * (the file name of pythonfmu's binary in the same folder) and VAR_TABLE defined:
 * two characters per value reference from 0, its type (R, I, B, S) and causality
 * (p parameter, c calculated parameter, i input, o output, l local, x another),
 * "--" for a value reference the model does not have. Only the fmi2
 * functions are visible; the inner library is opened RTLD_LOCAL, so its own fmi2 names
 * never bind to another FMU's.
 */
#ifndef _GNU_SOURCE
#define _GNU_SOURCE  /* dladdr */
#endif
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <limits.h>
#include <stdlib.h>

#include "fmi2Functions.h"
#include "fmu_log.h"

static const char VARS[] = VAR_TABLE;
#define N_VARS ((sizeof VARS - 1) / 2)

enum { PHASE_INSTANTIATED, PHASE_INITIALISATION, PHASE_STEP, PHASE_TERMINATED };

static const char *const PHASE_NAMES[] = {
    "the instantiated state (before fmi2EnterInitializationMode)",
    "initialisation mode", "the step mode", "the terminated state"};
#define IN(p) (1u << (p))
#define ANY_BUT_INSTANTIATED (IN(PHASE_INITIALISATION) | IN(PHASE_STEP) | IN(PHASE_TERMINATED))

/* the inner library's functions */
static struct {
    int loaded;
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2ResetTYPE *Reset;
    fmi2GetRealTYPE *GetReal;
    fmi2GetIntegerTYPE *GetInteger;
    fmi2GetBooleanTYPE *GetBoolean;
    fmi2GetStringTYPE *GetString;
    fmi2SetRealTYPE *SetReal;
    fmi2SetIntegerTYPE *SetInteger;
    fmi2SetBooleanTYPE *SetBoolean;
    fmi2SetStringTYPE *SetString;
    fmi2GetFMUstateTYPE *GetFMUstate;
    fmi2SetFMUstateTYPE *SetFMUstate;
    fmi2FreeFMUstateTYPE *FreeFMUstate;
    fmi2SerializedFMUstateSizeTYPE *SerializedFMUstateSize;
    fmi2SerializeFMUstateTYPE *SerializeFMUstate;
    fmi2DeSerializeFMUstateTYPE *DeSerializeFMUstate;
    fmi2DoStepTYPE *DoStep;
} F;

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions outer_cb;  /* the importer's */
    fmi2CallbackFunctions inner_cb;  /* ours: shim_logger, this instance as environment */
    char *name;
    int phase, logging_on;
    unsigned log_categories;
    fmi2Status worst;                /* worst status logged by the inner FMU in this call */
    char init_error[1024];           /* the message of a failed initialisation */
} Shim;

static void emit(Shim *s, fmi2Status status, const char *category, const char *msg) {
    if (!s->logging_on || !s->outer_cb.logger || !log_wanted(s->log_categories, status))
        return;
    /* the message as an argument, never as the format: it may contain '%' */
    s->outer_cb.logger(s->outer_cb.componentEnvironment, s->name, status,
                       category && *category ? category : category_name(status), "%s", msg);
}

static void shim_error(Shim *s, const char *fmt, ...) {
    char msg[2048];
    size_t used;
    va_list ap;
    snprintf(msg, sizeof msg, "%s: ", s->name);
    used = strlen(msg);
    va_start(ap, fmt);
    vsnprintf(msg + used, sizeof msg - used, fmt, ap);
    va_end(ap);
    emit(s, fmi2Error, "logStatusError", msg);
}

/* the inner FMU's logger: remember the worst status, pass on what the importer asked for */
static void shim_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    Shim *s = (Shim *)env;
    char msg[4096];
    va_list ap;
    (void)name;
    if (!s) return;
    va_start(ap, message);
    vsnprintf(msg, sizeof msg, message ? message : "", ap);
    va_end(ap);
    if (status > s->worst) s->worst = status;
    if (status >= fmi2Error && s->phase == PHASE_INITIALISATION && !s->init_error[0]) {
        /* SlaveBase's message is "<instance>: <what>": keep <what> */
        const char *what = msg;
        size_t n = strlen(s->name);
        if (strncmp(msg, s->name, n) == 0 && msg[n] == ':' && msg[n + 1] == ' ')
            what = msg + n + 2;
        snprintf(s->init_error, sizeof s->init_error, "%s", what);
    }
    emit(s, status, category, msg);
}

/* the folder of this binary (binaries/linux64), without a trailing slash, into dir[n] */
static int own_folder(Shim *s, char *dir, size_t n) {
    static int anchor;
    Dl_info info;
    const char *slash;
    if (!dladdr((void *)&anchor, &info) || !info.dli_fname) {
        shim_error(s, "fmi2Instantiate: cannot find the folder of %s's binary",
                   MODEL_IDENTIFIER);
        return 0;
    }
    slash = strrchr(info.dli_fname, '/');
    snprintf(dir, n, "%.*s", slash ? (int)(slash - info.dli_fname) : 1,
             slash ? info.dli_fname : ".");
    return 1;
}

/* the resource location pythonfmu gets: file:// and the absolute path of the resources
 * folder beside this binary (pythonfmu strips "file://" and decodes nothing) */
static int own_resources(Shim *s, char *uri, size_t n) {
    char dir[4096], rel[4200], abs_path[PATH_MAX];
    if (!own_folder(s, dir, sizeof dir)) return 0;
    snprintf(rel, sizeof rel, "%s/../../resources", dir);
    if (!realpath(rel, abs_path)) {
        shim_error(s, "fmi2Instantiate: %s has no resources folder beside its binary (%s)",
                   MODEL_IDENTIFIER, rel);
        return 0;
    }
    snprintf(uri, n, "file://%s", abs_path);
    return 1;
}

static int load_inner(Shim *s) {
    char dir[4096], path[4200];
    void *lib;
    if (F.loaded) return 1;
    if (!own_folder(s, dir, sizeof dir)) return 0;
    snprintf(path, sizeof path, "%s/%s", dir, INNER_LIBRARY);
    lib = dlopen(path, RTLD_LAZY | RTLD_LOCAL);
    if (!lib) {
        shim_error(s, "fmi2Instantiate: cannot load %s: %s", path, dlerror());
        return 0;
    }
#define LOAD(fn)                                                               \
    do {                                                                       \
        *(void **)(&F.fn) = dlsym(lib, "fmi2" #fn);                            \
        if (!F.fn) {                                                           \
            shim_error(s, "fmi2Instantiate: %s has no fmi2" #fn, path);        \
            return 0;                                                          \
        }                                                                      \
    } while (0)
    LOAD(Instantiate); LOAD(FreeInstance); LOAD(SetupExperiment);
    LOAD(EnterInitializationMode); LOAD(ExitInitializationMode); LOAD(Terminate);
    LOAD(Reset); LOAD(GetReal); LOAD(GetInteger); LOAD(GetBoolean); LOAD(GetString);
    LOAD(SetReal); LOAD(SetInteger); LOAD(SetBoolean); LOAD(SetString); LOAD(GetFMUstate);
    LOAD(SetFMUstate); LOAD(FreeFMUstate); LOAD(SerializedFMUstateSize);
    LOAD(SerializeFMUstate); LOAD(DeSerializeFMUstate); LOAD(DoStep);
#undef LOAD
    F.loaded = 1;  /* the library stays loaded: pythonfmu keeps its interpreter state */
    return 1;
}

static int allowed(Shim *s, const char *fn, unsigned phases) {
    if (!s) return 0;
    if (phases & IN(s->phase)) return 1;
    shim_error(s, "%s is not allowed in %s", fn, PHASE_NAMES[s->phase]);
    return 0;
}

/* the status of an inner call: fmi2Error if it logged an error (a Discard or an OK that
 * SlaveBase gave for a failure), else what it returned */
static fmi2Status outcome(Shim *s, fmi2Status st) {
    if (st == fmi2Fatal || s->worst == fmi2Fatal) return fmi2Fatal;
    if (s->worst >= fmi2Error || st == fmi2Error || st == fmi2Discard) return fmi2Error;
    return st;
}
#define CALL(s, expr) ((s)->worst = fmi2OK, outcome((s), (expr)))
/* a getter's status is the inner one: after a refused input SlaveBase logs the error and
 * answers with the last valid outputs, which is fmi2OK, as in the native builds (fmu2.c
 * logs the same message and returns fmi2OK) */
static fmi2Status get_outcome(fmi2Status st) {
    return st == fmi2Discard ? fmi2Error : st;
}

/* ------------------------------------------------------------------ basics */
FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n,
                                           const fmi2String categories[]) {
    Shim *s = (Shim *)c;
    unsigned mask;
    int bad;
    if (!s) return fmi2Error;
    if (n > 0 && !categories) {
        shim_error(s, "fmi2SetDebugLogging: no categories given for %zu", n);
        return fmi2Error;
    }
    bad = log_mask(n, categories, &mask);
    if (bad >= 0) {
        shim_error(s, "fmi2SetDebugLogging: unknown log category '%s'",
                   categories[bad] ? categories[bad] : "(null)");
        return fmi2Error;
    }
    s->logging_on = loggingOn ? 1 : 0;
    s->log_categories = mask;
    return fmi2OK;
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                          fmi2String resources,
                                          const fmi2CallbackFunctions *cb,
                                          fmi2Boolean visible, fmi2Boolean loggingOn) {
    Shim *s;
    char uri[PATH_MAX + 16];
    if (!cb || !cb->logger) return NULL;  /* FMI 2.0: the logger is mandatory */
    s = (Shim *)calloc(1, sizeof *s);
    if (!s) return NULL;
    s->outer_cb = *cb;
    s->logging_on = loggingOn ? 1 : 0;
    s->log_categories = LOG_EVERY_CATEGORY;
    s->name = (char *)malloc(strlen(name ? name : "") + 1);
    if (!s->name) { free(s); return NULL; }
    strcpy(s->name, name ? name : "");
    if (type != fmi2CoSimulation) {
        shim_error(s, "fmi2Instantiate: %s is a co-simulation FMU (fmuType %d asked)",
                   MODEL_IDENTIFIER, (int)type);
        goto fail;
    }
    if (!guid || strcmp(guid, MODEL_GUID) != 0) {
        shim_error(s, "fmi2Instantiate: GUID '%s' does not match the model description's "
                   "'%s'", guid ? guid : "(null)", MODEL_GUID);
        goto fail;
    }
    (void)resources;  /* pythonfmu gets its own folder's (see the top of this file) */
    if (!load_inner(s) || !own_resources(s, uri, sizeof uri)) goto fail;
    s->inner_cb = *cb;
    s->inner_cb.logger = shim_logger;
    s->inner_cb.componentEnvironment = s;
    s->inner = F.Instantiate(name, type, guid, uri, &s->inner_cb, visible, fmi2True);
    if (!s->inner) goto fail;
    return s;
fail:
    free(s->name);
    free(s);
    return NULL;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c) {
    Shim *s = (Shim *)c;
    if (!s) return;
    if (s->inner) F.FreeInstance(s->inner);
    free(s->name);
    free(s);
}

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                                           fmi2Real tolerance, fmi2Real startTime,
                                           fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Shim *s = (Shim *)c;
    if (!allowed(s, "fmi2SetupExperiment", IN(PHASE_INSTANTIATED))) return fmi2Error;
    return CALL(s, F.SetupExperiment(s->inner, toleranceDefined, tolerance, startTime,
                                     stopTimeDefined, stopTime));
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Shim *s = (Shim *)c;
    fmi2Status st;
    if (!allowed(s, "fmi2EnterInitializationMode", IN(PHASE_INSTANTIATED))) return fmi2Error;
    st = CALL(s, F.EnterInitializationMode(s->inner));
    if (st <= fmi2Warning) s->phase = PHASE_INITIALISATION;
    return st;
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Shim *s = (Shim *)c;
    fmi2Status st;
    if (!allowed(s, "fmi2ExitInitializationMode", IN(PHASE_INITIALISATION))) return fmi2Error;
    s->init_error[0] = 0;
    st = CALL(s, F.ExitInitializationMode(s->inner));
    if (st >= fmi2Error && !s->init_error[0])
        snprintf(s->init_error, sizeof s->init_error, "setup failed");
    if (st < fmi2Error) s->init_error[0] = 0;
    s->phase = PHASE_STEP;  /* terminate and free stay possible whatever follows */
    return st;
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component c) {
    Shim *s = (Shim *)c;
    fmi2Status st;
    if (!allowed(s, "fmi2Terminate", IN(PHASE_STEP))) return fmi2Error;
    st = CALL(s, F.Terminate(s->inner));
    s->phase = PHASE_TERMINATED;
    return st;
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component c) {
    Shim *s = (Shim *)c;
    fmi2Status st;
    if (!s) return fmi2Error;
    st = CALL(s, F.Reset(s->inner));
    if (st <= fmi2Warning) {
        s->phase = PHASE_INSTANTIATED;
        s->init_error[0] = 0;
    }
    return st;
}

/* ------------------------------------------------------------------ get / set */
/* vr[0..n) are variables of `type` ('R', 'I', 'B', 'S'), and the arrays are there; a set
 * also names no reference twice (which value would win?) and no output. The messages are
 * fmu2.c's. */
static int check_refs(Shim *s, const char *fn, const fmi2ValueReference vr[], size_t n,
                      const void *values, char type, int set) {
    static const char *const names[] = {"Real", "Integer", "Boolean", "String"};
    const char *tn = names[strchr("RIBS", type) - "RIBS"];
    unsigned char seen[N_VARS > 0 ? N_VARS : 1];
    size_t i;
    if (n > 0 && !vr) {
        shim_error(s, "%s: no value references given for %zu values", fn, n);
        return 0;
    }
    if (n > 0 && !values) {
        shim_error(s, "%s: no value array", fn);
        return 0;
    }
    memset(seen, 0, sizeof seen);
    for (i = 0; i < n; i++) {
        if (vr[i] >= N_VARS || VARS[2 * vr[i]] != type) {
            shim_error(s, "%s: value reference %u is not a%s %s variable of %s", fn, vr[i],
                       type == 'I' ? "n" : "", tn, MODEL_IDENTIFIER);
            return 0;
        }
        if (!set) continue;
        if (VARS[2 * vr[i] + 1] == 'o') {
            shim_error(s, "%s: value reference %u is an output; it cannot be set", fn, vr[i]);
            return 0;
        }
        if (seen[vr[i]]) {
            shim_error(s, "%s: value reference %u is given more than once", fn, vr[i]);
            return 0;
        }
        seen[vr[i]] = 1;
    }
    return 1;
}

#define GETTER(Type, CType, T)                                                           \
    FMI2_Export fmi2Status fmi2Get##Type(fmi2Component c, const fmi2ValueReference vr[], \
                                         size_t n, CType value[]) {                      \
        Shim *s = (Shim *)c;                                                             \
        if (!allowed(s, "fmi2Get" #Type, ANY_BUT_INSTANTIATED)) return fmi2Error;        \
        if (!check_refs(s, "fmi2Get" #Type, vr, n, value, T, 0)) return fmi2Error;       \
        return get_outcome(F.Get##Type(s->inner, vr, n, value));                         \
    }
#define SETTER(Type, CType, T)                                                           \
    FMI2_Export fmi2Status fmi2Set##Type(fmi2Component c, const fmi2ValueReference vr[], \
                                         size_t n, const CType value[]) {                \
        Shim *s = (Shim *)c;                                                             \
        if (!allowed(s, "fmi2Set" #Type, IN(PHASE_INSTANTIATED) |                        \
                     IN(PHASE_INITIALISATION) | IN(PHASE_STEP)))                         \
            return fmi2Error;                                                            \
        if (!check_refs(s, "fmi2Set" #Type, vr, n, value, T, 1)) return fmi2Error;       \
        return CALL(s, F.Set##Type(s->inner, vr, n, value));                             \
    }
GETTER(Real, fmi2Real, 'R')
GETTER(Integer, fmi2Integer, 'I')
GETTER(Boolean, fmi2Boolean, 'B')
GETTER(String, fmi2String, 'S')
SETTER(Real, fmi2Real, 'R')
SETTER(Integer, fmi2Integer, 'I')
SETTER(Boolean, fmi2Boolean, 'B')
SETTER(String, fmi2String, 'S')

/* ------------------------------------------------------------------ step */
FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h,
                                  fmi2Boolean noSetPrior) {
    Shim *s = (Shim *)c;
    if (!allowed(s, "fmi2DoStep", IN(PHASE_STEP))) return fmi2Error;
    if (s->init_error[0]) {
        shim_error(s, "cannot step, initialisation failed: %s", s->init_error);
        return fmi2Error;
    }
    return CALL(s, F.DoStep(s->inner, t, h, noSetPrior));
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c) {
    Shim *s = (Shim *)c;
    if (s) shim_error(s, "fmi2CancelStep: %s steps synchronously; there is nothing to "
                      "cancel", MODEL_IDENTIFIER);
    return fmi2Error;
}

static fmi2Status no_status(fmi2Component c, const char *fn) {
    Shim *s = (Shim *)c;
    if (s) shim_error(s, "%s: not provided (steps are synchronous)", fn);
    return fmi2Discard;  /* FMI 2.0: the status asked for is not available */
}
FMI2_Export fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    (void)k; (void)v;
    return no_status(c, "fmi2GetStatus");
}
FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    (void)k; (void)v;
    return no_status(c, "fmi2GetRealStatus");
}
FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k,
                                            fmi2Integer *v) {
    (void)k; (void)v;
    return no_status(c, "fmi2GetIntegerStatus");
}
FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k,
                                            fmi2Boolean *v) {
    (void)k; (void)v;
    return no_status(c, "fmi2GetBooleanStatus");
}
FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k,
                                           fmi2String *v) {
    (void)k; (void)v;
    return no_status(c, "fmi2GetStringStatus");
}

static fmi2Status not_provided(fmi2Component c, const char *fn) {
    Shim *s = (Shim *)c;
    if (s) shim_error(s, "%s: not provided (canInterpolateInputs, "
                      "maxOutputDerivativeOrder and providesDirectionalDerivative are false)", fn);
    return fmi2Error;
}
FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                                   size_t n, const fmi2Integer order[],
                                                   const fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    return not_provided(c, "fmi2SetRealInputDerivatives");
}
FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                                    size_t n, const fmi2Integer order[],
                                                    fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value;
    return not_provided(c, "fmi2GetRealOutputDerivatives");
}
FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                                    size_t nu, const fmi2ValueReference z[],
                                                    size_t nz, const fmi2Real du[],
                                                    fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)du; (void)dz;
    return not_provided(c, "fmi2GetDirectionalDerivative");
}

/* ------------------------------------------------------------------ FMU state */
/* a pointer the call needs is there (pythonfmu would dereference it) */
static int given(Shim *s, const char *fn, const void *p, const char *what) {
    if (p) return 1;
    shim_error(s, "%s: no %s", fn, what);
    return 0;
}
FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Shim *s = (Shim *)c;
    if (!s || !given(s, "fmi2GetFMUstate", state, "state pointer")) return fmi2Error;
    return CALL(s, F.GetFMUstate(s->inner, state));
}
FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    Shim *s = (Shim *)c;
    if (!s || !given(s, "fmi2SetFMUstate", state, "state")) return fmi2Error;
    return CALL(s, F.SetFMUstate(s->inner, state));
}
FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Shim *s = (Shim *)c;
    if (!s) return fmi2Error;
    if (!state || !*state) return fmi2OK;  /* nothing to free */
    return CALL(s, F.FreeFMUstate(s->inner, state));
}
FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state,
                                                  size_t *size) {
    Shim *s = (Shim *)c;
    if (!s || !given(s, "fmi2SerializedFMUstateSize", state, "state") ||
        !given(s, "fmi2SerializedFMUstateSize", size, "size pointer"))
        return fmi2Error;
    return CALL(s, F.SerializedFMUstateSize(s->inner, state, size));
}
FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state,
                                             fmi2Byte bytes[], size_t size) {
    Shim *s = (Shim *)c;
    if (!s || !given(s, "fmi2SerializeFMUstate", state, "state") ||
        !given(s, "fmi2SerializeFMUstate", bytes, "byte array"))
        return fmi2Error;
    return CALL(s, F.SerializeFMUstate(s->inner, state, bytes, size));
}
FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[],
                                               size_t size, fmi2FMUstate *state) {
    Shim *s = (Shim *)c;
    if (!s || !given(s, "fmi2DeSerializeFMUstate", bytes, "byte array") ||
        !given(s, "fmi2DeSerializeFMUstate", state, "state pointer"))
        return fmi2Error;
    return CALL(s, F.DeSerializeFMUstate(s->inner, bytes, size, state));
}
