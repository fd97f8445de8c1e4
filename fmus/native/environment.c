/* The three environments in C: the contact laws of fmus/environment/contact.py (rigid
 * Kelvin-Voigt, Hunt-Crossley, layered), friction, the blade's cutting force and the groove
 * it leaves, behind the FMU behaviour of fmus/environment/slave_base.py.
 *
 * contact.py is the reference: every expression here is written in the same order of
 * operations (compiled with -ffp-contract=off), so that the native FMU reproduces the
 * PythonFMU one to round-off; tests/test_native_fmus.py holds them together. ENV_LAW (from
 * model_config.h) picks the law: 0 rigid, 1 deformable (Hunt-Crossley), 2 nonuniform.
 *
 * Outputs are direct feedthrough: they are computed lazily from the current inputs and the
 * groove when an importer reads them, cached per input set and state version.
 */
#include "fmu2.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef ENV_LAW
#error "model_config.h must define ENV_LAW (0 rigid, 1 deformable, 2 nonuniform)"
#endif
#define HAS_BLADE (ENV_LAW != 0)

typedef struct {
    double x0, y0, tx, ty, nx, ny;
    double k_lin, b_lin;                       /* LinearLaw */
    double k, n, alpha;                        /* HuntCrossleyLaw (k: layer's for layered) */
    double k_object, h_layer, H_body, crush;   /* LayeredLaw */
    double amp, wavelength, phase;             /* StiffnessProfile */
    double mu, v_reg;
    double toughness, cut_ratio, blade_h, blade_L;
    double s_min, s_max, ds;
    int nodes;
} Params;

typedef struct {
    double gap, normal_x, normal_y, stiffness, damping, friction_coefficient, cutting_force;
    double force_x, force_y, force_normal;
    int in_contact;
    double penetration, force_tangential, surface_position, groove_depth, gap_slope;
} Report;

/* the part of the model saved in the FMU state, besides the groove arrays */
typedef struct {
    int32_t setup_done, nodes;
    double s_last, area, r_last[2];
} Core;

struct Model {
    Params p;
    Core core;
    double *groove, *cut;       /* nodes each, once set up (blade environments) */
    uint64_t version;           /* bumped whenever what the outputs depend on changes */
    int have_key;
    double key[4];
    uint64_t key_version;
    int have_bad;
    double bad_key[4];
    double bad_value;
};

/* ------------------------------------------------------------------ parameter checks */
/* contact.py's _check: "<name> = <repr> <unit>: it must be <rule>" */
static int check(char *err, size_t n, const char *name, double v, const char *unit,
                 const char *rule, int ok) {
    char b[32];
    if (isfinite(v) && ok) return 0;
    snprintf(err, n, "parameter %s = %s %s: it must be %s", name, py_repr(v, b), unit, rule);
    return 1;
}
#define POSITIVE(name, v, unit) check(err, en, name, v, unit, "a finite number > 0", (v) > 0.0)
#define NONNEGATIVE(name, v, unit) \
    check(err, en, name, v, unit, "a finite number >= 0", (v) >= 0.0)
#define FINITE(name, v, unit) check(err, en, name, v, unit, "finite", 1)

#define V(name) (inst->v[VR_##name])

#if HAS_BLADE
static int hertz(char *err, size_t en, const char *name, double E, double R, double nu,
                 double *k) {
    if (POSITIVE(name, E, "Pa") || POSITIVE("indenter_radius", R, "m") ||
        check(err, en, "poisson_ratio", nu, "", "in [0, 0.5]", 0.0 <= nu && nu <= 0.5))
        return 1;
    *k = 4.0 / 3.0 * E / (1.0 - nu * nu) * sqrt(R);
    return 0;
}

