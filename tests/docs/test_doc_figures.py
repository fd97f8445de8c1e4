"""Figures stated in the pages come from runs a reader can repeat (docs/readme_tables.py):
the raised-gains example of docs/ci.md said max_force_error = 0.1426 N where a run gives
0.0368 N. Its figures are now rendered from committed data, and that data is what the
command beside it gives today."""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from fixtures.processes import HANG

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "docs"))
import readme_tables as rt  # noqa: E402


@pytest.mark.fmu
def test_the_raised_gains_data_is_what_its_command_gives(tmp_path):
    src = rt.SOURCES["ci-raised-gains"]
    (argv,) = src.commands
    argv = [sys.executable if a == "python" else a for a in argv]
    argv[argv.index("--out") + 1] = str(tmp_path)
    r = subprocess.run(argv, cwd=REPO, capture_output=True, text=True, timeout=HANG)
    assert r.returncode in src.ok, r.stderr
    got = json.loads((tmp_path / "rigid-soft-force-loop.json").read_text())
    kept = rt.load(rt.CI_RAISED)
    for key in ("max_force_error", "max_position_error", "max_deflection"):
        assert got["metrics"][key] == pytest.approx(kept["metrics"][key], rel=1e-9), key
    assert got["expect"]["failed"] == kept["expect"]["failed"]


def test_a_failed_bound_is_quoted_only_inside_a_rendered_block():
    """A bound's failure line ("... = V N exceeds the bound ...") is a run's figure: in
    README.md and docs/*.md it may appear only between table markers."""
    stray = []
    for page in rt.files():
        text = rt.RENDERED.sub("", page.read_text()) if hasattr(rt, "RENDERED") else \
            re.sub(r"<!-- table: .*?<!-- /table -->", "", page.read_text(), flags=re.S)
        for m in re.finditer(r"= [0-9.e+-]+ \S+ exceeds the bound", text):
            stray.append(f"{page.relative_to(REPO)}: {m.group(0)}")
    assert not stray, stray
