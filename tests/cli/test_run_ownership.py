"""A run owns its results (stand-in FMUs, real processes): two runs into one folder never
interleave, a write that fails during a run (a full disk, a deleted folder) ends it with
its rows kept and one line, SIGTERM is Ctrl-C with exit 143, and no temporary folder is
left behind."""
import csv
import json
import os
import signal
import subprocess
import sys
import time

import pytest

from cosim.results.files import read_csv
from fixtures.master.standins import scenario_file
from fixtures.processes import HANG, catches, start, wait_for_rows, wait_until_catching

pytestmark = pytest.mark.fmu


def _error_lines(err):
    assert "Traceback" not in err and "Fatal" not in err, err
    return [ln for ln in err.strip().splitlines() if ln.strip()]


def _results(out_text):
    line = next(ln for ln in out_text.splitlines() if ln.startswith("results: "))
    return [p for p in line[len("results: "):].split(", ")]


def _readable_csv(path):
    """Every row through the csv module (NUL bytes or a cut row fail here), and read_csv."""
    text = open(path).read()
    assert "\0" not in text and text.endswith("\n")
    rows = list(csv.reader(text.splitlines()))
    assert len({len(r) for r in rows}) == 1
    return read_csv(path)


# ---------------------------------------------------------------- two runs into one folder
def test_a_second_run_into_the_same_folder_is_refused_before_it_steps(fmus, tmp_path):
    f = scenario_file(tmp_path, fmus, stop=1e9, metrics="")
    (tmp_path / "b").mkdir()
    short = scenario_file(tmp_path / "b", fmus, stop=0.2)  # the same name, s
    out = tmp_path / "out"
    first = start("run", f, "--out", out, "-q", "--no-plot")
    wait_for_rows(out / "s.part.csv", 600, first)
    second = start("run", short, "--out", out, "-q", "--no-plot")
    _, err = second.communicate(timeout=HANG)
    lines = _error_lines(err)
    assert second.returncode == 2 and len(lines) == 1, err
    assert f"--out {out}: another run (process {first.pid}) is writing s's results" in lines[0]
    first.send_signal(signal.SIGINT)
    _, err = first.communicate(timeout=HANG)
    assert first.returncode == 130, err
    _, _, t, _ = _readable_csv(out / "s.csv")
    doc = json.loads((out / "s.json").read_text())
    assert t[0] == 0.0 and doc["t_end"] == pytest.approx(t[-1]) and len(t) > 600
    assert abs(t[1] - t[0] - 0.002) < 1e-9 and len(t) == round(t[-1] / 0.002) + 1  # one run
    assert sorted(p.name for p in out.iterdir()) == ["s.csv", "s.json"]  # no lock left
    # the lock went with the first run: the short one now runs, and replaces both files
    done = start("run", short, "--out", out, "-q", "--no-plot")
    _, err = done.communicate(timeout=HANG)
    assert done.returncode == 0, err
    assert _readable_csv(out / "s.csv")[2][-1] == pytest.approx(0.2)


def test_runs_of_different_scenarios_share_a_folder(fmus, tmp_path):
    out = tmp_path / "out"
    procs = [start("run", scenario_file(tmp_path, fmus, name=n, stop=0.4), "--out", out,
                    "-q", "--no-plot") for n in ("a", "b")]
    for p in procs:
        _, err = p.communicate(timeout=HANG)
        assert p.returncode == 0, err
    for n in ("a", "b"):
        assert _readable_csv(out / f"{n}.csv")[2][-1] == pytest.approx(0.4)


# ---------------------------------------------------------------- a full disk
def _mount_tmpfs(d, size):
    """A real tmpfs of `size` at `d` (root in this sandbox may mount one), or skip."""
    d.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(d)],
                       capture_output=True, text=True)
    if r.returncode:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    return d


@pytest.fixture
def tmpfs(tmp_path):
    """A 2 MB tmpfs, as the results folder that fills up."""
    yield _mount_tmpfs(tmp_path / "tmpfs", "2m")
    subprocess.run(["umount", "-l", str(tmp_path / "tmpfs")])


@pytest.fixture
def tmpfs_tmp(tmp_path):
    """A 5 MB tmpfs as the temporary directory: room for the FMUs' extraction (3.4 MB),
    not for a whole record as well."""
    yield _mount_tmpfs(tmp_path / "tmpfs_tmp", "5m")
    subprocess.run(["umount", "-l", str(tmp_path / "tmpfs_tmp")])


