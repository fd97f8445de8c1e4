"""Scenario files (TOML) read into plain, frozen dataclasses.

A scenario names the FMU instances and their parameters, the connections, the step size and
stop time, what to record, how to score the run and what to expect of it. This module only
reads and checks the file's own structure; names, causalities, types and units are checked
against the model descriptions in ``cosim.engine.system``. Every problem is a :class:`ScenarioError`
whose message starts with the file and the key: ``rigid-30s.toml: fmus.plant.fmu: ...``.

Schema (every table but ``[fmus]`` is optional)::

    name = "rigid-30s"                  # default: the file name without .toml
    description = "one line"
    [paper]                             # the paper's figures, for the comparison table
    max_force_error = 0.02              # any metric name -> the paper's value
    source = "Figs. 7-8"
    [simulation]
    start = 0.0
    stop = 30.0                         # [s]
    step = 0.002                        # communication step [s]
    algorithm = "gauss-seidel"          # or "jacobi"
    coupling = "local-impedance"        # or "iterative" (FMU state rollback)
    max_iterations = 10                 # iterative coupling only
    tolerance = 1e-9                    # iterative coupling only (relative, on exchanged values)
    [fmus.plant]                        # one table per instance; the key is the instance name
    fmu = "FlexibleManipulator"         # a project FMU (built on demand) or a path to a .fmu
    [fmus.plant.parameters]
    n_s = 4
    [fmus.plant.inputs]                 # constant inputs: not connected, set at initialisation
    cutting_force = 0.0
    [connections]                       # input = output, added to the automatic connections
    "environment.tip_x" = "plant.tip_x"
    [open]                              # inputs deliberately left at their start values
    inputs = ["controller.x_ref"]       # (a run refuses any other input nothing drives)
    [record]
    variables = ["plant.tip_x", "controller.x_des"]
    interval = 0.01                     # [s] record every 5th step (default: every step)
    [metrics]
    window = [2.0, 30.0]                # errors are taken over this time window [s]
    force_desired = "controller.force_des"
    force_actual = "environment.force_normal"
    position_desired = "controller.x_des"
    position_actual = "plant.tip_x"
    deflection = "plant.beam_deflection"
    penetration = "environment.penetration"
    contact = "environment.force_normal"   # in contact while this exceeds contact_threshold
    contact_threshold = 1e-3
    [expect]
    max_force_error = 0.04              # a number: upper bound on that metric
    max_deflection = {min = 0.01, max = 0.3}   # or a table with min and/or max
    contact_after = 1.0                 # in contact at every recorded point after 1 s
    stable = true                       # reached the stop time, finite, forces bounded
    stable_force_factor = 5.0           # bounded: at most 5 x the peak desired force
    stable_force_limit = 10.0           # and at most 10 N [N], whatever is desired

Connections: with ``auto_connect = true`` (the default, top level) every input is connected
to the output of the same name of another instance when exactly one instance has one; the
``[connections]`` table adds to that and overrides it for the inputs it names. An input
that is neither connected nor given a value (``[fmus.NAME.inputs]``) stops the run before
it steps unless ``[open] inputs`` lists it (``fnmatch`` patterns: ``"controller.*_ref"``).
"""
from __future__ import annotations

import dataclasses
import math
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Sequence, Tuple, Union

from cosim.errors import ScenarioError  # noqa: F401 - re-exported

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "ScenarioError", "Scenario", "Instance", "Simulation", "MetricsSpec", "Bound",
    "Expect", "load", "loads", "resolve", "shipped", "SCENARIO_DIR", "ALGORITHMS",
    "COUPLINGS", "METRIC_NAMES", "parse_assignment",
]

