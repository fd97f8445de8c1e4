/* The bare C loop: the yardstick for the master's speed (cosim/engine/baseline.py).
 *
 * A host with no Python, no recording and no checks beyond the status: it dlopens a
 * system's FMUs, initialises them as the master does (instantiate, setup experiment,
 * parameters, enter initialisation for all; then in stepping order inputs, exit, outputs;
 * then the initial exchange), and steps them Gauss-Seidel or Jacobi with the master's
 * exchange: one buffer y of the needed outputs, each FMU's inputs gathered from it by
 * index, one fmi2SetReal, fmi2DoStep and fmi2GetReal per FMU and step.
 *
 *   bare_loop SPEC     SPEC: a text file written by baseline.py (format in write_spec)
 *
 * Prints "steps N wall_s W median_step_us M min_step_us m" and "y v0 v1 ..." (the final
 * buffer, %.17g: the caller checks it against the master's record); exit 1 on a non-OK
 * status (with the call and the time on stderr), 2 on a bad spec.
 */
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "fmi2FunctionTypes.h"  /* FMPy's copy of the FMI 2.0 headers (-I at the build) */

typedef struct {
    fmi2Component c;
    fmi2SetRealTYPE *set_real;
    fmi2GetRealTYPE *get_real;
    fmi2DoStepTYPE *do_step;
    size_t n_in, n_out;
    fmi2ValueReference *in_vr, *out_vr;
    long *src;          /* u[i] = y[src[i]] */
    double *u;
    long lo;            /* its outputs: y[lo .. lo + n_out) */
    void *lib;
} unit_t;

static void quiet(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                  fmi2String category, fmi2String message, ...) {
    (void)env; (void)category;
    if (status >= 2) {  /* errors only: a bare host has no log to keep */
        va_list a;
        va_start(a, message);
        fprintf(stderr, "[%s status=%d] ", name, status);
        vfprintf(stderr, message, a);
        fprintf(stderr, "\n");
        va_end(a);
    }
}

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

#define FAIL(...) do { fprintf(stderr, __VA_ARGS__); fprintf(stderr, "\n"); exit(1); } while (0)
#define BAD() do { fprintf(stderr, "bare_loop: bad spec\n"); exit(2); } while (0)
#define CHECK(call, what, t) do { if ((call) != 0) FAIL("%s failed at t = %g", what, t); } while (0)

/* the master's _write and _read: inputs gathered from y and set; outputs got into y */
static void write_inputs(unit_t *u, const double *y, double t) {
    size_t j;
    for (j = 0; j < u->n_in; j++) u->u[j] = y[u->src[j]];
    if (u->n_in) CHECK(u->set_real(u->c, u->in_vr, u->n_in, u->u), "fmi2SetReal", t);
}

static void read_outputs(unit_t *u, double *y, double t) {
    if (u->n_out) CHECK(u->get_real(u->c, u->out_vr, u->n_out, y + u->lo), "fmi2GetReal", t);
}

