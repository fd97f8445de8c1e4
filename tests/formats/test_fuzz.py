"""Property-based fuzzing (hypothesis), held to a time budget (about a minute in all):

- scenario TOML generated from the scenario schema (cosim/formats/scenario.py), then mutated: wrong
  types, missing and unknown tables and keys, extreme and non-finite numbers, unicode names,
  truncated text. Parsing gives a Scenario or a ScenarioError, nothing else; a run through
  ``cosim.cli.main`` (stand-in FMUs, a 10 ms stop) ends with exit status 0, 1 or 2;
- random sequences of inputs and step sizes (NaN, +-inf, +-1e300, subnormals, zero and
  negative steps) on every slave class in this process, and with a smaller budget on built
  FMUs through FMPy: no exception escapes a call, a step that is not > 0 is refused, no
  output is ever non-finite (after a refused step the last valid ones), and the instance
  steps again after its state is restored.
"""
import math
import string

import pytest
from hypothesis import assume, HealthCheck, event, given, settings
from hypothesis import strategies as st
from pythonfmu.enums import Fmi2Status

from cosim import cli
from cosim.formats import scenario as S
from fmus.controller.fpm_controller_slave import HybridController
from fmus.environment.fpm_deformable_env_slave import DeformableEnvironment
from fmus.environment.fpm_nonuniform_env_slave import NonuniformEnvironment
from fmus.environment.fpm_rigid_env_slave import RigidEnvironment
from fmus.plant.fpm_plant_slave import FlexibleManipulator

H = 0.002
BUDGET = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                    HealthCheck.function_scoped_fixture])

# ---------------------------------------------------------------- TOML text of a document
def _str(s: str) -> str:
    out = []
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04X}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_str(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def toml(doc: dict) -> str:
    """TOML of a document: every top-level key on one line, tables inline."""
    return "\n".join(f"{_str(k)} = {_value(v)}" for k, v in doc.items()) + "\n"


# ---------------------------------------------------------------- the schema, generated
NAMES = st.text(string.ascii_lowercase + "_", min_size=1, max_size=8)
UNICODE = st.text(st.characters(blacklist_categories=("Cs",)), min_size=0, max_size=6)
EXTREME = st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 5e-324, -5e-324,
                           0.0, -0.0, 2 ** 63, -(2 ** 63) - 1])
NUMBER = st.one_of(st.floats(-100, 100), st.integers(-5, 100), EXTREME)
VAR = st.sampled_from(["plant.tip_x", "plant.tip_y", "controller.x_des", "controller.force_des",
                       "environment.force_normal", "environment.gap", "plant.beam_deflection",
                       "environment.penetration", "nobody.x", "plant", "plant.nothing"])
ANY = st.recursive(st.one_of(st.booleans(), NUMBER, UNICODE),  # TOML has no null
                   lambda inner: st.one_of(st.lists(inner, max_size=3),
                                           st.dictionaries(UNICODE, inner, max_size=3)),
                   max_leaves=6)


def _table(fields: dict):
    """A table of some of `fields` (name -> strategy)."""
    return st.fixed_dictionaries({}, optional=fields)


SIMULATION = _table({"start": st.just(0.0), "stop": st.sampled_from([0.01, 0.1, 1.0, 15.0]),
                     "step": st.sampled_from([0.002, 0.001, 0.003]),
                     "algorithm": st.sampled_from(S.ALGORITHMS),
                     "coupling": st.sampled_from(S.COUPLINGS),
                     "max_iterations": st.integers(1, 20), "tolerance": st.just(1e-9)})
INSTANCE = _table({"fmu": st.sampled_from(["FlexibleManipulator", "HybridController",
                                           "RigidEnvironment", "x.fmu", "Nothing"]),
                   "parameters": st.dictionaries(NAMES, NUMBER, max_size=2),
                   "inputs": st.dictionaries(NAMES, NUMBER, max_size=2)})
