/* The environments' contact laws in C: the twin of fmus/environment/contact.py (which stays
 * the readable reference and the test oracle), run by both builds: the PythonFMU slaves
 * through ctypes (fmus/environment/fast.py, compiled by fmus/common/clib.py), the native
 * FMUs by inclusion into fmus/environment/native/environment.c. No FMI in here: a parameter struct, the
 * groove arrays and a report.
 *
 * Laws (ContactParams.law): CONTACT_LINEAR (LinearLaw, the rigid surface's Kelvin-Voigt
 * penalty), CONTACT_HUNT_CROSSLEY (HuntCrossleyLaw, F = k delta^n (1 + 1.5 alpha delta_dot)),
 * CONTACT_LAYERED (LayeredLaw: a layer on an object in series until the layer is crushed, the
 * object's stiffness times 1 + amp sin(2 pi s / wavelength + phase)). A blade (nodes > 0)
 * adds the cutting force J_c * slit depth and the groove it leaves on a grid of `nodes`
 * points from s_min to s_max; nodes = 0: no blade, no groove.
 *
 * Every expression is written in the order of operations of contact.py (the C is compiled
 * with -ffp-contract=off, no fast-math; libm's pow/sin/tanh are what Python's floats call),
 * and Python's min/max and numpy's minimum/maximum/sum are mirrored where contact.py uses
 * them: the two agree bit for bit (tests/fmus/environment/test_environment_c_law.py).
 * Nothing here allocates but the rare long path of contact_advance (a path over 4 or more
 * grid nodes in one call, numpy's vectorised branch, whose pairwise sum needs the gains).
 */
/* Exported for ctypes when compiled alone (fmus/common/clib.py); static when a native
 * FMU's model file includes this file (fmu_model.h defines CSRC_API). */
#ifndef CSRC_API
#define CSRC_API
#endif
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "fpm_math.h"  /* sin, cos, ... of our own: the same bits on every platform */

enum { CONTACT_LINEAR = 0, CONTACT_HUNT_CROSSLEY = 1, CONTACT_LAYERED = 2 };

/* contact.EnvironmentParams, flattened. Units SI: m, rad, N/m^n, s/m, J/m^2. */
typedef struct {
    int law;                                   /* CONTACT_* */
    int nodes;                                 /* groove grid nodes; 0: no blade */
    double x0, y0, tx, ty, nx, ny;             /* Surface: point, tangent, outward normal */
    double k_lin, b_lin;                       /* LinearLaw: stiffness [N/m], damping [N.s/m] */
    double k, n, alpha;                        /* HuntCrossleyLaw; LayeredLaw: k = k_layer */
    double k_object, h_layer, H_body, crush;   /* LayeredLaw */
    double amp, wavelength, phase;             /* StiffnessProfile */
    double mu, v_reg;                          /* Friction */
    double toughness, cut_ratio, blade_h, blade_L;   /* Blade */
    double s_min, s_max, ds;                   /* GrooveGrid (ds = (s_max - s_min)/(nodes-1)) */
} ContactParams;

/* contact.ContactReport, field for field (in_contact 1.0 or 0.0) */
typedef struct {
    double gap, normal_x, normal_y, stiffness, damping, friction_coefficient, cutting_force;
    double force_x, force_y, force_normal, in_contact, penetration, force_tangential;
    double surface_position, groove_depth, law_x, law_y, gap_slope;
} ContactReport;

/* the scalars of contact.ContactState beside its groove and cut arrays */
typedef struct {
    double s_last;   /* [m] s of the tip at the end of the last advance (NaN before) */
    double area;     /* [m^2] trapezoid integral of cut */
} ContactCut;

/* sizes of the structs, for the ctypes mirror to check (0 params, 1 report, 2 cut) */
CSRC_API size_t contact_sizeof(int which) {
    return which == 0 ? sizeof(ContactParams) : which == 1 ? sizeof(ContactReport)
                                                            : sizeof(ContactCut);
}

/* ------------------------------------------------------------------ parameters */
/* hertz_coefficient: k of F = k delta^1.5, a sphere of radius R [m] on a half-space of
 * Young's modulus E [Pa] and Poisson ratio nu (Johnson 1985): k = (4/3) E/(1-nu^2) sqrt(R) */
