"""`cosim sweep` (docs/studies.md): study files, points, and studies run on Dask workers.

The study-file tests need no FMU. The others run short (0.3 s) points of rigid-30s on a
LocalCluster of 2 worker processes, and on a `dask scheduler` and `dask worker` started
here in folders of their own (no build folder, no shared path with the FMUs).
"""
from __future__ import annotations

import csv
import itertools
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
from fixtures.processes import HANG  # a hang guard, never a speed limit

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
    # (the declaration's message: fmus/controller/parameters.py)
    from fmus.common.parameters import declaration, message
    period = next(p for p in declaration("HybridController")[0] if p.name == "sample_period")
    assert message(period, -0.002) == ("parameter sample_period = -0.002 s: it must be a "
                                       "finite number > 0")
    assert rows[3]["error"].endswith(message(period, -0.002)) and rows[3]["max_force_error"] == ""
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
def test_the_driver_waits_on_its_own_client_when_another_is_the_default(
        built_fmus, client, tmp_path, monkeypatch):
    """dask's wait runs on the default client's loop: with a second client made after the
    study's (a notebook's, a benchmark's), every wait must be the study's own, or a finished
    point is only seen at the wait's timeout."""
    import dask.distributed
    from dask.distributed import Client, default_client
    from cosim.studies.driver import run_study
    fmus = built_fmus.path("FlexibleManipulator").parent
    st = S.load(_write(tmp_path, "two", '[parameters]\n"controller.force_max" = [0.1, 0.2]\n'
                       'stop = 0.1\n'))
    real_wait, seen = dask.distributed.wait, []

    def spy(*a, **k):
        seen.append(default_client() is client)
        return real_wait(*a, **k)
    monkeypatch.setattr(dask.distributed, "wait", spy)
    with Client(client.cluster, set_as_default=True) as other:
        assert default_client() is other
        res = run_study(st, tmp_path / "out", client=client, fmu_dir=fmus, progress=False,
                        plot=False)
    assert res.count("completed") == 2
    assert seen and all(seen), seen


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


class External:
    """A `dask scheduler` and `dask worker --nworkers N` (nannies: a killed worker is
    restarted) on the loopback, each in a folder of its own under `root`."""

    def __init__(self, root: Path, workers: int):
        self.dirs = {d: root / d for d in ("scheduler", "worker", "run")}
        for d in self.dirs.values():
            d.mkdir()
        sched_file = self.dirs["scheduler"] / "scheduler.json"
        self.log = open(root / "dask.log", "w")
        self.procs = []
        # port 0: the scheduler takes a free port and writes its address to the file
        self.procs.append(_dask("scheduler", "--host", "127.0.0.1", "--port", "0",
                                "--no-dashboard", "--scheduler-file", str(sched_file),
                                cwd=self.dirs["scheduler"], log=self.log))
        for _ in range(300):
            if sched_file.is_file() and sched_file.stat().st_size:
                break
            time.sleep(0.1)
        self.address = json.loads(sched_file.read_text())["address"]
        self.procs.append(_dask("worker", self.address, "--nworkers", str(workers),
                                "--nthreads", "1", "--no-dashboard", "--local-directory",
                                str(self.dirs["worker"]), cwd=self.dirs["worker"],
                                log=self.log))
        self.workers = workers

    def run(self, fn):
        """fn() on every worker: worker address -> result (waits for the workers)."""
        from dask.distributed import Client
        with Client(self.address, timeout="30s") as c:
            c.wait_for_workers(self.workers, timeout=HANG)
            return c.run(fn)

    def close(self):
        for p in reversed(self.procs):
            _stop(p)
        self.log.close()


@pytest.fixture
def external(tmp_path, request):
    made = []

    def start(workers):
        made.append(External(tmp_path, workers))
        return made[-1]
    yield start
    for e in made:
        e.close()