BOUND = st.one_of(NUMBER, _table({"min": NUMBER, "max": NUMBER}))
SCHEMA = _table({
    "name": NAMES, "description": UNICODE, "auto_connect": st.booleans(),
    "paper": _table({m: NUMBER for m in S.METRIC_NAMES[:4]} | {"source": UNICODE}),
    "simulation": SIMULATION,
    "fmus": st.dictionaries(st.sampled_from(["plant", "controller", "environment"]), INSTANCE,
                            min_size=1, max_size=3),
    "connections": st.dictionaries(VAR, VAR, max_size=2),
    "record": _table({"variables": st.lists(VAR, max_size=4),
                      "interval": st.sampled_from([0.002, 0.01, 0.003, -1.0])}),
    "metrics": _table({"window": st.lists(NUMBER, min_size=2, max_size=2),
                       "force_desired": VAR, "force_actual": VAR,
                       "contact_threshold": NUMBER}),
    "expect": _table({"max_force_error": BOUND, "max_deflection": BOUND, "stable": st.booleans(),
                      "contact_after": NUMBER, "stable_force_factor": NUMBER,
                      "stable_force_limit": NUMBER}),
})


def _paths(doc, prefix=()):
    for k, v in doc.items():
        yield prefix + (k,)
        if isinstance(v, dict):
            yield from _paths(v, prefix + (k,))


@st.composite
def mutated(draw, base):
    """`base` (a document), then a few mutations at random places."""
    import copy
    doc = copy.deepcopy(draw(base) if isinstance(base, st.SearchStrategy) else base)
    for _ in range(draw(st.sampled_from([0, 0, 1, 1, 2, 3, 4]))):
        paths = list(_paths(doc))
        kind = draw(st.sampled_from(["type", "drop", "unknown", "extreme", "unicode"]))
        if not paths:
            kind = "unknown"
        where = draw(st.sampled_from(paths)) if paths else ()
        parent = doc
        for k in where[:-1]:
            parent = parent[k]
        key = where[-1] if where else None
        if kind == "type":
            parent[key] = draw(ANY)
        elif kind == "drop":
            del parent[key]
        elif kind == "unknown":
            target = parent[key] if key is not None and isinstance(parent.get(key), dict) else doc
            target[draw(UNICODE)] = draw(ANY)
        elif kind == "extreme":
            parent[key] = draw(EXTREME)
        else:  # a unicode name for a key
            parent[draw(UNICODE)] = parent.pop(key)
    return doc


def _shipped():
    import tomllib
    return [tomllib.loads(p.read_text()) for p in S.shipped().values()]


@settings(max_examples=300, **BUDGET)
@given(doc=mutated(st.one_of(st.sampled_from(_shipped()), st.sampled_from(_shipped()), SCHEMA)),
       cut=st.one_of(st.none(), st.none(), st.integers(0, 400)))
def test_a_mutated_scenario_parses_or_is_a_scenario_error(doc, cut):
    text = toml(doc)
    if cut is not None:
        text = text[:cut]  # malformed TOML too
    try:
        sc = S.loads(text, source="fuzz.toml")
    except S.ScenarioError as exc:
        assert str(exc).startswith("fuzz.toml: "), exc  # names the file
        event("scenario error")
        return
    event("valid scenario")
    assert sc.simulation.n_steps >= 1 and math.isfinite(sc.simulation.stop)


# ---------------------------------------------------------------- runs of mutated scenarios
@pytest.fixture(scope="module")
def standins():
    from fixtures.master.standins import build_standins
    return build_standins()


@pytest.mark.fmu
def test_a_mutated_scenario_run_exits_0_1_or_2_without_a_traceback(standins, tmp_path_factory,
                                                                   capsys):
    import tomllib

    from fixtures.master.standins import scenario_text
    base = tomllib.loads(scenario_text(standins, stop=0.1, expect="stable = true"))
    base["fmus"]["environment"]["parameters"] = {"wall_stiffness": 1e5}

    @settings(max_examples=40, **BUDGET)
    @given(doc=mutated(base))
    def run(doc):
        d = tmp_path_factory.mktemp("fuzz")
        f = d / "s.toml"
        f.write_text(toml(doc), encoding="utf-8")
        step = doc.get("simulation", {}).get("step") if isinstance(doc.get("simulation"),
                                                                  dict) else None
        # a valid step far below 2 ms makes the 10 ms run millions of steps long: a run
        # that works, but for minutes, not the exit status this test is about
        assume(not (isinstance(step, (int, float)) and not isinstance(step, bool)
                    and 0 < step < 1e-6))
        code = cli.main(["run", str(f), "--stop", "0.01", "--out", str(d / "out"), "-q",
                         "--no-plot"])
        err = capsys.readouterr().err
        assert code in (0, 1, 2), (code, err)
        event(f"exit status {code}")
        assert "Traceback" not in err
        if code == 2:
            assert len(err.strip().splitlines()) == 1, err

    run()


