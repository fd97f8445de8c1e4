"""Scenario tests in a user's CI: the pytest plugin (cosim/testing/pytest_plugin.py) through
pytest's own `pytester`, and `cosim check --junit`.

`pytester` restores sys.modules when its test ends, dropping whatever was first imported
meanwhile; a C extension (numpy.fft, an FMU's modules) cannot be imported twice in one
process. So what runs FMUs while a `pytester` is alive runs in a subprocess
(`runpytest_subprocess`, `python -m cosim.cli`); in-process runs only collect, with the
modules collection imports imported here first. Every run takes the FMUs of the session's
`built_fmus` (`--cosim-fmus=DIR`), except the xdist test, which builds them as a user's
first run does.
"""
from __future__ import annotations

import dataclasses
import json
import shutil
import sys
from pathlib import Path
from xml.etree import ElementTree as ET

import pytest

import cosim.engine.system  # noqa: F401 - imported by collection, see above
import cosim.testing.pytest_plugin  # noqa: F401
from cosim import cli
from cosim.builders.pyfmu import SLAVES
from cosim.formats.scenario import SCENARIO_DIR, shipped

pytest_plugins = ["pytester"]

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "examples" / "ci-scenarios"
NAIVE = SCENARIO_DIR / "contrast" / "rigid-naive.toml"
# the contrast scenario, to 0.5 s: it diverges at the first touch, 0.072 s
NAIVE_SHORT = NAIVE.read_text().replace("stop = 30.0", "stop = 0.5").replace(
    "window = [0.0, 30.0]", "window = [0.0, 0.5]")


def scenario(name, *, env="RigidEnvironment", stop=0.6, expect="stable = true",
             controller="", extra=""):
    """A short scenario on the project's FMUs."""
    return (f'name = "{name}"\n[simulation]\nstop = {stop}\n'
            f'[fmus.plant]\nfmu = "FlexibleManipulator"\n'
            f'[fmus.controller]\nfmu = "HybridController"\n'
            + (f"[fmus.controller.parameters]\n{controller}\n" if controller else "")
            + f'[fmus.environment]\nfmu = "{env}"\n{extra}\n[expect]\n{expect}\n')


PASSING = scenario("steady", expect="stable = true\nmax_penetration = 1e-4\n"
                                    "max_deflection = { max = 0.3 }")
FAILING = scenario("too-tight", expect="stable = true\nmax_force_error = 1e-6\n"
                                       "max_deflection = { min = 1.0 }")


@pytest.fixture(scope="module")
def fmus(built_fmus) -> Path:
    paths = [built_fmus.path(n) for n in SLAVES]  # fails with the build error
    return paths[0].parent


def _run(pytester, fmus, *args):
    return pytester.runpytest_subprocess(f"--cosim-fmus={fmus}", "-p", "no:cacheprovider",
                                         *args)


def _no_plugin_traceback(text: str):
    assert "Traceback" not in text and "pytest_plugin.py" not in text, text


