"""The layers of cosim/ (pyproject.toml, [tool.importlinter]) hold: each module imports only
from the layers below its own, the command line, the pytest plugin and the sweep's workers
reach the engine through the public API alone, and no package of cosim imports another
in a circle."""
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_the_import_layers_are_kept():
    lint = Path(sys.executable).with_name("lint-imports")
    r = subprocess.run([str(lint), "--config", str(REPO / "pyproject.toml")], cwd=REPO,
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "0 broken" in r.stdout and "4 kept" in r.stdout, r.stdout


def test_the_command_line_starts_without_the_heavy_modules():
    """`cosim --help` and the parser import neither numpy nor FMPy, scipy, matplotlib or
    dask: they are the commands' own."""
    code = ("import sys, cosim.cli; cosim.cli.parser(); "
            "print(sorted(m for m in ('numpy', 'fmpy', 'scipy', 'matplotlib', 'dask', "
            "'distributed', 'pythonfmu') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"
