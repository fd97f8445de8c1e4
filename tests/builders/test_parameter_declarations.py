"""Every declared parameter of the five FMUs against hostile values, in every build.

Each FMU declares its parameters once (fmus/<kind>/parameters.py); the PythonFMU slave
checks them with fmus/common/parameters.check and the native builds with the generated
params_check.h. Here every Real parameter is set to NaN, +-inf, -1, 0, +-1e300 and 1e-300,
and every Integer to -1, 0, -2^31 and 2^31 - 1 (+2^31 is no int32: an FMI importer passes
it as -2^31), one at a time, and initialised in the PythonFMU build and the native FMI 2.0
and FMI 3.0 builds (host platform). Each must:

- refuse what the declaration refuses, with the declaration's message, in every build;
- accept what it accepts, unless the parameter names a model rule (``model_rule``: a pose
  the arm cannot reach, a force the beam cannot carry), and then refuse or accept alike in
  every build, with the same message;
- in the native builds, refuse a feature they lack (``native_default_only``) by name.

Each build's cases of one FMU run in one subprocess (tests/fixtures/param_cases.py) under a
generous hang guard: no crash, no hang, and force_levels = 2^31 - 1 is refused before
anything is sized by it.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from cosim.builders import toolchain
from cosim.builders.native import NATIVE_MODELS, build_native
from fmus.common.parameters import INT32_MAX, INT32_MIN, declaration, verdict

pytestmark = pytest.mark.fmu

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
REPO = Path(__file__).resolve().parents[2]
IDENTS = list(NATIVE_MODELS)
HOSTILE_REAL = (math.nan, math.inf, -math.inf, -1.0, 0.0, 1e300, -1e300, 1e-300)
HOSTILE_INT = (-1, 0, INT32_MIN, INT32_MAX)
HANG_GUARD = 900  # [s] per FMU and build: a hang guard only, far above any normal run


def cases(ident):
    """[(name, FMI type, value)] of every declared Real and Integer parameter of `ident`."""
    params, _ = declaration(ident)
    out = []
    for p in params:
        if p.type is float:
            out += [(p.name, "Real", v) for v in HOSTILE_REAL]
        elif p.type is int:
            out += [(p.name, "Integer", v) for v in HOSTILE_INT]
    return out


def expected(ident, name, value):
    """The declaration's message for `name` = `value` (the others at their defaults), or
    None if it takes it."""
    params, cross = declaration(ident)
    values = {p.name: p.default for p in params}
    values[name] = value
    return verdict(params, cross, values)


def run_cases(fmu: Path, ident: str, fmi: int, todo):
    """The results of tests/fixtures/param_cases.py for `todo` through `fmu`."""
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, str(FIXTURES / "param_cases.py"), str(fmu), ident,
                        str(fmi)], input=json.dumps([list(c) for c in todo]),
                       capture_output=True, text=True, timeout=HANG_GUARD, env=env)
    assert r.returncode == 0, f"{ident} (FMI {fmi}, {fmu}) crashed: {r.returncode}\n{r.stderr[-3000:]}"
    return json.loads(r.stdout)


@pytest.fixture(scope="module")
def builds(built_fmus, tmp_path_factory):
    """build name -> (FMI version, identifier -> FMU): PythonFMU, native FMI 2.0 and 3.0."""
    py_dir = built_fmus.path(IDENTS[0]).parent
    host = (toolchain.host_platform(),)
    out2, out3 = tmp_path_factory.mktemp("params2"), tmp_path_factory.mktemp("params3")
    return {
        "pythonfmu": (2, {n: built_fmus.path(n) for n in IDENTS}),
        "native-fmi2": (2, build_native(IDENTS, out2, force=True, pythonfmu_dir=py_dir,
                                        fmi=2, platforms=host)),
        "native-fmi3": (3, build_native(IDENTS, out3, force=True, pythonfmu_dir=py_dir,
                                        fmi=3, platforms=host)),
    }


def test_the_hostile_cases_cover_every_declared_number():
    for ident in IDENTS:
        params, _ = declaration(ident)
        numbers = [p for p in params if p.type in (float, int)]
        assert numbers and len(cases(ident)) == sum(
            len(HOSTILE_REAL if p.type is float else HOSTILE_INT) for p in numbers)
    # the Integers that size something are bounded by their declaration
    assert expected("HybridController", "force_levels", INT32_MAX) is not None
    assert expected("FlexibleManipulator", "n_s", INT32_MAX) is not None
    assert expected("DeformableEnvironment", "groove_nodes", INT32_MAX) is not None


@pytest.mark.parametrize("ident", IDENTS)
def test_every_build_follows_the_declaration(ident, builds):
    todo = cases(ident)
    params = {p.name: p for p in declaration(ident)[0]}
    got = {b: run_cases(fmus[ident], ident, fmi, todo) for b, (fmi, fmus) in builds.items()}
    problems = []
    for k, (name, _typ, value) in enumerate(todo):
        p, want = params[name], expected(ident, name, value)
        case = f"{ident}.{name} = {value!r}"
        py = got["pythonfmu"][k]
        for build, results in got.items():
            r = results[k]
            refused = r["status"] >= 3
            first = r["errors"][0] if r["errors"] else None
            if refused and not r["errors"]:
                problems.append(f"{case}, {build}: status {r['status']} without a message")
                continue
            if not refused and r["errors"]:
                problems.append(f"{case}, {build}: status {r['status']} with {r['errors']}")
                continue
            lacks = (build != "pythonfmu" and p.native_default_only and value != p.default
                     and want is None)
            if want is not None:
                if first != f"env: {want}":
                    problems.append(f"{case}, {build}: expected the declaration's "
                                    f"'env: {want}', got {first!r}")
            elif lacks:
                if not (refused and name in first):
                    problems.append(f"{case}, {build}: the native build lacks {name}: "
                                    f"expected a refusal naming it, got {first!r}")
            elif p.model_rule is None:
                if refused:
                    problems.append(f"{case}, {build}: the declaration takes it, but "
                                    f"refused: {first!r}")
            elif build != "pythonfmu":
                # a model rule: the same verdict and message as the PythonFMU build
                if (r["status"] >= 3) != (py["status"] >= 3) or r["errors"][:1] != py["errors"][:1]:
                    problems.append(f"{case}, {build}: {first!r} but the PythonFMU build "
                                    f"{(py['errors'] or [None])[0]!r}")
    assert not problems, f"{len(problems)} of {len(todo) * len(got)} cases:\n" + "\n".join(problems)