@pytest.mark.fmu
def test_study_on_an_external_scheduler_and_workers_in_other_folders(built_fmus, external):
    fmus = built_fmus.path("FlexibleManipulator").parent
    ext = external(2)
    work_dir, run_dir = ext.dirs["worker"], ext.dirs["run"]
    assert ext.address.startswith("tcp://127.0.0.1:")
    worker_cwd = ext.run(os.getcwd)
    assert set(worker_cwd.values()) == {str(work_dir)}
    assert not (work_dir / "build").exists()
    f = _write(run_dir, "ext", '''
[parameters]
"controller.force_max" = [0.1, 0.2, 0.3, 0.4]
''')
    r = subprocess.run([sys.executable, "-m", "cosim.cli", "sweep", str(f), "--out",
                        str(run_dir / "out"), "--scheduler", ext.address, "--fmus", str(fmus),
                        "--quiet"], cwd=run_dir, capture_output=True, text=True, timeout=HANG)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "ext: 4 points (4 completed)" in r.stdout and "4 run in" in r.stdout
    assert "on 2 workers" in r.stdout
    rows = _rows(run_dir / "out" / "ext.csv")
    assert [r["status"] for r in rows] == ["completed"] * 4
    assert len({r["worker"] for r in rows}) == 2
    assert all(float(r["t_end"]) == pytest.approx(0.3) for r in rows)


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


# ---------------------------------------------------------------------------- faults
def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("body, count", [
    ('"a.b" = { start = 1, stop = 2, num = 1000 }\n"a.c" = { start = 1, stop = 2, num = 1000 }\n',
     "1,000,000 points (a.b: 1000 x a.c: 1000)"),
    ("".join(f'"a.{k}" = {{ start = 1, stop = 2, num = 100000 }}\n' for k in "bcd"),
     "1,000,000,000,000,000 points (a.b: 100000 x a.c: 100000 x a.d: 100000)"),
    ('"a.b" = { min = 1, max = 2 }\n"a.c" = [1, 2]\n[sampling]\nmethod = "random"\n'
     'samples = 1000000000\n', "2,000,000,000 points (a.c: 2 x sampling.samples: 1000000000)"),
])
def test_a_study_over_the_size_limit_is_refused_with_its_count_before_anything(
        tmp_path, capsys, body, count):
    import tracemalloc
    f = _write(tmp_path, "huge", "[parameters]\n" + body)
    out = tmp_path / "out"
    cli.main(["sweep", str(f), "--out", str(out), "-q"])      # the modules imported
    capsys.readouterr()
    tracemalloc.start()
    t0 = time.monotonic()
    code = cli.main(["sweep", str(f), "--out", str(out), "-q"])
    seconds = time.monotonic() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert code == 2 and seconds < 1 and peak < 2e6
    err = _one_line_error(capsys)
    assert f"{f}: parameters: {count} is over the limit of 100,000 points" in err
    assert "--max-points" in err and not out.exists()


def test_max_points_sets_the_limit(tmp_path, capsys):
    st = S.load(_write(tmp_path, "six", '[parameters]\n"a.b" = [1, 2]\n"a.c" = [1, 2, 3]\n'))
    assert st.size() == 6 == st.check_size(6) == st.check_size(None)
    f = st.source
    assert cli.main(["sweep", str(f), "--out", str(tmp_path / "o"), "--max-points", "5"]) == 2
    assert "6 points (a.b: 2 x a.c: 3) is over the limit of 5 points" in _one_line_error(capsys)
    assert cli.main(["sweep", str(f), "--max-points", "0"]) == 2
    assert "--max-points 0: expected at least 1" in _one_line_error(capsys)


def test_points_are_made_one_at_a_time_so_memory_does_not_grow_with_the_grid(tmp_path):
    import gc
    import tracemalloc

    def made(num, hold=False):
        st = S.load(_write(tmp_path, f"g{num}", f'''[parameters]
"a.b" = {{ start = 1, stop = 2, num = {num} }}
"a.c" = {{ start = 1e3, stop = 1e5, num = {num}, scale = "log" }}
'''))
        gc.collect()
        tracemalloc.start()
        pts = list(st.points()) if hold else None
        n = len(pts) if hold else sum(1 for _ in st.points())
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        return n, peak, st.points()

    n_small, held, _ = made(10, hold=True)   # 100 points held: their cost each
    n_big, big, pts = made(317)
    assert (n_small, n_big) == (100, 100_489)
    # 100,489 points made one after the other take under 5 % of holding them (about
    # 18 MB): the axes' values, not their combinations
    assert big < 0.05 * held / n_small * n_big
    # made in order, the same by index as by iteration
    assert pts[100_488].values == (("a.b", 2.0), ("a.c", 1e5)) == list(pts)[-1].values


