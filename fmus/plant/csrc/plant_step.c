/* One communication step of the plant in C: fmus/plant/integrator.py (Integrator.step) and
 * fmus/plant/model.py (Plant._update_outputs), transcribed operation for operation.
 *
 * The numpy code is the reference and the documentation of the scheme (its module docstring):
 * terms frozen at the mean of the step's start and predicted end, substeps of the frozen KKT
 * map with trapezoidal springs and backward-Euler damping/contact with exact complementarity,
 * projection onto the closure, end-state outputs and the F/T sensor. This file changes no
 * formula; it only removes the Python and numpy call overhead (~150 small calls per step).
 * Expressions keep the reference's operation order where that is cheap, so that the two paths
 * agree to round-off (tests/fmus/plant/test_plant_c_step.py).
 *
 * Memory: everything lives in three caller-owned double arrays, allocated once in
 * fmus/plant/fast.py from the sizes fpm_layout() reports:
 *   P  parameters (header PR_* then seg, m_pt, I_body, K, D),
 *   S  the evolving state (t, forces, q, qd, qdd, the midpoint, the last step's maps
 *      mirroring integrator.StepMaps in one of two slots, S[S_SLOT] saying which: a step
 *      builds its maps in the other slot and commits by flipping the index, not by
 *      copying ~9 kB; the outputs),
 *   W  scratch (kinematics, the predictor's and the new maps, vectors), all zero when
 *      allocated: terms() zeroes E once per W and marks it done in W itself.
 * The state is written only when the step succeeded (the maps of the step are built in W and
 * copied), so an error leaves S as it was, like the reference's exceptions leave PlantState.
 */
/* Exported for ctypes when compiled alone (fmus/common/clib.py); static when a native
 * FMU's model file includes this file (fmu_model.h defines CSRC_API). */
#ifndef CSRC_API
#define CSRC_API
#endif
#include <math.h>
#include <string.h>

#include "fpm_math.h"  /* sin, cos, ... of our own: the same bits on every platform */

/* ---------------------------------------------------------------- parameter header */
enum {
    PR_NS, PR_NSUB, PR_HOLD, PR_GRAV, PR_L0, PR_L1, PR_L4, PR_L9, PR_PSI, PR_F1, PR_F4,
    PR_ROTOR, PR_VREG, PR_IW, PR_BV, PR_TC, PR_TAUMAX, PR_GX, PR_GY, PR_QS, PR_L9SQ,
    PR_MAXSTEP, PR_HDR = 32
};

/* state header and the maps block header (offsets inside a maps block) */
enum { S_T, S_FN, S_FT, S_FTX, S_FTY, S_HAS_TM, S_SLOT, S_HDR = 8 };
enum { M_HAS, M_H, M_HASN, M_NX, M_NY, M_HASPC, M_PC0, M_PC1, M_PC2, M_HDR = 10 };

/* return codes (fast.py maps them to the reference's ModelError messages) */
enum { OK = 0, E_STEP = 1, E_TAU = 2, E_LAW = 3, E_LONG = 4, E_LAW_POINT = 5,
       E_SINGULAR = 10, E_PROJECT = 11, E_NONFINITE = 12 };
#define MAX_INNER_STEPS 100000  /* integrator.py MAX_INNER_STEPS */
#define MIN_STEP 1e-9           /* integrator.py MIN_STEP */

#define NOUT 21

typedef struct {
    /* sizes */
    int ns, n, n2, na, npt, nb, nsub, R;
    /* offsets in a maps block */
    long phi, raug, uw, yt, a2, hb, fr0, mi, pn, size;
} Dims;

static void dims(int ns, Dims *d) {
    d->ns = ns;
    d->n = ns + 4;
    d->n2 = 2 * d->n;
    d->na = d->n2 + 2;
    d->npt = ns + 7;
    d->nb = ns + 6;
    d->nsub = ns + 1;
    d->R = 2 * d->npt + d->nb;
    long o = M_HDR;
    d->phi = o; o += (long)d->na * d->na;
    d->raug = o; o += (long)d->na * (d->n + 1);
    d->uw = o; o += 2L * d->n;
    d->yt = o; o += 2L * d->n2;
    d->a2 = o; o += 4;
    d->hb = o; o += d->n;
    d->fr0 = o; o += 4;
    d->mi = o; o += (long)d->n * d->n;
    d->pn = o; o += (long)d->n2 * d->n2;
    d->size = o;
}

/* state offsets */
typedef struct { long q, qd, qdd, qm, qdm, maps, out, size; } SOff;

static void soff(const Dims *d, SOff *s) {
    long o = S_HDR;
    s->q = o; o += d->n;
    s->qd = o; o += d->n;
    s->qdd = o; o += d->n;
    s->qm = o; o += d->n;
    s->qdm = o; o += d->n;
    s->maps = o; o += 2 * d->size;  /* two slots: the step's maps and the last one's */
    s->out = o; o += NOUT;
    s->size = o;
}

/* work offsets */
typedef struct {
    long E, bias, WE, M, h, Meff, lu, piv, B, G, WC, Ma, ga, v, fe, base, phi, za, zb, z, zp,
         q1, qd1, qdd, mfresh, mnew, e_zeroed, size;
} WOff;

static void woff(const Dims *d, WOff *w) {
    long o = 0;
    int n = d->n, n2 = d->n2, na = d->na;
    w->E = o; o += (long)d->R * n;
    w->bias = o; o += d->R;
    w->WE = o; o += (long)d->R * n;
    w->M = o; o += (long)n * n;
    w->h = o; o += n;
    w->Meff = o; o += (long)n * n;
    w->lu = o; o += (long)n * n;
    w->piv = o; o += n;
    w->B = o; o += (long)n * n2;
    w->G = o; o += (long)n * n2;
    w->WC = o; o += (long)n * n;
    w->Ma = o; o += n;
    w->ga = o; o += n;
    w->v = o; o += n;
    w->fe = o; o += n + 1;
    w->base = o; o += n;
    w->phi = o; o += na;
    w->za = o; o += na;
    w->zb = o; o += na;
    w->z = o; o += n2;
    w->zp = o; o += n2;
    w->q1 = o; o += n;
    w->qd1 = o; o += n;
    w->qdd = o; o += n;
    w->mfresh = o; o += d->size;
    w->mnew = o; o += d->size;
    w->e_zeroed = o; o += 1;   /* 1.0 once terms() has zeroed E (W starts all zero) */
    w->size = o;
}

/* Sizes and offsets for the Python side: out[0..] = P size, S size, W size, then the state
 * offsets q, qd, qdd, qm, qdm, maps, out, then the maps-block offsets phi, raug, uw, yt, a2,
 * hb, fr0, mi, pn, size, then the header constants PR_HDR, S_HDR, M_HDR, NOUT. */
CSRC_API int fpm_layout(int ns, long *out) {
    if (ns < 1) return 1;
    Dims d; SOff s; WOff w;
    dims(ns, &d); soff(&d, &s); woff(&d, &w);
    long psize = PR_HDR + d.nsub + d.npt + (d.nb) + 2L * ns;
    long v[] = {psize, s.size, w.size, s.q, s.qd, s.qdd, s.qm, s.qdm, s.maps, s.out,
                d.phi, d.raug, d.uw, d.yt, d.a2, d.hb, d.fr0, d.mi, d.pn, d.size,
                PR_HDR, S_HDR, M_HDR, NOUT};
    for (unsigned i = 0; i < sizeof v / sizeof v[0]; i++) out[i] = v[i];
    return 0;
}

/* ---------------------------------------------------------------- parameters */
typedef struct {
    const double *hdr, *seg, *m_pt, *I_body, *K, *D;
    int hold, grav, N;
} Par;

static void par(const double *P, const Dims *d, Par *p) {
    p->hdr = P;
    p->seg = P + PR_HDR;
    p->m_pt = p->seg + d->nsub;
    p->I_body = p->m_pt + d->npt;
    p->K = p->I_body + d->nb;
    p->D = p->K + d->ns;
    p->hold = P[PR_HOLD] != 0.0;
    p->grav = P[PR_GRAV] != 0.0;
    p->N = (int)P[PR_NSUB];
}

/* ---------------------------------------------------------------- body kinematics + terms */
/* fmus/common/kinematics.py body_kinematics and fmus/plant/dynamics.py terms: E (R x n),
 * bias (R), M, h, a (4), adot_qd. */