static int blade_grid(const Instance *inst, Params *p, char *err, size_t en) {
    char a[32], b[32];
    double nodes = V(groove_nodes);
    p->toughness = V(fracture_toughness);
    p->cut_ratio = V(cut_ratio);
    p->blade_h = V(blade_height);
    p->blade_L = V(blade_length);
    if (NONNEGATIVE("fracture_toughness", p->toughness, "J/m2") ||
        check(err, en, "cut_ratio", p->cut_ratio, "", "in [0, 1]",
              0.0 <= p->cut_ratio && p->cut_ratio <= 1.0) ||
        POSITIVE("blade_height", p->blade_h, "m") || POSITIVE("blade_length", p->blade_L, "m"))
        return 1;
    p->s_min = V(groove_s_min);
    p->s_max = V(groove_s_max);
    if (FINITE("groove_s_min", p->s_min, "m") || FINITE("groove_s_max", p->s_max, "m"))
        return 1;
    if (!(p->s_max > p->s_min)) {
        snprintf(err, en, "parameter groove_s_max = %s m must exceed groove_s_min = %s m",
                 py_repr(p->s_max, a), py_repr(p->s_min, b));
        return 1;
    }
    if (!(nodes >= 2.0 && nodes <= 1000000.0)) {
        snprintf(err, en, "parameter groove_nodes = %d: it must be an integer in [2, 1000000]",
                 (int)nodes);
        return 1;
    }
    p->nodes = (int)nodes;
    p->ds = (p->s_max - p->s_min) / (p->nodes - 1);
    return 0;
}
#endif

static int surface(const Instance *inst, Params *p, char *err, size_t en) {
    double a;
    p->x0 = V(surface_x);
    p->y0 = V(surface_y);
    a = V(surface_angle);
    if (FINITE("surface_x", p->x0, "m") || FINITE("surface_y", p->y0, "m") ||
        FINITE("surface_angle", a, "rad"))
        return 1;
    p->tx = cos(a);
    p->ty = sin(a);
    p->nx = 0.0 - sin(a);
    p->ny = cos(a);
    return 0;
}

/* contact.py's rigid_params / deformable_params / nonuniform_params, checks in the order
 * Python evaluates them (a call's arguments before the call) */
static int build_params(const Instance *inst, Params *p, char *err, size_t en) {
    memset(p, 0, sizeof *p);
#if ENV_LAW == 0
    if (surface(inst, p, err, en)) return 1;
    {
        double k = V(k_contact), z = V(damping_ratio), m = V(contact_mass);
        if (POSITIVE("k_contact", k, "N/m") || NONNEGATIVE("damping_ratio", z, "") ||
            POSITIVE("contact_mass", m, "kg"))
            return 1;
        p->k_lin = k;
        p->b_lin = 2.0 * z * sqrt(k * m);
    }
#elif ENV_LAW == 1
    if (hertz(err, en, "youngs_modulus", V(youngs_modulus), V(indenter_radius),
              V(poisson_ratio), &p->k) ||
        blade_grid(inst, p, err, en))
        return 1;
#else
    {
        double k1, k2, h, H;
        if (hertz(err, en, "layer_modulus", V(layer_modulus), V(indenter_radius),
                  V(poisson_ratio), &k1) ||
            hertz(err, en, "object_modulus", V(object_modulus), V(indenter_radius),
                  V(poisson_ratio), &k2))
            return 1;
        p->amp = V(profile_amplitude);
        p->wavelength = V(profile_wavelength);
        p->phase = V(profile_phase);
        if (check(err, en, "profile_amplitude", p->amp, "", "in (-1, 1)", fabs(p->amp) < 1.0) ||
            POSITIVE("profile_wavelength", p->wavelength, "m") ||
            FINITE("profile_phase", p->phase, "rad"))
            return 1;
        if (POSITIVE("layer stiffness k_layer", k1, "N/m^n") ||
            POSITIVE("object stiffness k_object", k2, "N/m^n"))
            return 1;
        H = V(body_thickness);
        h = V(layer_thickness);
        if (POSITIVE("body_thickness", H, "m") || NONNEGATIVE("layer_thickness", h, "m"))
            return 1;
        if (h >= H) {
            char b1[32], b2[32];
            snprintf(err, en, "parameter layer_thickness = %s m is not less than "
                     "body_thickness = %s m: the layer must be thinner than the body it lies "
                     "on", py_repr(h, b1), py_repr(H, b2));
            return 1;
        }
        p->crush = V(crush_strain);
        if (check(err, en, "crush_strain", p->crush, "", "in (0, 1]",
                  0.0 < p->crush && p->crush <= 1.0))
            return 1;
        p->k = k1;
        p->k_object = k2;
        p->h_layer = h;
        p->H_body = H;
        p->n = 1.5;
        p->alpha = V(hc_alpha);
        if (NONNEGATIVE("hc_alpha", p->alpha, "s/m")) return 1;
        if (blade_grid(inst, p, err, en)) return 1;
    }
#endif
#if ENV_LAW != 0
    if (surface(inst, p, err, en)) return 1;
#endif
#if ENV_LAW == 0
    if (POSITIVE("k_contact", p->k_lin, "N/m") ||
        NONNEGATIVE("contact damping", p->b_lin, "N.s/m"))
        return 1;
#elif ENV_LAW == 1
    p->n = 1.5;
    p->alpha = V(hc_alpha);
    if (POSITIVE("Hunt-Crossley stiffness k", p->k, "N/m^n") ||
        NONNEGATIVE("hc_alpha", p->alpha, "s/m"))
        return 1;
#endif
    p->mu = V(mu);
    p->v_reg = V(v_reg);
    if (NONNEGATIVE("mu", p->mu, "") || POSITIVE("v_reg", p->v_reg, "m/s")) return 1;
#if HAS_BLADE
    if (p->blade_L < p->ds) {
        char b1[32];
        snprintf(err, en, "parameter blade_length = %s m is shorter than the groove grid "
                 "spacing %.3g m: refine the grid or lengthen the blade",
                 py_repr(p->blade_L, b1), p->ds);
        return 1;
    }
#endif
    return 0;
}

