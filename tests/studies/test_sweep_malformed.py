"""A sweep worker that returns a malformed row (None, a string, an unknown status, a
metric that is no number): that point is an error row saying why, the study goes on, and
neither the CSV nor the JSON records a non-number as finished (stand-in FMUs, a Dask
cluster of threads in this process so the test can swap the worker's function)."""
from __future__ import annotations

import csv
import json

import pytest

from cosim.studies import driver
from cosim.studies import study as S
from fixtures.master.standins import build_standins, scenario_file

pytestmark = pytest.mark.fmu

MALFORMED = {
    0: (None, "NoneType None instead of a table of results"),
    1: ("done", "str 'done' instead of a table of results"),
    2: ({"status": "splendid", "metrics": {}}, "unknown status 'splendid' (expected one of "
        "completed, failed, outside-bounds, error)"),
    3: ({"status": "completed", "metrics": {"max_force_error": "lots"}},
        "metric max_force_error = 'lots' is not a number"),
    4: ({"status": "completed", "metrics": ["lots"]}, "metrics is list ['lots'], not a table"),
    5: ({"status": "completed", "metrics": {"max_force_error": True}},
        "metric max_force_error = True is not a number"),
}


def _worker(task):
    """The real run_point, except at the malformed points."""
    if task.index in MALFORMED:
        return MALFORMED[task.index][0]
    from cosim.studies.point import run_point
    return run_point(task)


@pytest.fixture(scope="module")
def threads():
    from dask.distributed import Client
    c = Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None)
    yield c
    c.close()


def test_a_malformed_row_from_a_worker_is_that_points_error_row(tmp_path, threads,
                                                                 monkeypatch):
    fmus = build_standins()
    base = scenario_file(tmp_path, fmus, stop=0.1)
    values = ", ".join(f"{0.1 + 0.01 * i:.2f}" for i in range(len(MALFORMED) + 2))
    f = tmp_path / "bad.toml"
    f.write_text(f'name = "bad"\nscenario = "{base}"\nmetrics = ["max_force_error", "t_end"]\n'
                 f'[parameters]\n"controller.force_max" = [{values}]\n[output]\nfigure = false\n')
    monkeypatch.setattr(driver, "run_point", _worker)
    res = driver.run_study(S.load(f), tmp_path / "out", client=threads, progress=False,
                           plot=False)
    n = len(MALFORMED) + 2
    assert res.n_rows == n and res.count("error") == len(MALFORMED)
    assert res.count("error") + sum(res.count(s) for s in ("completed", "failed",
                                                           "outside-bounds")) == n
    doc = json.loads((tmp_path / "out" / "bad.json").read_text())
    with open(tmp_path / "out" / "bad.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    for i, (_, why) in MALFORMED.items():
        assert rows[i]["status"] == "error" and doc["rows"][i]["status"] == "error"
        assert doc["rows"][i]["error"] == f"the worker returned a malformed row: {why}"
        assert rows[i]["max_force_error"] == ""
    for i in range(len(MALFORMED), n):       # the study went on: the good points ran
        assert doc["rows"][i]["status"] != "error", doc["rows"][i]
        assert isinstance(doc["rows"][i]["metrics"]["t_end"], float)
    for r in doc["rows"]:                    # no non-number recorded as finished
        assert all(v is None or type(v) in (int, float) for v in r["metrics"].values())


def test_an_earlier_row_with_a_non_number_is_run_again_not_reused(tmp_path, threads):
    fmus = build_standins()
    base = scenario_file(tmp_path, fmus, stop=0.1)
    f = tmp_path / "again.toml"
    f.write_text(f'name = "again"\nscenario = "{base}"\nmetrics = ["max_force_error"]\n'
                 f'[parameters]\n"controller.force_max" = [0.1, 0.2]\n[output]\nfigure = false\n')
    out = tmp_path / "out"
    first = driver.run_study(S.load(f), out, client=threads, progress=False, plot=False)
    assert first.ran == 2
    text = (out / "again.csv").read_text().splitlines()
    head = text[0].split(",")
    cells = text[1].split(",")
    cells[head.index("max_force_error")] = "lots"
    (out / "again.csv").write_text("\n".join([text[0], ",".join(cells), *text[2:]]) + "\n")
    again = driver.run_study(S.load(f), out, client=threads, progress=False, plot=False)
    assert again.reused == 1 and again.ran == 1
    doc = json.loads((out / "again.json").read_text())
    assert all(type(r["metrics"]["max_force_error"]) is float for r in doc["rows"])
