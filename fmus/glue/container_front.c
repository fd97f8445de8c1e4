/* The FMI 2.0 front of the one FMU of `cosim export NAME --fmu`: checks every call's value
 * references in front of fmu-manipulation-toolbox's container runtime, which checks none
 * (fmi2GetReal with an unknown reference, fmi2GetBoolean on a Real: the runtime indexes
 * its tables with them and the host segfaults).
 *
 * The runtime sits beside this binary as <this file's name>_container<suffix>
 * (cosim/exporters/container.py renames it) and is loaded at the first instantiation
 * (RTLD_LOCAL: its fmi2 names bind to no other FMU's). The variables come from
 * resources/cosim-refs.txt beside it, one line per variable, sorted by value reference:
 * "<value reference> <type R|I|B|S> <causality p|i|o|l|c|x>" (x: independent, time).
 * A get takes any variable of its type; a set only a parameter or an input, each once.
 * A refused call is fmi2Error with a message to the importer's logger; everything else is
 * the runtime's, unchanged (the records are the container's). One binary serves every
 * container: nothing in it depends on the scenario.
 */
#if defined(_WIN32)
#define WIN32_LEAN_AND_MEAN
#include <windows.h>
#else
#ifndef _GNU_SOURCE
#define _GNU_SOURCE  /* dladdr */
#endif
#include <dlfcn.h>
#endif
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#if defined(_WIN32)
#define SUFFIX ".dll"
#define SEP '\\'
#elif defined(__APPLE__)
#define SUFFIX ".dylib"
#define SEP '/'
#else
#define SUFFIX ".so"
#define SEP '/'
#endif

typedef struct {
    fmi2ValueReference vr;
    char type, causality;
} Ref;

typedef struct {
    fmi2Component inner;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    char *name;
    int logging_on;
    Ref *refs;
    size_t n_refs;
} Front;

/* the runtime's functions, looked up once */
static struct {
    int loaded;
#define FN(name) fmi2##name##TYPE *name;
    FN(GetTypesPlatform) FN(GetVersion) FN(SetDebugLogging) FN(Instantiate) FN(FreeInstance)
    FN(SetupExperiment) FN(EnterInitializationMode) FN(ExitInitializationMode) FN(Terminate)
    FN(Reset) FN(GetReal) FN(GetInteger) FN(GetBoolean) FN(GetString) FN(SetReal)
    FN(SetInteger) FN(SetBoolean) FN(SetString) FN(GetFMUstate) FN(SetFMUstate)
    FN(FreeFMUstate) FN(SerializedFMUstateSize) FN(SerializeFMUstate) FN(DeSerializeFMUstate)
    FN(GetDirectionalDerivative) FN(SetRealInputDerivatives) FN(GetRealOutputDerivatives)
    FN(DoStep) FN(CancelStep) FN(GetStatus) FN(GetRealStatus) FN(GetIntegerStatus)
    FN(GetBooleanStatus) FN(GetStringStatus)
#undef FN
} R;

static void say(fmi2CallbackLogger logger, fmi2ComponentEnvironment env, const char *name,
                const char *fmt, ...) {
    char msg[2048];
    va_list ap;
    if (!logger) return;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    /* the message as an argument, never as the format: it may contain '%' */
    logger(env, name ? name : "", fmi2Error, "Error", "%s", msg);
}
#define FRONT_ERROR(f, ...) say((f)->logger, (f)->env, (f)->name, __VA_ARGS__)

