/* The hybrid position/force controller in C: the FMU behaviour of
 * fmus/controller/fpm_controller_slave.py (parameters, reference profiles, sampling, the
 * step-size rule, FMU state) around the sample of fmus/controller/csrc/hybrid_law.c, the
 * C twin of control_law.py that the PythonFMU build runs too (through ctypes). Included
 * here, so that the FMU's sources are this file, hybrid_law.c and the FMI layer (fmu2.c
 * or fmu3.c, with fmu_core.c).
 *
 * The Python code stays the reference: the parameter checks give its messages, in its
 * order (tests/test_native_fmus.py compares them).
 */
#include "fmu_model.h"

#include <ctype.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hybrid_law.c"

#define V(name) (inst->v[VR_##name])
#define MAX_WAYPOINTS 4096

typedef struct {
    int32_t started_sampling;   /* t_first is set */
    int32_t pad;
    double t_first;
    double k;                   /* samples taken */
    double readings0[10];       /* theta1..4, ft_* at initialisation (the first sample's
                                 * fallback: see model_step) */
    double X[X_COUNT];
} Core;

struct Model {
    double *P;                  /* hybrid_law.c's parameter block with both profiles */
    size_t n_p;
    int setup_done;
    double h_ok;                /* the last step size found to be a multiple or divisor of Ts */
    Core core;
    double IO[IO_COUNT];
};

/* ------------------------------------------------------------------ Python formatting */
/* repr() of a tuple of floats */
static void py_tuple_repr(const double *x, int n, char *out, size_t size) {
    size_t pos = 0;
    int i;
    char b[32];
    pos += (size_t)snprintf(out + pos, size - pos, "(");
    for (i = 0; i < n && pos + 40 < size; i++)
        pos += (size_t)snprintf(out + pos, size - pos, "%s%s", i ? ", " : "", py_repr(x[i], b));
    snprintf(out + pos, size - pos, n == 1 ? ",)" : ")");
}

/* Python's float() of a stripped token: decimal or inf/nan, nothing else (no hex) */
static int py_float(const char *s, size_t len, double *x) {
    char buf[128], *end;
    size_t a = 0, b = len;
    while (a < b && isspace((unsigned char)s[a])) a++;
    while (b > a && isspace((unsigned char)s[b - 1])) b--;
    if (b == a || b - a >= sizeof buf) return 1;
    memcpy(buf, s + a, b - a);
    buf[b - a] = 0;
    if (strchr(buf, 'x') || strchr(buf, 'X') || strchr(buf, '(')) return 1;
    *x = strtod(buf, &end);
    return *end != 0;
}

/* ------------------------------------------------------------------ parameters */
typedef struct {
    int n, blend;
    double t[MAX_WAYPOINTS], v[MAX_WAYPOINTS];
} Prof;

/* reference.Profile.__post_init__ */
static int profile_check(Prof *p, char *err, size_t en) {
    int i;
    for (i = 0; i < p->n; i++) {
        if (!isfinite(p->t[i]) || !isfinite(p->v[i])) {
            char a[2048], b[2048];
            py_tuple_repr(p->t, p->n, a, sizeof a);
            py_tuple_repr(p->v, p->n, b, sizeof b);
            snprintf(err, en, "profile waypoints must be finite, got times %s and values %s",
                     a, b);
            return 1;
        }
    }
    for (i = 1; i < p->n; i++) {
        if (p->t[i] - p->t[i - 1] < 0.0) {
            char a[2048];
            py_tuple_repr(p->t, p->n, a, sizeof a);
            snprintf(err, en, "profile times must be non-decreasing, got %s", a);
            return 1;
        }
    }
    return 0;
}

