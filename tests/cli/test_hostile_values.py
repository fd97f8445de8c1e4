"""Hostile values on the `cosim` command (stand-in FMUs): a record interval of 1e300, inf
or below the step, study and scenario names that would leave --out, an FMU path that is no
regular file, an FMU's output wired to its own input. Each a one-line error (exit 2) or a
warning, never a crash, and nothing left behind."""
import json
import os
import subprocess
import sys

import pytest

from fixtures.master.standins import scenario_file
from fixtures.processes import HANG, one_line

pytestmark = pytest.mark.fmu


def _cosim(*args, tmp):
    """`cosim ARGS` in a child (a SIGFPE would kill the test process), its temp folders
    in `tmp`: (exit status, stdout, stderr)."""
    env = {**os.environ, "TMPDIR": str(tmp)}
    p = subprocess.run([sys.executable, "-m", "cosim.cli", *map(str, args)], env=env,
                       capture_output=True, text=True, timeout=HANG)  # a hang guard only
    return p.returncode, p.stdout, p.stderr


# ---------------------------------------------------------------- the record interval
@pytest.mark.parametrize("value,why", [
    ("1e300", "1e+300 s is longer than the run (0.1 s from start to stop)"),
    ("1e308", "1e+308 s is longer than the run (0.1 s from start to stop)"),
    ("inf", "expected a finite number of seconds > 0, got inf"),
    ("nan", "expected a finite number of seconds > 0, got nan"),
    ("0", "expected a finite number of seconds > 0, got 0.0"),
    ("-0.004", "expected a finite number of seconds > 0, got -0.004"),
    ("0.001", "0.001 s is shorter than the communication step of 0.002 s"),
])
def test_a_record_interval_the_run_cannot_keep_is_a_one_line_error(fmus, tmp_path, value, why):
    tmp, out = tmp_path / "tmp", tmp_path / "out"
    tmp.mkdir()
    code, _, err = _cosim("run", scenario_file(tmp_path, fmus, stop=0.1), "--out", out,
                          "--record-interval", value, "--no-plot", "-q", tmp=tmp)
    assert code == 2, err
    assert f"--record-interval: {why}" in one_line(err)
    assert not out.exists() and list(tmp.iterdir()) == []  # no .part.csv, no cosim_* folder


@pytest.mark.parametrize("value", ["1e300", "1e308", "inf", "0.001"])
def test_a_record_interval_in_the_file_is_checked_as_the_option_is(fmus, tmp_path, value):
    tmp, out = tmp_path / "tmp", tmp_path / "out"
    tmp.mkdir()
    f = scenario_file(tmp_path, fmus, stop=0.1)
    f.write_text(f.read_text().replace("[metrics]", f"[record]\ninterval = {value}\n[metrics]"))
    code, _, err = _cosim("run", f, "--out", out, "--no-plot", "-q", tmp=tmp)
    assert code == 2 and "record.interval: " in one_line(err), err
    assert not out.exists() and list(tmp.iterdir()) == []


def test_the_c_kernel_refuses_a_record_stride_below_1(fmus, tmp_path):
    """k % every with every = 0 was SIGFPE in master_kernel.c: it returns instead, and the
    master raises out of run() with the FMUs freed (the scenario check keeps the command
    from getting here)."""
    f = scenario_file(tmp_path, fmus, stop=0.1)
    script = (
        "import os\n"
        "from cosim.engine.master import Master\n"
        "from cosim.engine.system import build_system\n"
        "from cosim.formats import scenario as S\n"
        f"m = Master(build_system(S.load({str(f)!r})))\n"
        "m.recorder.every = 0\n"
        "try:\n"
        "    m.run()\n"
        "except ValueError as exc:\n"
        "    print(m._kernel is not None, '|', exc, flush=True)\n"
        "os._exit(0)\n")
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                       timeout=HANG)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("True |") and "record stride 0 is below 1" in p.stdout


# ---------------------------------------------------------------- names that become files
RULE = ("expected a file-name-safe string (1 to 128 letters, digits, '_', '.' or '-', "
        "not starting with '.' or '-')")
BAD_NAMES = ['..', '.', '/', '', 'a/b', '../up', 'a\\u0000b', 'a\\nb', 'ends\\n', '-x',
             'x' * 129]


