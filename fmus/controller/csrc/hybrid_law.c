/* One sample of the hybrid position/force control law: the C twin of
 * fmus/controller/control_law.py (HybridControlLaw._sample_python with model_kinematics,
 * estimate, references and Profile.__call__), which stays the reference and the fallback.
 *
 * Same operations in the same order as the Python code, strict IEEE doubles (native.py
 * compiles without FMA contraction or fast-math), the same libm calls: the two agree to
 * round-off (tests/fmus/controller/test_controller_c_law.py). Python's sum() of floats (3.11) is plain
 * left-to-right addition from 0.0, its float % is fmod with the divisor's sign, max/min keep
 * the first of equal values: all mirrored below.
 *
 * Layouts (doubles; control_law.py packs them, see _NativeLaw there):
 *   P  parameters: see the P_* indices; profiles appended at P[P_XPROF] and P[P_FPROF], each
 *      [n, blend (0 quintic, 1 cosine, 2 linear), times[n], values[n]]
 *   X  state: started, theta_hat[4], omega_hat[4], int_x, int_f, zeta_ref
 *   IO inputs: t, theta[4], ft[6], use_x_ref, x_ref, use_f_ref, f_ref (IO[0..14]);
 *      outputs from IO[16]: tau[4], x_des, x_est, force_des, force_est, deflection_est,
 *      chord_angle_est, zeta_est, normal_position_est, cond22a, cond22b, cond23, saturated
 * Returns 0, or 1 if an input is not finite (nothing changed).
 */
/* Exported for ctypes when compiled alone (fmus/common/clib.py); static when a native
 * FMU's model file includes this file (fmu_model.h defines CSRC_API). */
#ifndef CSRC_API
#define CSRC_API
#endif
#include <math.h>

#include "fpm_math.h"  /* sin, cos, ... of our own: the same bits on every platform */

enum {
    P_L0, P_L1, P_L4, P_L10, P_PSI, P_EI, P_TS, P_TX, P_TY, P_NX, P_NY, P_SCHEME,
    P_KP_P, P_KD_P, P_KI_P, P_KP_F, P_KI_F, P_KD_F, P_FF, P_FORCE_MIN, P_FORESHORTENING,
    P_K_ZETA, P_D_ZETA, P_KD_JOINT, P_TAU_MAX, P_INT_X_MAX, P_INT_F_MAX, P_ALPHA, P_BETA_TS,
    P_XPROF, P_FPROF, P_COUNT
};
enum { X_STARTED, X_TH = 1, X_OM = 5, X_INT_X = 9, X_INT_F = 10, X_ZETA_REF = 11, X_COUNT };
enum { IO_T, IO_TH = 1, IO_FT = 5, IO_USE_X = 11, IO_X = 12, IO_USE_F = 13, IO_F = 14,
       IO_OUT = 16, IO_COUNT = 32 };

CSRC_API int hc_layout(int which) { return which == 0 ? P_COUNT : which == 1 ? X_COUNT : IO_COUNT; }

static const double PI = 3.141592653589793;

static double dot(const double *u, const double *v, int n)
{
    double s = 0.0;
    for (int i = 0; i < n; i++)
        s += u[i] * v[i];
    return s;
}

/* Python: (angle + pi) % (2 pi) - pi */
static double wrap(double angle)
{
    double x = angle + PI, w = 2.0 * PI;
    double m = fmod(x, w);
    if (m != 0.0) {
        if ((w < 0.0) != (m < 0.0))
            m += w;
    } else {
        m = copysign(0.0, w);
    }
    return m - PI;
}

/* Python max(a, b) / min(a, b): the first unless the second is strictly greater / less */
static double pmax(double a, double b) { return b > a ? b : a; }
static double pmin(double a, double b) { return b < a ? b : a; }

/* The built-in force profile, computed here for both builds (the PythonFMU build's
 * reference.default_force_profile calls it through ctypes, the native controller.c directly):
 * 0 N until start_fraction * duration, then `levels` ramps of ramp_time to equal levels spread
 * until end_fraction * duration, the last at force_max, held to the end. Writes the
 * 2 + 2 levels - 1 waypoints to t[] and v[] and returns their number; -1 if the arguments
 * break their rules (duration > 0, 0 <= start_fraction < end_fraction <= 1, levels >= 1:
 * the callers name them), -2 if the ramps have no time (min(ramp_time, spacing) <= 0), -3 if
 * more than `capacity` waypoints (checked before any is written). */
