"""Fixtures of the command-line tests."""
import os
import subprocess

import pytest

from cosim import cli
from fixtures.master.standins import build_standins
from fixtures.processes import kill_started


@pytest.fixture(autouse=True)
def _no_run_outlives_its_test():
    yield
    kill_started()


@pytest.fixture(scope="module")
def fmus():
    """The stand-in FMUs (built once per process)."""
    return build_standins()


@pytest.fixture
def cosim(capsys):
    """cosim(*args) -> (exit status, stdout, stderr) of the command run in this process:
    a Python exception escaping main() would fail the test (no traceback can hide)."""
    def run(*args):
        code = cli.main([str(a) for a in args])
        captured = capsys.readouterr()
        return code, captured.out, captured.err
    return run


@pytest.fixture
def locked_dir(tmp_path):
    """A folder nobody may write in (chattr +i for root, who ignores permissions)."""
    d = tmp_path / "locked"
    d.mkdir()
    if os.geteuid() == 0:
        if subprocess.run(["chattr", "+i", str(d)], capture_output=True).returncode:
            pytest.skip("chattr +i is not available here")
        yield d
        subprocess.run(["chattr", "-i", str(d)])
    else:
        d.chmod(0o555)
        yield d
        d.chmod(0o755)