SCENARIO_DIR = Path(__file__).resolve().parents[1] / "scenarios"
ALGORITHMS = ("gauss-seidel", "jacobi")
# more communication steps than a double counts exactly (2**53) is a typing error, and an
# infinite count (stop - start overflowing) would stop nothing
MAX_STEPS = 2.0 ** 53
# --environment short names -> model identifiers
ENVIRONMENTS = {
    "rigid": "RigidEnvironment",
    "deformable": "DeformableEnvironment",
    "nonuniform": "NonuniformEnvironment",
}
# coupling schemes the master knows (cosim.engine.algorithms.COUPLINGS may register more)
COUPLINGS = ("local-impedance", "iterative")
# metrics that [expect] and [paper] may name (see cosim.results.metrics)
METRIC_NAMES = (
    "max_force_error", "rms_force_error", "max_position_error", "rms_position_error",
    "max_deflection", "max_penetration", "max_force_actual", "max_force_desired",
    "wall_time_s", "real_time_factor",
)
# a name that becomes DIR/NAME.csv, .json, ...: one file name inside DIR (no "..", no
# separator, NUL or newline: \Z, since "$" also matches before a final newline), not hidden
# and not read as an option, short enough for its longest suffix
_FILE_NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,127}\Z")
FILE_NAME_RULE = ("a file-name-safe string (1 to 128 letters, digits, '_', '.' or '-', "
                  "not starting with '.' or '-')")


def file_name_safe(name) -> bool:
    """Whether `name` (a scenario's or a study's) may name files inside the output folder."""
    return isinstance(name, str) and _FILE_NAME.match(name) is not None


_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*\Z")


# ---------------------------------------------------------------------------- dataclasses
@dataclass(frozen=True)
class Instance:
    name: str
    fmu: str                                  # model identifier or path (as written)
    parameters: Tuple[Tuple[str, Any], ...] = ()
    inputs: Tuple[Tuple[str, Any], ...] = ()   # constant inputs (never connected)

    @property
    def parameter_dict(self) -> Dict[str, Any]:
        return dict(self.parameters)

    @property
    def is_path(self) -> bool:
        return self.fmu.endswith(".fmu") or "/" in self.fmu or "\\" in self.fmu


@dataclass(frozen=True)
class Simulation:
    start: float = 0.0
    stop: float = 1.0
    step: float = 0.002
    algorithm: str = "gauss-seidel"
    coupling: str = "local-impedance"
    max_iterations: int = 10
    tolerance: float = 1e-9

    @property
    def n_steps(self) -> int:
        return int(round((self.stop - self.start) / self.step))


@dataclass(frozen=True)
class MetricsSpec:
    window: Optional[Tuple[float, float]] = None      # None: (start, stop)
    force_desired: Optional[str] = "controller.force_des"
    force_actual: Optional[str] = "environment.force_normal"
    position_desired: Optional[str] = "controller.x_des"
    position_actual: Optional[str] = "plant.tip_x"
    deflection: Optional[str] = "plant.beam_deflection"
    penetration: Optional[str] = "environment.penetration"
    contact: Optional[str] = "environment.force_normal"
    contact_threshold: float = 1e-3
    explicit: Tuple[str, ...] = ()    # roles written in the file (others are defaults)

    def variables(self) -> Dict[str, str]:
        """role -> 'instance.variable' for the roles that are set."""
        roles = ("force_desired", "force_actual", "position_desired", "position_actual",
                 "deflection", "penetration", "contact")
        return {r: getattr(self, r) for r in roles if getattr(self, r)}


@dataclass(frozen=True)
class Bound:
    metric: str
    min: Optional[float] = None
    max: Optional[float] = None


@dataclass(frozen=True)
class Expect:
    bounds: Tuple[Bound, ...] = ()
    contact_after: Optional[float] = None
    stable: Optional[bool] = None
    # a run is unstable when the actual force exceeds this multiple of the peak desired force
    stable_force_factor: float = 5.0
    # ... or this absolute force [N], whatever the desired force (a desired force that is
    # itself absurd must not make the check blind): 20 x what the beam carries at 0.2 L
    stable_force_limit: float = 10.0

    @property
    def empty(self) -> bool:
        return not self.bounds and self.contact_after is None and self.stable is None