/* ------------------------------------------------------------------ laws */
/* Python's min/max builtins: the first argument unless the second is strictly better */
static double py_min(double a, double b) { return b < a ? b : a; }
static double py_max(double a, double b) { return b > a ? b : a; }
/* numpy's minimum/maximum: NaN propagates */
static double np_min(double a, double b) { return (a != a || b != b) ? NAN : (a < b ? a : b); }
static double np_max(double a, double b) { return (a != a || b != b) ? NAN : (a > b ? a : b); }

static void elastic(const Params *p, double delta, double s, double groove, double *f,
                    double *k) {
#if ENV_LAW == 0
    (void)s; (void)groove;
    *f = p->k_lin * delta;
    *k = p->k_lin;
#elif ENV_LAW == 1
    double q;
    (void)s; (void)groove;
    if (delta <= 0.0) {
        *f = 0.0;
        *k = p->n == 1.0 ? p->k : 0.0;
        return;
    }
    q = p->k * pow(delta, p->n - 1.0);
    *f = q * delta;
    *k = p->n * q;
#else
    double n = p->n, k2, H, g, H_loc, h_loc, w1, w2, eps_h, c, delta_crush, q, d2;
    k2 = p->k_object * (p->amp == 0.0 ? 1.0
                        : 1.0 + p->amp * sin(2.0 * M_PI * s / p->wavelength + p->phase));
    H = p->H_body;
    g = py_min(py_max(groove, 0.0), 0.9 * H);
    H_loc = H - g;
    h_loc = py_max(p->h_layer - g, 0.0);
    if (delta <= 0.0) {
        *f = 0.0;
        if (n == 1.0) {
            double w = h_loc / H_loc;
            *k = pow(w * pow(p->k, -1.0 / n) + (1.0 - w) * pow(k2, -1.0 / n), -n);
        } else {
            *k = 0.0;
        }
        return;
    }
    w1 = h_loc / H_loc;
    if (w1 == 0.0) {
        q = k2 * pow(delta, n - 1.0);
        *f = q * delta;
        *k = n * q;
        return;
    }
    w2 = 1.0 - w1;
    eps_h = p->crush * h_loc;
    c = w1 * pow(p->k, -1.0 / n) + w2 * pow(k2, -1.0 / n);
    delta_crush = c * pow(p->k, 1.0 / n) * p->crush * H_loc;
    if (delta <= delta_crush) {
        double ks = pow(c, -n);
        q = ks * pow(delta, n - 1.0);
        *f = q * delta;
        *k = n * q;
        return;
    }
    d2 = (delta - eps_h) / w2;
    q = k2 * pow(d2, n - 1.0);
    *f = q * d2;
    *k = n * q / w2;
#endif
}

static double damping_of(const Params *p, double f_el) {
#if ENV_LAW == 0
    (void)f_el;
    return p->b_lin;
#else
    return 1.5 * p->alpha * f_el;
#endif
}