/* reference.parse_waypoints: "t:v, t:v; ..." */
static int parse_waypoints(const char *text, const char *what, Prof *p, char *err, size_t en) {
    const char *s = text;
    p->n = 0;
    while (1) {
        const char *end = s;
        size_t a, b;
        while (*end && *end != ',' && *end != ';') end++;
        a = 0;
        b = (size_t)(end - s);
        while (a < b && isspace((unsigned char)s[a])) a++;
        while (b > a && isspace((unsigned char)s[b - 1])) b--;
        if (b > a) {
            const char *item = s + a, *colon = NULL;
            size_t len = b - a, i, ncolon = 0;
            for (i = 0; i < len; i++)
                if (item[i] == ':') { ncolon++; if (!colon) colon = item + i; }
            if (ncolon != 1 || p->n >= MAX_WAYPOINTS ||
                py_float(item, (size_t)(colon - item), &p->t[p->n]) ||
                py_float(colon + 1, len - (size_t)(colon - item) - 1, &p->v[p->n])) {
                char it[512], r[1100];
                size_t m = len < sizeof it - 1 ? len : sizeof it - 1;
                memcpy(it, item, m);
                it[m] = 0;
                py_str_repr(it, r, sizeof r);
                snprintf(err, en, "%s: waypoint %s is not 'time:value' (expected e.g. "
                         "'0:0.28, 15:0.32, 30:0.28')", what, r);
                return 1;
            }
            p->n++;
        }
        if (!*end) break;
        s = end + 1;
    }
    if (p->n == 0) {
        char r[1100];
        py_str_repr(text, r, sizeof r);
        snprintf(err, en, "%s: no waypoints in %s (expected e.g. '0:0, 5:0.3')", what, r);
        return 1;
    }
    return 0;
}

static int blank(const char *s) {
    for (; *s; s++)
        if (!isspace((unsigned char)*s)) return 0;
    return 1;
}

/* the slave's _profiles(): custom waypoints or the built-in profiles */
static int profiles(const Instance *inst, Prof *xp, Prof *fp, char *err, size_t en) {
    char b[32];
    double d = V(duration);
    if (!blank(inst->s[VR_x_waypoints])) {
        if (parse_waypoints(inst->s[VR_x_waypoints], "parameter x_waypoints", xp, err, en))
            return 1;
    } else {
        double x0 = V(x_start);  /* (duration > 0: params_check.h) */
        xp->n = 3;
        xp->t[0] = 0.0; xp->t[1] = 0.5 * d; xp->t[2] = d;
        xp->v[0] = x0; xp->v[1] = x0 + V(stroke); xp->v[2] = x0;
    }
    xp->blend = 0;  /* quintic */
    if (profile_check(xp, err, en)) return 1;
    if (!blank(inst->s[VR_force_waypoints])) {
        if (parse_waypoints(inst->s[VR_force_waypoints], "parameter force_waypoints", fp,
                            err, en))
            return 1;
        fp->blend = 2;  /* linear */
    } else {
        /* reference.default_force_profile: hybrid_law.c's hc_force_profile, which the
         * PythonFMU build runs too; end_fraction 0.75, cosine blends. duration > 0,
         * 0 <= start_fraction < 0.75 and 1 <= levels <= 2047: params_check.h */
        double ramp_time = V(force_ramp_time);
        fp->n = hc_force_profile(V(force_max), d, V(force_start_fraction),
                                 (int)V(force_levels), ramp_time, 0.75, fp->t, fp->v,
                                 MAX_WAYPOINTS);
        if (fp->n == -2) {
            snprintf(err, en, "force profile ramp_time = %s s must be > 0",
                     py_repr(ramp_time, b));
            return 1;
        }
        if (fp->n < 0) {  /* (a guard: the declaration's rules come first) */
            snprintf(err, en, "force profile: duration, start fraction or levels out of range");
            return 1;
        }
        fp->blend = 1;  /* cosine */
    }
    return profile_check(fp, err, en);
}

/* the slave's _check_force_profile: a negative desired force, or one far past what the
 * beam can carry (DEFLECTION_LIMIT 0.2 of its length, refused past 10 times it), is refused;
 * past the limit alone, a warning */
