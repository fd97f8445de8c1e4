"""Scenario tests: a scenario file with an ``[expect]`` table is one test.

:func:`check` (cosim.api.check) runs one scenario and scores it against its bounds into a
:class:`cosim.api.Check`, which words the verdict in `cosim check`'s lines. `cosim check` prints those lines and, with ``--junit FILE``, writes
them as a JUnit XML report (:mod:`cosim.results.junit`); the pytest plugin
(:mod:`cosim.testing.pytest_plugin`, registered through the ``pytest11`` entry point) makes
each scenario file a test item whose failure lists the same lines.
"""
from __future__ import annotations

from typing import List, Tuple

from cosim import api

__all__ = ["check", "shortened", "has_expect_table", "input_errors", "one_line", "Outcome"]

#: the verdict of one scenario test (cosim.api.Check)
Outcome = api.Check
check = api.check
one_line = api.one_line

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
    """The exceptions that mean bad input (a scenario, an FMU, a build, a results folder):
    reported in one line, never with a traceback."""
    return api.INPUT_ERRORS


def shortened(sc, stop: float) -> Tuple[object, List[str]]:
    """`sc` stopped at `stop` s for a smoke pass (a scenario already as short runs as it is),
    with the bounds that a part of the run must still keep: the run reaches `stop` and is
    stable, each upper bound on a maximum holds, contact is kept from contact_after on.
    Lower bounds, rms bounds and whatever falls after `stop` cannot be judged on a part
    and are dropped. Return (scenario, the dropped bounds in words)."""
    import dataclasses

    from cosim.formats.scenario import Bound
    if stop >= sc.simulation.stop:
        return sc, []
    short = api.vary(sc, stop=stop)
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