# ---------------------------------------------------------------------------- outcomes
@pytest.mark.fmu
def test_a_passing_and_a_failing_scenario_report_cosim_checks_lines(pytester, fmus):
    pytester.makefile(".toml", steady=PASSING, too_tight=FAILING)
    kept = pytester.path / "kept"
    r = _run(pytester, fmus, "-v", "-rA", f"--cosim-out={kept}", "--junitxml=report.xml",
             "steady.toml", "too_tight.toml")
    r.assert_outcomes(passed=1, failed=1)
    out = r.stdout.str()
    # one item per file, its id the scenario's name
    r.stdout.fnmatch_lines(["steady.toml::steady PASSED*", "too_tight.toml::too-tight FAILED*"])
    assert "AssertionError" not in out  # the failure is the lines, not an assert's repr
    _no_plugin_traceback(out)
    # --cosim-out: each test's files kept, their paths in the report's properties
    assert {p.name for p in kept.iterdir()} == {
        f"{n}.{ext}" for n in ("steady", "too-tight") for ext in ("csv", "json", "png")}
    cases = {c.get("name"): c for c in
             ET.parse(pytester.path / "report.xml").getroot().iter("testcase")}
    props = {p.get("name"): p.get("value") for p in cases["steady"].iter("property")}
    for ext in ("csv", "json", "png"):
        assert Path(props[f"cosim_{ext}"]) == kept / f"steady.{ext}", props
    assert float(props["cosim_run_wall_time_s"]) > 0
    assert json.loads((kept / "steady.json").read_text())["expect"]["passed"] is True
    # the report section: the run's table and the files
    r.stdout.fnmatch_lines(["*Captured cosim call*", "steady: completed 0.6 of 0.6 s*",
                            "  max force error*", f"results: {kept / 'steady.csv'}*"])
    # the failure lists each failed bound exactly as `cosim check` prints it
    c = pytester.run(sys.executable, "-m", "cosim.cli", "check", "too_tight.toml",
                     "--fmus", str(fmus), "--out", "out", "--quiet")
    bounds = [ln for ln in c.stdout.lines if ln.startswith("  - ")]
    assert c.ret == 1 and len(bounds) == 2, bounds
    assert "max_force_error = " in bounds[0] and "exceeds the bound 1e-06 N" in bounds[0]
    assert "max_deflection = " in bounds[1] and "is below the bound 1 rad" in bounds[1]
    for line in bounds:
        assert line in out.splitlines(), (line, out)


@pytest.mark.fmu
def test_a_failing_run_is_a_failure_with_the_fmus_message(pytester, fmus):
    pytester.makefile(".toml", naive=NAIVE_SHORT,
                      bad_gain=scenario("bad-gain", controller="tau_max = -1.0"))
    r = _run(pytester, fmus, "naive.toml", "bad_gain.toml")
    r.assert_outcomes(failed=2)
    out = r.stdout.str()
    _no_plugin_traceback(out)
    r.stdout.fnmatch_lines([
        "FAIL rigid-naive  [[]FAILED 0.07* of 0.5 s*",
        "  - stable: the run stopped at t = 0.07* s of 0.5 s: environment: divergence check "
        "at t = 0.07* s: the run diverged: environment.force_normal = * exceeds 5 x the peak "
        "desired force so far*"])
    # an FMU that refuses its parameter at initialisation: its own message, one line
    r.stdout.fnmatch_lines(["*parameter tau_max = -1.0 N.m: it must be a finite number > 0*"])


def test_a_malformed_file_is_a_collection_error_in_one_line(pytester):
    pytester.makefile(".toml", broken="[expect]\nmax_force_error = \n",
                      misspelt=scenario("misspelt", expect="max_forse_error = 0.1"),
                      other="this is [not toml\n")   # no [expect] table: not a scenario test
    r = pytester.runpytest("-p", "no:cacheprovider", ".")
    r.assert_outcomes(errors=2)
    out = r.stdout.str()
    _no_plugin_traceback(out)
    r.stdout.fnmatch_lines([
        "*ERROR collecting broken.toml*",
        "*broken.toml: malformed TOML: *",
        "*ERROR collecting misspelt.toml*",
        "*misspelt.toml: expect.max_forse_error: unknown key; did you mean 'max_force_error'?",
    ])
    assert "other.toml" not in out


@pytest.mark.fmu
def test_what_the_model_descriptions_reject_is_a_setup_error_in_one_line(pytester, fmus):
    pytester.makefile(".toml", typo=scenario(
        "typo", extra='[record]\nvariables = ["plant.tip_xx", "environment.force_normal"]'))
    r = _run(pytester, fmus, "typo.toml")
    r.assert_outcomes(errors=1)
    _no_plugin_traceback(r.stdout.str())
    r.stdout.fnmatch_lines(["*ERROR at setup of scenario typo*",
                            "*typo.toml: record.variables[[]0]: plant.tip_xx: "
                            "FlexibleManipulator has no variable 'tip_xx'; did you mean 'tip_x'?"])


