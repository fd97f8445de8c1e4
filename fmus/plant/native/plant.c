/* The flexible manipulator in C: the FMU behaviour of fmus/plant/fpm_plant_slave.py and
 * the initialisation of fmus/plant/model.py (PlantParams checks, the beam layout of
 * beam.py, the masses and springs of dynamics.PlantModel, the initial pose by the inverse
 * kinematics of fmus/common/kinematics.py, the parameter block of fast.CStepper)
 * around the step of fmus/plant/csrc/plant_step.c, which the PythonFMU build runs too
 * (through ctypes). Included here, so the FMU's sources are this file, plant_step.c and
 * the FMI layer (fmu2.c or fmu3.c, with fmu_core.c).
 *
 * Not in C: the F/T sensor noise (numpy's Generator; off by default, refused here when on)
 * and contact_coupling = "force_hold" (the naive scheme, numpy only in the PythonFMU build
 * too): both are refused at initialisation with a message naming them.
 */
#include "fmu_model.h"

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "plant_step.c"
#include "initial_pose.c"

#define V(name) (inst->v[VR_##name])

typedef struct {
    long psize, ssize, wsize, oq, oqd, oqdd, oqm, oqdm, omaps, oout;
} Layout;

struct Model {
    double *P, *S, *W;
    Layout lay;
    int setup_done;
};

static const int OUT_VRS[NOUT] = {
    VR_theta1, VR_theta2, VR_theta3, VR_theta4, VR_tip_x, VR_tip_y, VR_tip_vx, VR_tip_vy,
    VR_ft_fx, VR_ft_fy, VR_ft_fz, VR_ft_mx, VR_ft_my, VR_ft_mz, VR_beam_deflection, VR_zeta,
    VR_contact_force_x, VR_contact_force_y, VR_closure_error, VR_energy, VR_chord_angle};

/* the slave's _params() (PlantParams.from_values), build_model, initial_state and
 * fast.CStepper: the C step's parameter and state blocks */