static int force_profile_check(Instance *inst, const Prof *fp, double EI, char *err,
                               size_t en) {
    const char *source = blank(inst->s[VR_force_waypoints]) ? "force_max" : "force_waypoints";
    double low = fp->v[0], peak = fp->v[0], L = V(model_L10), limit;
    char b[32], what[512];
    int i;
    for (i = 1; i < fp->n; i++) {
        low = pmin(low, fp->v[i]);
        peak = pmax(peak, fp->v[i]);
    }
    peak = pmax(peak, V(force_min));
    if (low < 0.0) {
        snprintf(err, en, "parameter %s: a desired normal force of %s N is negative; the tool "
                 "presses on the surface (>= 0 N)", source, py_repr(low, b));
        return 1;
    }
    limit = 0.2 * L * 3.0 * EI / fpm_pow(L, 3.0);
    snprintf(what, sizeof what, "the beam's deflection limit: %.3g N bends the tip by 0.2 x "
             "its %g m length (tip stiffness 3 EI / L^3 with the controller's model_EI = "
             "%.4g N.m2)", limit, L, EI);
    if (peak > 10.0 * limit) {
        snprintf(err, en, "parameter %s: the desired normal force of %.4g N is far past %s",
                 source, peak, what);
        return 1;
    }
    if (peak > limit)
        fmu_log(inst, FMU_WARNING, "%s: parameter %s: the desired normal force of %.4g N "
                "exceeds %s", inst->name, source, peak, what);
    return 0;
}

/* the slave's _params() and ControllerParams.__post_init__, then HybridControlLaw._pack */
static int build(Instance *inst, char *err, size_t en) {
    Model *m = inst->model;
    double geo[5] = {V(model_L0), V(model_L1), V(model_L4), V(model_L9), V(model_L10)};
    double psi = V(model_psi), EI_model = V(model_EI), I, E, EI, Ts, z0, alpha, beta;
    double a;
    char b[32];
    Prof *xp = NULL, *fp = NULL;
    int i, rc = 1;
    /* each parameter's own rule was checked before (params_check.h, generated from
     * fmus/controller/parameters.py); what is left here is what the model derives */
    /* BeamData(L=model_L10, E=model_EI / I, thickness, width, mass of the default beam) */
    I = 10e-3 * fpm_pow(0.72e-3, 3.0) / 12.0;
    E = EI_model / I;
    if (!(isfinite(E) && E > 0.0)) {
        snprintf(err, en, "setup failed: ValueError: BeamData.E must be a positive finite "
                 "number, got %s", py_repr(E, b));
        return 1;
    }
    EI = E * (10e-3 * fpm_pow(0.72e-3, 3.0) / 12.0);
    xp = (Prof *)malloc(sizeof *xp);
    fp = (Prof *)malloc(sizeof *fp);
    if (!xp || !fp) {
        snprintf(err, en, "out of memory");
        goto done;
    }
    if (profiles(inst, xp, fp, err, en)) goto done;
    if (V(use_external_force_ref) == 0.0 && force_profile_check(inst, fp, EI, err, en))
        goto done;
    /* observer_gains(bandwidth, Ts) */
    Ts = V(sample_period);
    z0 = fpm_exp(-V(observer_bandwidth) * Ts);
    alpha = 1.0 - z0 * z0;
    beta = fpm_pow(1.0 - z0, 2.0);
    a = V(surface_angle);
    {
        size_t n = (size_t)P_COUNT + 4 + 2 * (size_t)xp->n + 2 * (size_t)fp->n, pos;
        double *P = (double *)calloc(n, sizeof *P);
        if (!P) {
            snprintf(err, en, "out of memory");
            goto done;
        }
        P[P_L0] = geo[0]; P[P_L1] = geo[1]; P[P_L4] = geo[2]; P[P_L10] = geo[4];
        P[P_PSI] = psi; P[P_EI] = EI; P[P_TS] = Ts;
        P[P_TX] = fpm_cos(a); P[P_TY] = fpm_sin(a); P[P_NX] = -fpm_sin(a); P[P_NY] = fpm_cos(a);
        P[P_SCHEME] = strcmp(inst->s[VR_scheme], "modified") != 0 ? 1.0 : 0.0;
        P[P_KP_P] = V(kp_p); P[P_KD_P] = V(kd_p); P[P_KI_P] = V(ki_p);
        P[P_KP_F] = V(kp_f); P[P_KI_F] = V(ki_f); P[P_KD_F] = V(kd_f);
        P[P_FF] = V(force_feedforward); P[P_FORCE_MIN] = V(force_min);
        P[P_FORESHORTENING] = V(foreshortening); P[P_K_ZETA] = V(k_zeta);
        P[P_D_ZETA] = V(d_zeta); P[P_KD_JOINT] = V(kd_joint); P[P_TAU_MAX] = V(tau_max);
        P[P_INT_X_MAX] = V(int_x_max); P[P_INT_F_MAX] = V(int_f_max);
        P[P_ALPHA] = alpha; P[P_BETA_TS] = beta / Ts;
        pos = P_COUNT;
        for (i = 0; i < 2; i++) {
            const Prof *q = i == 0 ? xp : fp;
            int j;
            P[i == 0 ? P_XPROF : P_FPROF] = (double)pos;
            P[pos++] = q->n;
            P[pos++] = q->blend;
            for (j = 0; j < q->n; j++) P[pos++] = q->t[j];
            for (j = 0; j < q->n; j++) P[pos++] = q->v[j];
        }
        free(m->P);
        m->P = P;
        m->n_p = n;
    }
    rc = 0;
done:
    free(xp);
    free(fp);
    return rc;
}