/* ------------------------------------------------------------------ this binary's folder */
#if defined(_WIN32)
typedef HMODULE Lib;
static int own_path(char *out, size_t n) {
    HMODULE self = NULL;
    wchar_t w[4096];
    DWORD len;
    if (!GetModuleHandleExW(GET_MODULE_HANDLE_EX_FLAG_FROM_ADDRESS |
                            GET_MODULE_HANDLE_EX_FLAG_UNCHANGED_REFCOUNT,
                            (LPCWSTR)(void *)&own_path, &self))
        return 0;
    len = GetModuleFileNameW(self, w, (DWORD)(sizeof w / sizeof w[0]));
    if (len == 0 || len >= sizeof w / sizeof w[0]) return 0;
    return WideCharToMultiByte(CP_UTF8, 0, w, -1, out, (int)n, NULL, NULL) > 0;
}
static Lib open_lib(const char *path) {
    wchar_t w[4096];
    if (!MultiByteToWideChar(CP_UTF8, 0, path, -1, w, (int)(sizeof w / sizeof w[0])))
        return NULL;
    return LoadLibraryExW(w, NULL, LOAD_WITH_ALTERED_SEARCH_PATH);
}
static void *lib_sym(Lib lib, const char *name) { return (void *)GetProcAddress(lib, name); }
static const char *lib_error(void) { return "LoadLibrary failed"; }
static FILE *open_file(const char *path) {
    wchar_t w[4096];
    if (!MultiByteToWideChar(CP_UTF8, 0, path, -1, w, (int)(sizeof w / sizeof w[0])))
        return NULL;
    return _wfopen(w, L"r");
}
#else
typedef void *Lib;
static int own_path(char *out, size_t n) {
    Dl_info info;
    if (!dladdr((void *)&own_path, &info) || !info.dli_fname) return 0;
    snprintf(out, n, "%s", info.dli_fname);
    return 1;
}
static Lib open_lib(const char *path) { return dlopen(path, RTLD_LAZY | RTLD_LOCAL); }
static void *lib_sym(Lib lib, const char *name) { return dlsym(lib, name); }
static const char *lib_error(void) { return dlerror(); }
static FILE *open_file(const char *path) { return fopen(path, "r"); }
#endif

/* this binary's folder (binaries/<platform>) and its file name without the suffix */
static int own_parts(char *dir, size_t dn, char *stem, size_t sn) {
    char path[4096];
    const char *slash, *dot;
    if (!own_path(path, sizeof path)) return 0;
    slash = strrchr(path, SEP);
#if defined(_WIN32)
    if (!slash) slash = strrchr(path, '/');
#endif
    if (!slash) return 0;
    snprintf(dir, dn, "%.*s", (int)(slash - path), path);
    dot = strrchr(slash + 1, '.');
    snprintf(stem, sn, "%.*s", dot ? (int)(dot - slash - 1) : (int)strlen(slash + 1), slash + 1);
    return 1;
}

