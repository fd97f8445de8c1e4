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
 * Messages follow fmus/common/fmi.py (SlaveBase): "<instance>: <text>", logged with status
 * Error and category logStatusError, and only while logging is on.
 */
#ifndef FLEXPM_FMU_MODEL_H
#define FLEXPM_FMU_MODEL_H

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

/* ------------------------------------------------------------------ model hooks */
int model_new(Instance *inst);           /* at instantiate; 0 ok */
void model_free(Instance *inst);
/* exit of initialisation mode: check the parameters and build the model; on failure write
 * the message (without the instance prefix) to err and return nonzero */
int model_setup(Instance *inst, char *err, size_t n);
void model_outputs(Instance *inst);      /* before outputs are read (lazy feedthrough) */
void model_changed(Instance *inst, int causality);  /* a variable of this causality was set */
FmuStatus model_step(Instance *inst, double t, double h);
size_t model_state_size(const Instance *inst);
void model_state_save(const Instance *inst, unsigned char *out);
/* 0 ok; else write why to err */
int model_state_load(Instance *inst, const unsigned char *in, size_t n, char *err, size_t en);

/* ------------------------------------------------------------------ services */
void fmu_log(Instance *inst, FmuStatus status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
/* fmu_log(inst, FMU_ERROR, ...) with the "<instance>: " prefix of SlaveBase */
void fmu_error(Instance *inst, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* Python's repr() of a float ("1e-05", "100000.0", "nan"), for messages that match the
 * PythonFMU build's; buf of at least 32 chars */
const char *py_repr(double x, char *buf);
/* Python's repr() of a str (ASCII escapes; other bytes as they are) into out[n] */
void py_str_repr(const char *s, char *out, size_t n);
/* first non-finite Real variable of a causality, or -1 */
int first_nonfinite(const Instance *inst, int causality);


/* ------------------------------------------------------------------ the layer's part */
/* hand a formatted message to the importer's logger (inst->log_fn, the standard's type) */
void fmu_emit(Instance *inst, FmuStatus status, const char *category, const char *msg);
/* the phases as messages name them ("the instantiated state (before ...)", ...) */
extern const char *const FMU_PHASE_NAMES[];

/* ------------------------------------------------------------------ fmu_core.c */
#define FMU_IN(p) (1u << (p))
#define FMU_ANY_BUT_INSTANTIATED (FMU_IN(PHASE_INITIALISATION) | FMU_IN(PHASE_STEP) | \
                                  FMU_IN(PHASE_TERMINATED) | FMU_IN(PHASE_ERROR))
#define FMU_SETTABLE (FMU_IN(PHASE_INSTANTIATED) | FMU_IN(PHASE_INITIALISATION) | \
                      FMU_IN(PHASE_STEP))
/* 1 if the instance's phase is one of `phases`; else 0, with the message that `fn` is not
 * allowed there (0 for no instance) */
int fmu_allowed(Instance *inst, const char *fn, unsigned phases);
FmuStatus fmu_set_debug_logging(Instance *inst, const char *fn, int on, size_t n,
                                const char *const categories[]);
/* a new instance with its name and logger; NULL without memory. fmu_instance_start then
 * sets the start values and builds the model (nonzero: out of memory, logged, freed) */
Instance *fmu_instance_new(const char *name, void *log_env, void (*log_fn)(void),
                           int logging_on);
int fmu_instance_start(Instance *inst, const char *fn);
void fmu_instance_free(Instance *inst);
FmuStatus fmu_reset(Instance *inst, const char *fn);  /* back to the start values */
/* vr[0..n) are variables of `type` (named type_names[type] in the message; extra_real_vr,
 * if >= 0, a Real value reference past the table that is accepted too); any_output is
 * set when one is an output */
int fmu_check_refs(Instance *inst, const char *fn, const unsigned int *vr, size_t n, int type,
                   const char *const type_names[], long extra_real_vr, int *any_output);
/* none of vr[] is an output, nor a parameter in step mode (exit_fn fixed them) */
int fmu_check_settable(Instance *inst, const char *fn, const unsigned int *vr, size_t n,
                       const char *exit_fn);
void fmu_changed(Instance *inst, const unsigned int *vr, size_t n);  /* model_changed */
/* the start values of every variable, time 0, the instantiated phase; 0 ok, 1 no memory */
int fmu_set_starts(Instance *inst);
void fmu_free_strings(Instance *inst);
char *fmu_dup_string(const char *x);
/* fmus/common/fmi.py's snapped_step: h to the nearest picosecond */
double fmu_snapped_step(double h);
/* the FMU state as one flat block: its size, written by fmu_state_save */
size_t fmu_state_bytes(const Instance *inst);
void fmu_state_save(const Instance *inst, unsigned char *out);
/* 0 when `in` is a whole state block of this model (header, checksum, sizes); else the
 * reason in err */
int fmu_state_check(const unsigned char *in, size_t n, char *err, size_t en);
/* restore the instance from a block (checked first); 0 ok, else the reason in err and
 * the instance unchanged */
int fmu_state_load(Instance *inst, const unsigned char *in, size_t n, char *err, size_t en);

/* the bodies of the layers' calls, once the layer has checked the call's state; `fn` is
 * the standard's name of the call (messages name it) */
FmuStatus fmu_exit_initialisation(Instance *inst);  /* parameters, setup, initial outputs */
/* the step's checks (not after a failed initialisation; h finite > 0, t + h finite; inputs
 * finite),
 * then the model's step (which refuses a step too long for it); time advances on FMU_OK */
FmuStatus fmu_step(Instance *inst, const char *fn, double t, double h);
/* the FMU state behind an opaque handle (*slot: NULL for a new one) */
FmuStatus fmu_get_state(Instance *inst, const char *fn, void **slot);
FmuStatus fmu_set_state(Instance *inst, const char *fn, void *handle);
void fmu_free_state(void **slot);
FmuStatus fmu_serialized_size(Instance *inst, const char *fn, void *handle, size_t *size);
FmuStatus fmu_serialize(Instance *inst, const char *fn, void *handle, unsigned char *out,
                        size_t size);
/* the bytes checked whole (fmu_state_check) before they become a state */
FmuStatus fmu_deserialize(Instance *inst, const char *fn, const unsigned char *in,
                          size_t size, void **slot);

#endif
