"""Scenario tests: a scenario file with an ``[expect]`` table is one test.

:func:`check` runs one scenario and scores it against its bounds (cosim.cli.execute,
cosim.results.metrics.check_expectations) into an :class:`Outcome`, which words the verdict in
`cosim check`'s lines. `cosim check` prints those lines and, with ``--junit FILE``, writes
them as a JUnit XML report (:mod:`cosim.results.junit`); the pytest plugin
(:mod:`cosim.testing.pytest_plugin`, registered through the ``pytest11`` entry point) makes
each scenario file a test item whose failure lists the same lines.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, List, Optional

__all__ = ["Outcome", "check", "shortened", "has_expect_table", "input_errors", "one_line"]

# metrics that are maxima over the run (or its error window): a part of the run can only
# keep an upper bound that the whole run keeps
_MAXIMA = ("max_force_error", "max_position_error", "max_deflection", "max_penetration",
           "max_force_actual", "max_force_desired", "wall_time_s")
_WINDOWED = ("max_force_error", "max_position_error")


def has_expect_table(text: str) -> bool:
    """Whether scenario TOML text has a top-level ``[expect]`` table (read as text, so that
    a malformed file that means to be a scenario test is still recognised as one)."""
    import re
    return re.search(r"^[ \t]*\[[ \t]*expect[ \t]*\][ \t]*(#.*)?$", text, re.M) is not None


def input_errors() -> tuple:
    """The exceptions that mean bad input (a scenario, an FMU, a build): reported in one
    line, never with a traceback."""
    from cosim.builders import pyfmu as build
    from cosim.engine.fmi import FmuError
    from cosim.results.files import OutDirError
    from cosim.formats.scenario import ScenarioError
    return ScenarioError, FmuError, build.BuildError, OutDirError


def one_line(exc: BaseException) -> str:
    """An input error's message in one line, as `cosim check` prints it (of a build error,
    its first line: the build's log follows it)."""
    from cosim.builders.pyfmu import BuildError
    text = str(exc).strip()
    if isinstance(exc, BuildError):
        text = text.splitlines()[0] if text else "build failed"
    return " ".join(text.split()) or type(exc).__name__


def shortened(sc, stop: float):
    """`sc` stopped at `stop` s for a smoke pass (a scenario already as short runs as it is),
    with the bounds that a part of the run must still keep: the run reaches `stop` and is
    stable, each upper bound on a maximum holds, contact is kept from contact_after on.
    Lower bounds, rms bounds and whatever falls after `stop` cannot be judged on a part
    and are dropped. Return (scenario, the dropped bounds in words)."""
    import dataclasses

    from cosim.cli import vary
    from cosim.formats.scenario import Bound
    if stop >= sc.simulation.stop:
        return sc, []
    short = vary(sc, stop=stop)
    e = sc.expect
    window_lost = sc.metrics.window is not None and short.metrics.window is None
    keep, dropped = [], []
    for b in e.bounds:
        if b.metric not in _MAXIMA or (b.metric in _WINDOWED and window_lost):
            dropped.append(b.metric)
            continue
        if b.min is not None:
            dropped.append(f"{b.metric} >= {b.min:g}")
        if b.max is not None:
            keep.append(Bound(b.metric, None, b.max))
    contact_after = e.contact_after
    if contact_after is not None and contact_after >= stop:
        dropped.append(f"contact_after = {contact_after:g} s")
        contact_after = None
    expect = dataclasses.replace(e, bounds=tuple(keep), contact_after=contact_after)
    return dataclasses.replace(short, expect=expect), dropped


@dataclass
class Outcome:
    """One scenario checked: its run, metrics and failed bounds, or the input error that
    stopped it before it ran."""
    source: str                         # the file (or shipped name) as given
    scenario: object = None             # cosim.formats.scenario.Scenario, once loaded
    result: object = None               # cosim.engine.master.RunResult, once run
    metrics: Dict = field(default_factory=dict)
    failed: List[str] = field(default_factory=list)   # cosim.results.metrics.check_expectations
    error: Optional[str] = None         # bad input, one line
    paths: List[Path] = field(default_factory=list)   # CSV, JSON, PNG written
    time_s: float = 0.0                 # wall time of the check: load, build, run, write

    @property
    def name(self) -> str:
        return self.scenario.name if self.scenario is not None else Path(self.source).stem

    @property
    def verdict(self) -> str:
        return "ERROR" if self.error is not None else "FAIL" if self.failed else "PASS"

    def line(self) -> str:
        """`cosim check`'s line: verdict, name, and the run's headline."""
        if self.error is not None:
            return f"ERROR {self.source}: {self.error}"
        from cosim.cli import _headline
        if self.scenario.expect.empty and self.result.completed:
            head = f"PASS {self.name} (no expectations)"
        else:
            head = f"{self.verdict} {self.name}"
        return f"{head}  [{_headline(self.result).split(': ', 1)[1]}]"

    def lines(self) -> List[str]:
        """The line and each failed bound under it, as `cosim check` prints them."""
        return [self.line()] + [f"  - {p}" for p in self.failed]

    def table(self) -> str:
        """What `cosim run` prints of the run: the headline, the FMU's message if it
        failed, the errors against the paper's and the bounds, warnings, the files."""
        if self.result is None:
            return self.line()
        from cosim.cli import _headline, _table
        out = [_headline(self.result)]
        if not self.result.completed:
            out.append(f"error: {self.result.error}")
        out.append(_table(self.result, self.metrics))
        out += [f"  warning: {w}" for w in self.result.warnings[:10]]
        if self.paths:
            out.append("results: " + ", ".join(str(p) for p in self.paths))
        return "\n".join(out)


def check(sc, source: Optional[str] = None, *, out: Optional[Path] = None, fmu_dir=None,
          plot: bool = False, progress: bool = False, system=None) -> Outcome:
    """Run the loaded scenario `sc` and check its bounds. Bad input found on the way (a
    variable or unit the model descriptions do not have, a missing or unbuildable FMU) is
    the outcome's `error`; a failed run is a failed bound (its FMU's message in the line)."""
    from cosim.cli import execute
    t0 = time.perf_counter()
    o = Outcome(source or str(sc.source or sc.name), scenario=sc)
    try:
        o.result, o.metrics, o.failed, o.paths = execute(
            sc, out, plot=plot, progress=progress, fmu_dir=fmu_dir, system=system)
    except input_errors() as exc:
        o.error = one_line(exc)
    o.time_s = time.perf_counter() - t0
    return o
