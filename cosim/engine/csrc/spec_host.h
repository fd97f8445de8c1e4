/* What the two C hosts of a master's spec share: the bare C loop (bare_loop.c, the
 * yardstick of the master's speed) and the platform host (tests/fixtures/platform_host.c,
 * which runs the native FMUs where their binaries run). Both read the spec written by
 * cosim/engine/baseline.py (write_spec), initialise the FMUs as the master does and step
 * them Gauss-Seidel or Jacobi through one buffer y of the needed outputs; they differ only
 * in what they keep of a run (the step times, or the record).
 *
 * Before including it, define HOST_NAME (the program's name, for its messages). With
 * STATIC_FMUS the FMUs are linked into the program (static_fmus.h gives static_lookup),
 * otherwise loaded at run time (dlopen, LoadLibrary). Everything here is static: one
 * translation unit per program.
 *
 * Exit status of the programs: 1 on a non-OK status (the call and the time on stderr),
 * 2 on a bad spec.
 */
#ifndef COSIM_SPEC_HOST_H
#define COSIM_SPEC_HOST_H

#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2FunctionTypes.h"  /* FMPy's copy of the FMI 2.0 headers (-I at the build) */

#if defined(STATIC_FMUS)
#include "static_fmus.h"        /* written by the caller: static_lookup(ident, name) */
typedef void *lib_t;
static lib_t lib_open(const char *path, const char *ident) {  /* the FMU's name, kept */
    char *copy = malloc(strlen(ident) + 1);
    (void)path;
    return copy ? (lib_t)strcpy(copy, ident) : NULL;
}
static void *lib_sym(lib_t lib, const char *name) { return static_lookup((const char *)lib, name); }
static const char *lib_error(void) { return "no such FMU linked in"; }
#elif defined(_WIN32)
#include <windows.h>
typedef HMODULE lib_t;
static lib_t lib_open(const char *path, const char *ident) { (void)ident; return LoadLibraryA(path); }
static void *lib_sym(lib_t lib, const char *name) { return (void *)GetProcAddress(lib, name); }
static const char *lib_error(void) {
    static char msg[64];
    snprintf(msg, sizeof msg, "LoadLibrary error %lu", (unsigned long)GetLastError());
    return msg;
}
#else
#include <dlfcn.h>
typedef void *lib_t;
static lib_t lib_open(const char *path, const char *ident) {
    (void)ident;
    return dlopen(path, RTLD_NOW | RTLD_LOCAL);
}
static void *lib_sym(lib_t lib, const char *name) { return dlsym(lib, name); }
static const char *lib_error(void) { return dlerror(); }
#endif

typedef struct {
    fmi2Component c;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    size_t n_in, n_out;
    fmi2ValueReference *in_vr, *out_vr;
    size_t *src;        /* u[i] = y[src[i]] */
    double *u;
    size_t lo;          /* its outputs: y[lo .. lo + n_out) */
    lib_t lib;
} unit_t;

/* A system read from a spec: its units, the exchange buffer y and the time grid. */
typedef struct {
    int nu, jacobi;
    long n_steps;
    size_t ny;
    double start, stop, h;
    unit_t *U;
    double *y;
} spec_t;

#define FAIL(...) do { fprintf(stderr, __VA_ARGS__); fprintf(stderr, "\n"); exit(1); } while (0)
#define CHECK(call, what, t) do { if ((call) != fmi2OK) FAIL("%s failed at t = %.17g", what, t); } while (0)

static void host_logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                        fmi2String category, fmi2String message, ...) {
    (void)env; (void)category;
    if (status >= fmi2Discard) {  /* a host has no log to keep: what went wrong only */
        va_list a;
        va_start(a, message);
        fprintf(stderr, "[%s status=%d] ", name, (int)status);
        vfprintf(stderr, message, a);
        fprintf(stderr, "\n");
        va_end(a);
    }
}

static void *need(lib_t lib, const char *name) {
    void *f = lib_sym(lib, name);
    if (!f) FAIL("missing %s", name);
    return f;
}

