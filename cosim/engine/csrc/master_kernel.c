/* The master's stepping loop in C: many macro steps per call from Python.
 *
 * cosim/engine/kernel.py fills one kernel_t with the FMUs' own fmi2 function pointers
 * (those FMPy loaded; an FMI 3.0 FMU's fmi3 twins, called with FMI 3.0's arguments), the master's buffers (y, each FMU's input buffer, the recorder's
 * rows) and the resolved index arrays, and calls cosim_kernel_run for a batch of steps.
 * A macro step is a fixed program of operations (Gauss-Seidel: take, set, step, get per
 * FMU; Jacobi: every take, then set + step per FMU, then every get), the same calls with
 * the same arguments in the same order as the Python loop in master.py, so the records are
 * the same bit for bit. After each step: the recorder's row (y at the recorded indices,
 * every `every`-th step) and the divergence check. The call returns to Python at the end
 * of the batch, when the recorder's buffer is full, and at once at any non-OK status, a
 * non-finite output or a divergence, with the operation it stopped at: Python reports it
 * exactly as its own loop would, and resumes after a warning at the next operation.
 *
 * The iterative coupling is a program too: the FMU states of the repeated group are
 * saved (fmi2GetFMUstate), each sweep saves the exchanged values, steps the group and
 * tests convergence (|now - previous| <= tol max(1, |now|) for all, from the second
 * sweep on, at most max_iter sweeps) as master.py's Iterative does, and either jumps
 * past the loop or restores the states (fmi2SetFMUstate) and jumps back. A state call
 * that returns non-OK or logs anything returns to Python (Fmu._checked_after) with the
 * log counts it had before.
 *
 * Real-time pacing (rt_factor > 0): step k ends no earlier than its absolute deadline
 * rt_t0 + k h / rt_factor (ns, CLOCK_MONOTONIC), slept to with clock_nanosleep
 * TIMER_ABSTIME; a late step is not slept after, so the run catches up instead of
 * accumulating its lateness. Each step's lateness (s, 0 when on time) goes to rt_late,
 * the longest step's work beyond its budget to rt_overrun. Off, it costs one test a step.
 *
 * Fed inputs (n_feed > 0): before each step, y[feed_slot[i]] = feed_table[i][k]: an input
 * that nothing drives, given a value per step by the master (a live override writes the
 * rest of its table).
 *
 * An FMI 3.0 step that returns OK but early, or asking to terminate, returns to Python
 * as a status stop with status 0 (Fmu.step_cut_short reports it).
 *
 * Plain C99, no allocation: every buffer belongs to Python (numpy arrays, ctypes arrays).
 */
#define _POSIX_C_SOURCE 200809L  /* clock_gettime */
#include <errno.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <time.h>

typedef int (*set_real_t)(void *, const unsigned int *, size_t, const double *);
typedef int (*get_real_t)(void *, const unsigned int *, size_t, double *);
typedef int (*do_step_t)(void *, double, double, int);
typedef int (*get_state_t)(void *, void **);
typedef int (*set_state_t)(void *, void *);
/* FMI 3.0: fmi3SetFloat64 and fmi3GetFloat64 take nValues, fmi3DoStep four outputs */
typedef int (*set_real3_t)(void *, const unsigned int *, size_t, const double *, size_t);
typedef int (*get_real3_t)(void *, const unsigned int *, size_t, double *, size_t);
typedef struct { _Bool event, terminate, early; double last; } step3_t;  /* fmu_host.py _Step3 */
typedef int (*do_step3_t)(void *, double, double, _Bool, _Bool *, _Bool *, _Bool *, double *);

typedef struct {
    void *component;
    set_real_t set_real;
    get_real_t get_real;
    do_step_t do_step;
    get_state_t get_state;
    set_state_t set_state;
    const unsigned int *in_vr;
    int64_t n_in;
    double *u;                 /* the FMU's input buffer, read by fmi2SetReal */
    const int64_t *src;        /* u[i] = y[src[i]] */
    const unsigned int *out_vr;
    int64_t n_out;
    double *yview;             /* the FMU's slice of y, written by fmi2GetReal */
    void **state;              /* fmi2FMUstate slot (iterative coupling) */
    const int64_t *log_counts; /* the Fmu's log lines, error lines, warning lines */
    double last_t;             /* communication point of its last fmi2DoStep */
    int64_t fmi;               /* 2 or 3: which signatures the pointers above have */
    step3_t *step3;            /* FMI 3.0: where fmi3DoStep writes its outputs */
} unit_t;

