"""The system of a scenario: FMU instances and their connections, checked before any step.

:func:`build_system` resolves each instance's FMU (a project FMU is built on demand through
``cosim.builders.pyfmu``; a path is taken as it is), reads the model descriptions, connects inputs
to outputs (by name, plus the scenario's explicit connections) and checks everything the
scenario names against those descriptions: variable names, causality, type and unit of both
ends of every connection, parameters, recorded and scored variables. Problems are collected
(as FMPy's validators do) and reported as one :class:`ScenarioError` naming the file and the
first variable at fault. No binary is loaded here.

It also derives the stepping order: an instance whose outputs depend directly on an input
(``dependencies`` in the model structure; absent = depends on every input, as FMI 2.0 says)
must be stepped after the instance that feeds that input, so its outputs at a communication
point see its inputs at that point (Gauss-Seidel). Environments have such direct
feedthrough (their contact law at the tip position just reached); plant and controller
do not.
"""
from __future__ import annotations

import difflib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple

from cosim.engine.fmu_host import Fmu, FmuError
from cosim.formats import archives
from cosim.formats.scenario import ENVIRONMENTS, Scenario, ScenarioError  # noqa: F401

__all__ = ["Port", "Connection", "System", "build_system", "resolve_fmu", "ENVIRONMENTS",
           "project_fmus"]

_TYPES_FOR_VALUES = {"Real": (int, float), "Integer": (int,), "Enumeration": (int,),
                     "Boolean": (bool,), "String": (str,)}
# fmi2Integer is a C int: a value outside it would wrap silently in fmi2SetInteger
# (4294967300 -> 4) while the results recorded the value asked for
INT32 = (-2 ** 31, 2 ** 31 - 1)


def _type_problem(key: str, typ: str, value) -> Optional[str]:
    """Why `value` cannot be set on the variable `key` of type `typ` (None if it can)."""
    ok = _TYPES_FOR_VALUES.get(typ, ())
    if isinstance(value, bool) and typ != "Boolean" or not isinstance(value, ok):
        return f"{key} is {typ}, got {value!r}"
    if typ in ("Integer", "Enumeration") and not INT32[0] <= value <= INT32[1]:
        return (f"{key} = {value}: outside the range of an FMI {typ} (a 32-bit integer, "
                f"{INT32[0]} to {INT32[1]})")
    if typ == "Real" and isinstance(value, int) and abs(value) > 1.7976931348623157e308:
        return f"{key} = {value}: beyond the range of an FMI Real (a 64-bit float)"
    return None


@dataclass(frozen=True)
class Port:
    """One variable of one instance."""
    instance: str
    name: str
    variable: object      # fmpy ModelVariable

    @property
    def key(self) -> str:
        return f"{self.instance}.{self.name}"

    @property
    def type(self) -> str:
        return self.variable.type

    @property
    def unit(self) -> Optional[str]:
        u = getattr(self.variable, "unit", None)
        if u is None and getattr(self.variable, "declaredType", None) is not None:
            u = getattr(self.variable.declaredType, "unit", None)
        return u

    @property
    def causality(self) -> str:
        return self.variable.causality


@dataclass(frozen=True)
class Connection:
    source: Port          # an output
    target: Port          # an input
    explicit: bool        # written in [connections] (False: by name)

    def __str__(self):
        return f"{self.source.key} -> {self.target.key}"