def test_a_full_disk_ends_the_run_and_keeps_its_rows_in_a_fallback(fmus, tmp_path, tmpfs):
    f = scenario_file(tmp_path, fmus, stop=1e9, metrics="")
    fallback_root = tmp_path / "tmp"
    fallback_root.mkdir()
    p = start("run", f, "--out", tmpfs, "-q", env={"TMPDIR": str(fallback_root)})
    out_text, err = p.communicate(timeout=HANG)
    lines = _error_lines(err)
    assert p.returncode == 1, err
    assert lines[0].startswith(f"error: could not write the record {tmpfs}/s.csv: "
                               "No space left on device; the run stopped at t = "), err
    assert all(ln.startswith("warning: could not write") for ln in lines[1:]), err
    # the cut record is removed (which frees its space: the JSON and figure may fit after
    # it); every file reported exists, and the record is in the fallback folder
    assert not (tmpfs / "s.csv").exists() and not (tmpfs / "s.part.csv").exists()
    assert not [x for x in tmpfs.iterdir() if ".part." in x.name]
    paths = _results(out_text)
    assert [os.path.basename(x) for x in paths] == ["s.csv", "s.json", "s.png"]
    assert all(os.path.isfile(x) for x in paths) and paths[0].startswith(str(fallback_root))
    doc = json.loads(open(paths[1]).read())
    assert doc["status"] == "failed" and "No space left on device" in doc["error"]
    _, _, t, data = _readable_csv(paths[0])
    assert doc["t_end"] == pytest.approx(t[-1]) and len(t) > 2000  # every row reached
    assert len(t) == round(t[-1] / 0.002) + 1


def test_a_full_disk_with_no_room_for_a_fallback_either_is_still_one_error(fmus, tmp_path,
                                                                          tmpfs_tmp):
    """The results and the fallback folder on one full disk: the record cannot be kept
    anywhere; the run still ends cleanly, says so, and reports only files that exist."""
    f = scenario_file(tmp_path, fmus, stop=1e9, metrics="")
    p = start("run", f, "--out", tmpfs_tmp / "out", "-q", env={"TMPDIR": str(tmpfs_tmp)})
    out_text, err = p.communicate(timeout=HANG)
    lines = _error_lines(err)
    assert p.returncode == 1, err
    assert lines[0].startswith("error: could not write the record "), err
    assert any("nor in a fallback folder (No space left on device)" in ln for ln in lines[1:])
    assert all(os.path.isfile(x) for x in _results(out_text))


def test_fmus_that_cannot_be_extracted_are_one_error_and_leave_nothing(fmus, tmp_path, tmpfs):
    f = scenario_file(tmp_path, fmus, stop=0.2)
    p = start("run", f, "--out", tmp_path / "out", "-q", env={"TMPDIR": str(tmpfs)})
    _, err = p.communicate(timeout=HANG)
    lines = _error_lines(err)
    assert p.returncode == 2 and len(lines) == 1, err
    assert "the archive: cannot extract: No space left on device" in lines[0]
    assert list(tmpfs.iterdir()) == []  # the partial extraction folders are gone


# ---------------------------------------------------------------- the folder deleted
def test_a_deleted_results_folder_ends_the_run_and_reports_only_written_files(fmus, tmp_path):
    f = scenario_file(tmp_path, fmus, stop=1e9, metrics="")
    out = tmp_path / "G"
    fallback_root = tmp_path / "tmp"
    fallback_root.mkdir()
    p = start("run", f, "--out", out, "-q", "--no-plot", env={"TMPDIR": str(fallback_root)})
    wait_for_rows(out / "s.part.csv", 600, p)
    subprocess.run(["rm", "-rf", str(out)], check=True)
    out_text, err = p.communicate(timeout=HANG)
    lines = _error_lines(err)
    assert p.returncode == 1, err
    assert lines[0].startswith(f"error: could not write the record {out}/s.csv: deleted "
                               "during the run"), err
    paths = _results(out_text)
    assert all(os.path.isfile(x) and not x.startswith(str(out)) for x in paths), out_text
    doc = json.loads(open(paths[1]).read())
    assert doc["status"] == "failed" and "deleted during the run" in doc["error"]
    assert _readable_csv(paths[0])[2][-1] == pytest.approx(doc["t_end"])