typedef struct { double a[4], adot_qd; } Scal;

/* Sub-link vectors (x, y) and angular rates of the beam: sub-link k points along zeta plus
 * the cumulative spring angles (terms() and outputs() both need them). */
static void sublinks(const Par *p, int nsub, const double *q, const double *qd, double zeta,
                     double phi9d, double *Lx, double *Ly, double *ad) {
    double cum = 0.0, cumd = 0.0;
    for (int k = 0; k < nsub; k++) {
        if (k > 0) { cum += q[3 + k]; cumd += qd[3 + k]; }
        double sg = p->seg[k];
        Lx[k] = fpm_cos((k ? cum : 0.0) + zeta) * sg;
        Ly[k] = fpm_cos((k ? cum : 0.0) + -0.5 * M_PI + zeta) * sg;
        ad[k] = (k ? cumd : 0.0) + phi9d;
    }
}

static void terms(const Dims *d, const Par *p, const double *q, const double *qd,
                  double *E, double *bias, double *WE, double *M, double *hv, Scal *sc,
                  double *e_zeroed) {
    const double *H = p->hdr;
    int n = d->n, npt = d->npt, nsub = d->nsub, R = d->R, ns = d->ns;
    double t1 = q[0], t2 = q[1], t3 = q[2], t4 = q[3];
    double w1 = qd[0], w2 = qd[1], w3 = qd[2], w4 = qd[3];
    double L1 = H[PR_L1], L4 = H[PR_L4], h0 = 0.5 * H[PR_L0];
    double c1 = fpm_cos(t1), s1 = fpm_sin(t1), c2 = fpm_cos(t2), s2 = fpm_sin(t2);
    double c3 = fpm_cos(t3), s3 = fpm_sin(t3), c4 = fpm_cos(t4), s4 = fpm_sin(t4);
    double f1 = H[PR_F1], f4 = H[PR_F4];
    double Bx = h0 + L1 * c1, By = L1 * s1;
    double Nx = Bx + L4 * c2, Ny = By + L4 * s2;
    double Bpx = -h0 + L1 * c3, Bpy = L1 * s3;
    double Mx = Bpx + L4 * c4, My = Bpy + L4 * s4;
    double dx = Nx - Mx, dy = Ny - My;
    double r2 = dx * dx + dy * dy;
    double x1 = -L1 * s1, x2 = -L4 * s2, x3 = L1 * s3, x4 = L4 * s4;
    double y1 = L1 * c1, y2 = L4 * c2, y3 = -L1 * c3, y4 = -L4 * c4;
    double g[4];
    g[0] = (dx * y1 - dy * x1) / r2; g[1] = (dx * y2 - dy * x2) / r2;
    g[2] = (dx * y3 - dy * x3) / r2; g[3] = (dx * y4 - dy * x4) / r2;
    double ddot_x = x1 * w1 + x2 * w2 + x3 * w3 + x4 * w4;
    double ddot_y = y1 * w1 + y2 * w2 + y3 * w3 + y4 * w4;
    double phi9d = g[0] * w1 + g[1] * w2 + g[2] * w3 + g[3] * w4;
    double v1 = w1 * w1, v2 = w2 * w2, v3 = w3 * w3, v4 = w4 * w4;
    double Nbx = -L1 * c1 * v1 - L4 * c2 * v2, Nby = -L1 * s1 * v1 - L4 * s2 * v2;
    double Mbx = -L1 * c3 * v3 - L4 * c4 * v4, Mby = -L1 * s3 * v3 - L4 * s4 * v4;
    double dbx = Nbx - Mbx, dby = Nby - Mby;
    double phi_b = (dx * dby - dy * dbx) / r2 - 2.0 * phi9d * (dx * ddot_x + dy * ddot_y) / r2;
    sc->adot_qd = 2.0 * (ddot_x * ddot_x + ddot_y * ddot_y) + 2.0 * (dx * dbx + dy * dby);
    double Pbx = 0.5 * (Nbx + Mbx), Pby = 0.5 * (Nby + Mby);
    double zeta = fpm_atan2(dy, dx) + H[PR_PSI];

    /* beam: sub-link vectors L (x; y), their perps V, rates */
    double Lx[nsub], Ly[nsub], ad[nsub], relx[nsub + 1], rely[nsub + 1];
    sublinks(p, nsub, q, qd, zeta, phi9d, Lx, Ly, ad);
    /* rel = L C^T: centres sum_{k<p} L_k + L_p / 2, the tip sum_k L_k */
    {
        double ax = 0.0, ay = 0.0;
        for (int pp = 0; pp < nsub; pp++) {
            relx[pp] = ax + 0.5 * Lx[pp];
            rely[pp] = ay + 0.5 * Ly[pp];
            ax += Lx[pp];
            ay += Ly[pp];
        }
        relx[nsub] = ax;
        rely[nsub] = ay;
    }

    /* E's zero entries are the same at every call (the chain's structure: every entry
     * written below is written at every call) and nothing else writes E, so it is zeroed
     * once per scratch W, not at every call */
    if (*e_zeroed == 0.0) {
        memset(E, 0, sizeof(double) * (size_t)R * n);
        *e_zeroed = 1.0;
    }
#define EE(r, c) E[(long)(r) * n + (c)]
    /* arm links' centres of mass */
    EE(0, 0) = f1 * x1; EE(npt, 0) = f1 * y1;
    EE(1, 0) = x1; EE(npt + 1, 0) = y1; EE(1, 1) = f4 * x2; EE(npt + 1, 1) = f4 * y2;
    EE(2, 2) = -f1 * x3; EE(npt + 2, 2) = -f1 * y3;
    EE(3, 2) = -x3; EE(npt + 3, 2) = -y3; EE(3, 3) = -f4 * x4; EE(npt + 3, 3) = -f4 * y4;
    double dPx[4] = {0.5 * x1, 0.5 * x2, -0.5 * x3, -0.5 * x4};
    double dPy[4] = {0.5 * y1, 0.5 * y2, -0.5 * y3, -0.5 * y4};
    for (int c = 0; c < 4; c++) { EE(4, c) = dPx[c]; EE(npt + 4, c) = dPy[c]; }
    for (int pp = 0; pp <= nsub; pp++) {
        int rx = 5 + pp, ry = npt + 5 + pp;
        for (int c = 0; c < 4; c++) {
            EE(rx, c) = dPx[c] + (-rely[pp]) * g[c];
            EE(ry, c) = dPy[c] + relx[pp] * g[c];
        }
        /* delta columns: sum over the sub-links k > j of C[p, k] V_k, as a suffix sum */
        double sx = 0.0, sy = 0.0;
        for (int j = ns - 1; j >= 0; j--) {
            int k = j + 1;
            double cpk = pp == nsub ? 1.0 : (k < pp ? 1.0 : (k == pp ? 0.5 : 0.0));
            sx += cpk * -Ly[k];
            sy += cpk * Lx[k];
            EE(rx, 4 + j) = sx;
            EE(ry, 4 + j) = sy;
        }
    }
    /* body angles */
    int rw = 2 * npt;
    for (int i = 0; i < 4; i++) EE(rw + i, i) = 1.0;
    for (int b = 4; b < d->nb; b++) {
        for (int c = 0; c < 4; c++) EE(rw + b, c) = g[c];
        int k = b - 5;
        for (int j = 0; j < k; j++) EE(rw + b, 4 + j) = 1.0;
    }
    /* velocity-product accelerations */
    bias[0] = -f1 * L1 * c1 * v1; bias[1] = -L1 * c1 * v1 - f4 * L4 * c2 * v2;
    bias[2] = -f1 * L1 * c3 * v3; bias[3] = -L1 * c3 * v3 - f4 * L4 * c4 * v4;
    bias[4] = Pbx;
    bias[npt] = -f1 * L1 * s1 * v1; bias[npt + 1] = -L1 * s1 * v1 - f4 * L4 * s2 * v2;
    bias[npt + 2] = -f1 * L1 * s3 * v3; bias[npt + 3] = -L1 * s3 * v3 - f4 * L4 * s4 * v4;
    bias[npt + 4] = Pby;
    {
        double bx[nsub], by[nsub];
        for (int k = 0; k < nsub; k++) {
            double a2 = ad[k] * ad[k];
            bx[k] = -Ly[k] * phi_b - Lx[k] * a2;
            by[k] = Lx[k] * phi_b - Ly[k] * a2;
        }
        double ax = 0.0, ay = 0.0;
        for (int pp = 0; pp < nsub; pp++) {
            bias[5 + pp] = ax + 0.5 * bx[pp] + Pbx;
            bias[npt + 5 + pp] = ay + 0.5 * by[pp] + Pby;
            ax += bx[pp];
            ay += by[pp];
        }
        bias[5 + nsub] = ax + Pbx;
        bias[npt + 5 + nsub] = ay + Pby;
    }
    for (int i = 0; i < 4; i++) bias[rw + i] = 0.0;
    for (int b = 4; b < d->nb; b++) bias[rw + b] = phi_b;
    sc->a[0] = 2.0 * (dx * x1 + dy * y1); sc->a[1] = 2.0 * (dx * x2 + dy * y2);
    sc->a[2] = 2.0 * (dx * x3 + dy * y3); sc->a[3] = 2.0 * (dx * x4 + dy * y4);

    /* M = E^T diag(w) E (+ rotors), h = (W E)^T (bias - g), in O(n^2) from the chain's
     * structure; only M's upper triangle is summed, then mirrored.
     * The arm's and the coupler's rows (four columns at most) are summed directly. */
    double gx = H[PR_GX], gy = H[PR_GY];
    memset(M, 0, sizeof(double) * (size_t)n * n);
    memset(hv, 0, sizeof(double) * (size_t)n);
    (void)WE;
    for (int kind = 0; kind < 3; kind++)
        for (int pt = 0; pt < 5; pt++) {
            int r = kind * npt + pt;
            double wr = kind < 2 ? p->m_pt[pt] : p->I_body[pt];
            const double *er = E + (long)r * n;
            double acc = bias[r];
            if (p->grav) acc = acc - (kind == 0 ? gx : (kind == 1 ? gy : 0.0));
            for (int i = 0; i < 4; i++) {
                double e = er[i];
                if (e == 0.0) continue;
                double we = e * wr;
                double *mi = M + (long)i * n;
                for (int j = i; j < 4; j++) mi[j] += we * er[j];
                hv[i] += we * acc;
            }
        }
    /* The beam: point pp (mass m_pp, at u_pp = perp(rel_pp) in E's terms) has the arm
     * columns dP_c + g_c u_pp and the spring columns u_pp - w_j for the springs j before it
     * (w_j = perp(o_j), o_j the end of sub-link j), 0 after; sub-link k's angle row is g_c
     * on the arm and 1 on the springs j < k. So with A_l = sum_{pp>l} m (u - w_l),
     * B_l = sum_{pp>l} m |u - w_l|^2 and I_l = sum_{k>l} I_k (moments about joint l):
     *   M[j][l] = B_l + (w_l - w_j) . A_l + I_l            (springs j <= l)
     *   M[c][l] = dP_c . A_l + g_c (B_l + w_l . A_l + I_l)  (arm c, spring l)
     * and the arm block from the beam's total mass, first and second moments. */
    {
        const double *mb = p->m_pt + 5, *Ib = p->I_body + 5;
        double gxa = p->grav ? gx : 0.0, gya = p->grav ? gy : 0.0;
        double ux[nsub + 1], uy[nsub + 1], ax[nsub + 1], ay[nsub + 1];
        double Sm = 0.0, Sux = 0.0, Suy = 0.0, Suu = 0.0, Sax = 0.0, Say = 0.0, Sua = 0.0;
        for (int pp = 0; pp <= nsub; pp++) {
            double m_ = mb[pp];
            ux[pp] = -rely[pp]; uy[pp] = relx[pp];
            ax[pp] = bias[5 + pp] - gxa; ay[pp] = bias[npt + 5 + pp] - gya;
            Sm += m_;
            Sux += m_ * ux[pp]; Suy += m_ * uy[pp];
            Suu += m_ * (ux[pp] * ux[pp] + uy[pp] * uy[pp]);
            Sax += m_ * ax[pp]; Say += m_ * ay[pp];
            Sua += m_ * (ux[pp] * ax[pp] + uy[pp] * ay[pp]);
        }
        double SI = 0.0;
        for (int k = 0; k < nsub; k++) SI += Ib[k];
        for (int c = 0; c < 4; c++) {
            double *mc = M + (long)c * n;
            double pu = dPx[c] * Sux + dPy[c] * Suy;
            for (int c2 = c; c2 < 4; c2++) {
                double pu2 = dPx[c2] * Sux + dPy[c2] * Suy;
                mc[c2] += (dPx[c] * dPx[c2] + dPy[c] * dPy[c2]) * Sm + g[c2] * pu + g[c] * pu2
                          + g[c] * g[c2] * (Suu + SI);
            }
            hv[c] += (dPx[c] * Sax + dPy[c] * Say) + g[c] * (Sua + SI * phi_b);
        }
        /* joint ends o_l and their perps w_l */
        double wx[ns > 0 ? ns : 1], wy[ns > 0 ? ns : 1], Il = SI;
        {
            double ox = 0.0, oy = 0.0;
            for (int l = 0; l < ns; l++) { ox += Lx[l]; oy += Ly[l]; wx[l] = -oy; wy[l] = ox; }
        }
        for (int l = 0; l < ns; l++) {
            double Ax = 0.0, Ay = 0.0, B = 0.0, hA = 0.0;
            for (int pp = l + 1; pp <= nsub; pp++) {
                double m_ = mb[pp], dx_ = ux[pp] - wx[l], dy_ = uy[pp] - wy[l];
                Ax += m_ * dx_; Ay += m_ * dy_;
                B += m_ * (dx_ * dx_ + dy_ * dy_);
                hA += m_ * (dx_ * ax[pp] + dy_ * ay[pp]);
            }
            Il -= Ib[l];  /* sum over the sub-links k > l */
            double wA = wx[l] * Ax + wy[l] * Ay;
            for (int c = 0; c < 4; c++)
                M[(long)c * n + 4 + l] += (dPx[c] * Ax + dPy[c] * Ay) + g[c] * (B + wA + Il);
            for (int j = 0; j <= l; j++)
                M[(long)(4 + j) * n + 4 + l] += B + ((wx[l] - wx[j]) * Ax + (wy[l] - wy[j]) * Ay) + Il;
            hv[4 + l] += hA + Il * phi_b;
        }
    }
    for (int i = 0; i < n; i++)
        for (int j = 0; j < i; j++) M[(long)i * n + j] = M[(long)j * n + i];
    for (int i = 0; i < 4; i++) M[(long)i * n + i] += H[PR_ROTOR];
#undef EE
}

