"""pytest plugin: each scenario file with an ``[expect]`` table is a test item.

Installed with the project (entry point ``pytest11``: ``cosim``), it collects the ``*.toml``
files that have an ``[expect]`` table (a line ``[expect]``)

- in the folders of the ini option ``cosim_scenarios`` (collected on every run that does
  not name its own paths), and
- under the paths given on the command line (``pytest path/to/scenarios/``); paths taken
  from ``testpaths`` or the current folder by default do not count, so a suite that keeps
  scenario files among its fixtures does not start running them.

One item per file, its id the scenario's name. The item runs the scenario and checks its
bounds exactly as `cosim check` does (cosim.testing.check). A failed bound is an assertion
failure listing each failed bound in `cosim check`'s lines; a run that fails (an FMU error,
divergence) is the failed bound ``stable`` (or "the run stopped ...") with the FMU's
message. A malformed file is a collection error with the one-line message; what only the
model descriptions can tell (a misspelled variable, a unit mismatch, a missing FMU) is an
error at set-up with the one-line message.

Options (give them with ``=``: pytest picks its rootdir before it knows a plugin's
options, and would take a separate value for a test path): ``--cosim-fmus=DIR`` (the
project FMUs from DIR/<model>.fmu; default: built once per session into
``<rootdir>/build/fmus/`` when their sources are newer, under a file lock, so xdist
workers building at once take turns), ``--cosim-out=DIR`` (each test's CSV, JSON and PNG
kept in DIR, their paths in the test's ``user_properties``, its table in the report
section ``cosim``), ``--cosim-stop=T`` (a smoke pass, cosim.testing.shortened: every
scenario stops at T s at the latest and keeps the bounds a part of a run must keep),
``--cosim-controller=PATH`` (every scenario with this controller FMU in place of its own,
as ``cosim run --controller``; the ini option ``cosim_controller``, relative to the ini
file, does the same) and ``--cosim-fmu=INSTANCE=PATH`` (any instance, repeatable). One
scenario with another FMU: its own file names it (``[fmus.controller] fmu = "..."``).
Markers: ``cosim`` on every scenario item, ``env_<kind>`` by environment (``env_rigid``,
``env_deformable``, ``env_nonuniform``; an FMU given by path: its file name, lower case),
``cosim_scenario(name=...)`` by scenario (``-m "cosim_scenario(name='rigid-30s')"`` on
pytest 8+; ``-k rigid-30s`` anywhere). The native FMU set (``cosim build --native``) is taken with
``--cosim-fmus=build/fmus-native``; no option builds it.

Nothing heavy is imported until a scenario file is collected: installing the project adds
no cost to a suite that has none.
"""
from __future__ import annotations

import os
import re
from pathlib import Path
from typing import List, Optional, Set

import pytest

__all__ = ["ScenarioFile", "ScenarioItem", "ScenarioFailed"]

_ENV_KINDS = ("rigid", "deformable", "nonuniform")
_MARKERS = [
    "cosim: a scenario test (a scenario file with an [expect] table), collected by the "
    "cosim plugin",
    "cosim_scenario(name): the scenario this item runs",
] + [f"env_{k}: a scenario test on the {k.capitalize()}Environment FMU" for k in _ENV_KINDS]


class ScenarioFailed(AssertionError):
    """A scenario's bounds failed (its run too, if it failed): `outcome` has the lines."""

    def __init__(self, outcome):
        super().__init__("\n".join(outcome.lines()))
        self.outcome = outcome


# ---------------------------------------------------------------------------- options
def pytest_addoption(parser):
    g = parser.getgroup("cosim", "cosim scenario tests")
    g.addoption("--cosim-fmus", metavar="DIR", default=None,
                help="take the project FMUs from DIR/<model>.fmu instead of building them "
                     "(default: built once per session into <rootdir>/build/fmus)")
    g.addoption("--cosim-out", metavar="DIR", default=None,
                help="keep each scenario test's CSV, JSON and PNG in DIR (paths in the "
                     "report)")
    g.addoption("--cosim-controller", metavar="PATH", default=None,
                help="run every scenario test with this controller FMU in place of its own "
                     "(relative to the current folder; default: the ini option "
                     "cosim_controller, relative to the ini file)")
    g.addoption("--cosim-fmu", metavar="INSTANCE=PATH", action="append", default=[],
                help="swap the FMU of any instance in every scenario test (repeatable)")
    g.addoption("--cosim-stop", metavar="T", type=float, default=None,
                help="a quick smoke pass: stop every longer scenario at T s and judge the "
                     "bounds a part of the run must keep")
    parser.addini("cosim_controller", default="",
                  help="the controller FMU every scenario test runs (a path relative to "
                       "the ini file)")
    parser.addini("cosim_scenarios", type="paths", default=[],
                  help="folders of scenario files (*.toml with an [expect] table) to "
                       "collect as tests")