@dataclass(frozen=True)
class Scenario:
    """A scenario file as frozen data: ``simulation`` ([simulation]), ``instances`` (one per
    [fmus.NAME] table: FMU, parameters, constant inputs), ``connections``, ``record``,
    ``metrics``, ``expect`` and ``paper``. Change it with the ``with_*`` methods (or
    :func:`cosim.vary`), which return a new Scenario."""
    name: str
    source: Optional[Path]
    description: str = ""
    simulation: Simulation = field(default_factory=Simulation)
    instances: Tuple[Instance, ...] = ()
    connections: Tuple[Tuple[str, str], ...] = ()     # (target input, source output)
    auto_connect: bool = True
    record: Optional[Tuple[str, ...]] = None          # None: the default set (cosim.engine.system)
    metrics: MetricsSpec = field(default_factory=MetricsSpec)
    expect: Expect = field(default_factory=Expect)
    paper: Tuple[Tuple[str, Any], ...] = ()
    # (key, option) of values given on the command line, not in the file: a message about
    # key names the option ("--set controller.force_max=-1"), not the file
    origins: Tuple[Tuple[str, str], ...] = field(default=(), compare=False)
    record_interval: Optional[float] = None           # [record] interval [s]; None: every step
    # [open] inputs: 'instance.input' patterns left unconnected on purpose
    open_inputs: Tuple[str, ...] = ()

    # -- the file in messages
    @property
    def where(self) -> str:
        return str(self.source) if self.source else f"<scenario {self.name}>"

    def error(self, key: str, message: str) -> ScenarioError:
        origin = dict(self.origins).get(key)
        if origin is not None:
            return ScenarioError(f"command line: {origin}: {message}")
        return ScenarioError(f"{self.where}: {key}: {message}")

    def instance(self, name: str) -> Instance:
        for inst in self.instances:
            if inst.name == name:
                return inst
        raise self.error(f"fmus.{name}", f"no instance {name!r}; instances: "
                         + ", ".join(i.name for i in self.instances))

    @property
    def paper_dict(self) -> Dict[str, Any]:
        return dict(self.paper)

    @property
    def swapped(self) -> Dict[str, str]:
        """Instance -> the FMU put in place of the scenario's own (--environment,
        --controller, --fmu, ``replace=``), as given."""
        names = [k.split(".")[1] for k, _ in self.origins
                 if k.startswith("fmus.") and k.endswith(".fmu") and k.count(".") == 2]
        return {n: self.instance(n).fmu for n in dict.fromkeys(names)}

    @property
    def as_written(self) -> bool:
        """No FMU swapped and no parameter overridden: the experiment the file describes
        (the paper's figures apply to a shipped one only then)."""
        return not any(k.startswith("fmus.") for k, _ in self.origins)

    # -- variations (command-line options)
    def with_fmu(self, instance: str, fmu: str, origin: Optional[str] = None) -> "Scenario":
        """Swap the FMU of `instance`; its parameters are dropped, as they belong to the
        model being replaced."""
        self.instance(instance)  # exists?
        insts = tuple(Instance(i.name, fmu, (), i.inputs) if i.name == instance else i
                      for i in self.instances)
        return dataclasses.replace(self, instances=insts, origins=self.origins + (
            (f"fmus.{instance}.fmu", origin or f"{instance} FMU {fmu}"),))

    def with_parameters(self, assignments: Mapping[str, Any]) -> "Scenario":
        """Override parameters: {'instance.parameter': value}."""
        by_name = {i.name: dict(i.parameters) for i in self.instances}
        origins = []
        for key, value in assignments.items():
            inst, _, par = key.partition(".")
            if inst not in by_name or not par:
                raise ScenarioError(
                    f"command line: --set {key}: expected INSTANCE.PARAMETER with INSTANCE one "
                    f"of {', '.join(by_name)}")
            by_name[inst][par] = value
            origins.append((f"fmus.{inst}.parameters.{par}", f"--set {key}={value!r}"))
        insts = tuple(Instance(i.name, i.fmu, tuple(by_name[i.name].items()), i.inputs)
                      for i in self.instances)
        return dataclasses.replace(self, instances=insts, origins=self.origins + tuple(origins))

    def with_simulation(self, **changes) -> "Scenario":
        """Change [simulation] values from the command line (messages name the option)."""
        sim = dataclasses.replace(self.simulation, **changes)
        _check_simulation(sim, "command line", option=True)
        return dataclasses.replace(self, simulation=sim)

    def with_record_interval(self, interval: Optional[float]) -> "Scenario":
        _check_interval(interval, self.simulation, "command line", "--record-interval")
        return dataclasses.replace(self, record_interval=interval)


