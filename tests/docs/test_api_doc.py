"""The public API is what docs/api.md (and the README's tour) shows: every name of
`cosim.__all__` is documented in docs/api.md with its signature, rendered from its
docstring; the page documents nothing else as `cosim.NAME`; and the README's tour and the
page's examples use only public names. (The examples themselves run in
tests/docs/test_doc_blocks.py, which also checks what they print.)"""
import importlib.util
import inspect
import re
import sys
from pathlib import Path

import pytest

import cosim

REPO = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("readme_tables", REPO / "docs" / "readme_tables.py")
rt = importlib.util.module_from_spec(spec)
sys.modules["readme_tables"] = rt
spec.loader.exec_module(rt)
API = (REPO / "docs" / "api.md").read_text()
README = (REPO / "README.md").read_text()
REFERENCE = rt.block(API, "api-reference")


def _heading(name):
    obj = getattr(cosim, name)
    if inspect.isclass(obj) and issubclass(obj, BaseException):
        return f"#### `cosim.{name}("
    if inspect.isclass(obj) or not callable(obj):
        return f"#### `cosim.{name}`"
    return f"#### `cosim.{name}()`"


@pytest.mark.parametrize("name", cosim.__all__)
def test_every_public_name_has_its_entry_in_the_reference(name):
    assert REFERENCE.count(_heading(name)) == 1, name
    obj = getattr(cosim, name)
    if callable(obj) and not (inspect.isclass(obj) and issubclass(obj, BaseException)):
        # its signature: every parameter, by name, in order
        entry = REFERENCE.split(_heading(name), 1)[1].split("\n#### ", 1)[0]
        shown = re.search(r"```python\n(.*?)```", entry, re.S).group(1)
        params = [p for p in inspect.signature(obj).parameters]
        positions = [shown.find(p + ("=" if inspect.signature(obj).parameters[p].default
                                     is not inspect.Parameter.empty else ""))
                     for p in params]
        assert all(i >= 0 for i in positions) and positions == sorted(positions), (name, shown)
    doc = inspect.getdoc(obj)
    if doc and not isinstance(obj, (tuple, dict)):
        first = " ".join(doc.split("\n\n")[0].split())
        assert first in " ".join(REFERENCE.split()), f"{name}: its docstring's first paragraph"


def test_the_reference_documents_only_public_names_in_their_order():
    names = re.findall(r"^#### `cosim\.(\w+)", REFERENCE, re.M)
    assert names == list(cosim.__all__)


def test_the_reference_is_the_rendering_of_the_docstrings():
    assert REFERENCE.rstrip("\n") == rt.rendered("api-reference").rstrip("\n"), (
        "docs/api.md's reference: python docs/readme_tables.py api-reference --write")


def test_run_and_check_members_are_documented():
    for cls, members in ((cosim.Run, ("records", "metrics", "failed", "paths", "column",
                                      "report", "completed", "passed", "status", "error")),
                         (cosim.Check, ("verdict", "passed", "failed", "error", "run",
                                        "line"))):
        entry = REFERENCE.split(f"#### `cosim.{cls.__name__}`", 1)[1].split("\n#### ", 1)[0]
        for m in members:
            attr = inspect.getattr_static(cls, m, None)
            shown = f"- `.{m}(" if inspect.isfunction(attr) else f"- `.{m}`"
            assert shown in entry, (cls.__name__, m)


def _used(text):
    """The `cosim.NAME` the page's Python blocks use."""
    code = "\n".join(re.findall(r"```python\n(.*?)```", text, re.S))
    return set(re.findall(r"\bcosim\.(\w+)", code))


@pytest.mark.parametrize("page", ["README.md", "docs/api.md"])
def test_the_examples_use_only_public_names(page):
    used = _used((REPO / page).read_text())
    assert used, page
    assert used <= set(cosim.__all__), used - set(cosim.__all__)


def test_the_guide_part_shows_each_function_of_the_tour():
    guide = API.split("## Reference", 1)[0]
    for name in ("load", "vary", "run", "check", "compare", "export", "build", "sweep",
                 "write_junit", "load_study", "INPUT_ERRORS", "one_line"):
        assert f"cosim.{name}" in guide, name
    for name in ("run", "check", "sweep", "export"):
        assert f"cosim {name}" in README or f"cosim.{name}" in README, name