@pytest.mark.fmu
def test_preparing_points_streams_so_memory_does_not_grow_with_the_study(built_fmus, tmp_path):
    import gc
    import tracemalloc
    from cosim.studies.driver import Preparer
    fmus = built_fmus.path("FlexibleManipulator").parent
    for m in ("HybridController", "RigidEnvironment"):
        built_fmus.path(m)
    st = S.load(_write(tmp_path, "many", '''[parameters]
"controller.force_max" = { start = 0.1, stop = 0.3, num = 3000 }
'''))

    def peak(n, hold=False):
        tasks = Preparer(st, fmu_dir=fmus).tasks()
        next(tasks)                           # the FMU files read, the first point checked
        gc.collect()
        tracemalloc.start()
        held = []
        for _, task, _ in itertools.islice(tasks, n):
            assert task is not None
            if hold:
                held.append(task)
        top = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        return top

    held, streamed = peak(300, hold=True), peak(2999)
    # 2,999 points prepared one after the other take a small part of holding them (the
    # garbage between two of Python's collections, whatever the number of points)
    assert streamed < 0.1 * held / 300 * 2999


def test_grid_values_are_the_shortest_decimals_and_paste_into_set_as_they_ran(tmp_path):
    from cosim.formats.scenario import parse_assignment
    from cosim.studies.output import _cell
    st = S.load(_write(tmp_path, "log", '''[parameters]
"environment.youngs_modulus" = { start = 500.0, stop = 5e4, num = 5, scale = "log" }
"controller.force_max" = { start = 0.0, stop = 0.3, num = 4 }
'''))
    youngs, force = (list(a.values) for a in st.axes)
    import numpy as np
    assert repr(float(np.geomspace(500.0, 5e4, 5)[2])) == "4999.999999999999"   # numpy's
    assert [_cell(v) for v in youngs] == ["500.0", "1581.13883008", "5000.0",
                                          "15811.3883008", "50000.0"]
    assert [_cell(v) for v in force] == ["0.0", "0.1", "0.2", "0.3"]
    assert youngs == pytest.approx(np.geomspace(500.0, 5e4, 5), rel=1e-11)
    for p in st.points():
        for name, v in p.values:
            # the CSV's cell, pasted into --set NAME=CELL, is the very float that ran
            pasted = parse_assignment(f"{name}={_cell(v)}")[1]
            assert pasted == v and type(pasted) is float


