"""`cosim run --real-time [FACTOR]` and `cosim serve`'s options: a factor that is no
factor is a one-line error (exit 2); a paced run reports and records its lateness, and
takes at least its simulated time over the factor (which holds on any machine)."""
import json
import time

import pytest


@pytest.mark.parametrize("factor,message", [("0", "--real-time: 0.0: expected a factor > 0"),
                                            ("-2", "expected a factor > 0"),
                                            ("fast", "argument --real-time: invalid float")])
def test_a_bad_factor_is_a_one_line_error(cosim, capsys, tmp_path, factor, message):
    try:
        code, out, err = cosim("run", "rigid-15s", "--stop", "0.1", "--real-time", factor,
                               "--out", tmp_path)
    except SystemExit as exc:  # argparse's own usage error (cosim.cli.entry: exit 2)
        code, err = exc.code, capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not list(tmp_path.glob("*.json"))


@pytest.mark.fmu
def test_a_paced_run_reports_its_lateness(cosim, tmp_path):
    t0 = time.perf_counter()
    code, out, err = cosim("run", "rigid-15s", "--stop", "0.5", "--real-time", "2",
                           "--native", "--quiet", "--no-plot", "--out", tmp_path)
    assert time.perf_counter() - t0 >= 0.25
    assert code in (0, 1), err  # 1: rigid-15s's bounds cannot all hold over 0.5 s
    assert "real time x2: " in out and " steps late; lateness p50 " in out
    rt = json.loads((tmp_path / "rigid-15s.json").read_text())["real_time"]
    assert rt["factor"] == 2.0 and rt["steps"] == 250


def test_serve_refuses_a_missing_controller_folder(cosim, tmp_path):
    code, out, err = cosim("serve", "--controllers", tmp_path / "nope", "--out", tmp_path)
    assert code == 2 and "--controllers" in err and "not a folder" in err


def test_serve_refuses_no_workers(cosim, tmp_path):
    code, out, err = cosim("serve", "--workers", "0", "--out", tmp_path)
    assert code == 2 and "--workers 0: expected 1 or more" in err
