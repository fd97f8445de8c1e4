"""Every ```toml block of README.md and docs/*.md parses, and a block that is a whole
scenario or a whole study file loads with cosim's own loader as pasted (the full scenario
example of docs/scenarios.md had `auto_connect` inside [fmus.environment], which TOML reads
as a key of that table).

A block that is part of a scenario file (tables to add to one, not a file on its own) says
so in an HTML comment on the line before it, naming the test that runs it in a whole
scenario; it still parses:

    <!-- doc-toml: part (tests/PATH.py runs it in a whole scenario) -->
"""
from __future__ import annotations

import re
import tomllib
from pathlib import Path

import pytest

from cosim.formats import scenario as S
from cosim.studies import study as ST

REPO = Path(__file__).resolve().parents[2]
PAGES = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
FENCE = re.compile(r"^```([\w-]*)[^\n]*\n(.*?)^```[ \t]*$", re.S | re.M)
PART = re.compile(r"<!--\s*doc-toml:\s*part\s*\(([^)]*)\)\s*-->[ \t]*\n\Z")


def toml_blocks():
    for page in PAGES:
        text = page.read_text()
        for m in FENCE.finditer(text):
            if m.group(1) == "toml":
                line = text.count("\n", 0, m.start()) + 1
                part = PART.search(text, 0, m.start())   # on the line before the fence
                why = part.group(1) if part else None
                yield pytest.param(page, m.group(2), why,
                                   id=f"{page.relative_to(REPO)}:{line}")


BLOCKS = list(toml_blocks())


def test_the_pages_have_toml_blocks_to_check():
    assert len(BLOCKS) >= 3


def kind(doc: dict) -> str:
    if "fmus" in doc:
        return "scenario"
    if "scenario" in doc and "parameters" in doc:
        return "study"
    return "fragment"


@pytest.mark.parametrize("page,code,part", BLOCKS)
def test_a_toml_block_of_the_docs_parses_and_loads(page, code, part, tmp_path):
    doc = tomllib.loads(code)              # a TOML error names the line
    what = kind(doc)
    if part is not None:                   # tables of a scenario: the test it names runs it
        runner = REPO / part.split()[0]
        assert runner.is_file() and page.name in runner.read_text(), part
        return
    f = tmp_path / "block.toml"
    f.write_text(code)
    if what == "scenario":
        sc = S.load(f)
        assert sc.instances, "a scenario of no instance"
    elif what == "study":
        st = ST.load(f)
        assert st.points()


def test_the_check_catches_a_key_that_landed_in_the_wrong_table(tmp_path):
    """The old example: auto_connect after [fmus.environment] is a key of that table."""
    f = tmp_path / "s.toml"
    f.write_text('name = "s"\n[fmus.plant]\nfmu = "FlexibleManipulator"\n[fmus.controller]\n'
                 'fmu = "HybridController"\n[fmus.environment]\nfmu = "RigidEnvironment"\n\n'
                 'auto_connect = true\n')
    with pytest.raises(S.ScenarioError, match="fmus.environment"):
        S.load(f)