/* operations of a step; op = code | unit << 8 (TEST, JUMP: | target operation << 8) */
enum { OP_TAKE = 0, OP_SET = 1, OP_STEP = 2, OP_GET = 3, OP_GETSTATE = 4, OP_SETSTATE = 5,
       OP_SAVE = 6, OP_TEST = 7, OP_JUMP = 8 };
#define OP_MARK_BEFORE 0x10    /* profiling: a clock mark before the call */
#define OP_MARK_AFTER 0x20     /* and after it */

/* why cosim_kernel_run returned */
enum { R_DONE = 0, R_STATUS = 1, R_NONFINITE = 2, R_DIVERGED = 3, R_FULL = 4, R_STATE = 5,
       R_ARGS = 6 };  /* R_ARGS: the struct holds a value the loop cannot run with */

typedef struct {
    double *y;
    unit_t *units;
    const int32_t *ops;
    int64_t n_ops;
    double start, h;
    int64_t k;                 /* completed macro steps */
    int64_t pos;               /* next operation of step k + 1 (0: its start) */
    /* the recorder: rows of n_rec values, every `every`-th step */
    const int64_t *rec_index;
    int64_t n_rec;
    double *rec_buf;
    int64_t rec_cap, rec_n, every;
    /* the divergence guard (guard = 0: none; i_desired < 0: no desired force) */
    int64_t guard, i_actual, i_desired;
    double factor, limit, peak;
    /* profiling: clock marks (ns), as master.py's _profiled_loop lays them out */
    int64_t *marks;
    int64_t n_marks;
    /* where it stopped: operation index, its status, the log counts before a state call */
    int64_t stop_op, status;
    int64_t counts_before[3];
    /* the iterative coupling: sweep count of the step in progress, exchanged indices,
     * their values before the sweep, sweeps per completed step (n_iter of them) */
    int64_t it, max_iter;
    double tol;
    const int64_t *exchanged;
    int64_t n_exch;
    double *previous;
    int32_t *iterations;
    int64_t n_iter, unconverged;
    /* real-time pacing: factor (0: off), start (ns), lateness of each step of the call */
    double rt_factor;
    int64_t rt_t0;
    double *rt_late;
    int64_t rt_n;
    double rt_overrun;
    /* fed inputs */
    int64_t n_feed;
    const int64_t *feed_slot;
    const int64_t *feed_table;  /* addresses of double arrays of n_steps + 1 values */
} kernel_t;

static int64_t now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

#define MARK(K) ((K)->marks[(K)->n_marks++] = now_ns())