/* ---------------------------------------------------------------- row products */
/* y[i] = sum_j A[i][j] x[j] (+ c[i] if c) for rows r0 <= i < r1 of the row-major A (leading
 * dimension lda), four rows at a time: each row is summed in the same order as a plain
 * loop (the same bits), but x is loaded once for four rows and the four sums overlap. */
static void rows_dot(const double *A, long lda, int r0, int r1, int ncol, const double *x,
                     const double *c, double *y) {
    int i = r0;
    for (; i + 4 <= r1; i += 4) {
        const double *a0 = A + i * lda, *a1 = a0 + lda, *a2 = a1 + lda, *a3 = a2 + lda;
        double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
        for (int j = 0; j < ncol; j++) {
            double xj = x[j];
            s0 += a0[j] * xj; s1 += a1[j] * xj; s2 += a2[j] * xj; s3 += a3[j] * xj;
        }
        if (c) { s0 += c[i]; s1 += c[i + 1]; s2 += c[i + 2]; s3 += c[i + 3]; }
        y[i] = s0; y[i + 1] = s1; y[i + 2] = s2; y[i + 3] = s3;
    }
    for (; i < r1; i++) {
        const double *a0 = A + i * lda;
        double s0 = 0.0;
        for (int j = 0; j < ncol; j++) s0 += a0[j] * x[j];
        y[i] = c ? s0 + c[i] : s0;
    }
}

/* ---------------------------------------------------------------- small SPD inverse */
/* Inverse of the symmetric positive definite m x m matrix A (row-major, leading dimension
 * lda; only its upper triangle is read) into X (ldx), by Cholesky A = L L^T, then
 * X = L^-T L^-1 (a third of the LU inverse's work, and no pivoting: M + C is positive
 * definite for positive inertias, so a non-positive pivot means a degenerate model).
 * L (m*m) is scratch. 1 if A is not positive definite. */
