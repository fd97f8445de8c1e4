/* The shared FMI 2.0 co-simulation layer of the native (no Python) FMUs.
 *
 * fmu2.c implements every fmi2 function once: the instance, the variable table by value
 * reference (from the generated model_config.h, which cosim/builders/native.py writes from
 * the PythonFMU model description and the slave's start values), the call-sequence
 * states, the logger, and the FMU state as one flat block. A model (environment.c, ...)
 * supplies the hooks below; it sees its variables as doubles in inst->v[vr] (Integer and
 * Boolean values are stored exactly as doubles), String ones in inst->s[vr].
 *
 * Messages follow fmus/common/fmi.py (SlaveBase): "<instance>: <text>", logged with status
 * fmi2Error and category logStatusError, and only while logging is on.
 */
#ifndef FLEXPM_FMU2_H
#define FLEXPM_FMU2_H

/* Floating point: IEEE doubles with every operation rounded as written. A fused
 * multiply-add (one rounding for a*b + c) or fast-math's reassociation changes the
 * records in the last digits, which the quantised encoders and the contact then grow to
 * 0.1 mm: the shipped records hold only if no compiler contracts. So the sources say it
 * themselves, before any header, whatever flags a build passes: clang and MSVC obey the
 * standard pragmas; GCC ignores #pragma STDC FP_CONTRACT and, in its default gnu modes,
 * contracts across statements (-ffp-contract=fast) unless told by its own pragma. */
#if defined(__FAST_MATH__) || defined(__ASSOCIATIVE_MATH__) || defined(__RECIPROCAL_MATH__) \
    || (defined(__FINITE_MATH_ONLY__) && __FINITE_MATH_ONLY__) || defined(__NO_SIGNED_ZEROS__)
#error "compile the FMU's sources without -ffast-math / -Ofast / -funsafe-math-optimizations: they rely on IEEE arithmetic (NaN, -0, no reassociation)"
#endif
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#elif defined(_MSC_VER)
#pragma fp_contract(off)
#else
#pragma STDC FP_CONTRACT OFF
#endif

#include <stddef.h>
#include <math.h>
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* Symbols: the fmi2 functions are the only ones a binary exports. They are declared by
 * fmi2Functions.h, visible (FMI2_Export, and the default visibility below for a build
 * with -fvisibility=hidden); everything else is static, in one translation unit per FMU
 * (the model file includes fmu2.c), so that no internal call goes through the PLT: a host
 * that loads another FMU with RTLD_GLOBAL first cannot bind this one's calls to that one's
 * functions, whatever the compiler flags.
 *
 * FMI2_FUNCTION_PREFIX (FMI 2.0 section 2.1.1): defined, e.g. -DFMI2_FUNCTION_PREFIX=
 * HybridController_, every fmi2 function is named with that prefix, so that the sources of
 * several FMUs compile and link into one program. FMI 2.0's own header does that; some
 * copies of it (FMPy's) drop the prefix, so it is restored here. */
#if defined(__GNUC__) && !defined(_WIN32) && !defined(__CYGWIN__)
#pragma GCC visibility push(default)
#endif
#include "fmi2Functions.h"
#if defined(__GNUC__) && !defined(_WIN32) && !defined(__CYGWIN__)
#pragma GCC visibility pop
#endif
#if defined(FMI2_FUNCTION_PREFIX)
#undef fmi2FullName
#define FMU2_PASTE(a, b) a##b
#define FMU2_PASTE2(a, b) FMU2_PASTE(a, b)
#define fmi2FullName(name) FMU2_PASTE2(FMI2_FUNCTION_PREFIX, name)
#endif

/* a model's own sources (fmus/<kind>/csrc/) are included by its model file: static, and
 * not all of them used there */
#if defined(__GNUC__)
#define FMU2_UNUSED __attribute__((unused))
#else
#define FMU2_UNUSED
#endif
#define CSRC_API static FMU2_UNUSED

enum { T_REAL, T_INTEGER, T_BOOLEAN, T_STRING };
enum { C_PARAMETER, C_INPUT, C_OUTPUT };

typedef struct {
    const char *name;
    int type;
    int causality;
    double start;
    const char *start_str;     /* String variables: the start value (else NULL) */
} VarInfo;

#include "model_config.h"  /* N_VARS, VARS[], VR_<name>, MODEL_GUID, MODEL_IDENTIFIER */

typedef enum {
    PHASE_INSTANTIATED, PHASE_INITIALISATION, PHASE_STEP, PHASE_TERMINATED, PHASE_ERROR
} Phase;

typedef struct Model Model;

typedef struct Instance {
    char *name;
    fmi2CallbackFunctions cb;
    int logging_on;
    unsigned log_categories;   /* bit i: category i of LOG_CATEGORIES enabled */
    Phase phase;
    double time;
    double v[N_VARS];          /* every variable, by value reference */
    char *s[N_VARS];           /* String variables' values (NULL for the others) */
    char init_error[512];      /* message of a failed initialisation; blocks fmi2DoStep */
    int initialised;
    Model *model;
} Instance;

/* ------------------------------------------------------------------ model hooks
 * static: defined by the model file, which includes fmu2.c (one translation unit) */
static int model_new(Instance *inst);           /* at instantiate; 0 ok */
static void model_free(Instance *inst);
/* exit of initialisation mode: check the parameters and build the model; on failure write
 * the message (without the instance prefix) to err and return nonzero */
static int model_setup(Instance *inst, char *err, size_t n);
static void model_outputs(Instance *inst);  /* before outputs are read (lazy feedthrough) */
static void model_changed(Instance *inst, int causality);  /* a variable of it was set */
static fmi2Status model_step(Instance *inst, double t, double h);
static size_t model_state_size(const Instance *inst);
static void model_state_save(const Instance *inst, unsigned char *out);
/* 0 ok; else write why to err */
static int model_state_load(Instance *inst, const unsigned char *in, size_t n, char *err,
                            size_t en);

/* ------------------------------------------------------------------ services
 * (static too; not every model uses every one) */
static FMU2_UNUSED void fmu_log(Instance *inst, fmi2Status status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
/* fmu_log(inst, fmi2Error, ...) with the "<instance>: " prefix of SlaveBase */
static FMU2_UNUSED void fmu_error(Instance *inst, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* Python's repr() of a float ("1e-05", "100000.0", "nan"), for messages that match the
 * PythonFMU build's; buf of at least 32 chars */
static FMU2_UNUSED const char *py_repr(double x, char *buf);
/* Python's repr() of a str (ASCII escapes; other bytes as they are) into out[n] */
static FMU2_UNUSED void py_str_repr(const char *s, char *out, size_t n);
/* first non-finite Real variable of a causality, or -1 */
static FMU2_UNUSED int first_nonfinite(const Instance *inst, int causality);

#endif
