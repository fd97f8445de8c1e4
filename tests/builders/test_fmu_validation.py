"""Every project FMU that has a slave script: builds, validates, carries units and
descriptions, honours the port contract and its feedthrough declaration, runs alone with
its default experiment, refuses non-finite inputs with a clear message and a non-OK
status, and restores its whole state (internal arrays included) through FMI."""
import math

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from cosim.builders.pyfmu import SLAVES
from fmus.common.ports import MODEL_KIND, ports_for

pytestmark = pytest.mark.fmu
NAMES = list(SLAVES)


@pytest.fixture(params=NAMES)
def fmu(request, built_fmus):
    return request.param, built_fmus.path(request.param)


def test_validate_fmu_reports_no_problems(fmu):
    name, path = fmu
    assert validate_fmu(str(path)) == []


def test_descriptions_units_and_default_experiment(fmu):
    name, path = fmu
    md = read_model_description(str(path))
    assert md.coSimulation.modelIdentifier == name and md.description
    assert not [v.name for v in md.modelVariables if not v.description]
    assert not [v.name for v in md.modelVariables if v.type == "Real" and not v.unit]
    de = md.defaultExperiment
    assert de is not None and de.stopTime is not None and de.stepSize is not None


def test_port_contract_and_feedthrough(fmu):
    name, path = fmu
    kind = MODEL_KIND[name]
    md = read_model_description(str(path))
    by_name = {v.name: v for v in md.modelVariables}
    wrong = []
    for p in ports_for(kind):  # contract ports and the documented extras
        v = by_name.get(p.name)
        want_type = {float: "Real", int: "Integer", bool: "Boolean"}[p.type]
        if v is None or v.causality != p.causality or v.type != want_type or v.unit != p.unit:
            wrong.append(f"{p.name}: want {p.causality} {want_type} [{p.unit}], got "
                         + (f"{v.causality} {v.type} [{v.unit}]" if v else "nothing"))
    assert not wrong, "\n".join(wrong)
    inputs = {v for v in md.modelVariables if v.causality == "input"}
    for out in md.outputs:
        deps = set(out.dependencies or [])
        assert deps <= inputs
        if kind == "environment":
            continue  # direct feedthrough, declared per output
        assert out.dependencies == [], f"{out.variable.name}: {kind} outputs must not " \
                                       "depend directly on inputs"
    if kind == "environment":
        assert any(out.dependencies for out in md.outputs), "environment outputs must " \
            "declare their direct dependence on the tip inputs"


def test_runs_alone_with_its_default_experiment(fmu):
    name, path = fmu
    md = read_model_description(str(path))
    de = md.defaultExperiment
    start, stop, step = float(de.startTime or 0.0), float(de.stopTime), float(de.stepSize)
    log = []
    result = simulate_fmu(str(path), debug_logging=True, logger=lambda *a: log.append(a[2:]))
    errors = [f"[status {st}] {m.decode()}" for st, _cat, m in log if st >= 2]
    h = step
    while (stop - start) / h > 1000:  # what simulate_fmu does with the step size
        h *= 2
    assert result["time"][-1] == pytest.approx(stop), (
        f"{name} stopped at t = {result['time'][-1]} s of {stop} s; simulate_fmu stepped at "
        f"{h:g} s (the default experiment's stepSize {step:g} s, doubled until there are at "
        f"most 1000 steps); FMU log:\n" + "\n".join(errors))
    for field in result.dtype.names:
        col = np.asarray(result[field], dtype=float)
        assert np.all(np.isfinite(col)), f"{name}.{field} is not finite"


def _real_inputs(md):
    return [v.name for v in md.modelVariables if v.causality == "input" and v.type == "Real"]


def test_nonfinite_inputs_give_a_clear_message_and_non_ok_status(fmu, fmu_slave):
    name, path = fmu
    s = fmu_slave(path).init()
    h = float(s.md.defaultExperiment.stepSize)
    state = s.fmu.getFMUstate()
    for inp in _real_inputs(s.md):
        for bad in (math.nan, math.inf):
            s.fmu.setFMUstate(state)
            s.messages.clear()
            s.set(**{inp: bad})
            assert s.step(0.0, h) >= 2, f"{name}: {inp} = {bad} accepted"
            assert any(inp in m for m in s.errors()), f"{name}: no message names {inp}"
    s.fmu.setFMUstate(state)
    assert s.step(0.0, h) == 0, s.errors()  # still alive after all that
    s.fmu.freeFMUstate(state)


def test_fmu_state_restores_everything(fmu, fmu_slave):
    """Run, save, run on (recording every output), restore, run again: identical."""
    name, path = fmu
    s = fmu_slave(path).init()
    h = float(s.md.defaultExperiment.stepSize)
    t = 0.0
    for _ in range(10):
        assert s.step(t, h) == 0, s.errors()
        t += h
    state = s.fmu.getFMUstate()

    def run_on():
        rows, tt = [], t
        for _ in range(10):
            assert s.step(tt, h) == 0, s.errors()
            tt += h
            rows.append(s.outputs())
        return rows

    first = run_on()
    s.fmu.setFMUstate(state)
    second = run_on()
    s.fmu.freeFMUstate(state)
    assert second == first