static int spd_inverse(int m, const double *A, int lda, double *X, int ldx, double *L) {
    for (int j = 0; j < m; j++) {
        double *lj = L + (long)j * m;
        double djj = A[(long)j * lda + j];
        for (int k = 0; k < j; k++) djj -= lj[k] * lj[k];
        if (!(djj > 0.0)) return 1;
        double ljj = sqrt(djj), il = 1.0 / ljj;
        lj[j] = ljj;
        for (int i = j + 1; i < m; i++) {
            const double *li = L + (long)i * m;
            double s = A[(long)j * lda + i];  /* A[i][j] from the upper triangle */
            for (int k = 0; k < j; k++) s -= li[k] * lj[k];
            L[(long)i * m + j] = s * il;
        }
    }
    /* T = L^-1 in place, column by column (row i of L is still L's right of column j) */
    for (int j = 0; j < m; j++) {
        L[(long)j * m + j] = 1.0 / L[(long)j * m + j];
        for (int i = j + 1; i < m; i++) {
            const double *li = L + (long)i * m;
            double s = 0.0;
            for (int k = j; k < i; k++) s += li[k] * L[(long)k * m + j];
            L[(long)i * m + j] = -s / li[i];
        }
    }
    /* X = T^T T, its upper triangle summed and mirrored */
    for (int i = 0; i < m; i++)
        for (int j = i; j < m; j++) {
            double s = 0.0;
            for (int k = j; k < m; k++) s += L[(long)k * m + i] * L[(long)k * m + j];
            X[(long)i * ldx + j] = s;
            X[(long)j * ldx + i] = s;
        }
    return 0;
}

/* ---------------------------------------------------------------- the frozen maps */
typedef struct {
    double nx, ny, k, c, mu, fcut, gap;
    int contact;
} Law;

/* Integrator._maps: the substep maps of terms (M, h, a, adot_qd, J_tip rows of E) into the
 * maps block m. */
static int maps(const Dims *d, const Par *p, double *W, const WOff *wo, const double *M,
                const double *hv, const Scal *sc, const double *E, const double *qd0,
                double h, const Law *law, double *m) {
    const double *H = p->hdr;
    int n = d->n, n2 = d->n2, na = d->na, ns = d->ns;
    double *Meff = W + wo->Meff, *WC = W + wo->WC;
    double *Mi = m + d->mi, *Phi = m + d->phi, *Raug = m + d->raug;
    double *G = Phi + (long)n * na;  /* G is Phi's velocity rows: built in place (stride na) */
    double iw = H[PR_IW], tc = H[PR_TC], bv = H[PR_BV];
    double cdiag[n];
    double *fr = m + d->fr0;
    for (int i = 0; i < 4; i++) {
        double w = qd0[i];
        double t = fpm_tanh(w * iw);
        double s = 1.0 - t * t;
        cdiag[i] = h * (bv + tc * s * iw);
        fr[i] = -tc * (t - s * w * iw);
    }
    double hh4 = 0.25 * h * h;
    for (int j = 0; j < ns; j++) cdiag[4 + j] = h * p->D[j] + hh4 * p->K[j];
    memcpy(Meff, M, sizeof(double) * (size_t)n * n);
    for (int i = 0; i < n; i++) Meff[(long)i * n + i] += cdiag[i];
    /* B = [-h K | M - h^2/4 K] = [-h K | Meff - diag(e)], e = C + h^2/4 K */
    double e[n], mk[n];
    for (int i = 0; i < n; i++) {
        double kv = i < 4 ? 0.0 : p->K[i - 4];
        mk[i] = -h * kv;
        e[i] = cdiag[i] + hh4 * kv;
    }
    double *v = W + wo->v;
    double *ga = W + wo->ga, *Ma = W + wo->Ma;
    if (p->hold) {
        memset(Mi, 0, sizeof(double) * (size_t)n * n);
        if (spd_inverse(ns, Meff + 4L * n + 4, n, Mi + 4L * n + 4, n, W + wo->lu))
            return E_SINGULAR;
        memcpy(WC, Mi, sizeof(double) * (size_t)n * n);
        for (int i = 0; i < n; i++) v[i] = 0.0;
        /* G = W_C B as a product (W_C B is not I - W_C diag(e) on the held joints) */
        for (int i = 0; i < n; i++) {
            const double *wr = WC + (long)i * n;
            double *gr = G + (long)i * na;
            for (int j = 0; j < n; j++) gr[j] = wr[j] * mk[j];
            for (int j = 0; j < n; j++) {
                double s = 0.0;
                for (int k = 0; k < n; k++)
                    s += wr[k] * (M[(long)k * n + j] - (k == j ? hh4 * (k < 4 ? 0.0 : p->K[k - 4]) : 0.0));
                gr[n + j] = s;
            }
        }
    } else {
        if (spd_inverse(n, Meff, n, Mi, n, W + wo->lu)) return E_SINGULAR;
        const double *a4 = sc->a;
        for (int i = 0; i < n; i++) {
            const double *r = Mi + (long)i * n;
            Ma[i] = r[0] * a4[0] + r[1] * a4[1] + r[2] * a4[2] + r[3] * a4[3];
        }
        double s = a4[0] * Ma[0] + a4[1] * Ma[1] + a4[2] * Ma[2] + a4[3] * Ma[3];
        double is = 1.0 / s;
        for (int i = 0; i < n; i++) ga[i] = Ma[i] * is;
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) WC[(long)i * n + j] = Mi[(long)i * n + j] - ga[i] * Ma[j];
        double hv_ = -h * sc->adot_qd;
        for (int i = 0; i < n; i++) v[i] = ga[i] * hv_;
        /* G = W_C B + g_a a^T (the closure's velocity term) = [W_C (-h K) | I - W_C diag(e)]:
         * W_C Meff = I - g_a a^T since W_C = Mi - Mi a a^T Mi / (a^T Mi a), so the n^3
         * product is an identity (the reference forms it: equal to round-off) */
        for (int i = 0; i < n; i++) {
            const double *wr = WC + (long)i * n;
            double *gr = G + (long)i * na;
            for (int j = 0; j < n; j++) {
                gr[j] = wr[j] * mk[j];
                gr[n + j] = -(wr[j] * e[j]);
            }
            gr[n + i] += 1.0;
        }
    }
    double hh = 0.5 * h;
    /* Phi rows: [dq; qd] <- [I + h/2 G (+ h/2 I on qd) ; G], Raug: [h/2 Rv; Rv] with
     * Rv = [h W_C | v]. Only their velocity (and contact) rows are stored: the substeps
     * take the positions from the trapezoid, and fast.py's maps_dict() forms the position
     * rows from these for the reference's format (integrator.StepMaps). */
    for (int i = 0; i < n; i++) {
        double *rv = Raug + (long)(n + i) * (n + 1);
        for (int j = 0; j < n; j++) rv[j] = WC[(long)i * n + j] * h;
        rv[n] = v[i];
    }
    m[M_HAS] = 1.0;
    m[M_H] = h;
    double *UW = m + d->uw, *Yt = m + d->yt, *A2 = m + d->a2;
    if (law->contact) {
        m[M_HASN] = 1.0; m[M_NX] = law->nx; m[M_NY] = law->ny;
        const double *Jx = E + (long)(d->npt - 1) * n, *Jy = E + (long)(2 * d->npt - 1) * n;
        double nx = law->nx, ny = law->ny;
        for (int j = 0; j < n; j++) {
            UW[j] = nx * Jx[j] + ny * Jy[j];
            UW[n + j] = -ny * Jx[j] + nx * Jy[j];
        }
        /* Y = Rv[:, :n] UW^T (n x 2) into Yt's lower half, Yt's upper half h/2 Y */
        for (int i = 0; i < n; i++) {
            const double *rv = Raug + (long)(n + i) * (n + 1);
            double y0 = 0.0, y1 = 0.0;
            for (int j = 0; j < n; j++) { y0 += rv[j] * UW[j]; y1 += rv[j] * UW[n + j]; }
            Yt[2 * (n + i)] = y0; Yt[2 * (n + i) + 1] = y1;
            Yt[2 * i] = y0 * hh; Yt[2 * i + 1] = y1 * hh;
        }
        for (int c = 0; c < 2; c++)
            for (int e2 = 0; e2 < 2; e2++) {
                double s = 0.0;
                for (int i = 0; i < n; i++) s += UW[c * n + i] * Yt[2 * (n + i) + e2];
                A2[2 * c + e2] = s;
            }
        /* contact rows of Phi and Raug, UW G and UW Rv, through the constrained inverse mass:
         * UW W_C = (W_C UW^T)^T = Y^T / h (W_C is symmetric), so UW G = [Y^T (-K) |
         * UW - Y^T diag(e) / h] and UW Rv = [Y^T | UW v] without a product over G */
        double ih = 1.0 / h;
        for (int c = 0; c < 2; c++) {
            double *pr = Phi + (long)(n2 + c) * na, *rr = Raug + (long)(n2 + c) * (n + 1);
            const double *uw = UW + c * n;
            if (p->hold) {
                for (int j = 0; j < n2; j++) {
                    double s = 0.0;
                    for (int i = 0; i < n; i++) s += uw[i] * G[(long)i * na + j];
                    pr[j] = s;
                }
            } else {
                for (int j = 0; j < n; j++) {
                    double y = Yt[2 * (n + j) + c];
                    pr[j] = y * (mk[j] * ih);
                    pr[n + j] = uw[j] - y * e[j] * ih;
                }
            }
            double sv = 0.0;
            for (int j = 0; j < n; j++) { rr[j] = Yt[2 * (n + j) + c]; sv += uw[j] * v[j]; }
            rr[n] = sv;
        }
        /* deferred contact columns: Phi[:, n2:] = Phi[:, :n2] Yt, as a product on the
         * velocity and contact rows; the position rows are h/2 (velocity rows) + [I | h/2 I] */
        {
            double y0[n2], y1[n2], p0[na], p1[na];
            for (int j = 0; j < n2; j++) { y0[j] = Yt[2 * j]; y1[j] = Yt[2 * j + 1]; }
            rows_dot(Phi, na, n, na, n2, y0, NULL, p0);
            rows_dot(Phi, na, n, na, n2, y1, NULL, p1);
            for (int r = n; r < na; r++) { Phi[(long)r * na + n2] = p0[r]; Phi[(long)r * na + n2 + 1] = p1[r]; }
        }
    } else {
        m[M_HASN] = 0.0; m[M_NX] = m[M_NY] = 0.0;
        for (int r = n; r < n2; r++) { Phi[(long)r * na + n2] = 0.0; Phi[(long)r * na + n2 + 1] = 0.0; }
        memset(Phi + (long)n2 * na, 0, sizeof(double) * 2 * (size_t)na);
        memset(Raug + (long)n2 * (n + 1), 0, sizeof(double) * 2 * (size_t)(n + 1));
        memset(UW, 0, sizeof(double) * 2 * (size_t)n);
        memset(Yt, 0, sizeof(double) * 2 * (size_t)n2);
        memset(A2, 0, sizeof(double) * 4);
    }
    memcpy(m + d->hb, hv, sizeof(double) * (size_t)n);
    return OK;
}