CSRC_API double contact_hertz(double E, double R, double nu) {
    return 4.0 / 3.0 * E / (1.0 - nu * nu) * sqrt(R);
}

/* LinearLaw.critically_damped: b = 2 zeta sqrt(k m) on the tip mass m [kg] */
CSRC_API double contact_critical_damping(double k, double zeta, double m) {
    return 2.0 * zeta * sqrt(k * m);
}

/* GrooveGrid.ds */
CSRC_API double contact_grid_spacing(double s_min, double s_max, int nodes) {
    return (s_max - s_min) / (nodes - 1);
}

/* ------------------------------------------------------------------ laws */
/* Python's min/max builtins: the first argument unless the second is strictly better */
static double py_min(double a, double b) { return b < a ? b : a; }
static double py_max(double a, double b) { return b > a ? b : a; }
/* numpy's minimum/maximum: NaN propagates */
static double np_min(double a, double b) { return (a != a || b != b) ? NAN : (a < b ? a : b); }
static double np_max(double a, double b) { return (a != a || b != b) ? NAN : (a > b ? a : b); }

static const double CONTACT_PI = 3.141592653589793;  /* math.pi */

/* <Law>.elastic(delta, s, groove): F_el [N] and its tangent dF_el/ddelta [N/m] */
static void elastic(const ContactParams *p, double delta, double s, double groove, double *f,
                    double *k) {
    if (p->law == CONTACT_LINEAR) {
        *f = p->k_lin * delta;
        *k = p->k_lin;
    } else if (p->law == CONTACT_HUNT_CROSSLEY) {
        double q;
        if (delta <= 0.0) {
            *f = 0.0;
            *k = p->n == 1.0 ? p->k : 0.0;
            return;
        }
        q = p->k * fpm_pow(delta, p->n - 1.0);
        *f = q * delta;
        *k = p->n * q;
    } else {  /* LayeredLaw: the layer in series with the object until it is crushed */
        double n = p->n, k2, H, g, H_loc, h_loc, w1, w2, eps_h, c, delta_crush, q, d2;
        k2 = p->k_object * (p->amp == 0.0 ? 1.0
                            : 1.0 + p->amp * fpm_sin(2.0 * CONTACT_PI * s / p->wavelength + p->phase));
        H = p->H_body;
        g = py_min(py_max(groove, 0.0), 0.9 * H);   /* the groove removes the top */
        H_loc = H - g;
        h_loc = py_max(p->h_layer - g, 0.0);
        if (delta <= 0.0) {
            *f = 0.0;
            if (n == 1.0) {
                /* volatile: inside this branch the compiler knows n = 1 and would fold
                 * pow(x, -1.0) into 1.0 / x, which differs from pow in the last bit, and
                 * so from the numpy model (contact.py) this code must equal bit for bit */
                volatile double e_in = -1.0 / n, e_out = -n;
                double w = h_loc / H_loc;
                *k = fpm_pow(w * fpm_pow(p->k, e_in) + (1.0 - w) * fpm_pow(k2, e_in), e_out);
            } else {
                *k = 0.0;
            }
            return;
        }
        w1 = h_loc / H_loc;
        if (w1 == 0.0) {  /* the layer cut through: the object alone */
            q = k2 * fpm_pow(delta, n - 1.0);
            *f = q * delta;
            *k = n * q;
            return;
        }
        w2 = 1.0 - w1;
        eps_h = p->crush * h_loc;
        c = w1 * fpm_pow(p->k, -1.0 / n) + w2 * fpm_pow(k2, -1.0 / n);
        delta_crush = c * fpm_pow(p->k, 1.0 / n) * p->crush * H_loc;
        if (delta <= delta_crush) {  /* in series: K_s = c^-n */
            double ks = fpm_pow(c, -n);
            q = ks * fpm_pow(delta, n - 1.0);
            *f = q * delta;
            *k = n * q;
            return;
        }
        d2 = (delta - eps_h) / w2;  /* crushed: the object takes what is beyond eps_h */
        q = k2 * fpm_pow(d2, n - 1.0);
        *f = q * d2;
        *k = n * q / w2;
    }
}

