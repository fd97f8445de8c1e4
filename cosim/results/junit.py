"""`cosim check --junit FILE`: the checked scenarios as a JUnit XML report, which CI servers
read as test results.

One ``<testsuite name="cosim check">`` in ``<testsuites>``; per scenario one ``<testcase>``
(classname ``cosim.check``, name the scenario's, time the check's wall time in seconds:
loading, FMU set-up, the run and its files) with

- one ``<failure>`` per failed bound, its message `cosim check`'s line for that bound (a
  failed run is the failed bound ``stable``, or the line "the run stopped ...", with the
  FMU's message);
- one ``<error>`` for bad input (an unknown variable, a missing FMU, malformed TOML), the
  one-line message;
- ``<system-out>``: what `cosim run` prints of the run (headline, the table of errors
  against the paper's and the bounds, warnings, the files written), then the check lines.

The element and attribute names are those JUnit consumers share (Ant's junitreport, the
Jenkins and GitLab readers): times with at most 3 decimals, no attributes beyond those.
"""
from __future__ import annotations

import datetime
import socket
from pathlib import Path
from typing import Sequence
from xml.etree import ElementTree as ET

__all__ = ["write", "to_xml"]

SUITE = "cosim check"
CLASSNAME = "cosim.check"


def _t(seconds: float) -> str:
    return f"{max(0.0, seconds):.3f}"


def to_xml(outcomes: Sequence, suite: str = SUITE) -> ET.Element:
    """The report of `outcomes` (cosim.api.Check) as an element tree."""
    failures = sum(1 for o in outcomes if o.error is None and o.failed)
    errors = sum(1 for o in outcomes if o.error is not None)
    total = sum(o.time_s for o in outcomes)
    counts = dict(tests=str(len(outcomes)), failures=str(failures), errors=str(errors),
                  time=_t(total))
    root = ET.Element("testsuites", name=suite, **counts)
    ts = ET.SubElement(root, "testsuite", name=suite, skipped="0", **counts,
                       timestamp=datetime.datetime.now().isoformat(timespec="seconds"),
                       hostname=socket.gethostname())
    for o in outcomes:
        tc = ET.SubElement(ts, "testcase", classname=CLASSNAME, name=o.name, time=_t(o.time_s))
        if o.error is not None:
            ET.SubElement(tc, "error", message=o.error, type="input").text = o.line()
        for p in o.failed:
            ET.SubElement(tc, "failure", message=p, type="bound").text = p
        ET.SubElement(tc, "system-out").text = (
            (o.table() + "\n" if o.run is not None else "") + "\n".join(o.lines()) + "\n")
    return root


def write(outcomes: Sequence, path, suite: str = SUITE) -> Path:
    """Write the report to `path` (its folder made as needed); return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tree = ET.ElementTree(to_xml(outcomes, suite))
    ET.indent(tree, space="  ")
    tree.write(path, encoding="utf-8", xml_declaration=True)
    return path
