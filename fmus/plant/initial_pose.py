"""The plant's initial pose from its one C implementation (csrc/initial_pose.c, the native
build's too), through ctypes (fmus/common/clib.py); kinematics.inverse_kinematics, the
reference, where no library loads (FLEXPM_NATIVE=0, no compiler) and to name why a pose is
out of reach."""
from __future__ import annotations

import ctypes

import numpy as np

from ..common import clib
from ..common.kinematics import inverse_kinematics

__all__ = ["initial_theta", "C_SOURCE"]

C_SOURCE = "plant/csrc/initial_pose.c"
_fn = []  # [function or None], once per process
_D = ctypes.POINTER(ctypes.c_double)


def _c():
    if not _fn:
        lib = clib.load(C_SOURCE)
        fn = None
        if lib is not None:
            try:
                fn = lib.fpm_initial_pose
                fn.restype = ctypes.c_int
                fn.argtypes = [_D, _D, ctypes.c_int, ctypes.c_double, ctypes.c_double,
                               ctypes.c_double, _D, _D]
            except AttributeError:  # a library of another source: never guess
                fn = None
        _fn.append(fn)
    return _fn[0]


def initial_theta(geom, x_T: float, y_T: float, zeta: float, seg, c_code: bool = True
                  ) -> np.ndarray:
    """theta (4,) that puts the undeflected tip at (x_T, y_T) with the beam along zeta, the
    beam's sub-links `seg` [m]: inverse_kinematics with no deflection. Raises
    kinematics.UnreachablePose when the pose cannot be reached."""
    fn = _c() if c_code else None
    if fn is None:
        return inverse_kinematics(geom, x_T, y_T, zeta, seg)
    seg = np.ascontiguousarray(seg, dtype=float)
    geo = (ctypes.c_double * 5)(geom.L0, geom.L1, geom.L4, geom.L9, geom.psi)
    theta, info = (ctypes.c_double * 4)(), (ctypes.c_double * 3)()
    if fn(geo, seg.ctypes.data_as(_D), len(seg), float(x_T), float(y_T), float(zeta), theta,
          info) != 0:
        return inverse_kinematics(geom, x_T, y_T, zeta, seg)  # raises, naming the arm
    return np.array(theta[:])