@dataclass
class System:
    """Checked, not yet instantiated: what the master needs to run a scenario."""
    scenario: Scenario
    fmus: Dict[str, Fmu]                         # instance name -> Fmu (model loaded, no binary)
    connections: List[Connection]
    order: List[str]                             # Gauss-Seidel stepping order
    record: List[Port]
    metric_ports: Dict[str, Port]                # role -> port (cosim.formats.scenario.MetricsSpec)
    parameters: Dict[str, List[Tuple[Port, object]]]
    warnings: List[str] = field(default_factory=list)
    unconnected: List[str] = field(default_factory=list)   # inputs left at their start values
    constants: Dict[str, List[Tuple[Port, object]]] = field(default_factory=dict)

    def port(self, key: str) -> Port:
        inst, _, var = key.partition(".")
        return Port(inst, var, self.fmus[inst].variables[var])

    def unconnected_inputs(self) -> List[Port]:
        connected = {c.target.key for c in self.connections}
        connected |= {p.key for ps in self.constants.values() for p, _ in ps}
        out = []
        for name, fmu in self.fmus.items():
            for v in fmu.md.modelVariables:
                if v.causality == "input" and f"{name}.{v.name}" not in connected:
                    out.append(Port(name, v.name, v))
        return out


# ---------------------------------------------------------------------------- FMU files
def project_fmus() -> Dict[str, Path]:
    """Model identifier -> slave script of the project's FMUs that have a source."""
    from cosim.builders import pyfmu as build
    return build.available()


