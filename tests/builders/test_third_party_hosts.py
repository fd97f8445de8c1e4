"""The five native FMUs under the FMI Compliance Checker and the Reference FMUs' fmusim,
built from source outside the repository (benchmarks/third_party_hosts.py finds them by
$FMUCHECK / $FMUSIM or under /work/tools): with each tool's own defaults and with 2, 4 and
10 ms steps, no error in their logs. Skipped, with the reason, where a tool is absent."""
import importlib.util
from pathlib import Path

import pytest


REPO = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("third_party_hosts",
                                               REPO / "benchmarks" / "third_party_hosts.py")
hosts = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(hosts)

# the checker's log of the controller at its default step before steps of k samples were
# accepted (a Discard at t = 0): what the detection must find
OLD_CHECKER_LOG = """\
[INFO][FMUCHK] Simulation finished successfully? No
[ERROR][FMU status:Error] ctrl: communication step size h = 0.004 s does not divide the
[FATAL][FMUCHK] Simulation loop terminated at time 0 since FMU returned status: Discard
FMU check summary:
FMU reported:
\t1 warning(s) and error(s)
Checker reported:
\t0 Warning(s)
\t1 Error(s)
\t1 Fatal error(s) occurred during processing
"""
CLEAN_CHECKER_LOG = """\
FMU check summary:
FMU reported:
\t0 warning(s) and error(s)
Checker reported:
\t0 Warning(s)
\t0 Error(s)
"""


def test_the_log_check_finds_the_old_failure_and_passes_a_clean_log():
    found = hosts.error_lines("fmuCheck", OLD_CHECKER_LOG)
    assert any("terminated at time 0" in ln for ln in found)
    assert "the checker reported a fatal error" in found
    assert hosts.error_lines("fmuCheck", CLEAN_CHECKER_LOG) == []
    assert hosts.error_lines("fmusim", "[error] fmi2DoStep failed with status 2") != []


def test_an_absent_tool_is_skipped_with_its_reason(monkeypatch, tmp_path):
    monkeypatch.setenv("FMUCHECK", str(tmp_path / "nothing"))
    assert hosts.tool_path("fmuCheck") is None
    assert "set $FMUCHECK" in hosts.missing_reason("fmuCheck")


@pytest.mark.fmu
@pytest.mark.parametrize("tool", list(hosts.TOOLS))
def test_the_native_fmus_run_under_the_tool_with_its_defaults_and_2_4_10_ms(tool,
                                                                           native_five):
    exe = hosts.tool_path(tool)
    if exe is None:
        pytest.skip(hosts.missing_reason(tool))
    failed = []
    for name in hosts.FMUS:
        for step in hosts.STEPS:
            row = hosts.run_one(tool, exe, native_five / f"{name}.fmu", step, timeout=120)
            if row["status"] != "ok":
                failed.append(f"{name} at {step or 'default'}: {row['errors']}")
            else:
                assert row["t_end"] == pytest.approx(row["stop_time"])
    assert not failed, "\n".join(failed)