static int load_runtime(Front *f) {
    char dir[4096], stem[512], path[4700];
    Lib lib;
    if (R.loaded) return 1;
    if (!own_parts(dir, sizeof dir, stem, sizeof stem)) {
        FRONT_ERROR(f, "fmi2Instantiate: cannot find the folder of the container's binary");
        return 0;
    }
    snprintf(path, sizeof path, "%s%c%s_container%s", dir, SEP, stem, SUFFIX);
    lib = open_lib(path);
    if (!lib) {
        FRONT_ERROR(f, "fmi2Instantiate: cannot load the container runtime %s: %s", path,
                    lib_error());
        return 0;
    }
#define LOAD(name)                                                                      \
    do {                                                                                \
        *(void **)(&R.name) = lib_sym(lib, "fmi2" #name);                               \
        if (!R.name) {                                                                  \
            FRONT_ERROR(f, "fmi2Instantiate: the container runtime %s has no fmi2" #name, \
                        path);                                                          \
            return 0;                                                                   \
        }                                                                               \
    } while (0)
    LOAD(GetTypesPlatform); LOAD(GetVersion); LOAD(SetDebugLogging); LOAD(Instantiate);
    LOAD(FreeInstance); LOAD(SetupExperiment); LOAD(EnterInitializationMode);
    LOAD(ExitInitializationMode); LOAD(Terminate); LOAD(Reset); LOAD(GetReal);
    LOAD(GetInteger); LOAD(GetBoolean); LOAD(GetString); LOAD(SetReal); LOAD(SetInteger);
    LOAD(SetBoolean); LOAD(SetString); LOAD(GetFMUstate); LOAD(SetFMUstate);
    LOAD(FreeFMUstate); LOAD(SerializedFMUstateSize); LOAD(SerializeFMUstate);
    LOAD(DeSerializeFMUstate); LOAD(GetDirectionalDerivative); LOAD(SetRealInputDerivatives);
    LOAD(GetRealOutputDerivatives); LOAD(DoStep); LOAD(CancelStep); LOAD(GetStatus);
    LOAD(GetRealStatus); LOAD(GetIntegerStatus); LOAD(GetBooleanStatus);
    LOAD(GetStringStatus);
#undef LOAD
    R.loaded = 1;  /* stays loaded for the process, as the runtime expects */
    return 1;
}

/* resources/cosim-refs.txt beside the binary into f->refs (sorted, checked) */
static int load_refs(Front *f) {
    char dir[4096], stem[512], path[4700], line[128];
    FILE *in;
    size_t cap = 64, n = 0;
    Ref *refs;
    if (!own_parts(dir, sizeof dir, stem, sizeof stem)) {
        FRONT_ERROR(f, "fmi2Instantiate: cannot find the folder of the container's binary");
        return 0;
    }
    snprintf(path, sizeof path, "%s%c..%c..%cresources%ccosim-refs.txt", dir, SEP, SEP, SEP,
             SEP);
    in = open_file(path);
    if (!in) {
        FRONT_ERROR(f, "fmi2Instantiate: cannot read the container's variable table %s", path);
        return 0;
    }
    refs = (Ref *)malloc(cap * sizeof *refs);
    while (refs && fgets(line, sizeof line, in)) {
        unsigned long vr;
        char type, causality;
        if (sscanf(line, "%lu %c %c", &vr, &type, &causality) != 3 || vr > 0xffffffffUL ||
            !strchr("RIBS", type) || (n > 0 && vr <= refs[n - 1].vr)) {
            FRONT_ERROR(f, "fmi2Instantiate: %s: line %zu is not \"<value reference> "
                        "<type> <causality>\" in increasing order", path, n + 1);
            free(refs);
            fclose(in);
            return 0;
        }
        if (n == cap) {
            Ref *more = (Ref *)realloc(refs, 2 * cap * sizeof *refs);
            if (!more) { free(refs); refs = NULL; break; }
            refs = more;
            cap *= 2;
        }
        refs[n].vr = (fmi2ValueReference)vr;
        refs[n].type = type;
        refs[n].causality = causality;
        n++;
    }
    fclose(in);
    if (!refs) {
        FRONT_ERROR(f, "fmi2Instantiate: out of memory");
        return 0;
    }
    f->refs = refs;
    f->n_refs = n;
    return 1;
}

static const Ref *find_ref(const Front *f, fmi2ValueReference vr) {
    size_t lo = 0, hi = f->n_refs;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (f->refs[mid].vr == vr) return &f->refs[mid];
        if (f->refs[mid].vr < vr) lo = mid + 1;
        else hi = mid;
    }
    return NULL;
}

/* vr[0..n) are variables of `type` and the arrays are there; a set names each once and
 * only parameters and inputs */
static int check_refs(Front *f, const char *fn, const fmi2ValueReference vr[], size_t n,
                      const void *values, char type, int set) {
    static const char *const names[] = {"Real", "Integer", "Boolean", "String"};
    const char *tn = names[strchr("RIBS", type) - "RIBS"];
    size_t i, j;
    if (n > 0 && !vr) {
        FRONT_ERROR(f, "%s: no value references given for %zu values", fn, n);
        return 0;
    }
    if (n > 0 && !values) {
        FRONT_ERROR(f, "%s: no value array", fn);
        return 0;
    }
    for (i = 0; i < n; i++) {
        const Ref *r = find_ref(f, vr[i]);
        if (!r || r->type != type) {
            FRONT_ERROR(f, "%s: value reference %u is not a%s %s variable of the container",
                        fn, vr[i], type == 'I' ? "n" : "", tn);
            return 0;
        }
        if (!set) continue;
        if (r->causality != 'p' && r->causality != 'i') {
            FRONT_ERROR(f, "%s: value reference %u is not a parameter or an input; it "
                        "cannot be set", fn, vr[i]);
            return 0;
        }
        for (j = 0; j < i; j++)  /* sets are short: no table needed */
            if (vr[j] == vr[i]) {
                FRONT_ERROR(f, "%s: value reference %u is given more than once", fn, vr[i]);
                return 0;
            }
    }
    return 1;
}