def test_a_misspelled_connection_is_reported_once(pytester, fmus):
    pytester.makefile(".toml", typo=scenario(
        "typo", extra='[connections]\n"environment.tip_xx" = "plant.tip_x"'))
    r = _run(pytester, fmus, "typo.toml")
    r.assert_outcomes(errors=1)
    text = r.stdout.str()
    assert "During handling of the above exception" not in text, text
    # once in the error's report; pytest's own short summary (-r, on by default for errors)
    # may recap it in one line
    report = text.split("short test summary info")[0]
    assert report.count("RigidEnvironment has no variable 'tip_xx'; did you mean 'tip_x'?") == 1, text


# ---------------------------------------------------------------------------- options
@pytest.mark.fmu
def test_cosim_controller_swaps_the_controller_of_every_scenario(pytester, fmus):
    """--cosim-controller (relative to the current folder), the ini option cosim_controller
    (relative to the ini file) and --cosim-fmu: a contract-named FMU connects by itself."""
    shutil.copy(Path(fmus) / "HybridController.fmu", pytester.path / "Mine.fmu")
    pytester.makefile(".toml", steady=PASSING)
    r = _run(pytester, fmus, "steady.toml", "--cosim-controller=Mine.fmu", "-v",
             "-rA", "--cosim-stop=0.2")
    r.assert_outcomes(passed=1)
    r.stdout.fnmatch_lines(["*steady [[]controller Mine.fmu[]]: completed 0.2 of 0.2 s*"])
    pytester.makeini("[pytest]\ncosim_controller = Mine.fmu\n")
    r = _run(pytester, fmus, "steady.toml", "-rA", "--cosim-stop=0.2")
    r.stdout.fnmatch_lines(["*steady [[]controller Mine.fmu[]]*"])
    r = _run(pytester, fmus, "steady.toml", "--cosim-stop=0.2", "-rA",
             f"--cosim-fmu=environment={Path(fmus) / 'DeformableEnvironment.fmu'}")
    r.stdout.fnmatch_lines(["*steady [[]controller Mine.fmu, environment "
                            "DeformableEnvironment.fmu[]]*"])
    r = pytester.runpytest("--cosim-controller=nowhere.fmu", "-p", "no:cacheprovider")
    assert r.ret == pytest.ExitCode.USAGE_ERROR
    r.stderr.fnmatch_lines(["*--cosim-controller: FMU file */nowhere.fmu not found*"])


@pytest.mark.fmu
def test_cosim_stop_is_a_smoke_pass_on_the_bounds_a_part_of_the_run_keeps(pytester, fmus):
    shutil.copy(SCENARIO_DIR / "rigid-30s.toml", pytester.path)
    # beside it, a bound that a part of the run must keep: it fails
    pytester.makefile(".toml", tight=scenario("tight", stop=30.0,
                                              expect="max_penetration = 1e-9"))
    out = pytester.path / "kept"
    r = _run(pytester, fmus, "--cosim-stop=1.5", f"--cosim-out={out}", "-rA", "-v",
             "rigid-30s.toml", "tight.toml")
    r.assert_outcomes(passed=1, failed=1)
    r.stdout.fnmatch_lines(["*rigid-30s PASSED*", "*tight FAILED*"])
    doc = json.loads((out / "rigid-30s.json").read_text())
    assert doc["t_end"] == pytest.approx(1.5) and doc["status"] == "completed"
    assert doc["metrics"]["window"] == [1.0, 1.5]
    # the upper bounds stay; the lower bound and contact after 6 s cannot be judged at 1.5 s
    assert sorted(doc["expect"]["failed"]) == []
    r.stdout.fnmatch_lines(["*--cosim-stop 1.5: not judged on a part of the run: "
                            "max_deflection >= 0.05, contact_after = 6 s"])
    r.stdout.fnmatch_lines(["  - max_penetration = * exceeds the bound 1e-06 mm"])


