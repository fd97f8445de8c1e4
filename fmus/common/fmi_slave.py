"""Thin pythonfmu base class shared by every slave of the project.

A slave registers its variables with ``self.add(...)`` in ``__init__`` and implements
``setup()`` (exit of initialisation mode) and ``step(t, h)`` (one communication step);
a direct-feedthrough slave (the environments) may also implement ``evaluate()``
(outputs from the current inputs, no time advance), called lazily on fmi2GetXXX after
an input was set.
SlaveBase turns every exception of those two into an FMU log message with an error status,
checks that inputs and parameters are finite and the parameters declared with
``add_parameters`` follow their declaration (fmus/common/parameters.py), and saves internal numpy state together with
the registered variables in fmi2GetFMUstate/fmi2SetFMUstate.

Facts about pythonfmu 0.7 (its C++ side, PySlaveInstance.cpp) that shape this class:

- ANY Python exception escaping a slave method (do_step, exit_initialization_mode, get_real,
  _get_fmu_state, ...) goes through ``handle_py_exception``: it calls ``cleanPyObject()``
  (drops the Python instance) and throws ``cppfmu::FatalError``, so the importer gets
  fmi2Fatal and the instance is dead; later calls on it may crash the host. Hence nothing
  may propagate out of the wrappers below.
- ``do_step`` returning False makes pythonfmu's fmi2DoStep return fmi2Discard; True gives
  fmi2OK. The FMI front of the built FMUs (fmus/glue/pyshim.c) turns any call during
  which an error was logged into fmi2Error, so a failure here must be logged with
  Fmi2Status.error (``_fail`` does) to reach the importer as fmi2Error.
- The return value of ``exit_initialization_mode`` is IGNORED by the C++ side (void
  ExitInitializationMode); the only non-OK status it can produce is fmi2Fatal by raising.
  So a failing ``setup()`` is logged with Fmi2Status.error at exit of initialisation mode
  (the front makes that call fmi2Error) and remembered; every following do_step logs it
  again and returns False, while the instance stays alive for
  fmi2Terminate/fmi2FreeInstance.
- Log messages are queued in ``self.log_queue`` and handed to the importer's logger after
  each call (``clearLogBuffer``), with the status given to ``self.log``; the category
  defaults to ``logStatus<Status>``. They reach the importer ONLY while logging is on
  (fmi2Instantiate with loggingOn=true, or fmi2SetDebugLogging(true, no categories) for
  all, or naming "logStatusError"); with logging off every message, errors included, is
  dropped. Importers (cosim's master, FMPy's simulate_fmu(debug_logging=True)) turn it on.
- ``_get_fmu_state`` returns any Python object, which the C++ side keeps as the
  fmi2FMUstate (a reference); ``_set_fmu_state`` receives it back. The default pythonfmu
  implementation covers registered variables only; SlaveBase adds the subclass's
  ``get_internal_state()`` arrays, deep-copied, and its own failure flag.
- Serialisation (``_fmu_state_to_bytes``) is a static method called on the CLASS; the
  default uses JSON, which fails on numpy arrays, so SlaveBase uses pickle.
- The C++ side finds the model class by importing the module named in
  ``resources/slavemodule.txt``; variables are read back through the getters on each
  fmi2GetXXX call, so attributes (or a subclass's getters) are the single source of truth.
  The one shortcut: a subclass's fast do_step may leave the Real outputs' values as one
  list (``_outvec``), which fmi2GetReal hands over without reading them one by one; every
  other path that may change an output (a set, a generic step, a state restored, the exit
  of initialisation mode) drops it. tests/fmus/common/test_output_vector.py holds the two
  answers equal bit for bit.
"""
from __future__ import annotations

import copy
import math
import operator
import pickle
from typing import Any, Callable, ClassVar, Dict, List, Optional

from pythonfmu import Fmi2Slave
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real, String

from .parameters import check as check_parameters

__all__ = ["ModelError", "SlaveBase", "VariableInfo", "snapped_step"]

#: ticks per second of the FMUs' clock: a step size is taken to the nearest picosecond
STEP_TICKS = 1e12


