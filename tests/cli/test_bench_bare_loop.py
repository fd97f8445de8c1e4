"""`cosim bench --native` prints the run beside the bare C loop on the same FMUs."""
import re

import pytest

from cosim import cli

pytestmark = pytest.mark.fmu


def test_bench_native_prints_the_ratio_to_the_bare_c_loop_and_the_limit(capsys):
    assert cli.main(["bench", "rigid-15s", "--native", "--stop", "1"]) == 0
    out = capsys.readouterr().out
    assert "stepped by: kernel" in out
    share = re.search(r"the master's share of the step: ([\d.]+) of ([\d.]+) us \(([\d.]+) %\); "
                      r"the FMUs' calls ([\d.]+) us: at most (\d+)x real time", out)
    assert share, out
    master, step, pct = (float(share.group(i)) for i in (1, 2, 3))
    assert master < step and pct == pytest.approx(100 * master / step, abs=0.1)
    ratio = re.search(r"bare C loop, same FMUs, same sitting: real-time factor ([\d.]+) "
                      r"\(median step ([\d.]+) us\); this run ([\d.]+) of it", out)
    assert ratio, out
    assert 0 < float(ratio.group(3)) < 10