static int build(Instance *inst, char *err, size_t en) {
    Model *m = inst->model;
    double geo[5] = {V(L0), V(L1), V(L4), V(L9), V(L10)};
    double beam[5] = {V(L10), V(beam_E), V(beam_thickness), V(beam_width), V(beam_mass)};
    char b[32], b2[32], b3[32];
    int ns, nsub, npt;
    long lay[24];
    /* each parameter's own rule was checked before (params_check.h, generated from
     * fmus/plant/parameters.py); here: what the native build lacks, then the model */
    {
        const char *coupling = inst->s[VR_contact_coupling];
        if (strcmp(coupling, "impedance") != 0) {
            snprintf(err, en, "contact_coupling = 'force_hold' is not in the native build "
                     "(the naive scheme is numpy only); use the PythonFMU build for it");
            return 1;
        }
        if (V(noise_force) > 0.0 || V(noise_moment) > 0.0) {
            snprintf(err, en, "noise_force = %s N, noise_moment = %s N.m: the F/T sensor noise "
                     "(numpy's generator) is not in the native build; use the PythonFMU build "
                     "for it", py_repr(V(noise_force), b), py_repr(V(noise_moment), b3));
            return 1;
        }
    }
    ns = (int)V(n_s);
    if (ns > 200 || fpm_layout(ns, lay) != 0) {
        snprintf(err, en, "plant parameters: n_s = %d: the plant takes 1 to 200", ns);
        return 1;
    }
    nsub = ns + 1;
    npt = ns + 7;
    {
        double L = beam[0], E = beam[1], th = beam[2], wd = beam[3], mass = beam[4];
        double EI = E * (wd * fpm_pow(th, 3.0) / 12.0);
        double *seg = (double *)calloc((size_t)nsub, sizeof(double));
        double *P = (double *)calloc((size_t)lay[0], sizeof(double));
        double *S = (double *)calloc((size_t)lay[1], sizeof(double));
        double *W = (double *)calloc((size_t)lay[2], sizeof(double));
        double K, omega1, beta, rho = V(link_density), w = V(link_width), mj = V(joint_mass);
        double m1 = 0, f1 = 0, I1 = 0, m4 = 0, f4 = 0, I4 = 0, m9, I9, Ls[2], *mp, th0[4];
        int hencky = strcmp(inst->s[VR_layout], "hencky") == 0, k;
        long o;
        if (!seg || !P || !S || !W) {
            free(seg); free(P); free(S); free(W);
            snprintf(err, en, "out of memory");
            return 1;
        }
        /* beam.beam_layout */
        if (!hencky) {
            for (k = 0; k < nsub; k++) seg[k] = L / (ns + 1);
            K = EI * ns * (2 * ns + 1) / (2.0 * L * (ns + 1));
        } else {
            double l_e = L / ns;
            for (k = 0; k < nsub; k++) seg[k] = l_e;
            seg[0] = seg[nsub - 1] = 0.5 * l_e;
            K = EI / l_e * (1.0 - 1.0 / (4.0 * ns * ns));
        }
        /* dynamics.PlantModel: euler_bernoulli mode 1, stiffness-proportional damping */
        omega1 = fpm_pow(1.875104068711961, 2.0) * sqrt(EI / (mass * fpm_pow(L, 3.0)));
        beta = 2.0 * V(damping_ratio) / omega1;
        Ls[0] = geo[1];
        Ls[1] = geo[2];
        for (k = 0; k < 2; k++) {
            double Lk = Ls[k], mb = rho * Lk, mm = mb + mj;
            double c = (mb * 0.5 * Lk + mj * Lk) / mm;
            double I = mb * (Lk * Lk + w * w) / 12.0 + mb * fpm_pow(0.5 * Lk - c, 2.0)
                       + mj * fpm_pow(Lk - c, 2.0);
            if (k == 0) { m1 = mm; f1 = c / Lk; I1 = I; }
            else { m4 = mm; f4 = c / Lk; I4 = I; }
        }
        m9 = rho * geo[3] + V(sensor_mass);
        I9 = rho * geo[3] * (fpm_pow(geo[3], 2.0) + w * w) / 12.0 + V(sensor_inertia);
        /* fast.CStepper: header, then seg, m_pt, I_body, K, D */
        P[PR_NS] = ns;
        P[PR_NSUB] = V(substeps);
        P[PR_MAXSTEP] = V(max_step);
        P[PR_HOLD] = V(hold_arm) != 0.0;
        P[PR_GRAV] = (V(gravity_x) != 0.0 || V(gravity_y) != 0.0) ? 1.0 : 0.0;
        P[PR_L0] = geo[0]; P[PR_L1] = geo[1]; P[PR_L4] = geo[2]; P[PR_L9] = geo[3];
        P[PR_PSI] = V(psi); P[PR_F1] = f1; P[PR_F4] = f4;
        P[PR_ROTOR] = V(rotor_inertia); P[PR_VREG] = V(friction_velocity);
        P[PR_IW] = 1.0 / V(joint_friction_velocity); P[PR_BV] = V(joint_viscous);
        P[PR_TC] = V(joint_coulomb); P[PR_TAUMAX] = V(tau_max);
        P[PR_GX] = V(gravity_x); P[PR_GY] = V(gravity_y);
        {
            double cpr = V(encoder_ppr) * V(counts_per_pulse);
            P[PR_QS] = cpr > 0 ? 2.0 * M_PI / cpr : 0.0;
        }
        P[PR_L9SQ] = fpm_pow(geo[3], 2.0);
        o = PR_HDR;
        for (k = 0; k < nsub; k++) P[o++] = seg[k];
        P[o++] = m1; P[o++] = m4; P[o++] = m1; P[o++] = m4; P[o++] = m9;
        for (k = 0; k < nsub; k++) P[o++] = mass * seg[k] / L;
        P[o++] = 0.0;
        P[o++] = I1; P[o++] = I4; P[o++] = I1; P[o++] = I4; P[o++] = I9;
        for (k = 0; k < nsub; k++) {
            double ms = mass * seg[k] / L;
            P[o++] = ms * fpm_pow(seg[k], 2.0) / 12.0;
        }
        for (k = 0; k < ns; k++) P[o++] = K;
        for (k = 0; k < ns; k++) P[o++] = beta * K;
        (void)npt;
        /* dynamics.initial_state: initial_pose.c's fpm_initial_pose, which the PythonFMU
         * build runs too; out of reach, the UnreachablePose message of kinematics.py */
        {
            double x_T = V(tip_x0), y_T = V(tip_y0), z = V(zeta0), info[3];
            const double g5[5] = {geo[0], geo[1], geo[2], geo[3], V(psi)};
            int arm = fpm_initial_pose(g5, seg, nsub, x_T, y_T, z, th0, info);
            if (arm != 0) {
                double L1 = geo[1], L4 = geo[2];
                free(seg); free(P); free(S); free(W);
                snprintf(err, en, "initial tip pose tip_x0 = %s m, tip_y0 = %s m, zeta0 = %s "
                         "rad is not reachable: %s arm cannot reach (%.4f, %.4f) m: its base "
                         "is %.4f m away, but L1 = %.4f m and L4 = %.4f m reach only %.4f to "
                         "%.4f m", py_repr(x_T, b), py_repr(y_T, b2), py_repr(z, b3),
                         arm == 1 ? "right" : "left", info[0], info[1], info[2], L1, L4,
                         fabs(L1 - L4), L1 + L4);
                return 1;
            }
        }
        m->lay.psize = lay[0]; m->lay.ssize = lay[1]; m->lay.wsize = lay[2];
        m->lay.oq = lay[3]; m->lay.oqd = lay[4]; m->lay.oqdd = lay[5]; m->lay.oqm = lay[6];
        m->lay.oqdm = lay[7]; m->lay.omaps = lay[8]; m->lay.oout = lay[9];
        mp = S + m->lay.oq;
        for (k = 0; k < 4; k++) mp[k] = th0[k];
        free(seg);
        free(m->P); free(m->S); free(m->W);
        m->P = P; m->S = S; m->W = W;
    }
    return 0;
}

