"""docs/readme_tables.py: every table and measured figure of README.md and docs/*.md is
rendered from committed data between marker comments, with its script named beside it, and
each page holds exactly that rendering (a changed datum, or a hand-edited figure, fails
here)."""
import copy
import importlib.util
import json
import re
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("readme_tables", REPO / "docs" / "readme_tables.py")
rt = importlib.util.module_from_spec(spec)
sys.modules["readme_tables"] = rt  # its dataclasses look their module up
spec.loader.exec_module(rt)
DOCS = rt.texts()                       # README.md and docs/*.md -> text


def test_rewrite_replaces_only_the_named_block():
    text = ("intro\n<!-- table: a (make a) -->\nold a\n<!-- /table -->\nmiddle\n"
            "<!-- table: a-b (make a-b) -->\nold ab\n<!-- /table -->\n"
            "<!-- table: b -->\nold b\n<!-- /table -->\nend\n")
    new = rt.rewrite(text, "a", "| new |\n")
    assert new == text.replace("old a\n", "| new |\n")
    assert rt.rewrite(new, "a", "| new |\n") == new  # idempotent
    assert rt.block(new, "a-b") == "old ab\n"         # a name is not a prefix of another
    with pytest.raises(ValueError, match="table: c"):
        rt.rewrite(text, "c", "x")


def _doc(name, **metrics):
    return {"scenario": name, "metrics": metrics, "paper": {"max_force_error": 0.02},
            "expect": {"passed": True, "failed": []}}


def test_the_check_table_shows_the_run_figures_beside_the_paper():
    md = rt.check_table([_doc("rigid-30s", max_force_error=0.0271, rms_force_error=0.004452,
                              max_position_error=3.22e-4, max_deflection=0.21,
                              real_time_factor=23.4)])
    head, rule, row = md.strip().splitlines()
    assert head.count("|") == rule.count("|") == row.count("|") == 10
    assert row.startswith("| `rigid-30s` | 0.0271 (0.02) | 0.00445 | 0.322 | - | 0.210 | - | 23 | met |")


def test_the_pages_are_the_readme_and_every_docs_page():
    assert rt.files()[0] == REPO / "README.md"
    assert set(rt.files()[1:]) == set((REPO / "docs").glob("*.md"))
    assert REPO / "docs" / "benchmarks.md" in rt.files()


def test_every_table_has_one_marked_block_naming_its_command_in_one_page():
    for name in rt.TABLES:
        marker = f"<!-- table: {name} (python docs/readme_tables.py {name} --write) -->"
        counts = {f: t.count(marker) for f, t in DOCS.items() if marker in t}
        assert list(counts.values()) == [1], (name, counts)
    # and no marker in any page names a table the script does not know
    found = set()
    for t in DOCS.values():
        found |= set(re.findall(r"<!-- table: (\S+) ", t))
    assert found == set(rt.TABLES)


def test_where_names_the_page_and_refuses_a_block_in_two():
    assert rt.where("startup", DOCS) == REPO / "docs" / "benchmarks.md"
    assert rt.where("api-reference", DOCS) == REPO / "docs" / "api.md"
    two = {Path("a.md"): "<!-- table: x (c) -->\n<!-- /table -->\n",
           Path("b.md"): "<!-- table: x (c) -->\n<!-- /table -->\n"}
    with pytest.raises(ValueError, match="table x: .*found in a.md, b.md"):
        rt.where("x", two)
    with pytest.raises(ValueError, match="table y: .*none of"):
        rt.where("y", two)


@pytest.mark.parametrize("name", list(rt.TABLES))
def test_the_page_block_is_the_rendering_of_the_committed_data(name):
    page = rt.where(name, DOCS)
    assert rt.block(DOCS[page], name).rstrip("\n") == rt.rendered(name).rstrip("\n"), (
        f"{page.name}'s table {name} is not what its data renders: "
        f"python docs/readme_tables.py {name} --write")


def _perturbed(x, count=None):
    """Every number of a JSON document changed, by turns times 1.37 and times 0.61, so
    that ratios change too (bools and strings kept)."""
    count = [0] if count is None else count
    if isinstance(x, bool) or x is None or isinstance(x, str):
        return x
    if isinstance(x, (int, float)):
        count[0] += 1
        return x * (1.37 if count[0] % 2 else 0.61)
    if isinstance(x, dict):
        return {k: v if k == "parameters" else _perturbed(v, count) for k, v in x.items()}
    return [_perturbed(v, count) for v in x]


def _data_driven(name):
    """Tables whose data is committed JSON read through ``load`` (the API reference reads
    docstrings; the start-up table until its data exists says how to make it)."""
    src = rt.SOURCES[rt.TABLES[name].source]
    return name != "api-reference" and (not src.optional or src.present())