CSRC_API int hc_force_profile(double force_max, double duration, double start_fraction,
                              int levels, double ramp_time, double end_fraction, double *t,
                              double *v, int capacity)
{
    double t0, span, dt, ramp;
    int n = 0;
    if (!(duration > 0.0) || !(0.0 <= start_fraction && start_fraction < end_fraction &&
                               end_fraction <= 1.0) || levels < 1)
        return -1;
    t0 = start_fraction * duration;
    span = (end_fraction - start_fraction) * duration;
    dt = span / levels;
    ramp = pmin(ramp_time, dt);
    if (ramp <= 0.0)
        return -2;
    if (2 * (long)levels + 1 > (long)capacity)
        return -3;
    t[n] = 0.0; v[n++] = 0.0;
    t[n] = t0; v[n++] = 0.0;
    for (int k = 0; k < levels; k++) {
        double level = force_max * (k + 1) / levels, ts = t0 + k * dt;
        t[n] = ts + ramp; v[n++] = level;
        if (k < levels - 1) { t[n] = ts + dt; v[n++] = level; }
    }
    return n;
}

/* reference.Profile.__call__: (value, d value / dt) */
static void profile(const double *pr, double t, double *value, double *rate)
{
    int n = (int)pr[0], blend = (int)pr[1];
    const double *times = pr + 2, *values = pr + 2 + n;
    if (t <= times[0]) { *value = values[0]; *rate = 0.0; return; }
    /* (not t >= ...: a NaN t must not index past the waypoints) */
    if (!(t < times[n - 1])) { *value = values[n - 1]; *rate = 0.0; return; }
    int lo = 0, hi = n;             /* bisect_right */
    while (lo < hi) {
        int mid = (lo + hi) / 2;
        if (t < times[mid]) hi = mid; else lo = mid + 1;
    }
    int i = lo - 1;
    double t0 = times[i], t1 = times[i + 1], v0 = values[i], v1 = values[i + 1];
    double T = t1 - t0, s = (t - t0) / T, f, df;
    if (blend == 0) {
        f = fpm_pow(s, 3.0) * (10.0 - 15.0 * s + 6.0 * s * s);
        df = 30.0 * s * s * fpm_pow(1.0 - s, 2.0);
    } else if (blend == 1) {
        f = 0.5 - 0.5 * fpm_cos(PI * s);
        df = 0.5 * PI * fpm_sin(PI * s);
    } else {
        f = s; df = 1.0;
    }
    *value = v0 + (v1 - v0) * f;
    *rate = (v1 - v0) * df / T;
}

typedef struct {
    double T[2], zeta, Jx[5], Jy[5], a[4], dphi[4], nz[4], v, delta1, F_n, cz, sz;
} Kin;