/* ------------------------------------------------------------------ the calls */
FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

static void free_front(Front *f) {
    if (!f) return;
    free(f->refs);
    free(f->name);
    free(f);
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                          fmi2String resources,
                                          const fmi2CallbackFunctions *cb,
                                          fmi2Boolean visible, fmi2Boolean loggingOn) {
    Front *f;
    if (!cb || !cb->logger) return NULL;  /* FMI 2.0: the logger is mandatory */
    f = (Front *)calloc(1, sizeof *f);
    if (!f) return NULL;
    f->logger = cb->logger;
    f->env = cb->componentEnvironment;
    f->logging_on = loggingOn ? 1 : 0;
    f->name = (char *)malloc(strlen(name ? name : "") + 1);
    if (!f->name) { free(f); return NULL; }
    strcpy(f->name, name ? name : "");
    if (!resources || strncmp(resources, "file:", 5) != 0) {
        FRONT_ERROR(f, "fmi2Instantiate: the resource location '%s' is not a file URI of "
                    "the container's resources folder", resources ? resources : "(null)");
        free_front(f);
        return NULL;
    }
    if (!load_refs(f) || !load_runtime(f)) { free_front(f); return NULL; }
    f->inner = R.Instantiate(name, type, guid, resources, cb, visible, loggingOn);
    if (!f->inner) { free_front(f); return NULL; }
    return f;
}

FMI2_Export void fmi2FreeInstance(fmi2Component c) {
    Front *f = (Front *)c;
    if (!f) return;
    if (f->inner) R.FreeInstance(f->inner);
    free_front(f);
}

#define INNER(c) (((Front *)(c))->inner)
#define NEED(c) do { if (!(c)) return fmi2Error; } while (0)

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                           const fmi2String categories[]) {
    NEED(c);
    if (n > 0 && !categories) {
        FRONT_ERROR((Front *)c, "fmi2SetDebugLogging: no categories given for %zu", n);
        return fmi2Error;
    }
    return R.SetDebugLogging(INNER(c), on, n, categories);
}
FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol,
                                           fmi2Real t0, fmi2Boolean sd, fmi2Real t1) {
    NEED(c);
    return R.SetupExperiment(INNER(c), td, tol, t0, sd, t1);
}
FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    NEED(c);
    return R.EnterInitializationMode(INNER(c));
}
FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    NEED(c);
    return R.ExitInitializationMode(INNER(c));
}
FMI2_Export fmi2Status fmi2Terminate(fmi2Component c) {
    NEED(c);
    return R.Terminate(INNER(c));
}
FMI2_Export fmi2Status fmi2Reset(fmi2Component c) {
    NEED(c);
    return R.Reset(INNER(c));
}