@pytest.mark.parametrize("name", [n for n in rt.TABLES if _data_driven(n)])
def test_changed_data_fails_the_page_check(name, monkeypatch):
    original = rt.load
    monkeypatch.setattr(rt, "load", lambda rel: _perturbed(original(rel)))
    assert rt.stale(DOCS, [name]) == [name]


def test_a_changed_docstring_fails_the_api_reference(monkeypatch):
    import cosim
    monkeypatch.setattr(cosim.build, "__doc__", "Build nothing.")
    assert rt.stale(DOCS, ["api-reference"]) == ["api-reference"]


def test_the_startup_table_renders_its_data_once_it_exists(monkeypatch, tmp_path):
    """Until benchmarks/bench_startup.py and docs/bench/startup.json exist, the block says
    how to make them; with both, it is the script's ``table`` of the data."""
    if not rt.SOURCES["startup"].present():
        assert "Not measured yet" in rt.rendered("startup")
    (tmp_path / "benchmarks").mkdir()
    (tmp_path / "docs" / "bench").mkdir(parents=True)
    (tmp_path / "benchmarks" / "bench_startup.py").write_text(
        "def table(doc):\n    return f\"| help | {doc['median_s']:.3f} s |\\n\"\n")
    (tmp_path / "docs" / "bench" / "startup.json").write_text('{"median_s": 0.1234}')
    monkeypatch.setattr(rt, "REPO", tmp_path)
    monkeypatch.delitem(sys.modules, "bench_startup", raising=False)
    try:
        assert rt.rendered("startup") == "| help | 0.123 s |\n"
    finally:
        sys.modules.pop("bench_startup", None)


def test_one_changed_figure_is_caught(monkeypatch):
    """The fidelity table's first force difference, times 1.5: that table and only the
    tables that show it (the reading's "times inside the bound") become stale."""
    original = rt.load

    def load(rel):
        doc = copy.deepcopy(original(rel))
        if rel == "docs/coupling/bench_coupling.json":
            doc["fidelity"]["rigid-30s"]["max_force_difference"] *= 1.5
        return doc
    monkeypatch.setattr(rt, "load", load)
    assert rt.stale(DOCS) == ["fidelity", "fidelity-reading"]


def test_the_check_command_reports_a_hand_edited_figure(tmp_path, monkeypatch, capsys):
    page = rt.where("fidelity", DOCS)
    text = DOCS[page]
    start = text.index("<!-- table: fidelity ")
    row = re.compile(r"\| `rigid-30s` \| ([0-9.]+) mN \|").search(text, start)
    assert row, "no rigid-30s row in the fidelity table"
    figure = row.group(1)
    edited = text[:row.start(1)] + figure + "1" + text[row.end(1):]  # one digit more
    copies = {}
    for f, t in DOCS.items():
        copies[f] = tmp_path / f.name
        copies[f].write_text(edited if f == page else t)
    monkeypatch.setattr(rt, "files", lambda: list(copies.values()))
    assert rt.main(["all", "--check"]) == 1
    assert f"{copies[page]}: table fidelity differs" in capsys.readouterr().err
    copies[page].write_text(text)
    assert rt.main(["all", "--check"]) == 0


def test_write_rewrites_each_block_in_its_own_page(tmp_path, monkeypatch):
    copies = {f: tmp_path / f.name for f in DOCS}
    for f, t in DOCS.items():
        copies[f].write_text(re.sub(r"(<!-- table: (?:check|masters) [^\n]*-->\n).*?"
                                    r"(<!-- /table -->)", r"\1stale\n\2", t, flags=re.S))
    monkeypatch.setattr(rt, "files", lambda: list(copies.values()))
    assert rt.main(["check", "--write"]) == 0 and rt.main(["masters", "--write"]) == 0
    for f, t in DOCS.items():
        assert copies[f].read_text() == t, f.name


def test_every_source_names_its_commands_and_committed_data():
    for name, s in rt.SOURCES.items():
        for d in s.data:
            assert list(REPO.glob(d)) or s.optional, f"{name}: no committed {d}"
        for argv in s.commands:
            script = argv[1]
            assert script == "-m" or (REPO / script).is_file() or s.optional, (name, argv)
    # every table's source is known, and every source feeds a table or a page's figure
    assert {t.source for t in rt.TABLES.values()} <= set(rt.SOURCES)


def test_no_figure_is_transcribed():
    """Data typed in from an earlier README (while the scripts gained their --out) was marked
    with the commit it came from and the command that makes it; it has all been rerun since,
    so every figure in the pages is a script's output."""
    marked = []
    for f in sorted((REPO / "docs").rglob("*.json")):
        doc = json.loads(f.read_text())
        meta = doc.get("meta", doc) if isinstance(doc, dict) else {}  # bench_native: flat
        if "transcribed" in meta:
            marked.append(str(f.relative_to(REPO)))
    assert not marked, f"transcribed, to be regenerated: {marked}"
