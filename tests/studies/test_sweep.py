"""`cosim sweep` (issue 14): study files, points, and studies run on Dask workers.

The study-file tests need no FMU. The others run short (0.3 s) points of rigid-30s on a
LocalCluster of 2 worker processes, and on a `dask scheduler` and `dask worker` started
here in folders of their own (no build folder, no shared path with the FMUs).
"""
from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from cosim import cli
from cosim.studies import study as S
from cosim.studies.study import StudyError

BASE = '''name = "{name}"
scenario = "rigid-30s"
stop = 0.3
metrics = ["max_force_error", "max_position_error", "max_force_actual", "t_end"]
'''


def _write(tmp_path, name, body, head=BASE):
    f = tmp_path / f"{name}.toml"
    f.write_text(head.format(name=name) + body)
    return f


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


# ---------------------------------------------------------------------------- study files
def test_grids_lists_and_cases_make_every_combination_in_file_order(tmp_path):
    st = S.load(_write(tmp_path, "g", '''
[parameters]
"controller.force_max" = [0.1, 0.2]
"environment.k_contact" = { start = 1e3, stop = 1e5, num = 3, scale = "log" }
speed = [{ "controller.duration" = 30.0, stop = 30.0 }, { "controller.duration" = 15.0, stop = 15.0 }]
'''))
    pts = st.points()
    assert len(pts) == 2 * 3 * 2
    assert pts[0].assignments() == {"controller.force_max": 0.1, "environment.k_contact": 1e3,
                                     "controller.duration": 30.0, "stop": 30.0}
    assert pts[1].assignments()["stop"] == 15.0                  # the last axis varies fastest
    assert [p.assignments()["environment.k_contact"] for p in pts[:6:2]] == \
        pytest.approx([1e3, 1e4, 1e5])
    assert st.parameter_columns() == ["controller.force_max", "environment.k_contact",
                                      "controller.duration", "stop"]


@pytest.mark.parametrize("method", ["random", "lhs"])
def test_seeded_samples_reproduce_and_the_seed_changes_them(tmp_path, method):
    body = '''
[parameters]
"controller.scheme" = ["modified", "original"]
"environment.k_contact" = {{ min = 1e3, max = 1e6, scale = "log" }}
"controller.force_max" = {{ min = 0.1, max = 0.4 }}
[sampling]
method = "{m}"
samples = 10
seed = {seed}
'''
    a = S.load(_write(tmp_path, "a", body.format(m=method, seed=7))).points()
    b = S.load(_write(tmp_path, "b", body.format(m=method, seed=7))).points()
    c = S.load(_write(tmp_path, "c", body.format(m=method, seed=8))).points()
    assert len(a) == 20 and [p.values for p in a] == [p.values for p in b]
    assert [p.values for p in a] != [p.values for p in c]
    k = np.array([p.assignments()["environment.k_contact"] for p in a[:10]])
    f = np.array([p.assignments()["controller.force_max"] for p in a[:10]])
    assert np.all((k >= 1e3) & (k < 1e6)) and np.all((f >= 0.1) & (f < 0.4))
    # each sample crossed with every value of the discrete axis
    assert [p.assignments()["environment.k_contact"] for p in a[10:]] == list(k)
    if method == "lhs":   # one sample in each tenth of each (log) range
        assert sorted(np.floor(np.log10(k / 1e3) / 3 * 10).astype(int)) == list(range(10))
        assert sorted(np.floor((f - 0.1) / 0.3 * 10).astype(int)) == list(range(10))