/* the master's _write and _read: inputs gathered from y and set; outputs got into y */
static void write_inputs(unit_t *u, const double *y, double t) {
    size_t j;
    for (j = 0; j < u->n_in; j++) u->u[j] = y[u->src[j]];
    if (u->n_in) CHECK(u->set_real(u->c, u->in_vr, u->n_in, u->u), "fmi2SetReal", t);
}

static void read_outputs(unit_t *u, double *y, double t) {
    if (u->n_out) CHECK(u->get_real(u->c, u->out_vr, u->n_out, y + u->lo), "fmi2GetReal", t);
}

static void bad_spec(int unit) {
    if (unit < 0) fprintf(stderr, HOST_NAME ": bad spec (its first line)\n");
    else fprintf(stderr, HOST_NAME ": bad spec (the lines of FMU %d)\n", unit);
    exit(2);
}

/* Read the spec at `path` and instantiate its FMUs, parameters and constant inputs set:
 * the state before fmi2EnterInitializationMode. */
static spec_t read_spec(const char *path) {
    static fmi2CallbackFunctions cb = {host_logger, calloc, free, NULL, NULL};
    spec_t s;
    FILE *f = fopen(path, "r");
    int i, j;
    unsigned long ny;
    if (!f) FAIL(HOST_NAME ": cannot read %s", path);
    if (fscanf(f, "%d %d %lf %lf %lf %ld %lu", &s.nu, &s.jacobi, &s.start, &s.stop, &s.h,
               &s.n_steps, &ny) != 7 || s.nu <= 0 || ny == 0 || s.n_steps < 0)
        bad_spec(-1);
    s.ny = (size_t)ny;
    s.U = calloc((size_t)s.nu, sizeof *s.U);
    s.y = calloc(s.ny, sizeof *s.y);
    if (!s.U || !s.y) FAIL(HOST_NAME ": out of memory");
    for (i = 0; i < s.nu; i++) {
        char lib_path[4096], ident[256], guid[256], uri[4096], name[256];
        int n_par;
        unsigned long n, lo;
        unit_t *u = &s.U[i];
        fmi2InstantiateTYPE *inst;
        if (fscanf(f, "%4095s %255s %255s %4095s %255s", lib_path, ident, guid, uri, name) != 5)
            bad_spec(i);
        if (!(u->lib = lib_open(lib_path, ident))) FAIL("%s: %s", lib_path, lib_error());
        inst = (fmi2InstantiateTYPE *)need(u->lib, "fmi2Instantiate");
        u->set_real = (fmi2SetRealTYPE *)need(u->lib, "fmi2SetReal");
        u->get_real = (fmi2GetRealTYPE *)need(u->lib, "fmi2GetReal");
        u->do_step = (fmi2DoStepTYPE *)need(u->lib, "fmi2DoStep");
        if (!(u->c = inst(name, fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2False)))
            FAIL("%s: fmi2Instantiate failed", name);
        CHECK(((fmi2SetupExperimentTYPE *)need(u->lib, "fmi2SetupExperiment"))(
                  u->c, fmi2False, 0.0, s.start, fmi2True, s.stop), "fmi2SetupExperiment", s.start);
        if (fscanf(f, "%d", &n_par) != 1 || n_par < 0) bad_spec(i);
        for (j = 0; j < n_par; j++) {  /* parameters and constant inputs: R|I|B vr value */
            char type[4];
            unsigned int vr;
            double v;
            fmi2ValueReference r;
            if (fscanf(f, "%3s %u %lf", type, &vr, &v) != 3) bad_spec(i);
            r = vr;
            if (type[0] == 'R') {
                CHECK(u->set_real(u->c, &r, 1, &v), "fmi2SetReal", s.start);
            } else {
                fmi2Integer iv = (fmi2Integer)v;  /* fmi2Boolean is an int too */
                fmi2SetIntegerTYPE *set = (fmi2SetIntegerTYPE *)need(
                    u->lib, type[0] == 'B' ? "fmi2SetBoolean" : "fmi2SetInteger");
                CHECK(set(u->c, &r, 1, &iv), "fmi2SetInteger/Boolean", s.start);
            }
        }
        if (fscanf(f, "%lu", &n) != 1) bad_spec(i);
        u->n_in = (size_t)n;
        u->in_vr = calloc(u->n_in + 1, sizeof *u->in_vr);
        u->src = calloc(u->n_in + 1, sizeof *u->src);
        u->u = calloc(u->n_in + 1, sizeof *u->u);
        if (!u->in_vr || !u->src || !u->u) FAIL(HOST_NAME ": out of memory");
        for (j = 0; j < (int)u->n_in; j++) {
            unsigned int vr;
            unsigned long src;
            if (fscanf(f, "%u %lu", &vr, &src) != 2 || src >= ny) bad_spec(i);
            u->in_vr[j] = vr;
            u->src[j] = (size_t)src;
        }
        if (fscanf(f, "%lu %lu", &n, &lo) != 2) bad_spec(i);
        u->n_out = (size_t)n;
        u->lo = (size_t)lo;
        if (u->lo + u->n_out > s.ny) bad_spec(i);
        u->out_vr = calloc(u->n_out + 1, sizeof *u->out_vr);
        if (!u->out_vr) FAIL(HOST_NAME ": out of memory");
        for (j = 0; j < (int)u->n_out; j++) {
            unsigned int vr;
            if (fscanf(f, "%u", &vr) != 1) bad_spec(i);
            u->out_vr[j] = vr;
        }
    }
    fclose(f);
    return s;
}

