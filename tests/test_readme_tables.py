"""docs/readme_tables.py: README tables are rewritten from a run between marker comments,
and the `cosim check` table in README.md is one of them, with its script named beside it."""
import importlib.util
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("readme_tables", REPO / "docs" / "readme_tables.py")
rt = importlib.util.module_from_spec(spec)
spec.loader.exec_module(rt)


def test_rewrite_replaces_only_the_named_block():
    text = ("intro\n<!-- table: a (make a) -->\nold a\n<!-- /table -->\nmiddle\n"
            "<!-- table: b -->\nold b\n<!-- /table -->\nend\n")
    new = rt.rewrite(text, "a", "| new |\n")
    assert new == text.replace("old a\n", "| new |\n")
    assert rt.rewrite(new, "a", "| new |\n") == new  # idempotent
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


def test_the_readme_check_table_comes_from_the_script():
    text = (REPO / "README.md").read_text()
    start = text.index("<!-- table: check (python docs/readme_tables.py check --write) -->")
    block = text[start:text.index("<!-- /table -->", start)]
    assert block.count("\n| `") == 4  # one row per shipped scenario
    # rewriting with the block's own rows changes nothing: the markers are well formed
    rows = block.split("\n", 1)[1]
    assert rt.rewrite(text, "check", rows) == text
