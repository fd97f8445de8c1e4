"""Bad input on the `cosim` command (stand-in FMUs): every bad input a one-line
error (exit 2), a failed run exit 1, never a traceback, and nothing finished is lost."""
import json
import os
import signal
import threading
import tracemalloc
import zipfile

import numpy as np
import pytest

from cosim import cli
from cosim.formats import scenario as S
from cosim.engine.master import Master
from cosim.results.files import read_csv
from cosim.engine.system import build_system
from fixtures.master.standins import scenario_file
from fixtures.processes import HANG, one_line, start, wait_for_rows

pytestmark = pytest.mark.fmu


# ---------------------------------------------------------------- case 1: a huge stop time
def test_a_huge_stop_time_allocates_nothing_per_step(fmus, tmp_path):
    f = scenario_file(tmp_path, fmus, stop=1e9, metrics="")
    m = Master(build_system(S.load(f)))
    tracemalloc.start()
    try:
        m.initialize()
        for _ in range(1200):
            m.step()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
        m.recorder.finished(m, None)
        m.close()
    assert m.n_steps == 500_000_000_000
    assert peak < 5e6  # the old recorder asked for 3.6 TiB up front
    t, data = m.recorder.arrays()
    assert len(t) == 1201 and t[-1] == pytest.approx(2.4) and np.all(np.isfinite(data))


def test_a_killed_run_leaves_a_valid_csv_up_to_the_last_flushed_step(fmus, tmp_path):
    f = scenario_file(tmp_path, fmus, stop=1e9, metrics="")
    out = tmp_path / "out"
    proc = start("run", f, "--out", out, "--quiet", "--no-plot")
    wait_for_rows(out / "s.part.csv", 1500, proc)  # s.csv once whole
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    assert not (out / "s.csv").exists()  # a cut record never passes for a whole one
    text = (out / "s.part.csv").read_text()
    assert text.endswith("\n")  # whole rows only
    names, units, t, data = read_csv(out / "s.part.csv")
    assert len(t) >= 1500 and len(t) % 512 == 0  # whole chunks
    np.testing.assert_allclose(np.diff(t), 0.002, rtol=1e-6)
    assert np.all(np.isfinite(data)) and "plant.tip_x" in names


# ---------------------------------------------------------------- case 2: a non-finite stop
@pytest.mark.parametrize("stop", ["inf", "nan", "-inf"])
def test_a_non_finite_stop_on_the_command_line_is_a_one_line_error(fmus, tmp_path, stop, cosim):
    code, _, err = cosim("run", scenario_file(tmp_path, fmus), f"--stop={stop}", "--out", tmp_path / "o")
    assert code == 2
    assert "command line: --stop: expected a finite number of seconds" in one_line(err)
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------- cases 3, 4: bad --out
def test_out_naming_a_file_is_refused_before_the_run(fmus, tmp_path, cosim):
    (tmp_path / "taken").write_text("mine")
    code, out, err = cosim("run", scenario_file(tmp_path, fmus), "--out", tmp_path / "taken")
    assert code == 2 and "exists and is not a folder" in one_line(err)
    assert out == "" and (tmp_path / "taken").read_text() == "mine"


def test_out_in_an_unwritable_folder_is_refused_before_the_run(fmus, tmp_path, locked_dir, cosim):
    f = scenario_file(tmp_path, fmus)
    code, out, err = cosim("run", f, "--out", locked_dir)
    assert code == 2 and f"--out {locked_dir}: cannot write in the results folder" in one_line(err)
    code, out, err = cosim("run", f, "--out", locked_dir / "sub")
    assert code == 2 and "cannot create the results folder" in one_line(err)


def test_a_result_that_cannot_be_written_at_the_end_goes_to_a_fallback(fmus, tmp_path, capsys):
    out = tmp_path / "out"
    (out / "s.json").mkdir(parents=True)  # in the way of the JSON file
    assert cli.main(["run", str(scenario_file(tmp_path, fmus, stop=0.1)), "--out", str(out), "-q",
                     "--no-plot"]) == 0
    err = capsys.readouterr().err
    line = next(ln for ln in err.splitlines() if "could not write" in ln)
    fallback = line.split("wrote ")[1].split(" instead")[0]
    assert json.loads(open(fallback).read())["status"] == "completed"
    assert read_csv(out / "s.csv")[2][-1] == pytest.approx(0.1)  # the record where asked