/* ------------------------------------------------------------------ hooks */
int model_new(Instance *inst) {
    Model *m = (Model *)calloc(1, sizeof *m);
    if (!m) return 1;
    inst->model = m;
    return 0;
}

void model_free(Instance *inst) {
    Model *m = inst->model;
    if (!m) return;
    free(m->P);
    free(m);
    inst->model = NULL;
}

void model_changed(Instance *inst, int causality) {
    (void)inst;
    (void)causality;
}

void model_outputs(Instance *inst) {
    (void)inst;  /* no direct feedthrough: outputs change at samples only */
}

int model_setup(Instance *inst, char *err, size_t n) {
    Model *m = inst->model;
    double x_d, xd_d, F_d, dummy, th[4], ft[6];
    Kin k;
    int i;
    if (build(inst, err, n)) return 1;
    memset(&m->core, 0, sizeof m->core);
    m->core.readings0[0] = V(theta1); m->core.readings0[1] = V(theta2);
    m->core.readings0[2] = V(theta3); m->core.readings0[3] = V(theta4);
    m->core.readings0[4] = V(ft_fx); m->core.readings0[5] = V(ft_fy);
    m->core.readings0[6] = V(ft_fz); m->core.readings0[7] = V(ft_mx);
    m->core.readings0[8] = V(ft_my); m->core.readings0[9] = V(ft_mz);
    m->core.X[X_ZETA_REF] = V(hold_initial_zeta) != 0.0 ? NAN : V(zeta_ref);
    m->h_ok = NAN;
    m->setup_done = 1;
    /* outputs at the initial exchange: references at t = 0, estimates from the current
     * inputs, zero torques (the first sample computes the first torques) */
    if (V(use_external_x_ref) != 0.0) { x_d = V(x_ref); xd_d = 0.0; }
    else profile(m->P + (int)m->P[P_XPROF], 0.0, &x_d, &xd_d);
    if (V(use_external_force_ref) != 0.0) F_d = V(force_ref);
    else profile(m->P + (int)m->P[P_FPROF], 0.0, &F_d, &dummy);
    (void)xd_d;
    V(x_des) = x_d;
    V(force_des) = pmax(F_d, m->P[P_FORCE_MIN]);
    th[0] = V(theta1); th[1] = V(theta2); th[2] = V(theta3); th[3] = V(theta4);
    ft[0] = V(ft_fx); ft[1] = V(ft_fy); ft[2] = V(ft_fz);
    ft[3] = V(ft_mx); ft[4] = V(ft_my); ft[5] = V(ft_mz);
    estimate(m->P, th, ft, &k);
    if (isfinite(k.T[0]) && isfinite(k.T[1])) {
        double *P = m->P;
        V(x_est) = P[P_TX] * k.T[0] + P[P_TY] * k.T[1];
        V(normal_position_est) = P[P_NX] * k.T[0] + P[P_NY] * k.T[1];
        V(force_est) = k.F_n;
        V(deflection_est) = k.delta1;
        V(chord_angle_est) = k.v;
        V(zeta_est) = k.zeta;
    }
    for (i = 0; i < 4; i++) inst->v[VR_tau1 + i] = 0.0;
    return 0;
}

/* the slave's _check_step_size: h is a whole multiple of the sample period (to 1e-9
 * relative) or a whole fraction of it (to 1e-6), with its message (step_size_message) */