def snapped_step(h: float) -> float:
    """The communication step size h [s] as the models use it: to the nearest picosecond.

    Why: importers compute the same step differently in its last bits. libcosim counts time
    in integer nanoseconds and hands over the difference of two time points as doubles (a
    2 ms step arrives as 0.0019999999999999983 s at t = 0.016 s), cosim as the literal 0.002.
    The closed loop with quantised encoders amplifies a one-ulp difference into a different
    run (1e-5 m apart within 2 s), so without this the same FMUs would give different
    results in different masters. Non-positive or non-finite h is returned as it is, for the
    models' own checks to name it."""
    if not (h > 0.0 and math.isfinite(h * STEP_TICKS)):  # (1e300 s: no tick count)
        return h
    # dividing the integer tick count (exact in a double up to 9e3 s) rounds correctly, so
    # 0.002 s is the same double as the literal 0.002 whoever computed it
    snapped = round(h * STEP_TICKS) / STEP_TICKS
    return snapped if snapped > 0.0 else h


class ModelError(ValueError):
    """Bad parameter or input of a model: the message names it, its value and what is right."""


_PY_TYPES = {float: Real, int: Integer, bool: Boolean, str: String}
_CAUSALITIES = {c.name: c for c in Fmi2Causality}
_VARIABILITIES = {v.name: v for v in Fmi2Variability}
_INITIALS = {i.name: i for i in Fmi2Initial}


class VariableInfo:
    """What the build post-pass needs about one registered variable."""

    __slots__ = ("name", "causality", "variability", "type", "unit", "description")

    def __init__(self, name, causality, variability, type_, unit, description):
        self.name = name
        self.causality = causality
        self.variability = variability
        self.type = type_
        self.unit = unit
        self.description = description

    def __repr__(self):
        return (f"VariableInfo({self.name!r}, {self.causality}, {self.variability}, "
                f"{self.type.__name__}, unit={self.unit!r})")


def _listed_output(i: int, name: str) -> property:
    """The Real output `name` as item i of the slave's list self._y (SlaveBase.LISTED_OUTPUTS).
    Assigning it copies the list first (a fast step's list may be shared as _outvec and
    _good_outputs) and drops _outvec."""
    def get(self):
        return self._y[i]

    def put(self, value):
        y = list(self._y)
        y[i] = value
        self._y = y
        self._outvec = None
    return property(get, put, doc=f"output {name} (item {i} of self._y)")


def _is_descriptor(cls, name: str) -> bool:
    """Is `name` a class-level data descriptor (a property...)? Then the attribute does not
    live in the instance dict and the fast get/set paths must not bypass it."""
    attr = getattr(cls, name, None)
    return attr is not None and hasattr(type(attr), "__set__")


