"""The environments' contact laws in C (fmus/environment/csrc/contact.c) through ctypes.

contact.c is a transcription of contact.py's ``evaluate`` and ``advance_state`` (same
operations in the same order, strict IEEE doubles, the same libm calls): the two agree bit
for bit (tests/fmus/environment/test_environment_c_law.py). contact.py stays the readable
reference, the test oracle and the fallback where fmus/common/clib.py's fallback applies
(native code disabled by FLEXPM_NATIVE=0, or no library can be loaded or built), or for a
law of a class contact.c does not implement.

``law(params)`` gives the model of one EnvironmentParams behind two calls, the same for the
C and the numpy path: ``evaluate(state, x, y, vx, vy) -> ContactReport`` (no -0 in it, the
rule of the FMI getters, which the PythonFMU slave hands the report's values to) and
``advance_state(state, r_start, r_end)``, on the same ContactState (its groove and cut
arrays are handed to the C code by address, its s_last and area copied in and out), so an
FMU state saved on either path restores on the other.

Memory: a parameter struct and two flat buffers of doubles (contact.c's *_io entry points:
tip in, report out; the cut's scalars and the path), allocated once per law; a call
allocates nothing but its ContactReport. A foreign call's cost grows with its arguments,
so each passes three or four addresses and the doubles travel through the buffers
(struct.pack_into / unpack_from): 1.0 us an evaluation instead of 1.7 us with the doubles
as arguments.
"""
from __future__ import annotations

import ctypes
import functools
import struct
from typing import Optional, Union

import numpy as np

from ..common import clib
from ..common.fmi_slave import ModelError
from . import contact
from .contact import (ContactReport, ContactState, EnvironmentParams, HuntCrossleyLaw,
                      LayeredLaw, LinearLaw)

__all__ = ["SOURCE", "library", "unavailable_reason", "unsupported", "CContact",
           "ReferenceContact", "law"]

SOURCE = "environment/csrc/contact.c"
_LAW_CODES = {LinearLaw: 0, HuntCrossleyLaw: 1, LayeredLaw: 2}  # contact.c's CONTACT_*
_d = ctypes.c_double


class _Params(ctypes.Structure):
    """contact.c's ContactParams, field for field."""
    _fields_ = [("law", ctypes.c_int), ("nodes", ctypes.c_int)] + [(name, _d) for name in (
        "x0", "y0", "tx", "ty", "nx", "ny", "k_lin", "b_lin", "k", "n", "alpha", "k_object",
        "h_layer", "H_body", "crush", "amp", "wavelength", "phase", "mu", "v_reg",
        "toughness", "cut_ratio", "blade_h", "blade_L", "s_min", "s_max", "ds")]


_N_REPORT = len(ContactReport._fields)
_IN_CONTACT = ContactReport._fields.index("in_contact")
# contact.c's ContactReport (ContactReport's fields in order) and ContactCut (s_last, area)
_REPORT_SIZE = ctypes.sizeof(_d * _N_REPORT)
_CUT_SIZE = ctypes.sizeof(_d * 2)
# the flat buffers of contact_evaluate_io and contact_advance_io
_TIP = struct.Struct("4d")                      # x, y, vx, vy
_REPORT = struct.Struct(f"{_N_REPORT}d")        # after the tip
_CUT = struct.Struct("2d")                      # s_last, area
_PATH = struct.Struct("4d")                     # x0, y0, x1, y1 after the cut

_refused = ""  # why the last law() call gave the numpy model


@functools.lru_cache(maxsize=None)
def library():
    """(evaluate, advance) C functions, or None (clib.reason(SOURCE) says why); bound once
    per process. Called through PYFUNCTYPE prototypes: the GIL is kept (a call is well under
    a microsecond of work; releasing and taking it back would cost more)."""
    lib = clib.load(SOURCE)
    if lib is None:
        return None
    try:
        size = lib.contact_sizeof
        size.restype, size.argtypes = ctypes.c_size_t, [ctypes.c_int]
        if (size(0), size(1), size(2)) != (ctypes.sizeof(_Params), _REPORT_SIZE, _CUT_SIZE):
            return None  # a library of another layout: never guess
        vp = ctypes.c_void_p
        evaluate = ctypes.PYFUNCTYPE(None, vp, vp, vp)(
            ctypes.cast(lib.contact_evaluate_io, vp).value)
        advance = ctypes.PYFUNCTYPE(ctypes.c_int, vp, vp, vp, vp)(
            ctypes.cast(lib.contact_advance_io, vp).value)
    except AttributeError:  # a library without the expected symbols
        return None
    return evaluate, advance


def unavailable_reason() -> str:
    """Why the last law() call gave the numpy model (the library's state, or the law's)."""
    return _refused or clib.reason(SOURCE) or "not loaded"


def unsupported(params: EnvironmentParams) -> str:
    """'' if contact.c implements these parameters, else what it lacks."""
    if type(params.law) not in _LAW_CODES:
        return (f"the law {type(params.law).__name__} is not one contact.c implements "
                f"({', '.join(c.__name__ for c in _LAW_CODES)})")
    profile = getattr(params.law, "profile", None)
    if profile is not None and type(profile) is not contact.StiffnessProfile:
        return f"the stiffness profile {type(profile).__name__} is not a StiffnessProfile"
    return ""