static int step_size_ok(Instance *inst, double h) {
    double Ts = inst->model->P[P_TS], multiple = h / Ts, divisor = Ts / h, k;
    int ok;
    if (multiple > 0.75) {  /* (h = Ts / 2 is a divisor) */
        k = nearbyint(multiple);
        ok = k >= 1.0 && fabs(multiple - k) <= 1e-9 * multiple;
    } else {
        k = isfinite(divisor) ? nearbyint(divisor) : 0.0;
        ok = k >= 2.0 && fabs(divisor - k) <= 1e-6 * divisor;
    }
    if (!ok) {
        char bh[32], bt[32], br[32];
        snprintf(br, sizeof br, "%.6g", multiple);
        py_repr(h, bh);
        py_repr(Ts, bt);
        fmu_error(inst, "communication step size h = %s s is neither a whole multiple of the "
                  "controller's sample_period = %s s nor a whole fraction of it "
                  "(h / sample_period = %s); steps that work: k x %s s (e.g. %g, %g, %g s) "
                  "or %s s / k, for an integer k, or change sample_period", bh, bt, br, bt,
                  Ts, 2 * Ts, 5 * Ts, bt);
        return 0;
    }
    if (multiple > 1000000.0) {  /* a step of 1e300 s would sample for ever */
        char bh[32];
        py_repr(h, bh);
        fmu_error(inst, "communication step size h = %s s is more than 1000000 sample periods",
                  bh);
        return 0;
    }
    inst->model->h_ok = h;
    return 1;
}

static const int SAMPLE_VRS[15] = {
    VR_tau1, VR_tau2, VR_tau3, VR_tau4, VR_x_des, VR_x_est, VR_force_des, VR_force_est,
    VR_deflection_est, VR_chord_angle_est, VR_zeta_est, VR_normal_position_est, VR_cond22a,
    VR_cond22b, VR_cond23};

/* one sample at t_sample with the current (held) inputs; first_step: the step that
 * started sampling */
static FmuStatus sample(Instance *inst, double t_sample, int first_step) {
    Model *m = inst->model;
    Core before = m->core;
    double *IO = m->IO, out_before[N_VARS];
    int i, bad;
    IO[IO_T] = t_sample;
    IO[IO_TH + 0] = V(theta1); IO[IO_TH + 1] = V(theta2);
    IO[IO_TH + 2] = V(theta3); IO[IO_TH + 3] = V(theta4);
    IO[IO_FT + 0] = V(ft_fx); IO[IO_FT + 1] = V(ft_fy); IO[IO_FT + 2] = V(ft_fz);
    IO[IO_FT + 3] = V(ft_mx); IO[IO_FT + 4] = V(ft_my); IO[IO_FT + 5] = V(ft_mz);
    if (first_step && IO[IO_TH] == 0.0 && IO[IO_TH + 1] == 0.0 && IO[IO_TH + 2] == 0.0
        && IO[IO_TH + 3] == 0.0) {
        /* four joint angles exactly 0.0 are no pose but an importer without an initial
         * exchange (FMPy's SSP runner starts every connector at 0.0): the first step's
         * samples take the readings of the initialisation, as the Python slave does */
        for (i = 0; i < 4; i++) IO[IO_TH + i] = m->core.readings0[i];
        for (i = 0; i < 6; i++) IO[IO_FT + i] = m->core.readings0[4 + i];
    }
    IO[IO_USE_X] = V(use_external_x_ref) != 0.0;
    IO[IO_X] = V(use_external_x_ref) != 0.0 ? V(x_ref) : 0.0;
    IO[IO_USE_F] = V(use_external_force_ref) != 0.0;
    IO[IO_F] = V(use_external_force_ref) != 0.0 ? V(force_ref) : 0.0;
    if (hc_sample(m->P, m->core.X, IO) != 0) {  /* the wrapper checked the inputs already */
        m->core = before;
        fmu_error(inst, "sample at t = %.6g s: controller inputs must be finite", t_sample);
        return FMU_ERROR;
    }
    memcpy(out_before, inst->v, sizeof out_before);
    m->core.k += 1.0;
    for (i = 0; i < 15; i++) inst->v[SAMPLE_VRS[i]] = IO[IO_OUT + i];
    V(saturated) = IO[IO_OUT + 15] != 0.0 ? 1.0 : 0.0;
    bad = first_nonfinite(inst, C_OUTPUT);
    if (bad >= 0) {
        char b[32];
        fmu_error(inst, "output %s = %s is not finite; it must be a finite number",
                  VARS[bad].name, py_repr(inst->v[bad], b));
        /* the sample did not happen: outputs and state as before it */
        memcpy(inst->v, out_before, sizeof out_before);
        m->core = before;
        return FMU_ERROR;
    }
    return FMU_OK;
}

