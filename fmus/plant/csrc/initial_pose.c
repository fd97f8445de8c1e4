/* The plant's initial pose, computed here once for both builds: the joint angles that put the
 * undeflected tip at (x_T, y_T) with the beam along zeta (kinematics.inverse_kinematics with
 * no deflection, which stays the reference and the fallback). The PythonFMU build's
 * dynamics.initial_state calls it through ctypes (fmus/plant/initial_pose.py), the native
 * plant.c directly.
 *
 * The same operations in the same order as the Python code; acos is fpm_acos (libm's
 * correctly rounded result), as kinematics.py takes math.acos rather than numpy's arccos.
 */
/* Exported for ctypes when compiled alone (fmus/common/clib.py); static when a native
 * FMU's model file includes this file (fmu_model.h defines CSRC_API). */
#ifndef CSRC_API
#define CSRC_API
#endif
#include <math.h>

#include "fpm_math.h"  /* sin, cos, ... of our own: the same bits on every platform */

/* kinematics._two_link_ik: 0, or 1 if the target is out of the arm's reach (*d: its
 * distance from the base) */
static int ip_two_link(double bx, double tx, double ty, double L1, double L4, int elbow,
                       double *t_prox, double *t_dist, double *d_out) {
    double rx = tx - bx, ry = ty, d = fpm_hypot(rx, ry), cos_a, a, ex, ey;
    *d_out = d;
    if (!(fabs(L1 - L4) < d && d < L1 + L4))
        return 1;
    cos_a = (L1 * L1 + d * d - L4 * L4) / (2.0 * L1 * d);
    a = fpm_acos(cos_a < -1.0 ? -1.0 : (cos_a > 1.0 ? 1.0 : cos_a));
    *t_prox = fpm_atan2(ry, rx) + elbow * a;
    ex = tx - (bx + L1 * fpm_cos(*t_prox));
    ey = ty - (0.0 + L1 * fpm_sin(*t_prox));
    *t_dist = fpm_atan2(ey, ex);
    return 0;
}

/* geo: L0, L1, L4, L9, psi [m, rad]; seg[nsub]: the beam's sub-link lengths [m]. Writes
 * theta[4] (right proximal, right distal, left proximal, left distal) and returns 0; or 1
 * (the right arm) / 2 (the left arm) if the pose is out of reach, with info = the target
 * x, y and its distance from that arm's base [m]. */
CSRC_API int fpm_initial_pose(const double *geo, const double *seg, int nsub, double x_T,
                              double y_T, double zeta, double *theta, double *info) {
    double sx = 0.0, sy = 0.0, e9x, e9y, Px, Py, Nx, Ny, Mx, My, d;
    int k;
    for (k = 0; k < nsub; k++) {
        double ux = seg[k] * fpm_cos(zeta), uy = seg[k] * fpm_sin(zeta);
        if (k == 0) { sx = ux; sy = uy; } else { sx += ux; sy += uy; }
    }
    Px = x_T - sx;
    Py = y_T - sy;
    e9x = fpm_cos(zeta - geo[4]);
    e9y = fpm_sin(zeta - geo[4]);
    Nx = Px + 0.5 * geo[3] * e9x; Ny = Py + 0.5 * geo[3] * e9y;
    Mx = Px - 0.5 * geo[3] * e9x; My = Py - 0.5 * geo[3] * e9y;
    if (ip_two_link(0.5 * geo[0], Nx, Ny, geo[1], geo[2], -1, &theta[0], &theta[1], &d)) {
        info[0] = Nx; info[1] = Ny; info[2] = d;
        return 1;
    }
    if (ip_two_link(-0.5 * geo[0], Mx, My, geo[1], geo[2], 1, &theta[2], &theta[3], &d)) {
        info[0] = Mx; info[1] = My; info[2] = d;
        return 2;
    }
    return 0;
}