# ---------------------------------------------------------------- SIGTERM
def test_sigterm_stops_after_the_recorded_step_writes_the_results_and_exits_143(fmus,
                                                                                 tmp_path):
    f = scenario_file(tmp_path, fmus, stop=1e9, metrics="")
    out = tmp_path / "out"
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    p = start("run", f, "--out", out, "-q", env={"TMPDIR": str(tmp)})
    wait_for_rows(out / "s.part.csv", 700, p)
    p.send_signal(signal.SIGTERM)
    out_text, err = p.communicate(timeout=HANG)
    assert p.returncode == 143, err
    assert _error_lines(err) == [next(ln for ln in err.splitlines() if ln.strip())]
    assert err.startswith("error: terminated (SIGTERM) at t = ")
    doc = json.loads((out / "s.json").read_text())
    assert doc["status"] == "failed" and doc["error"].startswith("terminated (SIGTERM)")
    _, _, t, _ = _readable_csv(out / "s.csv")
    assert doc["t_end"] == pytest.approx(t[-1]) and len(t) > 700  # no row lost
    assert (out / "s.png").is_file()
    assert list(tmp.iterdir()) == []  # the FMUs' /tmp/cosim_<Model>_* folders are gone


@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
@pytest.mark.parametrize("delay", [0.0, 0.1, 0.25, 0.4, 0.55, 0.7, 0.9, 1.2])
def test_a_signal_during_start_up_is_one_line_and_its_exit_status(fmus, tmp_path, sig,
                                                                   status, delay):
    """Imports, the scenario, FMU loading and instantiation (where pythonfmu's Python
    code must not see the interrupt: it reported fmi2Fatal "[ctor] findClass
    KeyboardInterrupt"): whenever the signal lands, one line and 128 + the signal (an
    interrupted run if it lands after the start: the same status). The signal is sent
    `delay` after the event of main() installing its SIGTERM handler (seen in
    /proc/PID/status), not after a guess at how long this machine takes to start: a
    signal before that event is the interpreter's own, whatever the load."""
    f = scenario_file(tmp_path, fmus, stop=1e9, metrics="")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    p = start("run", f, "--out", tmp_path / "out", "-q", "--no-plot",
               env={"TMPDIR": str(tmp)})
    wait_until_catching(p, signal.SIGTERM)
    time.sleep(delay)
    p.send_signal(sig)
    _, err = p.communicate(timeout=HANG)
    assert p.returncode == status, err
    lines = _error_lines(err)
    assert len(lines) == 1 and ("interrupted" in lines[0] or "terminated" in lines[0]), err
    assert not [d for d in tmp.iterdir() if d.name.startswith("cosim_")]


def test_a_child_gets_sigint_at_its_default_even_where_the_tests_ignore_it(fmus, tmp_path):
    """Under a runner's background job the test process ignores SIGINT, and so did every
    child it started: a Ctrl-C before the master's handler was lost, and the start-up test
    above waited for a run of 1e9 s."""
    f = scenario_file(tmp_path, fmus, stop=1e9, metrics="")
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        p = start("run", f, "--out", tmp_path / "out", "-q", "--no-plot")
    finally:
        signal.signal(signal.SIGINT, old)
    wait_until_catching(p, signal.SIGTERM)
    assert catches(p.pid, signal.SIGINT)  # Python's own KeyboardInterrupt handler
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=HANG)
    assert p.returncode == 130, err


def test_the_start_up_event_is_main_installing_its_handler(tmp_path):
    """The event the test above waits for: no SIGTERM handler while the interpreter starts,
    one once main() runs (a child that stops on input when it has one)."""
    child = subprocess.Popen([sys.executable, "-c", "import signal, sys\n"
                              "print(flush=True); sys.stdin.readline()\n"
                              "signal.signal(signal.SIGTERM, lambda *a: None)\n"
                              "print(flush=True); sys.stdin.readline()\n"],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        child.stdout.readline()
        assert not catches(child.pid, signal.SIGTERM)
        child.stdin.write("\n")
        child.stdin.flush()
        child.stdout.readline()
        assert catches(child.pid, signal.SIGTERM)
    finally:
        child.kill()
        child.communicate()


@pytest.mark.parametrize("command", ["check", "bench"])
def test_sigterm_stops_check_and_bench_with_143(fmus, tmp_path, command):
    f = scenario_file(tmp_path, fmus, stop=1e9, metrics="")
    g = scenario_file(tmp_path, fmus, name="g", stop=0.2)  # never reached
    out = tmp_path / "out"
    args = [f, g] if command == "check" else [f]
    p = start(command, *args, "--out", out, *(["-q"] if command == "check" else []))
    wait_for_rows(out / "s.part.csv", 700, p)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=HANG)
    assert p.returncode == 143, err
    assert _error_lines(err) == [f"error: {json.loads((out / 's.json').read_text())['error']}"]
    assert not (out / "g.csv").exists()
    assert _readable_csv(out / "s.csv")[2][-1] > 1.0