/* Integrator._powers: the predictor's map PN (contact held active and linear if `active`). */
static void powers(const Dims *d, double *m, const Law *law, int active) {
    int n = d->n, n2 = d->n2, na = d->na;
    const double *Phi = m + d->phi, *Yt = m + d->yt, *UW = m + d->uw, *A2 = m + d->a2;
    double *PN = m + d->pn;
    /* the velocity rows only (the position rows follow from them, as Phi's) */
    for (int i = n; i < n2; i++) memcpy(PN + (long)i * n2, Phi + (long)i * na, sizeof(double) * (size_t)n2);
    if (active) {
        double h = m[M_H], k = law->k, c = law->c;
        double gam = c + 0.5 * k * h;
        double a11 = 1.0 + gam * A2[0];
        double r[n2];
        const double *prow = Phi + (long)n2 * na;
        double f = -gam / a11, fk = k / a11, fk2 = 0.5 * h * k / a11;
        for (int j = 0; j < n2; j++) r[j] = prow[j] * f;
        for (int j = 0; j < n; j++) { r[j] -= fk * UW[j]; r[n + j] -= fk2 * UW[j]; }
        for (int i = n; i < n2; i++) {
            double y = Yt[2 * i];
            for (int j = 0; j < n2; j++) PN[(long)i * n2 + j] = PN[(long)i * n2 + j] + y * r[j];
        }
        m[M_HASPC] = 1.0; m[M_PC0] = k; m[M_PC1] = gam; m[M_PC2] = a11;
    } else {
        m[M_HASPC] = 0.0; m[M_PC0] = m[M_PC1] = m[M_PC2] = 0.0;
    }
}

/* Integrator._forces: phi = Raug [base - hb (+ fr0); 1]: the velocity and contact rows as
 * products, the position rows h/2 times the velocity rows (Raug's rows are so built) */
static void forces(const Dims *d, const double *m, const double *base, double *fe, double *phi) {
    int n = d->n, na = d->na;
    const double *hb = m + d->hb, *fr0 = m + d->fr0, *Raug = m + d->raug;
    for (int i = 0; i < n; i++) fe[i] = base[i] - hb[i];
    for (int i = 0; i < 4; i++) fe[i] += fr0[i];
    fe[n] = 1.0;
    rows_dot(Raug, n + 1, n, na, n + 1, fe, NULL, phi);
    double hh = 0.5 * m[M_H];
    for (int i = 0; i < n; i++) phi[i] = phi[n + i] * hh;
}

/* Integrator._predict. A substep's positions follow from its velocities, dq1 = dq0 +
 * h/2 (qd0 + qd1) (the map's position rows are built so), so only the velocity rows of PN
 * are a product. */
static void predict(const Dims *d, const double *m, const double *qd0, const Law *law,
                    double f_t_prev, int N, const double *base, double *W, const WOff *wo,
                    double *z) {
    int n = d->n, n2 = d->n2;
    double *phi = W + wo->phi, *zp = W + wo->zp;
    forces(d, m, base, W + wo->fe, phi);
    double c[n2];
    for (int i = 0; i < n2; i++) c[i] = phi[i];
    if (m[M_HASPC] != 0.0 && law->contact) {
        double k = m[M_PC0], gam = m[M_PC1], a11 = m[M_PC2];
        double r0 = (-k * law->gap - gam * phi[n2]) / a11;
        const double *Yt = m + d->yt;
        for (int i = 0; i < n2; i++) c[i] = c[i] + (Yt[2 * i] * r0 + Yt[2 * i + 1] * f_t_prev);
    }
    const double *PN = m + d->pn;
    double hh = 0.5 * m[M_H];
    for (int i = 0; i < n; i++) z[i] = 0.0;
    for (int i = 0; i < n; i++) z[n + i] = qd0[i];
    for (int s = 0; s < N; s++) {
        rows_dot(PN, n2, n, n2, n2, z, c, zp);
        for (int i = 0; i < n; i++) z[i] = z[i] + hh * (z[n + i] + zp[n + i]);
        memcpy(z + n, zp + n, sizeof(double) * (size_t)n);
    }
}

/* Integrator._run: N substeps of the maps m; z (n2), qd_prev (n), contact forces. The
 * velocity and contact rows of Phi are the product; the positions follow from the
 * trapezoid in the deferred coordinates (the contact forces' columns are added at the end):
 * dq1 = dq0 + h/2 (qd0 + qd1) + h Yv f0, Yv the velocity rows of Yt. */
