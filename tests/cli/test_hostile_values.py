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
from fixtures.processes import one_line

pytestmark = pytest.mark.fmu


def _cosim(*args, tmp):
    """`cosim ARGS` in a child (a SIGFPE would kill the test process), its temp folders
    in `tmp`: (exit status, stdout, stderr)."""
    env = {**os.environ, "TMPDIR": str(tmp)}
    p = subprocess.run([sys.executable, "-m", "cosim.cli", *map(str, args)], env=env,
                       capture_output=True, text=True, timeout=600)  # a hang guard only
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
                       timeout=600)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("True |") and "record stride 0 is below 1" in p.stdout