def _tree(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.mark.parametrize("name", BAD_NAMES)
def test_a_study_name_that_would_leave_out_is_a_one_line_error(fmus, tmp_path, cosim, name):
    base = scenario_file(tmp_path, fmus, stop=0.1)
    d = tmp_path / "studies"
    d.mkdir()
    f = d / "st.toml"
    f.write_text(f'name = "{name}"\nscenario = "{base}"\nmetrics = ["max_force_error"]\n'
                 '[parameters]\n"controller.force_max" = [0.1, 0.2]\n')
    before = _tree(tmp_path)
    code, _, err = cosim("sweep", f, "--out", d / "out", "--workers", "1", "--quiet")
    assert code == 2 and f"{f}: name: {RULE}, got " in one_line(err)
    assert _tree(tmp_path) == before          # nothing written, inside --out or out of it


@pytest.mark.parametrize("name", BAD_NAMES)
def test_a_scenario_name_that_would_leave_out_is_a_one_line_error(fmus, tmp_path, cosim,
                                                                 name):
    f = scenario_file(tmp_path, fmus, stop=0.1)
    f.write_text(f.read_text().replace('name = "s"', f'name = "{name}"', 1))
    before = _tree(tmp_path)
    code, _, err = cosim("run", f, "--out", tmp_path / "out", "--no-plot", "-q")
    assert code == 2 and f"{f}: name: {RULE}, got " in one_line(err)
    assert _tree(tmp_path) == before


@pytest.mark.parametrize("metric", ["max:plant.tip_x\\n", "final:plant.tip_x\\nx"])
def test_a_signal_metric_ending_in_a_newline_is_no_metric(fmus, tmp_path, cosim, metric):
    base = scenario_file(tmp_path, fmus, stop=0.1)
    f = tmp_path / "st.toml"
    f.write_text(f'name = "st"\nscenario = "{base}"\nmetrics = ["{metric}"]\n'
                 '[parameters]\n"controller.force_max" = [0.1, 0.2]\n')
    code, _, err = cosim("sweep", f, "--out", tmp_path / "out", "--workers", "1", "--quiet")
    assert code == 2 and "metrics" in one_line(err) and not (tmp_path / "out").exists()


# ---------------------------------------------------------------- SSP member names
@pytest.fixture
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("XDG_CACHE_HOME", str(d))
    return d


@pytest.mark.parametrize("member,problem", [
    ("../../evil.txt", "points outside the archive's folder (..)"),
    ("resources/../../evil.txt", "points outside the archive's folder (..)"),
    ("/etc/evil.txt", "is an absolute path"),
    ("C:/evil.txt", "is an absolute path"),
])
def test_an_ssp_member_named_outside_the_archive_is_refused(fmus, tmp_path, cosim, cache,
                                                            member, problem):
    """docs/scenarios.md: a member named with an absolute path or .. is refused (it was
    skipped without a word, as no component named it)."""
    import zipfile
    f = scenario_file(tmp_path, fmus, stop=0.1)
    assert cosim("export", f, "--out", tmp_path / "exp")[0] == 0
    bad = tmp_path / "evil.ssp"
    with zipfile.ZipFile(tmp_path / "exp" / "s.ssp") as zi, zipfile.ZipFile(bad, "w") as zo:
        for info in zi.infolist():
            zo.writestr(info, zi.read(info.filename))
        zo.writestr(member, b"evil")
    code, out, err = cosim("run", bad, "--out", tmp_path / "o", "-q", "--no-plot")
    assert code == 2 and out == ""
    assert one_line(err).endswith(f"{bad}: {member}: the member name {problem}")
    assert not (tmp_path / "o").exists() and not cache.exists()
    assert not (tmp_path / "evil.txt").exists() and not (tmp_path.parent / "evil.txt").exists()


# ---------------------------------------------------------------- paths that are no file
def _special(tmp_path, kind):
    if kind == "dev-zero":
        return "/dev/zero"
    p = tmp_path / f"special-{kind}.fmu"
    if kind == "fifo":
        os.mkfifo(p)
    else:
        p.mkdir()
    return str(p)


KINDS = [("dev-zero", "a character device"), ("fifo", "a FIFO"), ("folder", "a folder")]


@pytest.mark.parametrize("kind,what", KINDS)
def test_an_fmu_path_that_is_no_regular_file_says_so(fmus, tmp_path, kind, what):
    path = _special(tmp_path, kind)
    f = scenario_file(tmp_path, fmus, stop=0.1)
    f.write_text(f.read_text().replace(str(fmus["StandInWall"]), path))
    code, _, err = _cosim("run", f, "--out", tmp_path / "o", "-q", "--no-plot", tmp=tmp_path)
    assert code == 2
    assert f"fmus.environment.fmu: FMU file {path} not a regular file ({what})" in one_line(err)
    code, _, err = _cosim("run", scenario_file(tmp_path, fmus, stop=0.1), "--environment",
                          path, "--out", tmp_path / "o", "-q", "--no-plot", tmp=tmp_path)
    assert code == 2
    assert f"--environment {path}: FMU file {path} not a regular file ({what})" in one_line(err)


@pytest.mark.parametrize("kind,what", KINDS[:2])
def test_a_scenario_or_archive_that_is_no_regular_file_says_so(tmp_path, kind, what):
    """Read whole, /dev/zero grew without end and a FIFO blocked: refused before opening."""
    path = _special(tmp_path, kind)
    # NAME.ssp/OTHER.ssd names an SSD inside the archive NAME.ssp: the archive is checked
    for target in (path, path + ".ssp", path + ".ssp/SystemStructure.ssd"):
        if not os.path.exists(target) and not target.endswith(".ssd"):
            os.symlink(path, target)
        code, _, err = _cosim("run", target, "--out", tmp_path / "o", "-q", tmp=tmp_path)
        assert code == 2 and f"not a regular file ({what})" in one_line(err), err


# ---------------------------------------------------------------- an output to its own input
def test_an_fmu_output_wired_to_its_own_input_is_a_warning_printed_once(fmus, tmp_path):
    f = scenario_file(tmp_path, fmus, stop=0.1,
                      connections='"environment.tip_x" = "environment.gap"')
    code, out, err = _cosim("run", f, "--out", tmp_path / "o", "--no-plot", tmp=tmp_path)
    text = ("connections.environment.tip_x: environment.gap -> environment.tip_x connects "
            "environment's output to its own input")
    assert code == 0, err
    assert (out + err).count(text) == 1, out + err
    doc = json.loads((tmp_path / "o" / "s.json").read_text())
    assert sum(text in w for w in doc["warnings"]) == 1
