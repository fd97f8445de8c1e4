"""What the three environment slaves share: ports, lazy direct-feedthrough outputs, groove state.

A slave script combines ``EnvironmentSlave`` with SlaveBase
(``class RigidEnvironment(EnvironmentSlave, SlaveBase)``: the build finds the model class by
its SlaveBase base); its parameters are declared in fmus/environment/parameters.py (under
its class name, the model identifier), and ``build_params()`` turns them into model
parameters.

Direct feedthrough: every output is a function of the current inputs (and the groove), so
the output getters evaluate the model lazily, once per distinct input set, whenever an
importer reads them after setting inputs, with no do_step in between. ``do_step`` advances
the groove over the motion since the previous step (the straight path from the tip
position at the last do_step to the current one) and so never lags the outputs.

The law runs in C (fmus/environment/csrc/contact.c through fast.py, the same code as the
native FMUs), with contact.py's numpy model as the fallback where no library can be loaded
(logged once per process as a warning); the two agree bit for bit.

Errors never leave a getter (pythonfmu would turn an exception there into fmi2Fatal): a
non-finite input makes the getters keep their last valid values and log an error naming the
input; the following do_step refuses the input (SlaveBase: error status). A bad parameter
is refused in ``setup()`` with a ModelError naming it.
"""
from __future__ import annotations

import math
import operator
from typing import Optional, Tuple

from pythonfmu.enums import Fmi2Status

from ..common.fmi_slave import ModelError
from ..common.parameters import check as check_parameters
from ..common.ports import ports_for
from . import fast
from .parameters import DECLARATIONS
from .contact import ContactModelError, ContactReport, EnvironmentParams, cut_area, new_state

__all__ = ["EnvironmentSlave", "EXTRA_OUTPUTS"]

# outputs beyond ports.py, identical for the three environments: (name, unit, description)
EXTRA_OUTPUTS = (
    ("force_tangential", "N", "tangential contact force on the tool along the surface "
     "tangent (friction plus cutting, opposing sliding)"),
    ("surface_position", "m", "tip coordinate along the surface from its reference point "
     "(surface_x, surface_y)"),
    ("groove_depth", "m", "depth of the groove the blade has left at the tip (0 for a "
     "rigid surface)"),
    ("cut_area", "m2", "cross-section area of all slits cut so far (0 for a rigid surface)"),
)

_INPUTS = ("tip_x", "tip_y", "tip_vx", "tip_vy")
_TIP_OF = operator.attrgetter(*_INPUTS)
_WARNED = False  # the warning that the C law is unavailable was logged