@pytest.mark.parametrize("body, message", [
    ('mode = "runn"\n[parameters]\n"plant.n_s" = [4]\n', "mode: 'runn' is not one of run, check, compare"),
    ('metrics2 = 1\n[parameters]\n"plant.n_s" = [4]\n', "metrics2: unknown key; did you mean 'metrics'?"),
    ('[parameters]\nenvironmnt = ["rigid"]\n', "parameters.environmnt: did you mean 'environment'?"),
    ('[parameters]\nenvironment = ["soft"]\n', "parameters.environment[0]: 'soft': expected one of rigid"),
    ('[parameters]\n"plant.k" = { min = 1, max = 2 }\n', "parameters.plant.k: a range (min, max) needs sampling.method"),
    ('[parameters]\n"plant.k" = { min = 3, max = 2 }\n[sampling]\nmethod = "lhs"\nsamples = 2\n',
     "parameters.plant.k: a range needs min < max"),
    ('[parameters]\n"plant.k" = { min = 1, max = 2 }\n[sampling]\nmethod = "lhs"\n',
     "sampling.samples: expected an integer >= 1, got None"),
    ('[parameters]\n"plant.k" = [1, 2]\n[output]\nx = "plant.kk"\n', "output.x: 'plant.kk' is not a varied parameter"),
    ('[parameters]\n"plant.k" = [1]\n[compare]\nrtol = 1e-6\n', 'compare: only for mode = "compare"'),
    ('[parameters]\n', "parameters: missing: at least one parameter to vary"),
])
def test_a_bad_study_is_one_line_naming_the_file_and_the_key(tmp_path, body, message):
    f = _write(tmp_path, "bad", body, head='name = "bad"\nscenario = "rigid-30s"\n')
    with pytest.raises(StudyError) as exc:
        S.load(f)
    text = str(exc.value)
    assert text.startswith(f"{f}: ") and message in text and "\n" not in text


def test_shipped_studies_load_and_cosim_list_names_them(capsys):
    names = S.shipped()
    assert set(names) >= {"force-elasticity", "scheme-stiffness-speed", "coupling-stiffness"}
    sizes = {n: len(S.load(p).points()) for n, p in names.items()}
    assert sizes["force-elasticity"] == 20 and sizes["scheme-stiffness-speed"] == 24
    assert S.load(names["coupling-stiffness"]).mode == "compare"
    assert cli.main(["list"]) == 0
    text = capsys.readouterr().out
    assert "studies (cosim sweep NAME):" in text and "coupling-stiffness" in text


