/* The standard-neutral interface between a native FMU's model and its FMI layer.
 *
 * A model (environment.c, controller.c, plant.c) is written once against this header; the
 * FMI 2.0 layer (fmu2.c) and the FMI 3.0 layer (fmu3.c) each implement the FMI functions
 * over the same hooks, and fmu_core.c holds what both layers share (the variable table's
 * start values, the FMU state as one flat block, the messages' number formatting). The
 * variable table by value reference comes from the generated model_config.h, which
 * cosim/builders/native.py writes from the PythonFMU model description and the slave's
 * start values. A model sees its variables as doubles in inst->v[vr] (Integer and Boolean
 * values are stored exactly as doubles), String ones in inst->s[vr].
 *
 * Messages follow fmus/common/fmi_slave.py (SlaveBase): "<instance>: <text>", logged with status
 * Error and category logStatusError, and only while logging is on.
 */
#ifndef FLEXPM_FMU_MODEL_H
#define FLEXPM_FMU_MODEL_H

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

/* Symbols: the fmi2 (fmi3) functions are the only ones a binary exports. They are
 * declared by fmi2Functions.h (fmi3Functions.h), visible (FMI2_Export / FMI3_Export, and
 * the default visibility fmu2.h and fmu3.c push for a build with -fvisibility=hidden);
 * everything else is static, in one translation unit per FMU: the model file includes
 * fmu_core.c and its standard's layer (FMU_LAYER, "fmu2.c" or "fmu3.c", defined by the
 * generated model_config.h), so that no internal call goes through the PLT: a host that
 * loads another FMU with RTLD_GLOBAL first cannot bind this one's calls to that one's
 * functions, whatever the compiler flags. The hooks and services below are declared
 * static here; their definitions (without the keyword) take that linkage. */

/* a model's own sources (fmus/<kind>/csrc/) are included by its model file: static, and
 * not all of them used there; so are the services below */
#if defined(__GNUC__)
#define FMU_UNUSED __attribute__((unused))
#else
#define FMU_UNUSED
#endif
#define CSRC_API static FMU_UNUSED
/* around the standard's header (fmu2.h, fmu3.c): its functions keep the default visibility
 * under -fvisibility=hidden, so the fmiN functions are exported */
#if defined(__GNUC__) && !defined(_WIN32) && !defined(__CYGWIN__)
#define FMU_EXPORTED_BEGIN _Pragma("GCC visibility push(default)")
#define FMU_EXPORTED_END _Pragma("GCC visibility pop")
#else
#define FMU_EXPORTED_BEGIN
#define FMU_EXPORTED_END
#endif

#include <stddef.h>
#include <math.h>
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* the statuses a model returns and logs with: FMI 2.0's and FMI 3.0's, which have the same
 * numbers (OK 0, Warning 1, Discard 2, Error 3, Fatal 4), so each layer passes them on */
typedef enum { FMU_OK = 0, FMU_WARNING = 1, FMU_DISCARD = 2, FMU_ERROR = 3, FMU_FATAL = 4 }
    FmuStatus;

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
    void *log_env;             /* the importer's environment, passed back to its logger */
    void (*log_fn)(void);      /* the importer's logger, as the standard's layer types it */
    int logging_on;
    unsigned log_categories;   /* bit i: category i of LOG_CATEGORIES enabled */
    Phase phase;
    double time;
    double v[N_VARS];          /* every variable, by value reference */
    char *s[N_VARS];           /* String variables' values (NULL for the others) */
    char init_error[512];      /* message of a failed initialisation; blocks a step */
    int initialised;
    Model *model;
} Instance;

/* ------------------------------------------------------------------ model hooks
 * static: defined by the model file (one translation unit) */
static int model_new(Instance *inst);           /* at instantiate; 0 ok */
static void model_free(Instance *inst);
/* exit of initialisation mode: check the parameters and build the model; on failure write
 * the message (without the instance prefix) to err and return nonzero */
static int model_setup(Instance *inst, char *err, size_t n);
static void model_outputs(Instance *inst);      /* before outputs are read (lazy feedthrough) */
static void model_changed(Instance *inst, int causality);  /* a variable of this causality was set */
static FmuStatus model_step(Instance *inst, double t, double h);
static size_t model_state_size(const Instance *inst);
static void model_state_save(const Instance *inst, unsigned char *out);
/* 0 ok; else write why to err */
static int model_state_load(Instance *inst, const unsigned char *in, size_t n, char *err, size_t en);

/* ------------------------------------------------------------------ services */
static FMU_UNUSED void fmu_log(Instance *inst, FmuStatus status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
/* fmu_log(inst, FMU_ERROR, ...) with the "<instance>: " prefix of SlaveBase */
static FMU_UNUSED void fmu_error(Instance *inst, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* Python's repr() of a float ("1e-05", "100000.0", "nan"), for messages that match the
 * PythonFMU build's; buf of at least 32 chars */
static FMU_UNUSED const char *py_repr(double x, char *buf);
/* Python's repr() of a str (ASCII escapes; other bytes as they are) into out[n] */
static FMU_UNUSED void py_str_repr(const char *s, char *out, size_t n);
/* first non-finite Real variable of a causality, or -1 */
static FMU_UNUSED int first_nonfinite(const Instance *inst, int causality);


/* ------------------------------------------------------------------ the layer's part */
/* hand a formatted message to the importer's logger (inst->log_fn, the standard's type) */
static FMU_UNUSED void fmu_emit(Instance *inst, FmuStatus status, const char *category, const char *msg);
/* the phases as messages name them ("the instantiated state (before ...)", ...) */
static const char *const FMU_PHASE_NAMES[PHASE_ERROR + 1];

/* ------------------------------------------------------------------ fmu_core.c */
#define FMU_IN(p) (1u << (p))
#define FMU_ANY_BUT_INSTANTIATED (FMU_IN(PHASE_INITIALISATION) | FMU_IN(PHASE_STEP) | \
                                  FMU_IN(PHASE_TERMINATED) | FMU_IN(PHASE_ERROR))
#define FMU_SETTABLE (FMU_IN(PHASE_INSTANTIATED) | FMU_IN(PHASE_INITIALISATION) | \
                      FMU_IN(PHASE_STEP))