/* <Law>.damping_of(F_el): dF/ddelta_dot [N.s/m] */
static double damping_of(const ContactParams *p, double f_el) {
    return p->law == CONTACT_LINEAR ? p->b_lin : 1.5 * p->alpha * f_el;
}

/* contact.groove_at: depth [m] at s, linear between nodes, 0 off the grid */
CSRC_API double contact_groove_at(const ContactParams *p, const double *groove, double s) {
    double u, f;
    int i;
    if (p->nodes <= 0 || !groove) return 0.0;
    u = (s - p->s_min) / p->ds;
    if (!(0.0 <= u && u <= p->nodes - 1)) return 0.0;
    i = (int)u;
    if (i > p->nodes - 2) i = p->nodes - 2;
    f = u - i;
    return groove[i] * (1.0 - f) + groove[i + 1] * f;
}

/* contact._gap_slope: d gap / d s at the fixed height h, by a central difference */
#define CONTACT_GAP_SLOPE_STEP 1e-6
static double gap_slope(const ContactParams *p, const double *groove, double h, double s,
                        double k) {
    double e = CONTACT_GAP_SLOPE_STEP, ga, gb, fa, fb, dk;
    if (p->nodes <= 0 && p->law != CONTACT_LAYERED)
        return 0.0;  /* no blade, a uniform law: exactly 0 */
    ga = contact_groove_at(p, groove, s - e);
    gb = contact_groove_at(p, groove, s + e);
    if (!(k > 0.0)) return (gb - ga) / (2.0 * e);
    elastic(p, -(h + ga), s - e, ga, &fa, &dk);
    elastic(p, -(h + gb), s + e, gb, &fb, &dk);
    return -(fb - fa) / (2.0 * e * k);
}

/* contact.evaluate: the report for the tip at (x, y) [m] moving at (vx, vy) [m/s] over the
 * groove `groove` (nodes doubles, or NULL: none cut). Reads, never changes, the groove. */
CSRC_API void contact_evaluate(const ContactParams *p, const double *groove, double x, double y,
                      double vx, double vy, ContactReport *r) {
    double dx = x - p->x0, dy = y - p->y0, s, g, h_loc, mu = p->mu;
    double delta, f_el, k, b, delta_dot, fn, vt, ft, f_cut = 0.0;
    s = p->tx * dx + p->ty * dy;
    g = contact_groove_at(p, groove, s);
    h_loc = p->nx * dx + p->ny * dy + g;
    r->normal_x = p->nx;
    r->normal_y = p->ny;
    r->friction_coefficient = mu;
    r->surface_position = s;
    r->groove_depth = g;
    r->law_x = x;
    r->law_y = y;
    if (h_loc > 0.0) {  /* apart: the law's tangent at first touch */
        double f0;
        elastic(p, 0.0, s, g, &f0, &r->stiffness);
        r->gap = h_loc;
        r->damping = damping_of(p, 0.0);
        r->cutting_force = r->force_x = r->force_y = r->force_normal = 0.0;
        r->in_contact = r->penetration = r->force_tangential = 0.0;
        r->gap_slope = gap_slope(p, groove, h_loc - g, s, 0.0);
        return;
    }
    delta = -h_loc;
    elastic(p, delta, s, g, &f_el, &k);
    b = damping_of(p, f_el);
    delta_dot = -(p->nx * vx + p->ny * vy);
    fn = f_el + b * delta_dot;
    if (fn <= 0.0) fn = 0.0;
    if (p->nodes > 0 && delta > 0.0)  /* Blade.cutting_force */
        f_cut = p->toughness * py_min(p->cut_ratio * delta, py_max(p->blade_h - g, 0.0));
    vt = p->tx * vx + p->ty * vy;
    ft = 0.0 - (mu * fn + f_cut) * fpm_tanh(vt / p->v_reg);
    r->gap = k > 0.0 ? -f_el / k : h_loc;
    r->stiffness = k;
    r->damping = b;
    r->cutting_force = f_cut;
    r->force_x = p->nx * fn + p->tx * ft;
    r->force_y = p->ny * fn + p->ty * ft;
    r->force_normal = fn;
    r->in_contact = 1.0;
    r->penetration = delta;
    r->force_tangential = ft;
    r->gap_slope = gap_slope(p, groove, h_loc - g, s, k);
}