def resolve_fmu(scenario: Scenario, instance: str, builder: Optional[Callable] = None,
                fmu_dir: Optional[Path] = None) -> Path:
    """The .fmu file of `instance`: a path (relative to the scenario file) or a project
    model identifier, taken from `fmu_dir` if given (prebuilt FMUs, no build) or else
    built on demand (`builder(names) -> {name: path}`, default cosim.builders.pyfmu.ensure_built)."""
    inst = scenario.instance(instance)
    key = f"fmus.{instance}.fmu"
    if inst.is_path:
        p = Path(inst.fmu).expanduser()
        if not p.is_absolute() and scenario.source is not None:
            p = scenario.source.parent / p
        problem = archives.file_problem(p)
        if problem:
            raise scenario.error(key, f"FMU file {p} {problem}")
        return p.resolve()
    from cosim.builders import pyfmu as build
    if inst.fmu not in build.SLAVES:
        close = difflib.get_close_matches(inst.fmu, list(build.SLAVES), n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise scenario.error(key, f"unknown FMU {inst.fmu!r}; {hint}project FMUs: "
                             f"{', '.join(build.SLAVES)} (or give the path of a .fmu file)")
    if fmu_dir is not None:
        p = Path(fmu_dir) / f"{inst.fmu}.fmu"
        problem = archives.file_problem(p)
        if problem == "not found":
            raise scenario.error(key, f"FMU {inst.fmu!r} is missing: no {p}")
        if problem:
            raise scenario.error(key, f"FMU file {p} {problem}")
        return p.resolve()
    if inst.fmu not in build.available():
        raise scenario.error(key, f"FMU {inst.fmu!r} is missing: its source "
                             f"fmus/{build.SLAVES[inst.fmu]} does not exist (yet)")
    builder = builder or build.ensure_built
    try:
        return Path(builder([inst.fmu])[inst.fmu])
    except build.BuildError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else "build failed"
        raise scenario.error(key, f"cannot build FMU {inst.fmu!r}: {first}") from None


# ---------------------------------------------------------------------------- checks
# the signals ([metrics] roles) each [expect] bound is computed from
BOUND_ROLES = {
    "max_force_error": ("force_desired", "force_actual"),
    "rms_force_error": ("force_desired", "force_actual"),
    "max_position_error": ("position_desired", "position_actual"),
    "rms_position_error": ("position_desired", "position_actual"),
    "max_deflection": ("deflection",), "max_penetration": ("penetration",),
    "max_force_actual": ("force_actual",), "max_force_desired": ("force_desired",),
}

_ROLE_WORDS = {"force_desired": "desired force", "force_actual": "actual force",
               "position_desired": "desired position", "position_actual": "actual position",
               "deflection": "beam deflection", "penetration": "penetration",
               "contact": "contact signal"}


def _unscored(scenario: Scenario, ports: Mapping[str, Port]) -> List[Tuple[str, str]]:
    """A bound of [expect] whose signal does not exist would fail after the whole run as
    "not available": name the signal before the first step instead."""
    problems = []
    spec = scenario.metrics.variables()
    needs = [(f"expect.{b.metric}", b.metric, BOUND_ROLES.get(b.metric, ()))
             for b in scenario.expect.bounds]
    if scenario.expect.contact_after is not None:
        needs.append(("expect.contact_after", "contact_after", ("contact",)))
    if scenario.expect.stable:
        # the force it bounds; without a desired force, the divergence check names that
        needs.append(("expect.stable", "stable", ("force_actual",)))
    for where, metric, roles in needs:
        for role in roles:
            if role in ports:
                continue
            signal = spec.get(role)
            what = f"{signal}, which does not exist" if signal else "none is named"
            problems.append((where, f"{metric} needs the signal [metrics] {role} ({what}): "
                             f"no output is connected as the {_ROLE_WORDS[role]}; "
                             f"name it in [metrics] {role} = \"INSTANCE.OUTPUT\""))
            break
    return problems


def _unconnected(scenario: Scenario, fmus: Mapping[str, Fmu], conns: Mapping[str, Connection],
                 constant_keys) -> Tuple[List[Tuple[str, str]], List[str]]:
    """(problems of [open] inputs, the inputs neither connected, given a value nor
    declared open). An [open] entry that matches no input is an error, unless its instance
    was swapped (the list was written for the FMU that was replaced)."""
    import fnmatch
    problems: List[Tuple[str, str]] = []
    inputs = [f"{n}.{v.name}" for n, f in fmus.items() for v in f.md.modelVariables
              if v.causality == "input"]
    swapped = scenario.swapped
    for i, pattern in enumerate(scenario.open_inputs):
        inst = pattern.partition(".")[0]
        if any(fnmatch.fnmatchcase(k, pattern) for k in inputs) or inst in swapped \
                or any(c in pattern for c in "*?["):  # a pattern: whatever inputs there are
            continue
        mine = [k.partition(".")[2] for k in inputs if k.startswith(inst + ".")]
        problems.append((f"open.inputs[{i}]", f"{pattern}: {fmus[inst].model_identifier} has "
                         f"no input {pattern.partition('.')[2]!r}"
                         + ((_suggest(pattern.partition(".")[2], mine)
                             or f"; its inputs: {', '.join(mine)}") if mine else
                            "; it has no inputs")))
    left = [k for k in inputs if k not in conns and k not in constant_keys
            and not any(fnmatch.fnmatchcase(k, p) for p in scenario.open_inputs)
            and not _switched_off(scenario, fmus, k)]
    return problems, left


def _switched_off(scenario: Scenario, fmus: Mapping[str, Fmu], key: str) -> bool:
    """Whether the input `key` is one the FMU does not read: a Boolean parameter
    ``use_external_<input>`` (the controller's x_ref, force_ref) that is false, as the
    scenario or else the model description sets it."""
    inst, _, var = key.partition(".")
    switch = fmus[inst].variables.get(f"use_external_{var}")
    if switch is None or switch.causality != "parameter" or switch.type != "Boolean":
        return False
    value = scenario.instance(inst).parameter_dict.get(switch.name)
    if value is None:
        value = str(switch.start).strip().lower() in ("true", "1")
    return value is False


def _suggest(name: str, choices: Sequence[str]) -> str:
    close = difflib.get_close_matches(name, list(choices), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def _same_unit(a: Port, b: Port, fa: Fmu, fb: Fmu) -> bool:
    ua, ub = a.unit, b.unit
    if ua is None or ub is None or ua == ub:
        return True  # an undeclared unit is unspecified, not wrong (FMI 2.0)
    # different spellings of one unit: compare the unit definitions' base units
    da = {u.name: u for u in fa.md.unitDefinitions}.get(ua)
    db = {u.name: u for u in fb.md.unitDefinitions}.get(ub)
    if da is None or db is None or da.baseUnit is None or db.baseUnit is None:
        return False
    fields_ = ("kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor", "offset")
    return all(getattr(da.baseUnit, f, None) == getattr(db.baseUnit, f, None) for f in fields_)


def _dependencies(fmu: Fmu) -> Dict[str, Optional[set]]:
    """output name -> names of the inputs it depends on directly (None: all of them)."""
    deps = {}
    for u in fmu.md.outputs:
        if u.dependencies is None:
            deps[u.variable.name] = None
        else:
            deps[u.variable.name] = {d.name for d in u.dependencies if d.causality == "input"}
    return deps


def stepping_order(names: Sequence[str], fmus: Mapping[str, Fmu],
                   connections: Sequence[Connection]) -> Tuple[List[str], List[str]]:
    """Gauss-Seidel order: topological in the 'feeds an input with direct feedthrough'
    graph, ties broken by declaration order. Returns (order, warnings); an algebraic
    loop is broken at the first instance in declaration order, with a warning."""
    feed = {n: set() for n in names}  # n -> instances that must step before n
    for n in names:
        deps = _dependencies(fmus[n])
        through = set()  # inputs of n with direct feedthrough to some output
        all_inputs = {v.name for v in fmus[n].md.modelVariables if v.causality == "input"}
        for d in deps.values():
            through |= all_inputs if d is None else d
        for c in connections:
            if c.target.instance == n and c.target.name in through and c.source.instance != n:
                feed[n].add(c.source.instance)
    order, warnings = [], []
    remaining = list(names)
    while remaining:
        ready = [n for n in remaining if not (feed[n] & set(remaining))]
        if not ready:
            loop = [n for n in remaining]
            warnings.append("algebraic loop (direct feedthrough in a cycle) among "
                            f"{', '.join(loop)}: stepping {loop[0]} first with the previous "
                            f"step's values")
            ready = [loop[0]]
        order.append(ready[0])
        remaining.remove(ready[0])
    return order, warnings


def _law_point_fallback(names, fmus, conns: Dict[str, Connection], constant_keys) -> List[str]:
    """An instance that receives a contact law (its ``gap`` input is connected) but whose
    law point inputs ``law_x``, ``law_y`` nothing drives (an environment from before the
    port contract had them): connect them from its own ``tip_x``, ``tip_y``, the tip such a
    law refers to under Gauss-Seidel with the environment stepped after the plant. The plant
    then re-bases nothing, as before the law point existed. Returns the warnings."""
    warnings = []
    for n in names:
        v = fmus[n].variables
        keys = [f"{n}.law_x", f"{n}.law_y"]
        if not all(k in v and v[k].causality == "input" for k in ("law_x", "law_y")) \
                or f"{n}.gap" not in conns or any(k in conns or k in constant_keys for k in keys):
            continue
        if not all(k in v and v[k].causality == "output" for k in ("tip_x", "tip_y")):
            continue
        for var in ("x", "y"):
            conns[f"{n}.law_{var}"] = Connection(Port(n, f"tip_{var}", v[f"tip_{var}"]),
                                                 Port(n, f"law_{var}", v[f"law_{var}"]), False)
        src = conns[f"{n}.gap"].source.instance
        warnings.append(f"{src} reports no law point (law_x, law_y): {n}.law_x, law_y are "
                        f"connected from {n}.tip_x, tip_y, right under Gauss-Seidel with {src} "
                        f"stepped after {n}; under Jacobi its law is one step stale "
                        "(docs/fidelity.md)")
    return warnings


def default_record(scenario: Scenario, fmus: Mapping[str, Fmu]) -> List[str]:
    """Without [record]: the scored variables and every Real output of every instance."""
    keys = []
    for name, fmu in fmus.items():
        for v in fmu.md.modelVariables:
            if v.causality == "output" and v.type == "Real":
                k = f"{name}.{v.name}"
                if k not in keys:
                    keys.append(k)
    return keys


def build_system(scenario: Scenario, builder: Optional[Callable] = None,
                 fmu_dir: Optional[Path] = None) -> System:
    """Resolve, load and check the system of `scenario` (raise ScenarioError)."""
    fmus: Dict[str, Fmu] = {}
    for inst in scenario.instances:
        path = resolve_fmu(scenario, inst.name, builder, fmu_dir)
        try:
            fmus[inst.name] = Fmu(path, inst.name)
        except FmuError as exc:
            raise scenario.error(f"fmus.{inst.name}.fmu", str(exc)) from None
        except Exception as exc:  # noqa: BLE001 - FMPy raises plain exceptions on bad files
            raise scenario.error(f"fmus.{inst.name}.fmu",
                                 f"cannot read the model description of {path}: {exc}") from None
    problems: List[Tuple[str, str]] = []  # (key, message)
    names = [i.name for i in scenario.instances]

    def port(key: str, where: str, causality: Optional[Sequence[str]] = None) -> Optional[Port]:
        inst, _, var = key.partition(".")
        fmu = fmus[inst]
        v = fmu.variables.get(var)
        if v is None:
            problems.append((where, f"{key}: {fmu.model_identifier} has no variable {var!r}"
                             + _suggest(var, list(fmu.variables))))
            return None
        p = Port(inst, var, v)
        if causality is not None and v.causality not in causality:
            problems.append((where, f"{key} is {v.causality}, not {' or '.join(causality)}"))
            return None
        return p

    # -- constant inputs: set once at initialisation, never connected
    constants: Dict[str, List[Tuple[Port, object]]] = {}
    for inst in scenario.instances:
        constants[inst.name] = []
        for cname, value in inst.inputs:
            where = f"fmus.{inst.name}.inputs.{cname}"
            p = port(f"{inst.name}.{cname}", where, ("input",))
            if p is None:
                continue
            problem = _type_problem(p.key, p.type, value)
            if problem:
                problems.append((where, problem))
                continue
            constants[inst.name].append((p, value))
    constant_keys = {p.key for ps in constants.values() for p, _ in ps}

    # -- connections: explicit first, then by name for the inputs not yet driven
    conns: Dict[str, Connection] = {}
    for target, source in scenario.connections:
        where = f"connections.{target}"
        t = port(target, where, ("input",))
        s = port(source, where, ("output",))
        if t is not None and s is not None:
            if t.key in constant_keys:
                problems.append((where, f"{t.key} is a constant input (fmus.{t.instance}."
                                 f"inputs) and cannot also be connected"))
            conns[t.key] = Connection(s, t, True)
    if scenario.auto_connect:
        outputs: Dict[str, List[Port]] = {}
        for n in names:
            for v in fmus[n].md.modelVariables:
                if v.causality == "output":
                    outputs.setdefault(v.name, []).append(Port(n, v.name, v))
        for n in names:
            for v in fmus[n].md.modelVariables:
                key = f"{n}.{v.name}"
                if v.causality != "input" or key in conns or key in constant_keys:
                    continue
                srcs = [p for p in outputs.get(v.name, []) if p.instance != n]
                if len(srcs) == 1:
                    conns[f"{n}.{v.name}"] = Connection(srcs[0], Port(n, v.name, v), False)
                elif len(srcs) > 1:
                    problems.append((f"connections.{n}.{v.name}",
                                     f"input {n}.{v.name} matches the outputs "
                                     f"{', '.join(p.key for p in srcs)}; connect it explicitly"))
    fallback_warnings = _law_point_fallback(names, fmus, conns, constant_keys)
    for c in conns.values():
        where = f"connections.{c.target.key}"
        if c.source.instance == c.target.instance:  # legal, but rarely what was meant
            fallback_warnings.append(
                f"{scenario.where}: {where}: {c.source.key} -> {c.target.key} connects "
                f"{c.source.instance}'s output to its own input: the input gets the output "
                "of the step before (a one-step delay)")
        if c.source.type != c.target.type:
            problems.append((where, f"type mismatch: {c.source.key} is {c.source.type}, "
                             f"{c.target.key} is {c.target.type}"))
        elif not _same_unit(c.source, c.target, fmus[c.source.instance], fmus[c.target.instance]):
            problems.append((where, f"unit mismatch: {c.source.key} [{c.source.unit}] -> "
                             f"{c.target.key} [{c.target.unit}]"))
        if c.source.type not in ("Real", "Integer", "Boolean"):
            problems.append((where, f"{c.source.type} connections are not supported"))

    # an input nothing drives runs on its start value unnoticed (a controller whose ports
    # have names of their own: every torque zero); after the connections' own problems,
    # so that a misspelled connection, the cause, is the one named first
    open_problems, unconnected = _unconnected(scenario, fmus, conns, constant_keys)
    problems += open_problems
    if unconnected:
        inst = unconnected[0].partition(".")[0]
        problems.append((f"fmus.{inst}", f"inputs neither connected nor given a value: "
                         f"{', '.join(unconnected)}; connect them in [connections] "
                         f"(\"{unconnected[0]}\" = \"INSTANCE.OUTPUT\"), give them a value in "
                         f"[fmus.{inst}.inputs], or list them in [open] inputs"))

    # -- parameters
    params: Dict[str, List[Tuple[Port, object]]] = {}
    for inst in scenario.instances:
        params[inst.name] = []
        for pname, value in inst.parameters:
            where = f"fmus.{inst.name}.parameters.{pname}"
            fmu = fmus[inst.name]
            v = fmu.variables.get(pname)
            if v is None:
                problems.append((where, f"{fmu.model_identifier} has no parameter {pname!r}"
                                 + _suggest(pname, [x.name for x in fmu.md.modelVariables
                                                    if x.causality == "parameter"])))
                continue
            if v.causality != "parameter" or v.variability == "constant":
                problems.append((where, f"{inst.name}.{pname} is a {v.variability} "
                                 f"{v.causality}, not a parameter that can be set"))
                continue
            problem = _type_problem(f"{inst.name}.{pname}", v.type, value)
            if problem:
                problems.append((where, problem))
                continue
            params[inst.name].append((Port(inst.name, pname, v), value))

    # -- recorded and scored variables
    record_keys = list(scenario.record) if scenario.record is not None else \
        default_record(scenario, fmus)
    swapped = scenario.swapped
    dropped = [k for k in record_keys if k.partition(".")[0] in swapped
               and k.partition(".")[2] not in fmus[k.partition(".")[0]].variables]
    if dropped:  # the record was written for the FMU that was replaced, as its parameters
        record_keys = [k for k in record_keys if k not in dropped]
        fallback_warnings.append(f"not recorded: {', '.join(dropped)} (the FMU swapped in "
                                 f"has no such variable)")
    record = []
    for i, key in enumerate(record_keys):
        p = port(key, f"record.variables[{i}]" if scenario.record is not None else "record")
        if p is not None:
            if p.type == "String":
                problems.append((f"record.variables[{i}]", f"{key} is a String; only numbers "
                                 "can be recorded"))
            else:
                record.append(p)
    metric_ports = {}
    for role, key in scenario.metrics.variables().items():
        if role not in scenario.metrics.explicit:  # a default: score it only if it exists
            inst, _, var = key.partition(".")
            if inst not in fmus or var not in fmus[inst].variables:
                continue
        p = port(key, f"metrics.{role}")
        if p is not None:
            metric_ports[role] = p
            if p.key not in {r.key for r in record}:
                record.append(p)  # scored variables are always recorded

    problems += _unscored(scenario, metric_ports)
    if problems:
        key, msg = problems[0]
        more = f" (and {len(problems) - 1} more problem{'s' * (len(problems) > 2)})" \
            if len(problems) > 1 else ""
        err = scenario.error(key, msg + more)
        err.problems = [f"{scenario.where}: {k}: {m}" for k, m in problems]
        raise err

    connections = list(conns.values())
    order, warnings = stepping_order(names, fmus, connections)
    warnings = fallback_warnings + warnings
    system = System(scenario, fmus, connections, order, record, metric_ports, params, warnings,
                    constants=constants)
    system.unconnected = [p.key for p in system.unconnected_inputs()]
    return system
