/* The three environment FMUs in C: the FMU behaviour of fmus/environment/slave_base.py
 * (variables, parameter checks with contact.py's messages, lazy direct-feedthrough outputs,
 * the groove as FMU state) around the contact laws of fmus/environment/csrc/contact.c,
 * which the PythonFMU build runs too (through ctypes). Included here, so the FMU's sources
 * are this file, contact.c and the FMI layer (fmu2.c or fmu3.c, with fmu_core.c);
 * tests/builders/test_native_fmus.py holds the two builds together. ENV_LAW (from model_config.h) picks the variables and the law:
 * 0 rigid (LinearLaw), 1 deformable (Hunt-Crossley), 2 nonuniform (layered).
 *
 * Outputs are direct feedthrough: they are computed lazily from the current inputs and the
 * groove when an importer reads them, cached per input set and state version.
 */
#include "fmu_model.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "contact.c"
#include "params_check.h"  /* (fmu_core.c includes it too: one definition) */

#ifndef ENV_LAW
#error "model_config.h must define ENV_LAW (0 rigid, 1 deformable, 2 nonuniform)"
#endif
#define HAS_BLADE (ENV_LAW != 0)

typedef ContactParams Params;
typedef ContactReport Report;

/* the part of the model saved in the FMU state, besides the groove arrays */
typedef struct {
    int32_t setup_done, nodes;
    ContactCut cut;             /* s_last, area */
    double r_last[2];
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

/* ------------------------------------------------------------------ parameters */
/* Each parameter's own rule was checked before model_setup (params_check.h, generated from
 * fmus/environment/parameters.py); here only what contact.py derives from them is checked,
 * with its messages: "parameter <what> = <repr> <unit>: it must be <rule>" */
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

#define V(name) (inst->v[VR_##name])

#if HAS_BLADE
static void blade_grid(const Instance *inst, Params *p) {
    p->toughness = V(fracture_toughness);
    p->cut_ratio = V(cut_ratio);
    p->blade_h = V(blade_height);
    p->blade_L = V(blade_length);
    p->s_min = V(groove_s_min);
    p->s_max = V(groove_s_max);
    p->nodes = (int)V(groove_nodes);
    p->ds = contact_grid_spacing(p->s_min, p->s_max, p->nodes);
}
#endif

static void surface(const Instance *inst, Params *p) {
    double a = V(surface_angle);
    p->x0 = V(surface_x);
    p->y0 = V(surface_y);
    p->tx = fpm_cos(a);
    p->ty = fpm_sin(a);
    p->nx = 0.0 - fpm_sin(a);
    p->ny = fpm_cos(a);
}

/* contact.py's rigid_params / deformable_params / nonuniform_params: the derived checks in
 * the order Python evaluates them */
static int build_params(const Instance *inst, Params *p, char *err, size_t en) {
    memset(p, 0, sizeof *p);
    surface(inst, p);
#if ENV_LAW == 0
    p->k_lin = V(k_contact);
    p->law = CONTACT_LINEAR;
    p->b_lin = contact_critical_damping(V(k_contact), V(damping_ratio), V(contact_mass));
    if (NONNEGATIVE("contact damping", p->b_lin, "N.s/m")) return 1;
#elif ENV_LAW == 1
    p->law = CONTACT_HUNT_CROSSLEY;
    p->k = contact_hertz(V(youngs_modulus), V(indenter_radius), V(poisson_ratio));
    p->n = 1.5;
    p->alpha = V(hc_alpha);
    blade_grid(inst, p);
    if (POSITIVE("Hunt-Crossley stiffness k", p->k, "N/m^n")) return 1;
#else
    {
        double k1 = contact_hertz(V(layer_modulus), V(indenter_radius), V(poisson_ratio));
        double k2 = contact_hertz(V(object_modulus), V(indenter_radius), V(poisson_ratio));
        p->amp = V(profile_amplitude);
        p->wavelength = V(profile_wavelength);
        p->phase = V(profile_phase);
        if (POSITIVE("layer stiffness k_layer", k1, "N/m^n") ||
            POSITIVE("object stiffness k_object", k2, "N/m^n"))
            return 1;
        p->law = CONTACT_LAYERED;
        p->k = k1;
        p->k_object = k2;
        p->h_layer = V(layer_thickness);
        p->H_body = V(body_thickness);
        p->crush = V(crush_strain);
        p->n = 1.5;
        p->alpha = V(hc_alpha);
        blade_grid(inst, p);
    }
#endif
    p->mu = V(mu);
    p->v_reg = V(v_reg);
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

/* ------------------------------------------------------------------ outputs */
static void write_report(const Report *r, double *v, double cut_area) {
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
    v[VR_in_contact] = r->in_contact;
    v[VR_penetration] = r->penetration;
    v[VR_force_tangential] = r->force_tangential;
    v[VR_surface_position] = r->surface_position;
    v[VR_groove_depth] = r->groove_depth;
    v[VR_cut_area] = cut_area;
#ifdef VR_law_x
    v[VR_law_x] = r->law_x;  /* the tip the law refers to (port contract: law_x, law_y) */
    v[VR_law_y] = r->law_y;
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
        contact_evaluate(&m->p, m->groove, u[0], u[1], u[2], u[3], &r);
        write_report(&r, out, m->core.cut.area);
    } else {  /* initialisation mode: the parameters may still change */
        Params p;
        char err[400];
        int vr = first_nonfinite(inst, C_PARAMETER);
        err[0] = 0;
        /* the checks of the exit of initialisation mode, in its order (fmu_core.c) */
        if (vr >= 0) {
            char bv[32];
            snprintf(err, sizeof err, "parameter %s = %s is not finite; it must be a finite "
                     "number", VARS[vr].name, py_repr(inst->v[vr], bv));
        }
        if (err[0] || params_check(inst, err, sizeof err) ||
            build_params(inst, &p, err, sizeof err)) {
            if (!m->have_bad || memcmp(u, m->bad_key, sizeof u) != 0) {
                char bx[32], by[32];
                fmu_error(inst, "outputs for tip (%s, %s) failed: %s", py_repr(u[0], bx),
                          py_repr(u[1], by), err);
                memcpy(m->bad_key, u, sizeof u);
                m->have_bad = 1;
            }
            return 1;
        }
        contact_evaluate(&p, NULL, u[0], u[1], u[2], u[3], &r);
        write_report(&r, out, 0.0);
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
    m->core.cut.s_last = NAN;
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
    m->core.cut.s_last = NAN;
    m->core.cut.area = 0.0;
    m->core.r_last[0] = V(tip_x);
    m->core.r_last[1] = V(tip_y);
    m->core.setup_done = 1;
    m->version++;
    return 0;
}

void model_outputs(Instance *inst) {
    refresh(inst);
}

FmuStatus model_step(Instance *inst, double t, double h) {
    Model *m = inst->model;
    double r_now[2] = {V(tip_x), V(tip_y)};
    int bad;
    (void)t; (void)h;
    /* a failed allocation on a long path leaves that path uncut, as numpy would raise */
    if (contact_advance(&m->p, &m->core.cut, m->groove, m->cut, m->core.r_last[0],
                        m->core.r_last[1], r_now[0], r_now[1]) != 0) {
        fmu_error(inst, "out of memory cutting the groove over a long path");
        return FMU_ERROR;
    }
    m->core.r_last[0] = r_now[0];
    m->core.r_last[1] = r_now[1];
    m->version++;
    bad = refresh(inst);
    if (bad >= 0) {
        char b[32];
        fmu_error(inst, "output %s = %s is not finite; it must be a finite number",
                  VARS[bad].name, py_repr(m->bad_value, b));
        return FMU_ERROR;
    }
    return FMU_OK;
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
    /* inst->v holds the saved instance's variables already (fmu_core.c), its parameters too */
    Model *m = inst->model;
    Core c;
    size_t a;
    if (n < sizeof c) {
        snprintf(err, en, "the environment's part of the state is too short");
        return 1;
    }
    memcpy(&c, in, sizeof c);
    if ((c.setup_done != 0 && c.setup_done != 1) || (inst->initialised && !c.setup_done) ||
        c.nodes < 0 || (!c.setup_done && c.nodes != 0)) {
        snprintf(err, en, "the environment's state is not one an environment makes (set up "
                 "%d, %d groove nodes)", (int)c.setup_done, (int)c.nodes);
        return 1;
    }
    a = (size_t)c.nodes * sizeof(double);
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

/* what both standards share and the FMI functions of the standard built (model_config.h's
 * FMU_LAYER, "fmu2.c" or "fmu3.c"), in this translation unit: see fmu_model.h (symbols) */
#include "fmu_core.c"
#include FMU_LAYER