def test_a_shortened_run_keeps_the_bounds_a_part_of_the_run_must_keep():
    from cosim.formats.scenario import Bound, load
    from cosim.testing import shortened
    full = load(SCENARIO_DIR / "rigid-30s.toml")
    sc, dropped = shortened(full, 1.5)
    assert sc.simulation.stop == 1.5 and sc.metrics.window == (1.0, 1.5)
    assert sc.expect.bounds == (Bound("max_force_error", None, 0.04),
                                Bound("max_position_error", None, 6e-4),
                                Bound("max_penetration", None, 1e-4),
                                Bound("max_deflection", None, 0.3))
    assert sc.expect.stable and sc.expect.contact_after is None
    assert dropped == ["max_deflection >= 0.05", "contact_after = 6 s"]
    # stopped before the error window opens, the windowed errors cannot be judged
    sc, dropped = shortened(full, 0.5)
    assert [b.metric for b in sc.expect.bounds] == ["max_penetration", "max_deflection"]
    assert dropped[:2] == ["max_force_error", "max_position_error"]
    # contact kept from contact_after on is judged on the part after it
    assert shortened(full, 8.0)[0].expect.contact_after == 6.0
    # rms bounds are not maxima; a scenario as short as the stop is left whole
    rms = dataclasses.replace(full, expect=dataclasses.replace(
        full.expect, bounds=(Bound("rms_force_error", None, 0.01),)))
    assert shortened(rms, 2.0)[1] == ["rms_force_error", "contact_after = 6 s"]
    assert shortened(full, 30.0) == (full, [])


def test_usage_errors_of_the_options_are_one_line(pytester):
    r = pytester.runpytest("--cosim-stop=0", "-p", "no:cacheprovider")
    assert r.ret == pytest.ExitCode.USAGE_ERROR
    r.stderr.fnmatch_lines(["*--cosim-stop 0: must be > 0 s*"])
    r = pytester.runpytest(f"--cosim-fmus={pytester.path / 'nowhere'}", "-p", "no:cacheprovider")
    assert r.ret == pytest.ExitCode.USAGE_ERROR
    r.stderr.fnmatch_lines(["*--cosim-fmus */nowhere: no such folder*"])
    # a value given after a space may have been taken for a test path: a warning says so
    r = pytester.runpytest("--cosim-stop", "2", "-p", "no:cacheprovider")
    r.stdout.fnmatch_lines(["*PytestConfigWarning: give --cosim-stop=VALUE: pytest chose its "
                            "rootdir*"])


def test_only_the_ini_folders_and_the_given_paths_are_collected(pytester):
    """A suite with scenario files among its fixtures does not start running them: on a
    bare run only the `cosim_scenarios` folders join its testpaths."""
    pytester.makeini("[pytest]\ntestpaths = tests\n")
    fixtures = pytester.mkdir("tests") / "fixtures"
    fixtures.mkdir()
    (fixtures / "fixture.toml").write_text(PASSING)
    (pytester.path / "tests" / "test_plain.py").write_text("def test_plain():\n    pass\n")
    r = pytester.runpytest("--collect-only", "-q", "-p", "no:cacheprovider")
    assert "fixture.toml" not in r.stdout.str()
    r.stdout.fnmatch_lines(["tests/test_plain.py::test_plain", "1 test collected*"])
    # named on the command line, they are collected
    r = pytester.runpytest("--collect-only", "-q", "-p", "no:cacheprovider", "tests")
    r.stdout.fnmatch_lines(["tests/fixtures/fixture.toml::steady", "2 tests collected*"])
    # an ini folder joins a bare run
    pytester.makeini("[pytest]\ntestpaths = tests\ncosim_scenarios = tests/fixtures\n")
    r = pytester.runpytest("--collect-only", "-q", "-p", "no:cacheprovider")
    r.stdout.fnmatch_lines(["tests/fixtures/fixture.toml::steady", "2 tests collected*"])