static void copy_outputs(Instance *inst) {
    const double *out = inst->model->S + inst->model->lay.oout;
    int i;
    for (i = 0; i < NOUT; i++) inst->v[OUT_VRS[i]] = out[i];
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
    free(m->P); free(m->S); free(m->W);
    free(m);
    inst->model = NULL;
}

void model_changed(Instance *inst, int causality) { (void)inst; (void)causality; }
void model_outputs(Instance *inst) { (void)inst; }

int model_setup(Instance *inst, char *err, size_t n) {
    Model *m = inst->model;
    if (build(inst, err, n)) return 1;
    m->setup_done = 1;
    fpm_outputs(m->P, m->S, m->W);  /* at rest, undeflected: the sensor without inertia */
    copy_outputs(inst);
    return 0;
}

FmuStatus model_step(Instance *inst, double t, double h) {
    Model *m = inst->model;
    double gap = V(gap), nx = V(normal_x), ny = V(normal_y), k = V(stiffness);
    double tau[4] = {V(tau1), V(tau2), V(tau3), V(tau4)};
    char b[7][32];
    int rc, i;
    (void)t;
    /* integrator.rebased_gap: the law moved from (law_x, law_y) to this step's start tip,
     * along the normal and, by the law's gap_slope, along the tangent (ny, -nx) */
    if (k > 0.0) {
        double dx = V(tip_x) - V(law_x), dy = V(tip_y) - V(law_y);
        if (!(dx == 0.0 && dy == 0.0)) {
            double norm = fpm_hypot(nx, ny);
            if (norm > 0.0)
                gap = gap + ((nx * dx + ny * dy) + V(gap_slope) * (ny * dx - nx * dy)) / norm;
        }
    }
    rc = fpm_step(m->P, m->S, m->W, tau[0], tau[1], tau[2], tau[3], gap, nx, ny, k,
                  V(damping), V(friction_coefficient), V(cutting_force), h);
    if (rc == OK) {
        copy_outputs(inst);
        i = first_nonfinite(inst, C_OUTPUT);
        if (i >= 0) {  /* cannot happen after a finite state, kept as the Python check */
            fmu_error(inst, "output %s = %s is not finite; it must be a finite number",
                      VARS[i].name, py_repr(inst->v[i], b[0]));
            return FMU_ERROR;
        }
        return FMU_OK;
    }
    /* the reference's messages (ContactLaw.checked, fast.CStepper.error) */
    if (rc == E_LAW) {
        static const char *const names[4] = {"stiffness", "damping", "friction_coefficient",
                                              "cutting_force"};
        double vals[4] = {k, V(damping), V(friction_coefficient), V(cutting_force)};
        for (i = 0; i < 4; i++)
            if (vals[i] < 0.0) {
                fmu_error(inst, "contact input %s = %s is negative; it must be >= 0", names[i],
                          py_repr(vals[i], b[0]));
                return FMU_ERROR;
            }
        fmu_error(inst, "contact normal (%s, %s) has length %.3g; it must be a unit vector",
                  py_repr(nx, b[0]), py_repr(ny, b[1]), fpm_hypot(nx, ny));
        return FMU_ERROR;
    }
    if (rc == E_LONG) {  /* integrator.inner_steps's messages */
        if (!(h > m->P[PR_MAXSTEP]))
            fmu_error(inst, "communication step size %s s is shorter than the plant resolves "
                      "(at least %g s)", py_repr(h, b[0]), MIN_STEP);
        else
            fmu_error(inst, "communication step size %s s is longer than the plant takes in "
                      "one step: at most %d steps of max_step = %s s (%g s)", py_repr(h, b[0]),
                      MAX_INNER_STEPS, py_repr(m->P[PR_MAXSTEP], b[1]),
                      MAX_INNER_STEPS * m->P[PR_MAXSTEP]);
        return FMU_ERROR;
    }
    if (rc == E_SINGULAR) {
        fmu_error(inst, "the plant's effective mass matrix is singular (a degenerate "
                  "configuration or non-positive inertia parameters)");
    } else if (rc == E_PROJECT) {
        fmu_error(inst, "closure projection did not converge: the chain is at or near a "
                  "singular configuration");
    } else {
        double norm = fpm_hypot(nx, ny);
        if (k > 0.0 && norm != 1.0) { nx = nx / norm; ny = ny / norm; }
        fmu_error(inst, "the plant state became non-finite at t = %.6g s (inputs tau = [%s, "
                  "%s, %s, %s], ContactLaw(gap=%s, normal_x=%s, normal_y=%s, ...))",
                  m->S[S_T] + h, py_repr(tau[0], b[0]), py_repr(tau[1], b[1]),
                  py_repr(tau[2], b[2]), py_repr(tau[3], b[3]), py_repr(gap, b[4]),
                  py_repr(nx, b[5]), py_repr(ny, b[6]));
    }
    return FMU_ERROR;
}