/* Initialisation, as Master.initialize: every FMU into initialisation, outputs read; in
 * stepping order inputs, exit, outputs; then the initial exchange. */
static void initialise(spec_t *s) {
    const double t = s->start;
    int i;
    for (i = 0; i < s->nu; i++)
        CHECK(((fmi2EnterInitializationModeTYPE *)need(s->U[i].lib, "fmi2EnterInitializationMode"))(s->U[i].c),
              "fmi2EnterInitializationMode", t);
    for (i = 0; i < s->nu; i++) read_outputs(&s->U[i], s->y, t);
    for (i = 0; i < s->nu; i++) {
        write_inputs(&s->U[i], s->y, t);
        CHECK(((fmi2ExitInitializationModeTYPE *)need(s->U[i].lib, "fmi2ExitInitializationMode"))(s->U[i].c),
              "fmi2ExitInitializationMode", t);
        read_outputs(&s->U[i], s->y, t);
    }
    for (i = 0; i < s->nu; i++) write_inputs(&s->U[i], s->y, t);
}

/* One communication step from t with the master's exchange: Jacobi gathers every input
 * before any FMU steps; Gauss-Seidel sets, steps and reads each FMU in turn. Returns the
 * first non-OK status of fmi2DoStep (the caller keeps what it had), fmi2OK otherwise. */
static fmi2Status step_all(spec_t *s, double t) {
    unit_t *U = s->U;
    int i;
    if (s->jacobi) {
        for (i = 0; i < s->nu; i++) {
            size_t m;
            for (m = 0; m < U[i].n_in; m++) U[i].u[m] = s->y[U[i].src[m]];
        }
        for (i = 0; i < s->nu; i++) {
            fmi2Status st;
            if (U[i].n_in) CHECK(U[i].set_real(U[i].c, U[i].in_vr, U[i].n_in, U[i].u),
                                 "fmi2SetReal", t);
            if ((st = U[i].do_step(U[i].c, t, s->h, fmi2True)) != fmi2OK) return st;
        }
        for (i = 0; i < s->nu; i++) read_outputs(&U[i], s->y, t);
    } else {
        for (i = 0; i < s->nu; i++) {
            fmi2Status st;
            write_inputs(&U[i], s->y, t);
            if ((st = U[i].do_step(U[i].c, t, s->h, fmi2True)) != fmi2OK) return st;
            read_outputs(&U[i], s->y, t);
        }
    }
    return fmi2OK;
}

#endif
