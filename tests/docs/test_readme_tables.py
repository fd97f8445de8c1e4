"""docs/readme_tables.py: every README table and measured figure is rendered from committed
data between marker comments, with its script named beside it, and README.md holds exactly
that rendering (a changed datum, or a hand-edited figure, fails here)."""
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
README = (REPO / "README.md").read_text()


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


def test_every_table_has_one_marked_block_naming_its_command():
    for name in rt.TABLES:
        marker = f"<!-- table: {name} (python docs/readme_tables.py {name} --write) -->"
        assert README.count(marker) == 1, name
    # and no marker in the README names a table the script does not know
    import re
    assert set(re.findall(r"<!-- table: (\S+) ", README)) == set(rt.TABLES)


@pytest.mark.parametrize("name", list(rt.TABLES))
def test_the_readme_block_is_the_rendering_of_the_committed_data(name):
    assert rt.block(README, name).rstrip("\n") == rt.rendered(name).rstrip("\n"), (
        f"README.md's table {name} is not what its data renders: "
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


@pytest.mark.parametrize("name", list(rt.TABLES))
def test_changed_data_fails_the_readme_check(name, monkeypatch):
    original = rt.load
    monkeypatch.setattr(rt, "load", lambda rel: _perturbed(original(rel)))
    assert rt.stale(README, [name]) == [name]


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
    assert rt.stale(README) == ["fidelity", "fidelity-reading"]


def test_the_check_command_reports_a_hand_edited_figure(tmp_path, monkeypatch, capsys):
    start = README.index("<!-- table: fidelity ")
    row = re.compile(r"\| `rigid-30s` \| ([0-9.]+) mN \|").search(README, start)
    assert row, "no rigid-30s row in the fidelity table"
    figure = row.group(1)
    edited = README[:row.start(1)] + figure + "1" + README[row.end(1):]  # one digit more
    f = tmp_path / "README.md"
    f.write_text(edited)
    monkeypatch.setattr(rt, "README", f)
    assert rt.main(["all", "--check"]) == 1
    assert "table fidelity differs" in capsys.readouterr().err
    f.write_text(README)
    assert rt.main(["all", "--check"]) == 0


def test_every_source_names_its_commands_and_committed_data():
    for name, s in rt.SOURCES.items():
        for d in s.data:
            assert list(REPO.glob(d)), f"{name}: no committed {d}"
        for argv in s.commands:
            script = argv[1]
            assert script == "-m" or (REPO / script).is_file(), (name, argv)
    # every table's source is known, and every source feeds a table or a README figure
    assert {t.source for t in rt.TABLES.values()} <= set(rt.SOURCES)


def test_no_figure_is_transcribed():
    """Data typed in from an earlier README (while the scripts gained their --out) was marked
    with the commit it came from and the command that makes it; it has all been rerun since,
    so every figure in the README is a script's output."""
    marked = []
    for f in sorted((REPO / "docs").rglob("*.json")):
        doc = json.loads(f.read_text())
        meta = doc.get("meta", doc) if isinstance(doc, dict) else {}  # bench_native: flat
        if "transcribed" in meta:
            marked.append(str(f.relative_to(REPO)))
    assert not marked, f"transcribed, to be regenerated: {marked}"