/* Run up to n_steps macro steps (counting a step resumed at pos > 0). */
int cosim_kernel_run(kernel_t *K, int64_t n_steps) {
    double *y = K->y;
    const double h = K->h;
    int64_t end = K->k + n_steps;
    if (K->rec_buf && K->every < 1) return R_ARGS;  /* k % every: a stride of 0 is SIGFPE */
    while (K->k < end) {
        const double t = K->start + (double)K->k * h;
        int64_t p, t_work = 0;
        if (K->pos == 0 && K->marks) MARK(K);
        if (K->pos == 0 && K->n_feed) {
            int64_t f;
            for (f = 0; f < K->n_feed; f++)
                y[K->feed_slot[f]] = ((const double *)(intptr_t)K->feed_table[f])[K->k];
        }
        if (K->rt_factor > 0.0) t_work = now_ns();
        for (p = K->pos; p < K->n_ops; p++) {
            const int32_t op = K->ops[p];
            unit_t *u = &K->units[(op & 0xf) < OP_SAVE ? op >> 8 : 0];
            int status = 0;
            int64_t i;
            if ((op & OP_MARK_BEFORE) && K->marks) MARK(K);
            switch (op & 0xf) {
            case OP_TAKE:
                for (i = 0; i < u->n_in; i++) u->u[i] = y[u->src[i]];
                break;
            case OP_SET:
                if (!u->n_in) break;
                if (u->fmi == 3)
                    status = ((set_real3_t)(void (*)(void))u->set_real)(
                        u->component, u->in_vr, (size_t)u->n_in, u->u, (size_t)u->n_in);
                else
                    status = u->set_real(u->component, u->in_vr, (size_t)u->n_in, u->u);
                break;
            case OP_STEP:
                u->last_t = t;
                if (u->fmi == 3) {
                    step3_t *o = u->step3;
                    status = ((do_step3_t)(void (*)(void))u->do_step)(
                        u->component, t, h, 1, &o->event, &o->terminate, &o->early, &o->last);
                    if (status == 0 && (o->early || o->terminate)) {
                        K->pos = p + 1;
                        K->stop_op = p;
                        K->status = 0;
                        return R_STATUS;
                    }
                } else {
                    status = u->do_step(u->component, t, h, 1);
                }
                break;
            case OP_GET:
                if (!u->n_out) break;
                if (u->fmi == 3)
                    status = ((get_real3_t)(void (*)(void))u->get_real)(
                        u->component, u->out_vr, (size_t)u->n_out, u->yview, (size_t)u->n_out);
                else
                    status = u->get_real(u->component, u->out_vr, (size_t)u->n_out, u->yview);
                break;
            case OP_GETSTATE:
            case OP_SETSTATE: {
                const int64_t *c = u->log_counts;
                int64_t b0 = c[0], b1 = c[1], b2 = c[2];
                status = (op & 0xf) == OP_GETSTATE ? u->get_state(u->component, u->state)
                                                   : u->set_state(u->component, *u->state);
                if (status != 0 || c[0] != b0) {
                    K->counts_before[0] = b0;
                    K->counts_before[1] = b1;
                    K->counts_before[2] = b2;
                    K->pos = p + 1;
                    K->stop_op = p;
                    K->status = status;
                    return R_STATE;
                }
                continue;
            }
            case OP_SAVE:
                K->it++;
                for (i = 0; i < K->n_exch; i++) K->previous[i] = y[K->exchanged[i]];
                continue;
            case OP_TEST: {
                int converged = K->it > 1;
                for (i = 0; converged && i < K->n_exch; i++) {
                    double now = y[K->exchanged[i]], m = fabs(now);
                    if (m < 1.0) m = 1.0;  /* numpy.maximum(1.0, |now|); NaN stays NaN */
                    if (!(fabs(now - K->previous[i]) <= K->tol * m)) converged = 0;
                }
                if (converged || K->it == K->max_iter) {
                    if (!converged) K->unconverged++;
                    K->iterations[K->n_iter++] = (int32_t)K->it;
                    K->it = 0;
                    p = (op >> 8) - 1;
                }
                continue;
            }
            case OP_JUMP:
                p = (op >> 8) - 1;
                continue;
            }
            if ((op & OP_MARK_AFTER) && K->marks) MARK(K);
            if (status != 0) {
                K->pos = p + 1;  /* a warning resumes after the call */
                K->stop_op = p;
                K->status = status;
                return R_STATUS;
            }
            if ((op & 0xf) == OP_GET) {
                /* the finite check: NaN or inf in, NaN or inf out (master.py) */
                double s = 0.0;
                for (i = 0; i < u->n_out; i++) s += u->yview[i];
                if (s - s != 0.0) {
                    K->pos = p + 1;
                    K->stop_op = p;
                    return R_NONFINITE;
                }
            }
        }
        K->pos = 0;
        K->k++;
        if (K->rt_factor > 0.0) {
            /* the deadline from the start, never from the previous step: no drift */
            int64_t deadline = K->rt_t0 + (int64_t)llround((double)K->k * h / K->rt_factor * 1e9);
            int64_t now = now_ns();
            double over = (double)(now - t_work) * 1e-9 - h / K->rt_factor;
            if (over > K->rt_overrun) K->rt_overrun = over;
            if (now < deadline) {
                struct timespec ts;
                ts.tv_sec = (time_t)(deadline / 1000000000);
                ts.tv_nsec = (long)(deadline % 1000000000);
                while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR) {}
                K->rt_late[K->rt_n++] = 0.0;
            } else {
                K->rt_late[K->rt_n++] = (double)(now - deadline) * 1e-9;
            }
        }
        if (K->rec_buf && K->k % K->every == 0) {
            double *row = K->rec_buf + K->rec_n * K->n_rec;
            int64_t j;
            for (j = 0; j < K->n_rec; j++) row[j] = y[K->rec_index[j]];
            K->rec_n++;
        }
        if (K->guard) {
            double f;
            if (K->i_desired >= 0) {
                double d = fabs(y[K->i_desired]);
                if (d > K->peak) K->peak = d;
            }
            f = fabs(y[K->i_actual]);
            if (f > K->limit || f > K->factor * K->peak) {
                if (K->marks) MARK(K);
                return R_DIVERGED;
            }
        }
        if (K->marks) MARK(K);
        if (K->rec_buf && K->rec_n == K->rec_cap) return R_FULL;
    }
    return R_DONE;
}

/* The layout version: kernel.py refuses a library whose structs differ from its own. */
int64_t cosim_kernel_abi(void) {
    return (int64_t)(sizeof(kernel_t) * 1000 + sizeof(unit_t));
}