static void run(const Dims *d, const Par *p, const double *m, const double *qd0, const Law *law,
                double f_n_prev, int N, const double *base, double *W, const WOff *wo,
                double *z, double *qd_prev, double *fn_out, double *ft_out) {
    int n = d->n, n2 = d->n2, na = d->na;
    double *phi = W + wo->phi, *za = W + wo->za, *zb = W + wo->zb;
    forces(d, m, base, W + wo->fe, phi);
    const double *Phi = m + d->phi;
    const double *Ytv = m + d->yt + 2 * n;
    double hq = m[M_H], hh = 0.5 * hq;
    for (int i = 0; i < na; i++) za[i] = 0.0;
    for (int i = 0; i < n; i++) za[n + i] = qd0[i];
    double *cur = za, *prev = zb;
    double f_n = 0.0, f_t = 0.0;
#define MATVEC(dst, src) \
    rows_dot(Phi, na, n, na, na, (src), phi, (dst)); \
    for (int i_ = 0; i_ < n; i_++) \
        (dst)[i_] = (src)[i_] + hh * ((src)[n + i_] + (dst)[n + i_]) \
                    + hq * (Ytv[2 * i_] * (src)[n2] + Ytv[2 * i_ + 1] * (src)[n2 + 1]);
    if (!law->contact) {
        for (int s = 0; s < N; s++) {
            double *t = prev; prev = cur; cur = t;
            MATVEC(cur, prev);
        }
        for (int i = 0; i < n2; i++) z[i] = cur[i];
        for (int i = 0; i < n; i++) qd_prev[i] = prev[n + i];
        if (N == 0) for (int i = 0; i < n; i++) qd_prev[i] = cur[n + i];
        *fn_out = 0.0; *ft_out = 0.0;
        return;
    }
    double h = m[M_H];
    const double *A2 = m + d->a2, *UW = m + d->uw, *Yt = m + d->yt;
    double a_uu = A2[0], a_uw = A2[1], a_wu = A2[2], a_ww = A2[3];
    double k = law->k, c = law->c, mu = law->mu, fcut = law->fcut;
    double gam = c + 0.5 * k * h;
    double v_reg = p->hdr[PR_VREG];
    double g_s = law->gap;
    double u_qd = 0.0, v_t = 0.0;
    for (int j = 0; j < n; j++) { u_qd += UW[j] * qd0[j]; v_t += UW[n + j] * qd0[j]; }
    double a11 = 1.0 + gam * a_uu;
    double a12 = gam * a_uw;
    for (int s = 0; s < N; s++) {
        double *t = prev; prev = cur; cur = t;
        MATVEC(cur, prev);
        double pn = cur[n2], pt = cur[n2 + 1];
        double Ft = mu * f_n_prev + (g_s < 0.0 ? fcut : 0.0);
        double a21, a22, b2;
        if (Ft > 0.0) {
            double th = fpm_tanh(v_t / v_reg);
            double sl = (1.0 - th * th) / v_reg;
            double beta = Ft * sl;
            double phi0 = -Ft * (th - sl * v_t);
            a21 = beta * a_wu;
            a22 = 1.0 + beta * a_ww;
            b2 = phi0 - beta * pt;
        } else {
            a21 = b2 = 0.0;
            a22 = 1.0;
        }
        double b1 = -k * (g_s + hh * u_qd) - gam * pn;
        double det = a11 * a22 - a12 * a21;
        f_n = (b1 * a22 - a12 * b2) / det;
        if (f_n > 0.0) {
            f_t = (a11 * b2 - a21 * b1) / det;
        } else {
            f_n = 0.0;
            f_t = b2 / a22;
        }
        cur[n2] = f_n;
        cur[n2 + 1] = f_t;
        double u_new = pn + a_uu * f_n + a_uw * f_t;
        g_s += hh * (u_qd + u_new);
        u_qd = u_new;
        v_t = pt + a_wu * f_n + a_ww * f_t;
        f_n_prev = f_n;
    }
#undef MATVEC
    for (int i = 0; i < n2; i++) z[i] = cur[i] + (Yt[2 * i] * cur[n2] + Yt[2 * i + 1] * cur[n2 + 1]);
    const double *src = N > 0 ? prev : cur;
    for (int i = 0; i < n; i++)
        qd_prev[i] = src[n + i] + (Yt[2 * (n + i)] * src[n2] + Yt[2 * (n + i) + 1] * src[n2 + 1]);
    *fn_out = f_n; *ft_out = f_t;
}

/* dynamics.closure_and_gradient */
static double closure_grad(const double *H, const double *q, double *a) {
    double L1 = H[PR_L1], L4 = H[PR_L4];
    double c1 = fpm_cos(q[0]), s1 = fpm_sin(q[0]), c2 = fpm_cos(q[1]), s2 = fpm_sin(q[1]);
    double c3 = fpm_cos(q[2]), s3 = fpm_sin(q[2]), c4 = fpm_cos(q[3]), s4 = fpm_sin(q[3]);
    double dx = H[PR_L0] + L1 * (c1 - c3) + L4 * (c2 - c4);
    double dy = L1 * (s1 - s3) + L4 * (s2 - s4);
    double phi = dx * dx + dy * dy - H[PR_L9] * H[PR_L9];
    a[0] = 2.0 * L1 * (dy * c1 - dx * s1); a[1] = 2.0 * L4 * (dy * c2 - dx * s2);
    a[2] = 2.0 * L1 * (dx * s3 - dy * c3); a[3] = 2.0 * L4 * (dx * s4 - dy * c4);
    return phi;
}

/* Integrator._project, in place */
static int project(const Dims *d, const double *H, double *q, double *qd, const double *Mi) {
    int n = d->n;
    double a[4], Ma[n];
    double phi = closure_grad(H, q, a);
#define MIA() \
    for (int i = 0; i < n; i++) { const double *r = Mi + (long)i * n; \
        Ma[i] = r[0] * a[0] + r[1] * a[1] + r[2] * a[2] + r[3] * a[3]; }
    MIA();
    double s = a[0] * Ma[0] + a[1] * Ma[1] + a[2] * Ma[2] + a[3] * Ma[3];
    double L9sq = H[PR_L9SQ];
    double tol = 1e-14 * L9sq;
    if (fabs(phi) > tol) {
        double f = phi / s;
        for (int i = 0; i < n; i++) q[i] = q[i] - Ma[i] * f;
        if (fabs(phi) > 1e-8 * L9sq) {
            int it;
            for (it = 0; it < 20; it++) {
                phi = closure_grad(H, q, a);
                if (fabs(phi) <= tol) break;
                MIA();
                s = a[0] * Ma[0] + a[1] * Ma[1] + a[2] * Ma[2] + a[3] * Ma[3];
                f = phi / s;
                for (int i = 0; i < n; i++) q[i] = q[i] - Ma[i] * f;
            }
            if (it == 20) return E_PROJECT;
        }
    }
#undef MIA
    double f = (a[0] * qd[0] + a[1] * qd[1] + a[2] * qd[2] + a[3] * qd[3]) / s;
    for (int i = 0; i < n; i++) qd[i] = qd[i] - Ma[i] * f;
    return OK;
}