#define GETTER(Type, CType, T)                                                           \
    FMI2_Export fmi2Status fmi2Get##Type(fmi2Component c, const fmi2ValueReference vr[], \
                                         size_t n, CType value[]) {                      \
        NEED(c);                                                                         \
        if (!check_refs((Front *)c, "fmi2Get" #Type, vr, n, value, T, 0))                \
            return fmi2Error;                                                            \
        return R.Get##Type(INNER(c), vr, n, value);                                      \
    }
#define SETTER(Type, CType, T)                                                           \
    FMI2_Export fmi2Status fmi2Set##Type(fmi2Component c, const fmi2ValueReference vr[], \
                                         size_t n, const CType value[]) {                \
        NEED(c);                                                                         \
        if (!check_refs((Front *)c, "fmi2Set" #Type, vr, n, value, T, 1))                \
            return fmi2Error;                                                            \
        return R.Set##Type(INNER(c), vr, n, value);                                      \
    }
GETTER(Real, fmi2Real, 'R')
GETTER(Integer, fmi2Integer, 'I')
GETTER(Boolean, fmi2Boolean, 'B')
GETTER(String, fmi2String, 'S')
SETTER(Real, fmi2Real, 'R')
SETTER(Integer, fmi2Integer, 'I')
SETTER(Boolean, fmi2Boolean, 'B')
SETTER(String, fmi2String, 'S')

/* a pointer the call needs is there (the runtime would dereference it) */
static int given(fmi2Component c, const char *fn, const void *p, const char *what) {
    if (p) return 1;
    FRONT_ERROR((Front *)c, "%s: no %s", fn, what);
    return 0;
}
FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    NEED(c);
    if (!given(c, "fmi2GetFMUstate", s, "state pointer")) return fmi2Error;
    return R.GetFMUstate(INNER(c), s);
}
FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    NEED(c);
    if (!given(c, "fmi2SetFMUstate", s, "state")) return fmi2Error;
    return R.SetFMUstate(INNER(c), s);
}
FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    NEED(c);
    if (!s || !*s) return fmi2OK;  /* nothing to free */
    return R.FreeFMUstate(INNER(c), s);
}
FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s,
                                                  size_t *size) {
    NEED(c);
    if (!given(c, "fmi2SerializedFMUstateSize", s, "state") ||
        !given(c, "fmi2SerializedFMUstateSize", size, "size pointer"))
        return fmi2Error;
    return R.SerializedFMUstateSize(INNER(c), s, size);
}
FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[],
                                             size_t size) {
    NEED(c);
    if (!given(c, "fmi2SerializeFMUstate", s, "state") ||
        !given(c, "fmi2SerializeFMUstate", b, "byte array"))
        return fmi2Error;
    return R.SerializeFMUstate(INNER(c), s, b, size);
}
FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[],
                                               size_t size, fmi2FMUstate *s) {
    NEED(c);
    if (!given(c, "fmi2DeSerializeFMUstate", b, "byte array") ||
        !given(c, "fmi2DeSerializeFMUstate", s, "state pointer"))
        return fmi2Error;
    return R.DeSerializeFMUstate(INNER(c), b, size, s);
}
FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component c,
                                                    const fmi2ValueReference u[], size_t nu,
                                                    const fmi2ValueReference z[], size_t nz,
                                                    const fmi2Real du[], fmi2Real dz[]) {
    NEED(c);
    (void)u; (void)nu; (void)z; (void)nz; (void)du; (void)dz;
    FRONT_ERROR((Front *)c, "fmi2GetDirectionalDerivative: not provided "
                "(providesDirectionalDerivative is false)");
    return fmi2Error;
}
FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component c,
                                                   const fmi2ValueReference vr[], size_t n,
                                                   const fmi2Integer order[],
                                                   const fmi2Real value[]) {
    NEED(c);
    (void)vr; (void)n; (void)order; (void)value;
    FRONT_ERROR((Front *)c, "fmi2SetRealInputDerivatives: not provided "
                "(canInterpolateInputs is false)");
    return fmi2Error;
}
FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c,
                                                    const fmi2ValueReference vr[], size_t n,
                                                    const fmi2Integer order[],
                                                    fmi2Real value[]) {
    NEED(c);
    (void)vr; (void)n; (void)order; (void)value;
    FRONT_ERROR((Front *)c, "fmi2GetRealOutputDerivatives: not provided "
                "(maxOutputDerivativeOrder is 0)");
    return fmi2Error;
}
FMI2_Export fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h,
                                  fmi2Boolean noSetPrior) {
    NEED(c);
    return R.DoStep(INNER(c), t, h, noSetPrior);
}
FMI2_Export fmi2Status fmi2CancelStep(fmi2Component c) {
    NEED(c);
    return R.CancelStep(INNER(c));
}
/* the status getters: only with somewhere to write the answer */
#define STATUS(Kind, CType)                                                              \
    FMI2_Export fmi2Status fmi2Get##Kind(fmi2Component c, const fmi2StatusKind k,        \
                                         CType *v) {                                     \
        NEED(c);                                                                         \
        if (!v) {                                                                        \
            FRONT_ERROR((Front *)c, "fmi2Get" #Kind ": no value pointer");               \
            return fmi2Error;                                                            \
        }                                                                                \
        return R.Get##Kind(INNER(c), k, v);                                              \
    }
STATUS(Status, fmi2Status)
STATUS(RealStatus, fmi2Real)
STATUS(IntegerStatus, fmi2Integer)
STATUS(BooleanStatus, fmi2Boolean)
STATUS(StringStatus, fmi2String)
