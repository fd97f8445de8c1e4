"""The parameter declarations (fmus/<kind>/parameters.py) and their checker
(fmus/common/parameters.py), in process: what the slaves register and refuse. The builds
against hostile values: tests/builders/test_parameter_declarations.py."""
from __future__ import annotations

import math
import re
import tempfile
from pathlib import Path

import pytest
from pythonfmu.enums import Fmi2Status

from fmus.common.parameters import (IDENTIFIERS, Cross, Param, between, c_header, check,
                                    declaration, integer, markdown_table, message, one_of,
                                    positive, verdict)
from fmus.common.fmi_slave import ModelError

PAGE = Path(__file__).resolve().parents[3] / "docs" / "fmus.md"


def _slave(ident):
    from cosim.builders import pyfmu
    import importlib.util
    spec = importlib.util.spec_from_file_location(f"_decl_{ident}", pyfmu.available()[ident])
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return getattr(mod, ident)(instance_name="env", resources=tempfile.mkdtemp())


def _errors(s):
    return [m.msg for m in s.log_queue if m.status == Fmi2Status.error]


@pytest.mark.parametrize("ident", IDENTIFIERS)
def test_the_slave_registers_exactly_the_declared_parameters(ident):
    s = _slave(ident)
    params, _ = declaration(ident)
    registered = [v for v in s.vars.values() if v.causality.name == "parameter"]
    assert [v.name for v in registered] == [p.name for p in params]
    info = s.variable_info
    for p in params:
        assert info[p.name].unit == p.unit and info[p.name].description == p.description
        assert info[p.name].type is p.type and getattr(s, p.name) == p.default
    # the defaults pass their own rules
    assert verdict(*declaration(ident), {p.name: p.default for p in params}) is None


@pytest.mark.parametrize("ident, name, value", [
    ("HybridController", "force_levels", 2 ** 31 - 1),
    ("HybridController", "force_max", -1.0),
    ("HybridController", "model_L10", 1e-300),
    ("FlexibleManipulator", "noise_seed", -1),
    ("FlexibleManipulator", "n_s", 20000),
    ("NonuniformEnvironment", "layer_thickness", 0.05),
    ("DeformableEnvironment", "groove_s_max", -0.1),
])
def test_the_slave_refuses_with_the_declaration_s_message_before_setup(ident, name, value,
                                                                       monkeypatch):
    s = _slave(ident)
    monkeypatch.setattr(type(s), "setup", lambda self: pytest.fail("setup() was reached"))
    setattr(s, name, value)
    s.exit_initialization_mode()
    want = verdict(*declaration(ident), {p.name: getattr(s, p.name)
                                         for p in declaration(ident)[0]})
    assert want and name in want
    assert _errors(s) == [f"env: {want}"]
    assert s.do_step(0.0, 0.002) is False


def test_messages_rules_and_their_order():
    ps = (Param("a", float, "m", 1.0, "a", positive()),
          Param("b", float, "m", 2.0, "b", between(0.0, 1.0, hi_open=True, lo_open=True)),
          Param("k", int, None, 3, "k", integer(1, 10)),
          Param("s", str, None, "x", "s", one_of("x", "y"), why=" (the choices)"))
    cross = (Cross("a", "<", "b"),)
    base = dict(a=0.5, b=0.9, k=3, s="x")
    assert verdict(ps, cross, base) is None
    assert verdict(ps, cross, dict(base, a=-1.0)) == \
        "parameter a = -1.0 m: it must be a finite number > 0"
    assert verdict(ps, cross, dict(base, b=0.0)) == "parameter b = 0.0 m: it must be in (0, 1)"
    assert verdict(ps, cross, dict(base, k=11)) == \
        "parameter k = 11: it must be an integer from 1 to 10"
    assert verdict(ps, cross, dict(base, s="z")) == \
        "parameter s = 'z': it must be one of ('x', 'y') (the choices)"
    assert verdict(ps, cross, dict(base, a=0.95)) == \
        "parameter a = 0.95 m: it must be less than b = 0.9 m"
    # a non-finite Real first, whatever else is wrong; then the declaration's order
    assert verdict(ps, cross, dict(base, k=0, b=math.nan)) == \
        "parameter b = nan is not finite; it must be a finite number"
    assert verdict(ps, cross, dict(base, k=0, s="z")) == message(ps[2], 0)
    with pytest.raises(ModelError, match="parameter k = 0"):
        check(ps, cross, dict(base, k=0))


def test_the_c_checks_hold_every_rule_of_the_declaration():
    """params_check.h has one test per ruled parameter and per cross rule, each with the
    declaration's message text (the builds run them: test_parameter_declarations.py)."""
    for ident in IDENTIFIERS:
        params, cross = declaration(ident)
        h = c_header(ident, params, cross)
        ruled = [p for p in params if p.rule.kind not in ("any", "finite")]
        assert h.count("return 1;") == len(ruled) + len(cross)
        for p in ruled:
            assert f'"parameter {p.name} = "' in h and p.rule.text.replace("%", "%%") in h


def test_the_documented_parameter_tables_are_the_declarations():
    page = PAGE.read_text()
    m = re.search(r"<!-- parameter-table[^>]*-->\n(.*?)\n<!-- /parameter-table -->", page, re.S)
    assert m, "docs/fmus.md: no table between <!-- parameter-table ... --> and its end"
    assert m.group(1) == markdown_table(), \
        "docs/fmus.md parameter tables: rerun python -m fmus.common.parameters"