/* control_law.model_kinematics + HybridControlLaw.estimate */
static void estimate(const double *P, const double *th, const double *ft, Kin *k)
{
    double L1 = P[P_L1], L4 = P[P_L4], h = 0.5 * P[P_L10];
    double v = ft[3] * P[P_L10] / (3.0 * P[P_EI]), delta1 = 2.0 * v;
    double c1 = fpm_cos(th[0]), s1 = fpm_sin(th[0]), c2 = fpm_cos(th[1]), s2 = fpm_sin(th[1]);
    double c3 = fpm_cos(th[2]), s3 = fpm_sin(th[2]), c4 = fpm_cos(th[3]), s4 = fpm_sin(th[3]);
    double Nx = 0.5 * P[P_L0] + L1 * c1 + L4 * c2;
    double Ny = L1 * s1 + L4 * s2;
    double Mx = -0.5 * P[P_L0] + L1 * c3 + L4 * c4;
    double My = L1 * s3 + L4 * s4;
    double dx = Nx - Mx, dy = Ny - My;
    double d2 = dx * dx + dy * dy;
    double Px = 0.5 * (Nx + Mx), Py = 0.5 * (Ny + My);
    double zeta = fpm_atan2(dy, dx) + P[P_PSI];
    double cz = fpm_cos(zeta), sz = fpm_sin(zeta);
    double czd = fpm_cos(zeta + delta1), szd = fpm_sin(zeta + delta1);
    double Tx = Px + h * (cz + czd);
    double Ty = Py + h * (sz + szd);
    const double cols[4][3] = {{L1 * -s1, L1 * c1, 1.0}, {L4 * -s2, L4 * c2, 1.0},
                               {L1 * -s3, L1 * c3, -1.0}, {L4 * -s4, L4 * c4, -1.0}};
    double rx = Tx - Px, ry = Ty - Py, Jx[4], Jy[4];
    for (int i = 0; i < 4; i++) {
        double ex = cols[i][0], ey = cols[i][1], sg = cols[i][2];
        k->a[i] = 2.0 * sg * (dx * ex + dy * ey);
        double dp = sg * (dx * ey - dy * ex) / d2;
        k->dphi[i] = dp;
        Jx[i] = 0.5 * ex - ry * dp;
        Jy[i] = 0.5 * ey + rx * dp;
    }
    double aa = dot(k->a, k->a, 4);
    double ja_x = dot(Jx, k->a, 4) / aa;
    double ja_y = dot(Jy, k->a, 4) / aa;
    for (int i = 0; i < 4; i++) {
        k->Jx[i] = Jx[i] - ja_x * k->a[i];
        k->Jy[i] = Jy[i] - ja_y * k->a[i];
    }
    k->Jx[4] = -h * szd;
    k->Jy[4] = h * czd;
    for (int arm = 0; arm < 2; arm++) {
        const double *e1 = cols[2 * arm], *e2 = cols[2 * arm + 1];
        double px = arm == 0 ? Nx - Tx : Mx - Tx, py = arm == 0 ? Ny - Ty : My - Ty;
        double bx = -py, by = px;
        double det = e1[0] * e2[1] - e2[0] * e1[1];
        k->nz[2 * arm] = (bx * e2[1] - e2[0] * by) / det;
        k->nz[2 * arm + 1] = (e1[0] * by - bx * e1[1]) / det;
    }
    /* estimate(): sensor force to base axes, F . n; foreshortening of the tip estimate */
    double c = cz, s = sz, fy = ft[1], fz = ft[2];
    k->zeta = zeta;
    k->v = v;
    k->delta1 = delta1;
    k->F_n = (s * fy + c * fz) * P[P_NX] + (-c * fy + s * fz) * P[P_NY];
    double ds = P[P_FORESHORTENING] * P[P_L10] * v * v;
    k->T[0] = Tx + ds * c;
    k->T[1] = Ty + ds * s;
}

static void law(const double *P, const double *c, const double *rf, const double *hold,
                const double *a, double aa, double e_x, double ed_x, double F_d, double lam_e,
                double v_f, double int_x, double int_f, double *tau)
{
    double u_p = P[P_KP_P] * e_x + P[P_KD_P] * ed_x + P[P_KI_P] * int_x;
    double lam = P[P_FF] * F_d + P[P_KP_F] * lam_e + P[P_KI_F] * int_f - P[P_KD_F] * v_f;
    for (int i = 0; i < 4; i++)
        tau[i] = c[i] * u_p + rf[i] * lam + hold[i];
    double ta = dot(a, tau, 4) / aa;
    for (int i = 0; i < 4; i++)
        tau[i] = tau[i] - a[i] * ta;
}

static double peak_of(const double *tau)
{
    double m = fabs(tau[0]);
    for (int i = 1; i < 4; i++)
        m = pmax(m, fabs(tau[i]));
    return m;
}