# ---------------------------------------------------------------------------- scheduler peers
class _Peers:
    """Loopback peers that are not Dask schedulers: an HTTP server, a listener that
    accepts and says nothing, one that answers HTTP 400 at once, and a closed port."""

    def __init__(self):
        import http.server
        import socket
        import threading
        class Quiet(http.server.BaseHTTPRequestHandler):
            def log_message(self, *args):
                pass
        self.http = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
        threading.Thread(target=self.http.serve_forever, daemon=True).start()
        self.socks, self.held = [], []
        self.silent = self._listen(lambda c: self.held.append(c))
        self.proxy = self._listen(lambda c: (c.sendall(
            b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n"), self.held.append(c)))
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        self.closed = s.getsockname()[1]      # bound, never listening: refused
        self.socks.append(s)

    def _listen(self, on_accept):
        import socket
        import threading
        s = socket.socket()
        s.bind(("127.0.0.1", 0))
        s.listen()
        self.socks.append(s)

        def serve():
            while True:
                try:
                    on_accept(s.accept()[0])
                except OSError:
                    return
        threading.Thread(target=serve, daemon=True).start()
        return s.getsockname()[1]

    def close(self):
        self.http.shutdown()
        self.http.server_close()
        for s in self.held + self.socks:
            s.close()


@pytest.fixture
def peers():
    p = _Peers()
    yield p
    p.close()


def test_a_scheduler_address_that_is_no_dask_scheduler_is_one_line_within_the_timeout(
        tmp_path, capsys, peers):
    import distributed.comm  # noqa: F401 - imported before the clock starts
    import cosim.studies.driver  # noqa: F401
    f = _write(tmp_path, "peer", '[parameters]\n"controller.force_max" = [0.1]\n')
    out = tmp_path / "out"
    http = f"tcp://127.0.0.1:{peers.http.server_address[1]}"
    cases = [  # address, what the line says, the most seconds it may take
        ("notanaddress", "scheduler 'notanaddress': not an address; expected tcp://HOST:PORT", 1),
        ("tcp://127.0.0.1", "not an address", 1),
        ("tcp://no-such-host.invalid:8786", "unknown host 'no-such-host.invalid'", 5),
        (f"127.0.0.1:{peers.closed}", f"scheduler tcp://127.0.0.1:{peers.closed}: connection "
         "refused", 1),
        (http, f"scheduler {http}: no Dask answer within 2 s", 4),
        (f"tcp://127.0.0.1:{peers.silent}", "no Dask answer within 2 s", 4),
        (f"tcp://127.0.0.1:{peers.proxy}", "not a Dask scheduler: it does not speak Dask's "
         "protocol", 4),
    ]
    for address, message, most in cases:
        t0 = time.monotonic()
        code = cli.main(["sweep", str(f), "--out", str(out), "--scheduler", address,
                         "--timeout", "2", "-q"])
        seconds = time.monotonic() - t0
        err = _one_line_error(capsys)
        assert code == 2 and err.startswith("cosim sweep: error: ") and message in err, err
        assert seconds < most, (address, seconds)
    assert not out.exists()                   # checked before anything was touched


def test_fresh_with_an_unreachable_scheduler_keeps_the_earlier_rows(tmp_path, capsys, peers):
    f = _write(tmp_path, "kept", '[parameters]\n"controller.force_max" = [0.1]\n')
    out = tmp_path / "out"
    out.mkdir()
    (out / "kept.csv").write_text("point,key,status\n0,abc,completed\n")
    (out / "kept.json").write_text('{"counts": {"completed": 1}}\n')
    code = cli.main(["sweep", str(f), "--out", str(out), "--fresh", "-q", "--scheduler",
                     f"tcp://127.0.0.1:{peers.closed}"])
    assert code == 2 and "connection refused" in _one_line_error(capsys)
    assert (out / "kept.csv").read_text() == "point,key,status\n0,abc,completed\n"
    assert (out / "kept.json").read_text() == '{"counts": {"completed": 1}}\n'


@pytest.mark.fmu
def test_points_writes_the_point_files_of_a_resumed_study_too(built_fmus, client, tmp_path):
    from cosim.studies.driver import run_study
    fmus = built_fmus.path("FlexibleManipulator").parent
    st = S.load(_write(tmp_path, "pts", '[parameters]\n"controller.force_max" = [0.1, 0.2]\n'))
    out = tmp_path / "out"
    a = run_study(st, out, client=client, fmu_dir=fmus, progress=False, plot=False)
    assert a.ran == 2 and not (out / "pts" / "points").exists()
    # kept rows without their files run again to write them ...
    b = run_study(st, out, client=client, fmu_dir=fmus, progress=False, plot=False,
                  write_points=True)
    assert (b.ran, b.reused) == (2, 0)
    assert sorted(p.name for p in (out / "pts" / "points").iterdir()) == [
        "pts-0000.csv", "pts-0000.json", "pts-0001.csv", "pts-0001.json"]
    # ... and once they are there, the rows are kept
    c = run_study(st, out, client=client, fmu_dir=fmus, progress=False, plot=False,
                  write_points=True)
    assert (c.ran, c.reused) == (0, 2)
    doc = json.loads((out / "pts.json").read_text())
    assert doc["counts"]["completed"] == 2 and len(_rows(out / "pts.csv")) == 2


_TABLE_MEMORY = r"""
import json, random, sys, tracemalloc
from pathlib import Path
from types import SimpleNamespace
from cosim.studies import output, study as S
out, n = Path(sys.argv[1]), int(sys.argv[2])
# two axes: the JSON lists each axis's values (200 + 100), not the points
st = S.loads(sys.argv[3] + '[parameters]\n"controller.force_max" = '
             '{ start = 0.1, stop = 0.3, num = 200 }\n"environment.k_contact" = '
             '{ start = 1e3, stop = 1e5, num = 100 }\n[output]\nfigure = false\n', name="big")
points = st.points()
order = list(range(n))
random.Random(1).shuffle(order)
def row(i):
    return {"index": i, "key": f"k{i:05d}", "status": "completed" if i % 7 else "failed",
            "error": None if i % 7 else f"bad {i}", "worker": "w",
            "metrics": {"max_force_error": i * 1e-3, "max_position_error": 0.1 / (i + 1),
                        "max_force_actual": float("nan"), "t_end": 0.3},
            "wall_time_s": 0.01}
table = output.Table(st, out)
table.start(points)
tracemalloc.start()
base = tracemalloc.get_traced_memory()[0]
for k, i in enumerate(order):
    table.append(row(i), points[i])
    if k == n // 10:
        tenth = tracemalloc.get_traced_memory()[0] - base
grown = tracemalloc.get_traced_memory()[0] - base
tracemalloc.reset_peak()
outcome = SimpleNamespace(reused=0, interrupted=False, elapsed_s=1.0, workers=2, ran=n)
paths = table.finish(points, outcome, plot=False)
peak = tracemalloc.get_traced_memory()[1] - base
print(json.dumps({"tenth": tenth, "grown": grown, "peak": peak,
                  "paths": [str(p) for p in paths]}))
"""


def test_the_table_keeps_no_row_so_its_memory_does_not_grow_with_the_study(tmp_path):
    """20,000 rows, given out of order: the table holds 8 bytes a point (their offsets in
    the streamed CSV), and writes the CSV in point order and the JSON from that CSV. (In a
    process of its own: tracemalloc counts every thread's allocations, and a test's Dask
    client has threads of its own.)"""
    n = 20000
    r = subprocess.run([sys.executable, "-c", _TABLE_MEMORY, str(tmp_path), str(n),
                        BASE.format(name="big")], capture_output=True, text=True, timeout=HANG)
    assert r.returncode == 0, r.stderr
    m = json.loads(r.stdout)
    # rows 2,000 to 20,000: nothing kept
    assert m["grown"] - m["tenth"] < 32e3, m
    assert m["peak"] < 2e6, m                       # the final files, one row at a time
    paths = [Path(p) for p in m["paths"]]
    points = S.loads(BASE.format(name="big") + '[parameters]\n"controller.force_max" = '
                     '{ start = 0.1, stop = 0.3, num = 200 }\n"environment.k_contact" = '
                     '{ start = 1e3, stop = 1e5, num = 100 }\n', name="big").points()
    rows = _rows(paths[0])
    assert [int(r["point"]) for r in rows] == list(range(n))
    assert rows[14]["status"] == "failed" and rows[14]["error"] == "bad 14"
    assert float(rows[3]["max_force_error"]) == 3e-3 and rows[3]["max_force_actual"] == ""
    doc = json.loads(paths[1].read_text())
    assert doc["counts"] == {"completed": n - len(range(0, n, 7)), "failed": len(range(0, n, 7)),
                             "outside-bounds": 0, "error": 0}
    assert doc["points_wall_s"] == pytest.approx(0.01 * n)
    assert [r["point"] for r in doc["rows"]] == list(range(n))
    assert doc["rows"][3] == {"point": 3, "key": "k00003",
                              "parameters": points[3].assignments(), "status": "completed",
                              "error": None, "metrics": {
                                  "max_force_error": 3e-3, "max_position_error": 0.1 / 4,
                                  "max_force_actual": None, "t_end": 0.3},
                              "wall_time_s": 0.01, "worker": "w"}


@pytest.mark.fmu
def test_the_driver_keeps_no_row_once_it_is_written(built_fmus, client, tmp_path):
    """Every row the driver reported is gone from memory at the end (it was in a dict of
    every row, for the final files), and so is nearly every point's task (dask's message
    logs kept the last 1000 messages of each stream, every point's task inside: now 16);
    the outcome reads its rows back from the CSV."""
    import gc
    from cosim.studies.driver import SHORT_LOGS, run_study
    from cosim.studies.point import PointTask
    fmus = built_fmus.path("FlexibleManipulator").parent
    st = S.load(_write(tmp_path, "flat", '[parameters]\n"controller.force_max" = '
                       '{ start = 0.2, stop = 0.3, num = 120 }\n[output]\nfigure = false\n',
                       head=BASE.replace("stop = 0.3", "stop = 0.02")))
    seen = []

    def probe(row):
        row["_probe"] = [len(seen)]          # a list: the row dict stays tracked by gc
        seen.append(row["index"])
    res = run_study(st, tmp_path / "out", client=client, fmu_dir=fmus, progress=False,
                    plot=False, on_row=probe)
    gc.collect()
    held = [o for o in gc.get_objects() if isinstance(o, dict) and "_probe" in o]
    tasks = sum(1 for o in gc.get_objects() if isinstance(o, PointTask))
    assert len(seen) == 120 and held == []
    # three streams (client to scheduler, scheduler to each worker), 16 messages each
    assert tasks <= 3 * SHORT_LOGS["distributed.admin.low-level-log-length"], tasks
    assert res.count("completed") == res.n_rows == 120
    assert [r["index"] for r in res.rows] == list(range(120))
    doc = json.loads((tmp_path / "out" / "flat.json").read_text())
    assert [r["metrics"] for r in doc["rows"]] == [r["metrics"] for r in res.iter_rows()]


# ---------------------------------------------------------------------------- lost processes
FAULTY = '''
[parameters]
"controller.force_max" = [0.10, 0.11, 0.12, 0.13, 0.14, 0.15, 0.16, 0.17, 0.18, 0.19]
'''
SLOWER = BASE.replace("stop = 0.3", "stop = 3.0")     # about 0.2 s a point


def _sweep(f, out, address, fmus, cwd, *more):
    return subprocess.Popen([sys.executable, "-m", "cosim.cli", "sweep", str(f), "--out",
                             str(out), "--scheduler", address, "--fmus", str(fmus), "--quiet",
                             *more], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _wait_for_rows(path, n, proc, timeout=HANG):
    """Until the CSV has `n` rows (the study still running)."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if path.is_file() and len(_rows(path)) >= n:
            assert proc.poll() is None, "the study ended before the fault"
            return
        time.sleep(0.02)
    raise AssertionError(f"no {n} rows in {path} after {timeout} s")


def _folders(pid):
    import tempfile
    return list(Path(tempfile.gettempdir()).glob(f"cosim-sweep-fmus-{pid}-*"))


@pytest.mark.fmu
@pytest.mark.parametrize("workers", [1, 2])
def test_no_point_is_lost_when_every_worker_is_killed_mid_study(built_fmus, external, workers):
    fmus = built_fmus.path("FlexibleManipulator").parent
    ext = external(workers)
    pids = set(ext.run(os.getpid).values())
    run_dir = ext.dirs["run"]
    f = _write(run_dir, "kill", FAULTY, head=SLOWER)
    out = run_dir / "out"
    proc = _sweep(f, out, ext.address, fmus, run_dir)
    _wait_for_rows(out / "kill.csv", 1, proc)
    for pid in pids:                          # kill -9 every worker; the nannies restart them
        os.kill(pid, signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=HANG)
    assert proc.returncode == 0, stdout + stderr
    assert "kill: 10 points (10 completed)" in stdout
    rows = _rows(out / "kill.csv")
    assert [r["status"] for r in rows] == ["completed"] * 10
    ran_on = {int(r["worker"].rsplit(":", 1)[1]) for r in rows}
    assert ran_on & pids and ran_on - pids    # before the kill, and on the restarted workers
    new = set(ext.run(os.getpid).values())
    # the killed workers' folders are gone (removed by the workers that replaced them)
    assert not any(_folders(p) for p in pids) and all(_folders(p) for p in new)


@pytest.mark.fmu
def test_a_lost_scheduler_ends_the_study_at_once_in_one_line_and_it_resumes(
        built_fmus, external):
    fmus = built_fmus.path("FlexibleManipulator").parent
    ext = external(1)
    ext.run(os.getpid)
    run_dir = ext.dirs["run"]
    f = _write(run_dir, "lost", FAULTY, head=SLOWER)
    out = run_dir / "out"
    proc = _sweep(f, out, ext.address, fmus, run_dir)
    _wait_for_rows(out / "lost.csv", 2, proc)
    t0 = time.monotonic()
    os.kill(ext.procs[0].pid, signal.SIGKILL)
    stdout, stderr = proc.communicate(timeout=HANG)
    seconds = time.monotonic() - t0
    rows = _rows(out / "lost.csv")
    assert proc.returncode == 1 and seconds < 8, (seconds, stdout, stderr)
    assert stderr.strip() == (f"cosim sweep: error: lost the scheduler at {ext.address}: "
                              f"{len(rows)} of 10 points kept in {out / 'lost.csv'}; rerun "
                              "to resume")
    assert 2 <= len(rows) < 10 and all(r["status"] == "completed" for r in rows)
    doc = json.loads((out / "lost.json").read_text())
    assert doc["counts"]["completed"] == len(rows) and len(doc["rows"]) == len(rows)
    # the rerun (here on a local cluster) keeps them and runs the rest
    r = subprocess.run([sys.executable, "-m", "cosim.cli", "sweep", str(f), "--out", str(out),
                        "--workers", "1", "--fmus", str(fmus), "-q", "--no-plot"], cwd=run_dir,
                       capture_output=True, text=True, timeout=HANG)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"{len(rows)} kept from an earlier run; {10 - len(rows)} run in" in r.stdout


@pytest.mark.fmu
def test_sigterm_stops_the_study_keeps_its_rows_and_removes_the_workers_folders(
        built_fmus, tmp_path):
    fmus = built_fmus.path("FlexibleManipulator").parent
    f = _write(tmp_path, "term", FAULTY, head=SLOWER)
    out = tmp_path / "out"
    # a temp folder of its own: other tests' sweeps (-n auto) make theirs at the same time
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "cosim.cli", "sweep", str(f), "--out",
                             str(out), "--workers", "1", "--fmus", str(fmus), "-q"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=dict(os.environ, TMPDIR=str(tmp)))
    _wait_for_rows(out / "term.csv", 1, proc)
    made = set(tmp.glob("cosim-sweep-fmus-*"))
    assert made                               # the worker's folder, while it runs
    proc.send_signal(signal.SIGTERM)
    stdout, stderr = proc.communicate(timeout=HANG)
    assert proc.returncode == 143, stdout + stderr
    rows = _rows(out / "term.csv")
    assert stderr.strip() == (f"cosim sweep: interrupted by SIGTERM; {len(rows)} finished "
                              f"rows kept in {out / 'term.csv'}; run it again to resume")
    assert 1 <= len(rows) < 10 and not any(d.exists() for d in made)


def test_native_reaches_the_scenario_of_every_point(tmp_path, capsys):
    # --native goes through cosim.api.vary, which refuses it with --fmus DIR (both choose
    # the FMUs): a usage error before anything is written
    f = _write(tmp_path, "nat", '[parameters]\n"controller.force_max" = [0.1]\n')
    out = tmp_path / "out"
    assert cli.main(["sweep", str(f), "--out", str(out), "--native", "--fmus",
                     str(tmp_path), "-q"]) == 2
    assert _one_line_error(capsys) == (f"cosim sweep: error: {f}: scenario: --native and "
                                       "--fmus DIR both choose the FMUs: give one")
    assert not out.exists()


def test_a_point_whose_workers_all_died_is_an_error_row_saying_so():
    from distributed.scheduler import KilledWorker
    from cosim.studies.driver import _error_of
    text = _error_of(KilledWorker("point-x-3-abc", None, 3))
    assert text.startswith("worker lost: the point's worker died while running it, 4 times")
    assert _error_of(ValueError("a\n b")) == "ValueError: a b"


def test_a_controller_swapped_into_every_point(built_fmus, tmp_path, capsys):
    """cosim sweep --controller / sweep(controller=, replace=): every point runs the FMU
    given, and a missing one is a usage error before anything runs."""
    import shutil

    from cosim.studies import driver
    fmus = built_fmus.path("HybridController").parent
    mine = tmp_path / "Mine.fmu"
    shutil.copy(fmus / "HybridController.fmu", mine)
    f = _write(tmp_path, "swap", '[parameters]\n"controller.force_max" = [0.1, 0.2]\n')
    prep = driver.prepare(S.load(f), fmu_dir=fmus, replace={"replace": {"controller": mine}})
    assert [t.scenario.instance("controller").fmu for t in prep.tasks] == [str(mine)] * 2
    assert [dict(t.scenario.instance("controller").parameters) for t in prep.tasks] == \
        [{"force_max": 0.1}, {"force_max": 0.2}]     # the axis still sets the new FMU
    out = tmp_path / "out"
    assert cli.main(["sweep", str(f), "--out", str(out), "--fmus", str(fmus), "-q",
                     "--controller", str(tmp_path / "nowhere.fmu")]) == 2
    err = _one_line_error(capsys)
    assert "--controller" in err and "nowhere.fmu not found" in err, err
    assert not (out / "swap.csv").exists()