class _State:
    """The session's settings and its FMU set (per process: each xdist worker has one)."""

    def __init__(self, config):
        self.config = config
        fmus = config.getoption("cosim_fmus")
        self.fmu_dir: Optional[Path] = Path(fmus).expanduser().resolve() if fmus else None
        if self.fmu_dir is not None and not self.fmu_dir.is_dir():
            raise pytest.UsageError(f"--cosim-fmus {fmus}: no such folder")
        out = config.getoption("cosim_out")
        self.out: Optional[Path] = Path(out).expanduser().resolve() if out else None
        self.stop = config.getoption("cosim_stop")
        if self.stop is not None and not self.stop > 0:
            raise pytest.UsageError(f"--cosim-stop {self.stop:g}: must be > 0 s")
        # FMUs swapped into every scenario (cosim.api.vary's replace): instance -> path;
        # the ini option's path is relative to the ini file, the options' to the current
        # folder
        self.replace = {}
        here = Path(config.invocation_params.dir)
        ini_dir = config.inipath.parent if config.inipath else Path(config.rootpath)
        swaps = [("controller", config.getini("cosim_controller"), "cosim_controller", ini_dir),
                 ("controller", config.getoption("cosim_controller"), "--cosim-controller",
                  here)]
        for item in config.getoption("cosim_fmu") or ():
            name, sep, path = item.partition("=")
            if not sep or not name or not path:
                raise pytest.UsageError(f"--cosim-fmu {item}: expected INSTANCE=PATH.fmu")
            swaps.append((name, path, f"--cosim-fmu {item}", here))
        for name, path, option, base in swaps:
            if path:
                p = (base / path).resolve()
                if not p.is_file():
                    raise pytest.UsageError(f"{option}: FMU file {p} not found")
                self.replace[name] = str(p)
        self.folders: List[Path] = []
        for p in config.getini("cosim_scenarios"):
            p = Path(p).resolve()
            if not p.is_dir():
                raise pytest.UsageError(f"cosim_scenarios: {p}: no such folder")
            self.folders.append(p)
        self.roots = list(self.folders)
        here = Path(config.invocation_params.dir)
        given = [(here / a.split("::")[0]).resolve() for a in config.args]
        if config.args_source == pytest.Config.ArgsSource.ARGS:  # paths named by the user
            self.roots += [p for p in given if p.exists()]
        else:  # a bare run: the ini folders join testpaths (or the current folder)
            for f in self.folders:
                if not any(f == g or g in f.parents for g in given):
                    config.args.append(str(f))
        self.needed: Set[str] = set()          # project FMUs the collected scenarios name
        self._built: Optional[Path] = None
        self._build_error: Optional[str] = None
        self.markers: Set[str] = set()

    def in_scope(self, path: Path) -> bool:
        path = path.resolve()
        return any(path == r or r in path.parents for r in self.roots)

    def project_fmus(self) -> Path:
        """The folder of the project FMUs, built on first use (once per process)."""
        if self.fmu_dir is not None:
            return self.fmu_dir
        if self._built is None and self._build_error is None:
            from cosim import api
            from cosim.testing import one_line
            out = Path(self.config.rootpath) / "build" / "fmus"
            try:
                with _lock(out / ".cosim-build.lock"):
                    api.build(sorted(self.needed), out=out)
                self._built = out
            except api.BuildError as exc:
                self._build_error = f"cannot build the FMUs: {one_line(exc)}"
        if self._build_error is not None:
            pytest.fail(self._build_error, pytrace=False)
        return self._built

    def mark(self, name: str, doc: str) -> str:
        """Register marker `name` (for --strict-markers) once; return it."""
        if name not in self.markers:
            self.markers.add(name)
            self.config.addinivalue_line("markers", f"{name}: {doc}")
        return name