def test_bad_metric_and_scenario_and_cli_exit_status_2(tmp_path, capsys):
    f = _write(tmp_path, "m", '[parameters]\n"plant.n_s" = [4]\n',
               head='scenario = "rigid-30"\nmetrics = ["max_force_eror"]\n')
    with pytest.raises(StudyError, match=r"scenario: 'rigid-30': unknown scenario; did you mean 'rigid-30s'"):
        S.load(f)
    f.write_text('scenario = "rigid-30s"\nmetrics = ["max_force_eror"]\n[parameters]\n"plant.n_s" = [4]\n')
    assert cli.main(["sweep", str(f), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"cosim sweep: error: {f}: metrics[0]: 'max_force_eror' is not a "
                          "metric of mode 'run'; did you mean 'max_force_error'?")
    assert cli.main(["sweep", "no-such-study", "--out", str(tmp_path)]) == 2
    assert "unknown study" in capsys.readouterr().err


# ---------------------------------------------------------------------------- on Dask
@pytest.fixture(scope="module")
def client():
    from cosim.studies.driver import local_client
    c = local_client(2)
    yield c
    cluster = c.cluster
    c.close()
    cluster.close()


STUDY = '''
[parameters]
case = [{ "controller.force_max" = 0.3 },
        { "controller.force_max" = 0.1, "environment.k_contact" = 1e4 },
        { "plant.contact_coupling" = "force_hold" },
        { "controller.sample_period" = -0.002 },
        { "controller.force_max" = 0.2, stop = 0.2 }]
'''


@pytest.mark.fmu
def test_local_study_rows_statuses_failures_kept_apart_and_resume(built_fmus, tmp_path, capsys):
    fmus = built_fmus.path("FlexibleManipulator").parent
    for m in ("HybridController", "RigidEnvironment"):
        built_fmus.path(m)
    f = _write(tmp_path, "tiny", STUDY)
    out = tmp_path / "out"
    # the local default: a LocalCluster of worker processes, made and closed by the command
    code = cli.main(["sweep", str(f), "--out", str(out), "--workers", "2", "--fmus", str(fmus),
                     "--quiet", "--points"])
    text = capsys.readouterr().out
    assert code == 1                                   # not every point completed
    assert "tiny: 5 points (3 completed, 1 failed, 1 error)" in text
    rows = _rows(out / "tiny.csv")
    assert [r["point"] for r in rows] == ["0", "1", "2", "3", "4"]
    assert list(rows[0])[:7] == ["point", "key", "controller.force_max", "environment.k_contact",
                                 "plant.contact_coupling", "controller.sample_period", "stop"]
    assert list(rows[0])[-8:] == ["status", "error", "max_force_error", "max_position_error",
                                  "max_force_actual", "t_end", "point_wall_s", "worker"]
    status = [r["status"] for r in rows]
    assert status == ["completed", "completed", "failed", "error", "completed"]
    for r, stop in ((rows[0], 0.3), (rows[1], 0.3), (rows[4], 0.2)):
        assert r["error"] == "" and float(r["t_end"]) == pytest.approx(stop)
        assert 0.0 <= float(r["max_force_error"]) < 0.05 and float(r["point_wall_s"]) > 0
    # the naive coupling diverges: its row has the master's message and the time it stopped
    assert "diverged" in rows[2]["error"] and float(rows[2]["t_end"]) < 0.3
    assert float(rows[2]["max_force_actual"]) > 1.0
    # a parameter the FMU rejects at initialisation: that point's error, one line
    assert rows[3]["error"].startswith("controller: fmi2ExitInitializationMode")
    assert "Ts = -0.002" in rows[3]["error"] and rows[3]["max_force_error"] == ""
    assert len({r["worker"] for r in rows}) == 2       # both workers took points
    doc = json.loads((out / "tiny.json").read_text())
    assert doc["counts"] == {"completed": 3, "failed": 1, "outside-bounds": 0, "error": 1}
    assert doc["rows"][1]["parameters"] == {"controller.force_max": 0.1,
                                            "environment.k_contact": 1e4}
    assert (out / "tiny.png").stat().st_size > 5000
    # each point's own CSV and JSON, written by the client from what the worker returned
    one = json.loads((out / "tiny" / "points" / "tiny-0001.json").read_text())
    assert one["fmus"]["environment"]["parameters"]["k_contact"] == 1e4
    assert one["fmus"]["environment"]["fmu"] == "RigidEnvironment"   # not the worker's path
    assert (out / "tiny" / "points" / "tiny-0002.csv").is_file()

    # a rerun keeps every finished row (the error is tried again), and starts no cluster
    # for what it keeps; a changed input runs again
    f.write_text(f.read_text().replace('"controller.force_max" = 0.2', '"controller.force_max" = 0.25'))
    code = cli.main(["sweep", str(f), "--out", str(out), "--workers", "2", "--fmus", str(fmus),
                     "--quiet"])
    text = capsys.readouterr().out
    assert "3 kept from an earlier run" in text
    again = _rows(out / "tiny.csv")
    assert [r["key"] for r in again[:3]] == [r["key"] for r in rows[:3]]
    assert again[:3] == rows[:3] and again[4]["key"] != rows[4]["key"]
    assert again[4]["controller.force_max"] == "0.25" and again[4]["status"] == "completed"


@pytest.mark.fmu
def test_interrupted_study_keeps_finished_rows_and_resumes(built_fmus, client, tmp_path):
    from cosim.studies.driver import run_study
    from cosim.studies.point import cached_fmus
    fmus = built_fmus.path("FlexibleManipulator").parent
    f = _write(tmp_path, "ctrlc", '''
[parameters]
"controller.force_max" = [0.1, 0.2, 0.3, 0.4, 0.15, 0.25]
''')
    st = S.load(f)
    out = tmp_path / "out"
    seen = []

    def interrupt(row):
        seen.append(row["index"])
        if len(seen) == 2:
            raise KeyboardInterrupt

    res = run_study(st, out, client=client, fmu_dir=fmus, progress=False, on_row=interrupt)
    assert res.interrupted
    rows = _rows(out / "ctrlc.csv")
    assert sorted(int(r["point"]) for r in rows) == sorted(seen)
    assert all(r["status"] == "completed" for r in rows)
    time.sleep(0.5)   # let the cancelled points drain
    res = run_study(st, out, client=client, fmu_dir=fmus, progress=False)
    assert not res.interrupted and res.reused == 2 and res.ran == 4
    rows = _rows(out / "ctrlc.csv")
    assert [r["point"] for r in rows] == [str(i) for i in range(6)]
    assert all(r["status"] == "completed" for r in rows)
    # each worker process unpacked each FMU once, whatever number of points it ran
    per_worker = client.run(cached_fmus)
    assert len(per_worker) == 2 and all(len(v) == 3 for v in per_worker.values())
    assert all("cosim-sweep-fmus" in p for v in per_worker.values() for p in v.values())


@pytest.mark.fmu
def test_seeded_sampled_study_reproduces_on_the_workers(built_fmus, client, tmp_path):
    from cosim.studies.driver import run_study
    fmus = built_fmus.path("FlexibleManipulator").parent
    head = BASE.replace('"t_end"]', '"t_end", "max:environment.force_normal", '
                        '"min:controller.cond23"]')
    f = _write(tmp_path, "lhs", '''
[parameters]
"controller.force_max" = { min = 0.1, max = 0.4 }
"environment.k_contact" = { min = 1e4, max = 1e6, scale = "log" }
[sampling]
method = "lhs"
samples = 3
seed = 11
''', head=head)
    a = run_study(S.load(f), tmp_path / "a", client=client, fmu_dir=fmus, progress=False)
    b = run_study(S.load(f), tmp_path / "b", client=client, fmu_dir=fmus, progress=False)
    assert a.ran == b.ran == 3 and a.count("completed") == 3
    ra, rb = _rows(tmp_path / "a" / "lhs.csv"), _rows(tmp_path / "b" / "lhs.csv")
    keep = ["key", "controller.force_max", "environment.k_contact", "status",
            "max_force_error", "max_position_error", "max_force_actual", "t_end"]
    assert [{k: r[k] for k in keep} for r in ra] == [{k: r[k] for k in keep} for r in rb]
    # ... from two runs, not one result served twice
    assert [r["point_wall_s"] for r in ra] != [r["point_wall_s"] for r in rb]
    assert (tmp_path / "a" / "lhs.png").is_file()
    # statistics of signals: the peak normal force is max_force_actual by another road;
    # the Eq. 23 margin, not in the scenario's [record], was recorded for the study
    for r in ra:
        assert float(r["max:environment.force_normal"]) == pytest.approx(
            float(r["max_force_actual"]), rel=1e-12)
        assert -10.0 < float(r["min:controller.cond23"]) <= 1.0


# ---------------------------------------------------------------------------- external cluster
def _dask(*args, cwd, log):
    return subprocess.Popen([sys.executable, "-m", "dask", *args], cwd=cwd,
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def _stop(proc):
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)


@pytest.mark.fmu
def test_study_on_an_external_scheduler_and_workers_in_other_folders(built_fmus, tmp_path):
    fmus = built_fmus.path("FlexibleManipulator").parent
    sched_dir, work_dir, run_dir = (tmp_path / d for d in ("scheduler", "worker", "run"))
    for d in (sched_dir, work_dir, run_dir):
        d.mkdir()
    sched_file = sched_dir / "scheduler.json"
    log = open(tmp_path / "dask.log", "w")
    procs = []
    try:
        # port 0: the scheduler takes a free port and writes its address to the file
        procs.append(_dask("scheduler", "--host", "127.0.0.1", "--port", "0",
                           "--no-dashboard", "--scheduler-file", str(sched_file),
                           cwd=sched_dir, log=log))
        for _ in range(300):
            if sched_file.is_file() and sched_file.stat().st_size:
                break
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        procs.append(_dask("worker", address, "--nworkers", "2", "--nthreads", "1",
                           "--no-dashboard", "--local-directory", str(work_dir),
                           cwd=work_dir, log=log))
        from dask.distributed import Client
        with Client(address, timeout="30s") as c:
            c.wait_for_workers(2, timeout=60)
            worker_cwd = c.run(os.getcwd)
        assert set(worker_cwd.values()) == {str(work_dir)}
        assert not (work_dir / "build").exists()
        f = _write(run_dir, "ext", '''
[parameters]
"controller.force_max" = [0.1, 0.2, 0.3, 0.4]
''')
        r = subprocess.run([sys.executable, "-m", "cosim.cli", "sweep", str(f), "--out",
                            str(run_dir / "out"), "--scheduler", address, "--fmus", str(fmus),
                            "--quiet"], cwd=run_dir, capture_output=True, text=True, timeout=180)
        assert r.returncode == 0, r.stdout + r.stderr
        assert "ext: 4 points (4 completed)" in r.stdout and "4 run in" in r.stdout
        assert "on 2 workers" in r.stdout
        rows = _rows(run_dir / "out" / "ext.csv")
        assert [r["status"] for r in rows] == ["completed"] * 4
        assert len({r["worker"] for r in rows}) == 2
        assert all(float(r["t_end"]) == pytest.approx(0.3) for r in rows)
    finally:
        for p in reversed(procs):
            _stop(p)
        log.close()


@pytest.mark.fmu
def test_compare_mode_points_run_the_monolithic_reference_on_the_workers(built_fmus, client,
                                                                        tmp_path):
    from cosim.studies.driver import run_study
    fmus = built_fmus.path("FlexibleManipulator").parent
    head = '''name = "cmp"
scenario = "rigid-30s"
mode = "compare"
stop = 0.2
metrics = ["max_force_difference", "max_position_difference", "force_bound",
           "reference_wall_time_s", "reference_rhs_per_step"]
'''
    f = _write(tmp_path, "cmp", '[parameters]\n"environment.k_contact" = [1e3, 1e5]\n', head=head)
    res = run_study(S.load(f), tmp_path / "out", client=client, fmu_dir=fmus, progress=False,
                    plot=False, write_points=True)
    # over 0.2 s the desired force is the 10 mN preload, so the force bound is 0.1 mN and
    # the first touch exceeds it (cosim compare says the same): a row apart, with the reason
    for r in res.rows:
        m = r["metrics"]
        assert r["status"] == "outside-bounds" and r["error"].startswith("max_force_difference")
        assert m["force_bound"] == pytest.approx(1e-4)
        assert m["force_bound"] <= m["max_force_difference"] < 0.02
        assert 0.0 <= m["max_position_difference"] < 5e-5
        assert m["reference_wall_time_s"] > 0 and m["reference_rhs_per_step"] > 1
    doc = json.loads((tmp_path / "out" / "cmp" / "points" / "cmp-0001.compare.json").read_text())
    assert doc["sensors"] == "exact" and doc["passed"] is False
    assert doc["parameters"]["environment"]["k_contact"] == 1e5
    assert doc["max_force_difference"] == res.rows[1]["metrics"]["max_force_difference"]


@pytest.mark.fmu
def test_a_parameter_the_fmus_lack_is_a_usage_error_before_anything_runs(built_fmus, tmp_path,
                                                                        capsys):
    fmus = built_fmus.path("FlexibleManipulator").parent
    f = _write(tmp_path, "typo", '[parameters]\n"controller.force_maxx" = [0.1, 0.2]\n')
    assert cli.main(["sweep", str(f), "--out", str(tmp_path / "out"), "--fmus", str(fmus),
                     "-q"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"cosim sweep: error: {f}: parameters: the first point "
                          "(controller.force_maxx = 0.1) cannot be set up: ")
    assert "did you mean 'force_max'?" in err and "\n" not in err
    assert not (tmp_path / "out" / "typo.csv").exists()
