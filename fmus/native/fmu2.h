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

#include <stddef.h>
#include <math.h>
#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#include "fmi2Functions.h"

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

/* ------------------------------------------------------------------ model hooks */
int model_new(Instance *inst);           /* at instantiate; 0 ok */
void model_free(Instance *inst);
/* exit of initialisation mode: check the parameters and build the model; on failure write
 * the message (without the instance prefix) to err and return nonzero */
int model_setup(Instance *inst, char *err, size_t n);
void model_outputs(Instance *inst);      /* before outputs are read (lazy feedthrough) */
void model_changed(Instance *inst, int causality);  /* a variable of this causality was set */
fmi2Status model_step(Instance *inst, double t, double h);
size_t model_state_size(const Instance *inst);
void model_state_save(const Instance *inst, unsigned char *out);
/* 0 ok; else write why to err */
int model_state_load(Instance *inst, const unsigned char *in, size_t n, char *err, size_t en);

/* ------------------------------------------------------------------ services */
void fmu_log(Instance *inst, fmi2Status status, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
/* fmu_log(inst, fmi2Error, ...) with the "<instance>: " prefix of SlaveBase */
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

#endif