# ---------------------------------------------------------------------------- parsing helpers
class _Reader:
    """Reads typed values out of a TOML table, naming file and key in every error."""

    def __init__(self, where: str):
        self.where = where

    def fail(self, key: str, message: str) -> ScenarioError:
        return ScenarioError(f"{self.where}: {key}: {message}")

    def table(self, parent: Mapping, key: str, path: str, required: bool = False) -> Dict:
        value = parent.get(key)
        if value is None:
            if required:
                raise self.fail(path, "missing table")
            return {}
        if not isinstance(value, dict):
            raise self.fail(path, f"expected a table, got {_type(value)}")
        return value

    def unknown(self, table: Mapping, known: Sequence[str], path: str) -> None:
        for key in table:
            if key not in known:
                import difflib
                close = difflib.get_close_matches(key, known, n=1)
                hint = f"; did you mean {close[0]!r}?" if close else \
                    f"; known keys: {', '.join(known)}"
                raise self.fail(f"{path}.{key}" if path else key, "unknown key" + hint)

    def number(self, table: Mapping, key: str, path: str, default=None, positive=False,
               required=False) -> Optional[float]:
        if key not in table:
            if required:
                raise self.fail(path, "missing")
            return default
        v = table[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.fail(path, f"expected a finite number, got {v!r}")
        if positive and not v > 0:
            raise self.fail(path, f"must be > 0, got {v!r}")
        return float(v)

    def string(self, table: Mapping, key: str, path: str, default=None, choices=None):
        if key not in table:
            return default
        v = table[key]
        if not isinstance(v, str):
            raise self.fail(path, f"expected a string, got {v!r}")
        if choices is not None and v not in choices:
            raise self.fail(path, f"{v!r} is not one of {', '.join(choices)}")
        return v

    def boolean(self, table: Mapping, key: str, path: str, default=None):
        if key not in table:
            return default
        v = table[key]
        if not isinstance(v, bool):
            raise self.fail(path, f"expected true or false, got {v!r}")
        return v

    def variable(self, value: Any, path: str) -> str:
        if not isinstance(value, str) or value.count(".") < 1 or value.startswith(".") \
                or value.endswith("."):
            raise self.fail(path, f"expected 'instance.variable', got {value!r}")
        return value


def _type(v) -> str:
    return {dict: "a table", list: "an array", str: "a string", bool: "a boolean",
            int: "an integer", float: "a number"}.get(type(v), type(v).__name__)


def _flatten(table: Mapping, prefix: str = "") -> Dict[str, Any]:
    """{'environment': {'tip_x': 'plant.tip_x'}} -> {'environment.tip_x': 'plant.tip_x'}
    (unquoted dotted keys in [connections] become nested tables in TOML)."""
    out = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _check_simulation(sim: Simulation, where: str, option: bool = False) -> None:
    r = _Reader(where)
    if option:  # command-line values: name the option, not the table
        r.fail = lambda key, message: ScenarioError(
            f"{where}: --{key.rpartition('.')[2]}: {message}")
    for key in ("start", "stop", "step"):
        v = getattr(sim, key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise r.fail(f"simulation.{key}", f"expected a finite number of seconds, got {v!r}")
    if not sim.step > 0:
        raise r.fail("simulation.step", f"must be > 0 s, got {sim.step!r}")
    if not sim.stop > sim.start:
        raise r.fail("simulation.stop", f"must be after start = {sim.start} s, got {sim.stop!r}")
    n = (sim.stop - sim.start) / sim.step
    if not n <= MAX_STEPS:  # inf too: stop - start can overflow
        raise r.fail("simulation.stop", f"stop - start = {sim.stop - sim.start:g} s is more "
                     f"than 2**53 steps of {sim.step:g} s")
    if round(n) < 1:
        raise r.fail("simulation.step", f"step = {sim.step:g} s is longer than the run, "
                     f"stop - start = {sim.stop - sim.start:g} s")
    if abs(n - round(n)) > 1e-6 * max(1.0, n):
        raise r.fail("simulation.stop", f"stop - start = {sim.stop - sim.start:g} s is not a "
                     f"whole number of steps of {sim.step:g} s")
    if sim.algorithm not in ALGORITHMS:
        raise r.fail("simulation.algorithm",
                     f"{sim.algorithm!r} is not one of {', '.join(ALGORITHMS)}")
    if sim.max_iterations < 1:
        raise r.fail("simulation.max_iterations", f"must be >= 1, got {sim.max_iterations!r}")


def _check_interval(interval: Optional[float], sim: Simulation, where: str, key: str) -> None:
    """[record] interval: a whole number of communication steps."""
    if interval is None:
        return
    if isinstance(interval, bool) or not isinstance(interval, (int, float)) \
            or not math.isfinite(interval) or not interval > 0:
        raise ScenarioError(f"{where}: {key}: expected a finite number of seconds > 0, "
                            f"got {interval!r}")
    span = sim.stop - sim.start
    if interval > span * (1 + 1e-9):  # longer than the run: it would record the start only
        raise ScenarioError(f"{where}: {key}: {interval:g} s is longer than the run "
                            f"({span:g} s from start to stop)")
    n = interval / sim.step
    if n < 1 - 1e-6:
        raise ScenarioError(f"{where}: {key}: {interval:g} s is shorter than the "
                            f"communication step of {sim.step:g} s")
    if round(n) < 1 or abs(n - round(n)) > 1e-6 * max(1.0, n):
        raise ScenarioError(f"{where}: {key}: {interval:g} s is not a whole number of "
                            f"communication steps of {sim.step:g} s")


# ---------------------------------------------------------------------------- loader
_TOP = ("name", "description", "paper", "simulation", "fmus", "connections", "auto_connect",
        "open", "record", "metrics", "expect")
_SIM = ("start", "stop", "step", "algorithm", "coupling", "max_iterations", "tolerance")
_METRICS = ("window",) + tuple(f.name for f in dataclasses.fields(MetricsSpec)
                               if f.name not in ("window", "explicit"))
_EXPECT_SPECIAL = ("contact_after", "stable", "stable_force_factor", "stable_force_limit")


def loads(text: str, source: Optional[Union[str, Path]] = None, name: Optional[str] = None) -> Scenario:
    """Parse scenario TOML text; `source` (a path) is used in messages and to resolve
    relative FMU paths."""
    try:
        return _loads(text, source, name)
    except RecursionError:  # tables or arrays nested a thousand deep: tomllib recurses
        where = str(source) if source is not None else f"<scenario {name or 'text'}>"
        raise ScenarioError(f"{where}: malformed TOML: nested too deeply") from None


def _loads(text: str, source, name) -> Scenario:
    src = Path(source) if source is not None else None
    where = str(src) if src is not None else f"<scenario {name or 'text'}>"
    r = _Reader(where)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where}: malformed TOML: {exc}") from None
    r.unknown(doc, _TOP, "")

    sc_name = doc.get("name", name or (src.stem if src else "scenario"))
    if not file_name_safe(sc_name):
        raise r.fail("name", f"expected {FILE_NAME_RULE}, got {sc_name!r}")
    description = r.string(doc, "description", "description", default="")

    # [simulation]
    t = r.table(doc, "simulation", "simulation")
    r.unknown(t, _SIM, "simulation")
    max_it = t.get("max_iterations", 10)
    if isinstance(max_it, bool) or not isinstance(max_it, int):
        raise r.fail("simulation.max_iterations", f"expected an integer, got {max_it!r}")
    sim = Simulation(
        start=r.number(t, "start", "simulation.start", 0.0),
        stop=r.number(t, "stop", "simulation.stop", 1.0),
        step=r.number(t, "step", "simulation.step", 0.002, positive=True),
        algorithm=r.string(t, "algorithm", "simulation.algorithm", "gauss-seidel", ALGORITHMS),
        coupling=r.string(t, "coupling", "simulation.coupling", "local-impedance"),
        max_iterations=max_it,
        tolerance=r.number(t, "tolerance", "simulation.tolerance", 1e-9, positive=True),
    )
    _check_simulation(sim, where)

    # [fmus.*]
    fm = r.table(doc, "fmus", "fmus", required=True)
    if not fm:
        raise r.fail("fmus", "no FMU instances")
    instances = []
    for iname, spec in fm.items():
        path = f"fmus.{iname}"
        if not _NAME_RE.match(iname):
            raise r.fail(path, "instance names are letters, digits and _ (not starting "
                         "with a digit)")
        if not isinstance(spec, dict):
            raise r.fail(path, f"expected a table with fmu = ..., got {_type(spec)}")
        r.unknown(spec, ("fmu", "parameters", "inputs"), path)
        fmu = spec.get("fmu")
        if not isinstance(fmu, str) or not fmu:
            raise r.fail(f"{path}.fmu", "missing: a model identifier (e.g. "
                         "\"RigidEnvironment\") or a path to a .fmu file")
        params = r.table(spec, "parameters", f"{path}.parameters")
        for pname, pval in params.items():
            if isinstance(pval, (dict, list)) or (isinstance(pval, float) and not math.isfinite(pval)):
                raise r.fail(f"{path}.parameters.{pname}",
                             f"expected a number, boolean or string, got {pval!r}")
        consts = r.table(spec, "inputs", f"{path}.inputs")
        for cname, cval in consts.items():
            if isinstance(cval, (dict, list, str)) or (isinstance(cval, float) and not math.isfinite(cval)):
                raise r.fail(f"{path}.inputs.{cname}", f"expected a number or boolean, got {cval!r}")
        instances.append(Instance(iname, fmu, tuple(params.items()), tuple(consts.items())))
    names = [i.name for i in instances]

    def check_var(value, key):
        v = r.variable(value, key)
        inst = v.split(".", 1)[0]
        if inst not in names:
            raise r.fail(key, f"{v!r}: no instance {inst!r}; instances: {', '.join(names)}")
        return v

    # connections
    auto = r.boolean(doc, "auto_connect", "auto_connect", True)
    conns = []
    ct = r.table(doc, "connections", "connections")
    for target, source_ in _flatten(ct).items():
        key = f"connections.{target}"
        conns.append((check_var(target, key), check_var(source_, key)))

    # [open]: inputs left unconnected on purpose (checked against the FMUs in build_system)
    ot = r.table(doc, "open", "open")
    r.unknown(ot, ("inputs",), "open")
    open_inputs = ot.get("inputs", [])
    if not isinstance(open_inputs, list):
        raise r.fail("open.inputs", f"expected an array of 'instance.input', got "
                     f"{_type(open_inputs)}")
    open_inputs = tuple(check_var(v, f"open.inputs[{i}]") for i, v in enumerate(open_inputs))

    # [record]
    rt = r.table(doc, "record", "record")
    r.unknown(rt, ("variables", "interval"), "record")
    record = None
    if "variables" in rt:
        vs = rt["variables"]
        if not isinstance(vs, list):
            raise r.fail("record.variables", f"expected an array of 'instance.variable', got {_type(vs)}")
        record = tuple(check_var(v, f"record.variables[{i}]") for i, v in enumerate(vs))
        if len(set(record)) != len(record):
            dup = sorted({v for v in record if record.count(v) > 1})
            raise r.fail("record.variables", f"recorded twice: {', '.join(dup)}")
    record_interval = r.number(rt, "interval", "record.interval", positive=True)
    _check_interval(record_interval, sim, where, "record.interval")

    # [metrics]
    mt = r.table(doc, "metrics", "metrics")
    r.unknown(mt, _METRICS, "metrics")
    window = None
    if "window" in mt:
        w = mt["window"]
        if not (isinstance(w, list) and len(w) == 2 and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in w) and w[0] < w[1]):
            raise r.fail("metrics.window", f"expected [t_start, t_stop] with t_start < t_stop, got {w!r}")
        if w[0] < sim.start or w[1] > sim.stop + 1e-12:
            raise r.fail("metrics.window", f"{w!r} is outside the simulated time "
                         f"[{sim.start:g}, {sim.stop:g}] s")
        window = (float(w[0]), float(w[1]))
    mkw: Dict[str, Any] = {"window": window}
    for role in _METRICS[1:]:
        if role == "contact_threshold":
            mkw[role] = r.number(mt, role, f"metrics.{role}", 1e-3)
        elif role in mt:
            v = mt[role]
            mkw[role] = None if v == "" else check_var(v, f"metrics.{role}")
    mkw["explicit"] = tuple(k for k in mt if k not in ("window", "contact_threshold"))
    metrics = MetricsSpec(**mkw)

    # [expect]
    et = r.table(doc, "expect", "expect")
    bounds = []
    for key, v in et.items():
        path = f"expect.{key}"
        if key in _EXPECT_SPECIAL:
            continue
        if key not in METRIC_NAMES:
            r.unknown({key: v}, METRIC_NAMES + _EXPECT_SPECIAL, "expect")
        if isinstance(v, dict):
            r.unknown(v, ("min", "max"), path)
            lo = r.number(v, "min", f"{path}.min")
            hi = r.number(v, "max", f"{path}.max")
            if lo is None and hi is None:
                raise r.fail(path, "give min and/or max")
            bounds.append(Bound(key, lo, hi))
        else:
            bounds.append(Bound(key, None, r.number(et, key, path)))
    contact_after = r.number(et, "contact_after", "expect.contact_after")
    if contact_after is not None and not (sim.start <= contact_after < sim.stop):
        raise r.fail("expect.contact_after", f"{contact_after:g} s is outside the run "
                     f"[{sim.start:g}, {sim.stop:g}) s")
    expect = Expect(tuple(bounds), contact_after, r.boolean(et, "stable", "expect.stable"),
                    r.number(et, "stable_force_factor", "expect.stable_force_factor", 5.0,
                             positive=True),
                    r.number(et, "stable_force_limit", "expect.stable_force_limit", 10.0,
                             positive=True))

    # [paper]
    pt = r.table(doc, "paper", "paper")
    for key, v in pt.items():
        if key not in METRIC_NAMES + ("source", "note"):
            r.unknown({key: v}, METRIC_NAMES + ("source", "note"), "paper")
        if key in METRIC_NAMES:
            r.number(pt, key, f"paper.{key}")

    return Scenario(name=sc_name, source=src, description=description, simulation=sim,
                    instances=tuple(instances), connections=tuple(conns), auto_connect=auto,
                    record=record, metrics=metrics, expect=expect, paper=tuple(pt.items()),
                    record_interval=record_interval, open_inputs=open_inputs)