static double groove_at(const Params *p, const double *groove, double s) {
    double u, f;
    int i;
    if (!HAS_BLADE || !groove) return 0.0;
    u = (s - p->s_min) / p->ds;
    if (!(0.0 <= u && u <= p->nodes - 1)) return 0.0;
    i = (int)u;
    if (i > p->nodes - 2) i = p->nodes - 2;
    f = u - i;
    return groove[i] * (1.0 - f) + groove[i + 1] * f;
}

/* contact.py's _gap_slope(): d gap / d s at the fixed height h, by a central difference */
#define GAP_SLOPE_STEP 1e-6
static double gap_slope(const Params *p, const double *groove, double h, double s, double k) {
#if ENV_LAW == 0
    (void)p; (void)groove; (void)h; (void)s; (void)k;
    return 0.0;  /* no blade, a uniform law: exactly 0 */
#else
    double e = GAP_SLOPE_STEP, ga, gb, fa, fb, dk;
    ga = groove_at(p, groove, s - e);
    gb = groove_at(p, groove, s + e);
    if (!(k > 0.0)) return (gb - ga) / (2.0 * e);
    elastic(p, -(h + ga), s - e, ga, &fa, &dk);
    elastic(p, -(h + gb), s + e, gb, &fb, &dk);
    return -(fb - fa) / (2.0 * e * k);
#endif
}

/* contact.py's evaluate() */
static void evaluate(const Params *p, const double *groove, double x, double y, double vx,
                     double vy, Report *r) {
    double dx = x - p->x0, dy = y - p->y0, s, g, h_loc, mu = p->mu;
    double delta, f_el, k, b, delta_dot, fn, vt, ft, f_cut = 0.0;
    s = p->tx * dx + p->ty * dy;
    g = groove_at(p, groove, s);
    h_loc = p->nx * dx + p->ny * dy + g;
    memset(r, 0, sizeof *r);
    r->normal_x = p->nx;
    r->normal_y = p->ny;
    r->friction_coefficient = mu;
    r->surface_position = s;
    r->groove_depth = g;
    if (h_loc > 0.0) {
        double f0;
        elastic(p, 0.0, s, g, &f0, &r->stiffness);
        r->gap = h_loc;
        r->damping = damping_of(p, 0.0);
        r->gap_slope = gap_slope(p, groove, h_loc - g, s, 0.0);
        return;
    }
    delta = -h_loc;
    elastic(p, delta, s, g, &f_el, &k);
    b = damping_of(p, f_el);
    delta_dot = -(p->nx * vx + p->ny * vy);
    fn = f_el + b * delta_dot;
    if (fn <= 0.0) fn = 0.0;
#if HAS_BLADE
    if (delta > 0.0)
        f_cut = p->toughness * py_min(p->cut_ratio * delta, py_max(p->blade_h - g, 0.0));
#endif
    vt = p->tx * vx + p->ty * vy;
    ft = 0.0 - (mu * fn + f_cut) * tanh(vt / p->v_reg);
    r->gap = k > 0.0 ? -f_el / k : h_loc;
    r->stiffness = k;
    r->damping = b;
    r->cutting_force = f_cut;
    r->force_x = p->nx * fn + p->tx * ft;
    r->force_y = p->ny * fn + p->ty * ft;
    r->force_normal = fn;
    r->in_contact = 1;
    r->penetration = delta;
    r->force_tangential = ft;
    r->gap_slope = gap_slope(p, groove, h_loc - g, s, k);
}

#if HAS_BLADE
/* numpy's pairwise summation (what gain.sum() does) */
static double pairwise_sum(const double *a, long n) {
    long i;
    if (n < 8) {
        double res = -0.0;
        for (i = 0; i < n; i++) res += a[i];
        return res;
    } else if (n <= 128) {
        double r[8], res;
        int j;
        for (j = 0; j < 8; j++) r[j] = a[j];
        for (i = 8; i < n - (n % 8); i += 8)
            for (j = 0; j < 8; j++) r[j] += a[i + j];
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; i++) res += a[i];
        return res;
    } else {
        long n2 = n / 2;
        n2 -= n2 % 8;
        return pairwise_sum(a, n2) + pairwise_sum(a + n2, n - n2);
    }
}

/* a double index clamped into [lo, hi] before the conversion (huge inputs stay defined) */
static long clamp_index(double u, long lo, long hi) {
    if (!(u >= (double)lo)) return lo;
    if (u > (double)hi) return hi;
    return (long)u;
}

