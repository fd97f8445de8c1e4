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
#include <time.h>
#include <unistd.h>

#define HOST_NAME "bare_loop"
#include "spec_host.h"  /* the spec, the FMUs' initialisation and the exchange */

static double now_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    spec_t s;
    long k;
    size_t m;
    double *dt, t0, wall;
    if (argc != 2) {
        fprintf(stderr, "usage: bare_loop SPEC\n");
        return 2;
    }
    s = read_spec(argv[1]);
    initialise(&s);
    dt = malloc(sizeof *dt * (size_t)(s.n_steps + 1));
    if (!dt) FAIL("bare_loop: out of memory");
    t0 = now_s();
    for (k = 0; k < s.n_steps; k++) {
        const double t = s.start + (double)k * s.h;
        double a = now_s();
        if (step_all(&s, t) != fmi2OK) FAIL("fmi2DoStep failed at t = %.17g", t);
        dt[k] = now_s() - a;
    }
    wall = now_s() - t0;
    qsort(dt, (size_t)s.n_steps, sizeof *dt, cmp);
    printf("steps %ld wall_s %.9g median_step_us %.6g min_step_us %.6g\n", s.n_steps, wall,
           s.n_steps ? dt[s.n_steps / 2] * 1e6 : 0.0, s.n_steps ? dt[0] * 1e6 : 0.0);
    printf("y");
    for (m = 0; m < s.ny; m++) printf(" %.17g", s.y[m]);
    printf("\n");
    fflush(stdout);
    _exit(0);  /* no teardown: nothing is left to do (and the FMUs are freed with the process) */
}