def read_text(path: Path, error: type, kind: str) -> str:
    """The text of a `kind` file ("scenario", "study"), or `error` in one line."""
    from cosim.formats.archives import file_problem
    problem = file_problem(path)
    if problem and problem != "not found":  # /dev/zero or a FIFO: read forever, or blocks
        raise error(f"{path}: the {kind} file is {problem}")
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error(f"{path}: no such {kind} file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: cannot read: {exc}") from None


def resolve_file(name_or_file: str, files: Dict[str, Path], error: type, kind: str,
                 kinds: str) -> Path:
    """The file meant by `name_or_file`: a path as given, or a shipped one by name
    (`files`, name -> file); `error` naming the closest shipped name otherwise."""
    p = Path(name_or_file)
    if p.suffix == ".toml" or p.exists() or "/" in name_or_file:
        return p
    if name_or_file in files:
        return files[name_or_file]
    import difflib
    close = difflib.get_close_matches(name_or_file, list(files), n=1)
    hint = f"did you mean {close[0]!r}? " if close else ""
    raise error(f"{name_or_file}: unknown {kind}; {hint}shipped {kinds}: "
                f"{', '.join(files) or 'none'} (or give the path of a .toml file)")


def load(path: Union[str, Path]) -> Scenario:
    path = Path(path)
    return loads(read_text(path, ScenarioError, "scenario"), source=path)


def shipped() -> Dict[str, Path]:
    """Name -> file of the scenarios that ship with the package."""
    return {p.stem: p for p in sorted(SCENARIO_DIR.glob("*.toml"))}


def resolve(name_or_file: str) -> Scenario:
    """A shipped scenario by name, or a TOML scenario file by path."""
    if Path(name_or_file).suffix == ".ssp":
        raise ScenarioError(f"{name_or_file}: an SSP archive: load it with cosim.load "
                            f"(cosim.formats.load), which reads both formats")
    return load(resolve_file(name_or_file, shipped(), ScenarioError, "scenario",
                             "scenarios"))


def parse_assignment(text: str) -> Tuple[str, Any]:
    """'plant.n_s=4' -> ('plant.n_s', 4); the value is read as a TOML value (numbers,
    true/false, "strings"), or taken as a bare string."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key or "." not in key:
        raise ScenarioError(f"--set {text}: expected INSTANCE.PARAMETER=VALUE")
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    except RecursionError:
        raise ScenarioError(f"--set {key}: the value is nested too deeply") from None
    return key, parsed