/* contact.py's advance_state() */
static void advance_state(const Params *p, Core *st, double *groove, double *cut,
                          const double r0[2], const double r1[2]) {
    double s0, h0, s1, h1, lo, hi, ds = p->ds, L = p->blade_L, phi = p->cut_ratio;
    long N = p->nodes, i0, i1, j0, j1, i;
    s0 = p->tx * (r0[0] - p->x0) + p->ty * (r0[1] - p->y0);
    h0 = p->nx * (r0[0] - p->x0) + p->ny * (r0[1] - p->y0);
    s1 = p->tx * (r1[0] - p->x0) + p->ty * (r1[1] - p->y0);
    h1 = p->nx * (r1[0] - p->x0) + p->ny * (r1[1] - p->y0);
    if (s0 < s1) { lo = s0; hi = s1; } else { lo = s1; hi = s0; }
    if (s1 != s0 && phi > 0.0) {
        i0 = clamp_index(ceil((lo - p->s_min) / ds - 1e-9), 0, N);
        i1 = clamp_index(floor((hi - p->s_min) / ds + 1e-9), -1, N - 1);
        if (i1 - i0 < 4) {
            double H = p->blade_h, rate = (h1 - h0) / (s1 - s0);
            for (i = i0; i <= i1; i++) {
                double g = groove[i];
                double delta = -(h0 + rate * (p->s_min + i * ds - s0) + g);
                if (delta > 0.0) {
                    double nw = g + py_min(phi * delta, py_max(H - g, 0.0));
                    double old = cut[i];
                    if (nw > old) {
                        double cell = (i == 0 || i == N - 1) ? 0.5 * ds : ds;
                        cut[i] = nw;
                        st->area += cell * (nw - old);
                    }
                }
            }
        } else {
            long m = i1 - i0 + 1;
            double *gain = (double *)malloc((size_t)m * sizeof *gain);
            if (gain) {
                for (i = i0; i <= i1; i++) {
                    double si = p->s_min + i * ds;
                    double hp = h0 + (h1 - h0) * (si - s0) / (s1 - s0);
                    double g = groove[i];
                    double delta = np_max(-(hp + g), 0.0);
                    double nw = g + np_min(phi * delta, np_max(p->blade_h - g, 0.0));
                    double old = cut[i];
                    nw = np_max(old, nw);
                    gain[i - i0] = nw - old;
                    if (i == 0 || i == N - 1) gain[i - i0] *= 0.5;
                    cut[i] = nw;
                }
                st->area += ds * pairwise_sum(gain, m);
                free(gain);
            }
        }
    }
    if (st->s_last == st->s_last) {
        lo = py_min(lo, st->s_last);
        hi = py_max(hi, st->s_last);
    }
    j0 = clamp_index(floor((lo - L - p->s_min) / ds), 0, N);
    j1 = clamp_index(ceil((hi + L - p->s_min) / ds), -1, N - 1) + 1;
    for (i = j0; i < j1; i++) {
        /* np.linspace(s_min, s_max, nodes) / L: i * step + s_min, the last node s_max */
        double pos = (i == N - 1) ? p->s_max : (double)i * ds + p->s_min;
        double w = fabs(pos / L - s1 / L);
        w = np_min(w, 1.0);
        w *= cut[i];
        groove[i] = np_max(groove[i], w);
    }
    st->s_last = s1;
}
#endif

/* ------------------------------------------------------------------ outputs */
static void write_report(const Report *r, double *v, double cut_area, double x, double y) {
    v[VR_gap] = r->gap;
    v[VR_normal_x] = r->normal_x;
    v[VR_normal_y] = r->normal_y;
    v[VR_stiffness] = r->stiffness;
    v[VR_damping] = r->damping;
    v[VR_friction_coefficient] = r->friction_coefficient;
    v[VR_cutting_force] = r->cutting_force;
    v[VR_force_x] = r->force_x;
    v[VR_force_y] = r->force_y;
    v[VR_force_normal] = r->force_normal;
    v[VR_in_contact] = r->in_contact ? 1.0 : 0.0;
    v[VR_penetration] = r->penetration;
    v[VR_force_tangential] = r->force_tangential;
    v[VR_surface_position] = r->surface_position;
    v[VR_groove_depth] = r->groove_depth;
    v[VR_cut_area] = cut_area;
#ifdef VR_law_x
    v[VR_law_x] = x;  /* the tip the law refers to (port contract: law_x, law_y) */
    v[VR_law_y] = y;
#else
    (void)x; (void)y;
#endif
#ifdef VR_gap_slope
    v[VR_gap_slope] = r->gap_slope;
#endif
}

