"""What a run's words and figures say: the FMUs swapped in, the paper's column only for its
experiment as written, the error panels scaled to the error window, a run that ended
before its window, and runs compared side by side. Records made with cosim.score (no FMU
runs), so these tests are fast and machine-independent."""
import json

import matplotlib
import numpy as np
import pytest

import cosim
from cosim import cli

matplotlib.use("Agg")


def _record(stop=2.0, spike=True, offset=0.0):
    """A rigid-30s-like record to `stop` s: the desired and actual force and position, the
    actual position a zero output at t = 0 (280 mm from the desired) when `spike`."""
    t = np.arange(0.0, stop + 1e-9, 0.002)
    x_des = 0.28 + 1e-3 * np.sin(t)
    x = x_des + 1e-4 * np.sin(7 * t) + offset
    if spike:
        x[0] = 0.0
    f_des = np.full_like(t, 0.2)
    f = f_des + 0.01 * np.cos(5 * t)
    return t, {"controller.x_des": x_des, "plant.tip_x": x, "controller.force_des": f_des,
               "environment.force_normal": f, "plant.beam_deflection": 0.1 + 0 * t}


def _rigid(stop=2.0):
    return cosim.vary("rigid-30s", stop=stop)


def test_the_error_panels_scale_to_the_error_window():
    import matplotlib.pyplot as plt

    from cosim.results.plots import figure
    sc = _rigid()
    t, rec = _record()
    r = cosim.score(sc, t, rec)
    fig = figure(r.result, r.metrics)
    errors = fig.axes[2]            # the third panel; its twin (force error) is the fifth
    lo, hi = errors.get_ylim()
    assert -0.2 < lo and hi < 0.2, (lo, hi)     # mm: the 280 mm spike at t = 0 is outside
    flo, fhi = fig.axes[4].get_ylim()
    assert -0.02 < flo and fhi < 0.02
    plt.close(fig)


def test_a_run_that_ended_before_its_window_says_so():
    sc = cosim.load("rigid-30s")                # window 1 .. 30 s
    t, rec = _record(stop=0.502)
    r = cosim.score(sc, t, rec, error="the FMU failed at t = 0.502 s")
    assert r.metrics["window"] is None and r.metrics["window_planned"] == [1.0, 30.0]
    text = r.table()
    assert "errors over t = 1 .. 0.502 s" not in text
    assert "no error window reached: the run ended before t = 1 s (window t = 1 .. 30 s)" \
        in text


def test_a_swapped_run_is_named_and_leaves_the_papers_figures_out():
    sc = cosim.vary("rigid-30s", environment="nonuniform", stop=2.0)
    t, rec = _record()
    r = cosim.score(sc, t, rec)
    assert r.headline().startswith("rigid-30s [environment NonuniformEnvironment]: ")
    text = r.table()
    assert "paper" not in text.splitlines()[0] and "0.02 N" not in text
    assert "not the paper's experiment as written (swapped or changed: --environment " \
        "nonuniform)" in text
    # as written, the paper's column and its source are there
    plain = cosim.score(_rigid(), t, rec)
    assert "paper" in plain.table().splitlines()[0] and "Section 4" in plain.table()
    assert not plain.headline().startswith("rigid-30s [")


def test_the_figure_title_names_what_ran():
    import matplotlib.pyplot as plt

    from cosim.results.plots import figure
    sc = cosim.vary("rigid-30s", environment="deformable", stop=2.0)
    t, rec = _record()
    r = cosim.score(sc, t, rec)
    fig = figure(r.result, r.metrics)
    title = fig._suptitle.get_text()
    plt.close(fig)
    assert title.startswith("rigid-30s, run with environment DeformableEnvironment")
    assert "(the scenario as written: rigid surface" in title


def _write(run, folder):
    from cosim.results.files import write_csv, write_json
    folder.mkdir(parents=True, exist_ok=True)
    write_csv(run.result, folder / f"{run.scenario.name}.csv")
    write_json(run.result, run.metrics, folder / f"{run.scenario.name}.json", run.failed)
    return folder / f"{run.scenario.name}.json"


def test_compare_runs_overlays_runs_and_puts_their_metrics_side_by_side(tmp_path, capsys):
    t, rec = _record(spike=False)
    a = cosim.score(_rigid(), t, rec)
    t2, rec2 = _record(spike=False, offset=2e-4)
    b = cosim.score(cosim.vary("rigid-30s", environment="deformable", stop=2.0), t2, rec2)
    ja, jb = _write(a, tmp_path / "shipped"), _write(b, tmp_path / "mine")
    assert json.loads(ja.read_text())["signals"]["force_desired"] == "controller.force_des"
    png = tmp_path / "cmp" / "both.png"
    assert cli.main(["compare-runs", str(ja), str(jb), "--out", str(png)]) == 0
    out = capsys.readouterr().out
    head, *rows = out.splitlines()
    assert "rigid-30s" in head and "rigid-30s [environment DeformableEnvironment]" in head
    row = next(r for r in rows if r.strip().startswith("max position error"))
    assert row.split()[3:5] == [f"{a.metrics['max_position_error'] * 1e3:.3g}", "mm"]
    assert row.split()[5] == f"{b.metrics['max_position_error'] * 1e3:.3g}"
    assert png.stat().st_size > 10_000 and f"figure: {png}" in out
    # the API, with a Run and a file, and labels of one's own
    cmp = cosim.compare_runs([a, jb], labels=["shipped", "mine"])
    assert cmp.labels == ["shipped", "mine"] and "shipped" in cmp.table().splitlines()[0]
    # the same scenario twice: the folders tell the runs apart
    assert cosim.compare_runs([ja, _write(a, tmp_path / "again")]).labels == \
        ["rigid-30s (shipped)", "rigid-30s (again)"]


@pytest.mark.parametrize("args, message", [
    (["one.json"], "give two or more runs, got 1"),
    (["nowhere.json", "nowhere.json"], "nowhere.json: no such results file"),
])
def test_compare_runs_bad_input_is_one_line(tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["compare-runs", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_version_comes_from_the_package_metadata(capsys):
    from importlib.metadata import version
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out == f"cosim (flexpm-cosim) {version('flexpm-cosim')}\n"
