"""The plant's step in C (fmus/plant/csrc/plant_step.c) through ctypes: binding and state.

The C code is a transcription of ``Integrator.step`` + ``Plant._update_outputs`` (same scheme,
same operation order where cheap; tests/fmus/plant/test_plant_c_step.py holds it to the numpy path to
~1e-12). The numpy path stays the reference and the fallback when no library can be built
(fmus/common/clib.py).

Memory: three float64 arrays allocated once per Plant (parameters P, state S, scratch W);
their addresses are passed on every call, so a step allocates nothing. The PlantState the
Plant holds is *bound* to S: its q, qd, qdd are views of S (the C code updates them in place),
t and the contact forces are copied back after each step, and its ``maps`` is a
:class:`CMaps` whose ``as_dict`` reads the maps block of S in StepMaps' format, so
``PlantState.to_dict`` / ``from_dict`` (FMU state) work unchanged, and a state saved on
either path restores on the other. A PlantState assigned to ``plant.state`` is copied into S
at the next step (and the previously bound one detached with copies of its arrays).
"""
from __future__ import annotations

import ctypes
from dataclasses import MISSING, fields
from typing import Optional

import numpy as np

from ..common import clib
from ..common.fmi_slave import ModelError
from .integrator import StepMaps

SOURCE = "plant/csrc/plant_step.c"

# header indices, as in plant_step.c
_PR = dict(NS=0, NSUB=1, HOLD=2, GRAV=3, L0=4, L1=5, L4=6, L9=7, PSI=8, F1=9, F4=10, ROTOR=11,
           VREG=12, IW=13, BV=14, TC=15, TAUMAX=16, GX=17, GY=18, QS=19, L9SQ=20,
           MAXSTEP=21)
S_T, S_FN, S_FT, S_FTX, S_FTY, S_HAS_TM, S_SLOT = range(7)
M_HAS, M_H, M_HASN, M_NX, M_NY, M_HASPC, M_PC0 = range(7)
E_STEP, E_TAU, E_LAW, E_LONG, E_LAW_POINT = 1, 2, 3, 4, 5
E_SINGULAR, E_PROJECT, E_NONFINITE = 10, 11, 12

#: the PlantParams fields the C step implements; a plant whose parameters set any OTHER field
#: (one added later) to a non-default value steps with numpy, so a new option is never
#: silently ignored (tests/fmus/plant/test_plant_c_step.py holds the two paths equal for the rest)
IMPLEMENTED = frozenset((
    "geometry", "beam", "n_s", "layout", "damping_ratio", "link_density", "link_width",
    "joint_mass", "sensor_mass", "sensor_inertia", "rotor_inertia", "joint_viscous",
    "joint_coulomb", "joint_friction_velocity", "tau_max", "gravity_x", "gravity_y",
    "gravity_z", "friction_velocity", "encoder_ppr", "counts_per_pulse", "noise_force",
    "noise_moment", "noise_seed", "tip_x0", "tip_y0", "zeta0", "substeps", "max_step",
    "hold_arm"))

#: fpm_step_io's buffer: the slave's inputs in this order, then the step size H [s]
IO_INPUTS = ("tau1", "tau2", "tau3", "tau4", "gap", "normal_x", "normal_y", "stiffness",
             "damping", "friction_coefficient", "cutting_force", "law_x", "law_y", "gap_slope")

_lib = None
_lib_tried = False
_refused = ""  # why the last stepper() call returned None for a plant's parameters


def typed(lib):
    """`lib` (a ctypes library of a plant step source) with its entries' argument types set;
    fpm_step_io's where it has one (the benchmark's baseline has not). AttributeError for a
    library without the others."""
    vp, d = ctypes.c_void_p, ctypes.c_double
    lib.fpm_layout.argtypes = [ctypes.c_int, ctypes.POINTER(ctypes.c_long)]
    lib.fpm_layout.restype = ctypes.c_int
    lib.fpm_step.argtypes = [vp, vp, vp] + [d] * 12
    lib.fpm_step.restype = ctypes.c_int
    lib.fpm_outputs.argtypes = [vp, vp, vp]
    lib.fpm_outputs.restype = ctypes.c_int
    if hasattr(lib, "fpm_step_io"):
        lib.fpm_step_io.argtypes = None  # called with ctypes objects only
        lib.fpm_step_io.restype = ctypes.c_int
    return lib


def library():
    """The ctypes library with argument types set, or None (clib.reason(SOURCE) says why)."""
    global _lib, _lib_tried
    if not _lib_tried:
        _lib_tried = True
        lib = clib.load(SOURCE)
        if lib is not None:
            try:
                lib = typed(lib)
                lib.fpm_step_io  # noqa: B018 - the project's library has the one-array entry
            except AttributeError:  # a library without the expected symbols
                lib = None
        _lib = lib
    return _lib


def unavailable_reason() -> str:
    """Why the last plant got no C stepper (the library's state, or its parameters)."""
    return _refused or clib.reason(SOURCE) or "not loaded"