/* ---------------------------------------------------------------- outputs */
/* dynamics.end_state and Plant._update_outputs (noise is added by the caller) */
static void outputs(const Dims *d, const Par *p, const double *q, const double *qd,
                    const double *qdd, const double *E, const double *bias, int has_tm,
                    double ftx, double fty, double *out) {
    const double *H = p->hdr;
    int ns = d->ns, nsub = d->nsub, npt = d->npt, n = d->n;
    double L1 = H[PR_L1], L4 = H[PR_L4], h0 = 0.5 * H[PR_L0];
    double t1 = q[0], t2 = q[1], t3 = q[2], t4 = q[3];
    double w1 = qd[0], w2 = qd[1], w3 = qd[2], w4 = qd[3];
    double c1 = fpm_cos(t1), s1 = fpm_sin(t1), c2 = fpm_cos(t2), s2 = fpm_sin(t2);
    double c3 = fpm_cos(t3), s3 = fpm_sin(t3), c4 = fpm_cos(t4), s4 = fpm_sin(t4);
    double f1 = H[PR_F1], f4 = H[PR_F4];
    double Nx = h0 + L1 * c1 + L4 * c2, Ny = L1 * s1 + L4 * s2;
    double Mx = -h0 + L1 * c3 + L4 * c4, My = L1 * s3 + L4 * s4;
    double dx = Nx - Mx, dy = Ny - My;
    double r2 = dx * dx + dy * dy;
    double vNx = -L1 * s1 * w1 - L4 * s2 * w2, vNy = L1 * c1 * w1 + L4 * c2 * w2;
    double vMx = -L1 * s3 * w3 - L4 * s4 * w4, vMy = L1 * c3 * w3 + L4 * c4 * w4;
    double phi9d = (dx * (vNy - vMy) - dy * (vNx - vMx)) / r2;
    double zeta = fpm_atan2(dy, dx) + H[PR_PSI];
    double Px = 0.5 * (Mx + Nx), Py = 0.5 * (My + Ny);
    double vPx = 0.5 * (vNx + vMx), vPy = 0.5 * (vNy + vMy);
    const double *m = p->m_pt, *I = p->I_body;
    double e1 = f1 * L1 * w1, e2 = L1 * w1, e3 = f4 * L4 * w2;
    double v1 = e1 * e1;
    double v2 = e2 * e2 + e3 * e3 + 2.0 * L1 * f4 * L4 * w1 * w2 * (c1 * c2 + s1 * s2);
    double e4 = f1 * L1 * w3, e5 = L1 * w3, e6 = f4 * L4 * w4;
    double v3 = e4 * e4;
    double v4 = e5 * e5 + e6 * e6 + 2.0 * L1 * f4 * L4 * w3 * w4 * (c3 * c4 + s3 * s4);
    double kin = 0.5 * (m[0] * (v1 + v3) + m[1] * (v2 + v4) + I[0] * (w1 * w1 + w3 * w3)
                        + I[1] * (w2 * w2 + w4 * w4) + H[PR_ROTOR]
                        * (w1 * w1 + w2 * w2 + w3 * w3 + w4 * w4)
                        + m[4] * (vPx * vPx + vPy * vPy) + I[4] * phi9d * phi9d);
    double Lx[nsub], Ly[nsub], ad[nsub], relx[nsub + 1], rely[nsub + 1], Vx[nsub + 1], Vy[nsub + 1];
    sublinks(p, nsub, q, qd, zeta, phi9d, Lx, Ly, ad);
    {
        double ax = 0.0, ay = 0.0, bx = 0.0, by = 0.0;
        for (int pp = 0; pp < nsub; pp++) {
            double vx = -Ly[pp] * ad[pp], vy = Lx[pp] * ad[pp];
            relx[pp] = ax + 0.5 * Lx[pp];
            rely[pp] = ay + 0.5 * Ly[pp];
            Vx[pp] = (bx + 0.5 * vx) + vPx;
            Vy[pp] = (by + 0.5 * vy) + vPy;
            ax += Lx[pp]; ay += Ly[pp]; bx += vx; by += vy;
        }
        relx[nsub] = ax; rely[nsub] = ay;
        Vx[nsub] = bx + vPx; Vy[nsub] = by + vPy;
    }
    double vtx = Vx[nsub], vty = Vy[nsub];
    {
        double sm = 0.0, si = 0.0;
        for (int pp = 0; pp <= nsub; pp++) sm += m[5 + pp] * (Vx[pp] * Vx[pp] + Vy[pp] * Vy[pp]);
        for (int k = 0; k < nsub; k++) si += I[5 + k] * (ad[k] * ad[k]);
        kin += 0.5 * (sm + si);
    }
    double pot = 0.0;
    if (p->grav) {
        double gx = H[PR_GX], gy = H[PR_GY];
        double ax0 = h0 + f1 * L1 * c1, ax1 = h0 + L1 * c1 + f4 * L4 * c2;
        double ax2 = -h0 + f1 * L1 * c3, ax3 = -h0 + L1 * c3 + f4 * L4 * c4;
        double ay0 = f1 * L1 * s1, ay1 = L1 * s1 + f4 * L4 * s2;
        double ay2 = f1 * L1 * s3, ay3 = L1 * s3 + f4 * L4 * s4;
        pot = -(gx * (m[0] * (ax0 + ax2) + m[1] * (ax1 + ax3) + m[4] * Px)
                + gy * (m[0] * (ay0 + ay2) + m[1] * (ay1 + ay3) + m[4] * Py));
        double s = 0.0;
        for (int pp = 0; pp <= nsub; pp++) s += m[5 + pp] * (gx * (Px + relx[pp]) + gy * (Py + rely[pp]));
        pot -= s;
    }
    /* encoders */
    double qs = H[PR_QS];
    for (int i = 0; i < 4; i++) out[i] = qs > 0.0 ? nearbyint(q[i] / qs) * qs : q[i];
    out[4] = Px + relx[nsub]; out[5] = Py + rely[nsub];
    out[6] = vtx; out[7] = vty;
    /* F/T sensor: the beam's wrench on the coupler at P (model.py _update_outputs) */
    double Fx = ftx, Fy = fty;
    double Mz = relx[nsub] * fty - rely[nsub] * ftx;
    if (has_tm) {
        double gx = H[PR_GX], gy = H[PR_GY];
        double sx = 0.0, sy = 0.0, sw = 0.0, d1 = 0.0, d2 = 0.0;
        for (int k = 0; k < nsub; k++) {
            int rows[3] = {5 + k, npt + 5 + k, 2 * npt + 5 + k};
            double acc[3];
            for (int c = 0; c < 3; c++) {
                const double *er = E + (long)rows[c] * n;
                double s = 0.0;
                for (int j = 0; j < n; j++) s += er[j] * qdd[j];
                s += bias[rows[c]];
                s -= c == 0 ? gx : (c == 1 ? gy : 0.0);
                acc[c] = s * (c < 2 ? m[5 + k] : I[5 + k]);
            }
            sx += acc[0]; sy += acc[1]; sw += acc[2];
            d1 += rely[k] * acc[0];
            d2 += relx[k] * acc[1];
        }
        Fx -= sx;
        Fy -= sy;
        Mz += (d1 - d2) - sw;
    }
    double cz = fpm_cos(zeta), sz = fpm_sin(zeta);
    out[8] = 0.0; out[9] = sz * Fx - cz * Fy; out[10] = cz * Fx + sz * Fy;
    out[11] = Mz; out[12] = 0.0; out[13] = 0.0;
    double defl = 0.0, el = 0.0;
    for (int j = 0; j < ns; j++) { defl += q[4 + j]; el += p->K[j] * (q[4 + j] * q[4 + j]); }
    out[14] = defl;
    out[15] = zeta;
    out[16] = ftx; out[17] = fty;
    double L9 = H[PR_L9];
    double cl = r2 - L9 * L9 + L9 * L9;
    out[18] = sqrt(cl > 0.0 ? cl : 0.0) - L9;
    out[19] = kin + pot + 0.5 * el;
    /* chord angle v: direction of P -> T in the undeflected beam's frame (model.py) */
    out[20] = fpm_atan2(cz * rely[nsub] - sz * relx[nsub], cz * relx[nsub] + sz * rely[nsub]);
    /* no output is -0 (IEEE -0 + 0 = +0), as the FMI getters report them: the PythonFMU
     * slave hands this array to fmi2GetReal as it is */
    for (int i = 0; i < NOUT; i++) out[i] += 0.0;
}

/* ---------------------------------------------------------------- the step */
/* Integrator._step + Plant._update_outputs with torques tau1..tau4 [N.m], the contact law
 * (gap, normal, stiffness, damping, friction coefficient, cutting force) and the step Hs [s].
 * Returns OK or an E_* code (S untouched then). */