int main(int argc, char **argv) {
    FILE *f;
    int nu, jacobi, i;
    long n_steps, ny, k;
    double start, stop, h;
    unit_t *U;
    double *y, *dt;
    fmi2CallbackFunctions cb = {quiet, calloc, free, NULL, NULL};
    if (argc != 2 || !(f = fopen(argv[1], "r"))) {
        fprintf(stderr, "usage: bare_loop SPEC\n");
        return 2;
    }
    if (fscanf(f, "%d %d %lf %lf %lf %ld %ld", &nu, &jacobi, &start, &stop, &h, &n_steps,
               &ny) != 7 || nu <= 0 || ny <= 0)
        BAD();
    U = calloc((size_t)nu, sizeof *U);
    y = calloc((size_t)ny, sizeof *y);
    for (i = 0; i < nu; i++) {
        char lib_path[4096], ident[256], guid[256], uri[4096], name[256];
        void *lib;
        fmi2InstantiateTYPE *inst;
        fmi2SetupExperimentTYPE *setup;
        int n_par, j;
        unit_t *u = &U[i];
        if (fscanf(f, "%4095s %255s %255s %4095s %255s", lib_path, ident, guid, uri, name) != 5)
            BAD();
        if (!(lib = dlopen(lib_path, RTLD_NOW | RTLD_LOCAL))) FAIL("dlopen: %s", dlerror());
        inst = (fmi2InstantiateTYPE *)dlsym(lib, "fmi2Instantiate");
        setup = (fmi2SetupExperimentTYPE *)dlsym(lib, "fmi2SetupExperiment");
        u->set_real = (fmi2SetRealTYPE *)dlsym(lib, "fmi2SetReal");
        u->get_real = (fmi2GetRealTYPE *)dlsym(lib, "fmi2GetReal");
        u->do_step = (fmi2DoStepTYPE *)dlsym(lib, "fmi2DoStep");
        if (!inst || !setup || !u->set_real || !u->get_real || !u->do_step)
            FAIL("%s: missing fmi2 functions", lib_path);
        if (!(u->c = inst(name, fmi2CoSimulation, guid, uri, &cb, fmi2False, fmi2False))) FAIL("%s: fmi2Instantiate failed", name);
        CHECK(setup(u->c, 0, 0.0, start, 1, stop), "fmi2SetupExperiment", start);
        if (fscanf(f, "%d", &n_par) != 1) BAD();
        for (j = 0; j < n_par; j++) {  /* parameters and constant inputs: R|I|B vr value */
            char type[4];
            fmi2ValueReference vr;
            double v;
            if (fscanf(f, "%3s %u %lf", type, &vr, &v) != 3) BAD();
            if (type[0] == 'R') {
                CHECK(u->set_real(u->c, &vr, 1, &v), "fmi2SetReal", start);
            } else {
                fmi2Integer iv = (fmi2Integer)v;  /* fmi2Boolean is an int too */
                fmi2SetIntegerTYPE *set = (fmi2SetIntegerTYPE *)dlsym(
                    lib, type[0] == 'B' ? "fmi2SetBoolean" : "fmi2SetInteger");
                CHECK(set(u->c, &vr, 1, &iv), "fmi2SetInteger/Boolean", start);
            }
        }
        if (fscanf(f, "%zu", &u->n_in) != 1) BAD();
        u->in_vr = calloc(u->n_in + 1, sizeof *u->in_vr);
        u->src = calloc(u->n_in + 1, sizeof *u->src);
        u->u = calloc(u->n_in + 1, sizeof *u->u);
        for (j = 0; j < (int)u->n_in; j++)
            if (fscanf(f, "%u %ld", &u->in_vr[j], &u->src[j]) != 2) BAD();
        if (fscanf(f, "%zu %ld", &u->n_out, &u->lo) != 2) BAD();
        u->out_vr = calloc(u->n_out + 1, sizeof *u->out_vr);
        for (j = 0; j < (int)u->n_out; j++)
            if (fscanf(f, "%u", &u->out_vr[j]) != 1) BAD();
        u->lib = lib;
    }
    fclose(f);

    {
        double t = start;
        for (i = 0; i < nu; i++) {
            fmi2EnterInitializationModeTYPE *enter = (fmi2EnterInitializationModeTYPE *)dlsym(U[i].lib, "fmi2EnterInitializationMode");
            CHECK(enter(U[i].c), "fmi2EnterInitializationMode", t);
        }
        for (i = 0; i < nu; i++) read_outputs(&U[i], y, t);
        for (i = 0; i < nu; i++) {
            fmi2ExitInitializationModeTYPE *exit_ = (fmi2ExitInitializationModeTYPE *)dlsym(U[i].lib, "fmi2ExitInitializationMode");
            write_inputs(&U[i], y, t);
            CHECK(exit_(U[i].c), "fmi2ExitInitializationMode", t);
            read_outputs(&U[i], y, t);
        }
        for (i = 0; i < nu; i++) write_inputs(&U[i], y, t);
    }

    dt = malloc(sizeof *dt * (size_t)(n_steps + 1));
    {
        double t0 = now_s(), wall;
        for (k = 0; k < n_steps; k++) {
            const double t = start + (double)k * h;
            double a = now_s();
            if (jacobi) {
                for (i = 0; i < nu; i++) {
                    size_t j;
                    for (j = 0; j < U[i].n_in; j++) U[i].u[j] = y[U[i].src[j]];
                }
                for (i = 0; i < nu; i++) {
                    if (U[i].n_in) CHECK(U[i].set_real(U[i].c, U[i].in_vr, U[i].n_in, U[i].u),
                                         "fmi2SetReal", t);
                    CHECK(U[i].do_step(U[i].c, t, h, 1), "fmi2DoStep", t);
                }
                for (i = 0; i < nu; i++) read_outputs(&U[i], y, t);
            } else {
                for (i = 0; i < nu; i++) {
                    write_inputs(&U[i], y, t);
                    CHECK(U[i].do_step(U[i].c, t, h, 1), "fmi2DoStep", t);
                    read_outputs(&U[i], y, t);
                }
            }
            dt[k] = now_s() - a;
        }
        wall = now_s() - t0;
        qsort(dt, (size_t)n_steps, sizeof *dt, cmp);
        printf("steps %ld wall_s %.9g median_step_us %.6g min_step_us %.6g\n", n_steps, wall,
               n_steps ? dt[n_steps / 2] * 1e6 : 0.0, n_steps ? dt[0] * 1e6 : 0.0);
    }
    printf("y");
    for (k = 0; k < ny; k++) printf(" %.17g", y[k]);
    printf("\n");
    fflush(stdout);
    _exit(0);  /* no teardown: nothing is left to do (and the FMUs are freed with the process) */
}