def unsupported(params) -> str:
    """'' if the C step implements these PlantParams, else which parameter it lacks."""
    for f in fields(params):
        if f.name in IMPLEMENTED:
            continue
        default = (f.default if f.default is not MISSING else
                   f.default_factory() if f.default_factory is not MISSING else MISSING)
        value = getattr(params, f.name)
        if default is MISSING or value != default:
            return f"parameter {f.name} = {value!r} is not implemented by the C step"
    return ""


class CMaps:
    """Stands in for StepMaps in a PlantState bound to the C state: only ``as_dict``."""

    __slots__ = ("_stepper",)

    def __init__(self, stepper: "CStepper"):
        self._stepper = stepper

    def as_dict(self) -> dict:
        return self._stepper.maps_dict()


class CStepper:
    """The C step of one Plant: parameter, state and scratch arrays, and the bound state."""

    def __init__(self, plant, lib):
        self.plant = plant  # (whose outputs bind() copies by default)
        model = plant.model
        p = model.params
        g = model.geom
        ns, n = model.n_s, model.n
        lay = (ctypes.c_long * 24)()
        if lib.fpm_layout(ns, lay) != 0:
            raise ValueError(f"plant_step.c refuses n_s = {ns}")
        (psize, ssize, wsize, oq, oqd, oqdd, oqm, oqdm, omaps, oout,
         self._phi, self._raug, self._uw, self._yt, self._a2, self._hb, self._fr0, self._mi,
         self._pn, self._msize, pr_hdr, _s_hdr, _m_hdr, nout) = list(lay)
        self.n, self.n2, self.na = n, 2 * n, 2 * n + 2
        P = np.zeros(psize)
        hdr = {"NS": ns, "NSUB": p.substeps, "HOLD": float(p.hold_arm),
               "GRAV": float(model.has_gravity), "L0": g.L0, "L1": g.L1, "L4": g.L4,
               "L9": g.L9, "PSI": g.psi, "F1": model.arm_com[0], "F4": model.arm_com[1],
               "ROTOR": p.rotor_inertia, "VREG": p.friction_velocity,
               "IW": 1.0 / p.joint_friction_velocity, "BV": p.joint_viscous,
               "TC": p.joint_coulomb, "TAUMAX": p.tau_max, "GX": float(model.g_xy[0]),
               "GY": float(model.g_xy[1]), "QS": plant._count if plant.counts_per_rev > 0 else 0.0,
               "L9SQ": g.L9 ** 2, "MAXSTEP": p.max_step}
        for k, v in hdr.items():
            P[_PR[k]] = v
        P[pr_hdr:] = np.concatenate((model.seg, model.m_pt, model.I_body, model.K, model.D))
        self.P, self.S, self.W = P, np.zeros(ssize), np.zeros(wsize)
        self.plant_max_step = p.max_step
        S = self.S
        self.head = S[:5]
        self.q, self.qd, self.qdd = S[oq:oq + n], S[oqd:oqd + n], S[oqdd:oqdd + n]
        # the maps live in one of two slots, S[S_SLOT] saying which (a library without the
        # slots, such as the benchmark's baseline, leaves S[S_SLOT] at 0)
        self._slots = (S[omaps:omaps + self._msize], S[omaps + self._msize:omaps + 2 * self._msize])
        self.out = S[oout:oout + nout]
        self.addr = (P.ctypes.data, S.ctypes.data, self.W.ctypes.data)
        self.fn = lib.fpm_step
        # the one-array entry (inputs, law point and step size in IO_INPUTS' order: one ctypes
        # conversion per step instead of 15; the law re-based in C); None for a library
        # without it (the benchmark's baseline)
        self.fn_io = getattr(lib, "fpm_step_io", None)
        self.iobuf = (ctypes.c_double * (len(IO_INPUTS) + 1))()  # + H
        self.ptrs = (ctypes.c_void_p(self.addr[0]), ctypes.c_void_p(self.addr[1]),
                     ctypes.c_void_p(self.addr[2]), self.iobuf)
        self.lib = lib
        self.bound = None

    @property
    def mb(self) -> np.ndarray:
        """The current maps block of S."""
        return self._slots[1 if self.S[S_SLOT] != 0.0 else 0]

    # ---------------------------------------------------------------- state binding
    def _block(self, off, shape):
        size = int(np.prod(shape))
        return self.mb[off:off + size].reshape(shape)

    def maps_dict(self) -> Optional[dict]:
        """The maps block of S as StepMaps.as_dict() gives it (None before the first step)."""
        mb = self.mb
        if mb[M_HAS] == 0.0:
            return None
        n, n2, na = self.n, self.n2, self.na
        has_n = mb[M_HASN] != 0.0
        h = float(mb[M_H])
        hh = 0.5 * h
        # the C step stores only the velocity and contact rows of Phi, Raug and PN: their
        # position rows are h/2 times the velocity rows plus the trapezoid's [I | h/2 I]
        # (and Phi's deferred contact columns Yt's position rows + h/2 its velocity rows)
        Phi = self._block(self._phi, (na, na)).copy()
        Raug = self._block(self._raug, (na, n + 1)).copy()
        PN = self._block(self._pn, (n2, n2)).copy()
        Yt = self._block(self._yt, (n2, 2)).copy()
        eye = np.hstack((np.eye(n), hh * np.eye(n)))
        Phi[:n, :n2] = hh * Phi[n:n2, :n2] + eye
        Phi[:n, n2:] = hh * Phi[n:n2, n2:] + (Yt[:n] + hh * Yt[n:])
        Raug[:n] = hh * Raug[n:n2]
        PN[:n] = hh * PN[n:] + eye
        return dict(
            h=h, Phi=Phi, Raug=Raug,
            UW=self._block(self._uw, (2, n)).copy() if has_n else None,
            Yt=Yt if has_n else None,
            A2=tuple(self._block(self._a2, (4,)).tolist()) if has_n else None,
            hb=self._block(self._hb, (n,)).copy(), fr0=self._block(self._fr0, (4,)).tolist(),
            Mi=self._block(self._mi, (n, n)).copy(),
            normal=(float(mb[M_NX]), float(mb[M_NY])) if has_n else None,
            PN=PN, SN=None,
            pred_contact=tuple(mb[M_PC0:M_PC0 + 3].tolist()) if mb[M_HASPC] != 0.0 else None)

    def _load_maps(self, d: Optional[dict]) -> None:
        mb = self.mb
        mb[:] = 0.0
        if d is None:
            return
        n, n2, na = self.n, self.n2, self.na
        mb[M_HAS] = 1.0
        mb[M_H] = d["h"]
        self._block(self._phi, (na, na))[...] = d["Phi"]
        self._block(self._raug, (na, n + 1))[...] = d["Raug"]
        self._block(self._hb, (n,))[...] = d["hb"]
        self._block(self._fr0, (4,))[...] = d["fr0"]
        self._block(self._mi, (n, n))[...] = d["Mi"]
        self._block(self._pn, (n2, n2))[...] = d["PN"]
        if d["normal"] is not None:
            mb[M_HASN] = 1.0
            mb[M_NX], mb[M_NY] = d["normal"]
            self._block(self._uw, (2, n))[...] = d["UW"]
            self._block(self._yt, (n2, 2))[...] = d["Yt"]
            self._block(self._a2, (4,))[...] = d["A2"]
        if d["pred_contact"] is not None:
            mb[M_HASPC] = 1.0
            mb[M_PC0:M_PC0 + 3] = d["pred_contact"]

    def _detach(self) -> None:
        """Give the previously bound state its own copies (it stops following S)."""
        st = self.bound
        if st is None:
            return
        md = self.maps_dict()
        st.maps = None if md is None else StepMaps.from_dict(md)
        st.q, st.qd, st.qdd = st.q.copy(), st.qd.copy(), st.qdd.copy()
        self.bound = None

    def bind(self, st, outputs=None) -> None:
        """Copy the PlantState st into S and make it follow S, and the outputs at st into
        S's (fpm_step_io re-bases the law to their tip): `outputs` in OUTPUT_NAMES' order,
        or (None) the plant's."""
        if outputs is None:
            from .model import OUTPUT_NAMES
            outputs = [self.plant.outputs[n] for n in OUTPUT_NAMES]
        maps = None if st.maps is None else st.maps.as_dict()
        q, qd, qdd = np.array(st.q, dtype=float), np.array(st.qd, dtype=float), np.array(st.qdd, dtype=float)
        self._detach()
        self.S[:] = 0.0
        self.head[:] = (st.t, st.f_n, st.f_t, st.f_tip[0], st.f_tip[1])
        self.q[:], self.qd[:], self.qdd[:] = q, qd, qdd
        self._load_maps(maps)
        if outputs is not None:
            self.out[:] = outputs
        st.q, st.qd, st.qdd = self.q, self.qd, self.qdd
        st.maps = CMaps(self)
        st.tm, st.qd_mid = None, None  # the sensor's midpoint terms live in the C scratch
        self.bound = st

    def error(self, rc: int, t: float, tau, law, H) -> ModelError:
        """The reference path's message for a C return code (input codes are re-checked by
        the caller with the Python checks, which name the bad value)."""
        if rc == E_LONG:
            from .integrator import inner_steps
            inner_steps(H, self.plant_max_step)  # raises the reference's message
        if rc == E_SINGULAR:
            return ModelError("the plant's effective mass matrix is singular (a degenerate "
                              "configuration or non-positive inertia parameters)")
        if rc == E_PROJECT:
            return ModelError("closure projection did not converge: the chain is at or near a "
                              "singular configuration")
        if rc == E_NONFINITE:
            return ModelError(f"the plant state became non-finite at t = {t + H:.6g} s "
                              f"(inputs tau = {list(tau)}, {law})")
        return ModelError(f"the C plant step refused its inputs (code {rc}): tau = "
                          f"{list(tau)}, {law}, H = {H!r}")


def stepper(plant) -> Optional[CStepper]:
    """A CStepper for ``plant``, or None when the library is unavailable or the plant's
    parameters use an option the C step lacks (unavailable_reason() says which)."""
    global _refused
    _refused = unsupported(plant.params)
    lib = library()
    if lib is None or _refused:
        return None
    return CStepper(plant, lib)