static int step_once(const double *P, double *S, double *W, double tau1, double tau2,
                     double tau3, double tau4, double gap, double nx, double ny, double k,
                     double c, double mu, double fcut, double Hs) {
    const double in[12] = {tau1, tau2, tau3, tau4, gap, nx, ny, k, c, mu, fcut, Hs};
    Dims d; SOff so; WOff wo; Par p;
    int ns = (int)P[PR_NS];
    dims(ns, &d); soff(&d, &so); woff(&d, &wo); par(P, &d, &p);
    const double *H = P;
    int n = d.n, n2 = d.n2;
    if (!(Hs > 0.0) || !isfinite(Hs)) return E_STEP;
    if (!isfinite(in[0] + in[1] + in[2] + in[3])) return E_TAU;
    Law law;
    law.gap = in[4]; law.nx = in[5]; law.ny = in[6]; law.k = in[7]; law.c = in[8];
    law.mu = in[9]; law.fcut = in[10];
    for (int i = 4; i < 11; i++)
        if (!isfinite(in[i])) return E_LAW;
    if (law.k < 0.0 || law.c < 0.0 || law.mu < 0.0 || law.fcut < 0.0) return E_LAW;
    if (law.k > 0.0) {
        double norm = fpm_hypot(law.nx, law.ny);
        if (!(0.5 < norm && norm < 2.0)) return E_LAW;
        if (norm != 1.0) { law.nx = law.nx / norm; law.ny = law.ny / norm; }
    }
    law.contact = law.k > 0.0;
    int N = p.N;
    double h = Hs / N;
    double *q0 = S + so.q, *qd0 = S + so.qd;
    double *base = W + wo.base;
    double tm_ = H[PR_TAUMAX];
    for (int i = 0; i < 4; i++) {
        double t = in[i];
        base[i] = t < -tm_ ? -tm_ : (t > tm_ ? tm_ : t);
    }
    for (int j = 0; j < ns; j++) base[4 + j] = -p.K[j] * q0[4 + j];
    double *E = W + wo.E, *bias = W + wo.bias, *WE = W + wo.WE, *M = W + wo.M, *hv = W + wo.h;
    Scal sc;
    /* predictor: the previous step's maps with this step's inputs */
    double *mp = S + so.maps + (S[S_SLOT] != 0.0 ? d.size : 0);
    double *m = S + so.maps + (S[S_SLOT] != 0.0 ? 0 : d.size);  /* the free slot */
    int rc;
    if (mp[M_HAS] == 0.0 || mp[M_H] != h) {
        mp = W + wo.mfresh;
        terms(&d, &p, q0, qd0, E, bias, WE, M, hv, &sc, W + wo.e_zeroed);
        if ((rc = maps(&d, &p, W, &wo, M, hv, &sc, E, qd0, h, &law, mp))) return rc;
        powers(&d, mp, &law, law.contact && S[S_FN] > 0.0);
    }
    double *z = W + wo.z;
    predict(&d, mp, qd0, &law, S[S_FT], N, base, W, &wo, z);
    /* corrector: terms at the mean of the start and the predicted end */
    double qm[n], qdm[n];
    for (int i = 0; i < n; i++) { qm[i] = z[i] * 0.5 + q0[i]; qdm[i] = (z[n + i] + qd0[i]) * 0.5; }
    terms(&d, &p, qm, qdm, E, bias, WE, M, hv, &sc, W + wo.e_zeroed);
    if ((rc = maps(&d, &p, W, &wo, M, hv, &sc, E, qd0, h, &law, m))) return rc;
    double f_n, f_t;
    double *qdp = W + wo.qdd;
    run(&d, &p, m, qd0, &law, S[S_FN], N, base, W, &wo, z, qdp, &f_n, &f_t);
    powers(&d, m, &law, law.contact && f_n > 0.0);
    double *q1 = W + wo.q1, *qd1 = W + wo.qd1;
    double ih = 1.0 / h;
    double qdd[n];
    for (int i = 0; i < n; i++) {
        q1[i] = z[i] + q0[i];
        qd1[i] = z[n + i];
        qdd[i] = (qd1[i] - qdp[i]) * ih;
    }
    if (!p.hold && (rc = project(&d, H, q1, qd1, m + d.mi))) return rc;
    double fin = 0.0, fin2 = 0.0;
    for (int i = 0; i < n; i++) { fin += q1[i]; fin2 += qd1[i]; }
    if (!isfinite(fin + fin2)) return E_NONFINITE;
    (void)n2;
    /* commit */
    memcpy(S + so.q, q1, sizeof(double) * (size_t)n);
    memcpy(S + so.qd, qd1, sizeof(double) * (size_t)n);
    memcpy(S + so.qdd, qdd, sizeof(double) * (size_t)n);
    memcpy(S + so.qm, qm, sizeof(double) * (size_t)n);
    memcpy(S + so.qdm, qdm, sizeof(double) * (size_t)n);
    S[S_SLOT] = S[S_SLOT] != 0.0 ? 0.0 : 1.0;
    S[S_HAS_TM] = 1.0;
    S[S_T] += Hs;
    S[S_FN] = f_n;
    S[S_FT] = f_t;
    if (law.contact) {
        S[S_FTX] = f_n * law.nx - f_t * law.ny;
        S[S_FTY] = f_n * law.ny + f_t * law.nx;
    } else {
        S[S_FTX] = 0.0;
        S[S_FTY] = 0.0;
    }
    outputs(&d, &p, S + so.q, S + so.qd, S + so.qdd, E, bias, 1, S[S_FTX], S[S_FTY], S + so.out);
    return OK;
}

/* The outputs at the state S without stepping (the sensor without the inertia terms when no
 * step has been taken, as Plant.__init__): for tests and restored states. */
CSRC_API int fpm_outputs(const double *P, double *S, double *W) {
    Dims d; SOff so; WOff wo; Par p;
    dims((int)P[PR_NS], &d); soff(&d, &so); woff(&d, &wo); par(P, &d, &p);
    outputs(&d, &p, S + so.q, S + so.qd, S + so.qdd, W + wo.E, W + wo.bias, 0,
            S[S_FTX], S[S_FTY], S + so.out);
    return OK;
}

/* Integrator.step: a step longer than max_step as ceil(Hs / max_step) equal steps, the law
 * re-based to the tip at each one's start (gap + n . (tip - tip at the step's start)). */
CSRC_API int fpm_step(const double *P, double *S, double *W, double tau1, double tau2, double tau3,
             double tau4, double gap, double nx, double ny, double k, double c, double mu,
             double fcut, double Hs) {
    double hmax = P[PR_MAXSTEP];
    if (!(Hs > 0.0) || !isfinite(Hs)) return E_STEP;
    if (!(Hs > hmax)) {
        if (!(Hs >= MIN_STEP)) return E_LONG;
        return step_once(P, S, W, tau1, tau2, tau3, tau4, gap, nx, ny, k, c, mu, fcut, Hs);
    }
    if (Hs / hmax > MAX_INNER_STEPS) return E_LONG;
    int K = (int)ceil(Hs / hmax * (1.0 - 1e-12));
    Dims d; SOff so;
    dims((int)P[PR_NS], &d); soff(&d, &so);
    if (k > 0.0 && isfinite(nx + ny)) {  /* the normal as the step uses it (checked there) */
        double norm = fpm_hypot(nx, ny);
        if (0.5 < norm && norm < 2.0 && norm != 1.0) { nx = nx / norm; ny = ny / norm; }
    }
    long ssize = so.size;
    double saved[ssize];
    memcpy(saved, S, sizeof(double) * (size_t)ssize);
    double t0 = S[S_T];
    fpm_outputs(P, S, W);  /* the tip at the start, from q */
    double tx0 = S[so.out + 4], ty0 = S[so.out + 5];
    double h = Hs / K;
    for (int i = 0; i < K; i++) {
        double g = i ? gap + nx * (S[so.out + 4] - tx0) + ny * (S[so.out + 5] - ty0) : gap;
        int rc = step_once(P, S, W, tau1, tau2, tau3, tau4, g, nx, ny, k, c, mu, fcut, h);
        if (rc) {
            memcpy(S, saved, sizeof(double) * (size_t)ssize);
            return rc;
        }
    }
    S[S_T] = t0 + Hs;
    return OK;
}

/* The PythonFMU build's step in one call (fmus/plant/fast.py; ctypes' cost is per argument):
 * io[0..10] = tau1..tau4, gap, nx, ny, k, c, mu, fcut; io[11..13] = law_x, law_y, gap_slope,
 * the point the law was evaluated at and its slope (port contract); io[14] = H [s].
 * E_LAW_POINT: a law point or slope that is not finite (the caller's checks name it). */
#if defined(__GNUC__)
__attribute__((unused))
#endif
CSRC_API int fpm_step_io(const double *P, double *S, double *W, const double *io) {
    double gap = io[4], nx = io[5], ny = io[6], k = io[7];
    double law_x = io[11], law_y = io[12], slope = io[13];
    Dims d; SOff so;
    if (!(isfinite(law_x) && isfinite(law_y))) return E_LAW_POINT;
    /* integrator.rebased_gap (the native build's plant.c the same): the law moved from
     * (law_x, law_y) to this step's start tip, the tip of the outputs in S */
    if (k > 0.0) {
        dims((int)P[PR_NS], &d); soff(&d, &so);
        double dx = S[so.out + 4] - law_x, dy = S[so.out + 5] - law_y;
        if (!(dx == 0.0 && dy == 0.0)) {
            double norm = fpm_hypot(nx, ny);
            if (norm > 0.0) {
                if (!isfinite(slope)) return E_LAW_POINT;
                gap = gap + ((nx * dx + ny * dy) + slope * (ny * dx - nx * dy)) / norm;
            }
        }
    }
    return fpm_step(P, S, W, io[0], io[1], io[2], io[3], gap, nx, ny, k, io[8], io[9], io[10],
                    io[14]);
}
