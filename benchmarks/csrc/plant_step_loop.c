/* The plant's C step alone, with no Python and no FMI: a timing and instruction-count loop.
 *
 * Compiled with -DPLANT_STEP='"path/to/plant_step.c"' (the project's or the baseline's).
 * Usage: plant_step_loop INPUT OUTPUT REPEATS
 *   INPUT  int64 psize, ssize, wsize, steps, then P (psize doubles), S0 (ssize) and
 *          steps x 12 doubles: the exact fpm_step arguments of a recorded run;
 *   OUTPUT steps x NOUT doubles: the outputs after every step of the last repeat;
 * prints the median wall time per step [ns] over the blocks of BLOCK steps of REPEATS
 * passes (each from S0; the median, not the mean, so that the blocks another process
 * interrupts on a busy machine do not count; blocks, so that the clock's own cost is
 * small) and the mean. Under callgrind use REPEATS = 1 and
 * --toggle-collect=fpm_step.
 */
#define _DEFAULT_SOURCE  /* clock_gettime and M_PI */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include PLANT_STEP

#define BLOCK 10

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

int main(int argc, char **argv) {
    if (argc != 4) { fprintf(stderr, "usage: %s INPUT OUTPUT REPEATS\n", argv[0]); return 2; }
    FILE *f = fopen(argv[1], "rb");
    if (!f) { perror(argv[1]); return 2; }
    int64_t hdr[4];
    if (fread(hdr, sizeof hdr, 1, f) != 1) { fprintf(stderr, "%s: short header\n", argv[1]); return 2; }
    long psize = (long)hdr[0], ssize = (long)hdr[1], wsize = (long)hdr[2], steps = (long)hdr[3];
    double *P = malloc(sizeof(double) * psize), *S0 = malloc(sizeof(double) * ssize);
    double *S = malloc(sizeof(double) * ssize), *W = calloc((size_t)wsize, sizeof(double));
    double *A = malloc(sizeof(double) * 12 * steps), *O = malloc(sizeof(double) * NOUT * steps);
    if (fread(P, sizeof(double), psize, f) != (size_t)psize
        || fread(S0, sizeof(double), ssize, f) != (size_t)ssize
        || fread(A, sizeof(double), 12 * steps, f) != (size_t)(12 * steps)) {
        fprintf(stderr, "%s: short data\n", argv[1]);
        return 2;
    }
    fclose(f);
    long lay[24];
    fpm_layout((int)P[PR_NS], lay);
    if (lay[0] != psize || lay[1] != ssize || lay[2] != wsize) {
        fprintf(stderr, "layout mismatch: this step's sizes %ld %ld %ld, input %ld %ld %ld\n",
                lay[0], lay[1], lay[2], psize, ssize, wsize);
        return 2;
    }
    long oout = lay[9];
    int reps = atoi(argv[3]);
    if (reps < 1) reps = 1;
    long nb = steps / BLOCK, nt = 0;
    double *t = malloc(sizeof(double) * reps * (nb + 1)), total = 0.0;
    for (int r = 0; r < reps; r++) {
        memcpy(S, S0, sizeof(double) * ssize);
        for (long i0 = 0; i0 < steps; i0 += BLOCK) {
            long i1 = i0 + BLOCK < steps ? i0 + BLOCK : steps;
            double t0 = now();
            for (long i = i0; i < i1; i++) {
                const double *a = A + 12 * i;
                int rc = fpm_step(P, S, W, a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7],
                                  a[8], a[9], a[10], a[11]);
                if (rc) { fprintf(stderr, "step %ld: code %d\n", i, rc); return 1; }
                if (r == reps - 1) memcpy(O + NOUT * i, S + oout, sizeof(double) * NOUT);
            }
            double dt = now() - t0;
            if (i1 - i0 == BLOCK) t[nt++] = dt / BLOCK * 1e9;
            total += dt;
        }
    }
    f = fopen(argv[2], "wb");
    if (!f || fwrite(O, sizeof(double), NOUT * steps, f) != (size_t)(NOUT * steps)) {
        perror(argv[2]);
        return 2;
    }
    fclose(f);
    qsort(t, (size_t)nt, sizeof(double), cmp);
    printf("%.1f %.1f\n", t[nt / 2], total / ((double)reps * steps) * 1e9);
    return 0;
}