class EnvironmentSlave:
    """Mixin (before SlaveBase in the bases): the environment port set and its behaviour."""

    DEFAULT_EXPERIMENT = dict(start=0.0, stop=1.0, step=0.002)
    #: do_step's fast path (False: SlaveBase.do_step always; for benchmarks/
    #: bench_pythonfmu_step.py and the tests that hold the two paths equal)
    FAST_STEP = True

    def build_params(self) -> EnvironmentParams:  # pragma: no cover - abstract
        raise NotImplementedError

    # ------------------------------------------------------------------ registration
    def __init__(self, **kw):
        super().__init__(**kw)
        self._params: Optional[EnvironmentParams] = None
        self._law = None           # fast.law(self._params): C, or the numpy fallback
        self._state = None
        self._r_last: Tuple[float, float] = (0.0, 0.0)
        self._version = 0          # bumped whenever the state changes
        self._key = None           # (inputs, version) of the cached report
        self._report: Optional[ContactReport] = None
        self._bad_key = None       # last non-finite input set already logged
        self._report_outputs = set()  # outputs read from the report (see fast_getter)

        self.add_parameters(*DECLARATIONS[type(self).__name__])  # fmus/environment/parameters.py
        # the tip starts on the surface reference point, at rest: no force, no cut
        start = dict(tip_x=self.surface_x, tip_y=self.surface_y, tip_vx=0.0, tip_vy=0.0)
        for p in ports_for("environment"):
            if p.causality == "input":
                setattr(self, p.name, start[p.name])
                self.add(p.name, "input", unit=p.unit, description=p.description)
            else:
                self.add(p.name, "output", unit=p.unit, description=p.description,
                         type=p.type, getter=self._getter(p.name))
        for name, unit, desc in EXTRA_OUTPUTS:
            self.add(name, "output", unit=unit, description=desc,
                     getter=self._cut_area if name == "cut_area" else self._getter(name))

    @classmethod
    def all_parameters(cls) -> tuple:
        """The declared parameters (fmus/common/parameters.Param) of this environment."""
        return DECLARATIONS[cls.__name__][0]

    def parameter_values(self) -> dict:
        """name -> current value of every parameter (the model builders' keywords)."""
        return {p.name: getattr(self, p.name) for p in self.all_parameters()}

    def _getter(self, name):
        self._report_outputs.add(name)
        return lambda: getattr(self.report(), name)

    def fast_getter(self, names):
        """SlaveBase hook: outputs read from one report (one cache check per read, not one
        per output); the other outputs (cut_area) after them, by their getters."""
        n = 0
        while n < len(names) and names[n] in self._report_outputs:
            n += 1
        if n == 0:
            return None
        head = operator.attrgetter(*names[:n]) if n > 1 else None
        if head is None:
            one = operator.attrgetter(names[0])
            head = lambda r, _g=one: (_g(r),)  # noqa: E731
        tail = [self.vars[next(vr for vr, v in self.vars.items() if v.name == name)].getter
                for name in names[n:]]
        if not tail:
            return lambda s, _h=head: _h(s.report())  # noqa: E731
        if any(name in self._report_outputs for name in names[n:]):
            return None  # interleaved: the getters one by one
        if len(tail) == 1:  # (cut_area after the report's outputs: every step's read)
            return lambda s, _h=head, _g=tail[0]: _h(s.report()) + (_g(),)  # noqa: E731
        return lambda s, _h=head, _t=tuple(tail): _h(s.report()) + tuple(g() for g in _t)  # noqa: E731

    # ------------------------------------------------------------------ model
    def _make_params(self) -> EnvironmentParams:
        # the declaration's rules first, as at the exit of initialisation mode: the outputs
        # read in initialisation mode name a bad parameter as the exit would (and as
        # environment.c does)
        check_parameters(*DECLARATIONS[type(self).__name__], self.parameter_values())
        try:
            return self.build_params()
        except ContactModelError as e:
            raise ModelError(f"parameter {e}") from None

    def setup(self):
        self._params = self._make_params()
        self._law = fast.law(self._params)
        self._state = new_state(self._params)
        global _WARNED
        if not self._law.in_c and not _WARNED:
            _WARNED = True  # once per process: the numpy path is correct, only slower
            self.log(f"{self.instance_name}: the C contact law is unavailable "
                     f"({fast.unavailable_reason()}); evaluating the numpy reference",
                     Fmi2Status.warning)
        self._r_last = (self.tip_x, self.tip_y)
        self._version += 1
        # fmi2GetReal's answer after a fast step (SlaveBase._outvec): the Real outputs are
        # the report's fields, in some order, then cut_area (fast.law's reports have no -0)
        names = [n for n, _ in self._real_outputs]
        fields = ContactReport._fields
        self._vec_of = None
        if (names[-1:] == ["cut_area"]
                and all(n in fields for n in names[:-1])):
            self._vec_of = operator.itemgetter(*[fields.index(n) for n in names[:-1]])

    # a tip this far from anything (or this fast) is refused before it touches the groove:
    # its contact report would overflow (a 1e300 m tip gave gap = -inf)
    INPUT_LIMIT = 1e6  # [m], [m/s]

    def step(self, t, h):
        u = (self.tip_x, self.tip_y, self.tip_vx, self.tip_vy)
        if not abs(u[0]) + abs(u[1]) + abs(u[2]) + abs(u[3]) < self.INPUT_LIMIT:
            raise ModelError(f"tip ({u[0]!r}, {u[1]!r}) m moving at ({u[2]!r}, {u[3]!r}) m/s "
                             f"is beyond {self.INPUT_LIMIT:g} m or m/s; outputs keep their "
                             f"last valid values")
        self._advance(u)

    def _advance(self, u) -> ContactReport:
        """The groove over the path since the last step, for the checked inputs u, and
        the report after it (step's work once its inputs passed), which it returns."""
        r_now = (u[0], u[1])
        law, state = self._law, self._state
        law.advance_state(state, self._r_last, r_now)
        self._r_last = r_now
        self._version += 1
        try:
            report = law.evaluate(state, *u)
        except Exception:  # noqa: BLE001 - report() below logs why
            report = None
        if report is not None and math.isfinite(sum(report)):
            # report()'s work for inputs that passed step()'s check (finite, bounded); the
            # outputs after the step, cached: fmi2GetReal reads this one
            self._report, self._key, self._bad_key = report, (u, self._version), None
            return report
        report = self.report()  # the same evaluation, which logs what was wrong
        if self._bad_key == u:  # refused by the model (logged)
            raise ModelError(f"tip ({u[0]!r}, {u[1]!r}) m moving at ({u[2]!r}, {u[3]!r}) "
                             f"m/s gives no valid contact report; outputs keep their last "
                             f"valid values")
        return report

    def do_step(self, current_time, step_size):
        # The hot path: SlaveBase.do_step and step() inlined. The inputs are checked by one
        # comparison (a NaN fails it too); anything it refuses, and any call out of sequence,
        # is taken by SlaveBase.do_step, which names what was wrong, before any state moved.
        if not (self.FAST_STEP and self._stepping and 0.0 < step_size < math.inf
                and current_time + step_size < math.inf):
            return super().do_step(current_time, step_size)
        u = _TIP_OF(self)
        if not abs(u[0]) + abs(u[1]) + abs(u[2]) + abs(u[3]) < self.INPUT_LIMIT:
            return super().do_step(current_time, step_size)
        try:
            report = self._advance(u)
        except Exception as exc:  # noqa: BLE001 - nothing may reach pythonfmu
            self._fail(f"step at t={current_time:.6g} s", exc)
            self._restore_outputs()
            return False
        vec_of = self._vec_of
        if vec_of is None:  # (outputs not laid out as the report: read one by one)
            return self._fast_step_done(current_time, self._output_values(), None)
        vec = list(vec_of(report))  # the outputs from the step's report, then cut_area
        vec.append(self._state.area + 0.0)
        return self._fast_step_done(current_time, vec, vec)

    def report(self) -> ContactReport:
        """The model's report for the current inputs (cached per input set and state)."""
        u = (self.tip_x, self.tip_y, self.tip_vx, self.tip_vy)
        key = (u, self._version)
        if key == self._key:
            return self._report
        if self._error is not None:
            # the setup failed and said so at fmi2ExitInitializationMode (fmi2Error): the
            # getters answer with the last valid values, without an error of their own
            return self._last_report()
        try:
            if not all(math.isfinite(v) for v in u):
                if u != self._bad_key:
                    bad = ", ".join(f"{n} = {v!r}" for n, v in zip(_INPUTS, u)
                                    if not math.isfinite(v))
                    self.log(f"{self.instance_name}: input {bad} is not finite; outputs keep "
                             f"their last valid values", Fmi2Status.error)
                    self._bad_key = u
                return self._last_report()
            model, state = self._law, self._state
            if model is None:  # initialisation mode: parameters may still change
                params = self._make_params()
                model, state = fast.law(params), new_state(params)
            report = model.evaluate(state, *u)
            if not math.isfinite(sum(report)):  # finite but absurd inputs (1e300 m)
                if u != self._bad_key:
                    bad = ", ".join(f"{n} = {v!r}" for n, v in zip(report._fields, report)
                                    if not math.isfinite(v))
                    self.log(f"{self.instance_name}: tip ({u[0]!r}, {u[1]!r}) gives "
                             f"non-finite outputs ({bad}); outputs keep their last valid "
                             f"values", Fmi2Status.error)
                    self._bad_key = u
                return self._last_report()
            self._report = report
            self._key = key
            self._bad_key = None  # a bad input set seen again later is logged again
        except Exception as exc:  # noqa: BLE001 - an exception here would be fmi2Fatal
            if u != self._bad_key:
                self.log(f"{self.instance_name}: outputs for tip ({u[0]!r}, {u[1]!r}) "
                         f"failed: {exc}", Fmi2Status.error)
                self._bad_key = u
            return self._last_report()
        return self._report

    def _last_report(self) -> ContactReport:
        if self._report is None:  # nothing valid yet: apart, no force
            self._report = ContactReport(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                         False, 0.0, 0.0, 0.0, 0.0, self.surface_x,
                                         self.surface_y)
        return self._report

    def _cut_area(self) -> float:
        return 0.0 if self._state is None else cut_area(self._params, self._state)

    # ------------------------------------------------------------------ FMU state
    def get_internal_state(self) -> dict:
        if self._state is None:
            return {}
        return {"groove": self._state.groove, "cut": self._state.cut,
                "s_last": self._state.s_last, "area": self._state.area, "r_last": self._r_last}

    def set_internal_state(self, d: dict) -> None:
        if d and self._state is not None:
            self._state.groove = d["groove"]
            self._state.cut = d["cut"]
            self._state.s_last = float(d["s_last"])
            self._state.area = float(d["area"])
            self._r_last = tuple(d["r_last"])
        self._version += 1