/* The report for the current inputs into out[] (a copy of inst->v). Returns 0 if it was
 * computed, 1 if the inputs are not finite or the parameters are bad (logged once per input
 * set; out[] unchanged). */
static int compute(Instance *inst, double *out) {
    Model *m = inst->model;
    double u[4] = {V(tip_x), V(tip_y), V(tip_vx), V(tip_vy)};
    static const char *const names[4] = {"tip_x", "tip_y", "tip_vx", "tip_vy"};
    Report r;
    int i;
    if (!(isfinite(u[0]) && isfinite(u[1]) && isfinite(u[2]) && isfinite(u[3]))) {
        if (!m->have_bad || memcmp(u, m->bad_key, sizeof u) != 0) {
            char msg[256], b[32];
            size_t used = 0;
            msg[0] = 0;
            for (i = 0; i < 4; i++)
                if (!isfinite(u[i]))
                    used += (size_t)snprintf(msg + used, sizeof msg - used, "%s%s = %s",
                                             used ? ", " : "", names[i], py_repr(u[i], b));
            fmu_error(inst, "input %s is not finite; outputs keep their last valid values",
                      msg);
            memcpy(m->bad_key, u, sizeof u);
            m->have_bad = 1;
        }
        return 1;
    }
    if (m->core.setup_done) {
        evaluate(&m->p, m->groove, u[0], u[1], u[2], u[3], &r);
        write_report(&r, out, m->core.area, u[0], u[1]);
    } else {  /* initialisation mode: the parameters may still change */
        Params p;
        char err[400];
        err[0] = 0;
        if (build_params(inst, &p, err, sizeof err)) {
            if (!m->have_bad || memcmp(u, m->bad_key, sizeof u) != 0) {
                char bx[32], by[32];
                fmu_error(inst, "outputs for tip (%s, %s) failed: %s", py_repr(u[0], bx),
                          py_repr(u[1], by), err);
                memcpy(m->bad_key, u, sizeof u);
                m->have_bad = 1;
            }
            return 1;
        }
        evaluate(&p, NULL, u[0], u[1], u[2], u[3], &r);
        write_report(&r, out, 0.0, u[0], u[1]);
    }
    m->have_bad = 0;  /* a bad input set seen again later is logged again */
    return 0;
}

static int first_nonfinite_output(const double *v) {
    int vr;
    for (vr = 0; vr < N_VARS; vr++)
        if (VARS[vr].type == T_REAL && VARS[vr].causality == C_OUTPUT && !isfinite(v[vr]))
            return vr;
    return -1;
}

/* Refresh the outputs if the inputs or the state changed. Returns the value reference of
 * the first output that came out non-finite (its value in m->bad_value; the outputs then
 * keep their last valid values), or -1. */
static int refresh(Instance *inst) {
    Model *m = inst->model;
    double u[4] = {V(tip_x), V(tip_y), V(tip_vx), V(tip_vy)};
    double out[N_VARS];
    int bad;
    if (m->have_key && m->key_version == m->version && memcmp(u, m->key, sizeof u) == 0)
        return -1;
    memcpy(out, inst->v, sizeof out);
    if (compute(inst, out) != 0) return -1;
    bad = first_nonfinite_output(out);
    if (bad >= 0) {
        m->bad_value = out[bad];
        m->have_key = 0;
        return bad;
    }
    memcpy(inst->v, out, sizeof out);
    memcpy(m->key, u, sizeof u);
    m->key_version = m->version;
    m->have_key = 1;
    return -1;
}

/* ------------------------------------------------------------------ hooks */
int model_new(Instance *inst) {
    Model *m = (Model *)calloc(1, sizeof *m);
    if (!m) return 1;
    m->core.s_last = NAN;
    inst->model = m;
    /* SlaveBase's report before any valid one: apart, normal +y, no force */
    inst->v[VR_normal_y] = 1.0;
    return 0;
}