def _pack(params: EnvironmentParams) -> _Params:
    sf, lw, fr, blade, grid = (params.surface, params.law, params.friction, params.blade,
                               params.grid)
    p = _Params(law=_LAW_CODES[type(lw)], x0=sf.x0, y0=sf.y0, tx=sf.tx, ty=sf.ty, nx=sf.nx,
                ny=sf.ny, mu=fr.mu, v_reg=fr.v_reg)
    if isinstance(lw, LinearLaw):
        p.k_lin, p.b_lin = lw.stiffness, lw.damping
    elif isinstance(lw, HuntCrossleyLaw):
        p.k, p.n, p.alpha = lw.k, lw.n, lw.alpha
    else:
        p.k, p.n, p.alpha = lw.k_layer, lw.n, lw.alpha
        p.k_object, p.h_layer, p.H_body, p.crush = (lw.k_object, lw.layer_thickness,
                                                    lw.body_thickness, lw.crush_strain)
        p.amp, p.wavelength, p.phase = (lw.profile.amplitude, lw.profile.wavelength,
                                        lw.profile.phase)
    if blade is not None:
        p.nodes = grid.nodes
        p.toughness, p.cut_ratio, p.blade_h, p.blade_L = (blade.toughness, blade.cut_ratio,
                                                          blade.height, blade.length)
        p.s_min, p.s_max, p.ds = grid.s_min, grid.s_max, grid.ds
    return p


class CContact:
    """The C law of one EnvironmentParams (see the module docstring)."""

    in_c = True

    def __init__(self, params: EnvironmentParams, lib):
        self.params = params
        self._evaluate, self._advance = lib
        self._p = _pack(params)
        self._io = (_d * (4 + _N_REPORT))()   # tip in, report out
        self._path = (_d * 6)()                # s_last, area; x0, y0, x1, y1
        self._pp = ctypes.addressof(self._p)
        self._iop = ctypes.addressof(self._io)
        self._pathp = ctypes.addressof(self._path)
        self._iomv = memoryview(self._io).cast("B")
        self._pathmv = memoryview(self._path).cast("B")
        self._nodes = self._p.nodes
        self._arrays = (None, None)   # the ContactState arrays whose addresses are cached
        self._ga = self._ka = None    # their addresses (None: no groove)

    def _bind(self, state: ContactState) -> None:
        """Cache the addresses of the state's groove and cut (float64, contiguous,
        writeable, one value per grid node: the C code reads and writes them in place)."""
        n = self._nodes
        for name in ("groove", "cut"):
            a = getattr(state, name)
            if not (isinstance(a, np.ndarray) and a.dtype == np.float64
                    and a.flags.c_contiguous and a.flags.writeable):
                setattr(state, name, np.array(a, dtype=np.float64))
            if getattr(state, name).shape != (n,):
                raise ModelError(f"the contact state's {name} has shape "
                                 f"{np.shape(getattr(state, name))}, its parameters "
                                 f"{n} grid nodes")
        self._arrays = (state.groove, state.cut)
        self._ga = state.groove.ctypes.data if n else None
        self._ka = state.cut.ctypes.data if n else None

    def evaluate(self, state: ContactState, x: float, y: float, vx: float,
                 vy: float) -> ContactReport:
        """contact.evaluate(params, state, x, y, vx, vy), in C."""
        a = self._arrays
        if state.groove is not a[0] or state.cut is not a[1]:
            self._bind(state)
        _TIP.pack_into(self._iomv, 0, x, y, vx, vy)
        self._evaluate(self._pp, self._ga, self._iop)
        v = list(_REPORT.unpack_from(self._iomv, _TIP.size))
        v[_IN_CONTACT] = v[_IN_CONTACT] != 0.0
        return tuple.__new__(ContactReport, v)

    def advance_state(self, state: ContactState, r_start, r_end) -> None:
        """contact.advance_state(params, state, r_start, r_end), in C."""
        if not self._nodes:
            return
        a = self._arrays
        if state.groove is not a[0] or state.cut is not a[1]:
            self._bind(state)
        mv = self._pathmv
        _CUT.pack_into(mv, 0, state.s_last, state.area)
        _PATH.pack_into(mv, _CUT.size, r_start[0], r_start[1], r_end[0], r_end[1])
        rc = self._advance(self._pp, self._ga, self._ka, self._pathp)
        state.s_last, state.area = _CUT.unpack_from(mv, 0)
        if rc:
            raise MemoryError("out of memory cutting the groove over a long path")


class ReferenceContact:
    """The numpy model (contact.py) behind CContact's two calls: the fallback."""

    in_c = False

    def __init__(self, params: EnvironmentParams):
        self.params = params

    def evaluate(self, state: ContactState, x: float, y: float, vx: float,
                 vy: float) -> ContactReport:
        r = contact.evaluate(self.params, state, x, y, vx, vy)
        # no -0 in the report, as contact_evaluate_io gives it (the FMI getters' rule)
        return r._make(v if type(v) is bool else v + 0.0 for v in r)

    def advance_state(self, state: ContactState, r_start, r_end) -> None:
        contact.advance_state(self.params, state, r_start, r_end)


def law(params: EnvironmentParams, c_code: Optional[bool] = None,
        ) -> Union[CContact, ReferenceContact]:
    """The model of ``params``: in C when the library is available and implements them
    (``c_code=None``, the default), always in C (True: a ModelError naming why not) or
    always numpy (False)."""
    global _refused
    if c_code is False:
        return ReferenceContact(params)
    _refused = unsupported(params)
    lib = library()
    if lib is None or _refused:
        if c_code:
            raise ModelError(f"the C contact law is unavailable: {unavailable_reason()}")
        return ReferenceContact(params)
    return CContact(params, lib)