def test_markers_select_by_environment_and_scenario_under_strict_markers(pytester):
    pytester.makefile(".toml", on_rigid=scenario("on-rigid"),
                      on_cut=scenario("on-cut", env="DeformableEnvironment"))
    base = ["--collect-only", "-q", "-p", "no:cacheprovider", "--strict-markers", "."]
    r = pytester.runpytest(*base, "-m", "env_deformable")
    r.stdout.fnmatch_lines(["on_cut.toml::on-cut", "1/2 tests collected (1 deselected)*"])
    r = pytester.runpytest(*base, "-m", "cosim_scenario(name='on-rigid')")
    r.stdout.fnmatch_lines(["on_rigid.toml::on-rigid", "1/2 tests collected (1 deselected)*"])
    r = pytester.runpytest(*base, "-m", "not cosim")
    r.stdout.fnmatch_lines(["*no tests collected (2 deselected)*"])


@pytest.mark.fmu
def test_items_run_under_xdist_each_worker_building_the_fmus_in_turn(pytester):
    """No --cosim-fmus: the FMUs are built into <rootdir>/build/fmus once; two workers
    arriving at once take turns on the build lock, and the second finds them built. (The
    scenarios have one FMU, the surface alone at a fixed tip, so that one FMU is built.)"""
    pytester.makeini("[pytest]\n")
    for i in range(4):
        pytester.makefile(".toml", **{f"s{i}": (
            f'name = "s{i}"\n[simulation]\nstop = 0.2\n[fmus.environment]\n'
            f'fmu = "RigidEnvironment"\n[fmus.environment.inputs]\ntip_x = 0.0{i}\n'
            f'[open]\ninputs = ["environment.tip_*"]   # the rest of the tip at its start\n'
            f'[expect]\nstable = true\n')})
    r = pytester.runpytest_subprocess("-n", "2", "-v", "-p", "no:cacheprovider", ".")
    r.assert_outcomes(passed=4)
    assert len({ln.split("]")[0] for ln in r.stdout.lines if "[gw" in ln and "PASSED" in ln}) == 2
    built = pytester.path / "build" / "fmus"
    assert [p.name for p in built.glob("*.fmu")] == ["RigidEnvironment.fmu"]
    assert not [p for p in built.iterdir() if p.name.endswith(".tmp")]


# ---------------------------------------------------------------------------- shipped, example
@pytest.mark.fmu
@pytest.mark.slow
def test_the_shipped_scenarios_pass_as_pytest_items(pytester, fmus):
    """`pytest cosim/scenarios/`, full length: the four shipped scenarios pass; the
    contrast (meant to diverge) is a strict expected failure."""
    r = _run(pytester, fmus, "-v", str(SCENARIO_DIR))
    r.assert_outcomes(passed=len(shipped()), xfailed=1)
    r.stdout.fnmatch_lines([f"*{n}.toml::{n} PASSED*" for n in shipped()])


@pytest.mark.fmu
def test_the_readme_example_folder_passes(pytester, fmus):
    shutil.copytree(EXAMPLE, pytester.path, dirs_exist_ok=True)
    r = _run(pytester, fmus, "-v")  # a bare run: the ini's cosim_scenarios folder
    names = sorted(p.stem for p in (EXAMPLE / "scenarios").glob("*.toml"))
    r.assert_outcomes(passed=len(names))
    r.stdout.fnmatch_lines([f"*scenarios/{n}.toml::{n} PASSED*" for n in names])


def test_the_ci_page_shows_the_example_scenario_as_shipped():
    readme = (REPO / "docs" / "ci.md").read_text()
    marker = "<!-- example: examples/ci-scenarios/scenarios/rigid-soft-force-loop.toml"
    block = readme.split(marker, 1)[1].split("```toml\n", 1)[1].split("```", 1)[0]
    assert block == (EXAMPLE / "scenarios" / "rigid-soft-force-loop.toml").read_text()


