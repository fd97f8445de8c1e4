"""docs/other-tools.md: its table of differences is the rendering of the committed
data (benchmarks/one_fmu.py writes docs/one-fmu/one_fmu.json), and the data says what the
page says of it. The page's examples are run by tests/exporters/test_container.py."""
import copy
import importlib.util
import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
spec = importlib.util.spec_from_file_location("one_fmu_bench", REPO / "benchmarks" / "one_fmu.py")
bench = importlib.util.module_from_spec(spec)
sys.modules["one_fmu_bench"] = bench
spec.loader.exec_module(bench)
PAGE = (REPO / "docs" / "other-tools.md").read_text()
DATA = json.loads(bench.DEFAULT_JSON.read_text())


def test_the_page_holds_the_table_rendered_from_the_data():
    assert bench.block(PAGE) == bench.table(DATA)
    changed = copy.deepcopy(DATA)
    changed["runs"][0]["tools"]["fmpy"]["max_force_error"] += 1e-3
    assert bench.block(PAGE) != bench.table(changed)
    assert bench.rewrite(PAGE, bench.table(DATA)) == PAGE


def test_the_data_shows_what_the_page_says():
    runs = {(r["scenario"], r["algorithm"]): r for r in DATA["runs"]}
    assert set(runs) == {(s, a) for s in bench.SCENARIOS for a in bench.ALGORITHMS}
    for r in runs.values():
        for tool, t in r["tools"].items():
            # bit for bit with cosim's own run, every tool, every scheduling
            assert t["completed"] and t["expect_kept"] and t["max_difference"] == 0.0, tool
        assert r["tools"]["libcosim"]["max_force_error"] == r["reference"]["max_force_error"]
    rigid = runs[("rigid-30s", "gauss-seidel")]
    # the examples' printed figures (run by tests/exporters/test_container.py) are the data's
    assert f"prints `True {rigid['reference']['max_force_error']:.4f}`" in PAGE
    assert f"max force error {rigid['tools']['fmpy']['max_force_error']:.4f} N\n" in PAGE
    # the native FMUs inside carry every platform the container's runtime has
    assert DATA["runtime_platforms"] == ["linux64", "win64", "darwin64"]
    assert sorted(DATA["platforms"]) == sorted(DATA["runtime_platforms"])


def test_the_figures_of_a_container_stepping_jacobi_are_cosim_jacobi_figures():
    """A container of the SSP steps Jacobi: its figures are those of cosim's Jacobi master
    in the per-master table of docs/fidelity.md (docs/masters/masters.json)."""
    r = next(r for r in DATA["runs"] if r["scenario"] == "rigid-30s"
             and r["algorithm"] == "jacobi")
    masters = json.loads((REPO / "docs" / "masters" / "masters.json").read_text())
    jacobi = next(m for m in masters if m["scenario"] == "rigid-30s")["masters"]["jacobi"]
    assert round(r["reference"]["max_force_error"], 4) == round(jacobi["max_force_error"], 4)
    assert round(r["reference"]["max_position_error"] * 1e3, 3) == \
        round(jacobi["max_position_error"] * 1e3, 3)