size_t model_state_size(const Instance *inst) {
    const Model *m = inst->model;
    return sizeof(int32_t) + (m->setup_done ? (size_t)m->lay.ssize * sizeof(double) : 0);
}

void model_state_save(const Instance *inst, unsigned char *out) {
    const Model *m = inst->model;
    int32_t done = m->setup_done;
    memcpy(out, &done, sizeof done);
    if (done) memcpy(out + sizeof done, m->S, (size_t)m->lay.ssize * sizeof(double));
}

int model_state_load(Instance *inst, const unsigned char *in, size_t n, char *err, size_t en) {
    Model *m = inst->model;
    int32_t done;
    if (n < sizeof done) {
        snprintf(err, en, "the plant's part of the state is too short");
        return 1;
    }
    memcpy(&done, in, sizeof done);
    if ((done != 0 && done != 1) || (inst->initialised && !done) ||
        (!done && n != sizeof done)) {
        snprintf(err, en, "the plant's state is not one a plant makes (set up %d, %zu bytes)",
                 (int)done, n);
        return 1;
    }
    if (done) {
        if (build(inst, err, en)) return 1;  /* the blocks of the saved parameters */
        if (n != sizeof done + (size_t)m->lay.ssize * sizeof(double)) {
            snprintf(err, en, "the plant's state has %zu bytes; its parameters need %zu", n,
                     sizeof done + (size_t)m->lay.ssize * sizeof(double));
            return 1;
        }
        memcpy(m->S, in + sizeof done, (size_t)m->lay.ssize * sizeof(double));
    }
    m->setup_done = done;
    return 0;
}

/* what both standards share and the FMI functions of the standard built (model_config.h's
 * FMU_LAYER, "fmu2.c" or "fmu3.c"), in this translation unit: see fmu_model.h (symbols) */
#include "fmu_core.c"
#include FMU_LAYER