/* 1 if the instance's phase is one of `phases`; else 0, with the message that `fn` is not
 * allowed there (0 for no instance) */
static FMU_UNUSED int fmu_allowed(Instance *inst, const char *fn, unsigned phases);
static FMU_UNUSED FmuStatus fmu_set_debug_logging(Instance *inst, const char *fn, int on, size_t n,
                                const char *const categories[]);
/* a new instance with its name and logger; NULL without memory. fmu_instance_start then
 * sets the start values and builds the model (nonzero: out of memory, logged, freed) */
static FMU_UNUSED Instance *fmu_instance_new(const char *name, void *log_env, void (*log_fn)(void),
                           int logging_on);
static FMU_UNUSED int fmu_instance_start(Instance *inst, const char *fn);
static FMU_UNUSED void fmu_instance_free(Instance *inst);
static FMU_UNUSED FmuStatus fmu_reset(Instance *inst, const char *fn);  /* back to the start values */
/* vr[0..n) are variables of `type` (named type_names[type] in the message; extra_real_vr,
 * if >= 0, a Real value reference past the table that is accepted too); any_output is
 * set when one is an output */
static FMU_UNUSED int fmu_check_refs(Instance *inst, const char *fn, const unsigned int *vr, size_t n, int type,
                   const char *const type_names[], long extra_real_vr, int *any_output);
/* no reference of vr[] repeated, none an output, nor a parameter in step mode (exit_fn
 * fixed them); vr[] checked by fmu_check_refs first */
static FMU_UNUSED int fmu_check_settable(Instance *inst, const char *fn, const unsigned int *vr, size_t n,
                       const char *exit_fn);
/* the String parameters vr[0..n) (checked) set to copies of values[]; nothing changes
 * without memory */
static FMU_UNUSED FmuStatus fmu_set_strings(Instance *inst, const char *fn, const unsigned int *vr,
                                            size_t n, const char *const values[]);
static FMU_UNUSED void fmu_changed(Instance *inst, const unsigned int *vr, size_t n);  /* model_changed */
/* the start values of every variable, time 0, the instantiated phase; 0 ok, 1 no memory */
static FMU_UNUSED int fmu_set_starts(Instance *inst);
static FMU_UNUSED void fmu_free_strings(Instance *inst);
static FMU_UNUSED char *fmu_dup_string(const char *x);
/* fmus/common/fmi_slave.py's snapped_step: h to the nearest picosecond */
static FMU_UNUSED double fmu_snapped_step(double h);
/* the FMU state as one flat block: its size, written by fmu_state_save */
static FMU_UNUSED size_t fmu_state_bytes(const Instance *inst);
static FMU_UNUSED void fmu_state_save(const Instance *inst, unsigned char *out);
/* 0 when `in` is a whole state block of this model (header, checksum, sizes); else the
 * reason in err */
static FMU_UNUSED int fmu_state_check(const unsigned char *in, size_t n, char *err, size_t en);
/* restore the instance from a block (checked first); 0 ok, else the reason in err and
 * the instance unchanged */
static FMU_UNUSED int fmu_state_load(Instance *inst, const unsigned char *in, size_t n, char *err, size_t en);

/* the bodies of the layers' calls, once the layer has checked the call's state; `fn` is
 * the standard's name of the call (messages name it) */
static FMU_UNUSED FmuStatus fmu_exit_initialisation(Instance *inst);  /* parameters, setup, initial outputs */
/* the step's checks (not after a failed initialisation; h finite > 0, t + h finite; inputs
 * finite),
 * then the model's step (which refuses a step too long for it); time advances on FMU_OK */
static FMU_UNUSED FmuStatus fmu_step(Instance *inst, const char *fn, double t, double h);
/* the FMU state behind an opaque handle (*slot: NULL for a new one) */
static FMU_UNUSED FmuStatus fmu_get_state(Instance *inst, const char *fn, void **slot);
static FMU_UNUSED FmuStatus fmu_set_state(Instance *inst, const char *fn, void *handle);
static FMU_UNUSED void fmu_free_state(void **slot);
static FMU_UNUSED FmuStatus fmu_serialized_size(Instance *inst, const char *fn, void *handle, size_t *size);
static FMU_UNUSED FmuStatus fmu_serialize(Instance *inst, const char *fn, void *handle, unsigned char *out,
                        size_t size);
/* the bytes checked whole (fmu_state_check) before they become a state */
static FMU_UNUSED FmuStatus fmu_deserialize(Instance *inst, const char *fn, const unsigned char *in,
                          size_t size, void **slot);

#endif