# ---------------------------------------------------------------------------- JUnit
@pytest.mark.fmu
def test_cosim_check_junit_has_a_testcase_per_scenario_and_a_failure_per_bound(tmp_path, fmus,
                                                                             capsys):
    files = {"steady": PASSING, "too-tight": FAILING,
             "naive": NAIVE_SHORT,
             "broken": "[expect]\nmax_force_error = \n"}
    for name, text in files.items():
        (tmp_path / f"{name}.toml").write_text(text)
    report = tmp_path / "ci" / "cosim.xml"
    status = cli.main(["check", *(str(tmp_path / f"{n}.toml") for n in files), "--fmus",
                       str(fmus), "--out", str(tmp_path / "out"), "--quiet",
                       "--junit", str(report)])
    printed = capsys.readouterr().out
    assert status == 2  # bad input outranks failed bounds
    root = ET.parse(report).getroot()
    assert root.tag == "testsuites"
    (suite,) = root.findall("testsuite")
    assert {k: suite.get(k) for k in ("tests", "failures", "errors", "skipped")} == \
        {"tests": "4", "failures": "2", "errors": "1", "skipped": "0"}
    cases = {c.get("name"): c for c in suite.findall("testcase")}
    assert list(cases) == ["steady", "too-tight", "rigid-naive", "broken"]
    assert [len(c.findall("failure")) for c in cases.values()] == [0, 2, 1, 0]
    assert [len(c.findall("error")) for c in cases.values()] == [0, 0, 0, 1]
    # each failure is the bound's line as printed; the run's time; the printed table
    for c in cases.values():
        for f in c.findall("failure"):
            assert f"  - {f.get('message')}" in printed.splitlines()
        assert float(c.get("time")) >= 0 and c.get("classname") == "cosim.check"
    # the time of each run that ran (a duration, not a speed: no threshold on a shared machine)
    assert all(float(cases[n].get("time")) > 0.0 for n in ("steady", "too-tight"))
    assert "divergence check at t = 0.07" in cases["rigid-naive"].find("failure").get("message")
    assert "malformed TOML" in cases["broken"].find("error").get("message")
    so = cases["too-tight"].find("system-out").text
    assert "too-tight: completed 0.6 of 0.6 s" in so and "max force error" in so
    assert "FAIL too-tight" in so and "<= 1e-06 N" in so
    assert float(suite.get("time")) == pytest.approx(
        sum(float(c.get("time")) for c in cases.values()), abs=0.005)
    assert f"JUnit report: {report}" in printed
    # a report that cannot be written: one line, exit status 2
    status = cli.main(["check", str(tmp_path / "broken.toml"), "--out", str(tmp_path / "out"),
                       "--junit", str(tmp_path / "broken.toml" / "x.xml")])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and err[-1].startswith(f"cosim check: error: --junit {tmp_path}"), err


@pytest.mark.fmu
def test_cosim_check_stop_judges_a_part_of_the_run_as_the_plugin_does(fmus, tmp_path, capsys):
    """`cosim check --stop T` and `--cosim-stop=T` judge the same bounds: a lower bound that
    only the whole run can reach is not failed on a part of it, and is named."""
    from cosim import cli
    code = cli.main(["check", "--stop", "1.5", "--fmus", str(fmus), "--out", str(tmp_path),
                     "-q", str(SCENARIO_DIR / "rigid-30s.toml")])
    out = capsys.readouterr().out
    assert code == 0, out
    assert out.splitlines()[0].startswith("PASS rigid-30s  [completed 1.5 of 1.5 s")
    assert ("  not judged on a run stopped at 1.5 s: max_deflection >= 0.05, "
            "contact_after = 6 s") in out.splitlines()
    doc = json.loads((tmp_path / "rigid-30s.json").read_text())
    assert doc["t_end"] == pytest.approx(1.5) and doc["expect"]["failed"] == []
    # an upper bound a part of the run must keep still fails it
    tight = tmp_path / "tight.toml"
    tight.write_text(scenario("tight", stop=30.0, expect="max_penetration = 1e-9"))
    assert cli.main(["check", "--stop", "1.5", "--fmus", str(fmus), "--out", str(tmp_path),
                     "-q", str(tight)]) == 1
    assert "exceeds the bound 1e-06 mm" in capsys.readouterr().out
    # a stop past the scenario's runs longer and judges every bound
    from cosim import api
    c = api.check(SCENARIO_DIR / "rigid-15s.toml", stop=16.0, fmus=fmus)
    assert c.scenario.simulation.stop == 16.0 and c.dropped == []