FmuStatus model_step(Instance *inst, double t, double h) {
    Model *m = inst->model;
    double Ts = m->P[P_TS], end;
    int first_step = 0;
    if (h != m->h_ok && !step_size_ok(inst, h)) return FMU_ERROR;
    if (!m->core.started_sampling) {
        m->core.started_sampling = 1;
        m->core.t_first = t;
        first_step = 1;
    }
    /* the samples in [t, t + h), to half the shorter of h and Ts (as the Python slave):
     * one for h = Ts, k for h = k Ts with the inputs held, one in k steps for h = Ts / k.
     * The sample's time comes from the controller's own clock, not the importer's t
     * (masters count time differently). */
    end = t + h - 0.5 * (h < Ts ? h : Ts);
    while (1) {
        double t_sample = m->core.t_first + m->core.k * Ts;
        FmuStatus status;
        if (t_sample > end) return FMU_OK;  /* between samples: outputs held */
        status = sample(inst, t_sample, first_step);
        if (status != FMU_OK) return status;
    }
}

size_t model_state_size(const Instance *inst) {
    (void)inst;
    return sizeof(Core) + sizeof(int32_t);
}

void model_state_save(const Instance *inst, unsigned char *out) {
    int32_t done = inst->model->setup_done;
    memcpy(out, &inst->model->core, sizeof(Core));
    memcpy(out + sizeof(Core), &done, sizeof done);
}

int model_state_load(Instance *inst, const unsigned char *in, size_t n, char *err, size_t en) {
    Model *m = inst->model;
    int32_t done;
    Core c;
    int i;
    if (n != sizeof(Core) + sizeof done) {
        snprintf(err, en, "the controller's part of the state has %zu bytes, not %zu", n,
                 sizeof(Core) + sizeof done);
        return 1;
    }
    memcpy(&done, in + sizeof(Core), sizeof done);
    memcpy(&c, in, sizeof c);
    /* a state no controller makes is refused here: the sample counter indexes the
     * profiles' waypoints through the sample time (hybrid_law.c profile()) */
    if ((done != 0 && done != 1) || (inst->initialised && !done) ||
        (c.started_sampling != 0 && c.started_sampling != 1) ||
        !(c.k >= 0.0 && c.k <= 9007199254740992.0 && c.k == floor(c.k)) ||
        (c.started_sampling ? !isfinite(c.t_first) : (c.k != 0.0 || c.t_first != 0.0))) {
        char b[32], b2[32];
        snprintf(err, en, "the controller's state is not one a controller makes (set up %d, "
                 "sampling %d, samples taken %s, first sample at %s s)", (int)done,
                 (int)c.started_sampling, py_repr(c.k, b), py_repr(c.t_first, b2));
        return 1;
    }
    for (i = 0; i < X_COUNT; i++) {
        if (i != X_ZETA_REF && !isfinite(c.X[i])) {
            char b[32];
            snprintf(err, en, "the controller's state holds a non-finite estimate X[%d] = %s",
                     i, py_repr(c.X[i], b));
            return 1;
        }
    }
    if (done && build(inst, err, en)) return 1;  /* from the saved parameters */
    if (done && c.started_sampling && !isfinite(c.t_first + c.k * m->P[P_TS])) {
        snprintf(err, en, "the controller's state has a sample time that is not finite");
        return 1;
    }
    m->core = c;
    m->setup_done = done;
    m->h_ok = NAN;
    return 0;
}

/* what both standards share and the FMI functions of the standard built (model_config.h's
 * FMU_LAYER, "fmu2.c" or "fmu3.c"), in this translation unit: see fmu_model.h (symbols) */
#include "fmu_core.c"
#include FMU_LAYER