void model_free(Instance *inst) {
    Model *m = inst->model;
    if (!m) return;
    free(m->groove);
    free(m->cut);
    free(m);
    inst->model = NULL;
}

void model_changed(Instance *inst, int causality) {
    (void)causality;
    inst->model->version++;
}

int model_setup(Instance *inst, char *err, size_t n) {
    Model *m = inst->model;
    if (build_params(inst, &m->p, err, n)) return 1;
    free(m->groove);
    free(m->cut);
    m->groove = m->cut = NULL;
    m->core.nodes = 0;
#if HAS_BLADE
    m->groove = (double *)calloc((size_t)m->p.nodes, sizeof(double));
    m->cut = (double *)calloc((size_t)m->p.nodes, sizeof(double));
    if (!m->groove || !m->cut) {
        snprintf(err, n, "out of memory for a groove of %d nodes", m->p.nodes);
        return 1;
    }
    m->core.nodes = m->p.nodes;
#endif
    m->core.s_last = NAN;
    m->core.area = 0.0;
    m->core.r_last[0] = V(tip_x);
    m->core.r_last[1] = V(tip_y);
    m->core.setup_done = 1;
    m->version++;
    return 0;
}

void model_outputs(Instance *inst) {
    refresh(inst);
}

fmi2Status model_step(Instance *inst, double t, double h) {
    Model *m = inst->model;
    double r_now[2] = {V(tip_x), V(tip_y)};
    int bad;
    (void)t; (void)h;
#if HAS_BLADE
    advance_state(&m->p, &m->core, m->groove, m->cut, m->core.r_last, r_now);
#endif
    m->core.r_last[0] = r_now[0];
    m->core.r_last[1] = r_now[1];
    m->version++;
    bad = refresh(inst);
    if (bad >= 0) {
        char b[32];
        fmu_error(inst, "output %s = %s is not finite; it must be a finite number",
                  VARS[bad].name, py_repr(m->bad_value, b));
        return fmi2Error;
    }
    return fmi2OK;
}

size_t model_state_size(const Instance *inst) {
    const Model *m = inst->model;
    return sizeof(Core) + 2 * (size_t)m->core.nodes * sizeof(double);
}

void model_state_save(const Instance *inst, unsigned char *out) {
    const Model *m = inst->model;
    size_t a = (size_t)m->core.nodes * sizeof(double);
    memcpy(out, &m->core, sizeof(Core));
    if (a) {
        memcpy(out + sizeof(Core), m->groove, a);
        memcpy(out + sizeof(Core) + a, m->cut, a);
    }
}

int model_state_load(Instance *inst, const unsigned char *in, size_t n, char *err, size_t en) {
    /* inst->v holds the saved instance's variables already (fmu2.c), its parameters too */
    Model *m = inst->model;
    Core c;
    size_t a;
    if (n < sizeof c) {
        snprintf(err, en, "the environment's part of the state is too short");
        return 1;
    }
    memcpy(&c, in, sizeof c);
    a = (size_t)(c.nodes > 0 ? c.nodes : 0) * sizeof(double);
    if (n != sizeof c + 2 * a) {
        snprintf(err, en, "the state's groove has %d nodes but %zu bytes", (int)c.nodes, n);
        return 1;
    }
    if (c.setup_done) {
        Params p;
        if (build_params(inst, &p, err, en)) return 1;
        if ((HAS_BLADE ? p.nodes : 0) != c.nodes) {
            snprintf(err, en, "the state's groove has %d nodes, its parameters %d",
                     (int)c.nodes, p.nodes);
            return 1;
        }
        m->p = p;
    }
    if (c.nodes != m->core.nodes) {
        double *g = NULL, *k = NULL;
        if (a) {
            g = (double *)malloc(a);
            k = (double *)malloc(a);
            if (!g || !k) {
                free(g);
                free(k);
                snprintf(err, en, "out of memory for a groove of %d nodes", (int)c.nodes);
                return 1;
            }
        }
        free(m->groove);
        free(m->cut);
        m->groove = g;
        m->cut = k;
    }
    if (a) {
        memcpy(m->groove, in + sizeof c, a);
        memcpy(m->cut, in + sizeof c + a, a);
    }
    m->core = c;
    m->version++;
    m->have_key = 0;
    return 0;
}