/* ------------------------------------------------------------------ the groove */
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

/* contact.advance_state: cut the groove the blade leaves while the tip moves straight from
 * (x0, y0) to (x1, y1) [m]; groove and cut (nodes doubles each) and st change in place.
 * A no-op without a blade. Returns 0, or 1 if the long path's scratch could not be
 * allocated (the cut is then not deepened; the slits still open). */
CSRC_API int contact_advance(const ContactParams *p, ContactCut *st, double *groove, double *cut,
                    double x0, double y0, double x1, double y1) {
    double s0, h0, s1, h1, lo, hi, ds = p->ds, L = p->blade_L, phi = p->cut_ratio;
    long N = p->nodes, i0, i1, j0, j1, i;
    int rc = 0;
    if (N <= 0 || !groove || !cut) return 0;
    s0 = p->tx * (x0 - p->x0) + p->ty * (y0 - p->y0);
    h0 = p->nx * (x0 - p->x0) + p->ny * (y0 - p->y0);
    s1 = p->tx * (x1 - p->x0) + p->ty * (y1 - p->y0);
    h1 = p->nx * (x1 - p->x0) + p->ny * (y1 - p->y0);
    if (s0 < s1) { lo = s0; hi = s1; } else { lo = s1; hi = s0; }
    if (s1 != s0 && phi > 0.0) {
        i0 = clamp_index(ceil((lo - p->s_min) / ds - 1e-9), 0, N);
        i1 = clamp_index(floor((hi - p->s_min) / ds + 1e-9), -1, N - 1);
        if (i1 - i0 < 4) {  /* a 2 ms step passes 0-1 nodes */
            double H = p->blade_h, rate = (h1 - h0) / (s1 - s0);
            for (i = i0; i <= i1; i++) {
                double g = groove[i];
                double delta = -(h0 + rate * (p->s_min + i * ds - s0) + g);
                if (delta > 0.0) {
                    double nw = g + py_min(phi * delta, py_max(H - g, 0.0));
                    double old = cut[i];
                    if (nw > old) {
                        double cell = (i == 0 || i == N - 1) ? 0.5 * ds : ds;  /* trapezoid */
                        cut[i] = nw;
                        st->area += cell * (nw - old);
                    }
                }
            }
        } else {  /* numpy's vectorised branch, for long paths */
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
            } else {
                rc = 1;
            }
        }
    }
    /* open the slits within L of the path (or of the last end) in proportion to their
     * distance from the tip; every other node is fully open already */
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
    return rc;
}

/* ------------------------------------------------------------------ flat-buffer entry points */
/* The same two calls over one buffer of doubles, for ctypes (fmus/environment/fast.py): a
 * foreign call's cost grows with its arguments, and these are the PythonFMU slaves' hot path.
 * contact_evaluate_io: io[0..3] = x, y, vx, vy in; io[4..21] = the ContactReport out.
 * contact_advance_io: io[0..1] = s_last, area in and out; io[2..5] = x0, y0, x1, y1 in. */
CSRC_API void contact_evaluate_io(const ContactParams *p, const double *groove, double *io) {
    ContactReport r;
    contact_evaluate(p, groove, io[0], io[1], io[2], io[3], &r);
    memcpy(io + 4, &r, sizeof r);
    /* no -0 in the report (IEEE -0 + 0 = +0), as the FMI getters report it: the PythonFMU
     * slave hands these values to fmi2GetReal as they are */
    for (size_t i = 0; i < sizeof r / sizeof(double); i++) io[4 + i] += 0.0;
}

CSRC_API int contact_advance_io(const ContactParams *p, double *groove, double *cut, double *io) {
    ContactCut st;
    int rc;
    st.s_last = io[0];
    st.area = io[1];
    rc = contact_advance(p, &st, groove, cut, io[2], io[3], io[4], io[5]);
    io[0] = st.s_last;
    io[1] = st.area;
    return rc;
}