CSRC_API int hc_sample(const double *P, double *X, double *IO)
{
    const double *th = IO + IO_TH, *ft = IO + IO_FT;
    double t = IO[IO_T], *out = IO + IO_OUT;
    for (int i = 0; i < 10; i++)
        if (!isfinite(IO[IO_TH + i]))
            return 1;
    int started = X[X_STARTED] != 0.0;
    double th_hat[4], om_hat[5];
    if (!started) {
        for (int i = 0; i < 4; i++) { th_hat[i] = th[i]; om_hat[i] = 0.0; }
    } else {
        double Ts = P[P_TS], al = P[P_ALPHA], be = P[P_BETA_TS];
        for (int i = 0; i < 4; i++) {
            double pred = X[X_TH + i] + Ts * X[X_OM + i];
            double innov = th[i] - pred;
            th_hat[i] = pred + al * innov;
            om_hat[i] = X[X_OM + i] + be * innov;
        }
    }
    om_hat[4] = 0.0;
    Kin k;
    estimate(P, th, ft, &k);
    if (!started && !isfinite(X[X_ZETA_REF]))
        X[X_ZETA_REF] = k.zeta;

    double x_d, xd_d, F_d, dummy;
    if (IO[IO_USE_X] != 0.0) { x_d = IO[IO_X]; xd_d = 0.0; }
    else profile(P + (int)P[P_XPROF], t, &x_d, &xd_d);
    if (IO[IO_USE_F] != 0.0) F_d = IO[IO_F];
    else profile(P + (int)P[P_FPROF], t, &F_d, &dummy);
    F_d = pmax(F_d, P[P_FORCE_MIN]);

    double tx = P[P_TX], ty = P[P_TY], nx = P[P_NX], ny = P[P_NY];
    double rx[5], rf[5], c[5], w[5];
    for (int i = 0; i < 5; i++) {
        rx[i] = tx * k.Jx[i] + ty * k.Jy[i];
        rf[i] = -(nx * k.Jx[i] + ny * k.Jy[i]);
    }
    double x_est = tx * k.T[0] + ty * k.T[1];
    double e_x = x_d - x_est;
    double ed_x = xd_d - dot(rx, om_hat, 5);
    double v_f = dot(rf, om_hat, 5);
    double lam_e = F_d - k.F_n;
    double rr = dot(rx, rx, 5);
    if (P[P_SCHEME] == 0.0) {
        for (int i = 0; i < 5; i++)
            c[i] = rx[i] / rr;
    } else {
        double ff_ = dot(rf, rf, 5), xf = dot(rx, rf, 5);
        double det = rr * ff_ - xf * xf;
        for (int i = 0; i < 5; i++)
            c[i] = (rx[i] * ff_ - rf[i] * xf) / det;
    }
    double rc = dot(rx, c, 5);
    for (int i = 0; i < 5; i++)
        w[i] = c[i] - rx[i] * rc / rr;
    double cond22a = pmin(0.0, rc);
    double cond22b = -0.5 * sqrt(dot(w, w, 5) * rr);
    double cond23 = 1.0 - sqrt(dot(c, c, 5) * rr);

    double zeta_dot = dot(k.dphi, om_hat, 4);
    double m_zeta = P[P_K_ZETA] * wrap(X[X_ZETA_REF] - k.zeta) - P[P_D_ZETA] * zeta_dot;
    double gz = m_zeta / dot(k.nz, k.nz, 4);
    double hold[4], tau[4];
    for (int i = 0; i < 4; i++)
        hold[i] = k.nz[i] * gz - P[P_KD_JOINT] * om_hat[i];
    double aa = dot(k.a, k.a, 4);

    double Ts = P[P_TS];
    double int_x = pmin(pmax(X[X_INT_X] + e_x * Ts, -P[P_INT_X_MAX]), P[P_INT_X_MAX]);
    double int_f = pmin(pmax(X[X_INT_F] + lam_e * Ts, -P[P_INT_F_MAX]), P[P_INT_F_MAX]);
    law(P, c, rf, hold, k.a, aa, e_x, ed_x, F_d, lam_e, v_f, int_x, int_f, tau);
    double peak = peak_of(tau), tau_max = P[P_TAU_MAX];
    int saturated = peak > tau_max;
    if (saturated) {
        int_x = X[X_INT_X];
        int_f = X[X_INT_F];
        law(P, c, rf, hold, k.a, aa, e_x, ed_x, F_d, lam_e, v_f, int_x, int_f, tau);
        peak = peak_of(tau);
        if (peak > tau_max)
            for (int i = 0; i < 4; i++)
                tau[i] = tau[i] * (tau_max / peak);
    }
    X[X_STARTED] = 1.0;
    for (int i = 0; i < 4; i++) { X[X_TH + i] = th_hat[i]; X[X_OM + i] = om_hat[i]; }
    X[X_INT_X] = int_x;
    X[X_INT_F] = int_f;

    for (int i = 0; i < 4; i++)
        out[i] = tau[i];
    out[4] = x_d;
    out[5] = x_est;
    out[6] = F_d;
    out[7] = k.F_n;
    out[8] = k.delta1;
    out[9] = k.v;
    out[10] = k.zeta;
    out[11] = nx * k.T[0] + ny * k.T[1];
    out[12] = cond22a;
    out[13] = cond22b;
    out[14] = cond23;
    out[15] = saturated ? 1.0 : 0.0;
    /* no -0 among the outputs (IEEE -0 + 0 = +0), as the FMI getters report them: the
     * PythonFMU slave hands them to fmi2GetReal as they are */
    for (int i = 0; i < 15; i++) out[i] += 0.0;
    return 0;
}