# ---------------------------------------------------------------- slaves, in process
CLASSES = [FlexibleManipulator, HybridController, RigidEnvironment, DeformableEnvironment,
           NonuniformEnvironment]
VALUE = st.one_of(EXTREME, st.floats(-1.0, 1.0), st.floats(allow_nan=True, allow_infinity=True))
STEP = st.one_of(st.sampled_from([0.0, -0.0, -0.002, -0.1, math.nan, math.inf, -math.inf,
                                  5e-324, -5e-324, 1e300, -1e300, 0.002, 0.001, 0.0005, 0.05]),
                 st.floats(-1.0, 1.0))
OPS = st.lists(st.tuples(st.dictionaries(st.integers(0, 40), VALUE, max_size=3), STEP),
               min_size=1, max_size=6)


def _reals(s, causality):
    return [v.value_reference for v in s.vars.values()
            if v.causality.name == causality and type(v).__name__ == "Real"]


def _finite(values):
    return all(math.isfinite(v) for v in values)


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: c.__name__)
def test_random_inputs_and_steps_keep_every_slave_to_fmi(cls):
    @settings(max_examples=150, **BUDGET)
    @given(ops=OPS)
    def check(ops):
        s = cls(instance_name="fuzz", resources=None)
        s.exit_initialization_mode()
        ins, outs = _reals(s, "input"), _reals(s, "output")
        assert s.do_step(0.0, H) is True
        state = s._get_fmu_state()
        t = H
        for values, h in ops:
            s.set_real([ins[i % len(ins)] for i in values], list(values.values()))
            ok = s.do_step(t, h)
            assert ok in (True, False)
            event(f"step {'accepted' if ok else 'refused'}")
            if not h > 0.0:
                assert ok is False
            assert _finite(s.get_real(outs)), (values, h)
            if ok:
                t += h
        s._set_fmu_state(state)
        s.log_queue.clear()
        assert s.do_step(H, H) is True, [m.msg for m in s.log_queue]
        assert _finite(s.get_real(outs))
        assert not [m for m in s.log_queue if m.status == Fmi2Status.fatal]

    check()


# ---------------------------------------------------------------- built FMUs, through FMPy
@pytest.mark.fmu
@pytest.mark.parametrize("name", ["FlexibleManipulator", "HybridController",
                                  "DeformableEnvironment"])
def test_random_inputs_and_steps_on_a_built_fmu(built_fmus, fmu_slave, name):
    s = fmu_slave(built_fmus.path(name)).init()
    ins = [n for n, v in s.vars.items() if v.causality == "input" and v.type == "Real"]
    outs = [n for n, v in s.vars.items() if v.causality == "output" and v.type == "Real"]
    assert s.step(0.0, H) == 0
    state = s.fmu.getFMUstate()

    @settings(max_examples=30, **BUDGET)
    @given(ops=OPS)
    def check(ops):
        s.fmu.setFMUstate(state)
        t = H
        for values, h in ops:
            s.set(**{ins[i % len(ins)]: v for i, v in values.items()})
            status = s.step(t, h)
            assert status in (0, 2, 3), status  # never fmi2Fatal
            if not h > 0.0:
                assert status != 0
            assert _finite([s.get(n) for n in outs]), (values, h)
            if status == 0:
                t += h
        s.fmu.setFMUstate(state)
        assert s.step(H, H) == 0, s.errors()[-3:]
        assert _finite([s.get(n) for n in outs])

    check()
    s.fmu.freeFMUstate(state)