class SlaveBase(Fmi2Slave):
    """Base class of every slave: registration, error containment, state hooks.

    Class attributes a subclass sets:
      DESCRIPTION         one line, becomes the model description's ``description``
      DEFAULT_EXPERIMENT  dict(start=..., stop=..., step=...[, tolerance=...])
      DIRECT_FEEDTHROUGH  True if outputs depend directly on the current inputs;
                          None (default): environments yes, plant and controller no
                          (their outputs depend on inputs only through their state).
    The build post-pass reads ``UNITS`` / ``VARIABLES`` (class-level, filled by ``add``).
    """

    DESCRIPTION: ClassVar[Optional[str]] = None
    DEFAULT_EXPERIMENT: ClassVar[Optional[dict]] = None
    DIRECT_FEEDTHROUGH: ClassVar[Optional[bool]] = None
    # optional finer declaration for the model structure: output name -> the input names
    # it depends on directly (default: all inputs if direct_feedthrough(), else none)
    OUTPUT_DEPENDENCIES: ClassVar[Optional[Dict[str, List[str]]]] = None
    # name -> unit string, per concrete class (a fresh dict for each subclass, see
    # __init_subclass__); written by add(), read by cosim/builders/pyfmu.py's post-pass.
    UNITS: ClassVar[Dict[str, Optional[str]]] = {}
    VARIABLES: ClassVar[Dict[str, VariableInfo]] = {}
    # Real outputs kept as one list, self._y, in this order (their registered order), not as
    # attributes: a fast do_step replaces the list whole (one store, not one per output) and
    # leaves it as _outvec; self.<name> reads and writes its item (_listed_output)
    LISTED_OUTPUTS: ClassVar[tuple] = ()

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        cls.UNITS = {}
        cls.VARIABLES = {}
        for i, name in enumerate(cls.__dict__.get("LISTED_OUTPUTS", ())):
            setattr(cls, name, _listed_output(i, name))
        # pythonfmu reads `description` and `default_experiment` from the class
        if cls.DESCRIPTION is not None:
            cls.description = cls.DESCRIPTION
        if cls.DEFAULT_EXPERIMENT is not None:
            de = cls.DEFAULT_EXPERIMENT
            cls.default_experiment = DefaultExperiment(
                start_time=de.get("start"), stop_time=de.get("stop"),
                step_size=de.get("step"), tolerance=de.get("tolerance"))

    def __init__(self, **kw):
        super().__init__(**kw)
        self._error: Optional[str] = None    # message of a failed setup(); blocks do_step
        self._initialised = False
        self._terminated = False              # fmi2Terminate was called: no more steps
        self._stepping = False                # initialised, not terminated, no error
        self._good_outputs = None             # Real output values after the last good step
        self._real_inputs: List[tuple] = []  # (name, getter) of Real inputs, checked each step
        self._real_params: List[tuple] = []
        self._real_outputs: List[tuple] = []
        self._names: set = set()              # registered names
        self._inputs_dirty = False            # an input was set since outputs were computed
        self._has_evaluate = type(self).evaluate is not SlaveBase.evaluate
        self._fast_get: dict = {}             # (id, len) of an entry list -> getter of values
        self._attr_bound: set = set()         # names whose getter is the plain attribute
        self._default_set: dict = {}          # name -> causality, for the setters add() made
        self._plans: dict = {}                # (kind, vr tuple) -> compiled get/set (see below)
        self._declared = None                 # (params, cross) of add_parameters
        # the Real outputs' values in _real_outputs' order (floats, no -0), left by a
        # subclass's fast do_step for fmi2GetReal to hand over without reading them one by
        # one; None whenever an output may have changed since (every other path clears it)
        self._outvec: Optional[list] = None
        self._listed = {name: i for i, name in enumerate(self.LISTED_OUTPUTS)}
        self._y = [0.0] * len(self._listed)

    # ------------------------------------------------------------------ registration
    def add(self, name: str, causality: str, *, unit: Optional[str] = None,
            description: str, type: type = float, variability: Optional[str] = None,
            initial: Optional[str] = None, getter: Optional[Callable[[], Any]] = None,
            setter: Optional[Callable[[Any], None]] = None) -> None:
        """Register the FMI variable `name`, bound to the attribute of the same name.

        causality: "parameter", "input", "output", "local" or "calculatedParameter".
        Parameters default to variability "fixed" (pass "tunable" to allow changes between
        steps); Real inputs/outputs default to "continuous", other types to "discrete".
        Outputs get initial="calculated" (no start value: see below); locals "exact" with
        the attribute's current value as start.
        """
        if causality not in _CAUSALITIES:
            raise ValueError(f"variable {name!r}: causality {causality!r} is not one of "
                             f"{sorted(_CAUSALITIES)}")
        if type not in _PY_TYPES:
            raise ValueError(f"variable {name!r}: type {type!r} is not float, int, bool or str")
        if not description:
            raise ValueError(f"variable {name!r}: a description is required")
        if name in self._names:
            raise ValueError(f"variable {name!r} registered twice")
        if getter is None and name in self._listed:
            if causality != "output" or type is not float:
                raise ValueError(f"variable {name!r}: LISTED_OUTPUTS are Real outputs")
            getter = lambda _i=self._listed[name]: self._y[_i]  # noqa: E731
        if getter is None and not hasattr(self, name):
            raise AttributeError(f"variable {name!r}: set self.{name} (its start value) "
                                 f"before registering it, or pass a getter")
        if variability is None:
            if causality in ("parameter", "calculatedParameter"):
                variability = "fixed"
            elif type is float:
                variability = "continuous"
            else:
                variability = "discrete"
        if variability not in _VARIABILITIES:
            raise ValueError(f"variable {name!r}: variability {variability!r} is not one of "
                             f"{sorted(_VARIABILITIES)}")
        if type is not float and variability == "continuous":
            raise ValueError(f"variable {name!r}: only Real variables can be continuous")
        if initial is None and causality == "output":
            # "calculated" (no start; an InitialUnknown): every output is computed in
            # fmi2ExitInitializationMode from the parameters and the inputs set in
            # initialisation mode (the plant's pose from its geometry, the controller's
            # references from x_start ...), so the attribute's value before it is no start
            # value an importer could rely on
            initial = "calculated"
        elif initial is None and causality == "local":
            initial = "exact" if variability in ("discrete", "continuous") else "calculated"
        elif initial is None and causality == "calculatedParameter":
            initial = "calculated"
        if initial is not None and initial not in _INITIALS:
            raise ValueError(f"variable {name!r}: initial {initial!r} is not one of "
                             f"{sorted(_INITIALS)}")

        kwargs = dict(causality=_CAUSALITIES[causality], description=description,
                      variability=_VARIABILITIES[variability],
                      initial=_INITIALS[initial] if initial else None,
                      getter=getter, setter=setter)
        var = _PY_TYPES[type](name, **kwargs)
        if getter is None:
            # bind explicitly (pythonfmu would also, but nested "a.b" lookup is not wanted)
            var.getter = lambda _n=name: getattr(self, _n)
            self._attr_bound.add(name)
        # (every setter clears _outvec: what is set may change the outputs)
        if setter is None and causality != "output" and variability != "constant":
            conv = type
            if causality == "input":
                def var_setter(v, _n=name, _c=conv):
                    setattr(self, _n, _c(v))
                    self._inputs_dirty = True
                    self._outvec = None
            else:
                def var_setter(v, _n=name, _c=conv):
                    setattr(self, _n, _c(v))
                    self._outvec = None
            var.setter = var_setter
        elif setter is not None:
            user_setter = setter
            dirty = causality == "input"
            def var_setter(v, _s=user_setter, _d=dirty):
                _s(v)
                if _d:
                    self._inputs_dirty = True
                self._outvec = None
            var.setter = var_setter
        self.register_variable(var, nested=False)
        self._names.add(name)
        self._plans.clear()
        if setter is None and var.setter is not None and causality in ("input", "parameter"):
            self._default_set[name] = (causality == "input", type)

        info = VariableInfo(name, causality, variability, type, unit, description)
        self.VARIABLES[name] = info
        self.UNITS[name] = unit
        if type is float:
            if causality == "input":
                self._real_inputs.append((name, var.getter))
            elif causality == "parameter":
                self._real_params.append((name, var.getter))
            elif causality == "output":
                self._real_outputs.append((name, var.getter))

    def add_parameters(self, params, cross=()) -> None:
        """Register the declared parameters `params` (fmus/common/parameters.Param, in their
        order: the value references follow it), each starting at its declared default, and
        check them and the `cross` rules at the exit of initialisation mode, before setup()."""
        for p in params:
            setattr(self, p.name, p.type(p.default))
            self.add(p.name, "parameter", unit=p.unit, description=p.description, type=p.type)
        self._declared = (tuple(params), tuple(cross))

    def add_ports(self, kind: str, *, exclude=(), extras: bool = True) -> None:
        """Register every port of the contract for `kind` ("plant", "controller",
        "environment"), from fmus/common/ports.py. Attributes that do not exist yet are
        created with the port's default value (0.0 / False)."""
        from .ports import ports_for
        for p in ports_for(kind, extras=extras):
            if p.name in exclude:
                continue
            if not hasattr(self, p.name):
                setattr(self, p.name, p.default)
            self.add(p.name, p.causality, unit=p.unit, description=p.description,
                     type=p.type)

    @classmethod
    def direct_feedthrough(cls) -> bool:
        """Do outputs depend directly on the current inputs? DIRECT_FEEDTHROUGH if set,
        else from the FMU kind: environments yes, plant and controller no."""
        if cls.DIRECT_FEEDTHROUGH is not None:
            return bool(cls.DIRECT_FEEDTHROUGH)
        from .ports import MODEL_KIND
        return MODEL_KIND.get(cls.__name__) == "environment"

    @property
    def variable_info(self) -> Dict[str, VariableInfo]:
        return dict(self.VARIABLES)

    # ------------------------------------------------------------------ to override
    def setup(self) -> None:
        """Validate parameters and build the model; outputs valid afterwards."""

    def step(self, t: float, h: float) -> None:
        raise NotImplementedError(f"{type(self).__name__} must implement step(t, h)")

    def evaluate(self) -> None:
        """Optional, for direct-feedthrough models: compute the outputs from the current
        inputs and state WITHOUT advancing time. If a subclass defines it, SlaveBase calls
        it after setup(), and before any fmi2GetXXX that follows an fmi2SetXXX of an input,
        so that outputs follow the inputs without a one-step lag, as their declared
        dependencies promise. Raise ModelError on bad input (logged as an error)."""

    def get_internal_state(self) -> dict:
        """Internal (unregistered) state, e.g. numpy arrays, for fmi2GetFMUstate."""
        return {}

    def set_internal_state(self, state: dict) -> None:
        """Restore what get_internal_state() returned (a deep copy of it)."""

    # ------------------------------------------------------------------ checks
    def _values_of(self, entries):
        """The values of `entries` ((name, getter) of registered variables, such as
        _real_outputs) by one compiled getter: a C-level attrgetter or the slave's
        fast_getter where they serve."""
        key = id(entries), len(entries)
        fast = self._fast_get.get(key)
        if fast is None:
            fast = self._fast_get[key] = self._values_getter([n for n, _ in entries],
                                                             [g for _, g in entries])
        return fast(self)

    def _output_values(self):
        """The Real outputs' values, in _real_outputs' order."""
        return self._values_of(self._real_outputs)

    def _check_finite(self, entries, what: str) -> None:
        # hot path (every step): one compiled getter (_values_of) and one sum; the culprit
        # is looked for only if the sum is not finite (large finite values may overflow:
        # then nothing is found and the check passes)
        values = self._values_of(entries)
        if math.isfinite(sum(values)):
            return values
        for (name, _), value in zip(entries, values):
            if not math.isfinite(value):
                raise ModelError(f"{what} {name} = {value!r} is not finite; "
                                 f"it must be a finite number")
        return values

    def fast_getter(self, names):
        """Optional hook: a function ``self -> sequence of the values of names`` (in that
        order; every name has a custom getter) cheaper than calling their getters one by
        one, or None (the default: they are called one by one). SlaveBase uses it for the
        finite check of outputs after each step and for fmi2GetXXX."""
        return None

    def _values_getter(self, names, getters):
        """self -> the values of the registered variables `names` (their getters given)."""
        if names and all(n in self._listed for n in names):  # items of self._y
            if len(names) == 1:
                i = self._listed[names[0]]
                return lambda s: (s._y[i],)  # noqa: E731
            take = operator.itemgetter(*[self._listed[n] for n in names])
            return lambda s: take(s._y)  # noqa: E731
        if all(n in self._attr_bound and not _is_descriptor(type(self), n) for n in names):
            if not names:
                return lambda s: ()  # noqa: E731
            if len(names) == 1:
                one = operator.attrgetter(names[0])
                return lambda s, _g=one: (_g(s),)  # noqa: E731
            return operator.attrgetter(*names)
        hook = self.fast_getter(list(names))
        if hook is not None:
            return hook
        getters = tuple(getters)
        return lambda _s, _e=getters: [get() for get in _e]  # noqa: E731

    # ------------------------------------------------------------------ FMI wrappers
    def _fail(self, where: str, exc: BaseException) -> None:
        if isinstance(exc, ModelError):
            msg = f"{self.instance_name}: {exc}"
        else:  # a bug rather than bad data: keep the exception type in the message
            msg = f"{self.instance_name}: {where} failed: {type(exc).__name__}: {exc}"
        self.log(msg, Fmi2Status.error)

    def _refresh(self) -> None:
        """Recompute feedthrough outputs if an input changed (see evaluate)."""
        self._inputs_dirty = False
        self._outvec = None
        try:
            self._check_finite(self._real_inputs, "input")
            self.evaluate()
        except Exception as exc:  # noqa: BLE001 - a getter cannot return a status
            self._fail("evaluate outputs", exc)

    # Fast paths of fmi2GetXXX / fmi2SetXXX (every step, once per FMU and direction).
    # pythonfmu's own loop looks each value reference up, checks its type and calls a
    # getter/setter closure per variable (about 0.1 us per value, plus the calls). Here each
    # value-reference list is compiled once (the C++ side passes a fresh list, but the
    # importer asks for the same few lists every step) into one C-level attrgetter (get) or a
    # name tuple for one instance-dict update (set); variables with custom getters are read
    # through the slave's fast_getter hook or their getters, without pythonfmu's per-value
    # lookups. Whatever else the fast path does not cover (custom setters, outputs or
    # locals set from outside, descriptors, wrong types, unknown references) goes to
    # pythonfmu's loop, which raises as before.
    # The C++ side reads the result of get_* with PyList_GetItem: it must be a list.
    def _plan_vec(self, vrs):
        """A function outvec -> the list of the values of `vrs`, if they are all Real
        outputs, or None."""
        vr_of = {v.name: vr for vr, v in self.vars.items()}
        index = {vr_of[n]: i for i, (n, _g) in enumerate(self._real_outputs)}
        idx = [index.get(vr) for vr in vrs]
        if not idx or None in idx:
            return None
        if idx == list(range(len(index))):
            return list.copy
        if len(idx) == 1:
            return lambda v, _i=idx[0]: [v[_i]]  # noqa: E731
        take = operator.itemgetter(*idx)
        return lambda v, _t=take: list(_t(v))  # noqa: E731

    def _plan_get(self, vrs, cls):
        """A function self -> sequence of the values of `vrs`, or None (slow path)."""
        vs = [self.vars.get(vr) for vr in vrs]
        if not all(isinstance(v, cls) for v in vs):
            return None
        return self._values_getter([v.name for v in vs], [v.getter for v in vs])

    def _plan_set(self, vrs, cls):
        """(names, any input among them, conversion) for `vrs`, or None (slow path)."""
        names, dirty, convs = [], False, set()
        for vr in vrs:
            var = self.vars.get(vr)
            info = self._default_set.get(var.name) if isinstance(var, cls) else None
            if info is None or _is_descriptor(type(self), var.name):
                return None
            names.append(var.name)
            dirty = dirty or info[0]
            convs.add(info[1])
        if len(convs) > 1:
            return None
        return tuple(names), dirty, (convs.pop() if convs else float)

    def _get(self, vrs, kind, cls, conv, slow):
        if self._inputs_dirty and self._has_evaluate and self._initialised:
            self._refresh()
        key = (kind, *vrs)
        try:
            plan = self._plans[key]
        except KeyError:
            plan = self._plans[key] = self._plan_get(vrs, cls)
        if plan is None:
            return slow(self, vrs)
        return list(map(conv, plan(self)))

    def _set(self, vrs, values, kind, cls, slow):
        key = (kind, *vrs)
        try:
            plan = self._plans[key]
        except KeyError:
            plan = self._plans[key] = self._plan_set(vrs, cls)
        if plan is None or len(values) != len(plan[0]):
            return slow(self, vrs, values)
        self.__dict__.update(zip(plan[0], map(plan[2], values)))
        self._outvec = None
        if plan[1]:
            self._inputs_dirty = True

    def get_real(self, vrs):
        # _get inlined: this is the hottest of them
        if self._inputs_dirty and self._has_evaluate and self._initialised:
            self._refresh()
        key = (0, *vrs)
        try:
            plan, take = self._plans[key]
        except KeyError:
            plan, take = self._plans[key] = self._plan_get(vrs, Real), self._plan_vec(vrs)
        vec = self._outvec
        if vec is not None and take is not None:  # (outputs only, after a fast step)
            return take(vec)
        # x + 0.0: no output is reported as -0 (IEEE -0 + 0 = +0; fmu2.c does the same)
        if plan is None:
            return [float(x) + 0.0 for x in Fmi2Slave.get_real(self, vrs)]
        return [float(x) + 0.0 for x in plan(self)]

    def get_integer(self, vrs):
        return self._get(vrs, 1, Integer, int, Fmi2Slave.get_integer)

    def get_boolean(self, vrs):
        return self._get(vrs, 2, Boolean, bool, Fmi2Slave.get_boolean)

    def set_real(self, vrs, values):
        # _set inlined
        key = (3, *vrs)
        try:
            plan = self._plans[key]
        except KeyError:
            plan = self._plans[key] = self._plan_set(vrs, Real)
        if plan is None or len(values) != len(plan[0]):
            return Fmi2Slave.set_real(self, vrs, values)
        # the values as given, not float(v) each: pythonfmu's C++ side hands over Python
        # floats (fmi2Real), and what reads a Real input takes any number (the getters
        # convert, the C steps' buffers take ints, the checks sum them)
        self.__dict__.update(zip(plan[0], values))
        self._outvec = None  # (feedthrough outputs follow the inputs)
        if plan[1]:
            self._inputs_dirty = True

    def set_integer(self, vrs, values):
        self._set(vrs, values, 4, Integer, Fmi2Slave.set_integer)

    def set_boolean(self, vrs, values):
        self._set(vrs, values, 5, Boolean, Fmi2Slave.set_boolean)

    def exit_initialization_mode(self):
        # The return value is ignored by pythonfmu's C++ side (see module docstring).
        self._outvec = None
        try:
            self._check_finite(self._real_params, "parameter")
            if self._declared is not None:  # the declaration's rules (params_check.h in C)
                params, cross = self._declared
                check_parameters(params, cross, {p.name: getattr(self, p.name) for p in params})
            self.setup()
            if self._has_evaluate:
                self._check_finite(self._real_inputs, "input")
                self.evaluate()
                self._inputs_dirty = False
            self._good_outputs = self._check_finite(self._real_outputs, "initial output")
        except Exception as exc:  # noqa: BLE001 - nothing may reach pythonfmu
            self._fail("setup", exc)
            self._error = str(exc) or type(exc).__name__
            self._update_stepping()
            return False
        self._error = None
        self._initialised = True
        self._update_stepping()
        return True

    def do_step(self, current_time: float, step_size: float) -> bool:
        # FMI 2.0 call sequence (Section 4.2.4): fmi2DoStep only in the stepping state,
        # after fmi2ExitInitializationMode and before fmi2Terminate, with a finite step > 0
        # (fmus/glue/fmu2.c refuses the same). pythonfmu turns False into a non-OK status
        # (fmi2Discard; only an exception gives more: fmi2Fatal). One flag and one chained
        # comparison on the hot path; the reasons in _refuse.
        if not (self._stepping and 0.0 < step_size < math.inf
                and current_time + step_size < math.inf):
            return self._refuse(current_time, step_size)
        self._outvec = None
        try:
            self._check_finite(self._real_inputs, "input")
            self.step(current_time, snapped_step(step_size))
            self._inputs_dirty = False  # step() computed the outputs from these inputs
            self._good_outputs = self._check_finite(self._real_outputs, "output")
        except Exception as exc:  # noqa: BLE001 - nothing may reach pythonfmu
            self._fail(f"step at t={current_time:.6g} s", exc)
            self._restore_outputs()
            return False
        return True

    def _fast_step_done(self, current_time: float, good, vec) -> bool:
        """The end of a subclass's fast do_step, once its model has stepped: `good` the Real
        outputs' values (_real_outputs' order) are checked finite and kept as the last good
        ones, `vec` (the same values as a list of floats with no -0, or None) becomes
        fmi2GetReal's answer. An output that is not finite is logged by name, the outputs
        go back to the last good step's and the step fails, as in do_step."""
        self._inputs_dirty = False  # the step computed the outputs from these inputs
        if not math.isfinite(sum(good)):
            try:
                self._check_finite(self._real_outputs, "output")  # raises, naming it
            except Exception as exc:  # noqa: BLE001 - nothing may reach pythonfmu
                self._fail(f"step at t={current_time:.6g} s", exc)
                self._restore_outputs()
                return False
        self._good_outputs = good
        self._outvec = vec
        return True

    def _refuse(self, current_time, step_size) -> bool:
        if self._terminated:
            why = "fmi2DoStep after fmi2Terminate: the instance has stopped stepping"
        elif self._error is not None:
            why = f"cannot step, initialisation failed: {self._error}"
        elif not self._initialised:
            why = ("fmi2DoStep before fmi2ExitInitializationMode: call "
                   "fmi2EnterInitializationMode and fmi2ExitInitializationMode first")
        elif 0.0 < step_size < math.inf and math.isfinite(current_time):  # t + h = inf
            why = (f"communication step size h = {step_size!r} s at t = {current_time!r} s "
                   f"overflows the time (t + h is not finite)")
        else:  # also NaN and inf (h or t)
            why = (f"communication step size h = {step_size!r} s at t = {current_time!r} s "
                   f"must be a finite number > 0")
        self.log(f"{self.instance_name}: {why}", Fmi2Status.error)
        return False

    def _update_stepping(self) -> None:
        self._stepping = self._initialised and not self._terminated and self._error is None

    def _restore_outputs(self) -> None:
        """After a failed step the outputs are those of the last good step (FMI 2.0 leaves
        them undefined after fmi2Discard; an importer that reads them gets finite values)."""
        self._outvec = None
        good = self._good_outputs
        if good is None:
            return
        y = list(self._y)
        for (name, _), value in zip(self._real_outputs, good):
            if name in self._attr_bound:
                self.__dict__[name] = value
            elif name in self._listed:
                y[self._listed[name]] = value
        self._y = y

    def terminate(self):
        self._terminated = True
        self._stepping = False

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self) -> Dict[str, Any]:
        try:
            variables = {v.name: v.getter() for v in self.vars.values()}
            internal = copy.deepcopy(self.get_internal_state())
        except Exception as exc:  # noqa: BLE001 - an exception here would be fmi2Fatal
            self._fail("get FMU state", exc)
            variables, internal = {}, {}
        return {"variables": variables, "internal": internal,
                "_error": self._error, "_initialised": self._initialised,
                "_terminated": self._terminated, "_good_outputs": self._good_outputs}

    def _set_fmu_state(self, state: Dict[str, Any]):
        self._outvec = None
        try:
            by_name = {v.name: v for v in self.vars.values()}
            for name, value in state["variables"].items():
                var = by_name[name]
                if name in self._attr_bound or name in self._listed:
                    setattr(self, name, value)
                elif var.setter is not None and var.causality is not Fmi2Causality.output:
                    var.setter(value)
                # else: a computed output (custom getter; pythonfmu gives it a setter of
                # the attribute anyway): it is restored through get/set_internal_state
            self.set_internal_state(copy.deepcopy(state["internal"]))
            self._error = state["_error"]
            self._initialised = state["_initialised"]
            self._terminated = state.get("_terminated", False)
            self._good_outputs = state.get("_good_outputs")
            self._update_stepping()
            self._inputs_dirty = False  # outputs were restored with the inputs
        except Exception as exc:  # noqa: BLE001
            self._fail("set FMU state", exc)

    @staticmethod
    def _fmu_state_to_bytes(state: Dict[str, Any]) -> bytes:
        return pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)

    @staticmethod
    def _fmu_state_from_bytes(state: bytes) -> Dict[str, Any]:
        return pickle.loads(state)