# ---------------------------------------------------------------- case 5: broken binaries
@pytest.mark.parametrize("kind", ["garbage", "missing"])
def test_an_fmu_with_a_broken_binary_is_a_one_line_error(fmus, tmp_path, kind, cosim):
    bad = tmp_path / f"wall_{kind}.fmu"
    with zipfile.ZipFile(fmus["StandInWall"]) as zi, zipfile.ZipFile(bad, "w") as zo:
        for item in zi.infolist():
            if item.filename.startswith("binaries/"):
                if kind == "garbage":
                    zo.writestr(item, b"not a shared library" * 8)
            else:
                zo.writestr(item, zi.read(item.filename))
    cwd = os.getcwd()
    code, _, err = cosim("run", scenario_file(tmp_path, fmus), "--environment", bad, "--out",
                          tmp_path / "o")
    line = one_line(err)
    assert code == 2 and f"cannot load the binary of {bad}" in line
    # FMPy changed into the unpacked binary's folder to load it: the process is back where
    # it was (a folder removed later would otherwise fail every os.getcwd() of the process)
    assert os.getcwd() == cwd


# ---------------------------------------------------------------- case 6: Ctrl-C
def test_ctrl_c_is_an_interruption_not_an_fmu_failure_and_keeps_the_results(fmus, tmp_path):
    f = scenario_file(tmp_path, fmus, stop=1e9, metrics="")
    for i in range(2):
        out = tmp_path / f"out{i}"
        proc = start("run", f, "--out", out, "--quiet", "--no-plot")
        wait_for_rows(out / "s.part.csv", 600 + 300 * i, proc)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=HANG)
        assert proc.returncode == 130, err
        assert "interrupted at t =" in err and "Fatal" not in err and "Traceback" not in err
        doc = json.loads((out / "s.json").read_text())
        assert doc["error"].startswith("interrupted")
        t = read_csv(out / "s.csv")[2]
        assert doc["t_end"] == pytest.approx(t[-1]) and len(t) > 600


# ---------------------------------------------------------------- case 7: two builds at once
def test_two_builders_of_one_fmu_do_not_collide(tmp_path):
    from cosim.builders.pyfmu import _rewrite_zip
    raw = tmp_path / "raw.fmu"
    with zipfile.ZipFile(raw, "w") as z:
        z.writestr("binaries/x.so", os.urandom(200_000))
    dest = tmp_path / "X.fmu"
    errors = []

    def build():
        try:
            for _ in range(5):
                _rewrite_zip(raw, dest, None)
        except Exception as exc:  # noqa: BLE001
            errors.append(exc)

    threads = [threading.Thread(target=build) for _ in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    assert zipfile.ZipFile(dest).namelist() == ["binaries/x.so"]
    assert [p.name for p in tmp_path.iterdir()] == sorted(["raw.fmu", "X.fmu"], key=str) or \
        sorted(p.name for p in tmp_path.iterdir()) == ["X.fmu", "raw.fmu"]


# ---------------------------------------------------------------- records, divergence
def test_record_interval_decimates_and_keeps_the_last_point(fmus, tmp_path, cosim):
    out = tmp_path / "out"
    code, _, err = cosim("run", scenario_file(tmp_path, fmus, stop=0.41), "--out", out, "-q",
                          "--no-plot", "--record-interval", "0.02")
    assert code == 0, err
    t = read_csv(out / "s.csv")[2]
    np.testing.assert_allclose(t, np.r_[np.arange(0, 0.41, 0.02), 0.41], atol=1e-12)
    code, _, err = cosim("run", scenario_file(tmp_path, fmus, stop=0.4), "--out", out,
                          "--record-interval", "0.003")
    assert code == 2 and "--record-interval: 0.003 s is not a whole number" in one_line(err)
    f = scenario_file(tmp_path, fmus, stop=0.4, name="t")
    f.write_text(f.read_text().replace("[metrics]", "[record]\ninterval = 0.1\n[metrics]"))
    assert cosim("run", f, "--out", out, "-q", "--no-plot")[0] == 0
    assert len(read_csv(out / "t.csv")[2]) == 5


def test_the_divergence_check_has_an_absolute_limit(fmus, tmp_path, cosim):
    out = tmp_path / "out"
    f = scenario_file(tmp_path, fmus, stop=0.4, expect="stable = true\nstable_force_limit = 0.05")
    code, stdout, err = cosim("run", f, "--out", out, "-q", "--no-plot")
    assert code == 1 and "exceeds the absolute limit of 0.05 N" in err and "Traceback" not in err
    doc = json.loads((out / "s.json").read_text())
    assert doc["status"] == "failed"
    names, _, t, data = read_csv(out / "s.csv")
    assert len(t) > 2 and np.all(np.isfinite(data)) and t[-1] == pytest.approx(doc["t_end"])


def test_a_command_line_value_is_blamed_on_the_option_not_the_file(fmus, tmp_path, cosim):
    f = scenario_file(tmp_path, fmus)
    for args, expect in (
            (["--set", "controller.bogus=1"], "command line: --set controller.bogus=1: "),
            (["--environment", tmp_path / "none.fmu"], "command line: --environment "),
            (["--environment", fmus["StandInWall"], "--set", "environment.nope=2"],
             "command line: --set environment.nope=2: ")):
        code, _, err = cosim("run", f, *args, "--out", tmp_path / "o")
        line = one_line(err)
        assert code == 2 and expect in line and str(f) not in line, line