class _lock:
    """An exclusive lock on a file (POSIX flock), so that processes building the same
    FMUs take turns: the second finds them built."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self):
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            import fcntl
            fcntl.flock(self.fd, fcntl.LOCK_EX)
        except ImportError:  # pragma: no cover - not POSIX: no lock
            pass
        return self

    def __exit__(self, *exc):
        os.close(self.fd)  # releases the lock


_STATE = pytest.StashKey[_State]()


_OPTIONS = ("--cosim-fmus", "--cosim-out", "--cosim-stop", "--cosim-controller", "--cosim-fmu")


def pytest_configure(config):
    for m in _MARKERS:
        config.addinivalue_line("markers", m)
    config.stash[_STATE] = _State(config)
    spaced = [a for a in config.invocation_params.args if a in _OPTIONS]
    if spaced:  # the value may have been taken for a test path when pytest chose its rootdir
        config.issue_config_time_warning(pytest.PytestConfigWarning(
            f"give {spaced[0]}=VALUE: pytest chose its rootdir ({config.rootpath}) and ini "
            f"file before it knew this option, taking its value for a test path"), stacklevel=2)


# ---------------------------------------------------------------------------- collection
def pytest_collect_file(file_path: Path, parent):
    if file_path.suffix != ".toml":
        return None
    state = parent.config.stash.get(_STATE, None)
    if state is None or not state.in_scope(file_path):
        return None
    try:
        text = file_path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None
    from cosim.testing import has_expect_table
    if not has_expect_table(text):
        return None
    return ScenarioFile.from_parent(parent, path=file_path)


class ScenarioFile(pytest.File):
    """A scenario file: one item, the scenario."""

    def collect(self):
        from cosim.api import ScenarioError, load
        from cosim.testing import one_line, shortened
        state = self.config.stash[_STATE]
        dropped = []
        from cosim.api import vary
        try:
            sc = load(self.path)
            if state.replace:
                sc = vary(sc, replace=state.replace)
            if state.stop is not None:
                sc, dropped = shortened(sc, state.stop)
        except ScenarioError as exc:
            raise self.CollectError(one_line(exc)) from None
        item = ScenarioItem.from_parent(self, name=sc.name, scenario=sc, dropped=dropped)
        item.add_marker("cosim")
        item.add_marker(pytest.mark.cosim_scenario(name=sc.name))
        kind = _environment(sc)
        if kind is not None:
            item.add_marker(state.mark(f"env_{kind}", "a scenario test on this environment"))
        state.needed.update(i.fmu for i in sc.instances if not i.is_path)
        yield item


def _environment(sc) -> Optional[str]:
    """The environment's short name: rigid, deformable, nonuniform, or the stem of an FMU
    file (lower case, letters, digits and _)."""
    from cosim.api import ENVIRONMENTS
    kinds = {v: k for k, v in ENVIRONMENTS.items()}
    insts = [i for i in sc.instances if i.name == "environment"] or \
        [i for i in sc.instances if i.fmu in kinds]
    if not insts:
        return None
    fmu = insts[0].fmu
    if fmu in kinds:
        return kinds[fmu]
    return re.sub(r"\W", "_", Path(fmu).stem.lower()) if insts[0].is_path else None


class ScenarioItem(pytest.Item):
    """One scenario run and checked against its [expect] bounds."""

    def __init__(self, *, scenario, dropped=(), **kwargs):
        super().__init__(**kwargs)
        self.scenario = scenario
        self.dropped = list(dropped)   # bounds a --cosim-stop run cannot judge
        self._system = None

    def setup(self):
        from cosim.api import prepare
        from cosim.testing import input_errors, one_line
        state = self.config.stash[_STATE]
        own = any(not i.is_path for i in self.scenario.instances)
        fmu_dir = state.project_fmus() if own else state.fmu_dir
        try:
            self._system = prepare(self.scenario, fmus=fmu_dir)
            return
        except input_errors() as exc:
            message = one_line(exc)
        # outside the except block: the message once, not again after "During handling of
        # the above exception"
        pytest.fail(message, pytrace=False)

    def runtest(self):
        from cosim.testing import check
        state = self.config.stash[_STATE]
        system, self._system = self._system, None
        o = check(self.scenario, source=str(self.path), out=state.out,
                  plot=state.out is not None, system=system)
        if o.error is not None:
            pytest.fail(o.error, pytrace=False)
        for p in o.run.paths:
            self.user_properties.append((f"cosim_{Path(p).suffix.lstrip('.')}", str(p)))
        self.user_properties.append(("cosim_run_wall_time_s", f"{o.run.wall_time_s:.3f}"))
        text = o.table()
        if self.dropped:
            text += (f"\n  --cosim-stop {self.scenario.simulation.stop:g}: not judged on a "
                     f"part of the run: {', '.join(self.dropped)}")
        self.add_report_section("call", "cosim", text)
        if o.failed:
            raise ScenarioFailed(o)

    def teardown(self):
        self._system = None

    def repr_failure(self, excinfo, style=None):
        if isinstance(excinfo.value, ScenarioFailed):
            return str(excinfo.value)
        return super().repr_failure(excinfo, style)

    def reportinfo(self):
        return self.path, None, f"scenario {self.name}"
