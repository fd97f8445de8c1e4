"""Scenario tests: a scenario file with an ``[expect]`` table is one test.

:func:`check` (cosim.api.check) runs one scenario and scores it against its bounds into a
:class:`cosim.api.Check`, which words the verdict in `cosim check`'s lines. `cosim check` prints those lines and, with ``--junit FILE``, writes
them as a JUnit XML report (:mod:`cosim.results.junit`); the pytest plugin
(:mod:`cosim.testing.pytest_plugin`, registered through the ``pytest11`` entry point) makes
each scenario file a test item whose failure lists the same lines.
"""
from __future__ import annotations

from cosim import api

__all__ = ["check", "shortened", "has_expect_table", "input_errors", "one_line", "Outcome"]

#: the verdict of one scenario test (cosim.api.Check)
Outcome = api.Check
check = api.check
one_line = api.one_line
shortened = api.shortened


def has_expect_table(text: str) -> bool:
    """Whether scenario TOML text has a top-level ``[expect]`` table (read as text, so that
    a malformed file that means to be a scenario test is still recognised as one)."""
    import re
    return re.search(r"^[ \t]*\[[ \t]*expect[ \t]*\][ \t]*(#.*)?$", text, re.M) is not None


def input_errors() -> tuple:
    """The exceptions that mean bad input (a scenario, an FMU, a build, a results folder):
    reported in one line, never with a traceback."""
    return api.INPUT_ERRORS


